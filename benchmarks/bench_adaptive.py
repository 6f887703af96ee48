"""Per-step time of the online estimators (MHE, EKF), against baselines run in the same process.

The closed loop of the MPC told the true soil ("oracle") runs once on a scenario of
issue 15 (default problems/mpc-adaptive-wrong-soil.toml, ``--steps`` steps); its noisy
measurements (the scenario's seeded sensor noise), torques and rail forces are
replayed through each estimator variant: MHE (one Gauss-Newton step a sample,
generated C model) at horizons N = 10, 20, 30, and the EKF. The time of each update
(time.perf_counter around ``update`` only) is recorded; printed are the median and the
max over the updates after the window is full (the first N samples excluded for the
MHE, the first one for the EKF), the failures, and the ratios against two baselines
measured in this process: the PI slip controller's step on the same states, and the
oracle NMPC's step (IPOPT) of the recorded loop. The load average is printed before
and after (the machine may be shared). Issue 15's targets: MHE median <= 5 ms at a
horizon >= 10 samples, EKF median <= 0.2 ms.

Replayed back to back, the estimators run with hot caches; in a closed loop each
update follows an IPOPT solve and a plant step, and pays cold caches (the EKF step
took 3-5 times its replayed time there before its step became one compiled call of
small code, docs/mpc.md). So the script also runs the closed loops of
"adaptive-ekf" and "pi" and prints the EKF's in-loop update time (the
``estimator_time_ms`` of ``tracopt run --json``) against the PI's in-loop step.

    python benchmarks/bench_adaptive.py [--problem FILE] [--steps 100]

``--prediction-cost`` instead times the oracle's NMPC step with the problem's
prediction (the wrong-soil file: 4 RK4 steps an interval, ``slip_smoothing`` 0.01)
against the former one (1 RK4 step, the kink, generated structured functions) in the
same process, two closed loops of each, alternated, and prints the medians (ms, IPOPT
iterations, ms an iteration), the failures and the ratios new / former.
"""

from __future__ import annotations

import argparse
import os
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from tracopt.app.kinds.mpc import build_controllers
from tracopt.app.problems import load_problem
from tracopt.mpc import SlipPI, simulate
from tracopt.mpc.ekf import ExtendedKalmanFilter
from tracopt.mpc.mhe import MovingHorizonEstimator

