"""Tabulated prediction forces: a bicubic spline of the forces over (theta_f, s), per soil.

With ``OCPSettings(prediction_forces="table")`` the prediction model of the MPC takes its
contact forces -- drawbar pull DP and resisting torque T, and the vertical force Fz for
``sinkage_model="load"`` -- from a table instead of evaluating the contact integrals
(Eqs. 1-8 of [1], :func:`tracopt.model.contact.contact_forces`) at every stage. With the
slip–sinkage model the rates depend on the state only through these forces at (h, s)
(:func:`tracopt.mpc.dynamics.rates`), so a table of them is exact up to its
interpolation error.

The table. Nodes: ``GRID`` = 16 x 16 points, equally spaced in the entry angle
theta_f = acos(1 - h/r) over :data:`SINKAGE_RATIO_RANGE` (h/r in [0.005, 0.9]) and in
the slip over :data:`SLIP_RANGE` ([0, 1]). At each node, the forces of the OCP's own
prediction model (the driving branch with ``settings.quadrature``, exactly what
``prediction_forces="quadrature"`` evaluates); between the nodes the tensor-product
cubic spline with not-a-knot end conditions ([2], Ch. XVII), stored in its Hermite
form: per force the values V and the spline's derivatives dV/dtheta = M1 V,
dV/ds = V M2', d2V/(dtheta ds) = M1 V M2' at the nodes (M1, M2 the constant matrices of
:func:`derivative_matrix`). Inside a cell the spline is then the bicubic Hermite
interpolant of these 16 numbers per force (the tensor spline is C2 and piecewise
bicubic, so it equals the Hermite interpolant of its own node data). Outside the
table the state is clamped to its border (constant forces, zero derivative), like the
model's own sinkage clip (:data:`tracopt.mpc.dynamics.SINKAGE_CLIP`).

Measured (tests/test_mpc_forcetable.py, lunar and dry sand, r = b = 0.1 m): the
table is within 0.005 N of DP and 1e-3 N m of T of the quadrature it tabulates over
h/r in [0.03, 0.6], s in [0, 0.8]; the quadrature itself is 0.033 N off the accurate
model there (docs/mpc.md).

The table is a vector ``tab`` (:class:`TableLayout`) computed from the soil by
:func:`table_function` (256 force evaluations: rebuilt when the soil changes, not per
step). The stage rates look up one cell: its 16 numbers per force are gathered from
``tab`` by an index computed from the state (CasADi's parametric indexing: the
gather has derivatives with respect to the table's numbers, none with respect to the
index), and evaluated by an SX polynomial. Derivatives of any order with respect to
the state follow by CasADi's AD; the generated C needs no external code.

References
----------
.. [1] K. Nagaoka, N. Mizukami, T. Kubota, "Prediction of Tractive Limitations of a
   Rigid Wheel on Loose Soil", 2012.
.. [2] C. de Boor, *A Practical Guide to Splines*, revised ed., Springer, 2001.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache

import casadi as ca
import numpy as np

from ..model.contact import force_function
from ..model.kinematics import regularised_slip
from ..model.soil import Soil
from .dynamics import STATES, clipped_sinkage, rates
from .integrator import rk4

#: Nodes of the table: (theta_f, s).
GRID = (16, 16)
#: Sinkage ratios h/r spanned by the table (its theta_f nodes: acos(1 - h/r)).
SINKAGE_RATIO_RANGE = (0.005, 0.9)
#: Slips spanned by the table.
SLIP_RANGE = (0.0, 1.0)
#: The four node data of each force, in their order in the table.
KINDS = ("value", "d_angle", "d_slip", "d_angle_slip")
#: Outputs of :func:`tracopt.model.contact.force_function` of each tabulated force.
_FORCE_OUTPUT = {"drawbar_pull": 0, "vertical_force": 1, "torque": 2}
_CORNERS = ((0, 0), (1, 0), (0, 1), (1, 1))
NX = len(STATES)


def derivative_matrix(nodes) -> np.ndarray:
    """M with M v = the derivatives at the nodes of the not-a-knot cubic spline of v.

    Parameters
    ----------
    nodes : array (n,)
        Increasing abscissae, n >= 4.

    Returns
    -------
    ndarray (n, n)

    Examples
    --------
    A cubic is its own not-a-knot spline: its derivative is exact.

    >>> import numpy as np
    >>> x = np.linspace(0.0, 1.0, 6)
    >>> bool(np.allclose(derivative_matrix(x) @ x**3, 3 * x**2))
    True
    """
    from scipy.interpolate import CubicSpline

    nodes = np.asarray(nodes, float)
    return CubicSpline(nodes, np.eye(nodes.size), bc_type="not-a-knot")(nodes, 1)


@dataclass(frozen=True)
class TableLayout:
    """Where the node data are in the table vector ``tab``.

    Attributes
    ----------
    forces : tuple of str
        The tabulated forces, in order: drawbar_pull [N], torque [N m] (and
        vertical_force [N] for ``sinkage_model="load"``).
    angle, slip : ndarray
        The nodes: theta_f [rad] (equally spaced) and s [-] (equally spaced).

    Notes
    -----
    ``tab[offset(f, kind) + i + n_angle * j]`` is datum ``kind`` (:data:`KINDS`) of
    force ``f`` at node (angle[i], slip[j]); derivatives with respect to theta_f [rad]
    and s.

    Examples
    --------
    >>> lay = TableLayout(("drawbar_pull", "torque"), np.linspace(0.1, 1.5, 16),
    ...                   np.linspace(0.0, 1.0, 16))
    >>> lay.size, lay.offset("torque", "d_slip")
    (2048, 1536)
    """

    forces: tuple
    angle: np.ndarray
    slip: np.ndarray

    @property
    def n_angle(self) -> int:
        return int(self.angle.size)

    @property
    def n_slip(self) -> int:
        return int(self.slip.size)

    @property
    def block(self) -> int:
        """Entries of one datum of one force (n_angle n_slip)."""
        return self.n_angle * self.n_slip

    @property
    def size(self) -> int:
        """Length of ``tab``."""
        return len(self.forces) * len(KINDS) * self.block

    def offset(self, force: str, kind: str) -> int:
        """Index in ``tab`` of datum ``kind`` of ``force`` at the node (0, 0)."""
        return (self.forces.index(force) * len(KINDS) + KINDS.index(kind)) * self.block

    def cell_offsets(self) -> np.ndarray:
        """Indices in ``tab`` of the 16 data per force of the cell (0, 0), in gather order.

        Force by force, kind by kind, the corners (0, 0), (1, 0), (0, 1), (1, 1); the
        cell (i, j) adds i + n_angle j.
        """
        return np.array([self.offset(f, k) + a + self.n_angle * b
                         for f in self.forces for k in KINDS for a, b in _CORNERS], float)


@cache
def table_layout(dyn) -> TableLayout:
    """The :class:`TableLayout` of a :class:`tracopt.mpc.dynamics.WheelDynamics`.

    Examples
    --------
    >>> from tracopt.mpc.dynamics import WheelDynamics
    >>> lay = table_layout(WheelDynamics())
    >>> lay.forces, lay.size, round(float(lay.angle[0]), 5)  # acos(1 - 0.005)
    (('drawbar_pull', 'torque'), 2048, 0.10004)
    """
    forces = ("drawbar_pull", "torque") + (("vertical_force",) if dyn.sinkage_model == "load"
                                           else ())
    lo, hi = SINKAGE_RATIO_RANGE
    angle = np.linspace(np.arccos(1.0 - lo), np.arccos(1.0 - hi), GRID[0])
    slip = np.linspace(SLIP_RANGE[0], SLIP_RANGE[1], GRID[1])
    for a in (angle, slip):
        a.setflags(write=False)
    return TableLayout(forces, angle, slip)


@cache
def table_function(dyn, quadrature) -> ca.Function:
    """``soil[n_soil] -> tab``: the table of the prediction forces of one soil.

    The forces of :func:`tracopt.model.contact.force_function` ("driving", with
    ``quadrature``) at the nodes of :func:`table_layout` (h = r (1 - cos theta_f)),
    then their spline derivatives at the nodes (module notes). MX; cached per
    dynamics and quadrature.

    Examples
    --------
    >>> import tracopt
    >>> from tracopt.mpc.dynamics import PREDICTION_QUADRATURE, WheelDynamics
    >>> f = table_function(WheelDynamics(), PREDICTION_QUADRATURE)
    >>> f.size_in(0), f.size_out(0)
    ((10, 1), (2048, 1))
    """
    lay = table_layout(dyn)
    r, b = dyn.radius, dyn.wheel.width
    TH, S = np.meshgrid(lay.angle, lay.slip, indexing="ij")  # node (i, j) at i + n1 j
    h = r * (1.0 - np.cos(TH.ravel(order="F")))
    soil = ca.MX.sym("soil", len(Soil.parameter_names))
    fn = force_function("driving", quadrature).map(lay.block, "serial")
    out = fn(ca.DM(h).T, ca.DM(S.ravel(order="F")).T, r, b, soil)
    M1, M2 = ca.DM(derivative_matrix(lay.angle)), ca.DM(derivative_matrix(lay.slip))
    parts = []
    for force in lay.forces:
        V = ca.reshape(out[_FORCE_OUTPUT[force]].T, lay.n_angle, lay.n_slip)
        d1 = ca.mtimes(M1, V)
        parts += [ca.vec(V), ca.vec(d1), ca.vec(ca.mtimes(V, M2.T)),
                  ca.vec(ca.mtimes(d1, M2.T))]
    return ca.Function(f"tracopt_mpc_table_{_tag(dyn, quadrature)}", [soil],
                       [ca.vertcat(*parts)], ["soil"], ["tab"])


def _hermite(t, step):
    """Cubic Hermite basis on [0, 1] (value at 0, slope at 0, value at 1, slope at 1)."""
    t2, t3 = t * t, t * t * t
    return ((2 * t3 - 3 * t2 + 1, (t3 - 2 * t2 + t) * step),
            (-2 * t3 + 3 * t2, (t3 - t2) * step))


def _node_units(dyn, h, s):
    """SX (X, Y): a sinkage h [m] (clipped) and slip s in [0, 1] as node units of the table.

    X = (theta_f - theta_0) / d_theta with theta_f = acos(1 - h/r), Y = (s - s_0) / d_s,
    both clamped to the table.
    """
    lay = table_layout(dyn)
    theta = ca.acos(1.0 - h / dyn.radius)
    dth, ds = lay.angle[1] - lay.angle[0], lay.slip[1] - lay.slip[0]
    X = ca.fmin(ca.fmax((theta - lay.angle[0]) / dth, 0.0), lay.n_angle - 1.0)
    Y = ca.fmin(ca.fmax((s - lay.slip[0]) / ds, 0.0), lay.n_slip - 1.0)
    return X, Y


def _state_units(dyn, x):
    """SX (X, Y) of a state x = (v, omega, h): the model's (h, s) of the driving branch."""
    h = clipped_sinkage(dyn, x[2])
    s = ca.fmax(regularised_slip(x[0], x[1], dyn.radius, dyn.speed_epsilon), 0.0)
    return _node_units(dyn, h, s)


