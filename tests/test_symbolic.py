"""The symbolic model: exact AD derivatives, consistency of the SX and compiled paths,
use inside an IPOPT NLP."""

import casadi as ca
import numpy as np
import pytest

import tracopt
from tracopt.model.contact import BRAKING_LAYOUTS, contact_forces, force_function, layout_function
from tracopt.numeric.engine import evaluate

DRY = tracopt.soils.get("dry-sand")
LUNAR = tracopt.soils.get("lunar")
#: with a slip-dependent sinkage exponent (issue 13): derivatives in n_slip_* too
SLOPED = DRY.replace(n=0.8, n_slip_driving=0.6, n_slip_braking=1.2)
STATES = [(0.1, 0.1, 0.02, 0.5), (0.1, 0.1, 0.05, -0.4), (0.5, 0.2, 0.2, 0.9),
          (0.3, 0.1, 0.01, 0.0), (0.05, 0.05, 0.04, -0.95), (1.0, 0.3, 0.3, 0.05)]


@pytest.mark.parametrize("soil", [DRY, LUNAR, SLOPED], ids=["dry", "lunar", "n(s)"])
@pytest.mark.parametrize("r,b,h,s", STATES)
def test_ad_derivatives_against_central_differences(soil, r, b, h, s):
    f = force_function("general")
    x = ca.SX.sym("x", 4 + len(tracopt.Soil.parameter_names))
    out = ca.vertcat(*f(x[0], x[1], x[2], x[3], x[4:])[:3])
    jac = ca.Function("jacobian_fn", [x], [ca.jacobian(out, x)])
    val = ca.Function("value_fn", [x], [out])
    x0 = np.array([h, s, r, b, *soil.parameter_vector()])
    j_ad = np.asarray(jac(x0))
    j_fd = np.zeros_like(j_ad)
    for i in range(x0.size):
        step = 1e-6 * max(abs(x0[i]), 1e-3)
        e = np.zeros_like(x0)
        e[i] = step
        j_fd[:, i] = (np.asarray(val(x0 + e)) - np.asarray(val(x0 - e))).ravel() / (2 * step)
    # central differences of a ~1e-12-accurate model: truncation ~ step^2, rounding
    # ~ 1e-16/step; 1e-6 relative to the row scale is far above both
    scale = np.max(np.abs(j_ad), axis=1, keepdims=True) * np.abs(x0)[None, :].clip(1e-3)
    err = np.abs(j_ad - j_fd) * np.abs(x0)[None, :].clip(1e-3) / scale.max(axis=1, keepdims=True)
    assert err.max() < 1e-6, err.max()


@pytest.mark.parametrize("r,b,h,s", STATES)
def test_branch_functions_equal_general_function(r, b, h, s):
    p = DRY.parameter_vector()
    general = [float(v) for v in force_function("general")(h, s, r, b, p)]
    branch = [float(v) for v in force_function("driving" if s >= 0 else "braking")(h, s, r, b, p)]
    assert general == branch


def test_compiled_engine_equals_sx_function():
    # the engine sorts states to the branch function laid out for them (driving, or a
    # braking layout of layout_function); each must equal that SX function evaluated
    # by CasADi's virtual machine
    rng = np.random.default_rng(3)
    m = 400
    h = rng.uniform(0.005, 0.95, m) * 0.2
    s = rng.uniform(-1, 1, m)
    s[:100] = -rng.uniform(0.2, 0.6, 100)  # interior sign changes of j: every layout
    p = LUNAR.parameter_vector()
    num = np.array(evaluate("forces", h, s, 0.2, 0.15, p))
    codes = np.asarray(layout_function().map(m)(h[None, :], s[None, :], 0.2, 0.15, p)).ravel()
    modes = np.where(s >= 0, "driving",
                     np.array([f"braking_{BRAKING_LAYOUTS[int(c)]}" for c in codes]))
    assert set(modes) == {"driving", *(f"braking_{name}" for name in BRAKING_LAYOUTS)}
    for mode in set(modes):
        sel = np.flatnonzero(modes == mode)
        f = force_function(mode).map(sel.size)
        sx = np.array([np.asarray(v).ravel() for v in f(h[None, sel], s[None, sel], 0.2, 0.15, p)])
        # same expressions, compiled C vs CasADi's virtual machine: rounding only
        np.testing.assert_allclose(num[:, sel], sx, rtol=1e-12,
                                   atol=1e-12 * np.max(np.abs(sx)), err_msg=mode)


