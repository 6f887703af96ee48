"""Per-step controller time of the MPC variants at N = 20, in one run.

Each controller runs the stuck-risk closed loop (problems/mpc-stuck-risk.toml, the
default OCPSettings) for ``--steps`` steps; the time of each step (time.perf_counter,
around the controller's step only: linearisation/NLP, QP set-up and solve) is recorded.
Printed: median and max per variant, and ratios against the PI baseline and NMPC/RTI,
all measured in this process. Variants: PI, RTI with generated code, RTI with the
uncompiled CasADi functions, NMPC (IPOPT, Gauss-Newton Hessian, generated code; the
default tolerance 1e-6 and a relaxed 1e-4) and, with ``--exact``, NMPC with the exact
Hessian (uncompiled SX).

    python benchmarks/bench_mpc.py [--steps 40] [--exact]
"""

from __future__ import annotations

import argparse

import numpy as np

import tracopt
from tracopt.mpc import NMPC, RTI, OCPSettings, Scenario, SlipPI, simulate


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--steps", type=int, default=40)
    ap.add_argument("--exact", action="store_true")
    args = ap.parse_args()
    st = OCPSettings()
    sc = Scenario(tracopt.soils.get("lunar"), duration=args.steps * st.dt,
                  external_force=((0.0, 3.0),), initial_slip=0.2)
    variants = {"pi": SlipPI(st, 0.4), "rti (generated C)": RTI(st),
                "rti (casadi VM)": RTI(st, compiled=False), "nmpc (ipopt, GN, C)": NMPC(st),
                "nmpc (tol 1e-4)": NMPC(st, ipopt_options={"tol": 1e-4,
                                                           "acceptable_tol": 1e-3,
                                                           "acceptable_iter": 2})}
    if args.exact:
        variants["nmpc (ipopt, exact H)"] = NMPC(st, hessian="exact")
    times = {}
    for name, ctrl in variants.items():
        run = simulate(ctrl, sc)
        times[name] = run.solve_time[1:] * 1e3  # the first step starts cold
        print(f"{name:<24} median {np.median(times[name]):9.3f} ms   max "
              f"{times[name].max():9.3f} ms   failures {run.failures}")
    pi = np.median(times["pi"])
    print("\nratios of medians (same run):")
    for name, t in times.items():
        print(f"  {name:<24} / pi   = {np.median(t) / pi:10.1f}")
    print(f"  nmpc / rti (generated) = "
          f"{np.median(times['nmpc (ipopt, GN, C)']) / np.median(times['rti (generated C)']):.2f}")
    print(f"  rti VM / rti generated = "
          f"{np.median(times['rti (casadi VM)']) / np.median(times['rti (generated C)']):.2f}")


if __name__ == "__main__":
    main()
