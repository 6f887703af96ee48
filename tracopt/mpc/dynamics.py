"""Dynamic model of a driven rigid wheel on loose soil: the single-wheel rig of [1].

The rig of [1] (its Fig. 2) is a carriage on a guide rail that carries the wheel; the
rail is free vertically, and horizontally it applies the external force EF_g. The same
equations describe one wheel of a vehicle that carries its share of the mass and sees,
as EF_g, what the other wheels resist. States x = (v, omega, h), input u = motor torque:

    m dv/dt     = DP(h, s) - F_ext            (longitudinal, rail force F_ext = EF_g)
    I domega/dt = u - T(h, s)                 (wheel spin; T the soil's resisting torque)
    dh/dt       = (h_ss(s) - h) / tau_h       (sinkage relaxation)

DP, T (and Fz) are the quasi-static forces of :func:`tracopt.model.contact.contact_forces`
(Eqs. 1-8 of [1]): one definition of the physics, used symbolically for the prediction
model and numerically (:func:`tracopt.wheel_forces`) for the plant.

Sinkage. ``sinkage_model="slip"``: h_ss(s) = h0 + c3 max(s, 0), the slip–sinkage
relation of Eq. (9) in [1] (after Yamakawa et al.); it is the mechanism by which a wheel
that spins digs itself in. ``sinkage_model="load"``: the load-balance sinkage Fz(h, s)
= W, as the relaxation dh/dt = (h / tau_h) (W - Fz(h, s)) / W, whose rest point is the
sinkage of :func:`tracopt.sinkage_for_load`.

Regularisations (documented, smooth, no NaN from any state a simulation reaches):

* Slip (Eq. 3): s = (r omega - v) / M(|r omega|, |v|) with smooth absolute values
  |a| ~ sqrt(a^2 + eps^2) and the smooth maximum
  M(a, b) = (a + b + sqrt((a - b)^2 + eps^2)) / 2, which is >= max(a, b) and > 0
  for a, b >= 0.
  For r omega >= v >= 0 and r omega >> eps this is 1 - v / (r omega) (driving), for
  v >= r omega >= 0 it is r omega / v - 1 (braking); at v = omega = 0 it is 0. The
  result is clipped to [-1, 1] (reached only for omega < 0 or v < 0).
* Stopping: a net force DP - F_ext < 0 decelerates the carriage but cannot drive it
  backwards (the rail load and the soil resistance are reactions): it is scaled by
  tanh(max(v, 0) / v_stop), so that v -> 0 without crossing zero: a stuck wheel stays.
* Sinkage is clipped to [1e-4 r, 0.995 r] where the force model is evaluated.

Parameter values (defaults of :class:`WheelDynamics`) and their sources: r = b = 0.1 m,
the nominal wheel of [1]; m = 20 kg, a carriage with its wheel, or a quarter of an
80 kg rover, of the size of the rigs of [1] and [3]; I = 0.5 kg m^2: a wheel (2 kg,
m r^2 / 2 = 0.01) plus a motor rotor (5.5e-6 kg m^2) seen through a 1:300 gear
(n^2 J = 0.49), of the order of planetary-rover drives [3] (it also keeps the wheel
spin dynamics, |lambda| <= ~15 1/s, resolvable by one RK4 step of 0.1 s); h0 = 0.01 m, c3 = 0.07 m: of
the order of the values of Fig. 8 in [1] (h0 = 0.005 m, c3 = 0.015 ... 0.045 m), chosen
so that on lunar soil the rest sinkage passes the tractive limit (h/r = 0.565) near
s = 0.66: a wheel that spins digs itself in (the stuck-risk scenario, docs/mpc.md); tau_h = 0.5 s, the
time a wheel needs to travel about its contact length at 0.1 m/s (an assumption: [1]
gives steady states only).

References
----------
.. [1] K. Nagaoka, N. Mizukami, T. Kubota, "Prediction of Tractive Limitations of a
   Rigid Wheel on Loose Soil", 2012, Eqs. (1)-(9), Fig. 2.
.. [2] J. Y. Wong, *Theory of Ground Vehicles*, 4th ed., 2008, Ch. 2.
.. [3] K. Iagnemma, S. Dubowsky, *Mobile Robots in Rough Terrain*, Springer, 2004.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cache

import casadi as ca
import numpy as np

from ..common import validation as val
from ..common.errors import InputError
from ..model.contact import QuadratureOptions, contact_forces
from ..model.kinematics import regularised_slip
from ..model.soil import Soil
from ..model.wheel import Wheel
from .integrator import rk4

#: States of the model, in order (x = (v, omega, h); nx = len(STATES)).
STATES = ("speed", "angular_speed", "sinkage")
#: Length of the soil vector of the model functions (:attr:`tracopt.Soil.parameter_names`).
N_SOIL = len(Soil.parameter_names)
#: Quadrature of the PREDICTION model only (5/5/6 nodes, 930 SX instructions against
#: 3831 of the default): DP within 0.033 N and T within 8e-4 (relative to its maximum)
#: of the accurate default over h/r in [0.03, 0.6], s in [0, 0.8] (lunar soil,
#: r = b = 0.1 m; measured against the default rule, docs/mpc.md). The plant always
#: uses the accurate default.
PREDICTION_QUADRATURE = QuadratureOptions(rear=5, front=5, entry_layer=6)
#: Sinkage ratios outside which the force model is not evaluated (clip).
SINKAGE_CLIP = (1e-4, 0.995)


@dataclass(frozen=True)
class WheelDynamics:
    """Parameters of the driven-wheel model (see the module notes for their sources).

    Parameters
    ----------
    wheel : Wheel
        Radius r and width b [m].
    mass : float [kg]
        Translating mass m (carriage and wheel, or the wheel's share of a vehicle).
    inertia : float [kg m^2]
        Rotational inertia I of the wheel and drive about the axle.
    sinkage_model : {"slip", "load"}
        Rest sinkage: slip–sinkage h0 + c3 s (Eq. 9 in [1]) or load balance Fz = W.
    zero_slip_sinkage : float [m]
        h0 of Eq. (9).
    slip_sinkage : float [m]
        c3 of Eq. (9); h0 + c3 < r.
    load : float [N]
        Wheel load W (``sinkage_model="load"`` only).
    sinkage_time : float [s]
        Relaxation time tau_h of the sinkage.
    speed_epsilon : float [m/s]
        eps of the slip regularisation.
    stop_speed : float [m/s]
        v_stop of the stopping regularisation.

    Examples
    --------
    >>> dyn = WheelDynamics(sinkage_model="load", load=40.0)
    >>> dyn.radius, dyn.sinkage_model, dyn.load
    (0.1, 'load', 40.0)
    """

    wheel: Wheel = field(default_factory=lambda: Wheel(0.1, 0.1))
    mass: float = 20.0
    inertia: float = 0.5
    sinkage_model: str = "slip"
    zero_slip_sinkage: float = 0.01
    slip_sinkage: float = 0.07
    load: float = 50.0
    sinkage_time: float = 0.5
    speed_epsilon: float = 1e-3
    stop_speed: float = 0.01

    def __post_init__(self):
        if not isinstance(self.wheel, Wheel):
            raise InputError(  # noqa: TRY004 (the house rule: bad input is a ValueError)
                f"wheel must be a tracopt.Wheel, got {type(self.wheel).__name__}")
        for name, unit in (("mass", " kg"), ("inertia", " kg m^2"), ("load", " N"),
                           ("sinkage_time", " s"), ("speed_epsilon", " m/s"),
                           ("stop_speed", " m/s")):
            object.__setattr__(self, name, val.positive(name, getattr(self, name), unit))
        if self.sinkage_model not in ("slip", "load"):
            raise InputError(f"sinkage_model must be 'slip' or 'load', got {self.sinkage_model!r}")
        h0 = val.positive("zero_slip_sinkage", self.zero_slip_sinkage, " m")
        c3 = val.nonnegative("slip_sinkage", self.slip_sinkage, " m")
        r = self.wheel.radius
        if h0 + c3 >= SINKAGE_CLIP[1] * r:
            raise InputError(f"zero_slip_sinkage + slip_sinkage must be < {SINKAGE_CLIP[1]:g} r "
                             f"= {SINKAGE_CLIP[1] * r:g} m, got {h0 + c3:g}")
        object.__setattr__(self, "zero_slip_sinkage", h0)
        object.__setattr__(self, "slip_sinkage", c3)

    @property
    def radius(self) -> float:
        """Wheel radius r [m]."""
        return self.wheel.radius


def rest_sinkage(dyn: WheelDynamics, s):
    """Slip–sinkage h0 + c3 max(s, 0) [m], Eq. (9) in [1]; SX or numbers.

    The rest sinkage of ``sinkage_model="slip"``.

    Examples
    --------
    >>> dyn = WheelDynamics(zero_slip_sinkage=0.01, slip_sinkage=0.07)
    >>> float(rest_sinkage(dyn, 0.2)), float(rest_sinkage(dyn, -0.3))
    (0.024, 0.01)
    """
    return dyn.zero_slip_sinkage + dyn.slip_sinkage * ca.fmax(s, 0.0)


def rates(dyn: WheelDynamics, x, torque, external_force, forces, *, positive_slip=None):
    """Time derivatives of x = (v, omega, h), given the contact forces (module notes).

    Parameters
    ----------
    dyn : WheelDynamics
    x : SX (nx,)
        State: speed v [m/s], angular speed omega [rad/s], sinkage h [m].
    torque : SX [N m]
        Motor torque u.
    external_force : SX [N]
        Rail force F_ext (a resistance for F_ext > 0).
    forces : tuple of SX
        (DP [N], T [N m], Fz [N]) at the state's sinkage and slip.
    positive_slip : SX, optional
        The slip at which the slip–sinkage h_ss is evaluated, h0 + c3 positive_slip
        (``sinkage_model="slip"``); default max(s, 0) (Eq. 9, :func:`rest_sinkage`). The
        prediction model with ``slip_smoothing`` passes its smooth max(s, 0)
        (:func:`smooth_positive_slip`).

    Returns
    -------
    SX (nx,)
        (dv/dt [m/s^2], domega/dt [rad/s^2], dh/dt [m/s]).

    Examples
    --------
    DP = 5 N against F_ext = 2 N on m = 20 kg; u - T = 1 N m on I = 0.5 kg m^2:

    >>> import casadi as ca
    >>> xdot = rates(WheelDynamics(), ca.DM([0.1, 1.5, 0.02]), 3.0, 2.0, (5.0, 2.0, 50.0))
    >>> xdot.full().ravel()[:2].round(6).tolist()
    [0.15, 2.0]
    """
    v, w, h = x[0], x[1], x[2]
    dp, t, fz = forces
    s = regularised_slip(v, w, dyn.radius, dyn.speed_epsilon)
    net = dp - external_force
    stop = ca.tanh(ca.fmax(v, 0.0) / dyn.stop_speed)
    dv = ca.if_else(net >= 0, net, net * stop) / dyn.mass
    dw = (torque - t) / dyn.inertia
    if dyn.sinkage_model == "slip" and positive_slip is not None:
        dh = (dyn.zero_slip_sinkage + dyn.slip_sinkage * positive_slip - h) / dyn.sinkage_time
    elif dyn.sinkage_model == "slip":
        dh = (rest_sinkage(dyn, s) - h) / dyn.sinkage_time
    else:
        dh = h * (dyn.load - fz) / (dyn.load * dyn.sinkage_time)
    return ca.vertcat(dv, dw, dh)


def clipped_sinkage(dyn: WheelDynamics, h):
    """h clipped to :data:`SINKAGE_CLIP` times r, where the force model is evaluated [m].

    Examples
    --------
    >>> dyn = WheelDynamics()
    >>> float(clipped_sinkage(dyn, 0.2)), float(clipped_sinkage(dyn, 0.03))
    (0.0995, 0.03)
    """
    lo, hi = SINKAGE_CLIP
    return ca.fmin(ca.fmax(h, lo * dyn.radius), hi * dyn.radius)


def smooth_positive_slip(s, smoothing: float):
    """The smooth max(s, 0) of the prediction with ``slip_smoothing`` delta > 0 [-].

    s+ = (s + sqrt(s^2 + delta^2)) / 2: infinitely differentiable, > 0, within delta/2
    of max(s, 0) (at s = 0) and within delta^2 / (4 |s|) of it for |s| >> delta. It
    replaces the kink of max(s, 0) at s = 0 in the forces and the slip–sinkage of the
    prediction model, at which IPOPT cannot converge when the optimum holds a predicted
    slip at its bound s = 0 (docs/mpc.md, "Why the NMPC told the firm soil fails").
    SX or numbers.

    Examples
    --------
    >>> [round(float(smooth_positive_slip(s, 0.01)), 6) for s in (-0.1, 0.0, 0.1)]
    [0.000249, 0.005, 0.100249]
    """
    return 0.5 * (s + ca.sqrt(s * s + smoothing * smoothing))


def prediction_rates(dyn: WheelDynamics, x, torque, external_force, soil, *,
                     quadrature: QuadratureOptions = PREDICTION_QUADRATURE,
                     slip_smoothing: float = 0.0):
    """Symbolic model rates with the forces of :func:`tracopt.model.contact.contact_forces`.

    The driving branch only (``mode="driving"``, valid for s >= 0, the range an MPC
    with slip >= 0 constraints predicts; forces at negative slip are those at s = 0),
    with the cheap :data:`PREDICTION_QUADRATURE`.
    ``soil`` is a sequence of SX in :attr:`tracopt.Soil.parameter_names` order.
    With ``slip_smoothing`` delta > 0 the forces and the slip–sinkage are evaluated at
    the smooth max(s, 0) of :func:`smooth_positive_slip` instead of max(s, 0)
    (0, the default: the kink, the expressions as before).
    Returns the rates of :func:`rates` (SX (nx,)).

    Examples
    --------
    >>> import casadi as ca
    >>> from tracopt import Soil
    >>> x, u, f = ca.SX.sym("x", 3), ca.SX.sym("u"), ca.SX.sym("f")
    >>> soil = ca.SX.sym("soil", len(Soil.parameter_names))
    >>> prediction_rates(WheelDynamics(), x, u, f, [soil[i] for i in range(soil.numel())]).shape
    (3, 1)
    """
    # the driving branch is evaluated at max(s, 0): it is not defined for s near -1
    slip = regularised_slip(x[0], x[1], dyn.radius, dyn.speed_epsilon)
    s = smooth_positive_slip(slip, slip_smoothing) if slip_smoothing else ca.fmax(slip, 0.0)
    h = clipped_sinkage(dyn, x[2])
    out = contact_forces(h, s, dyn.radius, dyn.wheel.width, soil, mode="driving",
                         quadrature=quadrature)
    forces = (out["drawbar_pull"], out["torque"], out["vertical_force"])
    return rates(dyn, x, torque, external_force, forces,
                 positive_slip=s if slip_smoothing else None)


@cache
def prediction_function(dyn: WheelDynamics,
                        quadrature: QuadratureOptions = PREDICTION_QUADRATURE,
                        slip_smoothing: float = 0.0) -> ca.Function:
    """``casadi.Function`` (x[nx], u, f_ext, soil[n_soil]) -> xdot[nx] of the prediction model.

    n_soil = len(:attr:`tracopt.Soil.parameter_names`) (:data:`N_SOIL`); the SX
    model of :func:`prediction_rates`, cached per dynamics, quadrature and slip smoothing.

    Examples
    --------
    >>> import tracopt
    >>> f = prediction_function(WheelDynamics())
    >>> xdot = f([0.1, 1.5, 0.024], 3.0, 2.0, tracopt.soils.get("lunar").parameter_vector())
    >>> xdot.shape, f.name_in()
    ((3, 1), ['x', 'u', 'f_ext', 'soil'])
    """
    x = ca.SX.sym("x", len(STATES))
    u, f = ca.SX.sym("u"), ca.SX.sym("f_ext")
    p = ca.SX.sym("soil", N_SOIL)
    xdot = prediction_rates(dyn, x, u, f, [p[i] for i in range(p.numel())], quadrature=quadrature,
                            slip_smoothing=slip_smoothing)
    return ca.Function("tracopt_mpc_rates", [x, u, f, p], [xdot],
                       ["x", "u", "f_ext", "soil"], ["xdot"])


@cache
def _plant_parts(dyn: WheelDynamics):
    """SX functions x -> (slip, clipped h) and (x, u, f_ext, DP, T, Fz) -> xdot."""
    x = ca.SX.sym("x", len(STATES))
    u, f = ca.SX.sym("u"), ca.SX.sym("f_ext")
    dp, t, fz = ca.SX.sym("DP"), ca.SX.sym("T"), ca.SX.sym("Fz")
    state = ca.Function("state", [x], [regularised_slip(x[0], x[1], dyn.radius, dyn.speed_epsilon),
                                       clipped_sinkage(dyn, x[2])])
    rhs = ca.Function("rhs", [x, u, f, dp, t, fz], [rates(dyn, x, u, f, (dp, t, fz))])
    return state, rhs


@cache
def _plant_forces(symbolic: bool = False) -> tuple:
    """Accurate force functions: the driving branch and the general model.

    Compiled, or with ``symbolic`` the SX functions themselves (for code generation).
    """
    from ..model.contact import force_function
    from ..numeric.compile import compiled

    if symbolic:
        return force_function("driving"), force_function("general")
    return compiled(force_function("driving")), compiled(force_function("general"))


@cache
def _plant_force_switch(dyn: WheelDynamics, symbolic: bool = False) -> ca.Function:
    """MX function (h, s, soil) -> (DP, T, Fz): driving branch for s >= 0, else general.

    A short-circuiting ``if_else`` on the function's own inputs, so that only one
    compiled branch is evaluated per call.
    """
    drive, general = _plant_forces(symbolic)
    h, s = ca.MX.sym("h"), ca.MX.sym("s")
    p = ca.MX.sym("soil", N_SOIL)
    r, b = dyn.radius, dyn.wheel.width
    out_d = drive(h, s, r, b, p)
    out_g = general(h, s, r, b, p)
    pick = ca.if_else(s >= 0, ca.vertcat(out_d[0], out_d[2], out_d[1]),
                      ca.vertcat(out_g[0], out_g[2], out_g[1]), True)
    return ca.Function("tracopt_mpc_plant_forces", [h, s, p], [pick])


def plant_rates_mx(dyn: WheelDynamics, x, torque, external_force, soil, *,
                   symbolic: bool = False):
    """Plant rates as MX calls: the accurate default quadrature, driving or general model.

    The compiled force functions of :func:`tracopt.model.contact.force_function` (the
    driving branch for s >= 0, the general model otherwise; with ``symbolic`` the SX
    functions, for code generation), then :func:`rates`. ``x`` (nx,), ``torque``,
    ``external_force`` and ``soil`` (n_soil,) are MX; returns MX (nx,).
    """
    state, rhs = _plant_parts(dyn)
    s, h = state(x)
    f = _plant_force_switch(dyn, symbolic)(h, s, soil)
    return rhs(x, torque, external_force, f[0], f[1], f[2])


@cache
def plant_step_function(dyn: WheelDynamics, dt: float, substeps: int, *,
                        symbolic: bool = False) -> ca.Function:
    """``casadi.Function`` (x[nx], u, f_ext, soil[n_soil]) -> x after ``dt`` [s] of the plant.

    :func:`tracopt.mpc.integrator.rk4` with ``substeps`` steps on the accurate model
    (:func:`plant_rates_mx`); the input is held constant over ``dt`` (zero-order hold).
    Cached per (dyn, dt, substeps). With ``symbolic`` the force functions are the SX
    ones instead of their compiled libraries: the same function, for code generation
    (the C plant of the exported demo, :func:`tracopt.mpc.export_c`).

    Examples
    --------
    Not run here: the first call compiles the accurate force model.

    >>> import numpy as np, tracopt
    >>> step = plant_step_function(WheelDynamics(), 0.1, 20)  # doctest: +SKIP
    >>> x = step([0.1, 1.5, 0.025], 3.0, 2.0, tracopt.soils.get("lunar").parameter_vector())
    ... # doctest: +SKIP
    >>> np.asarray(x).ravel().round(4)  # doctest: +SKIP
    array([0.1038, 1.5359, 0.0265])
    """
    x0 = ca.MX.sym("x", len(STATES))
    u, f = ca.MX.sym("u"), ca.MX.sym("f_ext")
    p = ca.MX.sym("soil", N_SOIL)
    x = rk4(lambda x: plant_rates_mx(dyn, x, u, f, p, symbolic=symbolic), x0, dt, substeps)
    return ca.Function("tracopt_mpc_plant", [x0, u, f, p], [x], ["x", "u", "f_ext", "soil"], ["xf"])


def plant_rates(dyn: WheelDynamics, soil: Soil, x, torque: float, external_force: float):
    """Numeric rates of the plant: the same equations, forces from :func:`tracopt.wheel_forces`.

    The accurate default quadrature and the general (driving and braking) model.
    Returns an ndarray (nx,). (One state at a time; the closed loop uses
    :func:`plant_step_function`, which evaluates the same model in one CasADi call.)

    Parameters
    ----------
    dyn : WheelDynamics
    soil : Soil
    x : array (nx,)
        State (v [m/s], omega [rad/s], h [m]).
    torque : float [N m]
    external_force : float [N]

    Returns
    -------
    ndarray (nx,)
        (dv/dt [m/s^2], domega/dt [rad/s^2], dh/dt [m/s]).

    Examples
    --------
    Not run here: the first call compiles the accurate force model.

    >>> import tracopt
    >>> plant_rates(WheelDynamics(), tracopt.soils.get("lunar"), [0.1, 1.5, 0.025], 3.0, 2.0)
    ... # doctest: +SKIP
    array([0.03843754, 0.66716887, 0.01666407])
    """
    from ..numeric.forces import wheel_forces

    state, rhs = _plant_parts(dyn)
    s, h = (float(z) for z in state(np.asarray(x, float)))
    res = wheel_forces(dyn.wheel, soil, h, s)
    return np.asarray(rhs(x, torque, external_force, float(res.drawbar_pull),
                          float(res.torque), float(res.vertical_force))).ravel()


def state_slip(dyn: WheelDynamics, x) -> np.ndarray:
    """Regularised slip of states ``x`` (array (k, nx)) [-].

    By the one SX definition, :func:`tracopt.model.kinematics.regularised_slip`, mapped
    over the k states; returns an ndarray (k,).

    Examples
    --------
    r omega = 0.15 m/s at v = 0.1 m/s: s = 1 - v / (r omega) = 1/3 up to the smoothing:

    >>> state_slip(WheelDynamics(), [[0.1, 1.5, 0.02]]).round(4)
    array([0.3333])
    """
    x = np.atleast_2d(np.asarray(x, float))
    state = _plant_parts(dyn)[0].map(x.shape[0])
    return np.asarray(state(x.T)[0]).ravel()