def test_braking_layouts_agree_with_general_function():
    # each specialised layout against the general braking function (different break
    # points and node counts): equal to the quadrature error, far below the 1e-9 target
    rng = np.random.default_rng(5)
    m = 200
    h = rng.uniform(0.005, 0.95, m) * 0.2
    s = -rng.uniform(0, 1, m)
    p = DRY.parameter_vector()
    num = np.array(evaluate("forces", h, s, 0.2, 0.15, p))
    sx = np.array([np.asarray(v).ravel()
                   for v in force_function("braking").map(m)(h[None, :], s[None, :], 0.2, 0.15, p)])
    scale = np.maximum(np.abs(sx[0]), np.abs(sx[1]))
    assert np.max(np.abs(num[:2] - sx[:2]) / scale) < 1e-10  # both within 1e-10 of exact


def test_no_nan_in_derivatives_at_the_edges():
    # s = -1 (locked wheel), s = 0 (branch switch), s = 1, h/r tiny and near 1
    f = force_function("general")
    x = ca.SX.sym("x", 2)
    out = ca.vertcat(*f(x[0], x[1], 0.1, 0.1, DRY.parameter_vector())[:3])
    jac = ca.Function("jacobian_fn", [x], [ca.jacobian(out, x), ca.hessian(out[0], x)[0]])
    for h in (1e-5, 0.02, 0.099):
        for s in (-1.0, -1e-12, 0.0, 1e-12, 1.0):
            j, hess = jac([h, s])
            assert np.all(np.isfinite(np.asarray(j))) and np.all(np.isfinite(np.asarray(hess))), (h, s)


def test_symbolic_model_inside_ipopt_nlp():
    # the slip that maximises DP at fixed sinkage, against a dense scan of the numeric path
    s = ca.SX.sym("s")
    dp = contact_forces(0.02, s, 0.1, 0.1, DRY.parameter_vector(), mode="driving")["drawbar_pull"]
    solver = ca.nlpsol("best_slip", "ipopt", {"x": s, "f": -dp},
                       {"ipopt.print_level": 0, "print_time": False, "ipopt.tol": 1e-12})
    sol = solver(x0=0.5, lbx=0.0, ubx=1.0)
    assert solver.stats()["success"], solver.stats()["return_status"]
    scan = np.linspace(0, 1, 2001)
    best = tracopt.wheel_forces(tracopt.Wheel(0.1, 0.1), DRY, 0.02, scan).drawbar_pull.max()
    assert -float(sol["f"]) >= best - 1e-9


def test_load_balance_expression_matches_numeric_solver():
    s = ca.MX.sym("s")
    h = tracopt.LoadBalance(40.0).expression(s, 0.1, 0.1, LUNAR.parameter_vector())
    f = ca.Function("h", [s], [h, ca.jacobian(h, s)])
    for slip in (-0.5, 0.0, 0.3, 0.8):
        hs, dhds = (float(v) for v in f(slip))
        ref = float(tracopt.sinkage_for_load(tracopt.Wheel(0.1, 0.1), LUNAR, 40.0, slip))
        assert hs == pytest.approx(ref, rel=1e-10)
        if slip == 0.0:
            continue  # the curvature in s jumps at s = 0 (driving/braking): no central FD
        # the numeric root is converged to ~1e-12 relative: a 1e-4 step keeps the
        # quotient's rounding at ~1e-8 and its truncation error at ~1e-8
        d = 1e-4
        fd = (float(tracopt.sinkage_for_load(tracopt.Wheel(0.1, 0.1), LUNAR, 40.0, slip + d))
              - float(tracopt.sinkage_for_load(tracopt.Wheel(0.1, 0.1), LUNAR, 40.0, slip - d))) / (2 * d)
        assert dhds == pytest.approx(fd, rel=1e-6)


