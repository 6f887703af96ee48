"""What the wheel's own signals identify: best fits of the estimators' model to a closed loop.

The tables of docs/mpc.md ("The scenarios and their results", mpc-adaptive-soil-change).
One closed loop of a scenario runs once (the oracle's, or ``--loop NAME``: another
controller's, e.g. adaptive-ekf, whose trajectory after a change is its own); over a
segment of it (one soil), the estimators' model
(:func:`tracopt.mpc.augmented.compact_interval`: two RK4 steps, the prediction
quadrature; the parameters not estimated at the nominal soil's values) is fitted to the
plant's noise-free one-step transitions x_k -> x_k+1 (the applied torque and rail force
known) by ``scipy.optimize.least_squares`` within the estimators' bounds, from several
starts (the nominal soil, the true soil, and ``--starts`` seeded random points in the
bounds; the best fit kept: the least squares is not convex), for several sets of
estimated parameters. Printed per set: the rms of the residuals in units of the sensor
noise (measurement_std), the errors of phi [deg] and K [relative] against the plant's
soil, 2 sigma of phi [deg] and of ln K from the Fisher information J'J at the sensor
noise, the other estimates, and the largest correlation.

The 2 sigma are those of noise-free states (only x_k+1 noisy): a lower bound of what an
estimator that also has to estimate x_k from noisy measurements can reach (Cramér–Rao).
``--windows 1 2 3`` fits the first 1, 2, 3 s of the segment as well: what the data
identify within that time of a change.

    python benchmarks/identifiability_adaptive.py [--problem FILE] [--segment 4 10]
        [--windows 1 2 3] [--loop adaptive-ekf] [--sets 0 5] [--starts 4]
"""

from __future__ import annotations

import argparse
import math
from dataclasses import replace
from pathlib import Path

import numpy as np
from scipy.optimize import least_squares

from tracopt.app.kinds.mpc import build_controllers
from tracopt.app.problems import load_problem
from tracopt.mpc.augmented import compact_interval, from_coordinate
from tracopt.mpc.simulate import simulate

ROOT = Path(__file__).resolve().parents[1]
PHI_K = ("friction_angle", "shear_deformation_modulus")
SETS = (PHI_K, PHI_K + ("cohesion",), PHI_K + ("n",), PHI_K + ("k_phi",),
        PHI_K + ("cohesion", "n"), PHI_K + ("cohesion", "k_phi"),
        PHI_K + ("cohesion", "n", "k_phi"), PHI_K + ("cohesion", "n", "k_phi", "k_c"))


