"""Weights and several wheels (issue 13): per-row standard deviations, weights from the
scatter of repeated runs, per-row radius and width so that one soil is fitted to
several wheels at once."""

from __future__ import annotations

import math

import numpy as np
import pytest
from reference import reference_forces

import tracopt
from tracopt.common.errors import InputError
from tracopt.estimation import RigDataError, fit_soil, parse_rig_csv, rig_data

WHEEL = tracopt.Wheel(0.1, 0.1)
DRY = tracopt.soils.get("dry-sand")
START = DRY.replace(friction_angle=33.0)


def _rows(seed=0, repeats=3, sigma=0.3):
    rng = np.random.default_rng(seed)
    s = np.repeat([0.1, 0.3, 0.5, 0.7, 0.9], repeats)
    dp = tracopt.wheel_forces(WHEEL, DRY, 0.02, s).drawbar_pull + rng.normal(0, sigma, s.size)
    return s, dp


# --------------------------------------------------------------------- per-row std
def test_constant_row_std_is_the_same_as_a_given_noise():
    s, dp = _rows(1)
    h = np.full(s.size, 0.02)
    per_row = fit_soil(rig_data(s, dp, sinkage=h, drawbar_pull_std=np.full(s.size, 0.3)),
                       WHEEL, START, "friction_angle", starts=1, intervals="wald")
    given = fit_soil(rig_data(s, dp, sinkage=h), WHEEL, START, "friction_angle",
                     noise={"drawbar_pull": 0.3}, starts=1, intervals="wald")
    assert per_row.noise_source == {"drawbar_pull": "per-row"} and not per_row.noise_estimated
    # the same objective: the same estimate and standard error (IPOPT tol 1e-8)
    assert per_row.estimate["friction_angle"] == pytest.approx(given.estimate["friction_angle"],
                                                               rel=1e-8)
    assert per_row.standard_error["friction_angle"] == pytest.approx(
        given.standard_error["friction_angle"], rel=1e-6)


def test_row_std_weights_like_repeated_rows():
    """A row with half the standard deviation weighs as much as the row four times over:
    the weighted objective is the same function of the parameters."""
    s, dp = _rows(2, repeats=1)
    h = np.full(s.size, 0.02)
    sd = np.array([0.15, 0.3, 0.3, 0.15, 0.3])
    weighted = fit_soil(rig_data(s, dp, sinkage=h, drawbar_pull_std=sd), WHEEL, START,
                        ["friction_angle", "shear_deformation_modulus"], starts=1,
                        intervals="wald")
    rep = np.repeat(np.arange(5), np.where(sd < 0.2, 4, 1))
    repeated = fit_soil(rig_data(s[rep], dp[rep], sinkage=h[rep]), WHEEL, START,
                        ["friction_angle", "shear_deformation_modulus"],
                        noise={"drawbar_pull": 0.3}, starts=1, intervals="wald")
    for p in ("friction_angle", "shear_deformation_modulus"):
        assert weighted.estimate[p] == pytest.approx(repeated.estimate[p], rel=1e-6)


def test_missing_row_std_is_an_input_error():
    s, dp = _rows(3, repeats=1)
    sd = np.array([0.3, np.nan, 0.3, 0.3, 0.3])
    with pytest.raises(InputError, match="drawbar_pull_std is missing in row 1"):
        fit_soil(rig_data(s, dp, sinkage=np.full(5, 0.02), drawbar_pull_std=sd), WHEEL,
                 START, "friction_angle")


def test_noise_from_replicates_is_the_pooled_scatter():
    s, dp = _rows(4)
    fit = fit_soil(rig_data(s, dp, sinkage=np.full(s.size, 0.02)), WHEEL, START,
                   "friction_angle", noise="replicates", starts=1, intervals="wald")
    groups = np.repeat(np.arange(5), 3)
    by_hand = math.sqrt(sum(((dp[groups == g] - dp[groups == g].mean()) ** 2).sum()
                            for g in range(5)) / (15 - 5))
    assert fit.noise["drawbar_pull"] == pytest.approx(by_hand, rel=1e-12)
    assert fit.noise_source == {"drawbar_pull": "replicates"} and fit.noise_estimated
    single = rig_data(s[::3], dp[::3], sinkage=np.full(5, 0.02))
    with pytest.raises(InputError, match="no repeated runs"):
        fit_soil(single, WHEEL, START, "friction_angle", noise="replicates")


# --------------------------------------------------------------------- several wheels
def _reference_rows(wheels, soil, slips, sinkage_ratio):
    out = {k: [] for k in ("slip", "dp", "fz", "h", "r", "b")}
    for r, b in wheels:
        for s in slips:
            h = sinkage_ratio * r
            f = reference_forces(r, b, soil.n, soil.k_c, soil.k_phi, soil.cohesion,
                                 soil.friction_angle, soil.shear_deformation_modulus, soil.c1,
                                 soil.c2, h, s)
            for k, v in zip(out, (s, f.drawbar_pull, f.vertical_force, h, r, b)):
                out[k].append(v)
    return {k: np.array(v) for k, v in out.items()}


