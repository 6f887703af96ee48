"""Sinkage models and the load-balance solver, against roots of the independent reference."""

import numpy as np
import pytest
from reference import reference_forces
from scipy.optimize import brentq

import tracopt
from tracopt import Wheel

WHEEL = Wheel(0.1, 0.1)


def _reference_sinkage(soil, wheel, load, slip):
    def fz(h):
        return reference_forces(wheel.radius, wheel.width, soil.n, soil.k_c, soil.k_phi,
                                soil.cohesion, soil.friction_angle,
                                soil.shear_deformation_modulus, soil.c1, soil.c2, h,
                                slip).vertical_force - load
    return brentq(fz, 1e-9 * wheel.radius, 0.999 * wheel.radius, xtol=1e-15, rtol=1e-14)


@pytest.mark.parametrize("name,load,slip", [("lunar", 60.0, 0.3), ("dry-sand", 60.0, 0.3),
                                            ("dry-sand", 5.0, 0.0), ("lunar", 150.0, 1.0),
                                            ("dry-sand", 30.0, -0.5)])
def test_sinkage_for_load_against_reference_root(name, load, slip):
    soil = tracopt.soils.get(name)
    h = float(tracopt.sinkage_for_load(WHEEL, soil, load, slip))
    ref = _reference_sinkage(soil, WHEEL, load, slip)
    # model accuracy 1e-9 in Fz and dFz/dh ~ Fz/h: the root moves by ~1e-9 relative
    assert h == pytest.approx(ref, rel=1e-9)


def test_sinkage_for_load_broadcasts_and_balances_the_load():
    soil = tracopt.soils.get("lunar")
    load = np.array([[10.0], [40.0], [90.0]])
    slip = np.array([-0.8, 0.0, 0.4, 1.0])
    h = tracopt.sinkage_for_load(WHEEL, soil, load, slip)
    assert h.shape == (3, 4)
    fz = tracopt.wheel_forces(WHEEL, soil, h, slip).vertical_force
    np.testing.assert_allclose(fz, np.broadcast_to(load, (3, 4)), rtol=1e-11)
    assert np.all(np.diff(h, axis=0) > 0)  # heavier loads sink deeper


def test_load_too_heavy_is_an_error_not_a_number():
    soil = tracopt.soils.get("dry-sand")
    with pytest.raises(tracopt.LoadNotCarriedError, match="cannot be carried") as err:
        tracopt.sinkage_for_load(WHEEL, soil, [50.0, 1e5], 0.3)
    assert "100000" in str(err.value) and "at most" in str(err.value)
    assert isinstance(err.value, ValueError)


def test_load_near_the_largest_float_is_not_carried_without_a_warning():
    """Before: ``RuntimeWarning: overflow encountered in multiply`` (seen in the slow
    property test) on the way to the same error."""
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(tracopt.LoadNotCarriedError, match="1.79e"):
            tracopt.sinkage_for_load(WHEEL, tracopt.soils.get("dry-sand"), 1.79e308, 0.3)


def test_nan_load_gives_nan_sinkage():
    soil = tracopt.soils.get("dry-sand")
    h = tracopt.sinkage_for_load(WHEEL, soil, [20.0, np.nan], [0.2, 0.2])
    assert np.isfinite(h[0]) and np.isnan(h[1])


def test_slip_sinkage_model_eq9():
    soil = tracopt.soils.get("dry-sand")
    model = tracopt.SlipSinkage(0.005, 0.03)
    s = np.array([0.0, 0.5, 1.0])
    np.testing.assert_allclose(model.sinkage_at(WHEEL, soil, s), [0.005, 0.02, 0.035], rtol=1e-14)
    res = model.forces(WHEEL, soil, s)
    direct = tracopt.wheel_forces(WHEEL, soil, 0.005 + 0.03 * s, s)
    np.testing.assert_array_equal(res.drawbar_pull, direct.drawbar_pull)
    with pytest.raises(ValueError, match="sinkage must be in"):
        tracopt.SlipSinkage(0.005, 0.03).forces(WHEEL, soil, -0.5)  # h = -0.01
    with pytest.raises(ValueError, match="slip_coefficient must be >= 0"):
        tracopt.SlipSinkage(0.005, -0.1)


def test_constant_and_load_balance_models():
    soil = tracopt.soils.get("lunar")
    s = np.array([0.1, 0.6])
    const = tracopt.ConstantSinkage(0.01).forces(WHEEL, soil, s)
    np.testing.assert_array_equal(const.sinkage, [0.01, 0.01])
    lb = tracopt.LoadBalance(30.0).forces(WHEEL, soil, s)
    np.testing.assert_allclose(lb.vertical_force, 30.0, rtol=1e-11)


