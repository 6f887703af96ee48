"""Drawbar pull, vertical force and torque of a rigid wheel: the numeric public API."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..common import validation as v
from ..common.errors import InputError
from ..common.work import check_work
from ..model.contact import DEFAULT_QUADRATURE, Layout, Mode
from ..model.soil import Soil
from ..model.wheel import Wheel
from ..parallel.pool import resolve_workers, thread_map
from . import engine
from .engine import evaluate

#: The smallest sinkage ratio h/r evaluated: below it the model loses its accuracy
#: (measured against tests/reference.py: ~3e-8 relative at h/r = 1e-6 for r = 0.01 m,
#: 1e-5 at 1e-9, NaN below 3e-17), so smaller sinkages are refused.
MIN_SINKAGE_RATIO = 1e-6
#: Batches of at least this many states are split over threads by default
#: (``workers=None``): ~90 % of a large batch is spent in the compiled kernel, which
#: releases the GIL, and threads copy no arrays (docs/scaling.md).
PARALLEL_STATES = 1 << 18


@dataclass(frozen=True)
class ForceResult:
    """Steady-state contact forces of a wheel, elementwise over the broadcast states.

    Attributes
    ----------
    sinkage : ndarray [m]
    slip : ndarray [-]
    drawbar_pull : ndarray [N]
        DP, Eq. (1) in [1]; positive when the wheel pulls.
    vertical_force : ndarray [N]
        Fz, the load the wheel carries, Eq. (2) in [1] (sign corrected).
    torque : ndarray [N m]
        Driving torque T = r^2 b int tau dtheta.
    entry_angle : ndarray [rad]
        theta_f, Eq. (4).
    max_stress_angle : ndarray [rad]
        theta_m, Eq. (6).

    References
    ----------
    .. [1] K. Nagaoka, N. Mizukami, T. Kubota, "Prediction of Tractive Limitations of a
       Rigid Wheel on Loose Soil", 2012.
    """

    sinkage: np.ndarray
    slip: np.ndarray
    drawbar_pull: np.ndarray
    vertical_force: np.ndarray
    torque: np.ndarray
    entry_angle: np.ndarray
    max_stress_angle: np.ndarray

    @property
    def sinkage_ratio(self) -> np.ndarray:
        """h / r [-]."""
        return np.asarray(1.0 - np.cos(self.entry_angle))


def check_slip(slip) -> np.ndarray:
    """Slip as an array, every non-NaN element in [-1, 1] (Eq. 3), else ValueError."""
    s = v.real_array("slip", slip)
    v.array_in("slip", s, -1.0, 1.0, lo_open=False, hi_open=False, allowed="in [-1, 1]")
    return s


def check_sinkage(sinkage, radius: float) -> np.ndarray:
    """Sinkage as an array, every non-NaN element in [1e-6 r, r) (:data:`MIN_SINKAGE_RATIO`),
    else ValueError."""
    h = v.real_array("sinkage", sinkage)
    v.array_in("sinkage", h, 0.0, radius, lo_open=True, hi_open=True,
               allowed=f"in (0, radius={radius:g}) m")
    small = h < MIN_SINKAGE_RATIO * radius  # NaN compares False
    if small.any():
        raise InputError(f"sinkage must be at least {MIN_SINKAGE_RATIO:g} r = "
                         f"{MIN_SINKAGE_RATIO * radius:g} m (h/r >= {MIN_SINKAGE_RATIO:g}: "
                         f"below, the model is not accurate), got {v.number_text(h[small].flat[0])}")
    return h


def prepare_kernels(kinds, braking: bool) -> None:
    """Create, in this thread, every compiled kernel that ``kinds`` ((kind, quadrature)
    pairs of :func:`tracopt.numeric.engine.evaluate`) need at driving slips, and at
    braking slips if ``braking``: threads then only call kernels, never build them
    (building CasADi expressions from two threads at once is not safe)."""
    modes = [Mode.DRIVING]
    if braking:
        modes += [Mode.for_layout(lay) for lay in Layout]
        kinds = [("layout", None)] + list(kinds)
    for kind, quadrature in kinds:
        for mode in ([Mode.BRAKING] if kind == "layout" else modes):
            if engine._kernel(kind, mode, quadrature) is None:  # no SIMD: CasADi maps
                for k in range(engine.CHUNK.bit_length()):
                    engine._mapped(kind, mode, quadrature, 1 << k)


def split_states(total: int, workers: int) -> list:
    """Slices of ``total`` states for ``workers`` threads: whole SIMD chunks, about four
    a thread (the kernels compute every state independently of the others)."""
    step = -(-total // (4 * workers))
    step = -(-step // engine.SIMD_CHUNK) * engine.SIMD_CHUNK
    return [slice(a, min(a + step, total)) for a in range(0, total, step)]


def wheel_forces(wheel: Wheel, soil: Soil, sinkage, slip, *,
                 max_points: int | None = None, workers: int | None = None) -> ForceResult:
    """Steady-state drawbar pull, vertical force and torque at given sinkage and slip.

    Parameters
    ----------
    wheel : Wheel
    soil : Soil
    sinkage : float or array_like [m]
        Sinkage h, 1e-6 r <= h < r (:data:`MIN_SINKAGE_RATIO`).
    slip : float or array_like [-]
        Slip s in [-1, 1]: driving s >= 0, braking s < 0 (Eq. 3).
        ``sinkage`` and ``slip`` are broadcast together.
    max_points : int, optional
        Work limit: the most states evaluated in one call (default 10^7, see
        :mod:`tracopt.common.work`); a larger request raises ``WorkLimitError``.
    workers : int, optional
        Threads for large batches (1: this thread only); default all local cores
        (``$TRACOPT_WORKERS`` if set) from :data:`PARALLEL_STATES` states on. The
        numbers are bitwise the same.

    Returns
    -------
    ForceResult
        Arrays of the broadcast shape (0-d for scalar inputs).

    Notes
    -----
    NaN in ``sinkage`` or ``slip`` is not an error: it propagates to NaN in every
    output of that element, and the other elements are unaffected (as do the masked
    elements of a masked array). Values outside the allowed ranges, None and booleans
    raise ``ValueError``; nothing is clipped.

    The integrals of Eqs. (1)-(2) are evaluated by the collocated quadrature of
    :mod:`tracopt.model.contact`, accurate to about 1e-9 relative (see docs/model.md).

    Examples
    --------
    A wheel (r = b = 0.1 m) on dry sand at sinkage 0.02 m, free-rolling, driving and
    braking:

    >>> import tracopt
    >>> res = tracopt.wheel_forces(tracopt.Wheel(0.1, 0.1), tracopt.soils.get("dry-sand"),
    ...                            0.02, [0.0, 0.3, -0.3])
    >>> res.drawbar_pull.round(3), res.vertical_force.round(2)
    (array([-12.722,  -3.802, -29.974]), array([57.72, 56.17, 57.18]))
    >>> res.torque.round(4)
    array([ 0.5034,  1.3667, -1.2311])
    """
    if not isinstance(wheel, Wheel):
        raise InputError(f"wheel must be a tracopt.Wheel, got {type(wheel).__name__}")
    if not isinstance(soil, Soil):
        raise InputError(f"soil must be a tracopt.Soil, got {type(soil).__name__}")
    h = check_sinkage(sinkage, wheel.radius)
    s = check_slip(slip)
    try:
        shape = np.broadcast_shapes(h.shape, s.shape)
    except ValueError:
        raise InputError(f"sinkage and slip must broadcast together, got shapes {h.shape} "
                         f"and {s.shape}") from None
    check_work("forces", math.prod(shape), max_points,
               what=f"wheel_forces over a grid of shape {shape}")
    h, s = np.broadcast_arrays(h, s)
    args = (wheel.radius, wheel.width, soil.parameter_vector())
    threads = resolve_workers(workers, h.size, PARALLEL_STATES)
    if threads > 1 and h.size >= 2 * engine.SIMD_CHUNK:
        hf, sf = h.ravel(), s.ravel()
        prepare_kernels([("forces", DEFAULT_QUADRATURE)], bool((sf < 0).any()))
        parts = thread_map(lambda sl: evaluate("forces", hf[sl], sf[sl], *args),
                           split_states(h.size, threads), threads)
        dp, fz, t, tf, tm = (np.concatenate([p[k] for p in parts]).reshape(h.shape)
                             for k in range(5))
    else:
        dp, fz, t, tf, tm = evaluate("forces", h, s, *args)
    tf = np.where(np.isnan(s), np.nan, tf)  # theta_f needs only h: NaN in every output
    return ForceResult(h.copy(), s.copy(), dp, fz, t, tf, tm)


@dataclass(frozen=True)
class StressDistribution:
    """Stresses along the rim, Eqs. (5)-(8) of [1].

    Attributes
    ----------
    theta : ndarray [rad]
        Rim angles, 0 <= theta <= theta_f.
    normal_stress : ndarray [Pa]
        sigma(theta).
    shear_stress : ndarray [Pa]
        tau(theta), signed (negative where the soil is sheared backwards).
    shear_displacement : ndarray [m]
        j(theta).
    shear_strength : ndarray [Pa]
        tau_max = c + sigma tan(phi); tau / tau_max is the shear function of Fig. 5.
    entry_angle, max_stress_angle : float [rad]
    """

    theta: np.ndarray
    normal_stress: np.ndarray
    shear_stress: np.ndarray
    shear_displacement: np.ndarray
    shear_strength: np.ndarray
    entry_angle: float
    max_stress_angle: float


def stress_distribution(wheel: Wheel, soil: Soil, sinkage: float, slip: float,
                        theta=None, points: int = 201) -> StressDistribution:
    """Normal and shear stress along the contact at one state.

    Parameters
    ----------
    wheel, soil
    sinkage : float [m]
    slip : float [-]
    theta : array_like [rad], optional
        Rim angles in [0, theta_f]; default ``points`` angles from 0 to theta_f.
    points : int
        Number of default angles.

    Returns
    -------
    StressDistribution

    Examples
    --------
    >>> import tracopt
    >>> st = tracopt.stress_distribution(tracopt.Wheel(0.1, 0.1), tracopt.soils.get("dry-sand"),
    ...                                  0.02, 0.3, points=5)
    >>> st.theta.round(4), round(st.max_stress_angle, 4)
    (array([0.    , 0.1609, 0.3218, 0.4826, 0.6435]), 0.2864)
    >>> (st.normal_stress / 1e3).round(3)  # kPa, zero at both ends of the contact
    array([ 0.   , 10.045, 14.958,  8.168,  0.   ])
    """
    from ..model.contact import stress_function

    h = float(check_sinkage(sinkage, wheel.radius))
    s = float(check_slip(slip))
    theta_f = float(np.arccos(1.0 - h / wheel.radius))
    if theta is None:
        theta = np.linspace(0.0, theta_f, int(points))
    th = v.real_array("theta", theta)
    v.array_in("theta", th, 0.0, theta_f * (1 + 1e-12), lo_open=False, hi_open=False,
               allowed=f"in [0, theta_f={theta_f:g}] rad")
    f = stress_function().map(th.size)
    out = f(th[None, :], h, s, wheel.radius, wheel.width, soil.parameter_vector())
    sig, tau, j, tmax = (np.asarray(o).ravel() for o in out)
    c1, c2 = soil.c1, soil.c2
    return StressDistribution(th, sig, tau, j, tmax, theta_f, (c1 + c2 * s) * theta_f)
