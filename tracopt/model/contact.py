"""The contact integrals of Eqs. (1)-(2) and the driving torque, as CasADi expressions.

This module is the single definition of the wheel–soil physics in tracopt. It builds
drawbar pull, vertical force and torque symbolically (CasADi SX) with a collocated
quadrature whose break points are themselves expressions of the state
(:mod:`tracopt.model.breakpoints`):

* theta_m, where the normal stress has a kink (Eq. 6);
* for braking slips, the interior zero theta_j of the shear displacement, where the
  shear stress changes sign, found by an unrolled, monotone Newton iteration;
* boundary-layer points theta_f - gamma/alpha_f and theta_j -+ gamma/alpha_j, where
  alpha = r |dj/dtheta| / K is the rate at which the Janosi–Hanamoto shear function
  saturates; for large r/K, or slips near -1, it saturates within a thin layer that a
  fixed rule could not otherwise resolve.

Every sub-interval is integrated with the graded rule of :mod:`tracopt.model.quadrature`,
which absorbs the end-point singularities sigma ~ (theta_f - theta)^n and theta^n.
Which branch is built is a :class:`Mode`.

References
----------
.. [1] K. Nagaoka, N. Mizukami, T. Kubota, "Prediction of Tractive Limitations of a
   Rigid Wheel on Loose Soil", 2012, Eqs. (1)-(8).
.. [2] J. Y. Wong, *Theory of Ground Vehicles*, 4th ed., 2008, Ch. 2.
"""

from __future__ import annotations

from enum import Enum
from functools import cache

import casadi as ca

from ..common.errors import InputError
from . import stresses as st
from .breakpoints import (
    ALPHA_FLOOR,
    BRAKING_LAYOUTS,
    GAMMA,
    LAYOUT_CLEARANCE,
    NEWTON_ITERATIONS,
    Layout,
    Region,
    braking_has_interior_zero,
    braking_integrals,
    driving_integrals,
    layout_function,
)
from .quadrature import QuadratureOptions
from .soil import SOIL_PARAMETERS

# the break points' constants and functions are part of this module's interface too
__all__ = ["ALPHA_FLOOR", "BRAKING_LAYOUTS", "BRAKING_QUADRATURE", "BRAKING_QUADRATURES",
           "DEFAULT_QUADRATURE", "DRIVING_QUADRATURE", "GAMMA", "LAYOUT_CLEARANCE", "MODES",
           "NEWTON_ITERATIONS", "SCAN_QUADRATURE", "Layout", "Mode", "QuadratureOptions",
           "braking_has_interior_zero", "contact_forces", "force_function",
           "layout_function", "stress_expressions", "stress_function"]

#: Default node counts per branch, chosen so that the worst relative error over the
#: accuracy domain of docs/model.md stays >= 15x below 1e-9 on the tuning samples
#: (driving: 64 nodes per state; braking: 84 to 208 by layout, see docs/model.md).
DRIVING_QUADRATURE = QuadratureOptions(rear=16, front=16, layer=24, entry_layer=32)
BRAKING_QUADRATURE = QuadratureOptions(rear=20, front=20, layer=24, entry_layer=48)
#: Node counts of the braking layouts (see :func:`layout_function`); None is the general
#: layout that decides between them symbolically.
BRAKING_QUADRATURES = {
    None: QuadratureOptions(rear=20, front=20, layer=32, entry_layer=48),
    "root": QuadratureOptions(rear=20, front=20, layer=32, entry_layer=48),
    "noroot": QuadratureOptions(rear=24, front=24, layer=24, entry_layer=36),
    "root_left": QuadratureOptions(rear=20, front=16, layer=30, entry_layer=36),
    "root_right": QuadratureOptions(rear=20, front=20, layer=28, entry_layer=40),
}
DEFAULT_QUADRATURE = None
#: The soil entries the model reads: the first ones of the soil vector, which a later
#: parameter may lengthen (tracopt.mpc only passes the vector on).
_READ = len(SOIL_PARAMETERS)
#: Node counts of bracketing scans (limit surfaces, load balance): ~1e-5 relative,
#: enough to locate a sign change; every result is then refined and checked with the
#: accurate model.
SCAN_QUADRATURE = QuadratureOptions(rear=8, front=8, layer=10, entry_layer=12)


