"""The tractive limit as a smooth function of the soil parameters, for the MPC's sinkage bound.

Built once per wheel and nominal soil from :func:`tracopt.limit_surface` (the
over-interval limit, slips [0, 1], every grid point solved and certified), the limit
h/r over a grid of (phi, K) — and of cohesion c and n when they are estimated too —
is interpolated by a cubic B-spline (``casadi.interpolant``, "bspline": it passes
through every grid value and has continuous second derivatives), in the coordinates
of the estimators (:func:`tracopt.mpc.augmented.to_coordinate`: phi in radians, ln K,
c in kPa, n). The other soil parameters are those of the nominal soil.

Grid points without a limit. "no-limit" (the wheel still pulls at h/r = 0.995 at some
slip, :data:`tracopt.limits.result.MAX_RATIO`) gets the value 0.995: the limit is at
least that, and the model is not evaluated deeper (the MPC clips h there); the
limit tends to it continuously at the border of that region. "no-traction" (DP < 0
at every sinkage and slip: the wheel never pulls) gets 0: no sinkage is safe there
(the bound asks for the least sinkage the MPC can reach). The limit jumps at the
border of a no-traction region, so the interpolant is not accurate within one grid
cell of it: choose the grid (the estimator's bounds) to exclude it (the default grids
of the nominal soils of tracopt have none). A point that could not be solved
("solver-failed", "not-certified") is an error: a number is either right or not given.
Values are clipped to [0, 0.995].

The bound (:meth:`InterpolatedLimit.bound`): with the estimate theta_hat, its
covariance Sigma (coordinates), a square root S (S S' = Sigma) and kappa (the
estimators' ``uncertainty_factor``, 2 by default),

    bound = (1 - margin) * max(0, min(L(theta_hat) - kappa sigma_L,
                                      min_j L(theta_hat + kappa S e_j)))

with sigma_L = sqrt(grad L' Sigma grad L), the standard deviation of L by the delta
method (the margin grows with the estimate's uncertainty; exact for an L linear in
theta), and the minimum of L over the kappa-sigma points in the 2 n + 2 n (n - 1) unit
directions e_j = +-e_i, +-(e_i +- e_l) / sqrt(2) (for n = 2 the eight points of the
kappa-sigma ellipse at 45 degree steps), each clipped to the grid: the linearisation
alone misses a limit that falls off beyond a plateau (the no-limit region, where
grad L = 0).
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field
from functools import cache

import casadi as ca
import numpy as np

from ..common.errors import InputError, SolverError
from ..limits.result import MAX_RATIO
from ..limits.surface import limit_surface
from ..model.soil import Soil
from ..model.wheel import Wheel
from .augmented import LOG_PARAMETERS, to_coordinate

#: Axes an interpolated limit may have, in this order (those of limit_surface).
AXES = ("friction_angle", "shear_deformation_modulus", "cohesion", "n")
#: Default grid points per axis: phi 36 (1 degree over the estimators' default bounds
#: 15-50 degrees), K 31 (log-spaced, 10 % steps over 4-80 mm); c and n 7.
DEFAULT_POINTS = {"friction_angle": 36, "shear_deformation_modulus": 31, "cohesion": 7, "n": 7}


@dataclass(frozen=True)
class LimitBound:
    """The sinkage bound of one step (:meth:`InterpolatedLimit.bound`).

    Attributes
    ----------
    limit : float [-]
        L(theta_hat), the interpolated limit at the estimate.
    worst : float [-]
        Its minimum over the kappa-sigma points.
    bound : float [-]
        (1 - margin) * worst: the largest h/r the OCP allows.
    """

    limit: float
    worst: float
    bound: float


@dataclass(frozen=True)
class InterpolatedLimit:
    """The tractive limit h/r of a wheel over a grid of soil parameters, interpolated.

    Attributes
    ----------
    wheel : Wheel
    soil : Soil
        The nominal soil (all parameters that are not axes).
    axes : tuple of str
        Names of the axes (:data:`AXES` order).
    grids : tuple of ndarray
        Grid of each axis in public units (phi in degrees, K in m, c in Pa).
    values : ndarray
        The limits on the grid (filled where there is none, module notes).
    status : ndarray of str
        Status of each grid point from :func:`tracopt.limit_surface`.
    function : casadi.Function
        theta (coordinates of the axes) -> L, the B-spline (SX-callable).
    slip_interval : tuple
    """

    wheel: Wheel
    soil: Soil
    axes: tuple
    grids: tuple
    values: np.ndarray = field(repr=False)
    status: np.ndarray = field(repr=False)
    function: ca.Function = field(repr=False, compare=False)
    slip_interval: tuple = (0.0, 1.0)

    def __call__(self, soil_or_theta) -> float:
        """L at a Soil (its values of the axes) or at coordinates of the axes.

        Examples
        --------
        Not run here (builds a limit surface):

        >>> import tracopt
        >>> lim = interpolated_limit(tracopt.Wheel(0.1, 0.1), tracopt.soils.get("lunar"))
        ... # doctest: +SKIP
        >>> round(lim(tracopt.soils.get("lunar")), 3)  # doctest: +SKIP
        0.565
        """
        theta = self.coordinates(soil_or_theta) if isinstance(soil_or_theta, Soil) \
            else np.asarray(soil_or_theta, float)
        return float(np.clip(float(self.function(self._clip(theta))), 0.0, MAX_RATIO))

    def coordinates(self, soil: Soil) -> np.ndarray:
        """The coordinates of a soil's values of the axes."""
        return np.array([to_coordinate(n, getattr(soil, n)) for n in self.axes])

    @property
    def box(self) -> tuple:
        """(lower, upper) of the grid in coordinates."""
        lo = np.array([to_coordinate(n, g[0]) for n, g in zip(self.axes, self.grids)])
        hi = np.array([to_coordinate(n, g[-1]) for n, g in zip(self.axes, self.grids)])
        return lo, hi

    def _clip(self, theta):
        lo, hi = self.box
        return np.clip(theta, lo, hi)

    def bound(self, theta, covariance, margin: float, factor: float) -> LimitBound:
        """The sinkage bound at an estimate (module notes).

        Parameters
        ----------
        theta : array (n_axes,)
            Estimate of the axes' parameters, coordinates.
        covariance : array (n_axes, n_axes)
            Its covariance (coordinates).
        margin : float
            The OCP's margin.
        factor : float
            kappa.

        Returns
        -------
        LimitBound
        """
        theta = self._clip(np.asarray(theta, float))
        cov = np.asarray(covariance, float)
        pts = theta[None, :] + factor * _directions(theta.size) @ _sqrt_psd(cov).T
        pts = self._clip(np.vstack([theta, pts]))
        vals = np.clip(np.asarray(self._mapped(pts.shape[0])(pts.T)).ravel(), 0.0, MAX_RATIO)
        grad = self.gradient(theta)
        sigma = math.sqrt(max(float(grad @ cov @ grad), 0.0))
        worst = max(0.0, min(float(vals[0]) - factor * sigma, float(vals.min())))
        return LimitBound(float(vals[0]), worst, (1.0 - margin) * worst)

    def _mapped(self, n: int) -> ca.Function:
        return _mapped_function(self.function, n)

    def gradient(self, theta) -> np.ndarray:
        """dL/dtheta at coordinates ``theta`` (the B-spline's derivative)."""
        return np.asarray(_gradient_function(self.function)(self._clip(theta))).ravel()


