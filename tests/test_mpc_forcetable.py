"""The tabulated prediction forces (tracopt.mpc.forcetable) and the RTI in table mode."""

import casadi as ca
import numpy as np
import pytest
from reference import reference_forces
from scipy.interpolate import RectBivariateSpline

import tracopt
from tracopt.model.contact import force_function
from tracopt.mpc import codegen, forcetable, ocp
from tracopt.mpc.dynamics import PREDICTION_QUADRATURE, WheelDynamics

LUNAR = tracopt.soils.get("lunar")
SAND = tracopt.soils.get("dry-sand")
TABLE = ocp.OCPSettings(prediction_forces="table")
DYN = TABLE.dynamics


def _table(soil, dyn=DYN):
    return np.asarray(forcetable.table_function(dyn, PREDICTION_QUADRATURE)(
        soil.parameter_vector())).ravel()


def _points(n, seed=0):
    rng = np.random.default_rng(seed)
    return rng.uniform(0.03, 0.6, n) * DYN.radius, rng.uniform(0.0, 0.8, n)


@pytest.mark.parametrize("soil", [LUNAR, SAND])
def test_table_is_the_not_a_knot_spline_of_fitpack(soil):
    # FITPACK's interpolating bicubic spline (s = 0: knots at the nodes but the second
    # and the second-last, i.e. not-a-knot) on the same node values: an independent
    # implementation of the same spline, equal to rounding
    lay = forcetable.table_layout(DYN)
    tab = _table(soil)
    h, s = _points(500)
    got = np.asarray(forcetable.forces_function(DYN).map(h.size)(h, s, tab))
    theta = np.arccos(1.0 - h / DYN.radius)
    for m, force in enumerate(lay.forces):
        start = lay.offset(force, "value")
        values = tab[start:start + lay.block].reshape(lay.n_angle, lay.n_slip, order="F")
        spline = RectBivariateSpline(lay.angle, lay.slip, values, kx=3, ky=3, s=0)
        ref = spline.ev(theta, s)
        np.testing.assert_allclose(got[m], ref, rtol=0, atol=1e-11 * np.abs(ref).max())


@pytest.mark.parametrize("soil", [LUNAR, SAND])
def test_table_is_within_its_stated_error_of_the_quadrature(soil):
    # the tabulated forces against the quadrature they tabulate, over the accuracy
    # domain of docs/mpc.md: measured 0.0024 N (DP) and 2.3e-4 N m (T); the module's
    # stated bounds 0.005 N and 1e-3 N m
    h, s = _points(2000, seed=1)
    got = np.asarray(forcetable.forces_function(DYN).map(h.size)(h, s, _table(soil)))
    out = force_function("driving", PREDICTION_QUADRATURE).map(h.size)(
        h, s, DYN.radius, DYN.wheel.width, soil.parameter_vector())
    assert np.abs(got[0] - np.asarray(out[0]).ravel()).max() < 5e-3
    assert np.abs(got[1] - np.asarray(out[2]).ravel()).max() < 1e-3


def test_table_against_the_independent_reference():
    # the tabulated prediction forces against tests/reference.py (adaptive quadrature of
    # the model): the quadrature's own error (0.033 N, docs/mpc.md) plus the table's
    F = forcetable.forces_function(DYN)
    tab = _table(LUNAR)
    for hr, s in [(0.1, 0.1), (0.25, 0.35), (0.4, 0.5), (0.55, 0.7)]:
        dp, t = (float(v) for v in np.asarray(F(hr * DYN.radius, s, tab)).ravel())
        ref = reference_forces(0.1, 0.1, LUNAR.n, LUNAR.k_c, LUNAR.k_phi, LUNAR.cohesion,
                               LUNAR.friction_angle, LUNAR.shear_deformation_modulus,
                               LUNAR.c1, LUNAR.c2, hr * 0.1, s)
        assert abs(dp - ref.drawbar_pull) < 0.05
        assert abs(t - ref.torque) < 2e-3 * ref.abs_torque_scale + 1e-3


def test_load_model_tabulates_the_vertical_force():
    dyn = WheelDynamics(sinkage_model="load", load=40.0)
    lay = forcetable.table_layout(dyn)
    assert lay.forces == ("drawbar_pull", "torque", "vertical_force")
    tab = _table(LUNAR, dyn)
    h, s = 0.03, 0.3
    fz = float(np.asarray(forcetable.forces_function(dyn)(h, s, tab)).ravel()[2])
    ref = float(force_function("driving", PREDICTION_QUADRATURE)(
        h, s, 0.1, 0.1, LUNAR.parameter_vector())[1])
    assert fz == pytest.approx(ref, rel=1e-3)


