"""The NMPC on a firm soil (phi = 45 deg, K = 8.9 mm: the told soil of mpc-adaptive-wrong-soil).

Two causes of its failed IPOPT solves, and the option that removes them:

1. one RK4 step per 0.1 s is unstable for the stiff slip mode of the firm soil
   (eigenvalues of the plant's accurate model by finite differences, independent of
   the prediction's symbolic Jacobian);
2. the kink of max(s, 0) at s = 0 in the prediction's forces: the optimum holds a
   predicted slip at its bound 0, and IPOPT, whose Newton steps need a smooth problem,
   cycles there (dual infeasibility ~1, primal 1e-7) until its iteration limit.

``OCPSettings(substeps=4, slip_smoothing=0.01)`` (what the problem files of the firm
soil select) solves every step of the wrong-soil scenario.
"""

import dataclasses

import casadi as ca
import numpy as np
import pytest
import tomllib

import tracopt
from tracopt.app.problems import ProblemError, load_problem, parse_problem
from tracopt.common.errors import InputError
from tracopt.mpc import dynamics, ocp
from tracopt.mpc.codegen import interval_jacobian_function
from tracopt.mpc.layout import parameters
from tracopt.mpc.nmpc import NMPC, derivative_functions
from tracopt.mpc.simulate import simulate

FIRM = dataclasses.replace(tracopt.soils.get("lunar"), friction_angle=45.0,
                           shear_deformation_modulus=0.0089)
DYN = dynamics.WheelDynamics(zero_slip_sinkage=0.01, slip_sinkage=0.07)
WRONG = "problems/mpc-adaptive-wrong-soil.toml"
#: The first (noisy, seed 1) measurement of mpc-adaptive-wrong-soil and the torque before it.
X_FIRST = np.array([0.10034558, 1.26027023, 0.02416522])
U_FIRST = 2.0714837859419366


def _rk4_amplification(z):
    """RK4's stability function R(z) (Hairer & Wanner, Sec. IV.2)."""
    return 1 + z + z * z / 2 + z ** 3 / 6 + z ** 4 / 24


def _fd_jacobian(soil, x, u=5.0, f=3.0):
    x = np.asarray(x, float)
    steps = np.array([1e-6, 1e-5, 1e-7])
    cols = []
    for i in range(3):
        e = np.zeros(3)
        e[i] = steps[i]
        cols.append((dynamics.plant_rates(DYN, soil, x + e, u, f)
                     - dynamics.plant_rates(DYN, soil, x - e, u, f)) / (2 * steps[i]))
    return np.column_stack(cols)


def _state(slip, v=0.1):
    return [v, v / (DYN.radius * (1 - slip)), 0.01 + 0.07 * slip]


@pytest.mark.parametrize("slip", [0.02, 0.05])
def test_one_rk4_step_is_unstable_on_the_firm_soil_and_four_are_not(slip):
    dt = 0.1
    lam = np.linalg.eigvals(_fd_jacobian(FIRM, _state(slip)))
    assert np.max(np.abs(_rk4_amplification(lam * dt))) > 1.0       # one step amplifies
    assert np.max(np.abs(_rk4_amplification(lam * dt / 4))) <= 1.0  # four damp every mode
    lam_lunar = np.linalg.eigvals(_fd_jacobian(tracopt.soils.get("lunar"), _state(slip)))
    assert np.max(np.abs(_rk4_amplification(lam_lunar * dt))) <= 1.0  # lunar: one suffices


def test_smooth_positive_slip_against_max():
    d = 0.01
    s = np.linspace(-0.5, 0.5, 2001)
    sp = np.asarray(dynamics.smooth_positive_slip(ca.DM(s), d)).ravel()
    exact = np.maximum(s, 0.0)
    assert np.all(sp > exact) and np.max(sp - exact) == pytest.approx(d / 2, rel=1e-12)
    far = np.abs(s) > 10 * d
    assert np.all(sp[far] - exact[far] <= d * d / (4 * np.abs(s[far])) + 1e-15)


def test_default_settings_are_those_before_the_option():
    # the repr names the generated code: the default settings' repr has no new field
    assert "slip_smoothing" not in repr(ocp.OCPSettings())
    assert "slip_smoothing=0.01" in repr(ocp.OCPSettings(slip_smoothing=0.01))
    st = ocp.OCPSettings(horizon=2)
    f0 = dynamics.prediction_function(st.dynamics)
    x = ca.SX.sym("x", 3)
    args = (x, 3.0, 2.0, FIRM.parameter_vector())
    # slip_smoothing 0 is max(s, 0) itself: the same expression graph
    assert str(dynamics.prediction_function(st.dynamics, st.quadrature, 0.0)(*args)) \
        == str(f0(*args))


@pytest.mark.parametrize("bad", [-0.01, 0.2, float("nan")])
def test_bad_slip_smoothing_is_one_input_error(bad):
    with pytest.raises(InputError, match="slip_smoothing"):
        ocp.OCPSettings(slip_smoothing=bad)


def test_rti_and_export_refuse_slip_smoothing():
    st = ocp.OCPSettings(horizon=2, slip_smoothing=0.01)
    with pytest.raises(InputError, match="slip_smoothing=0.01 serves the NMPC only"):
        interval_jacobian_function(st)
    text = open(WRONG).read().replace('"pi", "baseline"]', '"pi", "baseline", "rti"]')
    with pytest.raises(ProblemError, match="slip_smoothing = 0.01 serves the IPOPT"):
        parse_problem(tomllib.loads(text), WRONG)


