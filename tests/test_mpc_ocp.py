"""The OCP's layout (tracopt.mpc.ocp): shifted multipliers, the parameter vector, soil size."""

import json
import os
import subprocess
import sys
import textwrap

import casadi as ca
import numpy as np
import pytest

import tracopt
from tracopt import Soil
from tracopt.mpc import nmpc, ocp
from tracopt.mpc.dynamics import STATES

LUNAR = tracopt.soils.get("lunar")


def _g_and_jacobian(settings):
    dis = ocp.discretise(settings)
    return ca.Function("g_jac", [dis.w, dis.p], [dis.g, ca.jacobian(dis.g, dis.w)])


def test_shifted_multipliers_belong_to_the_constraints_they_are_passed_for():
    # The problem one interval later, at w' = w shifted and the measurement that the
    # prediction F(x_0, u_0) stands for (u_prev' = u_0), holds the same constraints as
    # the previous one, one stage earlier: row j of g(w', p') is row shift[j] of
    # g(w, p), in value and in its derivatives with respect to the variables that
    # moved (w'[i] = w[shift_w[i]]). Only the rows of the last stage (those that
    # depend on x_N or u_{N-1}, found from the Jacobian) are repeated, and there are
    # nx + 4 of them (one gap, sinkage, slip above and below, torque rate).
    st = ocp.OCPSettings(horizon=4)
    lay = ocp.layout(st)
    rng = np.random.default_rng(11)
    x = np.array([0.1, 1.4, 0.025])
    w = ocp.initial_guess(st, x, 3.0) * (1 + 0.05 * rng.standard_normal(lay.n_w))
    w[lay.e.ravel()] = 0.01 * rng.random(lay.e.size)
    p = ocp.parameters(x, 2.5, 0.1, 3.0, LUNAR, 0.5)
    x_pred = ocp.interval_function(st)(w[lay.x[0]], w[lay.u[0]], 3.0, LUNAR.parameter_vector())
    p_next = ocp.parameters(np.asarray(x_pred).ravel(), w[lay.u[0]], 0.1, 3.0, LUNAR, 0.5)
    w_shift = ocp.shift_index(st)
    fn = _g_and_jacobian(st)
    g0, J0 = (np.asarray(z.full()) for z in fn(w, p))
    g1, J1 = (np.asarray(z.full()) for z in fn(w[w_shift], p_next))
    g0, g1 = g0.ravel(), g1.ravel()
    shift = ocp.constraint_shift_index(st)
    last = (J0[:, lay.x[-1]] != 0).any(axis=1) | (J0[:, lay.u[-1]] != 0)
    assert last.sum() == len(STATES) + 4
    np.testing.assert_array_equal(shift[last], np.flatnonzero(last))
    moved = np.flatnonzero(w_shift != np.arange(lay.n_w))
    rows = np.flatnonzero(~last)
    # the same expressions of the same numbers: equal to rounding
    np.testing.assert_allclose(g1[rows], g0[shift[rows]], rtol=1e-12, atol=1e-13)
    np.testing.assert_allclose(J1[np.ix_(rows, moved)], J0[np.ix_(shift[rows], w_shift[moved])],
                               rtol=1e-12, atol=1e-13)


class _Recording:
    """Stands in for the NMPC's IPOPT solver: records each call's arguments and result."""

    def __init__(self, solver):
        self.solver, self.calls = solver, []

    def __call__(self, **arguments):
        out = self.solver(**arguments)
        self.calls.append((arguments, out))
        return out

    def stats(self):
        return self.solver.stats()


def test_nmpc_warm_start_uses_the_ocp_multiplier_shift():
    # the multipliers IPOPT gets at a shifted step are those of the previous solution
    # moved by ocp.constraint_shift_index (the one definition, tested above)
    st = ocp.OCPSettings()
    controller = nmpc.NMPC(st)
    controller.solver = spy = _Recording(controller.solver)
    args = (np.array([0.1, 1.45, 0.028]), 3.0, 0.1, 3.0, LUNAR, 0.5)
    first = controller.step(*args)
    second = controller.step(*args)
    assert first.success and second.success
    previous = np.asarray(spy.calls[0][1]["lam_g"]).ravel()
    np.testing.assert_array_equal(spy.calls[1][0]["lam_g0"],
                                  previous[ocp.constraint_shift_index(st)])
    previous_x = np.asarray(spy.calls[0][1]["lam_x"]).ravel()
    np.testing.assert_array_equal(spy.calls[1][0]["lam_x0"], previous_x[ocp.shift_index(st)])


