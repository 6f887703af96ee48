"""Independent high-precision reference for the rigid-wheel / loose-soil model.

This module re-implements, from ``model.md`` alone, the wheel--soil interaction
model of Nagaoka, Mizukami & Kubota (2012), "Prediction of Tractive Limitations
of a Rigid Wheel on Loose Soil", which combines

* the Bekker (1956, 1969) pressure--sinkage law for the normal stress under the
  rim, with the two-region stress distribution of Wong & Reece (1967)
  (maximum at ``theta_m = (c1 + c2 s) theta_f``, exit angle ``theta_r = 0``);
* the Janosi & Hanamoto (1961) shear stress--shear displacement relation, with
  the shear displacement along the rim of Wong, *Theory of Ground Vehicles*
  (2001/2008) and Iagnemma & Dubowsky (2005), for driving and braking slips.

It deliberately shares **no code** with :mod:`tracopt`: the accuracy tests use
it as the ground truth against which the package's fast quadrature is judged.
It is slow and meant for testing only.

Two back ends are provided:

``method="scipy"``
    adaptive Gauss--Kronrod quadrature (:func:`scipy.integrate.quad`,
    ``epsabs=0``, ``epsrel=1e-13``) on sub-intervals chosen so that every piece
    has a smooth integrand of constant sign: the kink of the normal stress at
    ``theta_m``, the interior zero ``theta_j`` of the shear displacement under
    braking, and the boundary layers of ``1 - exp(-|j|/K)`` (points where
    ``|j| = q K`` for a few ``q``) are all break points; pieces that end just
    short of the algebraic end-point singularities of ``sigma`` at ``0`` and
    ``theta_f`` are graded geometrically towards them.  Each of the five
    integrals (``sigma cos``, ``sigma sin``, ``tau``, ``tau cos``, ``tau sin``)
    is summed separately; ``quad`` round-off warnings are tolerated only while
    the warned pieces' error estimates stay below 1e-13 of the integral.
    Observed agreement with the mpmath back end: ~1e-15 relative.
``method="mpmath"``
    tanh--sinh quadrature (:func:`mpmath.quad`) at 30 significant digits on the
    same break points (with ``theta_j`` refined at high precision).  Slow;
    used to cross-check the scipy back end on a handful of points.

Conventions (``model.md``, equations 1--8)
------------------------------------------
* ``theta_f = arccos(1 - h/r)``, evaluated as ``2 asin(sqrt(h / (2 r)))``.
* slip-dependent sinkage exponent (Ding et al., 2011): ``n(s) = n + n_slip_driving s``
  for ``s >= 0`` and ``n + n_slip_braking |s|`` for ``s < 0``; it replaces ``n``
  everywhere below (both zero: the constant ``n`` of the paper, computed exactly as
  before).
* ``k = (k_c / b + k_phi) r**n``.
* front (``theta_m <= theta <= theta_f``):
  ``sigma = k (cos(theta) - cos(theta_f))**n``;
  rear (``0 <= theta < theta_m``):
  ``sigma = k (cos(theta_f - theta/theta_m (theta_f - theta_m)) - cos(theta_f))**n``.
  Differences of cosines are evaluated as products of sines,
  ``cos(a) - cos(b) = 2 sin((a+b)/2) sin((b-a)/2)``, free of cancellation.
* shear displacement, ``d = theta_f - theta``,
  ``D = d - (sin(theta_f) - sin(theta)) >= 0`` (evaluated without
  cancellation):

  - driving, ``0 <= s <= 1``:  ``j = r [(theta_f - theta) - (1 - s)(sin theta_f - sin theta)]
    = r [s d + (1 - s) D] >= 0``;
  - braking, ``-1 <= s < 0``: ``j = r [(theta_f - theta) - (sin theta_f - sin theta)/(1 + s)]
    = r (s d + D) / (1 + s)``, which changes sign inside the contact when
    ``1 - sin(theta_f)/theta_f < |s| < 1 - cos(theta_f)``; at ``s = -1``,
    ``j = -inf`` on ``[0, theta_f)``.

* ``tau = (c + sigma tan(phi)) (1 - exp(-|j|/K)) sign(j)``.
* ``DP = r b int(tau cos - sigma sin)``, ``Fz = r b int(tau sin + sigma cos)``,
  ``T = r**2 b int(tau)``, over ``[0, theta_f]``; ``abs_torque_scale =
  r**2 b int(|tau|)`` (a scale for torque errors, since ``T`` can cross zero
  under braking).
"""

from __future__ import annotations

import itertools
import math
import sys
import warnings
from dataclasses import dataclass

import mpmath
from scipy import integrate, optimize

__all__ = [
    "MPMATH_DPS",
    "SCIPY_EPSREL",
    "ReferenceForces",
    "braking_shear_root",
    "reference_forces",
    "shear_displacement",
]

#: Relative tolerance requested from :func:`scipy.integrate.quad` on every piece.
SCIPY_EPSREL = 1e-13
#: Significant digits of the mpmath back end.
MPMATH_DPS = 30
#: Boundary-layer levels: break points are put where ``|j| = q K``.  Beyond
#: ``q = 40`` the factor ``1 - exp(-|j|/K)`` equals 1 to double precision.
_LAYER_LEVELS = (0.25, 1.0, 4.0, 16.0, 40.0)
#: Smallest relative tolerance brentq accepts (4 machine epsilons).
_BRENT_RTOL = 4.0 * sys.float_info.epsilon