def test_derivative_functions_against_casadi_ad_on_the_whole_ocp():
    # the structured Jacobian and Hessian of the smoothed OCP (interval derivatives
    # mapped, model-free part assembled) against CasADi's AD on the whole MX graph
    st = ocp.OCPSettings(horizon=3, substeps=2, slip_smoothing=0.01)
    d = ocp.discretise(st)
    lay = d.layout
    rng = np.random.default_rng(3)
    w = np.zeros(lay.n_w)
    w[lay.x] = [0.1, 1.15, 0.015] * (1 + 0.05 * rng.standard_normal((st.horizon + 1, 3)))
    w[lay.x[1, :]] = [0.1, 0.99, 0.011]  # slip about -0.01: the smoothed region
    w[lay.u] = rng.uniform(0.5, 3.0, st.horizon)
    w[lay.e.ravel()] = rng.uniform(0.0, 0.01, lay.e.size)
    p = parameters(w[lay.x[0]], 1.0, 0.1, 3.0, FIRM, 0.8)
    lam_g = rng.standard_normal(d.g.numel())
    fns = derivative_functions(st)
    lf, lg = ca.MX.sym("lf"), ca.MX.sym("lg", d.g.numel())
    ref_jac = ca.Function("rj", [d.w, d.p], [ca.jacobian(d.g, d.w)])
    ref_hess = ca.Function("rh", [d.w, d.p, lf, lg],
                           [ca.triu(ca.hessian(lf * d.cost + ca.dot(lg, d.g), d.w)[0])])
    g, jg = fns["jac_g"](w, p)
    np.testing.assert_allclose(np.asarray(g).ravel(), np.asarray(fns["g"](w, p)).ravel(),
                               rtol=1e-12, atol=1e-14)
    J, Jr = np.asarray(ca.densify(jg)), np.asarray(ca.densify(ref_jac(w, p)))
    np.testing.assert_allclose(J, Jr, rtol=1e-9, atol=1e-9 * np.abs(Jr).max())
    H = np.asarray(ca.densify(fns["hess_exact"](w, p, 0.7, lam_g)))
    Hr = np.asarray(ca.densify(ref_hess(w, p, 0.7, lam_g)))
    np.testing.assert_allclose(H, Hr, rtol=1e-9, atol=1e-9 * np.abs(Hr).max())
    ref_grad = ca.Function("rg", [d.w, d.p], [ca.gradient(d.cost, d.w)])
    _, grad = fns["grad_f"](w, p)
    np.testing.assert_allclose(np.asarray(grad).ravel(), np.asarray(ref_grad(w, p)).ravel(),
                               rtol=1e-12, atol=1e-12)


def test_the_kink_at_zero_slip_keeps_ipopt_from_converging_and_the_smoothing_does_not():
    # the first measured state of the wrong-soil scenario, four RK4 steps (stable):
    # with max(s, 0) IPOPT ends at its iteration limit with the predicted slip at 0
    # (the soft bound s >= 0, at the kink); with the smoothing it converges
    st = load_problem(WRONG).settings
    assert st.substeps == 4 and st.slip_smoothing == 0.01
    kinked = dataclasses.replace(st, slip_smoothing=0.0)
    res = NMPC(kinked, hessian="exact-sx").step(X_FIRST, U_FIRST, 0.1, 3.0, FIRM, 0.8955)
    assert not res.success and res.status == "Maximum_Iterations_Exceeded"
    lay = ocp.layout(st)
    s = dynamics.state_slip(st.dynamics, res.plan[lay.x])
    assert np.all(np.sort(np.abs(s[1:]))[:2] < 1e-4)  # two predicted slips at the kink
    res = NMPC(st).step(X_FIRST, U_FIRST, 0.1, 3.0, FIRM, 0.8955)
    assert res.success, res.status
    # the plan meets the plant: its next state is the plant's (accurate model, 20 RK4
    # steps) from x0 under the plan's first torque, to the prediction's error
    plant = dynamics.plant_step_function(st.dynamics, st.dt, 20)
    x1 = np.asarray(plant(X_FIRST, res.plan[lay.u[0]], 3.0, FIRM.parameter_vector())).ravel()
    np.testing.assert_allclose(res.plan[lay.x[1]], x1, rtol=0.02, atol=2e-4)


def test_nmpc_on_the_firm_soil_short_closed_loop():
    # 2 s of the wrong-soil scenario's "nmpc" (told the firm soil): every step solves
    p = load_problem(WRONG)
    run = simulate(NMPC(p.settings), dataclasses.replace(p.scenario, duration=2.0))
    assert run.failures == 0, run.statuses
    assert not run.stuck and run.true_limit_violations == 0


@pytest.mark.slow
def test_nmpc_on_the_firm_soil_whole_scenario():
    # all 100 steps of mpc-adaptive-wrong-soil's "nmpc": none fails (100 of 100 with
    # one RK4 step and max(s, 0), 83 of 100 with four RK4 steps and max(s, 0))
    p = load_problem(WRONG)
    run = simulate(NMPC(p.settings), p.scenario)
    assert run.failures == 0, run.statuses
    assert not run.stuck and run.true_limit_violations == 0