ROOT = Path(__file__).resolve().parents[1]
TARGETS_MS = {"mhe": 5.0, "ekf": 0.2}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--problem", default=str(ROOT / "problems" / "mpc-adaptive-wrong-soil.toml"))
    ap.add_argument("--steps", type=int, default=100)
    ap.add_argument("--prediction-cost", action="store_true")
    args = ap.parse_args()
    p = load_problem(args.problem)
    st = p.settings
    sc = replace(p.scenario, duration=args.steps * st.dt)
    if args.prediction_cost:
        return prediction_cost(p, sc)
    (oracle,) = build_controllers(replace(p, controllers=("oracle",), scenario=sc))
    print("load average (1, 5, 15 min) before: %.2f %.2f %.2f" % os.getloadavg())
    run = simulate(oracle, sc)
    X = np.c_[run.speed, run.angular_speed, run.sinkage_ratio * st.dynamics.radius]
    rng = np.random.default_rng(sc.seed)
    Y = [sc.measure(X[k], rng) for k in range(run.torque.size)]  # the loop's sensors
    nominal = sc.soil
    mhe = p.estimator_for("mhe")  # the problem's [controller.estimator.mhe], if any
    variants = {f"mhe N={n}": (MovingHorizonEstimator, replace(mhe, horizon=n), n)
                for n in (10, 20, 30)}
    variants["ekf"] = (ExtendedKalmanFilter, p.estimator_for("ekf"), 1)
    results = {}
    for name, (cls, est_settings, skip) in variants.items():
        est = cls(est_settings, nominal)
        est.update(Y[0])  # compiles (once per machine) and starts
        est.reset()
        times, fails = [], 0
        e = est.update(Y[0])
        for k in range(1, len(Y)):
            e = est.update(Y[k], run.torque[k - 1], run.external_force[k - 1])
            times.append(e.elapsed)
            fails += not e.success
        t = np.array(times[skip:]) * 1e3
        results[name] = t
        print(f"{name:<10} median {np.median(t):8.3f} ms   max {t.max():8.3f} ms   "
              f"updates {t.size:4d}   failures {fails}")
    pi = SlipPI(st, p.pi[0], p.pi[1], p.pi[2])
    pi_t = []
    for k in range(run.torque.size):
        t0 = time.perf_counter()
        pi.step(Y[k], run.torque[k - 1] if k else 0.0, sc.speed_reference, 0.0, None, 0.0)
        pi_t.append(time.perf_counter() - t0)
    pi_ms = np.array(pi_t[1:]) * 1e3
    nmpc_ms = run.solve_time[1:] * 1e3
    print(f"{'pi':<10} median {np.median(pi_ms):8.3f} ms   max {pi_ms.max():8.3f} ms")
    print(f"{'nmpc':<10} median {np.median(nmpc_ms):8.3f} ms   max {nmpc_ms.max():8.3f} ms"
          "   (the oracle's IPOPT steps of the recorded loop)")
    loops = {c.name: simulate(c, sc) for c in
             build_controllers(replace(p, controllers=("adaptive-ekf", "pi"), scenario=sc))}
    ekf_loop_ms = loops["adaptive-ekf"].estimation.estimator_time[1:] * 1e3
    pi_loop_ms = loops["pi"].solve_time[1:] * 1e3
    print(f"{'ekf loop':<10} median {np.median(ekf_loop_ms):8.3f} ms   max "
          f"{ekf_loop_ms.max():8.3f} ms   (in the adaptive-ekf closed loop)")
    print(f"{'pi loop':<10} median {np.median(pi_loop_ms):8.3f} ms   max "
          f"{pi_loop_ms.max():8.3f} ms   (in the pi closed loop)")
    results["ekf loop"] = ekf_loop_ms
    print("load average (1, 5, 15 min) after:  %.2f %.2f %.2f" % os.getloadavg())
    print(f"\nin-loop ekf / in-loop pi = {np.median(ekf_loop_ms) / np.median(pi_loop_ms):.2f}")
    print("ratios of medians (same run):")
    for name, t in results.items():
        print(f"  {name:<10} / pi = {np.median(t) / np.median(pi_ms):7.2f}   "
              f"/ nmpc = {np.median(t) / np.median(nmpc_ms):6.3f}")
    print("\ntargets (issue 15):")
    for name, t in results.items():
        target = TARGETS_MS["ekf" if name.startswith("ekf") else "mhe"]
        verdict = "met" if np.median(t) <= target else "NOT met"
        print(f"  {name:<10} median {np.median(t):.3f} ms <= {target} ms: {verdict}")


def prediction_cost(p, sc, repeat: int = 2):
    """The oracle NMPC's step: the problem's prediction against the former one (module notes)."""
    from tracopt.mpc.adaptive import Oracle

    variants = {"problem's": p.settings,
                "former": replace(p.settings, substeps=1, slip_smoothing=0.0)}
    print("load average (1, 5, 15 min) before: %.2f %.2f %.2f" % os.getloadavg())
    stats = {name: ([], [], 0) for name in variants}
    for _ in range(repeat):
        for name, st in variants.items():
            ctrl = Oracle(st)
            its = []
            step = ctrl.step

            def counted(*a, _step=step, _its=its, **kw):
                res = _step(*a, **kw)
                _its.append(res.iterations)
                return res

            ctrl.step = counted
            run = simulate(ctrl, sc)
            ms, it, fails = stats[name]
            stats[name] = (ms + list(run.solve_time[1:] * 1e3), it + its[1:], fails + run.failures)
    print("load average (1, 5, 15 min) after:  %.2f %.2f %.2f" % os.getloadavg())
    med = {}
    for name, (ms, it, fails) in stats.items():
        ms, it = np.array(ms), np.array(it)
        med[name] = (np.median(ms), np.median(it), np.median(ms / np.maximum(it, 1)))
        print(f"{name:<10} substeps {variants[name].substeps} slip_smoothing "
              f"{variants[name].slip_smoothing:g}: median {med[name][0]:8.2f} ms  max "
              f"{ms.max():8.2f} ms  iterations median {med[name][1]:.0f} max {it.max()}  "
              f"ms an iteration {med[name][2]:.2f}  failures {fails} of {repeat * sc.duration / 0.1:.0f}")
    a, b = med["problem's"], med["former"]
    print(f"ratios problem's / former (same run): step {a[0] / b[0]:.2f}, iterations "
          f"{a[1] / b[1]:.2f}, ms an iteration {a[2] / b[2]:.2f}")


if __name__ == "__main__":
    main()
