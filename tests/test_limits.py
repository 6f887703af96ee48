"""Tractive limits against brute force on the independent reference, and the paper's §4."""

import numpy as np
import pytest
from reference import reference_forces
from scipy.optimize import brentq, minimize_scalar

import tracopt
from tracopt import Wheel

DRY = tracopt.soils.get("dry-sand")
LUNAR = tracopt.soils.get("lunar")


def ref_dp(wheel, soil, hr, s):
    return reference_forces(wheel.radius, wheel.width, soil.n, soil.k_c, soil.k_phi,
                            soil.cohesion, soil.friction_angle, soil.shear_deformation_modulus,
                            soil.c1, soil.c2, hr * wheel.radius, s).drawbar_pull


def ref_max_over_slip(wheel, soil, hr, lo, hi, points=61):
    """Brute force: a dense slip grid on the reference, refined around its best points."""
    grid = np.linspace(lo, hi, points)
    vals = np.array([ref_dp(wheel, soil, hr, s) for s in grid])
    best = vals.max()
    step = grid[1] - grid[0]
    for k in np.argsort(vals)[-3:]:
        a, b = max(lo, grid[k] - step), min(hi, grid[k] + step)
        res = minimize_scalar(lambda s: -ref_dp(wheel, soil, hr, s), bounds=(a, b),
                              method="bounded", options={"xatol": 1e-10})
        best = max(best, -res.fun)
    return best


def test_limit_at_slip_one_against_brute_force_root():
    # brute force: a dense h/r scan of the reference for the last sign change, then brentq
    wheel = Wheel(0.1, 0.1)
    hr = np.linspace(0.01, 0.95, 95)
    dp = np.array([ref_dp(wheel, DRY, x, 1.0) for x in hr])
    last = np.flatnonzero(dp >= 0)[-1]
    ref = brentq(lambda x: ref_dp(wheel, DRY, x, 1.0), hr[last], hr[last + 1], xtol=1e-15,
                 rtol=1e-14)
    res = tracopt.tractive_limit(wheel, DRY, slip=1.0)
    assert res.status == "optimal" and res.slip == 1.0
    assert abs(res.sinkage_ratio - ref) < 1e-9  # issue 3 tolerance in h/r
    assert res.entry_angle == pytest.approx(np.arccos(1 - res.sinkage_ratio), rel=1e-14)


@pytest.mark.parametrize("case,radius,K,soil,where", [
    ("worst slip s = 1", 0.1, 0.025, "dry-sand", "hi"),
    ("worst slip interior", 0.5, 0.025, "dry-sand", "interior"),
    ("worst slip s = 0", 0.5, 0.0178, "lunar", "lo"),
])
def test_limit_over_interval_brackets_reference_root(case, radius, K, soil, where):
    # the reference's max over all slips changes sign within 2e-9 of tracopt's limit
    base = tracopt.soils.get(soil).replace(shear_deformation_modulus=K)
    wheel = Wheel(radius, 0.1)
    res = tracopt.tractive_limit(wheel, base, slip=(0.0, 1.0))
    assert res.status == "optimal"
    if where == "hi":
        assert res.slip == 1.0
    elif where == "lo":
        assert res.slip == 0.0
    else:
        assert 0.01 < res.slip < 0.99
    eps = 2e-9  # 1e-9 target plus the model's own ~1e-10 in h/r
    assert ref_max_over_slip(wheel, base, res.sinkage_ratio + eps, 0.0, 1.0) < 0
    assert ref_dp(wheel, base, res.sinkage_ratio - eps, res.slip) > 0


@pytest.mark.slow
@pytest.mark.parametrize("radius,K,soil", [(0.1, 0.025, "dry-sand"), (0.5, 0.025, "dry-sand"),
                                           (0.5, 0.0178, "lunar"), (0.05, 0.005, "dry-sand")])
