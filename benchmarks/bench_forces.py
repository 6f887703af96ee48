"""Throughput of the model against a plain scipy.integrate.quad baseline, in one run.

    python benchmarks/bench_forces.py [--states N]

Prints states/s on one core (the compiled CasADi path is single-threaded; times are
the process's CPU time, time.process_time, so that other jobs sharing the machine
slow the count less than wall time would; pass --wall for wall time) for
driving, braking and mixed slips, load-balanced points/s, the same for the quad
baseline, their ratios, and the accuracy of both against the independent reference
of tests/reference.py on a sample. Not a test: timings are never asserted.
"""

import argparse
import os
import sys
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
sys.path.insert(0, os.path.join(HERE, "..", "tests"))

from quad_baseline import forces as quad_forces
from reference import reference_forces

import tracopt

CLOCK = time.process_time


def _rate(fn, n, repeat=3):
    best = np.inf
    for _ in range(repeat):
        t = CLOCK()
        fn()
        best = min(best, CLOCK() - t)
    return n / best


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--states", type=int, default=200_000)
    ap.add_argument("--baseline-states", type=int, default=300)
    ap.add_argument("--accuracy-states", type=int, default=200)
    ap.add_argument("--wall", action="store_true", help="time with wall clock instead of CPU time")
    args = ap.parse_args()
    global CLOCK
    if args.wall:
        CLOCK = time.perf_counter
    wheel, soil = tracopt.Wheel(0.1, 0.1), tracopt.soils.get("dry-sand")
    p = (soil.n, soil.k_c, soil.k_phi, soil.cohesion, soil.friction_angle,
         soil.shear_deformation_modulus, soil.c1, soil.c2)
    rng = np.random.default_rng(0)
    n = args.states
    h = rng.uniform(0.005, 0.95, n) * wheel.radius
    slips = {"driving": rng.uniform(0, 1, n), "braking": rng.uniform(-1, 0, n),
             "mixed": rng.uniform(-1, 1, n)}
    tracopt.wheel_forces(wheel, soil, h[:2], slips["mixed"][:2])  # build/load compiled code
    print(f"tracopt {tracopt.__version__}, {n} states, dry sand, r = b = 0.1 m")
    rates = {}
    for name, s in slips.items():
        rates[name] = _rate(lambda s=s: tracopt.wheel_forces(wheel, soil, h, s), n)
    m = min(n, 50_000)
    loads = rng.uniform(5, 150, m)
    tracopt.sinkage_for_load(wheel, soil, loads[:2], slips["mixed"][:2])
    rates["load"] = _rate(lambda: tracopt.sinkage_for_load(wheel, soil, loads,
                                                            slips["driving"][:m]), m)
    rates["load_mixed"] = _rate(lambda: tracopt.sinkage_for_load(wheel, soil, loads,
                                                                  slips["mixed"][:m]), m)
    nb = args.baseline_states
    base = {}
    for name in ("driving", "braking", "mixed"):
        s = slips[name][:nb]
        base[name] = _rate(lambda s=s: [quad_forces(wheel.radius, wheel.width, *p, hh, ss)
                                        for hh, ss in zip(h[:nb], s)], nb, repeat=1)

    print(f"{'slips':10s} {'tracopt states/s':>18s} {'quad states/s':>15s} {'ratio':>8s}")
    for name in ("driving", "braking", "mixed"):
        print(f"{name:10s} {rates[name]:18.0f} {base[name]:15.0f} {rates[name] / base[name]:8.0f}")
    print(f"{'load bal.':10s} {rates['load']:18.0f} {'':15s} "
          f"{rates['load'] / base['driving']:8.0f}  (driving slips; points/s; ratio "
          "against quad forces/s)")
    print(f"{'load bal.':10s} {rates['load_mixed']:18.0f} {'':15s} "
          f"{rates['load_mixed'] / base['mixed']:8.0f}  (mixed slips)")
    print("targets (issue 2): 1,000,000 states/s/core, 100,000 load-balanced points/s/core")

    na = args.accuracy_states
    s = slips["mixed"][:na]
    ours = tracopt.wheel_forces(wheel, soil, h[:na], s)
    err_t, err_q = 0.0, 0.0
    for i in range(na):
        ref = reference_forces(wheel.radius, wheel.width, *p, h[i], s[i])
        q = quad_forces(wheel.radius, wheel.width, *p, h[i], s[i])
        fz = abs(ref.vertical_force)
        e_t = max(abs(ours.drawbar_pull[i] - ref.drawbar_pull) / fz,
                  abs(ours.vertical_force[i] - ref.vertical_force) / fz,
                  abs(ours.torque[i] - ref.torque) / ref.abs_torque_scale)
        e_q = max(abs(q[0] - ref.drawbar_pull) / fz, abs(q[1] - ref.vertical_force) / fz,
                  abs(q[2] - ref.torque) / ref.abs_torque_scale)
        err_t, err_q = max(err_t, e_t), max(err_q, e_q)
    print(f"max relative error against tests/reference.py on {na} mixed states: "
          f"tracopt {err_t:.1e}, quad baseline {err_q:.1e}")


if __name__ == "__main__":
    main()
