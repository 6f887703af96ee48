"""Closed-loop properties of the MPC controllers and baselines, and their failure path."""

import numpy as np
import pytest

import tracopt
from tracopt.mpc import baselines, codegen, nmpc, ocp, rti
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


def test_nmpc_options_and_success_rule_are_those_of_optim(monkeypatch):
    # IPOPT's options: tracopt.optim's (quiet, no exception on failure, its warm start)
    # under the NMPC's tolerances; a step's status is judged by optim's "acceptable"
    # rule, so that IPOPT's Solved_To_Acceptable_Level is a success
    import dataclasses

    from tracopt import optim

    opts = nmpc.solver_options()
    for key, value in optim.ipopt_options(1e-4, max_iter=50, warm_start=True).items():
        assert opts[key] == value, key
    rules, real = [], optim.solve

    def acceptable_only(solver, rule="acceptable", **arguments):
        rules.append(rule)
        sol = real(solver, rule, **arguments)
        status = "Solved_To_Acceptable_Level"
        return dataclasses.replace(sol, status=status, converged=optim.converged(status, rule))

    monkeypatch.setattr(optim, "solve", acceptable_only)
    res = nmpc.NMPC(SETTINGS).step(STATE, 3.0, 0.1, 3.0, LUNAR, BOUND)
    assert rules == ["acceptable"]
    assert res.success and res.status == "Solved_To_Acceptable_Level"


@pytest.mark.parametrize("backend", rti.QP_BACKENDS)
def test_rti_failure_is_counted_with_fallback(backend):
    # one OSQP iteration cannot solve the QP: a failed step with the fallback input
    # (no plan yet: the previous input), counted in closed loop; the persistent solver
    # (set up at the first step) stays usable and fails again, it does not crash
    solver = rti.RTI(SETTINGS, qp_backend=backend, osqp_options={"max_iter": 1})
    res = solver.step(STATE, 3.0, 0.1, 3.0, LUNAR, BOUND)
    assert not res.success and res.status == "maximum iterations reached"
    assert res.torque == 3.0
    run = simulate(solver, _scenario(0.3))
    assert run.failures == 3 and np.all(np.isfinite(run.speed))
    # every step failed with no plan: the scenario's initial input is held
    assert np.all(run.torque == run.torque[0])


def test_persistent_osqp_recovers_after_an_exception():
    # an exception inside OSQP (here: its update) is a failed step with the fallback of
    # the last plan; the solver is dropped and set up again at the next step, which
    # succeeds
    args = (STATE, 3.0, 0.1, 3.0, LUNAR, BOUND)
    solver = rti.RTI(SETTINGS, qp_backend="osqp")
    first = solver.step(*args)
    assert first.success

    def broken(**kwargs):
        raise ValueError("injected")

    solver._osqp.solver.update = broken
    res = solver.step(*args)
    assert not res.success and res.status == "error: injected"
    assert res.torque == nmpc.fallback_torque(SETTINGS, first.plan, 3.0)
    assert solver._osqp.solver is None
    assert solver.step(*args).success


def _break_the_qp_solver(monkeypatch, solver, exc):
    """Make the QP solver call of ``solver`` (an RTI after one step) raise ``exc``."""

    def broken(*args, **kwargs):
        raise exc

    if solver.qp_backend == "qpsolvers":
        monkeypatch.setattr(solver, "_qpsolvers", (solver._qpsolvers[0], broken))
    else:
        monkeypatch.setattr(solver._osqp.solver, "update", broken)


def _solver_errors():
    from osqp.interface import OSQPException
    from qpsolvers.exceptions import SolverError

    return {"qpsolvers": SolverError("injected"), "osqp": OSQPException("injected")}


@pytest.mark.parametrize("backend", rti.QP_BACKENDS)
def test_rti_solver_exception_is_a_failed_step(backend, monkeypatch):
    # an exception of the QP solver's own type (qpsolvers' SolverError, OSQP's
    # OSQPException) is a failed step with the fallback of the last plan, counted
    args = (STATE, 3.0, 0.1, 3.0, LUNAR, BOUND)
    solver = rti.RTI(SETTINGS, qp_backend=backend)
    first = solver.step(*args)
    assert first.success
    _break_the_qp_solver(monkeypatch, solver, _solver_errors()[backend])
    res = solver.step(*args)
    assert not res.success and res.status == "error: injected"
    assert res.torque == nmpc.fallback_torque(SETTINGS, first.plan, 3.0)


@pytest.mark.parametrize("backend", rti.QP_BACKENDS)
@pytest.mark.parametrize("error", [TypeError("injected bug"), IndexError("injected bug"),
                                   AttributeError("injected bug")])
def test_rti_programming_error_propagates(backend, error, monkeypatch):
    # a bug (here injected where the QP solver is called) is not a failed step: it
    # reaches the caller with its type and message
    args = (STATE, 3.0, 0.1, 3.0, LUNAR, BOUND)
    solver = rti.RTI(SETTINGS, qp_backend=backend)
    assert solver.step(*args).success
    _break_the_qp_solver(monkeypatch, solver, error)
    with pytest.raises(type(error), match="injected bug"):
        solver.step(*args)


def test_rti_solution_none_is_a_failed_step(monkeypatch):
    # a QP solver that reports success but returns no solution: a failed step
    args = (STATE, 3.0, 0.1, 3.0, LUNAR, BOUND)
    solver = rti.RTI(SETTINGS, qp_backend="qpsolvers")
    first = solver.step(*args)
    problem, solve_problem = solver._qpsolvers

    def no_solution(*a, **kw):
        sol = solve_problem(*a, **kw)
        assert sol.found
        sol.x = None
        return sol

    monkeypatch.setattr(solver, "_qpsolvers", (problem, no_solution))
    res = solver.step(*args)
    assert not res.success
    assert res.torque == nmpc.fallback_torque(SETTINGS, first.plan, 3.0)