def test_limit_over_interval_against_full_brute_force(radius, K, soil):
    # fully independent: bracket on a dense h/r grid of the reference's max over slips,
    # then brentq on that maximum
    base = tracopt.soils.get(soil).replace(shear_deformation_modulus=K)
    wheel = Wheel(radius, 0.1)
    grid = np.linspace(0.02, 0.98, 49)
    vals = np.array([ref_max_over_slip(wheel, base, x, 0.0, 1.0, points=21) for x in grid])
    last = np.flatnonzero(vals >= 0)[-1]
    ref = brentq(lambda x: ref_max_over_slip(wheel, base, x, 0.0, 1.0), grid[last],
                 grid[last + 1], xtol=1e-13)
    res = tracopt.tractive_limit(wheel, base, slip=(0.0, 1.0))
    assert abs(res.sinkage_ratio - ref) < 1e-9


def test_definitions_differ_and_all_slip_limit_is_not_below():
    wheel = Wheel(0.5, 0.1)
    at_one = tracopt.tractive_limit(wheel, DRY, 1.0)
    over = tracopt.tractive_limit(wheel, DRY, (0.0, 1.0))
    assert over.sinkage_ratio > at_one.sinkage_ratio + 0.01
    assert over.definition == "over-interval" and at_one.definition == "at-slip"


def test_failures_are_errors_not_numbers():
    wheel = Wheel(0.1, 0.1)
    with pytest.raises(tracopt.TractiveLimitError) as err:
        tracopt.tractive_limit(wheel, DRY.replace(friction_angle=2.0, cohesion=0.0), (0, 1))
    assert err.value.status == "no-traction"
    with pytest.raises(tracopt.TractiveLimitError) as err:
        tracopt.tractive_limit(wheel, DRY.replace(friction_angle=60.0), (0, 1))
    assert err.value.status == "no-limit"
    with pytest.raises(ValueError, match="slip interval"):
        tracopt.tractive_limit(wheel, DRY, (0.5, 0.2))
    with pytest.raises(ValueError, match="slip must be in"):
        tracopt.tractive_limit(wheel, DRY, 1.5)


def test_limit_rises_with_radius_and_saturates_fig9():
    # §4.1: the minimal h/r grows with r and reaches a steady value beyond r ~ 0.5 m
    hr = [tracopt.tractive_limit(Wheel(r, 0.1), DRY, 1.0).sinkage_ratio
          for r in (0.05, 0.1, 0.2, 0.3, 0.5, 1.0, 2.0)]
    assert np.all(np.diff(hr[:5]) > 0)
    assert max(hr[4:]) - min(hr[4:]) < 0.02 * hr[4]   # flat within 2 % from 0.5 to 2 m


def test_limit_curves_collapse_against_r_over_k_fig9b():
    # §4.1: plotted against r/K the curves for different K come together. The model
    # gives only a partial collapse: over K = 0.005-0.04 m the spread of the limit at
    # fixed r/K = 10 (0.40-0.52) is smaller than at fixed r = 0.1 m (0.21-0.48), but
    # not zero (the pressure modulus k r^n depends on r itself); the report says so.
    def lim(r, K):
        return tracopt.tractive_limit(Wheel(r, 0.1), DRY.replace(shear_deformation_modulus=K),
                                      1.0).sinkage_ratio
    fixed_rk = [lim(0.05 * f, 0.005 * f) for f in (1, 2, 4, 8)]
    fixed_r = [lim(0.1, K) for K in (0.005, 0.01, 0.02, 0.04)]
    assert np.ptp(fixed_rk) < 0.5 * np.ptp(fixed_r)


def test_lunar_converged_limit_exceeds_dry_sand_fig10():
    wheel = Wheel(0.5, 0.1)
    assert (tracopt.tractive_limit(wheel, LUNAR, 1.0).sinkage_ratio
            > tracopt.tractive_limit(wheel, DRY, 1.0).sinkage_ratio)


def test_lunar_friction_angle_matters_more_than_cohesion_fig10():
    wheel = Wheel(0.5, 0.1)
    base = tracopt.tractive_limit(wheel, LUNAR, 1.0).sinkage_ratio
    d_phi = tracopt.tractive_limit(wheel, LUNAR.replace(friction_angle=40.0), 1.0).sinkage_ratio - base
    d_c = tracopt.tractive_limit(wheel, LUNAR.replace(cohesion=2 * LUNAR.cohesion), 1.0).sinkage_ratio - base
    assert abs(d_phi) > 10 * abs(d_c)


