"""The interpolated tractive limit (tracopt.mpc.interpolated_limit): accuracy and the bound rule.

References: tracopt.tractive_limit at off-grid points (each certified to 1e-9 in h/r);
the bound rule against its definition written out on a limit whose B-spline is known
exactly (a polynomial of degree <= 3 is reproduced by the not-a-knot cubic spline).
"""

import math

import casadi as ca
import numpy as np
import pytest

import tracopt
from tracopt.common.errors import InputError, SolverError
from tracopt.limits.result import MAX_RATIO, TractiveLimitError
from tracopt.mpc.augmented import to_coordinate
from tracopt.mpc.interpolated_limit import (
    InterpolatedLimit,
    build_interpolated_limit,
    default_grid,
    interpolated_limit,
)

WHEEL = tracopt.Wheel(0.1, 0.1)


def _reference(soil):
    try:
        return tracopt.tractive_limit(WHEEL, soil, slip=(0.0, 1.0)).sinkage_ratio
    except TractiveLimitError as exc:
        return {"no-limit": MAX_RATIO, "no-traction": 0.0}[exc.status]


@pytest.mark.parametrize("name", ["lunar", "dry-sand"])
def test_interpolated_limit_against_tractive_limit_off_the_grid(name):
    # the default grid (36 x 31 over phi 15-50 deg, K 4-80 mm); random points off the
    # grid. Tolerance 5e-4 in h/r where the limit is below 0.9 (measured: 3.8e-4 lunar,
    # 3.6e-4 dry sand, max over 300 random points each, docs/mpc.md); 1.2e-2 beyond, next
    # to the no-limit region whose value 0.995 the limit meets with a kink (measured
    # 5.0e-3 and 6.3e-3)
    base = tracopt.soils.get(name)
    lim = interpolated_limit(WHEEL, base)
    rng = np.random.default_rng(11)
    for _ in range(12):
        phi = rng.uniform(15.0, 50.0)
        K = math.exp(rng.uniform(math.log(0.004), math.log(0.08)))
        soil = base.replace(friction_angle=phi, shear_deformation_modulus=K)
        ref = _reference(soil)
        assert abs(lim(soil) - ref) <= (5e-4 if ref < 0.9 else 1.2e-2), (phi, K, ref)


def test_interpolated_limit_passes_through_the_grid_values():
    # at a grid point the B-spline is the limit surface's value: tractive_limit to 1e-8
    # (both certified to 1e-9; the spline interpolates to rounding)
    base = tracopt.soils.get("lunar")
    lim = interpolated_limit(WHEEL, base)
    phi, K = lim.grids[0][20], lim.grids[1][9]
    soil = base.replace(friction_angle=phi, shear_deformation_modulus=K)
    assert lim(soil) == pytest.approx(_reference(soil), abs=1e-8)
    assert lim(base) == pytest.approx(0.5651, abs=5e-4)  # docs/mpc.md


def test_points_without_a_limit_are_filled():
    # phi 45-50 deg and K 4 mm on lunar soil still pull at h/r = 0.995 ("no-limit"):
    # the value 0.995; phi 3-6 deg with a large K never pull ("no-traction"): 0
    base = tracopt.soils.get("lunar")
    lim = build_interpolated_limit(WHEEL, base, {
        "friction_angle": [40.0, 44.0, 47.0, 50.0],
        "shear_deformation_modulus": [0.004, 0.005, 0.006, 0.008]})
    assert lim.status[-1, 0] == "no-limit" and lim.values[-1, 0] == MAX_RATIO
    assert lim(base.replace(friction_angle=50.0, shear_deformation_modulus=0.004)) == \
        pytest.approx(MAX_RATIO, abs=1e-12)
    weak = base.replace(cohesion=0.0)
    lim = build_interpolated_limit(WHEEL, weak, {
        "friction_angle": [3.0, 4.0, 5.0, 6.0],
        "shear_deformation_modulus": [0.05, 0.08, 0.1, 0.2]})
    assert set(lim.status.ravel()) == {"no-traction"} and not lim.values.any()
    assert lim(weak.replace(friction_angle=4.5, shear_deformation_modulus=0.09)) == 0.0


def _polynomial_limit(coef):
    """An InterpolatedLimit whose B-spline is L = c0 + c1 phi + c2 lnK (+ c3 phi^2)."""
    phi = np.linspace(15.0, 50.0, 8)
    K = np.geomspace(0.004, 0.08, 7)
    cp = np.radians(phi)
    ck = np.log(K)
    P, Q = np.meshgrid(cp, ck, indexing="ij")
    values = coef[0] + coef[1] * P + coef[2] * Q + coef[3] * P ** 2
    fn = ca.interpolant("poly", "bspline", [cp.tolist(), ck.tolist()], values.ravel(order="F"))
    soil = tracopt.soils.get("lunar")
    return InterpolatedLimit(WHEEL, soil, ("friction_angle", "shear_deformation_modulus"),
                             (phi, K), values, np.full(values.shape, "optimal"), fn)