class Mode(Enum):
    """Which branch of the model an expression is built for.

    "braking_<layout>" builds the braking branch for states of one :class:`Layout`
    (see :func:`layout_function`); the numeric engine sorts the states between them,
    which saves the nodes of intervals that are empty for a state. The public functions
    take a mode or its value, e.g. ``mode="driving"``.

    Examples
    --------
    >>> Mode.of("driving") is Mode.DRIVING, Mode.BRAKING_ROOT_LEFT.layout
    (True, <Layout.ROOT_LEFT: 'root_left'>)
    """

    #: both branches, selected by ``if_else`` on the sign of s
    GENERAL = "general"
    #: s >= 0 only
    DRIVING = "driving"
    #: s < 0 only, the layout decided symbolically
    BRAKING = "braking"
    BRAKING_ROOT = "braking_root"
    BRAKING_NOROOT = "braking_noroot"
    BRAKING_ROOT_LEFT = "braking_root_left"
    BRAKING_ROOT_RIGHT = "braking_root_right"

    @classmethod
    def of(cls, mode: Mode | str) -> Mode:
        """The mode ``mode`` (a :class:`Mode` or its value), else InputError."""
        if isinstance(mode, Mode):
            return mode
        try:
            return cls(mode)
        except ValueError:
            raise InputError(f"mode must be one of {MODES}, got {mode!r}") from None

    @classmethod
    def for_layout(cls, layout: Layout) -> Mode:
        """The mode that builds the braking branch for the states of ``layout``."""
        return cls(f"braking_{layout.value}")

    @property
    def layout(self) -> Layout | None:
        """The braking layout this mode is built for (None: any, or driving)."""
        prefix = "braking_"
        return Layout(self.value[len(prefix):]) if self.value.startswith(prefix) else None

    @property
    def drives(self) -> bool:
        """Whether the driving branch (s >= 0) is built."""
        return self in (Mode.GENERAL, Mode.DRIVING)

    @property
    def brakes(self) -> bool:
        """Whether the braking branch (s < 0) is built."""
        return self is not Mode.DRIVING