def test_critical_slip_sinkage_fig8_against_reference():
    # §3.2.4: c3* lies between the paper's rising (0.015) and never-positive (0.045) cases;
    # brute force on the reference: just above c3* no slip pulls, just below one does
    wheel = Wheel(0.1, 0.1)
    res = tracopt.critical_slip_sinkage(wheel, DRY, base_sinkage=0.005, slip=(0.0, 1.0))
    assert 0.015 < res.c3 < 0.045 and res.status == "optimal"
    h0, eps = 0.005, 2e-9 * wheel.radius

    def ref_max(c3):
        grid = np.linspace(0.0, 1.0, 101)
        vals = [reference_forces(0.1, 0.1, DRY.n, DRY.k_c, DRY.k_phi, DRY.cohesion,
                                 DRY.friction_angle, DRY.shear_deformation_modulus, DRY.c1,
                                 DRY.c2, h0 + c3 * s, s).drawbar_pull for s in grid]
        k = int(np.argmax(vals))
        a, b = grid[max(k - 1, 0)], grid[min(k + 1, 100)]
        out = minimize_scalar(lambda s: -reference_forces(
            0.1, 0.1, DRY.n, DRY.k_c, DRY.k_phi, DRY.cohesion, DRY.friction_angle,
            DRY.shear_deformation_modulus, DRY.c1, DRY.c2, h0 + c3 * s, s).drawbar_pull,
            bounds=(a, b), method="bounded", options={"xatol": 1e-10})
        return max(max(vals), -out.fun)

    assert ref_max(res.c3 + eps) < 0 < ref_max(res.c3 - eps)


def test_prediction_curve_is_a_least_squares_fit_through_the_origin():
    fit = tracopt.fit_prediction_curve(soils=("dry-sand", "lunar"),
                                       friction_angles=(20, 30, 40), radius=0.5, slip=1.0)
    pts = [p for p in fit.points if p["status"] == "optimal"]
    t = np.tan(np.radians([p["friction_angle"] for p in pts]))
    y = np.array([p["sinkage_ratio"] for p in pts])
    k, *_ = np.linalg.lstsq(t[:, None], y, rcond=None)
    assert fit.k_p == pytest.approx(float(k[0]), rel=1e-12)
    np.testing.assert_allclose(fit.residuals, y - fit.k_p * t, atol=1e-14)
    # each point is the s = 1 limit itself
    one = tracopt.tractive_limit(Wheel(0.5, 0.1), DRY.replace(friction_angle=30.0), 1.0)
    assert pts[1]["sinkage_ratio"] == one.sinkage_ratio


def test_polish_from_a_prediction_whose_slip_moves_to_an_end():
    # issue 16: a neighbour start predicted h/r 0.4 at slip 0.935, where DP < 0, for a limit
    # above 0.4 at slip 1 (r = 0.05 m, phi = 25.13 deg, K = 9.6 mm on dry sand): that DP
    # capped the polish's bracket at 0.4 and it ran 40 bisections into the cap. DP < 0
    # caps the bracket only at a slip that has settled; the limit is the reference's
    # sign change at s = 1 (the worst slip; dDP/ds > 0 there)
    from tracopt.limits.certify import polish

    soil = DRY.replace(friction_angle=20.0 + 8 * 25.0 / 39,
                       shear_deformation_modulus=0.005 + 4 * 0.045 / 39)
    wheel = Wheel(0.05, 0.1)
    P = np.asarray(soil.parameter_vector(), float)[None, :]
    hr, s, conv = polish([0.4], [0.934845757756], 0.0, 1.0, [0.05], [0.1], P, [0.0],
                         [0.4125], iterations=10)
    assert conv[0] and s[0] == 1.0 and hr[0] > 0.4
    assert ref_dp(wheel, soil, hr[0] - 1e-9, 1.0) >= 0 > ref_dp(wheel, soil, hr[0] + 1e-9, 1.0)