@pytest.mark.parametrize("slip", [0.3, -0.5])
def test_coarse_scan_bracket_that_does_not_hold_is_redone(monkeypatch, slip):
    # The bracketing scan uses a cheap quadrature and trusts a grid point only beyond
    # SCAN_MARGIN. With the margin set to 0 and a load between the coarse and the
    # accurate Fz at a grid point, the coarse bracket excludes the root: the solver must
    # notice (an end never confirmed by the accurate model) and redo the state.
    import tracopt.numeric.loadbalance as sk
    from tracopt.model.contact import SCAN_QUADRATURE
    from tracopt.numeric.engine import evaluate

    soil = tracopt.soils.get("dry-sand")
    r, b, p = WHEEL.radius, WHEEL.width, soil.parameter_vector()
    h_grid = 0.25 * r  # a point of sk._GRID
    assert np.any(np.isclose(sk._GRID, 0.25))
    fz_acc = float(evaluate("forces", h_grid, slip, r, b, p)[1])
    fz_coarse = float(evaluate("forces", h_grid, slip, r, b, p, SCAN_QUADRATURE)[1])
    assert fz_coarse != fz_acc
    load = 0.5 * (fz_acc + fz_coarse)
    monkeypatch.setattr(sk, "SCAN_MARGIN", 0.0)
    h = float(tracopt.sinkage_for_load(WHEEL, soil, load, slip))
    ref = _reference_sinkage(soil, WHEEL, load, slip)
    assert h == pytest.approx(ref, rel=1e-9)  # model accuracy, as above


# issue 11: Fz(h) that is not monotonic. With n = 0.3 and k_phi = 2.3e4 (found fitting rig
# data), Fz at s = -1 peaks near h/r = 0.7 and falls towards h/r = 1. The dry-sand base
# with c = 1385 Pa and phi = 27.75 deg reproduces the issue's numbers on the wheel
# r = 0.058 m, b = 0.05 m: a peak of 20.21 N and 18.149 N at h/r -> 1.
PEAKED = tracopt.soils.get("dry-sand").replace(n=0.3, k_phi=2.3e4, cohesion=1385.0,
                                               friction_angle=27.75)
SMALL = Wheel(0.058, 0.05)


def _reference_fz(soil, wheel, h, slip):
    return reference_forces(wheel.radius, wheel.width, soil.n, soil.k_c, soil.k_phi,
                            soil.cohesion, soil.friction_angle, soil.shear_deformation_modulus,
                            soil.c1, soil.c2, h, slip).vertical_force


def _reference_peak(soil, wheel, slip):
    from scipy.optimize import minimize_scalar

    res = minimize_scalar(lambda x: -_reference_fz(soil, wheel, x * wheel.radius, slip),
                          bounds=(0.3, 0.99), method="bounded", options={"xatol": 1e-10})
    return res.x, -res.fun


def test_issue_case_reproduces_the_peak_of_fz():
    hr, fz = _reference_peak(PEAKED, SMALL, -1.0)
    assert fz == pytest.approx(20.21, abs=0.005) and 0.65 < hr < 0.75
    end = _reference_fz(PEAKED, SMALL, (1 - 1e-9) * SMALL.radius, -1.0)
    assert end == pytest.approx(18.1488, abs=0.005)


def test_load_above_fz_at_h_r_1_but_below_the_peak_is_carried_at_the_first_equilibrium():
    # the issue's load: above Fz(h/r -> 1) = 18.15 N, below the peak: it was refused
    hr_peak, _ = _reference_peak(PEAKED, SMALL, -1.0)
    for load in (20.122, 19.0):
        h = float(tracopt.sinkage_for_load(SMALL, PEAKED, load, -1.0))
        # the first root: the reference's root between the surface and the peak
        ref = brentq(lambda x, w=load: _reference_fz(PEAKED, SMALL, x, -1.0) - w,
                     1e-9 * SMALL.radius, hr_peak * SMALL.radius, xtol=1e-15, rtol=1e-14)
        assert h == pytest.approx(ref, rel=1e-9)  # model accuracy, as above
        assert h < hr_peak * SMALL.radius


def test_load_above_the_peak_cannot_be_carried_with_the_peak_in_the_message():
    hr_peak, fz_peak = _reference_peak(PEAKED, SMALL, -1.0)
    with pytest.raises(tracopt.LoadNotCarriedError, match="cannot be carried") as err:
        tracopt.sinkage_for_load(SMALL, PEAKED, [10.0, fz_peak * (1 + 1e-6)], -1.0)
    msg = str(err.value)
    at_most = float(msg.split("at most ")[1].split(" N")[0])
    where = float(msg.split("at h/r = ")[1].split(",")[0])
    assert at_most == pytest.approx(fz_peak, rel=1e-5)  # printed with 6 digits
    assert where == pytest.approx(hr_peak, abs=1e-5)
    # just below the peak the load is carried, at a sinkage below the peak
    h = float(tracopt.sinkage_for_load(SMALL, PEAKED, fz_peak * (1 - 1e-7), -1.0))
    assert h < hr_peak * SMALL.radius * (1 + 1e-6)