@cache
def _mapped_function(function: ca.Function, n: int) -> ca.Function:
    return function.map(n)


@cache
def _gradient_function(function: ca.Function) -> ca.Function:
    t = ca.MX.sym("theta", function.size1_in(0))
    return ca.Function("tracopt_limit_gradient", [t], [ca.gradient(function(t), t)])


@cache
def _directions(n: int) -> np.ndarray:
    """The unit directions of the bound's points (module notes), one a row."""
    eye = np.eye(n)
    rows = [s * eye[i] for i in range(n) for s in (1.0, -1.0)]
    for i, j in itertools.combinations(range(n), 2):
        for si, sj in itertools.product((1.0, -1.0), repeat=2):
            rows.append((si * eye[i] + sj * eye[j]) / math.sqrt(2.0))
    return np.array(rows)


def _sqrt_psd(cov) -> np.ndarray:
    """A square root S (S S' = cov) of a symmetric positive semi-definite matrix."""
    cov = 0.5 * (np.asarray(cov, float) + np.asarray(cov, float).T)
    w, v = np.linalg.eigh(cov)
    return v * np.sqrt(np.maximum(w, 0.0))[None, :]


def default_grid(name: str, lower: float, upper: float, points: int | None = None) -> np.ndarray:
    """Grid of an axis between ``lower`` and ``upper`` (public units): log-spaced for K.

    Examples
    --------
    >>> default_grid("friction_angle", 15.0, 50.0, 8).tolist()
    [15.0, 20.0, 25.0, 30.0, 35.0, 40.0, 45.0, 50.0]
    """
    k = int(points or DEFAULT_POINTS[name])
    if k < 4:
        raise InputError(f"an interpolated limit needs at least 4 grid points per axis "
                         f"(cubic B-spline), got {k} for {name}")
    to_coordinate(name, lower), to_coordinate(name, upper)  # validates (log: > 0)
    if name in LOG_PARAMETERS:
        return np.geomspace(float(lower), float(upper), k)
    return np.linspace(float(lower), float(upper), k)