@dataclass(frozen=True)
class ReferenceForces:
    """Reference forces on the wheel (SI units).

    Attributes
    ----------
    drawbar_pull : float
        ``DP`` [N].
    vertical_force : float
        ``Fz`` [N].
    torque : float
        ``T`` [N m].
    abs_torque_scale : float
        ``r**2 b int |tau| dtheta`` [N m], a positive scale for torque errors.
    entry_angle : float
        ``theta_f`` [rad].
    max_stress_angle : float
        ``theta_m`` [rad].
    """

    drawbar_pull: float
    vertical_force: float
    torque: float
    abs_torque_scale: float
    entry_angle: float
    max_stress_angle: float


# ---------------------------------------------------------------------------
# double-precision building blocks
# ---------------------------------------------------------------------------


def _x_minus_sin(x: float) -> float:
    """``x - sin(x)`` without cancellation for small ``x``."""
    if abs(x) < 0.5:
        x2 = x * x
        term = x * x2 / 6.0
        total = 0.0
        k = 1
        while True:
            total += term
            if abs(term) <= 1e-18 * abs(total):
                return total
            term *= -x2 / ((2 * k + 2) * (2 * k + 3))
            k += 1
    return x - math.sin(x)


def _arc_minus_chord(theta_f: float, theta: float) -> float:
    """``D = (theta_f - theta) - (sin(theta_f) - sin(theta))``, cancellation-free.

    With ``d = theta_f - theta`` and ``m = (theta_f + theta)/2``,
    ``sin(theta_f) - sin(theta) = 2 cos(m) sin(d/2)``, hence
    ``D = 2 (d/2 - sin(d/2)) + 4 sin(d/2) sin(m/2)**2``; both terms are
    non-negative for ``0 <= theta <= theta_f <= pi``.
    """
    d = theta_f - theta
    half_m = 0.25 * (theta_f + theta)
    return 2.0 * _x_minus_sin(0.5 * d) + 4.0 * math.sin(0.5 * d) * math.sin(half_m) ** 2


def shear_displacement(theta: float, theta_f: float, radius: float, slip: float) -> float:
    """Shear displacement ``j(theta)`` [m] (``model.md`` equation 5).

    Parameters
    ----------
    theta, theta_f : float
        Rim angle and entry angle [rad], ``0 <= theta <= theta_f``.
    radius : float
        Wheel radius [m].
    slip : float
        Slip in ``[-1, 1]``; at ``-1`` the result is ``-inf`` for
        ``theta < theta_f``.

    Returns
    -------
    float
        ``j`` [m]; positive for driving, either sign under braking.
    """
    d = theta_f - theta
    big_d = _arc_minus_chord(theta_f, theta)
    if slip >= 0.0:
        return radius * (slip * d + (1.0 - slip) * big_d)
    if slip == -1.0:
        return -math.inf if d > 0.0 else 0.0
    return radius * (slip * d + big_d) / (1.0 + slip)


def braking_shear_root(theta_f: float, slip: float) -> float | None:
    """Interior zero ``theta_j`` of the shear displacement under braking.

    ``j`` has the sign of ``g(theta) = s (theta_f - theta) + D(theta)``; ``g/d``
    is the mean of ``1 - cos`` over ``[theta, theta_f]``, increasing in
    ``theta``, so ``g`` has at most one zero in ``(0, theta_f)``: it exists iff
    ``1 - sin(theta_f)/theta_f < |s| < 1 - cos(theta_f)``.  Then ``j < 0`` on
    ``[0, theta_j)`` and ``j > 0`` on ``(theta_j, theta_f)``.

    Parameters
    ----------
    theta_f : float
        Entry angle [rad].
    slip : float
        Slip; only ``-1 < slip < 0`` can give a root.

    Returns
    -------
    float or None
        ``theta_j``, or ``None`` when ``j`` keeps one sign.
    """
    if not (-1.0 < slip < 0.0):
        return None

    def g(theta: float) -> float:
        return slip * (theta_f - theta) + _arc_minus_chord(theta_f, theta)

    if not g(0.0) < 0.0:
        return None
    # sign of g just below theta_f is that of (1 - cos theta_f) - |s|
    if not (1.0 - math.cos(theta_f)) + slip > 0.0:
        return None
    # g(theta_f) = 0 exactly; bracket with a point where g > 0.
    hi = theta_f
    for frac in (1e-1, 1e-2, 1e-3, 1e-5, 1e-8, 1e-12):
        t = theta_f * (1.0 - frac)
        if g(t) > 0.0:
            hi = t
            break
    else:  # root indistinguishable from theta_f
        return None
    return optimize.brentq(g, 0.0, hi, xtol=1e-300, rtol=_BRENT_RTOL, maxiter=500)


def _geometry(radius, sinkage, c1, c2, slip):
    if not radius > 0.0:
        raise ValueError("radius must be positive")
    h_over_r = sinkage / radius
    if not 0.0 <= h_over_r < 2.0:
        raise ValueError("need 0 <= sinkage < 2 radius")
    if not -1.0 <= slip <= 1.0:
        raise ValueError("slip must lie in [-1, 1]")
    theta_f = 2.0 * math.asin(math.sqrt(0.5 * h_over_r))
    ratio = c1 + c2 * slip
    if not 0.0 <= ratio <= 1.0:
        raise ValueError("need 0 <= c1 + c2 s <= 1 so that 0 <= theta_m <= theta_f")
    return theta_f, ratio * theta_f


