"""The estimators' model: the wheel's states augmented with the soil parameters to estimate.

Both online estimators of :mod:`tracopt.mpc` (:mod:`~tracopt.mpc.mhe`, moving-horizon
estimation, and :mod:`~tracopt.mpc.ekf`, the extended Kalman filter) estimate the
augmented state z = (x, theta): the states x = (v, omega, h) of
:mod:`tracopt.mpc.dynamics` and some soil parameters theta, which the model treats as
constant (a random walk in the estimators). The interval is the prediction model of
the OCP (:func:`tracopt.mpc.dynamics.prediction_function`: the same symbolic contact
forces, Eqs. (1)-(9) of [1], the cheap quadrature, the torque and rail force held over
the interval), integrated by :func:`tracopt.mpc.integrator.rk4`, with the soil vector
built from the nominal soil and theta; its exact Jacobians with respect to x and theta
come from CasADi's AD on the SX graph.

Coordinates. theta holds the estimated parameters in the coordinates the estimators
work in (:func:`to_coordinate`): the natural logarithm of the scale parameters that
must stay positive (k_c, k_phi, K: a standard deviation in them is a relative one),
the friction angle in radians, cohesion in kPa, the others as they are.

Measurements. y = x + noise: speed and angular speed with a relative standard
deviation (a fraction of the measured value, floored at :data:`NOISE_FLOOR`), sinkage
with an absolute one [m] (:meth:`EstimatorSettings.measurement_std`). The applied
torque and the rail force F_ext are known (F_ext as the controller knows it: the rail's
force sensor of the rig of Fig. 2 in [1]).

References
----------
.. [1] K. Nagaoka, N. Mizukami, T. Kubota, "Prediction of Tractive Limitations of a
   Rigid Wheel on Loose Soil", 2012.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import cache

import casadi as ca
import numpy as np

from ..common import validation as val
from ..common.errors import InputError
from ..model.contact import QuadratureOptions
from ..model.soil import Soil
from .dynamics import PREDICTION_QUADRATURE, STATES, WheelDynamics, prediction_function
from .integrator import rk4

#: Parameters estimated in log coordinates (positive scale parameters).
LOG_PARAMETERS = frozenset({"k_c", "k_phi", "shear_deformation_modulus"})
#: Units of the linear coordinates: value in the soil vector (SI, phi in rad) / scale.
LINEAR_SCALES = {"cohesion": 1e3}
#: Default bounds of the estimated parameters, public units (phi in degrees, K in m,
#: c in Pa, k_c, k_phi in their n-dependent units); a parameter without an entry must
#: be given its bounds.
DEFAULT_BOUNDS = {"friction_angle": (15.0, 50.0), "shear_deformation_modulus": (0.004, 0.08),
                  "cohesion": (0.0, 3000.0), "k_phi": (1e5, 1e7), "k_c": (10.0, 1e5),
                  "n": (0.5, 1.5)}
#: Default prior standard deviations, in coordinates (phi 5 deg, K and k_phi by a
#: factor e^0.5 = 1.65, c 0.5 kPa, n 0.1).
DEFAULT_PRIOR_STD = {"friction_angle": math.radians(5.0), "shear_deformation_modulus": 0.5,
                     "cohesion": 0.5, "k_phi": 0.5, "k_c": 0.5, "n": 0.1}
#: Default random walk of the parameters per square root of a second, in coordinates
#: (phi 1 deg, K and k_phi 10 %, c 0.1 kPa, n 0.02): what lets an estimate follow an
#: unannounced soil change.
DEFAULT_RANDOM_WALK = {"friction_angle": math.radians(1.0), "shear_deformation_modulus": 0.1,
                       "cohesion": 0.1, "k_phi": 0.1, "k_c": 0.1, "n": 0.02}
#: Floors of the measurement standard deviations of speed [m/s] and angular speed
#: [rad/s] (a relative noise of a value near zero).
NOISE_FLOOR = (1e-4, 1e-3)


def to_coordinate(name: str, value: float) -> float:
    """The estimator's coordinate of a soil parameter given in public units.

    Examples
    --------
    >>> round(to_coordinate("friction_angle", 35.0), 6), round(to_coordinate("cohesion", 170.0), 6)
    (0.610865, 0.17)
    >>> round(to_coordinate("shear_deformation_modulus", 0.0178), 6)
    -4.028557
    """
    v = float(value)
    if name == "friction_angle":
        return math.radians(v)
    if name in LOG_PARAMETERS:
        if not v > 0.0:
            raise InputError(f"{name} is estimated in log coordinates and must be > 0, got {v:g}")
        return math.log(v)
    return v / LINEAR_SCALES.get(name, 1.0)


def from_coordinate(name: str, coordinate):
    """The public value (phi in degrees) of a coordinate; numbers, arrays or SX.

    Examples
    --------
    >>> float(round(from_coordinate("friction_angle", to_coordinate("friction_angle", 35.0)), 12))
    35.0
    """
    if name == "friction_angle":
        return np.degrees(coordinate)
    if name in LOG_PARAMETERS:
        return np.exp(coordinate)
    return coordinate * LINEAR_SCALES.get(name, 1.0)


def soil_entry(name: str, coordinate):
    """The soil-vector entry (SI, phi in rad) of a coordinate; numbers or SX."""
    if name == "friction_angle":
        return coordinate
    if name in LOG_PARAMETERS:
        return ca.exp(coordinate) if isinstance(coordinate, ca.SX) else np.exp(coordinate)
    return coordinate * LINEAR_SCALES.get(name, 1.0)


@dataclass(frozen=True)
class EstimatorSettings:
    """What the online estimators estimate, their noise model, bounds and horizon.

    Parameters
    ----------
    dynamics : WheelDynamics
        The model (as the OCP's).
    parameters : tuple of str
        Soil parameters to estimate, names of :attr:`tracopt.Soil.parameter_names`
        (friction_angle and shear_deformation_modulus at least).
    bounds : tuple of (float, float), optional
        (lower, upper) per parameter in public units (phi in degrees); default
        :data:`DEFAULT_BOUNDS`.
    prior_std : tuple of float, optional
        Standard deviation of the initial estimate per parameter, in coordinates
        (module notes); default :data:`DEFAULT_PRIOR_STD`.
    random_walk : tuple of float, optional
        Random walk of each parameter per square root of a second, in coordinates;
        default :data:`DEFAULT_RANDOM_WALK`.
    measurement_noise : (float, float, float)
        Standard deviations of the measured speed and angular speed (relative, a
        fraction of the value) and sinkage (absolute, [m]).
    process_noise : (float, float, float)
        Standard deviations per interval of the model error of v [m/s], omega
        [rad/s], h [m] (the prediction model against the plant).
    initial_state_std : (float, float, float)
        Prior standard deviation of the first state beyond the measurement's [m/s,
        rad/s, m].
    horizon : int
        Samples of the MHE window minus one (N intervals, N + 1 measurements; 20 = 2 s
        by default).
    iterations : int
        Gauss–Newton iterations of the MHE per sample (1: real-time iteration).
    uncertainty_factor : float
        kappa of the sinkage bound: the limit is taken at its minimum over the
        kappa-sigma ellipse of the estimate (:mod:`tracopt.mpc.interpolated_limit`).
    dt : float [s]
        Sampling period (= the control period).
    substeps : int
        RK4 steps per interval of the estimators' model. Two by default: one RK4 step
        of 0.1 s is unstable where the wheel's spin is stiff (|lambda| dt > 2.8; lunar
        soil with phi 45 deg and K 8.9 mm on the nominal wheel has lambda = -31 1/s at
        s = 0.1), and a prior on such a soil then makes the EKF diverge.
    quadrature : QuadratureOptions
        Quadrature of the model (the OCP's prediction quadrature by default).
    change_threshold : float
        The MHE's test for a change of the soil (:mod:`tracopt.mpc.mhe`, "Soil
        changes"): when the normalised innovation squared of a new measurement (3
        degrees of freedom) exceeds it, the window restarts at the sample before it,
        its arrival cost the last estimate with the parameters' covariance grown by
        the random walk over the window's span (capped at the prior). Default 100 (the chi-square
        probability of 3 degrees of freedom beyond it is 1e-20; without a change the
        largest seen in the scenarios of issue 15 was 36, docs/mpc.md); ``inf``
        turns the test off. Not used by the EKF (its random walk follows a change;
        a covariance reset at a detected change was tried and not kept, docs/mpc.md).
        Not in the repr: it does not change the model (nor the generated code,
        whose name is the repr's hash).

    Examples
    --------
    >>> st = EstimatorSettings(parameters=("friction_angle", "shear_deformation_modulus"))
    >>> st.bounds, st.horizon, st.substeps
    (((15.0, 50.0), (0.004, 0.08)), 20, 2)
    >>> EstimatorSettings(parameters=("friction_angle",))
    Traceback (most recent call last):
    ...
    tracopt.common.errors.InputError: estimator parameters must include friction_angle and shear_deformation_modulus, got ('friction_angle',)
    """

    dynamics: WheelDynamics = field(default_factory=WheelDynamics)
    parameters: tuple = ("friction_angle", "shear_deformation_modulus")
    bounds: tuple | None = None
    prior_std: tuple | None = None
    random_walk: tuple | None = None
    measurement_noise: tuple = (0.01, 0.01, 5e-4)
    process_noise: tuple = (1e-4, 1e-3, 2e-5)
    initial_state_std: tuple = (0.01, 0.1, 2e-3)
    horizon: int = 20
    iterations: int = 1
    uncertainty_factor: float = 2.0
    dt: float = 0.1
    substeps: int = 2
    quadrature: QuadratureOptions = PREDICTION_QUADRATURE
    change_threshold: float = field(default=100.0, repr=False)

    def __post_init__(self):
        names = self.parameters
        if isinstance(names, str) or not isinstance(names, (tuple, list)):
            raise InputError(f"estimator parameters must be a list of names, got {names!r}")
        names = tuple(names)
        unknown = [n for n in names if n not in Soil.parameter_names]
        if unknown:
            raise InputError(f"estimator parameters must be soil parameters "
                             f"{', '.join(Soil.parameter_names)}, got {unknown[0]!r}")
        if len(set(names)) != len(names):
            raise InputError(f"estimator parameters must not repeat, got {names!r}")
        if not {"friction_angle", "shear_deformation_modulus"} <= set(names):
            raise InputError("estimator parameters must include friction_angle and "
                             f"shear_deformation_modulus, got {names!r}")
        object.__setattr__(self, "parameters", names)
        bounds = self._per_parameter("bounds", DEFAULT_BOUNDS, pair=True)
        for n, (lo, hi) in zip(names, bounds):
            if not lo < hi:
                raise InputError(f"estimator bounds of {n} must satisfy lower < upper, "
                                 f"got ({lo:g}, {hi:g})")
            if n in LOG_PARAMETERS and not lo > 0.0:
                raise InputError(f"estimator bounds of {n} must be > 0 (log coordinates), "
                                 f"got ({lo:g}, {hi:g})")
            if n == "friction_angle" and not 0.0 < lo < hi < 90.0:
                raise InputError(f"estimator bounds of friction_angle must lie in (0, 90) "
                                 f"degrees, got ({lo:g}, {hi:g})")
        object.__setattr__(self, "bounds", bounds)
        for key, table in (("prior_std", DEFAULT_PRIOR_STD), ("random_walk", DEFAULT_RANDOM_WALK)):
            values = self._per_parameter(key, table)
            for n, x in zip(names, values):
                (val.positive if key == "prior_std" else val.nonnegative)(f"{key} of {n}", x)
            object.__setattr__(self, key, values)
        for key in ("measurement_noise", "process_noise", "initial_state_std"):
            values = tuple(getattr(self, key))
            if len(values) != len(STATES):
                raise InputError(f"{key} must have {len(STATES)} entries ({', '.join(STATES)}), "
                                 f"got {values!r}")
            object.__setattr__(self, key, tuple(val.positive(f"{key} of {s}", x)
                                                for s, x in zip(STATES, values)))
        for key, lo in (("horizon", 1), ("iterations", 1), ("substeps", 1)):
            x = getattr(self, key)
            if isinstance(x, bool) or not isinstance(x, int) or x < lo:
                raise InputError(f"estimator {key} must be an integer >= {lo}, got {x!r}")
        val.nonnegative("uncertainty_factor", self.uncertainty_factor)
        ct = self.change_threshold
        if isinstance(ct, bool) or not isinstance(ct, (int, float)) or not ct > 0.0:
            raise InputError(f"estimator change_threshold must be a number > 0 (inf: no "
                             f"test), got {ct!r}")
        val.positive("dt", self.dt, " s")
        if not isinstance(self.dynamics, WheelDynamics):
            raise InputError("estimator dynamics must be a tracopt.mpc.WheelDynamics, got "  # noqa: TRY004
                             f"{type(self.dynamics).__name__}")

    def _per_parameter(self, key: str, defaults: dict, pair: bool = False) -> tuple:
        given = getattr(self, key)
        names = self.parameters
        if given is None:
            missing = [n for n in names if n not in defaults]
            if missing:
                raise InputError(f"estimator {key} must be given for {missing[0]} (no default)")
            return tuple(defaults[n] for n in names)
        given = tuple(given)
        if len(given) != len(names):
            raise InputError(f"estimator {key} must have one entry per parameter "
                             f"({len(names)}), got {len(given)}")
        if pair:
            out = []
            for n, b in zip(names, given):
                if not isinstance(b, (tuple, list)) or len(b) != 2:
                    raise InputError(f"estimator bounds of {n} must be a (lower, upper) pair, "
                                     f"got {b!r}")
                out.append((val.real(f"lower bound of {n}", b[0]),
                            val.real(f"upper bound of {n}", b[1])))
            return tuple(out)
        return tuple(val.real(f"{key} of {n}", x) for n, x in zip(names, given))

    @property
    def n_parameters(self) -> int:
        return len(self.parameters)

    @property
    def coordinate_bounds(self) -> tuple:
        """(lower, upper) arrays of theta in coordinates."""
        lo = np.array([to_coordinate(n, b[0]) for n, b in zip(self.parameters, self.bounds)])
        hi = np.array([to_coordinate(n, b[1]) for n, b in zip(self.parameters, self.bounds)])
        return lo, hi

    def coordinates(self, soil: Soil) -> np.ndarray:
        """theta of a soil (its values of the estimated parameters), in coordinates."""
        return np.array([to_coordinate(n, getattr(soil, n)) for n in self.parameters])

    def nominal_coordinates(self, settings_of: str, soil) -> np.ndarray:
        """theta of the nominal soil of an estimator, checked against the bounds.

        ``settings_of`` names the estimator for the message. Raises InputError when
        ``soil`` is not a Soil or one of its estimated values lies outside the bounds.

        Examples
        --------
        >>> import tracopt
        >>> st = EstimatorSettings()
        >>> st.nominal_coordinates("ekf", tracopt.soils.get("lunar")).round(4).tolist()
        [0.6109, -4.0286]
        >>> st.nominal_coordinates("ekf", tracopt.soils.get("lunar").replace(friction_angle=60.0))
        Traceback (most recent call last):
        ...
        tracopt.common.errors.InputError: ekf: the nominal soil's friction_angle = 60 is outside the estimator bounds (15, 50)
        """
        if not isinstance(soil, Soil):
            raise InputError(f"{settings_of}: soil must be a tracopt.Soil, got "
                             f"{type(soil).__name__}")
        theta = self.coordinates(soil)
        lo, hi = self.coordinate_bounds
        for n, b, t, a, z in zip(self.parameters, self.bounds, theta, lo, hi):
            if not a <= t <= z:
                raise InputError(f"{settings_of}: the nominal soil's {n} = "
                                 f"{getattr(soil, n):g} is outside the estimator bounds "
                                 f"({b[0]:g}, {b[1]:g})")
        return theta

    def soil(self, base: Soil, theta) -> Soil:
        """``base`` with the estimated parameters set to ``theta`` (coordinates)."""
        return base.replace(**{n: float(from_coordinate(n, t))
                               for n, t in zip(self.parameters, theta)})

    def measurement_std(self, y) -> np.ndarray:
        """Standard deviations of a measurement y = (v, omega, h) (module notes)."""
        rel_v, rel_w, sd_h = self.measurement_noise
        return np.array([max(rel_v * abs(float(y[0])), NOISE_FLOOR[0]),
                         max(rel_w * abs(float(y[1])), NOISE_FLOOR[1]), sd_h])

    def parameter_noise(self) -> np.ndarray:
        """Variance of the random walk of theta over one interval (coordinates)."""
        return np.asarray(self.random_walk) ** 2 * self.dt


@cache
def augmented_interval(settings: EstimatorSettings) -> ca.Function:
    """``(x[nx], theta[n], u, f_ext, soil[n_soil]) -> (x_next, A_x, A_theta)``, SX.

    One interval of the estimators' model (module notes): ``soil`` is the nominal
    soil vector (:attr:`tracopt.Soil.parameter_names` order), whose entries of the
    estimated parameters are replaced by ``theta`` (coordinates); A_x = dx_next/dx
    (nx x nx), A_theta = dx_next/dtheta (nx x n), exact (AD). Cached per settings.

    Examples
    --------
    >>> import tracopt
    >>> st = EstimatorSettings()
    >>> f = augmented_interval(st)
    >>> lunar = tracopt.soils.get("lunar")
    >>> out = f([0.1, 1.5, 0.024], st.coordinates(lunar), 3.0, 2.0, lunar.parameter_vector())
    >>> [o.shape for o in out]
    [(3, 1), (3, 3), (3, 2)]
    """
    rates = prediction_function(settings.dynamics, settings.quadrature)
    nx = len(STATES)
    x, u, fe = ca.SX.sym("x", nx), ca.SX.sym("u"), ca.SX.sym("f_ext")
    theta = ca.SX.sym("theta", settings.n_parameters)
    base = ca.SX.sym("soil", len(Soil.parameter_names))
    soil = _soil_with_theta(settings, base, theta)
    xn = rk4(lambda z: rates(z, u, fe, soil), x, settings.dt, settings.substeps)
    import hashlib

    tag = hashlib.sha256(repr(settings).encode()).hexdigest()[:10]
    return ca.Function(f"tracopt_mpc_augint_{tag}", [x, theta, u, fe, base],
                       [xn, ca.jacobian(xn, x), ca.jacobian(xn, theta)],
                       ["x", "theta", "u", "f_ext", "soil"], ["xf", "A_x", "A_theta"])


def _soil_with_theta(settings: EstimatorSettings, base, theta):
    """The soil vector ``base`` with the estimated entries replaced by ``theta`` (SX)."""
    entries = [base[i] for i in range(base.numel())]
    for j, name in enumerate(settings.parameters):
        entries[Soil.parameter_names.index(name)] = soil_entry(name, theta[j])
    return ca.vertcat(*entries)


@cache
def compact_interval(settings: EstimatorSettings) -> ca.Function:
    """:func:`augmented_interval` written with calls: small generated code (MX).

    The same RK4 steps and exact Jacobian, with the Jacobian propagated through the
    stages by the chain rule (the variational equation of RK4: with
    D = d(stage input)/d(x_0, theta), dk_i = J_f(x_i) [D_i; 0 I]) and the rates and
    their Jacobian J_f = d xdot/d(x, theta) one SX function called 4 x ``substeps``
    times. :func:`augmented_interval` inlines all of them (about 70,000 operations
    for two substeps); here the generated C holds one copy (a twelfth of that), which
    is what a closed loop pays for with cold instruction caches between the NMPC's
    solves (:mod:`tracopt.mpc.ekf`, module notes). Equal to :func:`augmented_interval`
    to rounding.
    """
    rates = prediction_function(settings.dynamics, settings.quadrature)
    nx, nth = len(STATES), settings.n_parameters
    x, u, fe = ca.SX.sym("x", nx), ca.SX.sym("u"), ca.SX.sym("f_ext")
    theta = ca.SX.sym("theta", nth)
    base = ca.SX.sym("soil", len(Soil.parameter_names))
    xdot = rates(x, u, fe, _soil_with_theta(settings, base, theta))
    import hashlib

    tag = hashlib.sha256(repr(settings).encode()).hexdigest()[:10]
    rj = ca.Function(f"tracopt_mpc_ratesjac_{tag}", [x, theta, u, fe, base],
                     [xdot, ca.jacobian(xdot, ca.vertcat(x, theta))])
    X, T = ca.MX.sym("x", nx), ca.MX.sym("theta", nth)
    U, F, B = ca.MX.sym("u"), ca.MX.sym("f_ext"), ca.MX.sym("soil", base.numel())
    h = settings.dt / settings.substeps
    E = ca.horzcat(ca.DM.zeros(nth, nx), ca.DM.eye(nth))  # d theta / d(x_0, theta)
    xk, D = X, ca.horzcat(ca.DM.eye(nx), ca.DM.zeros(nx, nth))
    for _ in range(settings.substeps):
        ks, dks = [], []
        for c in (0.0, 0.5, 0.5, 1.0):
            xi = xk if not ks else xk + c * h * ks[-1]
            Di = D if not dks else D + c * h * dks[-1]
            f, J = rj(xi, T, U, F, B)
            ks.append(f)
            dks.append(ca.mtimes(J, ca.vertcat(Di, E)))
        xk = xk + h / 6 * (ks[0] + 2 * ks[1] + 2 * ks[2] + ks[3])
        D = D + h / 6 * (dks[0] + 2 * dks[1] + 2 * dks[2] + dks[3])
    return ca.Function(f"tracopt_mpc_augint2_{tag}", [X, T, U, F, B],
                       [xk, D[:, :nx], D[:, nx:]],
                       ["x", "theta", "u", "f_ext", "soil"], ["xf", "A_x", "A_theta"])


@cache
def compiled_interval(settings: EstimatorSettings, use_compiled: bool = True) -> ca.Function:
    """:func:`compact_interval`, generated as C and compiled (cached on disk), or as is.

    ``use_compiled=False`` (or no C compiler) returns the MX function itself.
    """
    fn = compact_interval(settings)
    if not use_compiled:
        return fn
    from ..numeric.compile import compiled

    return compiled(fn)


@dataclass(frozen=True)
class Estimate:
    """One step of an online estimator: the augmented state and its covariance.

    Attributes
    ----------
    state : ndarray (nx,)
        Estimated (v [m/s], omega [rad/s], h [m]) at the time of the last measurement.
    theta : ndarray (n,)
        Estimated parameters in coordinates (module notes), within the bounds.
    covariance : ndarray (nx + n, nx + n)
        Covariance of (state, theta) in coordinates.
    parameters : tuple of str
        Names of theta's entries.
    success : bool
        Whether the estimator's update succeeded; if not, ``state`` and ``theta``
        are the prediction of the previous estimate and the covariance is inflated by
        the process noise (the estimator's documented fallback).
    status : str
    elapsed : float [s]
        Wall time of the update (time.perf_counter).
    iterations : int

    Examples
    --------
    >>> import numpy as np
    >>> e = Estimate(np.array([0.1, 1.4, 0.03]), np.array([np.radians(35.0), np.log(0.0178)]),
    ...              np.diag([1e-6, 1e-4, 1e-8, np.radians(1.0) ** 2, 0.01]),
    ...              ("friction_angle", "shear_deformation_modulus"), True, "solved", 1e-4, 1)
    >>> e.values().round(4).tolist(), e.std().round(4).tolist()
    ([35.0, 0.0178], [0.0175, 0.1])
    """

    state: np.ndarray
    theta: np.ndarray
    covariance: np.ndarray = field(repr=False)
    parameters: tuple
    success: bool
    status: str
    elapsed: float
    iterations: int

    def values(self) -> np.ndarray:
        """The estimated parameters in public units (phi in degrees, K in m, c in Pa)."""
        return np.array([float(from_coordinate(n, t)) for n, t in zip(self.parameters, self.theta)])

    def std(self) -> np.ndarray:
        """Standard deviations of theta, in coordinates."""
        nx = self.state.size
        return np.sqrt(np.maximum(np.diag(self.covariance)[nx:], 0.0))

    def band(self, factor: float = 2.0) -> tuple:
        """(lower, upper) of theta +- ``factor`` standard deviations, in public units."""
        lo = [float(from_coordinate(n, t - factor * s))
              for n, t, s in zip(self.parameters, self.theta, self.std())]
        hi = [float(from_coordinate(n, t + factor * s))
              for n, t, s in zip(self.parameters, self.theta, self.std())]
        return np.array(lo), np.array(hi)

    @property
    def parameter_covariance(self) -> np.ndarray:
        """The theta block of the covariance (coordinates)."""
        nx = self.state.size
        return self.covariance[nx:, nx:]


def cap_parameter_covariance(P: np.ndarray, prior_std, nx: int = len(STATES)) -> np.ndarray:
    """Bound the parameter block of a covariance by the prior's (anti-windup).

    Without excitation the data say nothing about some direction of theta, and the
    random walk grows the variance along it without limit (covariance windup): the
    estimate then wanders along it with every disturbance. The theta block C of P is
    contracted, C <- T C T' with T = D V min(1, lambda)^(1/2) lambda^(-1/2) V' D^-1
    (D = diag(prior_std), V lambda V' = D^-1 C D^-1), so that no direction is more
    uncertain than the prior; the cross block B <- B T' (P stays positive
    semi-definite: it is transformed by blockdiag(I, T)). Directions the data do
    determine are unchanged.

    Examples
    --------
    >>> P = np.diag([1e-6, 1e-4, 1e-8, 4.0, 0.01])
    >>> cap_parameter_covariance(P, [1.0, 0.5]).diagonal().round(8).tolist()
    [1e-06, 0.0001, 1e-08, 1.0, 0.01]
    """
    P = np.array(P, float)
    d = np.asarray(prior_std, float)
    C = P[nx:, nx:] / np.outer(d, d)
    lam, V = np.linalg.eigh(0.5 * (C + C.T))
    if lam.max() <= 1.0:
        return P
    s = np.sqrt(np.minimum(1.0, np.maximum(lam, 1e-300)) / np.maximum(lam, 1e-300))
    T = (d[:, None] * (V * s[None, :]) @ V.T) / d[None, :]
    P[nx:, nx:] = T @ P[nx:, nx:] @ T.T
    P[:nx, nx:] = P[:nx, nx:] @ T.T
    P[nx:, :nx] = P[:nx, nx:].T
    return P


def symmetric_eigen_sx(C, sweeps: int | None = None) -> tuple:
    """Eigenvalues and eigenvectors (lambda, V) of a small symmetric SX matrix, C = V diag(lambda) V'.

    Cyclic Jacobi rotations [1] unrolled into the expression graph (CasADi has no
    symbolic eigensolver): the rotation of the pair (p, q) by
    t = atan2(2 C_pq, C_qq - C_pp) / 2 zeroes C_pq. One rotation is exact for n = 2;
    for n > 2, ``sweeps`` sweeps over all pairs (default 8: Jacobi converges
    quadratically, a few sweeps reach rounding for the n <= 6 of the estimators).

    References
    ----------
    .. [1] G. H. Golub, C. F. Van Loan, *Matrix Computations*, 4th ed., Sec. 8.5.

    Examples
    --------
    >>> C = ca.SX.sym("C", 3, 3)
    >>> lam, V = symmetric_eigen_sx(ca.triu(C) + ca.triu(C, False).T)
    >>> f = ca.Function("eig", [C], [lam])
    >>> A = np.array([[4.0, 1.0, 0.5], [1.0, 3.0, 0.2], [0.5, 0.2, 1.0]])
    >>> bool(np.allclose(np.sort(np.asarray(f(A)).ravel()), np.linalg.eigvalsh(A), atol=1e-12))
    True
    """
    n = C.size1()
    V = ca.SX.eye(n)
    pairs = [(p, q) for p in range(n) for q in range(p + 1, n)]
    for _ in range(1 if n <= 2 else (8 if sweeps is None else sweeps)):
        for p, q in pairs:
            t = 0.5 * ca.atan2(2.0 * C[p, q], C[q, q] - C[p, p])
            c, s = ca.cos(t), ca.sin(t)
            J = ca.SX.eye(n)
            J[p, p], J[q, q], J[p, q], J[q, p] = c, c, s, -s
            C = ca.mtimes([J.T, C, J])
            V = ca.mtimes(V, J)
    return ca.diag(C), V


def cap_parameter_covariance_sx(P, prior_std, nx: int = len(STATES)):
    """:func:`cap_parameter_covariance` as an SX expression (the EKF's compiled step).

    The same contraction, with the eigendecomposition of D^-1 C D^-1 by
    :func:`symmetric_eigen_sx`; P unchanged (exactly) where no eigenvalue exceeds 1.
    """
    n = P.size1() - nx
    d = ca.DM(np.asarray(prior_std, float))
    C = P[nx:, nx:] / ca.mtimes(d, d.T)
    lam, V = symmetric_eigen_sx(0.5 * (C + C.T))
    s = ca.if_else(lam > 1.0, 1.0 / ca.sqrt(ca.fmax(lam, 1e-300)), 1.0)
    T = ca.mtimes([ca.diag(d), V, ca.diag(s), V.T, ca.diag(1.0 / d)])
    cap = ca.SX(P)
    cap[nx:, nx:] = ca.mtimes([T, P[nx:, nx:], T.T])
    cap[:nx, nx:] = ca.mtimes(P[:nx, nx:], T.T)
    cap[nx:, :nx] = cap[:nx, nx:].T
    worst = lam[0] if n == 1 else ca.mmax(lam)
    return ca.if_else(worst > 1.0, cap, P)
