"""Per-step controller time of the MPC variants at N = 20, in one run.

Each controller runs the stuck-risk closed loop (problems/mpc-stuck-risk.toml, the
default OCPSettings) for ``--steps`` steps; the time of each step (time.perf_counter,
around the controller's step only: linearisation/NLP, QP set-up and solve) is recorded,
the cold first step excluded. Printed: median and max per variant, the median solver
iterations, ratios against the PI baseline and NMPC/RTI, all measured in this process,
and the load average (the machine may be shared). Variants: PI, RTI with generated
code and its two QP back ends (qpsolvers: a new OSQP solver per step; osqp: one
persistent OSQP solver, updated and warm-started primal and dual), RTI with the
uncompiled CasADi functions, NMPC (IPOPT, generated code) with the
exact Hessian (default) and with the Gauss-Newton one, and, with ``--exact``, NMPC
with the exact Hessian of CasADi's AD on the expanded SX graph (uncompiled).
Issue 4's targets: median <= 10 ms (NMPC), <= 1 ms (RTI, generated code; reported
for both QP back ends).

    python benchmarks/bench_mpc.py [--steps 40] [--exact]
"""

from __future__ import annotations

import argparse
import os

import numpy as np

import tracopt
from tracopt.mpc import NMPC, RTI, OCPSettings, Scenario, SlipPI, simulate

RTI_QPSOLVERS, RTI_OSQP = "rti (generated C)", "rti (osqp persistent, generated C)"
TARGETS_MS = {RTI_QPSOLVERS: 1.0, RTI_OSQP: 1.0, "nmpc (exact H, C)": 10.0}


class _Counting:
    """A controller wrapper that records the solver iterations of each step."""

    def __init__(self, controller):
        self._c = controller
        self.settings, self.name = controller.settings, controller.name
        self.iterations = []

    def reset(self):
        self._c.reset()

    def step(self, *args, **kwargs):
        res = self._c.step(*args, **kwargs)
        self.iterations.append(getattr(res, "iterations", 0))
        return res


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--steps", type=int, default=40)
    ap.add_argument("--exact", action="store_true")
    args = ap.parse_args()
    st = OCPSettings()
    sc = Scenario(tracopt.soils.get("lunar"), duration=args.steps * st.dt,
                  external_force=((0.0, 3.0),), initial_slip=0.2)
    variants = {"pi": SlipPI(st, 0.4), RTI_QPSOLVERS: RTI(st),
                RTI_OSQP: RTI(st, qp_backend="osqp"),
                "rti (casadi VM)": RTI(st, compiled=False),
                "nmpc (exact H, C)": NMPC(st),
                "nmpc (GN H, C)": NMPC(st, hessian="gauss-newton")}
    if args.exact:
        variants["nmpc (exact H, SX VM)"] = NMPC(st, hessian="exact-sx")
    print("load average (1, 5, 15 min) before: %.2f %.2f %.2f" % os.getloadavg())
    times = {}
    for name, ctrl in variants.items():
        counted = _Counting(ctrl)
        run = simulate(counted, sc)
        times[name] = run.solve_time[1:] * 1e3  # the first step starts cold
        its = np.median(counted.iterations[1:]) if name != "pi" else 0
        print(f"{name:<36} median {np.median(times[name]):9.3f} ms   max "
              f"{times[name].max():9.3f} ms   iterations {its:5.0f}   failures {run.failures}")
    print("load average (1, 5, 15 min) after:  %.2f %.2f %.2f" % os.getloadavg())
    pi = np.median(times["pi"])
    print("\nratios of medians (same run):")
    for name, t in times.items():
        print(f"  {name:<36} / pi = {np.median(t) / pi:10.1f}")
    med = {name: np.median(t) for name, t in times.items()}
    print(f"  nmpc / rti (generated)                 = "
          f"{med['nmpc (exact H, C)'] / med[RTI_QPSOLVERS]:.2f}")
    print(f"  rti VM / rti generated                 = "
          f"{med['rti (casadi VM)'] / med[RTI_QPSOLVERS]:.2f}")
    print(f"  rti osqp persistent / rti qpsolvers    = "
          f"{med[RTI_OSQP] / med[RTI_QPSOLVERS]:.2f}")
    print("\nissue 4 targets (median):")
    for name, target in TARGETS_MS.items():
        med = np.median(times[name])
        print(f"  {name:<36} {med:7.3f} ms  <= {target:g} ms: "
              f"{'met' if med <= target else 'NOT met'}")


if __name__ == "__main__":
    main()
