"""Per-step controller time of the MPC variants at N = 20, in one run.

Each controller runs the stuck-risk closed loop (problems/mpc-stuck-risk.toml, the
default OCPSettings) for ``--steps`` steps; the time of each step (time.perf_counter,
around the controller's step only: linearisation/NLP, QP set-up and solve) is recorded,
the cold first step excluded. Printed: median and max per variant, the median solver
iterations, ratios against the PI baseline and NMPC/RTI, all measured in this process,
and the load average (the machine may be shared). Variants: PI, RTI with generated
code and its two QP back ends (osqp, the default: one persistent OSQP solver, updated
and warm-started primal and dual; qpsolvers: a new OSQP solver per step), the RTI
with the tabulated prediction forces (``prediction_forces="table"``), RTI with the
uncompiled CasADi functions, NMPC (IPOPT, generated code) with the exact Hessian
(default) and with the Gauss-Newton one, and, with ``--exact``, NMPC with the exact
Hessian of CasADi's AD on the expanded SX graph (uncompiled).

The exported C controller (:class:`tracopt.mpc.CController`, built with the exported
Makefile's CFLAGS), with the tabulated forces and with the quadrature: per step the
time through the Python wrapper (as the others) and the time measured in C
(clock_gettime around tracopt_mpc_step), median and max, the cold first step
excluded; its static memory (sizeof(tracopt_mpc_mem), and the library's text, data
and bss by ``size``); the time of tracopt_mpc_set_soil (the force table of a soil).

Targets: issue 4, median <= 10 ms (NMPC), <= 1 ms (RTI, generated code); issue 14, the
C step (N = 20) median <= 100 us and max <= 250 us.

With ``--c-only`` only the two exported C controllers run (for before/after comparisons
of the C code, interleaved with a run of another checkout); ``--cflags`` builds them
with other compiler flags than the exported Makefile's portable default (report such a
target-tuned build separately from the default).

    python benchmarks/bench_mpc.py [--steps 40] [--exact] [--no-c | --c-only] [--cflags F]
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import shutil
import subprocess

import numpy as np

import tracopt
from tracopt.mpc import NMPC, RTI, CController, OCPSettings, Scenario, SlipPI, simulate

RTI_QPSOLVERS, RTI_OSQP = "rti (qpsolvers, generated C)", "rti (osqp persistent, generated C)"
RTI_TABLE = "rti (osqp persistent, table forces)"
C_TABLE, C_QUAD = "rti-c (table forces)", "rti-c (quadrature)"
TARGETS_MS = {RTI_QPSOLVERS: 1.0, RTI_OSQP: 1.0, "nmpc (exact H, C)": 10.0}
TARGETS_C_US = {"median": 100.0, "max": 250.0}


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
    ap.add_argument("--no-c", action="store_true", help="leave out the exported C controller")
    ap.add_argument("--c-only", action="store_true", help="only the exported C controllers")
    ap.add_argument("--cflags", default=None,
                    help="CFLAGS of the C controllers (default: the exported Makefile's)")
    args = ap.parse_args()
    if args.no_c and args.c_only:
        ap.error("--no-c and --c-only exclude each other")
    st = OCPSettings()
    table = dataclasses.replace(st, prediction_forces="table")
    sc = Scenario(tracopt.soils.get("lunar"), duration=args.steps * st.dt,
                  external_force=((0.0, 3.0),), initial_slip=0.2)
    variants = {"pi": SlipPI(st, 0.4), RTI_QPSOLVERS: RTI(st, qp_backend="qpsolvers"),
                RTI_OSQP: RTI(st, qp_backend="osqp"), RTI_TABLE: RTI(table),
                "rti (casadi VM)": RTI(st, compiled=False, qp_backend="qpsolvers"),
                "nmpc (exact H, C)": NMPC(st),
                "nmpc (GN H, C)": NMPC(st, hessian="gauss-newton")}
    if args.c_only:
        variants = {}
    if not args.no_c:
        print(f"C controllers built with CFLAGS = {args.cflags or 'the Makefile default'}")
        variants[C_TABLE] = CController(table, cflags=args.cflags)
        variants[C_QUAD] = CController(st, cflags=args.cflags)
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
    med = {name: np.median(t) for name, t in times.items()}
    if args.c_only:
        _report_c({name: variants[name] for name in (C_TABLE, C_QUAD)}, med)
        return
    pi = np.median(times["pi"])
    print("\nratios of medians (same run):")
    for name, t in times.items():
        print(f"  {name:<36} / pi = {np.median(t) / pi:10.1f}")
    print(f"  nmpc / rti (generated)                 = "
          f"{med['nmpc (exact H, C)'] / med[RTI_QPSOLVERS]:.2f}")
    print(f"  rti VM / rti generated                 = "
          f"{med['rti (casadi VM)'] / med[RTI_QPSOLVERS]:.2f}")
    print(f"  rti osqp persistent / rti qpsolvers    = "
          f"{med[RTI_OSQP] / med[RTI_QPSOLVERS]:.2f}")
    if not args.no_c:
        print(f"  rti table (Python) / rti-c table (wrapper) = "
              f"{med[RTI_TABLE] / med[C_TABLE]:.2f}")
        print(f"  rti osqp (Python) / rti-c quadrature (wrapper) = "
              f"{med[RTI_OSQP] / med[C_QUAD]:.2f}")
        _report_c({name: variants[name] for name in (C_TABLE, C_QUAD)}, med)
    print("\nissue 4 targets (median):")
    for name, target in TARGETS_MS.items():
        m = np.median(times[name])
        print(f"  {name:<36} {m:7.3f} ms  <= {target:g} ms: "
              f"{'met' if m <= target else 'NOT met'}")


def _footprint(controller) -> str:
    """The library's text, data and bss (``size`` of its objects), if ``size`` exists."""
    objects = sorted((controller.library.parent / "build" / "pic").glob("*.o"))
    objects = [o for o in objects if o.name != "tracopt_mpc_clock.o"]
    if not shutil.which("size") or not objects:
        return "size: not available"
    out = subprocess.run(["size", "-t", *map(str, objects)], capture_output=True, text=True)
    text, data, bss = (int(v) for v in out.stdout.splitlines()[-1].split()[:3])
    return f"library text {text} B (code and constant tables), data {data} B, bss {bss} B"


def _report_c(controllers, med_ms):
    """The C controller's own times (measured in C), its memory, and the targets."""
    print("\nexported C controller (time measured in C around tracopt_mpc_step, first step "
          "excluded):")
    for name, c in controllers.items():
        us = np.asarray(c.c_step_us[1:])
        print(f"  {name:<22} C median {np.median(us):7.1f} us  max {us.max():7.1f} us   "
              f"wrapper median {med_ms[name] * 1e3:7.1f} us   "
              f"(wrapper - C: {med_ms[name] * 1e3 - np.median(us):5.1f} us)")
        print(f"  {'':<22} memory: sizeof(tracopt_mpc_mem) = {c.memory_bytes} B; "
              f"{_footprint(c)}")
        if c.set_soil_us:
            print(f"  {'':<22} tracopt_mpc_set_soil: {c.set_soil_us[0]:.1f} us")
        for key, target in TARGETS_C_US.items():
            value = float(np.median(us) if key == "median" else us.max())
            print(f"  {'':<22} {key} {value:7.1f} us <= {target:g} us: "
                  f"{'met' if value <= target else 'NOT met'}")


if __name__ == "__main__":
    main()