def test_rti_qp_backend_is_validated():
    with pytest.raises(ValueError, match="qp_backend must be one of qpsolvers, osqp, got 'cvx'"):
        rti.RTI(SETTINGS, qp_backend="cvx")


def test_persistent_osqp_constraints_are_those_of_g_and_a():
    # the one constraint matrix l <= M z <= u of the persistent back end against the
    # generated G z <= h, A z = b at a linearisation point: for random z the violations
    # (Mz - u)+, (l - Mz)+ are those of (Gz - h)+, (Az - b)+, (b - Az)+ (a two-sided row
    # of M carries the violations of its two rows of G; rows without violation drop out)
    solver = rti.RTI(SETTINGS, qp_backend="osqp")
    solver._parameters(STATE, 3.0, 0.1, 3.0, LUNAR, BOUND)
    solver._w_in[:] = ocp.initial_guess(SETTINGS, STATE, 3.0)
    solver._eval()
    qp = solver._osqp
    qp.load()
    sparsity = {k: solver.qp_data.sparsity_out(k) for k in ("G", "A")}
    n_a = sparsity["A"].nnz()
    G = rti._csc(sparsity["G"], qp.ga[n_a:]).toarray()
    A = rti._csc(sparsity["A"], qp.ga[:n_a]).toarray()
    n_b = A.shape[0]
    h, b = qp.hb[n_b:-1], qp.hb[:n_b]
    M = qp.matrix.toarray()
    assert M.shape[0] == G.shape[0] + A.shape[0] - 2 * SETTINGS.horizon  # rate, torque rows
    rng = np.random.default_rng(3)
    for _ in range(5):
        z = rng.standard_normal(M.shape[1])
        ref = np.concatenate([G @ z - h, A @ z - b, b - A @ z])
        got = np.concatenate([M @ z - qp.u, qp.l - M @ z])
        ref, got = np.sort(ref[ref > 0]), np.sort(got[got > 0])
        # the same sums of the same numbers: equal to rounding
        np.testing.assert_allclose(got, ref, rtol=1e-12, atol=1e-12)


def test_rti_backends_give_the_same_torque():
    # the same QP for both back ends: the same state and, at each of a few SQP iterations
    # at that state, the same linearisation point (the qpsolvers RTI's plan is handed to
    # the persistent one; each keeps its own warm start: cold at the first step, then
    # the persistent solver's update path). Solved to eps_abs = eps_rel = 1e-8 the
    # torques agree to 1e-5 N m and the plans to 1e-4 in the scaled variables z (OSQP's
    # solution error, measured up to 2.4e-6 N m and 1e-5 in z: the QP's flat directions
    # amplify the residual tolerance ~1000 x). At the closed loop's 1e-4 the same
    # amplification allows ~1.5e-2 in z, i.e. 0.03 N m of torque (measured up to 0.014).
    args = (STATE, 3.0, 0.1, 3.0, LUNAR, BOUND)
    scale = codegen.variable_scale(SETTINGS)
    for eps, torque_tol, z_tol in ((1e-8, 1e-5, 1e-4), (1e-4, 3e-2, 3e-2)):
        opts = {"eps_abs": eps, "eps_rel": eps}
        a = rti.RTI(SETTINGS, qp_backend="qpsolvers", osqp_options=opts)
        b = rti.RTI(SETTINGS, qp_backend="osqp", osqp_options=opts)
        for _ in range(4):
            b._w = None if a._w is None else a._w.copy()  # the same linearisation point
            ra, rb = a.step(*args, shift_guess=False), b.step(*args, shift_guess=False)
            assert ra.success and rb.success, (ra.status, rb.status)
            assert rb.torque == pytest.approx(ra.torque, abs=torque_tol)
            np.testing.assert_allclose(rb.plan / scale, ra.plan / scale, rtol=0, atol=z_tol)


def test_baseline_gets_stuck_in_stuck_risk_scenario():
    run = simulate(baselines.ConstantTorque(SETTINGS, 12.0), _scenario(8.0))
    assert run.stuck
    assert run.sinkage_ratio.max() > LIMIT and run.limit_violations > 0


@pytest.mark.parametrize("backend", rti.QP_BACKENDS)
def test_rti_closed_loop_keeps_moving_within_the_bound(backend):
    run = simulate(rti.RTI(SETTINGS, qp_backend=backend), _scenario(4.0))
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


@pytest.mark.parametrize("backend", rti.QP_BACKENDS)
def test_rti_with_soil_mismatch_and_soil_change(backend):
    # plant soil: friction angle 33 deg instead of 35 (mismatch); from t = 1.5 s dry
    # sand with its own (smaller) limit. The wheel keeps moving, no step ends beyond
    # the plant's tractive limit, and the torque respects the rate bound.
    sand = tracopt.soils.get("dry-sand")
    settings = ocp.OCPSettings(dynamics=SETTINGS.dynamics.__class__(zero_slip_sinkage=0.005,
                                                                    slip_sinkage=0.03))
    sc = Scenario(LUNAR, duration=3.0, external_force=((0.0, 0.5),), initial_slip=0.3,
                  soil_changes=((1.5, sand),), mismatch=(("friction_angle", 33.0),))
    run = simulate(rti.RTI(settings, qp_backend=backend), sc)
    assert run.failures == 0 and not run.stuck and run.limit_violations == 0
    assert run.limit[-1] == pytest.approx(sinkage_limit(settings.dynamics.wheel,
                                                        sand.replace(friction_angle=33.0)))
    assert np.abs(np.diff(run.torque)).max() <= settings.max_step + 1e-9