def _cell(dyn, X, Y):
    """SX (cell (i, j), gather index) of the node units (X, Y)."""
    lay = table_layout(dyn)
    i = ca.fmin(ca.floor(X), lay.n_angle - 2.0)
    j = ca.fmin(ca.floor(Y), lay.n_slip - 2.0)
    return ca.vertcat(i, j), ca.DM(lay.cell_offsets()) + (i + lay.n_angle * j)


@cache
def locate_function(dyn) -> ca.Function:
    """SX ``x -> (cell, index)``: the table cell (i, j) of a state, and its gather index.

    ``index`` (16 per force) are the positions in ``tab`` of the cell's data
    (:meth:`TableLayout.cell_offsets` + i + n_angle j).
    """
    x = ca.SX.sym("x", NX)
    return ca.Function("tracopt_mpc_table_locate", [x], list(_cell(dyn, *_state_units(dyn, x))),
                       ["x"], ["cell", "index"])


def _interpolate(dyn, X, Y, cell, data) -> dict:
    """SX forces {name: value} at node units (X, Y) from the gathered data of their cell."""
    lay = table_layout(dyn)
    bt = _hermite(X - cell[0], lay.angle[1] - lay.angle[0])
    bs = _hermite(Y - cell[1], lay.slip[1] - lay.slip[0])
    values = {}
    for m, force in enumerate(lay.forces):
        total = 0
        for k, kind in enumerate(KINDS):
            slope_t = kind in ("d_angle", "d_angle_slip")
            slope_s = kind in ("d_slip", "d_angle_slip")
            for c, (a, b) in enumerate(_CORNERS):
                total += data[16 * m + 4 * k + c] * bt[a][slope_t] * bs[b][slope_s]
        values[force] = total
    return values