def test_bound_is_the_delta_method_for_a_linear_limit():
    # L linear in (phi, ln K): the kappa-sigma points never go below L - kappa sigma_L,
    # so the bound is exactly (1 - margin)(L - kappa sqrt(g' Sigma g)) with g = (c1, c2)
    c = (0.2, 0.5, -0.03, 0.0)
    lim = _polynomial_limit(c)
    theta = np.array([math.radians(35.0), math.log(0.02)])
    cov = np.array([[math.radians(2.0) ** 2, 0.3 * math.radians(2.0) * 0.2], [0.0, 0.04]])
    cov[1, 0] = cov[0, 1]
    g = np.array(c[1:3])
    L = c[0] + g @ theta
    out = lim.bound(theta, cov, margin=0.1, factor=2.0)
    assert out.limit == pytest.approx(L, abs=1e-12)
    assert out.worst == pytest.approx(L - 2.0 * math.sqrt(g @ cov @ g), abs=1e-12)
    assert out.bound == pytest.approx(0.9 * out.worst, abs=1e-12)
    # no uncertainty: the bound is (1 - margin) L
    assert lim.bound(theta, np.zeros((2, 2)), 0.1, 2.0).bound == pytest.approx(0.9 * L, abs=1e-12)


def test_bound_sees_the_fall_beyond_a_flat_top():
    # L = 0.6 - 2 (phi - phi0)^2 around phi0: grad L = 0 at the estimate, so the delta
    # method alone gives no margin; the kappa-sigma points find L(phi0 +- 2 sigma)
    phi0 = math.radians(35.0)
    c = (0.6 - 2 * phi0 ** 2, 4 * phi0, 0.0, -2.0)
    lim = _polynomial_limit(c)
    sd = math.radians(3.0)
    out = lim.bound(np.array([phi0, math.log(0.02)]), np.diag([sd ** 2, 0.01]), 0.1, 2.0)
    assert out.limit == pytest.approx(0.6, abs=1e-12)
    assert out.worst == pytest.approx(0.6 - 2 * (2 * sd) ** 2, abs=1e-12)


def test_bound_grows_with_the_uncertainty_on_the_real_limit():
    lim = interpolated_limit(WHEEL, tracopt.soils.get("lunar"))
    theta = lim.coordinates(tracopt.soils.get("lunar"))
    bounds = [lim.bound(theta, np.diag([s * math.radians(1.0), s * 0.05]) ** 2, 0.1, 2.0).bound
              for s in (0.0, 0.5, 1.0, 2.0)]
    assert bounds[0] == pytest.approx(0.9 * lim(tracopt.soils.get("lunar")), abs=1e-12)
    assert all(b > a for a, b in zip(bounds[1:], bounds[:-1]))


def test_interpolated_limit_errors(monkeypatch):
    lunar = tracopt.soils.get("lunar")
    with pytest.raises(InputError, match="at least 4 points"):
        build_interpolated_limit(WHEEL, lunar, {"friction_angle": [20.0, 30.0, 40.0],
                                                "shear_deformation_modulus": [0.01, 0.02]})
    with pytest.raises(InputError, match="friction_angle, shear_deformation_modulus"):
        build_interpolated_limit(WHEEL, lunar, {"k_phi": [1e5, 1e6, 1e7, 1e8],
                                                "friction_angle": [20.0, 30.0, 40.0, 45.0]})
    with pytest.raises(InputError, match="at least 4 grid points"):
        default_grid("friction_angle", 20.0, 30.0, 3)
    # a grid point whose limit could not be established is an error, not a number
    from tracopt.mpc import interpolated_limit as module

    real = module.limit_surface

    def failing(*args, **kwargs):
        surf = real(*args, **kwargs)
        status = surf.status.astype("<U16")
        status[0, 1, 2] = "not-certified"
        from dataclasses import replace

        return replace(surf, status=status)

    monkeypatch.setattr(module, "limit_surface", failing)
    with pytest.raises(SolverError, match="could not be established") as exc:
        build_interpolated_limit(WHEEL, lunar, {
            "friction_angle": default_grid("friction_angle", 20.0, 40.0, 5),
            "shear_deformation_modulus": default_grid("shear_deformation_modulus", 0.01, 0.04, 5)})
    assert exc.value.status == "not-certified"


def test_coordinates_of_the_axes():
    lim = interpolated_limit(WHEEL, tracopt.soils.get("lunar"))
    assert lim.axes == ("friction_angle", "shear_deformation_modulus")
    lo, hi = lim.box
    assert lo.tolist() == pytest.approx([math.radians(15.0), math.log(0.004)])
    assert hi.tolist() == pytest.approx([math.radians(50.0), math.log(0.08)])
    assert to_coordinate("shear_deformation_modulus", 0.02) == pytest.approx(math.log(0.02))