#: The values of :class:`Mode`, accepted wherever a mode is.
MODES = tuple(m.value for m in Mode)
def contact_forces(sinkage, slip, radius, width, soil, *, mode="general",
                   quadrature: QuadratureOptions | None = DEFAULT_QUADRATURE):
    """Drawbar pull, vertical force and driving torque as CasADi expressions.

    Parameters
    ----------
    sinkage : SX [m]
        Sinkage h, 0 < h < r.
    slip : SX [-]
        Slip s in [-1, 1] (Eq. 3): driving for s >= 0, braking for s < 0.
    radius, width : SX [m]
        Wheel radius r and width b.
    soil : sequence of SX
        Soil parameters in :data:`tracopt.model.soil.SOIL_PARAMETERS` order (10 of them),
        the friction angle in radians.
    mode : Mode or str
        :class:`Mode` or its value: "driving" and "braking" build only one branch
        (valid for s >= 0, resp. s < 0); "general" selects between them with
        ``if_else`` on the sign of s; "braking_<layout>" builds the braking branch for
        the states of one :class:`Layout`.
    quadrature : QuadratureOptions, optional
        Node counts for both branches; default :data:`DRIVING_QUADRATURE` for s >= 0
        and :data:`BRAKING_QUADRATURE` for s < 0.

    Returns
    -------
    dict
        SX expressions ``drawbar_pull`` [N], ``vertical_force`` [N], ``torque`` [N m],
        ``entry_angle`` [rad], ``max_stress_angle`` [rad].

    Notes
    -----
    The normal stress of Eq. (5) uses the sinkage exponent at the state's slip,
    n(s) = n + n_slip_driving s (s >= 0) or n + n_slip_braking |s| (s < 0); with both
    slopes zero it is the constant n of the paper.
    DP = r b int_0^theta_f (tau cos theta - sigma sin theta) dtheta (Eq. 1),
    Fz = r b int_0^theta_f (tau sin theta + sigma cos theta) dtheta (Eq. 2, sign
    corrected), T = r^2 b int_0^theta_f tau dtheta.

    Examples
    --------
    The drawbar pull of a wheel (r = b = 0.1 m) at sinkage 0.02 m on dry sand as an
    expression of the slip, and its derivative by AD:

    >>> import casadi as ca
    >>> from tracopt import soils
    >>> s = ca.SX.sym("s")
    >>> out = contact_forces(0.02, s, 0.1, 0.1, soils.get("dry-sand").parameter_vector(),
    ...                      mode="driving")
    >>> dp = ca.Function("dp", [s], [out["drawbar_pull"], ca.jacobian(out["drawbar_pull"], s)])
    >>> value, slope = (float(x) for x in dp(0.3))
    >>> print(f"DP(0.3) = {value:.3f} N, dDP/ds = {slope:.3f} N")
    DP(0.3) = -3.802 N, dDP/ds = 22.062 N
    """
    mode = Mode.of(mode)
    if len(soil) != len(SOIL_PARAMETERS):
        raise InputError(f"soil must have {len(SOIL_PARAMETERS)} entries {SOIL_PARAMETERS}")
    n, k_c, k_phi, cohesion, phi, modulus, c1, c2, n_drive, n_brake = (
        soil[i] for i in range(_READ))
    theta_f = st.entry_angle(sinkage, radius)
    theta_m = st.max_stress_angle(theta_f, slip, c1, c2)
    tan_phi = ca.tan(phi)

    sin_f, cos_f = ca.sin(theta_f), ca.cos(theta_f)

    def integrand(n_s):
        """The stresses at the sinkage exponent n_s of a branch (Eq. 5 with n(s))."""
        k = st.stress_modulus(radius, width, n_s, k_c, k_phi)

        def stresses(theta, depth_front, region, shear):
            trig = st.DepthTrig(depth_front, sin_f, cos_f)
            if region is Region.FRONT:
                stress_trig = trig
            else:
                front = False if region is Region.REAR else theta >= theta_m
                depth = st.mapped_depth(theta, theta_f, theta_m, front, depth_front)
                stress_trig = st.DepthTrig(depth, sin_f, cos_f)
            sigma = st.normal_stress(k, n_s, stress_trig.cos_difference())
            tau = (cohesion + sigma * tan_phi) * shear(depth_front, trig.sin_difference())
            c, s_ = trig.cos_sin()
            return (tau * c - sigma * s_, tau * s_ + sigma * c, tau)

        return stresses

    driving = braking = None
    if mode.drives:
        stresses = integrand(st.sinkage_exponent_driving(n, n_drive, slip))
        driving = driving_integrals(theta_f, theta_m, slip, radius, modulus, stresses,
                           quadrature or DRIVING_QUADRATURE)
    if mode.brakes:
        layout = mode.layout
        stresses = integrand(st.sinkage_exponent_braking(n, n_brake, slip))
        braking = braking_integrals(theta_f, theta_m, slip, radius, modulus, stresses,
                           quadrature or BRAKING_QUADRATURES[layout and layout.value], layout)
    if mode is Mode.GENERAL:
        drive = slip >= 0
        integrals = [ca.if_else(drive, d, b) for d, b in zip(driving, braking)]
    else:
        integrals = driving if mode is Mode.DRIVING else braking
    i_dp, i_fz, i_t = integrals
    return {
        "drawbar_pull": radius * width * i_dp,
        "vertical_force": radius * width * i_fz,
        "torque": radius * radius * width * i_t,
        "entry_angle": theta_f,
        "max_stress_angle": theta_m,
    }


def force_function(mode: Mode | str = "general",
                   quadrature: QuadratureOptions | None = DEFAULT_QUADRATURE) -> ca.Function:
    """The model as a ``casadi.Function`` (SX), with exact AD derivatives.

    Parameters
    ----------
    mode : Mode or str
        The branch built, as for :func:`contact_forces`.
    quadrature : QuadratureOptions, optional
        As for :func:`contact_forces`.

    Returns
    -------
    casadi.Function
        Inputs ``h`` [m], ``s`` [-], ``r`` [m], ``b`` [m], ``soil`` (10-vector in
        :data:`tracopt.model.soil.SOIL_PARAMETERS` order, phi in rad); outputs ``DP``
        [N], ``Fz`` [N], ``T`` [N m], ``theta_f`` [rad], ``theta_m`` [rad]; named
        ``tracopt_forces_<mode>``. Built once per mode and quadrature.

    Examples
    --------
    >>> from tracopt import soils
    >>> f = force_function("driving")
    >>> dp, fz, torque, theta_f, theta_m = (
    ...     float(x) for x in f(0.02, 0.3, 0.1, 0.1, soils.get("dry-sand").parameter_vector()))
    >>> print(f"DP = {dp:.2f} N, Fz = {fz:.1f} N, theta_f = {theta_f:.4f} rad")
    DP = -3.80 N, Fz = 56.2 N, theta_f = 0.6435 rad
    """
    return _force_function(Mode.of(mode), quadrature)


