"""Diagnostics that tell the truth (issue 13): the lack-of-fit test, profile intervals,
bounds, physical consistency, sinkage modes out of place, honest noise, clear failures."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from scipy import stats

import tracopt
import tracopt.estimation.nlp as nlp_module
from tracopt.common.errors import InputError
from tracopt.estimation import FitError, fit_soil, read_rig_data, rig_data
from tracopt.estimation.replicates import lack_of_fit, replicate_groups
from tracopt.estimation.residuals import weighted_residuals
from tracopt.estimation.setup import fit_setup
from tracopt.estimation.stats import chi2_sf, f_sf, t_quantile

ROOT = Path(__file__).resolve().parents[1]
NSLIP = ROOT / "problems" / "data" / "rig-nslip.csv"
WHEEL = tracopt.Wheel(0.1, 0.1)
DRY = tracopt.soils.get("dry-sand")
SMALL = tracopt.Wheel(0.058, 0.05)
# the start a new user would take on the n(s) data (issue 13): dry sand, phi = 33 deg
NEW_USER = DRY.replace(friction_angle=33.0, shear_deformation_modulus=0.015, cohesion=200.0,
                       k_phi=2.0e6, n=1.0)


def _replicated(seed=0, sigma=0.3, slips=(0.1, 0.3, 0.5, 0.7, 0.9), repeats=3, soil=DRY,
                h=0.02):
    rng = np.random.default_rng(seed)
    s = np.repeat(slips, repeats)
    dp = tracopt.wheel_forces(WHEEL, soil, h, s).drawbar_pull + rng.normal(0, sigma, s.size)
    return rig_data(s, dp, sinkage=np.full(s.size, h))


# --------------------------------------------------------------------- distributions
def test_f_and_chi_square_tails_against_scipy():
    # independent implementations (scipy's cephes) to 1e-12 relative
    for d1 in (1, 2, 3.5, 12, 40):
        for d2 in (1, 2, 7, 18, 200):
            for f in (1e-3, 0.5, 1.0, 3.0, 30.0):
                assert f_sf(f, d1, d2) == pytest.approx(stats.f.sf(f, d1, d2), rel=1e-12)
    for dof in (1, 2, 5, 17.5, 48, 300):
        for x in (1e-3, 0.7, 3.0, 20.0, 90.0, 500.0):
            assert chi2_sf(x, dof) == pytest.approx(stats.chi2.sf(x, dof), rel=1e-12,
                                                    abs=1e-300)


# --------------------------------------------------------------------- lack of fit
def test_lack_of_fit_matches_the_textbook_straight_line_test():
    """Straight line through replicated points of a curve: SS_pe, SS_lof and F by hand
    (Draper & Smith, Sec. 2.1) against lack_of_fit on the least-squares residuals."""
    rng = np.random.default_rng(7)
    x = np.repeat(np.linspace(0.0, 1.0, 6), 3)
    y = 1.0 + 2.0 * x + 1.5 * x ** 2 + rng.normal(0, 0.1, x.size)
    X = np.c_[np.ones_like(x), x]
    r = X @ np.linalg.lstsq(X, y, rcond=None)[0] - y
    groups = replicate_groups(x)
    assert groups.max() == 5
    ss_pe = sum(((y[groups == g] - y[groups == g].mean()) ** 2).sum() for g in range(6))
    ss_lof = float(r @ r) - ss_pe
    f = (ss_lof / (6 - 2)) / (ss_pe / (18 - 6))
    lof = lack_of_fit(["y"], {"y": r}, {"y": groups}, k=2)
    assert lof.f == pytest.approx(f, rel=1e-12)
    assert (lof.dof_lof, lof.dof_pe) == (4, 12)
    assert lof.p_value == pytest.approx(stats.f.sf(f, 4, 12), rel=1e-10)
    assert lof.p_value < 1e-3  # the curvature is far beyond the noise


def test_fit_reports_lack_of_fit_of_its_own_residuals():
    data = _replicated(seed=3)
    fit = fit_soil(data, WHEEL, DRY.replace(friction_angle=33.0), "friction_angle", starts=1)
    lof = fit.lack_of_fit
    r, g = fit.residuals["drawbar_pull"], fit.groups
    ss_pe = sum(((r[g == k] - r[g == k].mean()) ** 2).sum() for k in np.unique(g))
    f = ((r @ r - ss_pe) / (5 - 1)) / (ss_pe / 10)
    assert lof.f == pytest.approx(f, rel=1e-9) and lof.dof_pe == 10
    # the data come from the fitted model: no lack of fit, no warning
    assert lof.p_value > 0.01 and not [w for w in fit.warnings if "lack of fit" in w]


def test_stated_noise_too_small_is_reported():
    """Noise stated at a tenth of the truth, no replicates: the chi-square test says so."""
    data = _replicated(seed=1, repeats=1, slips=np.linspace(0.1, 0.9, 9))
    fit = fit_soil(data, WHEEL, DRY.replace(friction_angle=33.0), "friction_angle",
                   noise={"drawbar_pull": 0.03}, starts=1)
    assert not fit.lack_of_fit.available
    assert any("times the stated noise" in w for w in fit.warnings)
    ok = fit_soil(data, WHEEL, DRY.replace(friction_angle=33.0), "friction_angle",
                  noise={"drawbar_pull": 0.3}, starts=1)
    assert not any("stated noise" in w for w in ok.warnings)


# --------------------------------------------------------------------- profile intervals
def test_profile_interval_against_a_brute_force_scan():
    """One parameter: the profile ends are where S(phi) = S^ (1 + t^2 / dof), found here
    by a dense scan of the weighted residuals and bisection."""
    data = _replicated(seed=5, sigma=0.4)
    start = DRY.replace(friction_angle=33.0)
    fit = fit_soil(data, WHEEL, start, "friction_angle", noise={"drawbar_pull": 0.4},
                   starts=1)
    assert fit.interval_method == "profile"
    setup = fit_setup(data, WHEEL, start, "friction_angle")
    noise = {"drawbar_pull": 0.4}

    def s_of(phi):
        r = weighted_residuals(setup, np.array([phi / 10.0]), noise).residuals
        return float(r @ r)

    s_hat = s_of(fit.estimate["friction_angle"])
    level = s_hat * (1 + t_quantile(0.975, fit.dof) ** 2 / fit.dof)
    grid = np.linspace(fit.estimate["friction_angle"] - 5, fit.estimate["friction_angle"] + 5,
                       201)
    vals = np.array([s_of(x) for x in grid]) - level
    ends = []
    for i in np.flatnonzero(np.diff(np.sign(vals))):
        a, b = grid[i], grid[i + 1]
        for _ in range(50):
            m = 0.5 * (a + b)
            a, b = (m, b) if (s_of(m) - level) * vals[i] > 0 else (a, m)
        ends.append(0.5 * (a + b))
    assert len(ends) == 2
    # the Illinois refinement stops at 1e-3 of its bracket: ~1e-3 deg here
    np.testing.assert_allclose(fit.interval["friction_angle"], ends, atol=5e-3)
    # and it differs from the linearised interval (the model is not linear in phi)
    assert fit.interval["friction_angle"] != pytest.approx(fit.wald_interval["friction_angle"],
                                                          abs=1e-6)


# --------------------------------------------------------------------- bounds
def test_new_user_full_range_measured_sinkage_is_not_identified():
    """Issue 13: measured sinkage, phi and K over s in [-1, 0.9] went to their bounds with
    Solve_Succeeded and identifiable=True. Now: not identifiable, no linearised interval
    at a bound, open profile intervals, and the misfit is reported."""
    data = read_rig_data(NSLIP, radius=SMALL.radius)
    fit = fit_soil(data, SMALL, NEW_USER, ["friction_angle", "shear_deformation_modulus"],
                   starts=2)
    assert not fit.identifiable
    text = " | ".join(fit.warnings)
    assert "is at its bound" in text and "lack of fit" in text
    assert "cannot pull where the data pull" in text
    assert "fitted soil carries Fz" in text
    for p in fit.parameters:
        assert all(math.isnan(x) for x in fit.wald_interval[p])  # at a bound: none
        lo, hi = fit.interval[p]
        assert fit.bounds[p][0] <= lo <= hi <= fit.bounds[p][1]  # never beyond the box
        assert "open" in fit.interval_notes[p]
    assert fit.interval["friction_angle"][0] > 0  # never a negative friction angle


@pytest.mark.parametrize("method", ["wald", pytest.param("profile", marks=pytest.mark.slow)])
def test_cohesion_added_gives_no_overflow_and_no_interval_past_a_physical_limit(method):
    """Issue 13: adding cohesion raised OverflowError (math.exp of a log-scale interval)."""
    data = read_rig_data(NSLIP, radius=SMALL.radius)
    params = ["friction_angle", "shear_deformation_modulus", "cohesion"]
    fit = fit_soil(data, SMALL, NEW_USER, params, starts=2, intervals=method)
    assert not fit.identifiable
    for p in params:
        lo, hi = fit.interval[p]
        assert math.isnan(lo) or lo >= 0.0  # phi > 0, K > 0, c >= 0


def test_wald_interval_is_cut_at_a_physical_limit_and_never_overflows():
    """A linearised interval of c = 300 Pa with se 400 Pa would reach c < 0: cut at 0,
    with a note; a log-scale interval of K with se_ln = 400 is [0, inf], not an error."""
    from tracopt.estimation.covariance import gauss_newton_covariance
    from tracopt.estimation.intervals import wald_intervals

    J = np.array([[1 / 0.4, 0.0], [0.0, 1 / 400.0], [0.0, 0.0], [0.0, 0.0]])
    cov = gauss_newton_covariance(J, [1.0, -1.0, 1.0, -1.0])  # s^2 = 2
    z = np.array([0.3, math.log(0.01)])  # cohesion 300 Pa (z = c / 1000), ln K
    w = wald_intervals(("cohesion", "shear_deformation_modulus"), z,
                       {"cohesion": 300.0, "shear_deformation_modulus": 0.01}, cov,
                       physical={"cohesion": (0.0, math.inf),
                                 "shear_deformation_modulus": (0.0, math.inf)})
    assert w.interval["cohesion"][0] == 0.0 and w.interval["cohesion"][1] > 300.0
    assert "physical limit" in w.notes["cohesion"]
    assert w.interval["shear_deformation_modulus"] == (0.0, math.inf)


def test_load_mode_with_n_free_does_not_abort():
    """Issue 13: the load balance with n free aborted with 'load cannot be carried' where
    Fz(h) is not monotonic; the fit now uses its own Fz = W and says what it could not
    check."""
    data = read_rig_data(NSLIP, radius=SMALL.radius)
    fit = fit_soil(data, SMALL, NEW_USER, ["friction_angle", "shear_deformation_modulus",
                                           "k_phi", "n"],
                   sinkage="load", starts=1, intervals="wald",
                   noise={"drawbar_pull": 0.34, "sinkage": 6e-4})
    assert fit.converged and not fit.identifiable  # n ends at its bound 0.3
    assert any("lack of fit" in w for w in fit.warnings)


# --------------------------------------------------------------------- sinkage modes
def test_slip_sinkage_on_braking_rows_is_warned():
    data = read_rig_data(NSLIP, radius=SMALL.radius)
    fit = fit_soil(data, SMALL, NEW_USER, ["friction_angle"], sinkage="slip-sinkage",
                   starts=1, intervals="wald")
    assert any("slip-sinkage model (Eq. 9" in w and "12 braking" in w for w in fit.warnings)
    driving = fit_soil(data.subset(data.slip >= 0), SMALL, NEW_USER, ["friction_angle"],
                       sinkage="slip-sinkage", starts=1, intervals="wald")
    assert not any("Eq. 9" in w for w in driving.warnings)


# --------------------------------------------------------------------- noise
def test_noise_is_marked_estimated_only_when_it_is():
    data = _replicated(seed=4)
    start = DRY.replace(friction_angle=33.0)
    one = fit_soil(data, WHEEL, start, "friction_angle", starts=1, intervals="wald")
    r = one.residuals["drawbar_pull"]
    # one signal: sigma is RSS / (m - k) at the estimate, not the rms of the data
    assert one.noise["drawbar_pull"] == pytest.approx(math.sqrt(r @ r / (r.size - 1)),
                                                      rel=1e-9)
    assert one.noise_estimated and one.noise_source == {"drawbar_pull": "residuals"}
    given = fit_soil(data, WHEEL, start, "friction_angle", noise={"drawbar_pull": 0.3},
                     starts=1, intervals="wald")
    assert not given.noise_estimated and given.noise_source == {"drawbar_pull": "given"}
    assert given.as_dict()["noise_source"] == {"drawbar_pull": "given"}


# --------------------------------------------------------------------- failures
def test_every_row_filtered_out_is_one_clear_input_error():
    data = rig_data([0.1, 0.3, 0.5], [1.0, 2.0, 3.0], sinkage=[np.nan] * 3)
    with pytest.raises(InputError, match="no row of the data can be used.*sinkage"):
        fit_soil(data, WHEEL, DRY, "friction_angle")


def test_bad_slip_sinkage_start_is_an_input_error():
    data = rig_data([-0.9, 0.3, 0.5], [-9.0, 2.0, 3.0], sinkage=[0.02] * 3)
    with pytest.raises(InputError, match="slip-sinkage start"):
        fit_soil(data, WHEEL, DRY, "friction_angle", sinkage="slip-sinkage",
                 base_sinkage=0.01, slip_coefficient=0.02)


def test_a_fit_that_cannot_converge_is_a_fit_error(monkeypatch):
    opts = dict(nlp_module.IPOPT_OPTIONS, **{"ipopt.max_iter": 1})
    monkeypatch.setattr(nlp_module, "IPOPT_OPTIONS", opts)
    data = _replicated(seed=6)
    with pytest.raises(FitError, match="no start of the fit converged") as info:
        fit_soil(data, WHEEL, DRY.replace(friction_angle=45.0), "friction_angle", starts=2)
    assert info.value.statuses == ("Maximum_Iterations_Exceeded",) * 2


def test_lack_of_fit_test_holds_its_level_on_a_right_model():
    """Monte Carlo: two straight-line signals of different noise through replicated
    points, the right model: the combined test rejects 5 % of the time at level 5 %."""
    rng = np.random.default_rng(11)
    x = np.repeat(np.linspace(0.0, 1.0, 7), 3)
    g = replicate_groups(x)
    X = np.c_[np.ones_like(x), x]
    pvals = []
    for _ in range(1000):
        r = {}
        for q, sd in (("a", 0.1), ("b", 2.0)):
            y = 1.0 + 2.0 * x + rng.normal(0, sd, x.size)
            r[q] = X @ np.linalg.lstsq(X, y, rcond=None)[0] - y
        lof = lack_of_fit(["a", "b"], r, {"a": g, "b": g}, k=4,
                          fit_weights={"a": np.full(x.size, 10.0), "b": np.full(x.size, 0.5)})
        pvals.append(lof.p_value)
    rate = np.mean(np.array(pvals) < 0.05)
    # binomial sd at 1000 draws: 0.0069; 3.6 sd
    assert abs(rate - 0.05) < 0.025, rate