def table_forces(dyn, x, cell, data) -> tuple:
    """SX forces (DP, T, Fz) at state ``x`` from the gathered data of its cell.

    ``cell`` = (i, j) of :func:`locate_function`, ``data`` the 16 numbers per force
    gathered at its ``index``; Fz is 0 unless tabulated (``sinkage_model="load"``).
    """
    values = _interpolate(dyn, *_state_units(dyn, x), cell, data)
    return values["drawbar_pull"], values["torque"], values.get("vertical_force", 0.0)


@cache
def stage_function(dyn) -> ca.Function:
    """SX ``(z, u, f_ext, cell, data) -> (xdot, J)``: the rates and their Jacobian.

    J = d xdot / d(x, u) (3 x 4) at the state z with the tabulated forces of its cell
    (the data held fixed: they change only from one cell to the next, where the
    spline is C2).
    """
    lay = table_layout(dyn)
    z, u, fe = ca.SX.sym("z", NX), ca.SX.sym("u"), ca.SX.sym("f_ext")
    cell, data = ca.SX.sym("cell", 2), ca.SX.sym("data", 16 * len(lay.forces))
    xdot = rates(dyn, z, u, fe, table_forces(dyn, z, cell, data))
    outs = ca.cse([xdot, ca.jacobian(xdot, ca.vertcat(z, u))])
    return ca.Function("tracopt_mpc_table_stage", [z, u, fe, cell, data], outs,
                       ["z", "u", "f_ext", "cell", "data"], ["xdot", "J"])