def _layer_points(jfun, pieces, K):
    """Points where ``|j| = q K`` on pieces where ``j`` is monotone."""
    pts = []
    for a, b in pieces:
        ja, jb = jfun(a), jfun(b)
        for q in _LAYER_LEVELS:
            for v in (q * K, -q * K):
                if (ja - v) * (jb - v) < 0.0:
                    pts.append(
                        optimize.brentq(lambda t, v=v: jfun(t) - v, a, b, xtol=1e-300,
                                        rtol=_BRENT_RTOL, maxiter=500)
                    )
    return pts


def _breakpoints(theta_f, theta_m, radius, K, slip):
    """Sorted break points ``0 = p0 < ... < pN = theta_f`` and ``theta_j``."""
    theta_j = braking_shear_root(theta_f, slip)
    pts = {0.0, theta_f}
    if 0.0 < theta_m < theta_f:
        pts.add(theta_m)
    if theta_j is not None:
        pts.add(theta_j)
    if slip > -1.0:
        # j' = r (a cos(theta) - 1) with a = 1 - s (driving) or 1/(1+s) (braking):
        # monotone on [0, theta_f] when a <= 1, else up to arccos(1/a) then down.
        a = (1.0 - slip) if slip >= 0.0 else 1.0 / (1.0 + slip)
        pieces = [(0.0, theta_f)]
        if a > 1.0:
            t_star = math.acos(1.0 / a)
            if t_star < theta_f:
                pieces = [(0.0, t_star), (t_star, theta_f)]
        pts.update(_layer_points(lambda t: shear_displacement(t, theta_f, radius, slip),
                                 pieces, K))
    pts = sorted(p for p in pts if 0.0 <= p <= theta_f)
    # drop near-duplicates (pieces shorter than a few ulps are useless)
    out = [pts[0]]
    for p in pts[1:]:
        if p - out[-1] > 8.0 * math.ulp(theta_f):
            out.append(p)
    if out[-1] != theta_f:
        out[-1] = theta_f
    return _grade_towards_ends(out, theta_f), theta_j


def _grade_towards_ends(pts, theta_f):
    """Refine pieces that end very close to, but not at, ``0`` or ``theta_f``.

    ``sigma`` has algebraic singularities ``theta**n`` and ``(theta_f - theta)**n``
    at the two ends of the contact.  A piece ``[a, b]`` with ``theta_f - b = delta``
    much smaller than ``b - a`` (e.g. ending at a boundary-layer point near
    ``theta_f``, or at ``theta_j`` close to an end) has that branch point just
    outside it, which slows both Gauss--Kronrod and tanh--sinh down badly.
    Points ``theta_f - 4**k delta`` (and ``4**k delta`` near 0) grade the piece so
    that every sub-piece is at least a third of its length away from the branch
    point.
    """
    out = [pts[0]]
    for a, b in itertools.pairwise(pts):
        new = []
        if a > 0.0 and b - a > 4.0 * a:  # near 0 at the left end
            p = 4.0 * a
            while p < b - 0.25 * (b - a) and len(new) < 200:
                new.append(p)
                p *= 4.0
        delta = theta_f - b
        if delta > 0.0 and b - a > 4.0 * delta:  # near theta_f at the right end
            right = []
            p = theta_f - 4.0 * delta
            while p > a + 0.25 * (b - a) and len(right) < 200:
                right.append(p)
                p = theta_f - 4.0 * (theta_f - p)
            new = [q for q in new if q < (right[-1] if right else b)] + right[::-1]
        out.extend(sorted(new))
        out.append(b)
    return out


class _Accumulator:
    """Sum of piecewise :func:`scipy.integrate.quad` results for one integral.

    ``quad`` often warns about round-off when asked for ``epsrel = 1e-13``, in
    particular on very short pieces (thin boundary layers).  Such a warning is
    harmless when the piece's error estimate is negligible against the whole
    integral, so the check is made on the total: the sum of the error
    estimates of warned pieces must stay below ``1e-13 * sum |piece|``,
    otherwise the reference refuses to answer.
    """

    def __init__(self, name):
        self.name = name
        self.total = 0.0
        self.total_abs = 0.0
        self.warned_err = 0.0
        self.messages = []

    def add(self, f, a, b):
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always", integrate.IntegrationWarning)
            val, err = integrate.quad(f, a, b, epsabs=0.0, epsrel=SCIPY_EPSREL, limit=2000)
        self.total += val
        self.total_abs += abs(val)
        if caught:
            self.warned_err += err
            self.messages.append((a, b, val, err, str(caught[0].message)))
        return val

    def value(self):
        if self.warned_err > 1e-13 * self.total_abs:
            a, b, val, err, msg = self.messages[0]
            raise RuntimeError(
                f"reference quadrature of {self.name} inaccurate: total {self.total!r},"
                f" error estimate of warned pieces {self.warned_err!r}; first on"
                f" [{a!r}, {b!r}]: {val!r} +- {err!r} ({msg})"
            )
        return self.total


