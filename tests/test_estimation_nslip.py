"""Validation of the fit on data from the independent reference with a slip-dependent
sinkage exponent n(s) (issue 13): recovery within the intervals, coverage, and the
lack-of-fit warning of a model without n(s).

The data of problems/data/rig-nslip.csv were made by examples/make_nslip_rig_data.py from
tests/reference.py (which shares no code with tracopt): a smooth wheel r = 0.058 m,
b = 0.05 m under 20 N, 9 slips over [-1, 0.9], three repeats, noise 0.34 N on DP and
0.6 mm on the sinkage.
"""

from __future__ import annotations

import functools
from pathlib import Path

import numpy as np
import pytest
from reference import reference_forces
from scipy.optimize import brentq

import tracopt
from tracopt.app.problems import load_problem
from tracopt.app.runner import solve
from tracopt.estimation import fit_soil, read_rig_data, rig_data

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT / "problems" / "data" / "rig-nslip.csv"
WHEEL = tracopt.Wheel(0.058, 0.05)
LOAD = 20.0
#: the truth of examples/make_nslip_rig_data.py (SI, friction angle in deg)
TRUTH = tracopt.Soil(n=0.8, k_c=900.0, k_phi=3.0e6, cohesion=200.0, friction_angle=29.0,
                     shear_deformation_modulus=0.008, n_slip_driving=0.3, n_slip_braking=0.8)
SLIPS = np.array([-1.0, -0.75, -0.5, -0.25, 0.0, 0.2, 0.4, 0.6, 0.9])
FITTED = ["friction_angle", "shear_deformation_modulus", "k_phi", "n", "n_slip_driving",
          "n_slip_braking"]
START = tracopt.soils.get("dry-sand").replace(friction_angle=33.0, shear_deformation_modulus=0.015,
                                              cohesion=200.0, k_phi=2.0e6, n=1.0)


@pytest.mark.slow
def test_bundled_data_file_is_what_the_script_writes(tmp_path):
    """The data file is reproducible from the script (independent reference, fixed seed)."""
    import subprocess
    import sys

    out = tmp_path / "rig.csv"
    done = subprocess.run([sys.executable, str(ROOT / "examples" / "make_nslip_rig_data.py"),
                           str(out)], capture_output=True, text=True, timeout=600, check=False)
    assert done.returncode == 0, done.stderr
    assert out.read_text() == DATA.read_text()


def _assert_recovered(fit):
    assert fit.converged and fit.identifiable
    for p in FITTED:
        lo, hi = fit.interval[p]
        assert lo <= getattr(TRUTH, p) <= hi, (p, fit.estimate[p], (lo, hi))
    # the right model: no lack of fit, residuals at the scatter of the repeated runs
    lof = fit.lack_of_fit
    assert lof.available and lof.p_value > 0.05
    assert all(q.ratio < 1.5 for q in lof.quantities)
    assert not [w for w in fit.warnings if "lack of fit" in w or "times the" in w]


def test_recovery_of_the_truth_within_the_intervals():
    data = read_rig_data(DATA, radius=WHEEL.radius)
    _assert_recovered(fit_soil(data, WHEEL, START, FITTED, sinkage="load", starts=1))


@pytest.mark.slow
def test_bundled_problem_recovers_the_truth_within_its_intervals():
    res = solve(load_problem(ROOT / "problems" / "fit-nslip.toml"))
    _assert_recovered(res.data["fit"])
    assert "lack of fit against the repeated runs" in res.text


def test_wrong_model_without_slip_exponent_fires_lack_of_fit():
    """The same data fitted with a constant exponent: the model cannot make the wheel sink
    to h/r = 0.8 when locked and 0.07 at zero slip; the test must say so."""
    data = read_rig_data(DATA, radius=WHEEL.radius)
    fit = fit_soil(data, WHEEL, START, FITTED[:4], sinkage="load", starts=1,
                   intervals="wald")
    assert fit.lack_of_fit.p_value < 1e-6
    assert any(w.startswith("lack of fit") for w in fit.warnings)
    assert fit.lack_of_fit.of("sinkage").ratio > 5  # rms of h many times its scatter
    assert any("sinkage: the residual rms" in w for w in fit.warnings)


@functools.cache
def _truth_rows():
    """Sinkage and DP of the truth at SLIPS, from the reference and its own root finder."""
    def fz(h, s):
        return _reference(h, s).vertical_force - LOAD

    h, dp = [], []
    for s in SLIPS:
        grid = np.linspace(0.002, 0.98, 120) * WHEEL.radius
        vals = np.array([fz(x, s) for x in grid])
        i = int(np.argmax(vals >= 0))
        root = brentq(fz, grid[i - 1], grid[i], args=(s,), xtol=1e-15, rtol=1e-14)
        h.append(root)
        dp.append(_reference(root, s).drawbar_pull)
    return np.array(h), np.array(dp)


def _reference(h, s):
    t = TRUTH
    return reference_forces(WHEEL.radius, WHEEL.width, t.n, t.k_c, t.k_phi, t.cohesion,
                            t.friction_angle, t.shear_deformation_modulus, t.c1, t.c2, h, s,
                            n_slip_driving=t.n_slip_driving, n_slip_braking=t.n_slip_braking)


def _noisy(seed):
    h, dp = _truth_rows()
    rng = np.random.default_rng(seed)
    s = np.repeat(SLIPS, 3)
    return rig_data(s, np.repeat(dp, 3) + rng.normal(0, 0.34, s.size),
                    sinkage=np.repeat(h, 3) + rng.normal(0, 6e-4, s.size),
                    load=np.full(s.size, LOAD))


@pytest.mark.slow
def test_coverage_of_intervals_with_slip_exponent_over_seeds():
    """40 noisy copies of the reference data: the 95 % intervals of the six parameters
    cover the truth, the lack-of-fit test holds its level, the scatter of the estimates
    matches the standard errors."""
    inside, est, se, pvals = [], [], [], []
    for seed in range(40):
        fit = fit_soil(_noisy(seed), WHEEL, TRUTH.replace(friction_angle=31.0, n=0.9),
                       FITTED, sinkage="load", starts=1, intervals="wald")
        assert fit.converged
        inside += [fit.interval[p][0] <= getattr(TRUTH, p) <= fit.interval[p][1]
                   for p in FITTED]
        est.append([fit.estimate[p] for p in FITTED])
        se.append([fit.standard_error[p] for p in FITTED])
        pvals.append(fit.lack_of_fit.p_value)
    inside, est, se, pvals = map(np.array, (inside, est, se, pvals))
    ratio = np.std(est, axis=0, ddof=1) / se.mean(axis=0)
    print(f"\nn(s) data: coverage {inside.mean():.3f} over {inside.size} intervals; "
          f"std of estimates / mean se {np.round(ratio, 2)}; lack-of-fit p < 0.05 in "
          f"{(pvals < 0.05).sum()} of 40")
    # binomial sd of the coverage of 240 intervals at 0.95: 0.014; the intervals of one
    # fit are correlated, so 0.88 is a generous 5 sd
    assert inside.mean() >= 0.88
    # a right model fails the 5 % test in 2 of 40 on average; 7 or more has p < 0.01
    assert (pvals < 0.05).sum() <= 6
    np.testing.assert_allclose(ratio, 1.0, rtol=0.4)