def test_simd_kernels_and_scalar_compiled_path_agree(monkeypatch):
    # the two numeric back ends evaluate the same SX expressions: rounding only
    import tracopt.numeric.engine as engine

    rng = np.random.default_rng(5)
    h = rng.uniform(0.005, 0.95, 200) * 0.3
    s = rng.uniform(-1, 1, 200)
    args = (h, s, 0.3, 0.2, DRY.parameter_vector())
    default = engine.evaluate("forces", *args)
    load_default = engine.evaluate("load", *args)
    monkeypatch.setattr(engine, "_kernel", lambda *a: None)
    scalar = engine.evaluate("forces", *args)
    load_scalar = engine.evaluate("load", *args)
    for a, b in zip(default + load_default, scalar + load_scalar):
        np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-12 * np.max(np.abs(b)))


@pytest.mark.parametrize("mode", ["general", "braking", "braking_root", "braking_noroot",
                                  "braking_root_left", "braking_root_right", "driving"])
def test_reverse_and_forward_derivatives_finite_in_every_mode(mode):
    # IPOPT takes objective gradients in reverse mode: an if_else (or fmin/fmax) passes a
    # zero weight to the unused branch, and 0 * inf = NaN, so the unused branch must have
    # finite derivatives too. Every output, with respect to every input (h, s, r, b and
    # the soil parameters), at driving and braking states of both kinds.
    f = force_function(mode)
    nx = 4 + len(tracopt.Soil.parameter_names)
    x = ca.SX.sym("x", nx)
    out = ca.vertcat(*f(x[0], x[1], x[2], x[3], x[4:])[:3])
    fwd = ca.Function("fwd", [x], [ca.jtimes(out, x, ca.DM.ones(nx))])
    rev = ca.Function("rev", [x], [ca.jtimes(out, x, ca.DM.ones(3), True)])
    grad = ca.Function("grad", [x], [ca.gradient(out[0], x)])
    states = [(0.02, 0.3), (0.05, 0.9), (0.02, 0.0), (0.02, -0.3), (0.09, -0.5),
              (0.06, -0.99), (0.001, -0.05)]
    layout = layout_function()
    tested = 0
    for soil in (DRY, LUNAR, SLOPED):
        for h, s in states + [(0.095, -0.9), (0.09, -0.2), (0.055, -0.2), (0.075, -0.3)]:
            x0 = [h, s, 0.1, 0.1, *soil.parameter_vector()]
            if mode == "driving" and s < 0 or mode == "braking" and s >= 0:
                continue
            if mode.startswith("braking_"):  # a layout: only the states it is built for
                code = int(layout(h, s, 0.1, 0.1, soil.parameter_vector()))
                if s >= 0 or BRAKING_LAYOUTS[code] != mode[len("braking_"):]:
                    continue
            tested += 1
            for fn in (fwd, rev, grad):
                val = np.asarray(fn(x0))
                assert np.all(np.isfinite(val)), (mode, fn.name(), h, s, val.ravel())
    assert tested > 0


def test_modes_as_strings_and_as_enum_build_the_same_function():
    from tracopt.model.contact import MODES, Mode

    assert MODES == tuple(m.value for m in Mode)
    for mode in Mode:
        # one function per mode, whether named by its value or by the enum
        assert force_function(mode.value) is force_function(mode)
        assert force_function(mode).name() == f"tracopt_forces_{mode.value}"
    x = (0.03, 0.4, 0.1, 0.1, DRY.parameter_vector())
    by_name = contact_forces(*x, mode="driving")["drawbar_pull"]
    by_enum = contact_forces(*x, mode=Mode.DRIVING)["drawbar_pull"]
    assert float(by_name) == float(by_enum)


@pytest.mark.parametrize("mode", ["drive", "braking_left", None, 3])
def test_unknown_mode_is_an_input_error(mode):
    from tracopt.common.errors import InputError

    with pytest.raises(InputError, match=r"mode must be one of \('general', 'driving'"):
        contact_forces(0.02, 0.3, 0.1, 0.1, DRY.parameter_vector(), mode=mode)
    with pytest.raises(InputError, match="mode must be one of"):
        force_function(mode)


def test_layout_codes_index_braking_layouts():
    from tracopt.model.contact import Layout, Mode

    assert [lay.code for lay in Layout] == list(range(len(BRAKING_LAYOUTS)))
    assert [lay.value for lay in Layout] == list(BRAKING_LAYOUTS)
    assert all(Mode.for_layout(lay).layout is lay for lay in Layout)
    assert Mode.BRAKING.layout is None and Mode.DRIVING.layout is None
    assert not Mode.DRIVING.brakes and Mode.GENERAL.drives and Mode.GENERAL.brakes