def table_rates(dyn, x, u, fe, tab, *, jacobian: bool = False):
    """MX rates of the prediction model at ``x`` with the forces from ``tab``.

    With ``jacobian``: (xdot, J), J = d xdot / d(x, u). The cell lookup is a gather
    from ``tab`` (parametric index, module notes).
    """
    cell, index = locate_function(dyn)(x)
    xdot, J = stage_function(dyn)(x, u, fe, cell, tab[index])
    return (xdot, J) if jacobian else xdot


def _tag(dyn, quadrature) -> str:
    import hashlib

    return hashlib.sha256(repr((dyn, quadrature)).encode()).hexdigest()[:10]


@cache
def interval_function(settings) -> ca.Function:
    """MX ``(x, u, f_ext, tab) -> x_next``: one shooting interval with the table.

    :func:`tracopt.mpc.integrator.rk4` with ``settings.substeps`` steps of the
    tabulated rates (:func:`table_rates`), the torque and the force held.
    """
    dyn, lay = settings.dynamics, table_layout(settings.dynamics)
    x, u, fe = ca.MX.sym("x", NX), ca.MX.sym("u"), ca.MX.sym("f_ext")
    tab = ca.MX.sym("tab", lay.size)
    xn = rk4(lambda z: table_rates(dyn, z, u, fe, tab), x, settings.dt, settings.substeps)
    return ca.Function("tracopt_mpc_table_interval", [x, u, fe, tab], [xn],
                       ["x", "u", "f_ext", "tab"], ["xf"])


def _recorded_rk4(settings):
    """The RK4 scheme of :func:`tracopt.mpc.integrator.rk4` on Z = (x, S), stage by stage.

    rk4 runs once on SX symbols with a rates callback that records each stage's
    argument Z_i and returns a fresh symbol K_i (its rates): the stage arguments and the
    result as SX expressions of x and K_1, K_2, ... (the scheme itself stays rk4's).
    """
    x = ca.SX.sym("x", NX)
    z0 = ca.horzcat(x, ca.DM.eye(NX), ca.DM.zeros(NX, 1))
    args, ks = [], []

    def record(z):
        args.append(z)
        ks.append(ca.SX.sym(f"K{len(ks)}", NX, NX + 2))
        return ks[-1]

    z = rk4(record, z0, settings.dt, settings.substeps)
    return x, args, ks, z