def build_interpolated_limit(wheel: Wheel, soil: Soil, grids: dict, *,
                             slip=(0.0, 1.0)) -> InterpolatedLimit:
    """Solve the limit surface of ``wheel`` over ``grids`` and interpolate it (module notes).

    Parameters
    ----------
    wheel : Wheel
    soil : Soil
        Nominal soil (the parameters that are not axes).
    grids : dict of str -> array
        Grid per axis, public units, ascending, at least 4 points; friction_angle and
        shear_deformation_modulus required, cohesion and n optional.
    slip : (float, float)
        Slip interval of the limit (over-interval definition).

    Returns
    -------
    InterpolatedLimit

    Raises
    ------
    SolverError
        If a grid point's limit could not be established ("solver-failed",
        "not-certified").

    Examples
    --------
    A coarse grid on lunar soil: the limit at phi = 35 deg, K = 17.8 mm (0.5651 by
    tracopt.tractive_limit) from a 5 x 5 grid around it:

    >>> import tracopt
    >>> lim = build_interpolated_limit(tracopt.Wheel(0.1, 0.1), tracopt.soils.get("lunar"),
    ...     {"friction_angle": [31, 33, 35, 37, 39],
    ...      "shear_deformation_modulus": [0.012, 0.015, 0.018, 0.021, 0.024]})
    >>> round(lim(tracopt.soils.get("lunar")), 2), lim.status.shape
    (0.57, (5, 5))
    """
    if not isinstance(wheel, Wheel) or not isinstance(soil, Soil):
        raise InputError("an interpolated limit needs a tracopt.Wheel and a tracopt.Soil")
    unknown = [k for k in grids if k not in AXES]
    if unknown:
        raise InputError(f"interpolated-limit axes must be from {', '.join(AXES)}, "
                         f"got {unknown[0]!r}")
    if not {"friction_angle", "shear_deformation_modulus"} <= set(grids):
        raise InputError("an interpolated limit needs friction_angle and "
                         "shear_deformation_modulus axes")
    axes = tuple(a for a in AXES if a in grids)
    arrays = []
    for a in axes:
        g = np.asarray(grids[a], float)
        if g.ndim != 1 or g.size < 4 or not np.all(np.diff(g) > 0):
            raise InputError(f"the grid of {a} must be ascending with at least 4 points, "
                             f"got {g.tolist()}")
        arrays.append(g)
    surf = limit_surface(soil, [wheel.radius], arrays[0], arrays[1], wheel.width, slip,
                         cohesion=grids.get("cohesion"), n=grids.get("n"), progress=False)
    hr, status = surf.sinkage_ratio[0], surf.status[0]
    bad = ~np.isin(status, ("optimal", "no-limit", "no-traction"))
    if bad.any():
        idx = tuple(int(i[0]) for i in np.nonzero(bad))
        point = {a: float(g[i]) for a, g, i in zip(axes, arrays, idx)}
        raise SolverError(f"the tractive limit at {point} could not be established "
                          f"({status[idx]}): no interpolated limit", str(status[idx]))
    values = np.where(status == "no-limit", MAX_RATIO,
                      np.where(status == "no-traction", 0.0, hr))
    coords = [[to_coordinate(a, x) for x in g] for a, g in zip(axes, arrays)]
    fn = ca.interpolant("tracopt_limit", "bspline", coords, values.ravel(order="F"))
    return InterpolatedLimit(wheel, soil, axes, tuple(arrays), values, status, fn,
                             tuple(surf.slip_interval))


@cache
def interpolated_limit(wheel: Wheel, soil: Soil, grids: tuple | None = None) -> InterpolatedLimit:
    """:func:`build_interpolated_limit`, cached; ``grids`` a tuple of (axis, tuple of values).

    Without ``grids``: phi and K over the estimators' default bounds
    (:data:`tracopt.mpc.augmented.DEFAULT_BOUNDS`) with :data:`DEFAULT_POINTS`.

    Examples
    --------
    Not run here (solves the 36 x 31 surface, about a second):

    >>> import tracopt
    >>> lim = interpolated_limit(tracopt.Wheel(0.1, 0.1), tracopt.soils.get("lunar"))
    ... # doctest: +SKIP
    >>> lim.axes, [g.size for g in lim.grids]  # doctest: +SKIP
    (('friction_angle', 'shear_deformation_modulus'), [36, 31])
    """
    from .augmented import DEFAULT_BOUNDS

    if grids is None:
        grids = tuple((a, tuple(default_grid(a, *DEFAULT_BOUNDS[a])))
                      for a in ("friction_angle", "shear_deformation_modulus"))
    return build_interpolated_limit(wheel, soil, {a: np.array(g) for a, g in grids})
