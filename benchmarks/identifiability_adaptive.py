"""What the wheel's own signals identify: best fits of the estimators' model to a closed loop.

The table of docs/mpc.md ("The scenarios and their results", mpc-adaptive-soil-change).
The oracle's closed loop of a scenario runs once; over a segment of it (one soil), the
estimators' model (:func:`tracopt.mpc.augmented.compact_interval`: two RK4 steps, the
prediction quadrature; the parameters not estimated at the nominal soil's values) is
fitted to the plant's noise-free one-step transitions x_k -> x_k+1 (the applied torque
and rail force known) by ``scipy.optimize.least_squares`` within the estimators'
bounds, from the nominal and from the true soil (the better fit kept), for several
sets of estimated parameters. Printed per set: the rms of the residuals in units of
the sensor noise (measurement_std), the errors of phi [deg] and K [relative] against
the plant's soil, 2 sigma of phi [deg] and of ln K from the Fisher information J'J at
the sensor noise, the other estimates, and the largest correlation.

    python benchmarks/identifiability_adaptive.py [--problem FILE] [--segment 4 10]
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
SETS = (("friction_angle", "shear_deformation_modulus"),
        ("friction_angle", "shear_deformation_modulus", "cohesion"),
        ("friction_angle", "shear_deformation_modulus", "n"),
        ("friction_angle", "shear_deformation_modulus", "k_phi"),
        ("friction_angle", "shear_deformation_modulus", "cohesion", "n"),
        ("friction_angle", "shear_deformation_modulus", "cohesion", "k_phi"),
        ("friction_angle", "shear_deformation_modulus", "cohesion", "n", "k_phi", "k_c"))


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--problem", default=str(ROOT / "problems" / "mpc-adaptive-soil-change.toml"))
    ap.add_argument("--segment", type=float, nargs=2, default=(4.0, 10.0))
    args = ap.parse_args()
    p = load_problem(args.problem)
    (oracle,) = build_controllers(replace(p, controllers=("oracle",)))
    run = simulate(oracle, p.scenario)
    X = np.c_[run.speed, run.angular_speed, run.sinkage_ratio * p.settings.dynamics.radius]
    ks = np.arange(round(args.segment[0] / p.settings.dt), round(args.segment[1] / p.settings.dt))
    truth = p.scenario.plant_soil(p.scenario.soil_at(args.segment[0] + 1e-9))
    nominal = p.scenario.soil
    print(f"{args.problem}: segment {args.segment[0]:g}-{args.segment[1]:g} s on "
          f"{truth.name}, nominal {nominal.name}; h/r {run.sinkage_ratio[ks].min():.3f}-"
          f"{run.sinkage_ratio[ks].max():.3f}, slip {run.slip[ks].min():.2f}-"
          f"{run.slip[ks].max():.2f}")
    for names in SETS:
        st = replace(p.estimator, parameters=names, bounds=None, prior_std=None,
                     random_walk=None)
        f = compact_interval(st).map(ks.size)
        soil = np.tile(np.asarray(nominal.parameter_vector(), float), (ks.size, 1)).T
        sig = np.array([st.measurement_std(X[k + 1]) for k in ks]).T
        npar = len(names)

        def model(th, f=f, soil=soil, n=npar):
            xf, _, at = f(X[ks].T, np.tile(th, (ks.size, 1)).T, run.torque[ks],
                          run.external_force[ks], soil)
            return np.asarray(xf), np.asarray(at).reshape(3, ks.size, n, order="F")

        def res(th, model=model, sig=sig):
            return ((X[ks + 1].T - model(th)[0]) / sig).T.ravel()

        def jac(th, model=model, sig=sig, n=npar):
            return -(model(th)[1] / sig[:, :, None]).transpose(1, 0, 2).reshape(-1, n)

        lo, hi = st.coordinate_bounds
        fits = [least_squares(res, np.clip(st.coordinates(s), lo, hi), jac=jac,
                              bounds=(lo, hi), xtol=1e-12, ftol=1e-12, gtol=1e-12)
                for s in (nominal, truth)]
        best = min(fits, key=lambda r: r.cost)
        J = jac(best.x)
        cov = np.linalg.pinv(J.T @ J)
        sd = np.sqrt(np.diag(cov))
        corr = np.abs(cov / np.outer(sd, sd) - np.eye(len(names))).max()
        vals = [float(from_coordinate(n, t)) for n, t in zip(names, best.x)]
        rms = math.sqrt(2.0 * best.cost / best.fun.size)
        others = ", ".join(f"{n} {v:.4g} ({getattr(truth, n):.4g})"
                           for n, v in zip(names[2:], vals[2:]))
        print(f"{' '.join(names):<70} rms {rms:6.3f}  phi {vals[0] - truth.friction_angle:+6.2f} "
              f"deg  K {vals[1] / truth.shear_deformation_modulus - 1:+7.1%}  "
              f"2sd phi {math.degrees(2 * sd[0]):4.2f} deg  2sd lnK {2 * sd[1]:5.3f}  "
              f"max|corr| {corr:.3f}  {others}")


if __name__ == "__main__":
    main()