def test_braking_interior_zero_against_a_dense_scan():
    # the criterion of braking_has_interior_zero against the sign of
    # g(theta) = u (theta_f - theta) - (sin theta_f - sin theta) on a dense grid
    from tracopt.model.contact import braking_has_interior_zero

    rng = np.random.default_rng(11)
    theta_f = rng.uniform(0.05, 1.5, 400)
    slip = -rng.uniform(0.001, 0.999, 400)
    got = braking_has_interior_zero(theta_f, slip)
    for tf, s, has in zip(theta_f, slip, got):
        theta = np.linspace(0, tf, 20001)[:-1]  # theta_f itself is the trivial zero
        g = (1 + s) * (tf - theta) - (np.sin(tf) - np.sin(theta))
        # g is concave with g(theta_f) = 0: a sign change inside iff g(0) < 0 and g > 0
        # somewhere (skip the states where either is within rounding of the grid)
        if abs(g[0]) < 1e-9 or abs(np.cos(tf) - (1 + s)) < 1e-3:
            continue
        assert has == bool((g < 0).any() and (g > 0).any()), (tf, s)
    assert got.any() and not got.all()


def test_slip_exponent_through_limit_design_and_mpc():
    """n(s) reaches every consumer of the soil vector: a tractive limit, a design and a
    short MPC closed loop, each checked against the independent reference (limit,
    design) or for its properties (MPC)."""
    from reference import reference_forces

    from tracopt.design import DesignSpec, MassModel, design
    from tracopt.mpc import RTI, OCPSettings, Scenario, simulate

    def ref(wheel, soil, h, s):
        return reference_forces(wheel.radius, wheel.width, soil.n, soil.k_c, soil.k_phi,
                                soil.cohesion, soil.friction_angle,
                                soil.shear_deformation_modulus, soil.c1, soil.c2, h, s,
                                n_slip_driving=soil.n_slip_driving,
                                n_slip_braking=soil.n_slip_braking)

    wheel = tracopt.Wheel(0.1, 0.1)
    soil = DRY.replace(n=0.9, n_slip_driving=0.4, n_slip_braking=0.8)
    lim = tracopt.tractive_limit(wheel, soil, slip=1.0)
    at = ref(wheel, soil, lim.sinkage, 1.0)
    assert lim.status == "optimal"
    # DP = 0 at the limit, in the reference's model: the force model's 1e-9 target
    assert abs(at.drawbar_pull) <= 1e-9 * at.vertical_force
    # the driving slope moves the limit at s = 1 (n(1) = 1.3 instead of 0.9)
    const = tracopt.tractive_limit(wheel, soil.replace(n_slip_driving=0.0), slip=1.0)
    assert abs(const.sinkage_ratio - lim.sinkage_ratio) > 1e-3

    lunar = LUNAR.replace(n_slip_driving=0.5)
    spec = DesignSpec(load=50.0, objective="mass", radius=(0.05, 0.4), width=(0.03, 0.3),
                      slip_max=0.3, drawbar_pull_fraction=0.15,
                      mass_model=MassModel(density=2700.0, rim_thickness=0.002,
                                           side_thickness=0.001))
    res = design(spec, lunar)
    assert res.ok, res.message
    pt = res.points[0]
    at = ref(tracopt.Wheel(res.radius, res.width), lunar, pt.sinkage, pt.slip)
    # the design's load balance and pull requirement hold in the reference model
    assert at.vertical_force == pytest.approx(50.0, rel=1e-8)
    assert at.drawbar_pull >= 0.15 * 50.0 * (1 - 1e-8)

    settings = OCPSettings(horizon=10, dt=0.1, margin=0.1)
    scenario = Scenario(LUNAR.replace(n_slip_driving=0.3, n_slip_braking=0.5), duration=2.0,
                        speed_reference=0.1, external_force=((0.0, 3.0),), initial_slip=0.2)
    m = simulate(RTI(settings), scenario).metrics()
    assert m["failures"] == 0 and not m["stuck"] and m["limit_violations"] == 0
    assert m["distance"] > 0.15  # it moves at about the 0.1 m/s it is asked for