@cache
def interval_jacobian_function(settings) -> ca.Function:
    """MX ``(x, u, f_ext, tab) -> (x_next, A, B)``: the tabulated interval and its Jacobians.

    As :func:`tracopt.mpc.codegen.interval_jacobian_function`: the state and its
    sensitivity S = dx/d(x, u) integrated together as one matrix Z = (x, S) by
    :func:`tracopt.mpc.integrator.rk4`, with rates (f, J [S; du/d(x, u)]). Each RK4
    stage is one SX function (the stage's rates and their Jacobian from the tabulated
    forces, then the cell of the next stage's argument), the MX graph between them
    only the gathers of the cells' data from ``tab`` (no arithmetic in MX).
    """
    dyn, lay = settings.dynamics, table_layout(settings.dynamics)
    xs, args, ks, zn = _recorded_rk4(settings)
    us, fes = ca.SX.sym("u"), ca.SX.sym("f_ext")
    cell, data = ca.SX.sym("cell", 2), ca.SX.sym("data", 16 * len(lay.forces))
    du = ca.DM([[0.0] * NX + [1.0]])
    stages = []
    zs = ca.SX.sym("z", NX)  # a stage's state, for the Jacobian of the rates there
    xdot = rates(dyn, zs, us, fes, table_forces(dyn, zs, cell, data))
    rates_jac = ca.Function("rates_jac", [zs, us, fes, cell, data],
                            [xdot, ca.jacobian(xdot, ca.vertcat(zs, us))])
    for i, zi in enumerate(args):
        kz, Jz = rates_jac(zi[:, 0], us, fes, cell, data)
        k = ca.horzcat(kz, ca.mtimes(Jz, ca.vertcat(zi[:, 1:], du)))
        outs = [k]
        if i + 1 < len(args):  # the cell of the next stage's argument
            nxt = ca.substitute(args[i + 1], ks[i], k)
            outs += list(_cell(dyn, *_state_units(dyn, nxt[:, 0])))
        stages.append(ca.Function(f"tracopt_mpc_table_stage{i}",
                                  [xs, *ks[:i], us, fes, cell, data], ca.cse(outs)))
    final = ca.Function("tracopt_mpc_table_final", [xs, *ks], [zn[:, 0], zn[:, 1:1 + NX],
                                                                zn[:, 1 + NX]])
    x, u, fe = ca.MX.sym("x", NX), ca.MX.sym("u"), ca.MX.sym("f_ext")
    tab = ca.MX.sym("tab", lay.size)
    c, index = locate_function(dyn)(x)
    kv = []
    for stage in stages:
        out = stage.call([x, *kv, u, fe, c, tab[index]])
        kv.append(out[0])
        if len(out) > 1:
            c, index = out[1], out[2]
    return ca.Function("tracopt_mpc_table_intjac", [x, u, fe, tab], final(x, *kv),
                       ["x", "u", "f_ext", "tab"], ["xf", "A", "B"])


@cache
def forces_function(dyn) -> ca.Function:
    """MX ``(h, s, tab) -> F``: the tabulated forces at a sinkage h [m] and a slip s.

    F = (DP [N], T [N m][, Fz [N]]) in the order of :attr:`TableLayout.forces`, h
    clipped as in the model (:func:`tracopt.mpc.dynamics.clipped_sinkage`), s in
    [0, 1]. For tests and for looking at the table.
    """
    lay = table_layout(dyn)
    hs, ss = ca.SX.sym("h"), ca.SX.sym("s")
    X, Y = _node_units(dyn, clipped_sinkage(dyn, hs), ss)
    cell, index = _cell(dyn, X, Y)
    data = ca.SX.sym("data", 16 * len(lay.forces))
    locate = ca.Function("locate", [hs, ss], [cell, index])
    cs = ca.SX.sym("cell", 2)
    values = _interpolate(dyn, X, Y, cs, data)
    interp = ca.Function("interp", [hs, ss, cs, data], [ca.vertcat(*values.values())])
    h, s, tab = ca.MX.sym("h"), ca.MX.sym("s"), ca.MX.sym("tab", lay.size)
    c, idx = locate(h, s)
    return ca.Function("tracopt_mpc_table_forces", [h, s, tab], [interp(h, s, c, tab[idx])],
                       ["h", "s", "tab"], ["F"])