@cache
def _force_function(mode: Mode, quadrature: QuadratureOptions | None) -> ca.Function:
    """:func:`force_function` of a :class:`Mode`, built once."""
    h, s, r, b = (ca.SX.sym(x) for x in ("h", "s", "r", "b"))
    p = ca.SX.sym("soil", len(SOIL_PARAMETERS))
    out = contact_forces(h, s, r, b, [p[i] for i in range(p.numel())], mode=mode,
                         quadrature=quadrature)
    # common subexpressions (per-state factors rebuilt at every node) merged once
    outputs = ca.cse([out["drawbar_pull"], out["vertical_force"], out["torque"],
                      out["entry_angle"], out["max_stress_angle"]])
    return ca.Function(
        f"tracopt_forces_{mode.value}", [h, s, r, b, p], outputs,
        ["h", "s", "r", "b", "soil"], ["DP", "Fz", "T", "theta_f", "theta_m"])


def stress_expressions(theta, sinkage, slip, radius, width, soil):
    """Normal stress, shear stress and shear displacement at rim angle ``theta``.

    The pointwise model of Eqs. (4)-(8) (not integrated), for plots of the stress
    distribution (Figs. 4-5 of [1]); valid for 0 <= theta <= theta_f and every slip
    in [-1, 1]. Returns SX ``(sigma [Pa], tau [Pa], j [m], tau_max [Pa])``.

    Examples
    --------
    >>> import casadi as ca
    >>> import tracopt
    >>> theta = ca.SX.sym("theta")
    >>> soil = tracopt.soils.get("dry-sand").parameter_vector()
    >>> sigma, tau, j, tau_max = stress_expressions(theta, 0.02, 0.3, 0.1, 0.1, soil)
    >>> f = ca.Function("stress", [theta], [sigma, tau])
    >>> [round(float(v)) for v in f(0.3)]  # sigma, tau [Pa] at theta = 0.3 rad
    [15695, 3797]
    """
    n, k_c, k_phi, cohesion, phi, modulus, c1, c2, n_drive, n_brake = (
        soil[i] for i in range(_READ))
    theta_f = st.entry_angle(sinkage, radius)
    theta_m = st.max_stress_angle(theta_f, slip, c1, c2)
    n = ca.if_else(slip >= 0, st.sinkage_exponent_driving(n, n_drive, slip),
                   st.sinkage_exponent_braking(n, n_brake, slip))
    k = st.stress_modulus(radius, width, n, k_c, k_phi)
    sin_f, cos_f = ca.sin(theta_f), ca.cos(theta_f)
    depth_front = theta_f - theta
    trig = st.DepthTrig(depth_front, sin_f, cos_f)
    depth = st.mapped_depth(theta, theta_f, theta_m, theta >= theta_m, depth_front)
    sigma = st.normal_stress(k, n, ca.fmax(st.DepthTrig(depth, sin_f, cos_f).cos_difference(), 0))
    tau_max = st.shear_strength(cohesion, sigma, phi)
    j_drive = st.shear_displacement_driving(radius, depth_front, slip, trig.sin_difference())
    u = ca.fmax(1 + slip, st.BRAKING_FLOOR)
    g = st.braking_residual(depth_front, u - 1, trig.sin_difference())
    j = ca.if_else(slip >= 0, j_drive, radius * g / u)
    shear = ca.if_else(slip >= 0, st.shear_function_driving(j_drive, modulus),
                       st.shear_function_braking(radius, g, u - 1, modulus))
    return sigma, tau_max * shear, j, tau_max


@cache
def stress_function() -> ca.Function:
    """``casadi.Function`` (theta, h, s, r, b, soil) -> (sigma, tau, j, tau_max)."""
    theta, h, s, r, b = (ca.SX.sym(x) for x in ("theta", "h", "s", "r", "b"))
    p = ca.SX.sym("soil", len(SOIL_PARAMETERS))
    out = stress_expressions(theta, h, s, r, b, [p[i] for i in range(p.numel())])
    return ca.Function("tracopt_stresses", [theta, h, s, r, b, p], list(out),
                       ["theta", "h", "s", "r", "b", "soil"], ["sigma", "tau", "j", "tau_max"])