def test_parameter_vector_layout():
    # every entry where ocp.PARAMETERS says, the soil block as long as Soil.parameter_names
    p = ocp.parameters([0.1, 1.4, 0.02], 3.0, 0.2, 4.0, LUNAR, 0.45)
    at = ocp.PARAMETERS
    assert p.size == ocp.NP == len(STATES) + 4 + len(Soil.parameter_names)
    np.testing.assert_array_equal(p[at.state], [0.1, 1.4, 0.02])
    assert (p[at.torque], p[at.speed_reference], p[at.external_force], p[at.bound]) == \
        (3.0, 0.2, 4.0, 0.45)
    assert Soil.from_vector(p[at.soil]).as_dict() == pytest.approx(LUNAR.as_dict())


# A soil vector two entries longer (a later issue adds two parameters): the model reads
# its first entries, tracopt.mpc must only pass the vector on. Run in a fresh
# process, the names patched before tracopt.mpc is imported; no compilation (the
# uncompiled CasADi functions, same values).
_GROWN_SOIL = textwrap.dedent("""
    import json, sys
    import numpy as np
    import tracopt
    assert "tracopt.mpc" not in sys.modules
    soil = tracopt.soils.get("lunar")
    if sys.argv[1] == "grown":
        import tracopt.model.contact as contact
        import tracopt.model.soil as soil_module
        names = soil_module.SOIL_PARAMETERS + ("future_1", "future_2")
        soil_module.SOIL_PARAMETERS = contact.SOIL_PARAMETERS = names
        soil_module.Soil.parameter_names = names
        soil_module.Soil.as_dict = lambda self: {k: getattr(self, k, 0.0)
                                                 for k in self.parameter_names}
        assert len(soil.parameter_vector()) == len(names)
    from tracopt.mpc import NMPC, RTI, OCPSettings
    from tracopt.mpc.dynamics import plant_step_function
    st = OCPSettings(horizon=2)
    args = ([0.1, 1.45, 0.028], 3.0, 0.1, 3.0, soil, 0.5)
    out = {}
    for name, c in [("rti", RTI(st, compiled=False)),
                    ("rti-osqp", RTI(st, qp_backend="osqp", compiled=False)),
                    ("nmpc", NMPC(st))]:
        steps = [c.step(*args), c.step(*args)]
        out[name] = [[r.success, r.torque] for r in steps]
    x = plant_step_function(st.dynamics, 0.1, 2)([0.1, 1.45, 0.028], 3.0, 3.0,
                                                 soil.parameter_vector())
    out["plant"] = np.asarray(x).ravel().tolist()
    print(json.dumps(out))
""")


def test_controllers_follow_a_longer_soil_vector():
    env = {**os.environ, "TRACOPT_NO_COMPILE": "1"}
    runs = {}
    for kind in ("grown", "today"):
        done = subprocess.run([sys.executable, "-c", _GROWN_SOIL, kind], capture_output=True,
                              text=True, env=env, check=False)
        assert done.returncode == 0, done.stderr[-3000:]
        runs[kind] = json.loads(done.stdout.strip().splitlines()[-1])
    grown, today = runs["grown"], runs["today"]
    for name in ("rti", "rti-osqp", "nmpc"):
        assert all(ok for ok, _ in grown[name]), grown[name]
        # the same model, the same numbers: the same torques (OSQP and IPOPT are
        # deterministic; 1e-9 N m leaves room for a different operation order)
        np.testing.assert_allclose([t for _, t in grown[name]], [t for _, t in today[name]],
                                   rtol=0, atol=1e-9)
    np.testing.assert_allclose(grown["plant"], today["plant"], rtol=1e-12)