def test_two_wheel_widths_identify_k_c_and_k_phi():
    """k = (k_c / b + k_phi) r^n: one width gives one combination, two widths both.
    Noise-free data from the independent reference; DP and Fz - W at measured sinkage."""
    truth = DRY.replace(k_c=20000.0)  # a k_c that matters next to k_phi at these widths
    slips = [-0.5, 0.0, 0.3, 0.7]
    start = truth.replace(k_c=5000.0, k_phi=1.0e6, friction_angle=31.0)
    params = ["k_c", "k_phi", "friction_angle"]
    one = _reference_rows([(0.1, 0.1)], truth, slips, 0.2)
    fit_one = fit_soil(rig_data(one["slip"], one["dp"], load=one["fz"], sinkage=one["h"]),
                       WHEEL, start, params, residuals=["drawbar_pull", "load"],
                       noise={"drawbar_pull": 0.1, "load": 0.1}, starts=1, intervals="wald")
    assert not fit_one.identifiable
    assert "cannot identify k_c, k_phi" in " ".join(fit_one.warnings)
    two = _reference_rows([(0.1, 0.05), (0.15, 0.3)], truth, slips, 0.2)
    data = rig_data(two["slip"], two["dp"], load=two["fz"], sinkage=two["h"],
                    radius=two["r"], width=two["b"])
    fit = fit_soil(data, WHEEL, start, params, residuals=["drawbar_pull", "load"],
                   noise={"drawbar_pull": 0.1, "load": 0.1}, starts=1, intervals="wald")
    assert fit.identifiable and fit.converged
    # the model agrees with the reference to ~1e-9: the estimates to ~1e-6
    assert fit.estimate["k_c"] == pytest.approx(20000.0, rel=1e-5)
    assert fit.estimate["k_phi"] == pytest.approx(truth.k_phi, rel=1e-6)
    assert fit.estimate["friction_angle"] == pytest.approx(28.0, rel=1e-6)
    np.testing.assert_array_equal(fit.radius, two["r"])
    np.testing.assert_array_equal(fit.width, two["b"])


def test_load_balance_with_two_wheels_uses_each_wheel():
    """The load model on rows of two wheels: each row's sinkage is its own wheel's."""
    wheels = [(0.1, 0.1), (0.2, 0.15)]
    slips = np.array([0.1, 0.4, 0.8, -0.3])
    h, dp, r, b, s = [], [], [], [], []
    for rr, bb in wheels:
        w = tracopt.Wheel(rr, bb)
        hh = tracopt.sinkage_for_load(w, DRY, 40.0, slips)
        h += list(hh)
        dp += list(tracopt.wheel_forces(w, DRY, hh, slips).drawbar_pull)
        r += [rr] * slips.size
        b += [bb] * slips.size
        s += list(slips)
    data = rig_data(s, dp, load=np.full(len(s), 40.0), sinkage=h, radius=r, width=b)
    fit = fit_soil(data, WHEEL, START, "friction_angle", sinkage="load", starts=1,
                   noise={"drawbar_pull": 0.1, "sinkage": 1e-4}, intervals="wald")
    assert fit.estimate["friction_angle"] == pytest.approx(28.0, rel=1e-7)
    np.testing.assert_allclose(fit.sinkage, h, rtol=1e-8)


# --------------------------------------------------------------------- the CSV columns
def test_csv_std_and_wheel_columns():
    text = ("slip [-],drawbar_pull [N],drawbar_pull_std [N],sinkage [mm],sinkage_std [mm],"
            "radius [mm],width [cm]\n"
            "0.2,1.0,0.3,12,0.5,58,5\n"
            "0.5,2.0,,30,0.5,,\n")
    d = parse_rig_csv(text, radius=0.1)
    np.testing.assert_allclose(d.drawbar_pull_std[:1], [0.3])
    assert math.isnan(d.drawbar_pull_std[1]) and math.isnan(d.radius[1])
    np.testing.assert_allclose([d.sinkage_std[0], d.radius[0], d.width[0]], [5e-4, 0.058, 0.05])
    assert "radius" in d.columns and d.subset([0]).radius.tolist() == [0.058]
    # the row's own wheel bounds its sinkage: 60 mm >= r = 58 mm
    with pytest.raises(RigDataError, match="sinkage must be < the wheel radius 0.058"):
        parse_rig_csv("slip [-],drawbar_pull [N],sinkage [mm],radius [mm]\n0.2,1,60,58\n")
    with pytest.raises(RigDataError, match="drawbar_pull_std must be > 0"):
        parse_rig_csv("slip [-],drawbar_pull [N],drawbar_pull_std [N]\n0.2,1,0\n")
    # slip from the velocities with each row's radius (Eq. 3)
    d = parse_rig_csv("velocity [m/s],angular_velocity [rad/s],drawbar_pull [N],radius [m]\n"
                      "0.02,0.25,1,0.1\n0.02,0.25,1,0.2\n")
    np.testing.assert_allclose(d.slip, [1 - 0.02 / 0.025, 1 - 0.02 / 0.05], rtol=1e-14)
    assert "drawbar_pull_std [N]" in rig_data([0.1], [1.0], drawbar_pull_std=[0.2]).to_csv()