def _forces_scipy(radius, width, n, k_mod, cohesion, tan_phi, K, sinkage, slip, c1, c2):
    theta_f, theta_m = _geometry(radius, sinkage, c1, c2, slip)
    if theta_f == 0.0:
        return ReferenceForces(0.0, 0.0, 0.0, 0.0, 0.0, 0.0)

    def sigma(t):
        if t >= theta_m:
            base = 2.0 * math.sin(0.5 * (theta_f + t)) * math.sin(0.5 * (theta_f - t))
        else:
            e = t * (theta_f - theta_m) / theta_m  # theta_f - theta_equiv
            base = 2.0 * math.sin(theta_f - 0.5 * e) * math.sin(0.5 * e)
        return k_mod * max(base, 0.0) ** n

    if slip == -1.0:
        def tau(t):
            return -(cohesion + sigma(t) * tan_phi)
    else:
        def tau(t):
            j = shear_displacement(t, theta_f, radius, slip)
            if j == 0.0:
                return 0.0
            fac = -math.expm1(-abs(j) / K)
            return math.copysign((cohesion + sigma(t) * tan_phi) * fac, j)

    pts, _ = _breakpoints(theta_f, theta_m, radius, K, slip)
    # sigma is smooth except at theta_m
    sig_pts = [0.0, theta_m, theta_f] if 0.0 < theta_m < theta_f else [0.0, theta_f]
    s_cos, s_sin = _Accumulator("int sigma cos"), _Accumulator("int sigma sin")
    for a, b in itertools.pairwise(sig_pts):
        s_cos.add(lambda t: sigma(t) * math.cos(t), a, b)
        s_sin.add(lambda t: sigma(t) * math.sin(t), a, b)
    t_one, t_cos, t_sin = (_Accumulator("int tau"), _Accumulator("int tau cos"),
                           _Accumulator("int tau sin"))
    for a, b in itertools.pairwise(pts):
        t_one.add(tau, a, b)  # tau keeps one sign on each piece
        t_cos.add(lambda t: tau(t) * math.cos(t), a, b)
        t_sin.add(lambda t: tau(t) * math.sin(t), a, b)
    t_int, t_abs = t_one.value(), t_one.total_abs
    s_cos, s_sin, t_cos, t_sin = s_cos.value(), s_sin.value(), t_cos.value(), t_sin.value()
    rb = radius * width
    return ReferenceForces(
        drawbar_pull=rb * (t_cos - s_sin),
        vertical_force=rb * (t_sin + s_cos),
        torque=rb * radius * t_int,
        abs_torque_scale=rb * radius * t_abs,
        entry_angle=theta_f,
        max_stress_angle=theta_m,
    )


# ---------------------------------------------------------------------------
# mpmath back end
# ---------------------------------------------------------------------------


