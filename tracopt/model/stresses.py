"""Contact geometry and stresses of a rigid wheel on loose soil, Eqs. (4)-(8) of [1].

Every function here is a plain expression in CasADi operations, so that it accepts
CasADi ``SX``/``MX`` symbols as well as floats; the same definitions build the symbolic
model (for NLPs, MPC and code generation) and, compiled, the numeric one.

Angles are measured on the rim from the vertical through the axle, positive towards
the front; the exit angle is theta_r = 0.

References
----------
.. [1] K. Nagaoka, N. Mizukami, T. Kubota, "Prediction of Tractive Limitations of a
   Rigid Wheel on Loose Soil", 2012.
.. [2] J. Y. Wong, A. R. Reece, "Prediction of rigid wheel performance based on the
   analysis of soil-wheel stresses, Part I", J. Terramechanics 4(1), 1967.
.. [3] Z. Janosi, B. Hanamoto, "The analytical determination of drawbar pull as a
   function of slip for tracked vehicles in deformable soils", 1961.
.. [4] M. G. Bekker, *Theory of Land Locomotion*, 1956.
.. [5] L. Ding, H. Gao, Z. Deng, K. Nagatani, K. Yoshida, "Experimental study and
   analysis on driving wheels' performance for planetary exploration rovers moving in
   deformable soil", Journal of Terramechanics 48(1), 27-45, 2011.
"""

from __future__ import annotations

import casadi as ca

#: Floor on 1 + s in the braking shear displacement: at s = -1 (a locked wheel) the
#: displacement is infinite and tau = -tau_max; the floor keeps every expression and
#: its derivatives finite while changing the result by far less than 1e-12 (relative).
BRAKING_FLOOR = 1e-12
#: Exponent below which the Janosi–Hanamoto shear function is saturated: exp(-64) =
#: 1.6e-28 is far below the rounding of 1 - exp(x), and clamping keeps exp() off the
#: underflow path, which vector math libraries (glibc's libmvec) take in slow scalar
#: code for the whole vector.
SATURATED = -64.0


def entry_angle(sinkage, radius):
    """Entry angle theta_f [rad] = arccos(1 - h / r), Eq. (4) in [1].

    Parameters
    ----------
    sinkage : float or SX [m]
        Sinkage h, 0 < h < r.
    radius : float or SX [m]
        Wheel radius r.
    """
    return ca.acos(1 - sinkage / radius)


def max_stress_angle(theta_f, slip, c1, c2):
    """Angle of maximum normal stress theta_m = (c1 + c2 s) theta_f [rad], Eq. (6) in [1]."""
    return (c1 + c2 * slip) * theta_f


def sinkage_exponent_driving(n, n_slip_driving, slip):
    """Sinkage exponent n(s) = n + n_slip_driving s for driving, s >= 0 (after [5]).

    With n_slip_driving = 0 this is n itself, exactly (n + 0 s = n in floating point),
    so the constant exponent of [1] is reproduced to the last bit.
    """
    return n + n_slip_driving * slip


def sinkage_exponent_braking(n, n_slip_braking, slip):
    """Sinkage exponent n(s) = n + n_slip_braking |s| for braking, s < 0 (after [5])."""
    return n - n_slip_braking * slip


def stress_modulus(radius, width, n, k_c, k_phi):
    """Bekker modulus k = (k_c / b + k_phi) r^n [Pa], Eq. (5) in [1] with [4].

    ``n`` is the exponent at the state's slip (:func:`sinkage_exponent_driving`,
    :func:`sinkage_exponent_braking`): a slip-dependent n(s) enters r^n too [5].
    """
    return (k_c / width + k_phi) * radius**n


def mapped_depth(theta, theta_f, theta_m, front, depth_front):
    """Angular depth d = theta_f - theta* of the Wong–Reece mapped angle theta* [rad].

    The front region uses theta* = theta; the rear region (theta < theta_m) the
    mapping theta* = theta_f - (theta / theta_m)(theta_f - theta_m) of [2] with
    theta_r = 0, so that sigma is continuous at theta_m and vanishes at theta = 0.

    Parameters
    ----------
    theta : SX [rad]
    theta_f, theta_m : SX [rad]
    front : SX or bool
        True where theta >= theta_m.
    depth_front : SX [rad]
        theta_f - theta, passed in because it is known without cancellation near theta_f.
    """
    # theta ((theta_f - theta_m) / theta_m): the factor is common to all nodes of a state
    # (merged by casadi.cse), so each node costs a product instead of a division
    depth_rear = theta * ((theta_f - theta_m) / theta_m)
    if isinstance(front, bool):
        return depth_front if front else depth_rear
    return ca.if_else(front, depth_front, depth_rear)