def test_tabulated_interval_jacobian_against_finite_differences():
    # the SX stages of the tabulated interval (chain rule through RK4) against central
    # differences of the value-only MX interval (rk4 of the tabulated rates)
    f = forcetable.interval_function(TABLE)
    jac = codegen.interval_jacobian_function(TABLE)
    tab = _table(LUNAR)
    for x in (np.array([0.1, 1.4, 0.025]), np.array([0.05, 1.9, 0.04])):
        u, fe = 3.0, 3.0
        xn, A, B = (np.asarray(z) for z in jac(x, u, fe, tab))
        np.testing.assert_allclose(xn.ravel(), np.asarray(f(x, u, fe, tab)).ravel(),
                                   rtol=1e-14, atol=1e-15)
        fd = np.zeros((3, 4))
        for j in range(4):
            step = 1e-6 * max(1.0, abs(np.r_[x, u][j]))
            dz = np.zeros(4)
            dz[j] = step
            hi = np.asarray(f(x + dz[:3], u + dz[3], fe, tab)).ravel()
            lo = np.asarray(f(x - dz[:3], u - dz[3], fe, tab)).ravel()
            fd[:, j] = (hi - lo) / (2 * step)
        # truncation ~ step^2 |f'''| and rounding ~ 1e-16 / step (as for the quadrature)
        np.testing.assert_allclose(np.hstack([A, B]), fd, rtol=1e-5, atol=1e-6)


def test_tabulated_qp_equals_the_ad_reference_and_the_generated_code():
    # the QP data of table mode (SX stages, generated C with -march=native) against the
    # QP built by CasADi's AD on the whole OCP with the value-only tabulated intervals
    st = ocp.OCPSettings(horizon=4, prediction_forces="table")
    lay = ocp.layout(st)
    w, p = ca.MX.sym("w", lay.n_w), ca.MX.sym("p", ocp.NP)
    tab = ca.MX.sym("tab", forcetable.table_layout(st.dynamics).size)
    X, U, _ = ocp.stage_matrices(st, w)
    step = forcetable.interval_function(st)
    xf = ca.horzcat(*[step(X[:, k], U[k], p[ocp.PARAMETERS.external_force], tab)
                      for k in range(st.horizon)])
    g, R = ocp.constraints_and_residuals(st, w, p, xf)
    ref = ca.Function("ref", [w, p, tab], [ca.jacobian(R, w), R, ca.jacobian(g, w), g])
    x = np.array([0.1, 1.4, 0.025])
    wv = ocp.initial_guess(st, x, 3.0) + 1e-3 * np.random.default_rng(2).standard_normal(lay.n_w)
    pv = ocp.parameters(x, 3.0, 0.1, 3.0, LUNAR, 0.5)
    tv = _table(LUNAR, st.dynamics)
    JR, Rv, Jg, gv = (np.asarray(z.full()) for z in ref(wv, pv, tv))
    D = codegen.variable_scale(st)
    for fn in (codegen.qp_nonzeros_function(st), codegen.generated(st, "qp-nonzeros")):
        P, q, G, h, A, b = (np.asarray(ca.DM(z).full()) for z in fn(wv, pv, tv))
        Pref = D[:, None] * (2 * JR.T @ JR + codegen.REGULARISATION * np.eye(lay.n_w)) * D
        qref = D * (2 * JR.T @ Rv).ravel() + D * ocp.linear_cost_weights(st)
        # the same derivatives in another operation order: equal to rounding
        np.testing.assert_allclose(P, np.triu(Pref), rtol=1e-10, atol=1e-10 * np.abs(Pref).max())
        np.testing.assert_allclose(q.ravel(), qref, rtol=1e-10, atol=1e-10 * np.abs(qref).max())
        np.testing.assert_allclose(A, Jg[lay.eq] * D, rtol=1e-10, atol=1e-12)
        np.testing.assert_allclose(b.ravel(), -gv[lay.eq].ravel(), rtol=1e-10, atol=1e-13)
        del G, h


def test_rti_in_table_mode_rebuilds_the_table_on_a_soil_change():
    # the RTI's QP data take the table of the step's soil: after a soil change (reset,
    # to start cold) the step equals that of a new RTI on the new soil, and a new Soil
    # object with the same numbers gives the same step as the first
    from tracopt.mpc.rti import RTI

    st = ocp.OCPSettings(horizon=5, prediction_forces="table")
    args = ([0.1, 1.45, 0.028], 3.0, 0.1, 3.0)

    def new():  # a new OSQP solver every step: the same data give the same numbers
        return RTI(st, compiled=False, qp_backend="qpsolvers")

    rti = new()
    first = rti.step(*args, LUNAR, 0.5)
    rti.reset()
    assert rti.step(*args, LUNAR.replace(), 0.5).torque == first.torque
    rti.reset()
    sand = rti.step(*args, SAND, 0.3)
    assert sand.torque == new().step(*args, SAND, 0.3).torque
    assert abs(sand.torque - first.torque) > 1e-3  # another soil, another QP


def test_table_mode_is_refused_where_it_is_not_implemented():
    with pytest.raises(ValueError, match="prediction_forces must be one of 'quadrature', "
                                         "'table', got 'spline'"):
        ocp.OCPSettings(prediction_forces="spline")
    from tracopt.mpc.nmpc import NMPC

    for hessian in ("exact", "exact-sx"):
        with pytest.raises(ValueError, match="the NMPC needs prediction_forces='quadrature'"):
            NMPC(TABLE, hessian=hessian)
