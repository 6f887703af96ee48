"""The one discretised optimal control problem shared by every MPC controller.

Multiple shooting over N intervals of length dt, each integrated by ``substeps``
classical RK4 steps (:func:`tracopt.mpc.integrator.rk4`) of the prediction model
(:func:`tracopt.mpc.dynamics.prediction_rates`), torque held constant on an interval.
Decision vector, stage-wise:

    w = (x_0, u_0, x_1, u_1, ..., x_{N-1}, u_{N-1}, x_N, e_1, ..., e_N)

with x = (v, omega, h) (:data:`tracopt.mpc.dynamics.STATES`), u the torque and
e_k = (e_h, e_s) >= 0 slacks of the soft state constraints at x_k. Parameters
p = (x_meas[nx], u_prev, v_ref, F_ext, soil[n_soil], bound) (:data:`PARAMETERS`) with
``bound`` = (1 - margin) * limit, the largest allowed h/r, and n_soil =
len(:attr:`tracopt.Soil.parameter_names`).

    minimise   sum_{k=1..N} w_v (v_k - v_ref)^2 + w_s s_k^2
             + sum_{k=0..N-1} w_du ((u_k - u_{k-1}) / (du_max dt))^2      (u_{-1} = u_prev)
             + sum_{k=1..N} rho_1 (e_h + e_s) + rho_2 (e_h^2 + e_s^2)
    s.t.       x_0 = x_meas,   x_{k+1} = F(x_k, u_k)                     (gaps, = 0)
               h_k / r - e_h <= bound                                     (sinkage, soft)
               s_min <= s_k + e_s,  s_k - e_s <= s_max                    (slip, soft)
               |u_k - u_{k-1}| <= du_max dt,   u_min <= u_k <= u_max        (hard)
               e >= 0

Where each entry of p, w and g is, and how a solution and its multipliers shift by
one interval, is :mod:`tracopt.mpc.layout` (its names are handed on here).

The torque constraints are hard and always feasible from u_prev (u_k = u_prev); the
state constraints are soft with an exact (l1) penalty rho_1, so that an infeasible
prediction (mismatch, a step in F_ext) never makes the NLP or the QP infeasible, while
a feasible one is met exactly for rho_1 larger than the multipliers.

The cost is a sum of squares ||R(w, p)||^2 plus the linear rho_1 term: IPOPT
(:mod:`tracopt.mpc.nmpc`) uses the exact Hessian, the real-time iteration
(:mod:`tracopt.mpc.rti`) the Gauss–Newton one; both have the same KKT points.
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields
from functools import cache

import casadi as ca
import numpy as np

from ..common import validation as val
from ..common.errors import InputError
from ..model.contact import QuadratureOptions
from ..model.kinematics import regularised_slip
from ..model.soil import Soil
from .dynamics import PREDICTION_QUADRATURE, WheelDynamics, prediction_function
from .integrator import rk4
from .layout import (
    CONSTRAINT_BLOCKS,
    NE,
    NP,
    NU,
    NX,
    PARAMETERS,
    Layout,
    ParameterLayout,
    constraint_shift_index,
    initial_guess,
    layout,
    parameters,
    shift,
    shift_index,
    shift_multipliers,
)

#: Public names: this module's, and those of :mod:`tracopt.mpc.layout` it hands on.
__all__ = ["CONSTRAINT_BLOCKS", "NE", "NP", "NU", "NX", "PARAMETERS", "Discretised", "Layout",
           "OCPSettings", "ParameterLayout", "constraint_bounds", "constraint_shift_index",
           "constraints_and_residuals", "discretise", "initial_guess", "interval_function",
           "layout", "linear_cost_weights", "parameters", "shift", "shift_index",
           "shift_multipliers", "stage_matrices", "PREDICTION_FORCES"]

#: Force models of the prediction (:attr:`OCPSettings.prediction_forces`).
PREDICTION_FORCES = ("quadrature", "table")
#: Options of :class:`OCPSettings` that its repr shows only where they differ from
#: their defaults (so that the default settings' repr, and the generated code it
#: names, are those from before the option).
_LATER_OPTIONS = ("slip_smoothing",)


@dataclass(frozen=True)
class OCPSettings:
    """Horizon, constraints and weights of the OCP (hashable: it keys the solver caches).

    Parameters
    ----------
    dynamics : WheelDynamics
        The prediction model.
    horizon : int
        N, number of shooting intervals.
    dt : float [s]
        Interval length (= the control period).
    substeps : int
        RK4 steps per interval.
    margin : float [-]
        Sinkage margin: h/r <= (1 - margin) limit.
    slip_min, slip_max : float [-]
        Slip bounds.
    torque_min, torque_max : float [N m]
        Torque bounds.
    torque_rate : float [N m / s]
        |du/dt| bound.
    speed_weight, slip_weight, rate_weight : float
        w_v [1/(m/s)^2], w_s, w_du of the cost.
    slack_l1, slack_l2 : float
        rho_1, rho_2 of the slack penalty.
    quadrature : QuadratureOptions
        Quadrature of the prediction model.
    prediction_forces : {"quadrature", "table"}
        How the prediction model gets its contact forces: "quadrature" (default)
        evaluates the contact integrals with ``quadrature`` at every stage; "table"
        interpolates them from a bicubic table of the same forces over (theta_f, s),
        built once per soil (:mod:`tracopt.mpc.forcetable`; the RTI and the exported
        C controller).
    slip_smoothing : float [-]
        delta of the smooth max(s, 0) at which the prediction evaluates its forces and
        slip–sinkage (:func:`tracopt.mpc.dynamics.smooth_positive_slip`); 0 (default):
        max(s, 0) itself, whose kink at s = 0 keeps IPOPT from converging when the
        optimum holds a predicted slip at its bound 0 (firm soils, docs/mpc.md). NMPC
        only (with it the NMPC's functions are CasADi's derivatives of this OCP,
        :mod:`tracopt.mpc.nmpc`); the RTI and the exported C controller refuse it.
        In [0, 0.1].

    Examples
    --------
    >>> st = OCPSettings(horizon=10, torque_rate=20.0, dt=0.1)
    >>> st.horizon, st.max_step
    (10, 2.0)
    """

    dynamics: WheelDynamics = field(default_factory=WheelDynamics)
    horizon: int = 20
    dt: float = 0.1
    substeps: int = 1
    margin: float = 0.1
    slip_min: float = 0.0
    slip_max: float = 0.6
    torque_min: float = 0.0
    torque_max: float = 15.0
    torque_rate: float = 20.0
    speed_weight: float = 400.0
    slip_weight: float = 1.0
    rate_weight: float = 0.05
    slack_l1: float = 1000.0
    slack_l2: float = 1000.0
    quadrature: QuadratureOptions = PREDICTION_QUADRATURE
    prediction_forces: str = "quadrature"
    slip_smoothing: float = 0.0

    def __repr__(self) -> str:
        # the dataclass's repr, with the options added after issue 15 only where they
        # are not at their defaults: the repr names the generated code
        # (tracopt.mpc.codegen), which must stay the same for the default settings
        shown = [f for f in fields(self)
                 if f.name not in _LATER_OPTIONS or getattr(self, f.name) != f.default]
        return f"{type(self).__qualname__}(" + ", ".join(
            f"{f.name}={getattr(self, f.name)!r}" for f in shown) + ")"

    def __post_init__(self):
        if self.prediction_forces not in PREDICTION_FORCES:
            raise InputError(f"prediction_forces must be one of "
                             f"{', '.join(repr(f) for f in PREDICTION_FORCES)}, "
                             f"got {self.prediction_forces!r}")
        if isinstance(self.horizon, bool) or not isinstance(self.horizon, int) or self.horizon < 1:
            raise InputError(f"horizon must be an integer >= 1, got {self.horizon!r}")
        if isinstance(self.substeps, bool) or not isinstance(self.substeps, int) \
                or self.substeps < 1:
            raise InputError(f"substeps must be an integer >= 1, got {self.substeps!r}")
        val.positive("dt", self.dt, " s")
        val.interval("margin", self.margin, 0.0, 1.0, lo_open=False, hi_open=True)
        if not -1.0 <= self.slip_min < self.slip_max <= 1.0:
            raise InputError(f"slip bounds must satisfy -1 <= slip_min < slip_max <= 1, got "
                             f"({self.slip_min:g}, {self.slip_max:g})")
        if not val.real("torque_min", self.torque_min) < val.real("torque_max", self.torque_max):
            raise InputError(f"torque_min must be < torque_max, got ({self.torque_min:g}, "
                             f"{self.torque_max:g}) N m")
        val.positive("torque_rate", self.torque_rate, " N m/s")
        for name in ("speed_weight", "slip_weight", "rate_weight", "slack_l1", "slack_l2"):
            val.nonnegative(name, getattr(self, name))
        object.__setattr__(self, "slip_smoothing", float(
            val.interval("slip_smoothing", self.slip_smoothing, 0.0, 0.1, lo_open=False,
                         hi_open=False)))

    @property
    def max_step(self) -> float:
        """Largest torque change per interval, du_max dt [N m]."""
        return self.torque_rate * self.dt


@cache
def interval_function(settings: OCPSettings) -> ca.Function:
    """One shooting interval F: ``(x[nx], u, f_ext, soil) -> x`` after dt, SX.

    :func:`tracopt.mpc.integrator.rk4` with ``settings.substeps`` steps of the
    prediction model (:func:`tracopt.mpc.dynamics.prediction_function`), the torque
    and the force held over the interval.

    Examples
    --------
    >>> import tracopt
    >>> f = interval_function(OCPSettings())
    >>> x1 = f([0.1, 1.5, 0.024], 3.0, 2.0, tracopt.soils.get("lunar").parameter_vector())
    >>> x1.shape
    (3, 1)
    """
    f = prediction_function(settings.dynamics, settings.quadrature, settings.slip_smoothing)
    x0 = ca.SX.sym("x", NX)
    u, fe = ca.SX.sym("u"), ca.SX.sym("f_ext")
    p = ca.SX.sym("soil", len(Soil.parameter_names))
    x = rk4(lambda x: f(x, u, fe, p), x0, settings.dt, settings.substeps)
    return ca.Function("tracopt_mpc_interval", [x0, u, fe, p], [x],
                       ["x", "u", "f_ext", "soil"], ["xf"])


@dataclass(frozen=True)
class Discretised:
    """The OCP as CasADi MX expressions of (w, p), built once per settings.

    Attributes
    ----------
    w, p : MX
    residuals : MX
        R(w, p): the cost is ||R||^2 + rho_1 sum(e).
    linear : MX
        rho_1 sum(e), the part of the cost that is not a square.
    g : MX
        Constraints (equalities first, see :class:`Layout`).
    lbg, ubg : ndarray
        Constant bounds of g.
    lbw, ubw : ndarray
        Bounds of w.
    layout : Layout
    """

    w: ca.MX
    p: ca.MX
    residuals: ca.MX
    linear: ca.MX
    g: ca.MX
    lbg: np.ndarray
    ubg: np.ndarray
    lbw: np.ndarray
    ubw: np.ndarray
    layout: Layout

    @property
    def cost(self) -> ca.MX:
        return ca.sumsqr(self.residuals) + self.linear


def stage_matrices(settings: OCPSettings, w):
    """States X (nx x (N+1)), torques U (1 x N) and slacks E (2 x N) of w (SX or MX).

    Examples
    --------
    >>> import casadi as ca
    >>> st = OCPSettings(horizon=2)
    >>> X, U, E = stage_matrices(st, ca.SX.sym("w", layout(st).n_w))
    >>> X.shape, U.shape, E.shape
    ((3, 3), (1, 2), (2, 2))
    """
    n, lay = settings.horizon, layout(settings)
    X = ca.horzcat(*[w[int(lay.x[k, 0]):int(lay.x[k, 0]) + NX] for k in range(n + 1)])
    U = ca.horzcat(*[w[int(i)] for i in lay.u])
    E = ca.reshape(w[int(lay.e[0, 0]):], NE, n)
    return X, U, E


def constraints_and_residuals(settings: OCPSettings, w, p, x_next):
    """Constraints g and residuals R of the OCP, given the interval ends (SX or MX).

    ``x_next`` (nx x N) is F(x_k, u_k), k = 0..N-1: the integrator's values in
    :func:`discretise`, a linearisation of them in the generated QP of
    :mod:`tracopt.mpc.codegen`. The one definition of the OCP's g and R; the blocks
    of g in the order of :data:`CONSTRAINT_BLOCKS` (rows in :class:`Layout`).

    Examples
    --------
    >>> import casadi as ca
    >>> st = OCPSettings(horizon=2)
    >>> w, p = ca.SX.sym("w", layout(st).n_w), ca.SX.sym("p", NP)
    >>> g, R = constraints_and_residuals(st, w, p, ca.SX.sym("xf", NX, 2))
    >>> g.numel() == layout(st).n_g, R.numel()
    (True, 10)
    """
    n, dyn = settings.horizon, settings.dynamics
    x_meas, u_prev = p[PARAMETERS.state], p[PARAMETERS.torque]
    v_ref, bound = p[PARAMETERS.speed_reference], p[PARAMETERS.bound]
    X, U, E = stage_matrices(settings, w)
    V, W_, H = X[0, 1:], X[1, 1:], X[2, 1:]
    S = regularised_slip(V, W_, dyn.radius, dyn.speed_epsilon)
    du = U - ca.horzcat(u_prev, U[:, :n - 1])
    blocks = {
        "state": ca.vertcat(X[:, 0] - x_meas, ca.vec(X[:, 1:] - x_next)),  # = 0
        "sinkage": ca.vec(H / dyn.radius - E[0, :] - bound),              # <= 0
        "slip_max": ca.vec(S - E[1, :] - settings.slip_max),              # <= 0
        "slip_min": ca.vec(S + E[1, :] - settings.slip_min),              # >= 0
        "torque_rate": ca.vec(du),                              # in [-du_max dt, du_max dt]
    }
    g = ca.vertcat(*(blocks[name] for name in CONSTRAINT_BLOCKS))
    residuals = ca.vertcat(
        np.sqrt(settings.speed_weight) * ca.vec(V - v_ref),
        np.sqrt(settings.slip_weight) * ca.vec(S),
        np.sqrt(settings.rate_weight) / settings.max_step * ca.vec(du),
        np.sqrt(settings.slack_l2) * ca.vec(E),
    )
    return g, residuals


def constraint_bounds(settings: OCPSettings) -> tuple:
    """(lbg, ubg): the constant bounds of g (blocks as in :func:`constraints_and_residuals`).

    Examples
    --------
    With N = 1: 6 state rows (= 0), then sinkage, slip above, slip below, torque rate:

    >>> lbg, ubg = constraint_bounds(OCPSettings(horizon=1, torque_rate=20.0, dt=0.1))
    >>> lbg[6:].tolist(), ubg[6:].tolist(), bool((lbg[:6] == 0).all() and (ubg[:6] == 0).all())
    ([-inf, -inf, 0.0, -2.0], [0.0, 0.0, inf, 2.0], True)
    """
    n, inf, du = settings.horizon, np.inf, settings.max_step
    bounds = {"state": (0.0, 0.0, NX * (n + 1)), "sinkage": (-inf, 0.0, n),
              "slip_max": (-inf, 0.0, n), "slip_min": (0.0, inf, n),
              "torque_rate": (-du, du, n)}
    lbg = np.concatenate([np.full(bounds[b][2], bounds[b][0]) for b in CONSTRAINT_BLOCKS])
    ubg = np.concatenate([np.full(bounds[b][2], bounds[b][1]) for b in CONSTRAINT_BLOCKS])
    return lbg, ubg


def linear_cost_weights(settings: OCPSettings) -> np.ndarray:
    """c of the linear cost term c'w = rho_1 sum(e).

    Examples
    --------
    >>> linear_cost_weights(OCPSettings(horizon=1, slack_l1=1000.0)).tolist()
    [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1000.0, 1000.0]
    """
    lay = layout(settings)
    c = np.zeros(lay.n_w)
    c[lay.e.ravel()] = settings.slack_l1
    return c


@cache
def discretise(settings: OCPSettings) -> Discretised:
    """Build the multiple-shooting OCP of the module notes for ``settings`` (cached).

    Examples
    --------
    >>> ocp = discretise(OCPSettings(horizon=2))
    >>> ocp.w.numel(), ocp.g.numel(), ocp.lbw[ocp.layout.u].tolist()
    (15, 17, [0.0, 0.0])
    """
    n, lay = settings.horizon, layout(settings)
    w = ca.MX.sym("w", lay.n_w)
    p = ca.MX.sym("p", NP)
    f_ext, soil = p[PARAMETERS.external_force], p[PARAMETERS.soil]
    X, U, _ = stage_matrices(settings, w)
    step = interval_function(settings).map(n, "serial")
    g, residuals = constraints_and_residuals(settings, w, p, step(X[:, :n], U, f_ext, soil))
    lbg, ubg = constraint_bounds(settings)
    linear = ca.dot(linear_cost_weights(settings), w)
    lbw = np.full(lay.n_w, -np.inf)
    ubw = np.full(lay.n_w, np.inf)
    lbw[lay.u], ubw[lay.u] = settings.torque_min, settings.torque_max
    lbw[lay.e.ravel()] = 0.0
    return Discretised(w, p, residuals, linear, g, lbg, ubg, lbw, ubw, lay)
