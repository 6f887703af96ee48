"""Kinematics of a rigid wheel: slip from axle speed and wheel angular speed.

* :func:`slip_from_velocities`: Eq. (3) of [1] on numbers (rig data), driving
  s = 1 - v/(r omega) and braking s = r omega/v - 1;
* :func:`regularised_slip`: the same slip made smooth for optimal control (CasADi SX or
  numbers): defined and differentiable at rest, within O(eps^2) of Eq. (3) elsewhere
  (the MPC's prediction model, docs/mpc.md).

References
----------
.. [1] K. Nagaoka, N. Mizukami, T. Kubota, "Prediction of Tractive Limitations of a
   Rigid Wheel on Loose Soil", 2012, Eq. (3).
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from ..common.errors import InputError


def slip_from_velocities(velocity, angular_velocity, radius):
    """Slip from the axle velocity and the wheel angular velocity, Eq. (3) in [1].

    Parameters
    ----------
    velocity : array_like [m/s]
        Forward velocity v of the axle, >= 0.
    angular_velocity : array_like [rad/s]
        Angular velocity omega of the wheel, >= 0 (not both zero).
    radius : float or array_like [m]
        Wheel radius r > 0 (an array: one per element, broadcast).

    Returns
    -------
    ndarray [-]
        Driving (v <= r omega): s = 1 - v / (r omega), in [0, 1].
        Braking (v > r omega): s = r omega / v - 1, in [-1, 0).

    Raises
    ------
    ValueError
        Negative velocities, both zero, or a radius <= 0.

    Examples
    --------
    >>> slip_from_velocities([0.05, 0.1, 0.1], [1.0, 1.0, 0.5], radius=0.1)
    array([ 0.5,  0. , -0.5])
    """
    v = np.asarray(velocity, dtype=float)
    w = np.asarray(angular_velocity, dtype=float)
    try:
        r = np.asarray(radius, dtype=float)
    except (TypeError, ValueError):
        raise InputError(f"radius must be > 0 m, got {radius!r}") from None
    if r.size == 0 or not (r > 0).all() or not np.isfinite(r).all():
        raise InputError(f"radius must be > 0 m, got {radius!r}")
    if (v < 0).any() or (w < 0).any():
        raise InputError("velocity and angular_velocity must be >= 0 (Eq. 3 is stated for "
                         f"forward motion), got min {v.min():g} m/s, {w.min():g} rad/s")
    rw = (float(r) if r.ndim == 0 else r) * w
    if ((v == 0) & (rw == 0)).any():
        raise InputError("velocity and angular_velocity are both 0 in some element: "
                         "slip undefined")
    v, rw = np.broadcast_arrays(v, rw)
    with np.errstate(divide="ignore", invalid="ignore"):
        driving = 1.0 - v / rw
        braking = rw / v - 1.0
    return np.where(v <= rw, driving, braking)


def smooth_max(a, b, eps):
    """(a + b + sqrt((a - b)^2 + eps^2)) / 2: >= max(a, b), > 0 for a, b >= 0.

    Examples
    --------
    >>> round(float(smooth_max(1.0, 0.0, 1e-3)), 6)
    1.0
    """
    return 0.5 * (a + b + ca.sqrt((a - b) ** 2 + eps**2))


def smooth_abs(a, eps):
    """sqrt(a^2 + eps^2): a smooth |a| >= |a|, within eps^2 / (2 |a|) of it.

    Examples
    --------
    >>> round(float(smooth_abs(-2.0, 1e-3)), 6)
    2.0
    """
    return ca.sqrt(a * a + eps * eps)


def regularised_slip(speed, angular_speed, radius, eps):
    """Regularised slip (Eq. 3 in [1]), clipped to [-1, 1]; SX or numbers.

    s = (r omega - v) / M(r omega, v) with the smooth maximum :func:`smooth_max`:
    equal to 1 - v/(r omega) for driving and r omega/v - 1 for braking, up to
    O(eps^2 / max(r omega, v)^2), and 0 at v = omega = 0.

    Examples
    --------
    >>> round(float(regularised_slip(0.05, 1.0, 0.1, 1e-4)), 6)  # Eq. (3): 0.5
    0.5
    >>> float(regularised_slip(0.0, 0.0, 0.1, 1e-4))  # defined at rest
    0.0
    """
    rw = radius * angular_speed
    s = (rw - speed) / smooth_max(smooth_abs(rw, eps), smooth_abs(speed, eps), eps)
    return ca.fmin(ca.fmax(s, -1.0), 1.0)
