"""Closed-loop properties of the MPC controllers and baselines, and their failure path."""

import numpy as np
import pytest

import tracopt
from tracopt.mpc import baselines, nmpc, ocp, rti
from tracopt.mpc.simulate import Scenario, simulate, sinkage_limit

LUNAR = tracopt.soils.get("lunar")
SETTINGS = ocp.OCPSettings()  # the stuck-risk parameters (c3 = 0.07 m, lunar soil)
LIMIT = sinkage_limit(SETTINGS.dynamics.wheel, LUNAR)
BOUND = (1 - SETTINGS.margin) * LIMIT
STATE = np.array([0.1, 1.45, 0.028])


def _scenario(duration, **kw):
    return Scenario(LUNAR, duration=duration, external_force=((0.0, 3.0),),
                             initial_speed=0.1, initial_slip=0.2, **kw)


def test_limit_is_the_tractive_limit():
    # over-interval limit of lunar soil at r = b = 0.1 m, from tracopt.tractive_limit;
    # DP at h/r slightly beyond it is negative for every slip (brute force, 101 slips)
    hr = LIMIT + 1e-3
    dp = tracopt.wheel_forces(SETTINGS.dynamics.wheel, LUNAR, hr * 0.1,
                              np.linspace(0, 1, 101)).drawbar_pull
    assert dp.max() < 0


def test_rti_converges_to_nmpc_at_fixed_state():
    # repeated RTI at one state is an SQP method with the Gauss-Newton Hessian: its fixed
    # point is the NMPC's KKT point. Tolerance 1e-3 N m on the first torque (and 1e-4
    # on the predicted h/r): OSQP solves to 1e-7 here, IPOPT to 1e-9.
    args = (STATE, 3.0, 0.1, 3.0, LUNAR, BOUND)
    solver = nmpc.NMPC(SETTINGS, ipopt_options={"tol": 1e-9})
    ref = solver.step(*args)
    for _ in range(3):
        ref = solver.step(*args, shift_guess=False)
    assert ref.success, ref.status
    qp = rti.RTI(SETTINGS, osqp_options={"eps_abs": 1e-7, "eps_rel": 1e-7, "polishing": True})
    for _ in range(15):
        res = qp.step(*args, shift_guess=False)
        assert res.success, res.status
    assert res.torque == pytest.approx(ref.torque, abs=1e-3)
    lay = ocp.layout(SETTINGS)
    np.testing.assert_allclose(res.plan[lay.x[:, 2]], ref.plan[lay.x[:, 2]], atol=1e-5)


def test_nmpc_failure_is_counted_with_fallback():
    # one IPOPT iteration cannot converge from a cold start: a failed solve whose input
    # is the documented fallback (no plan yet: the previous input, within the rate bound)
    solver = nmpc.NMPC(SETTINGS, max_iter=1)
    res = solver.step(STATE, 3.0, 0.1, 3.0, LUNAR, BOUND)
    assert not res.success and res.status == "Maximum_Iterations_Exceeded"
    assert res.torque == 3.0
    run = simulate(solver, _scenario(0.3))
    assert run.failures == 3 and np.all(np.isfinite(run.speed))


def test_rti_failure_is_counted_with_fallback():
    solver = rti.RTI(SETTINGS, osqp_options={"max_iter": 1})
    res = solver.step(STATE, 3.0, 0.1, 3.0, LUNAR, BOUND)
    assert not res.success
    assert res.torque == 3.0


def test_baseline_gets_stuck_in_stuck_risk_scenario():
    run = simulate(baselines.ConstantTorque(SETTINGS, 12.0), _scenario(8.0))
    assert run.stuck
    assert run.sinkage_ratio.max() > LIMIT and run.limit_violations > 0


def test_rti_closed_loop_keeps_moving_within_the_bound():
    run = simulate(rti.RTI(SETTINGS), _scenario(4.0))
    assert run.failures == 0
    assert not run.stuck and run.limit_violations == 0
    # the plant is more accurate than the prediction: 0.01 in h/r of slack on the bound
    assert run.sinkage_ratio.max() <= BOUND + 0.01
    # tracks its reference: within 2 mm/s of 0.1 m/s over the last second
    assert np.abs(run.speed[-10:] - 0.1).max() < 2e-3
    slip = run.slip[1:]
    assert slip.max() <= SETTINGS.slip_max + 0.01


@pytest.mark.slow
def test_nmpc_closed_loop_keeps_moving_within_the_bound():
    run = simulate(nmpc.NMPC(SETTINGS), _scenario(8.0))
    assert run.failures == 0 and not run.stuck and run.limit_violations == 0
    assert run.sinkage_ratio.max() <= BOUND + 0.01
    assert np.abs(run.speed[-10:] - 0.1).max() < 2e-3


def test_pi_regulates_slip():
    # PI slip control on an easy case (no rail force): slip converges to its set point
    sc = Scenario(LUNAR, duration=4.0, external_force=((0.0, 0.0),),
                           initial_slip=0.3)
    run = simulate(baselines.SlipPI(SETTINGS, 0.3), sc)
    assert abs(run.slip[-1] - 0.3) < 0.02


def test_rti_with_soil_mismatch_and_soil_change():
    # plant soil: friction angle 33 deg instead of 35 (mismatch); from t = 1.5 s dry
    # sand with its own (smaller) limit. The wheel keeps moving, no step ends beyond
    # the plant's tractive limit, and the torque respects the rate bound.
    sand = tracopt.soils.get("dry-sand")
    settings = ocp.OCPSettings(dynamics=SETTINGS.dynamics.__class__(zero_slip_sinkage=0.005,
                                                                    slip_sinkage=0.03))
    sc = Scenario(LUNAR, duration=3.0, external_force=((0.0, 0.5),), initial_slip=0.3,
                  soil_changes=((1.5, sand),), mismatch=(("friction_angle", 33.0),))
    run = simulate(rti.RTI(settings), sc)
    assert run.failures == 0 and not run.stuck and run.limit_violations == 0
    assert run.limit[-1] == pytest.approx(sinkage_limit(settings.dynamics.wheel,
                                                        sand.replace(friction_angle=33.0)))
    assert np.abs(np.diff(run.torque)).max() <= settings.max_step + 1e-9