def _forces_mpmath(radius, width, n, k_c, k_phi, cohesion, phi_deg, K, sinkage, slip, c1, c2,
                   n_slope=0.0):
    mp = mpmath.mp
    # float geometry only to place the (non-critical) boundary-layer points
    theta_f_d, theta_m_d = _geometry(radius, sinkage, c1, c2, slip)
    if theta_f_d == 0.0:
        return ReferenceForces(0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    pts_d, theta_j_d = _breakpoints(theta_f_d, theta_m_d, radius, K, slip)

    with mp.workdps(MPMATH_DPS + 15):
        mpf = mpmath.mpf
        r, b, K_ = mpf(radius), mpf(width), mpf(K)
        s = mpf(slip)
        # n(s) = n + n_slope |s|, n_slope the driving or braking slope of the slip's sign
        nn = mpf(n) + mpf(n_slope) * abs(s)
        c = mpf(cohesion)
        tan_phi = mpmath.tan(mpf(phi_deg) * mpmath.pi / 180)
        k_mod = (mpf(k_c) / b + mpf(k_phi)) * r ** nn
        theta_f = mpmath.acos(1 - mpf(sinkage) / r)
        theta_m = (mpf(c1) + mpf(c2) * s) * theta_f
        sin_f = mpmath.sin(theta_f)

        def j_of(t):
            chord = sin_f - mpmath.sin(t)
            if slip >= 0:
                return r * ((theta_f - t) - (1 - s) * chord)
            return r * ((theta_f - t) - chord / (1 + s))

        # break points at high precision: exact theta_f, theta_m and theta_j
        pts = [mpf(p) for p in pts_d]
        pts[0], pts[-1] = mpf(0), theta_f
        for i, p in enumerate(pts_d):
            if 0.0 < theta_m_d < theta_f_d and p == theta_m_d:
                pts[i] = theta_m
            if theta_j_d is not None and p == theta_j_d:
                # j / (r (theta_f - theta)) up to a positive factor: monotone, its
                # only zero is theta_j (j itself also vanishes at theta_f)
                def mean_gap(t):
                    return s + 1 - (sin_f - mpmath.sin(t)) / (theta_f - t)

                t0 = mpf(theta_j_d)
                pts[i] = mpmath.findroot(mean_gap, (t0, t0 * (1 + mpf(10) ** -9)),
                                         solver="secant")

        def sigma(t):
            if t >= theta_m:
                base = 2 * mpmath.sin((theta_f + t) / 2) * mpmath.sin((theta_f - t) / 2)
            else:
                e = t * (theta_f - theta_m) / theta_m
                base = 2 * mpmath.sin(theta_f - e / 2) * mpmath.sin(e / 2)
            if base <= 0:
                return mpf(0)
            return k_mod * base ** nn

        cache = {}

        def st(t):
            # (sigma, tau) at t, memoised: the five integrals share their nodes
            hit = cache.get(t)
            if hit is not None:
                return hit
            sg = sigma(t)
            if slip == -1.0:
                ta = -(c + sg * tan_phi)
            else:
                j = j_of(t)
                if j == 0:
                    ta = mpf(0)
                else:
                    fac = -mpmath.expm1(-abs(j) / K_)
                    ta = mpmath.sign(j) * (c + sg * tan_phi) * fac
            cache[t] = (sg, ta)
            return sg, ta

        # five integrals, each a sum over the pieces: [value, sum |piece|, sum err]
        acc = {key: [mpf(0), mpf(0), mpf(0)] for key in ("sc", "ss", "t", "tc", "ts")}
        integrands = {
            "sc": lambda t: st(t)[0] * mpmath.cos(t),
            "ss": lambda t: st(t)[0] * mpmath.sin(t),
            "t": lambda t: st(t)[1],
            "tc": lambda t: st(t)[1] * mpmath.cos(t),
            "ts": lambda t: st(t)[1] * mpmath.sin(t),
        }
        for a, bnd in itertools.pairwise(pts):
            for key, f in integrands.items():
                val, err = mpmath.quad(f, [a, bnd], method="tanh-sinh", error=True,
                                       maxdegree=10)
                acc[key][0] += val
                acc[key][1] += abs(val)
                acc[key][2] += err
        for key, (val, tot, err) in acc.items():
            if err > tot * mpf(10) ** (-MPMATH_DPS + 3):
                raise RuntimeError(f"mpmath reference inaccurate ({key}): {val} +- {err}")
        s_cos, s_sin = acc["sc"][0], acc["ss"][0]
        t_int, t_abs, t_cos, t_sin = acc["t"][0], acc["t"][1], acc["tc"][0], acc["ts"][0]
        rb = r * b
        return ReferenceForces(
            drawbar_pull=float(rb * (t_cos - s_sin)),
            vertical_force=float(rb * (t_sin + s_cos)),
            torque=float(rb * r * t_int),
            abs_torque_scale=float(rb * r * t_abs),
            entry_angle=float(theta_f),
            max_stress_angle=float(theta_m),
        )


# ---------------------------------------------------------------------------
# public entry point
# ---------------------------------------------------------------------------


def reference_forces(radius, width, n, k_c, k_phi, cohesion, friction_angle_deg, K, c1, c2,
                     sinkage, slip, method="scipy", *, n_slip_driving=0.0,
                     n_slip_braking=0.0):
    """Reference drawbar pull, vertical force and torque of a rigid wheel.

    Parameters
    ----------
    radius, width : float
        Wheel radius ``r`` and width ``b`` [m].
    n : float
        Pressure--sinkage exponent.
    k_c, k_phi : float
        Cohesive and frictional moduli [N/m^(n+1)], [N/m^(n+2)], entering
        ``k = (k_c / b + k_phi) r**n`` (``model.md`` labels).
    cohesion : float
        Cohesion ``c`` [Pa].
    friction_angle_deg : float
        Internal friction angle ``phi`` [deg].
    K : float
        Shear deformation modulus [m].
    c1, c2 : float
        Coefficients of ``theta_m = (c1 + c2 s) theta_f``.
    sinkage : float
        Sinkage ``h`` [m], ``0 <= h < 2 r``.
    slip : float
        Slip ``s`` in ``[-1, 1]`` (negative: braking).
    method : {"scipy", "mpmath"}
        Back end, see the module docstring.
    n_slip_driving, n_slip_braking : float
        Slopes of the slip-dependent sinkage exponent (Ding et al., 2011):
        ``n(s) = n + n_slip_driving s`` for ``s >= 0``, ``n + n_slip_braking |s|``
        for ``s < 0``; ``n(s)`` must be positive. Default 0: the constant ``n``.

    Returns
    -------
    ReferenceForces
        Forces, torque, torque scale and the two angles.

    Notes
    -----
    Integrals of ``sigma`` and ``tau`` are evaluated separately on pieces where
    each integrand has one sign, so the relative accuracy of the quadrature
    carries over to every term; cancellation only happens when they are
    combined into ``DP`` (hence errors of ``DP`` are to be scaled by ``|Fz|``)
    and, under braking, in ``T`` (scaled by ``abs_torque_scale``).
    """
    radius, width, n = float(radius), float(width), float(n)
    k_c, k_phi, cohesion = float(k_c), float(k_phi), float(cohesion)
    friction_angle_deg, K = float(friction_angle_deg), float(K)
    c1, c2, sinkage, slip = float(c1), float(c2), float(sinkage), float(slip)
    slope = float(n_slip_driving) if slip >= 0.0 else float(n_slip_braking)
    n_base = n
    if slope != 0.0:  # n(s); with both slopes zero n is used exactly as given
        n = n + slope * abs(slip)
    if not (width > 0 and K > 0 and n > 0):
        raise ValueError("width, K and the sinkage exponent n(s) must be positive")
    if method == "scipy":
        k_mod = (k_c / width + k_phi) * radius**n
        tan_phi = math.tan(math.radians(friction_angle_deg))
        return _forces_scipy(radius, width, n, k_mod, cohesion, tan_phi, K, sinkage, slip,
                             c1, c2)
    if method == "mpmath":
        return _forces_mpmath(radius, width, n_base, k_c, k_phi, cohesion, friction_angle_deg,
                              K, sinkage, slip, c1, c2, slope)
    raise ValueError(f"unknown method {method!r}")


# ---------------------------------------------------------------------------
# many slips at once (numpy), for brute-force searches over slip
# ---------------------------------------------------------------------------

#: Relative tolerance of :func:`reference_forces_slips` (scipy.integrate.quad_vec, on
#: the largest component of the vector of integrals).
SLIPS_EPSREL = 1e-12


def _x_minus_sin_np(x):
    """``x - sin(x)`` elementwise without cancellation (series below 0.5)."""
    import numpy as np

    x = np.asarray(x, float)
    x2 = x * x
    series = x * x2 / 6.0 * (1.0 - x2 / 20.0 * (1.0 - x2 / 42.0 * (1.0 - x2 / 72.0 * (
        1.0 - x2 / 110.0 * (1.0 - x2 / 156.0 * (1.0 - x2 / 210.0))))))
    return np.where(np.abs(x) < 0.5, series, x - np.sin(x))


def reference_forces_slips(radius, width, n, k_c, k_phi, cohesion, friction_angle_deg, K,
                           c1, c2, sinkage, slips, epsrel=SLIPS_EPSREL, *,
                           n_slip_driving=0.0, n_slip_braking=0.0):
    """Reference drawbar pull and vertical force at many (sinkage, slip) states [N].

    The equations of :func:`reference_forces` (``model.md`` 1--8), evaluated for
    vectors of states at once (``sinkage`` [m] and ``slips`` broadcast, 1-d): each
    integral is split at ``theta_m`` of its state by the maps ``theta = theta_m t``
    (rear) and ``theta = theta_m + (theta_f - theta_m) t`` (front), ``t`` in [0, 1],
    and the whole vector of integrals is integrated by :func:`scipy.integrate.quad_vec`
    (adaptive Gauss--Kronrod, ``epsrel`` on the largest component), which resolves the
    end-point behaviour of ``sigma``, the shear boundary layers and, under braking, the
    kink of ``|j|`` by subdivision. Shares no code with tracopt; its agreement with
    :func:`reference_forces` is checked by tests/test_limits_random.py.
    ``n_slip_driving``, ``n_slip_braking``: the slip-dependent exponent, as in
    :func:`reference_forces` (one exponent per state).

    Returns
    -------
    (ndarray, ndarray)
        DP and Fz, one per state.
    """
    import numpy as np

    h, slips = np.broadcast_arrays(np.atleast_1d(np.asarray(sinkage, float)),
                                   np.atleast_1d(np.asarray(slips, float)))
    h, slips = h.ravel(), slips.ravel()
    r, b = float(radius), float(width)
    n_s = float(n) + np.where(slips >= 0.0, float(n_slip_driving) * slips,
                              float(n_slip_braking) * np.abs(slips))
    k_mod = (float(k_c) / b + float(k_phi)) * r**n_s
    tan_phi = math.tan(math.radians(float(friction_angle_deg)))
    theta_f = 2.0 * np.arcsin(np.sqrt(0.5 * h / r))
    theta_m = (float(c1) + float(c2) * slips) * theta_f
    drive = slips >= 0.0
    locked = slips == -1.0
    one_plus = np.where(drive | locked, 1.0, 1.0 + slips)

    def integrand(theta, front):
        if front:
            base = 2.0 * np.sin(0.5 * (theta_f + theta)) * np.sin(0.5 * (theta_f - theta))
        else:
            e = theta * (theta_f - theta_m) / theta_m
            base = 2.0 * np.sin(theta_f - 0.5 * e) * np.sin(0.5 * e)
        sigma = k_mod * np.maximum(base, 0.0) ** n_s
        d = theta_f - theta
        big_d = 2.0 * _x_minus_sin_np(0.5 * d) + 4.0 * np.sin(0.5 * d) * np.sin(
            0.25 * (theta_f + theta)) ** 2
        j = np.where(drive, r * (slips * d + (1.0 - slips) * big_d),
                     r * (slips * d + big_d) / one_plus)
        fac = np.where(locked, 1.0, -np.expm1(-np.abs(j) / float(K)))
        sign = np.where(locked, -1.0, np.sign(j))
        tau = (float(cohesion) + sigma * tan_phi) * fac * sign
        c, s = np.cos(theta), np.sin(theta)
        return np.concatenate([tau * c - sigma * s, tau * s + sigma * c])

    def rear(t):
        return integrand(theta_m * t, False) * np.concatenate([theta_m, theta_m])

    def front(t):
        w = theta_f - theta_m
        return integrand(theta_m + w * t, True) * np.concatenate([w, w])

    total = 0.0
    for f in (rear, front):
        val, _ = integrate.quad_vec(f, 0.0, 1.0, epsabs=0.0, epsrel=epsrel, norm="max",
                                    limit=20000)
        total = total + val
    m = slips.size
    return r * b * total[:m], r * b * total[m:]


# ---------------------------------------------------------------------------
# brute force on the reference: maximum over slip, load balance, limit, critical load
# ---------------------------------------------------------------------------


def brute_max_over_slip(params, sinkage, lo, hi, points=801, top=3, rounds=4, per_cell=17,
                        **n_slip):
    """max over s in [lo, hi] of the reference DP at one sinkage [m], by brute force.

    ``params`` = (radius, width, n, k_c, k_phi, cohesion, friction_angle_deg, K, c1, c2).
    ``points`` equally spaced slips (:func:`reference_forces_slips`), then a bounded
    search in every cell next to the ``top`` best grid values, the cells at the ends of
    the interval included: ``rounds`` rounds of ``per_cell`` slips across each cell,
    each keeping the two sub-cells around the best; the best points are evaluated again
    with :func:`reference_forces`. ``n_slip``: ``n_slip_driving``, ``n_slip_braking``
    (default 0). Returns (maximum, argmax).
    """
    import numpy as np

    if lo == hi:
        return reference_forces(*params, sinkage, lo, **n_slip).drawbar_pull, lo
    grid = np.linspace(lo, hi, points)
    if lo < 0.0 < hi:
        grid = np.unique(np.concatenate([grid, [0.0]]))
    dp, _ = reference_forces_slips(*params, sinkage, grid, epsrel=1e-10, **n_slip)
    best = np.argsort(dp)[::-1][:top]
    cells = set()
    for k in best:
        cells.update({(max(k - 1, 0), k), (k, min(k + 1, grid.size - 1))})
    cells = sorted(c for c in cells if c[0] != c[1])
    a = np.array([grid[i] for i, _ in cells])
    c = np.array([grid[j] for _, j in cells])
    t = np.linspace(0.0, 1.0, per_cell)
    for _ in range(rounds):
        xs = a[:, None] + (c - a)[:, None] * t[None, :]
        vals, _ = reference_forces_slips(*params, sinkage, xs.ravel(), epsrel=1e-10, **n_slip)
        vals = vals.reshape(xs.shape)
        j = vals.argmax(axis=1)
        step = (c - a) / (per_cell - 1)
        mid = xs[np.arange(len(cells)), j]
        a, c = np.maximum(mid - step, a), np.minimum(mid + step, c)
    cand = list(mid) + [grid[k] for k in best]
    vals = [reference_forces(*params, sinkage, float(x), **n_slip).drawbar_pull for x in cand]
    k = int(np.argmax(vals))
    return float(vals[k]), float(cand[k])


def brute_first_equilibrium(params, load, slips, ratios=None):
    """First equilibrium Fz(h, s) = W of the reference per state [m]; NaN if not carried.

    ``load`` [N] and ``slips`` broadcast (1-d). Fz on a scan of sinkage ratios (default
    30 from 1e-4 to 1 - 1e-9) at every state, the first scanned ratio that carries W,
    then the Illinois variant of regula falsi (to 1e-14 in h/r or 1e-13 in Fz/W)
    between it and the ratio before. (A load carried only between two scanned ratios,
    below the first that carries it, is missed: the scan is the brute force's
    resolution; Fz varies in h/r on the scale of its single peak, ~0.3.)
    """
    import numpy as np

    load, slips = np.broadcast_arrays(np.atleast_1d(np.asarray(load, float)),
                                      np.atleast_1d(np.asarray(slips, float)))
    load, slips = load.ravel(), slips.ravel()
    r = float(params[0])
    if ratios is None:
        ratios = np.concatenate([np.geomspace(1e-4, 0.02, 5), np.linspace(0.06, 0.98, 24),
                                 [1.0 - 1e-9]])
    hh, ss = np.meshgrid(ratios, slips, indexing="ij")
    _, fz = reference_forces_slips(*params, hh.ravel() * r, ss.ravel(), epsrel=1e-9)
    fz = fz.reshape(hh.shape)
    carried = fz >= load
    has = carried.any(axis=0)
    first = np.argmax(carried, axis=0)
    cols = np.arange(slips.size)
    hi, f_hi = ratios[first], fz[first, cols] - load
    lo = np.where(first > 0, ratios[np.maximum(first - 1, 0)], 0.0)
    f_lo = np.where(first > 0, fz[np.maximum(first - 1, 0), cols] - load, -load)
    side = np.zeros(slips.size)  # Illinois: which end was kept last (-1 lo, +1 hi)
    act = has.copy()
    x = 0.5 * (lo + hi)
    for _ in range(60):
        i = np.flatnonzero(act)
        if i.size == 0:
            break
        xi = (lo[i] * f_hi[i] - hi[i] * f_lo[i]) / (f_hi[i] - f_lo[i])
        xi = np.where((xi > lo[i]) & (xi < hi[i]), xi, 0.5 * (lo[i] + hi[i]))
        _, f = reference_forces_slips(*params, xi * r, slips[i], epsrel=1e-12)
        f = f - load[i]
        up = f >= 0
        # keep the bracket; halve the value at an end kept twice in a row
        f_hi[i] = np.where(up, f, np.where(side[i] == -1, 0.5 * f_hi[i], f_hi[i]))
        f_lo[i] = np.where(up, np.where(side[i] == 1, 0.5 * f_lo[i], f_lo[i]), f)
        hi[i], lo[i] = np.where(up, xi, hi[i]), np.where(up, lo[i], xi)
        side[i] = np.where(up, 1, -1)
        x[i] = xi
        act[i[(hi[i] - lo[i] <= 1e-14) | (np.abs(f) <= 1e-13 * load[i])]] = False
    return np.where(has, x * r, np.nan)


def brute_tractive_limit(params, lo, hi, ratios=None, tol=2e-11, points=801, **n_slip):
    """The tractive limit over [lo, hi] of the reference, by brute force.

    max over slip (:func:`brute_max_over_slip`, 201 slips) on a scan of sinkage ratios,
    the last scanned ratio where it is >= 0, then bisection in h/r to ``tol`` with
    ``points`` slips. Returns (h/r, status) with status "optimal", "no-traction" (no
    scanned ratio pulls) or "no-limit" (the deepest, 0.995, pulls).
    """
    import numpy as np

    r = float(params[0])
    if ratios is None:
        ratios = np.concatenate([np.geomspace(1e-6, 0.01, 9), np.linspace(0.02, 0.98, 49),
                                 [0.995]])
    m = np.array([brute_max_over_slip(params, x * r, lo, hi, points=201, **n_slip)[0]
                  for x in ratios])
    pos = np.flatnonzero(m >= 0)
    if pos.size == 0:
        return math.nan, "no-traction"
    if pos[-1] == ratios.size - 1:
        return math.nan, "no-limit"
    a, b = ratios[pos[-1]], ratios[pos[-1] + 1]
    while b - a > tol:
        mid = 0.5 * (a + b)
        if brute_max_over_slip(params, mid * r, lo, hi, points=points, **n_slip)[0] >= 0:
            a = mid
        else:
            b = mid
    return 0.5 * (a + b), "optimal"


def brute_pull_at_load(params, load, slips):
    """DP of the reference at the first equilibrium of ``load`` [N] at each slip [N]
    (broadcast); -inf where the load is not carried (:func:`brute_first_equilibrium`)."""
    import numpy as np

    load, slips = np.broadcast_arrays(np.atleast_1d(np.asarray(load, float)),
                                      np.atleast_1d(np.asarray(slips, float)))
    slips = slips.ravel()
    h = brute_first_equilibrium(params, load.ravel(), slips)
    out = np.full(slips.size, -np.inf)
    ok = np.isfinite(h)
    if ok.any():
        out[ok] = reference_forces_slips(*params, h[ok], slips[ok], epsrel=1e-12)[0]
    return out


def brute_critical_load_bracket(params, load, slip, lo, hi, rtol=1e-8, points=201,
                                larger=(1.05, 2.0), coarse_points=41):
    """Brute-force check of a critical load W on the reference.

    Returns (DP at the first equilibrium of W (1 - rtol) at ``slip``; the largest DP at
    the first equilibria of W (1 + rtol) over ``points`` slips of [lo, hi] and ``slip``,
    refined by 9 slips across the cells next to the two best; the largest over
    ``coarse_points`` slips at the larger loads ``larger`` x W). W is the brute force's
    critical load to ``rtol`` when the first is >= 0 and the others < 0.
    """
    import numpy as np

    grid = np.unique(np.concatenate([np.linspace(lo, hi, points), [slip]]))
    coarse = np.linspace(lo, hi, coarse_points)
    up = load * (1 + rtol)
    loads = np.concatenate([[load * (1 - rtol)], np.full(grid.size, up),
                            *[np.full(coarse.size, f * load) for f in larger]])
    slips = np.concatenate([[slip], grid, *[coarse for _ in larger]])
    vals = brute_pull_at_load(params, loads, slips)
    below, on, far = vals[0], vals[1:1 + grid.size], vals[1 + grid.size:]
    xs = []
    for k in np.argsort(on)[::-1][:2]:
        xs.append(np.linspace(grid[max(k - 1, 0)], grid[min(k + 1, grid.size - 1)], 9))
    best = max(float(on.max()), float(brute_pull_at_load(params, up,
                                                         np.concatenate(xs)).max()))
    return float(below), best, float(far.max()) if far.size else -np.inf


def cached_reference(cache, fn, *args):
    """``fn(*args)`` through pytest's cache (``getattr(request.config, "cache", None)``), keyed by the
    function, every argument (arrays by their bytes) and the source of this module, so
    that the slow brute forces run once per input. Arrays come back as lists. Without a
    cache (``-p no:cacheprovider``: ``cache`` is None) the reference is computed."""
    import hashlib
    import json
    from pathlib import Path

    import numpy as np

    def text(x):
        if isinstance(x, np.ndarray):
            data = np.ascontiguousarray(x).tobytes()
            return f"array{x.shape}:" + hashlib.sha1(data).hexdigest()
        return repr(x)

    source = hashlib.sha1(Path(__file__).read_bytes()).hexdigest()
    key = "tracopt/reference/" + hashlib.sha1(
        json.dumps([fn.__name__, source, *map(text, args)]).encode()).hexdigest()
    hit = cache.get(key, None) if cache is not None else None
    if hit is None:
        hit = fn(*args)
        hit = hit.tolist() if isinstance(hit, np.ndarray) else hit
        if cache is not None:
            cache.set(key, hit)
    return hit