class DepthTrig:
    """Trigonometry of the angle theta = theta_f - d from one sine/cosine pair of d/2.

    With sin(theta_f), cos(theta_f) shared by all nodes of a state, every quantity of
    the integrand follows from s = sin(d/2), c = cos(d/2) by exact identities, free of
    cancellation near theta_f:

    * cos(theta_f - d) - cos(theta_f) = 2 s (sin theta_f c - cos theta_f s)
    * sin(theta_f) - sin(theta_f - d) = 2 s (cos theta_f c + sin theta_f s)
    * cos(theta_f - d), sin(theta_f - d) by the addition theorems.
    """

    __slots__ = ("c", "cos_f", "s", "sin_f")

    def __init__(self, depth, sin_f, cos_f):
        half = 0.5 * depth
        self.s, self.c = ca.sin(half), ca.cos(half)
        self.sin_f, self.cos_f = sin_f, cos_f

    def cos_difference(self):
        """cos(theta_f - d) - cos(theta_f) >= 0."""
        return 2 * self.s * (self.sin_f * self.c - self.cos_f * self.s)

    def sin_difference(self):
        """sin(theta_f) - sin(theta_f - d)."""
        return 2 * self.s * (self.cos_f * self.c + self.sin_f * self.s)

    def cos_sin(self):
        """(cos theta, sin theta) of theta = theta_f - d."""
        cos_d = 1 - 2 * self.s * self.s
        sin_d = 2 * self.s * self.c
        return (self.cos_f * cos_d + self.sin_f * sin_d, self.sin_f * cos_d - self.cos_f * sin_d)


def normal_stress(k, n, cos_difference):
    """Normal stress sigma = k (cos theta* - cos theta_f)^n [Pa], Eq. (5) in [1].

    ``cos_difference`` is cos theta* - cos theta_f, from :meth:`DepthTrig.cos_difference`
    of the mapped depth (see :func:`mapped_depth`).
    """
    # exp(n log x) rather than pow: the same function (to a few ulp, far below the
    # quadrature error), about 1.5x faster compiled; glibc's pow was the single most
    # expensive call per quadrature node
    return k * ca.exp(n * ca.log(cos_difference))


def shear_displacement_driving(radius, depth_front, slip, sin_difference):
    """Shear displacement j [m] for driving, 0 <= s <= 1, Eq. (8) in [1] (sign corrected).

    j = r [(theta_f - theta) - (1 - s)(sin theta_f - sin theta)].
    """
    return radius * (depth_front - (1 - slip) * sin_difference)


def braking_residual(depth_front, slip, sin_difference):
    """g(theta) = (1 + s)(theta_f - theta) - (sin theta_f - sin theta) for braking.

    The braking shear displacement (model.md, Eq. 5) is j = r g / (1 + s); g is concave
    in theta, vanishes at theta_f and may have one more zero inside the contact, where
    the shear stress changes sign.
    """
    return (1 + slip) * depth_front - sin_difference


def shear_function_driving(j, modulus):
    """Janosi–Hanamoto shear function 1 - exp(-j/K) for j >= 0, Eq. (7) in [1], [3].

    Written as 1 - exp(-j/K), not -expm1(-j/K): where the two differ (j/K < 1e-8,
    next to theta_f) the shear stress itself is < 1e-8 tau_max, and the absolute
    rounding error of ~1e-16 tau_max is far below the quadrature error; exp costs half
    as much as expm1 and this is evaluated at every node.
    """
    return 1 - ca.exp(ca.fmax(j * (-1 / modulus), SATURATED))


def shear_function_braking(radius, g, slip, modulus):
    """Signed shear function sign(j)(1 - exp(-|j|/K)) with j = r g / (1 + s), s < 0."""
    u = ca.fmax(1 + slip, BRAKING_FLOOR)
    return ca.sign(g) * (1 - ca.exp(ca.fmax(ca.fabs(g) * (-radius / (modulus * u)), SATURATED)))


def shear_strength(cohesion, sigma, friction_angle):
    """Mohr–Coulomb shear strength tau_max = c + sigma tan(phi) [Pa], Eq. (7) in [1]."""
    return cohesion + sigma * ca.tan(friction_angle)