def fit(p, run, names, k0, k1, starts, rng, previous=()):
    """The best fit of ``names`` to the transitions k0 .. k1 - 1 of ``run`` (module notes).

    ``previous``: best fits of other sets ({name: value in coordinates}), further starts
    (a set's fit is then never worse than that of a set it contains).
    Returns (line, {name: coordinate of the fit}).
    """
    X = np.c_[run.speed, run.angular_speed, run.sinkage_ratio * p.settings.dynamics.radius]
    ks = np.arange(k0, k1)
    nominal = p.scenario.soil
    truth = p.scenario.plant_soil(p.scenario.soil_at(k0 * p.settings.dt + 1e-9))
    st = replace(p.estimator, parameters=names, bounds=None, prior_std=None, random_walk=None)
    f = compact_interval(st).map(ks.size)
    soil = np.tile(np.asarray(nominal.parameter_vector(), float), (ks.size, 1)).T
    sig = np.array([st.measurement_std(X[k + 1]) for k in ks]).T
    npar = len(names)

    def model(th):
        xf, _, at = f(X[ks].T, np.tile(th, (ks.size, 1)).T, run.torque[ks],
                      run.external_force[ks], soil)
        return np.asarray(xf), np.asarray(at).reshape(3, ks.size, npar, order="F")

    def res(th):
        return ((X[ks + 1].T - model(th)[0]) / sig).T.ravel()

    def jac(th):
        return -(model(th)[1] / sig[:, :, None]).transpose(1, 0, 2).reshape(-1, npar)

    lo, hi = st.coordinate_bounds
    x0 = [np.clip(st.coordinates(s), lo, hi) for s in (nominal, truth)]
    x0 += [lo + (hi - lo) * rng.uniform(0.1, 0.9, npar) for _ in range(starts)]
    base = dict(zip(names, st.coordinates(nominal)))
    x0 += [np.clip([{**base, **prev}[n] for n in names], lo, hi) for prev in previous
           if set(prev) <= set(names)]
    fits = []
    for x in x0:
        try:
            fits.append(least_squares(res, x, jac=jac, bounds=(lo, hi), xtol=1e-12,
                                      ftol=1e-12, gtol=1e-12))
        except ValueError:  # a start where the model is not finite
            continue
    best = min(fits, key=lambda r: r.cost)
    J = jac(best.x)
    # (J'J)^-1 from the SVD of the column-scaled J (not J'J, whose condition is squared)
    scale = 1.0 / np.linalg.norm(J, axis=0)
    _, sv, vt = np.linalg.svd(J * scale, full_matrices=False)
    cov = (vt.T / sv ** 2) @ vt * np.outer(scale, scale)
    sd = np.sqrt(np.abs(np.diag(cov)))
    corr = np.abs(cov / np.outer(sd, sd) - np.eye(npar)).max()
    vals = [float(from_coordinate(n, t)) for n, t in zip(names, best.x)]
    rms = math.sqrt(2.0 * best.cost / best.fun.size)
    others = ", ".join(f"{n} {v:.4g} ({getattr(truth, n):.4g})"
                       for n, v in zip(names[2:], vals[2:]))
    return (f"rms {rms:6.3f}  phi {vals[0] - truth.friction_angle:+6.2f} deg  "
            f"K {vals[1] / truth.shear_deformation_modulus - 1:+7.1%}  "
            f"2sd phi {math.degrees(2 * sd[0]):5.2f} deg  2sd lnK {2 * sd[1]:5.3f}  "
            f"max|corr| {corr:.3f}  {others}"), dict(zip(names, best.x))


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--problem", default=str(ROOT / "problems" / "mpc-adaptive-soil-change.toml"))
    ap.add_argument("--segment", type=float, nargs=2, default=(4.0, 10.0))
    ap.add_argument("--windows", type=float, nargs="*", default=(),
                    help="also fit the first W seconds of the segment")
    ap.add_argument("--loop", default="oracle", help="the controller whose closed loop is fitted")
    ap.add_argument("--sets", type=int, nargs="*", default=None,
                    help="indices into SETS (default all)")
    ap.add_argument("--starts", type=int, default=4, help="random starts besides nominal/truth")
    args = ap.parse_args()
    p = load_problem(args.problem)
    (ctrl,) = build_controllers(replace(p, controllers=(args.loop,)))
    run = simulate(ctrl, p.scenario)
    dt = p.settings.dt
    k0, k1 = round(args.segment[0] / dt), round(args.segment[1] / dt)
    truth = p.scenario.plant_soil(p.scenario.soil_at(args.segment[0] + 1e-9))
    ks = np.arange(k0, k1)
    print(f"{args.problem}: the {args.loop} loop, segment {args.segment[0]:g}-"
          f"{args.segment[1]:g} s on {truth.name}, nominal {p.scenario.soil.name}; h/r "
          f"{run.sinkage_ratio[ks].min():.3f}-{run.sinkage_ratio[ks].max():.3f}, slip "
          f"{run.slip[ks].min():.2f}-{run.slip[ks].max():.2f}")
    sets = SETS if args.sets is None else [SETS[i] for i in args.sets]
    spans = [(k0, k1)] + [(k0, min(k1, k0 + round(w / dt))) for w in args.windows]
    for a, b in spans:
        print(f"-- {a * dt:g}-{b * dt:g} s")
        found = []
        for names in sorted(sets, key=len):
            line, best = fit(p, run, names, a, b, args.starts, np.random.default_rng(1), found)
            found.append(best)
            print(f"{' '.join(names):<66} {line}", flush=True)


if __name__ == "__main__":
    main()
