"""Student-t quantiles and the tail probabilities of the F and chi-square tests,
without scipy.

The t distribution's CDF is F(t) = 1 - I_x(nu/2, 1/2) / 2 for t > 0 with
x = nu / (nu + t^2), I the regularised incomplete beta function, evaluated by its
continued fraction (modified Lentz); the quantile is found by bisection on F. The F
distribution's upper tail is P(F > f) = I_x(d2/2, d1/2) with x = d2 / (d2 + d1 f)
[1, 26.6.2]; the chi-square upper tail is the regularised upper incomplete gamma
function Q(k/2, x/2) [1, 26.4.2], by its series below a + 1 and its continued fraction
above [1, 6.5.29, 6.5.31].

References
----------
.. [1] M. Abramowitz, I. A. Stegun, *Handbook of Mathematical Functions*, 1964,
   26.5.8 (continued fraction of I_x(a, b)) and 26.7.1 (t distribution).
.. [2] W. J. Lentz, Applied Optics 15(3), 1976 (evaluation of continued fractions).
.. [3] G. A. F. Seber, C. J. Wild, *Nonlinear Regression*, Wiley, 1989, Sec. 9.3
   (the lack-of-fit test against replicates).
"""

from __future__ import annotations

import math

from ..common.errors import InputError


def _betacf(a: float, b: float, x: float) -> float:
    """Continued fraction of I_x(a, b) [1, 26.5.8], by the modified Lentz method [2]."""
    tiny = 1e-300
    qab, qap, qam = a + b, a + 1.0, a - 1.0
    c, d = 1.0, 1.0 - qab * x / qap
    d = 1.0 / (d if abs(d) > tiny else tiny)
    h = d
    for m in range(1, 10000):
        m2 = 2 * m
        for aa in (m * (b - m) * x / ((qam + m2) * (a + m2)),
                   -(a + m) * (qab + m) * x / ((a + m2) * (qap + m2))):
            d = 1.0 + aa * d
            d = 1.0 / (d if abs(d) > tiny else tiny)
            c = 1.0 + aa / c
            c = c if abs(c) > tiny else tiny
            h *= d * c
        if abs(d * c - 1.0) < 1e-16:
            return h
    raise ArithmeticError("incomplete beta continued fraction did not converge")  # pragma: no cover


def betainc(a: float, b: float, x: float) -> float:
    """Regularised incomplete beta function I_x(a, b), a, b > 0, 0 <= x <= 1.

    Examples
    --------
    >>> round(betainc(1.0, 1.0, 0.3), 14), round(betainc(2.0, 3.0, 0.5), 14)  # x; 11/16
    (0.3, 0.6875)
    """
    if x <= 0.0:
        return 0.0
    if x >= 1.0:
        return 1.0
    ln_front = (math.lgamma(a + b) - math.lgamma(a) - math.lgamma(b)
                + a * math.log(x) + b * math.log1p(-x))
    if x < (a + 1.0) / (a + b + 2.0):
        return math.exp(ln_front) * _betacf(a, b, x) / a
    return 1.0 - math.exp(ln_front) * _betacf(b, a, 1.0 - x) / b


def t_cdf(t: float, dof: float) -> float:
    """CDF of Student's t distribution with ``dof`` > 0 degrees of freedom.

    Examples
    --------
    >>> round(t_cdf(1.0, 1), 14)  # Cauchy: 1/2 + atan(1)/pi
    0.75
    """
    if not dof > 0:
        raise InputError(f"dof must be > 0, got {dof!r}")
    tail = 0.5 * betainc(0.5 * dof, 0.5, dof / (dof + t * t))
    return 1.0 - tail if t > 0 else tail


def t_quantile(p: float, dof: float) -> float:
    """Quantile of Student's t distribution: t with t_cdf(t, dof) = p, 0 < p < 1.

    Bisection to a relative accuracy of ~1e-14 in t.

    Examples
    --------
    >>> round(t_quantile(0.975, 2), 12)  # 2 dof: t = (2p - 1) sqrt(2 / (1 - (2p - 1)^2))
    4.302652729749
    """
    if not 0.0 < p < 1.0:
        raise InputError(f"p must be in (0, 1), got {p!r}")
    if not dof > 0:
        raise InputError(f"dof must be > 0, got {dof!r}")
    if p < 0.5:
        return -t_quantile(1.0 - p, dof)
    if p == 0.5:
        return 0.0
    lo, hi = 0.0, 1.0
    while t_cdf(hi, dof) < p:
        lo, hi = hi, 2.0 * hi
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if t_cdf(mid, dof) < p:
            lo = mid
        else:
            hi = mid
        if hi - lo <= 1e-14 * hi:
            break
    return 0.5 * (lo + hi)


def f_sf(f: float, d1: float, d2: float) -> float:
    """Upper tail P(F > f) of the F distribution with (d1, d2) > 0 degrees of freedom.

    Examples
    --------
    >>> round(f_sf(1.0, 2, 2), 14)  # F(2, 2): P(F > f) = 1 / (1 + f)
    0.5
    >>> f_sf(0.0, 3, 7)
    1.0
    """
    if not (d1 > 0 and d2 > 0):
        raise InputError(f"degrees of freedom must be > 0, got {d1!r}, {d2!r}")
    if not f > 0:
        return 1.0
    if math.isinf(f):
        return 0.0
    return betainc(0.5 * d2, 0.5 * d1, d2 / (d2 + d1 * f))


def _gamma_series(a: float, x: float) -> float:
    """Regularised lower incomplete gamma P(a, x) by its series [1, 6.5.29]."""
    term = total = 1.0 / a
    ap = a
    for _ in range(100000):
        ap += 1.0
        term *= x / ap
        total += term
        if abs(term) < abs(total) * 1e-17:
            break
    return total * math.exp(-x + a * math.log(x) - math.lgamma(a))


def _gamma_fraction(a: float, x: float) -> float:
    """Regularised upper incomplete gamma Q(a, x) by its continued fraction [1, 6.5.31]
    (modified Lentz [2])."""
    tiny = 1e-300
    b = x + 1.0 - a
    c, d = 1.0 / tiny, 1.0 / b
    h = d
    for i in range(1, 100000):
        an = -i * (i - a)
        b += 2.0
        d = an * d + b
        d = 1.0 / (d if abs(d) > tiny else tiny)
        c = b + an / c
        c = c if abs(c) > tiny else tiny
        h *= d * c
        if abs(d * c - 1.0) < 1e-16:
            break
    return math.exp(-x + a * math.log(x) - math.lgamma(a)) * h


def chi2_sf(x: float, dof: float) -> float:
    """Upper tail P(X > x) of the chi-square distribution with ``dof`` > 0 degrees of
    freedom.

    Examples
    --------
    >>> round(chi2_sf(2.0, 2), 14) == round(math.exp(-1.0), 14)  # 2 dof: exp(-x/2)
    True
    """
    if not dof > 0:
        raise InputError(f"dof must be > 0, got {dof!r}")
    if not x > 0:
        return 1.0
    if math.isinf(x):
        return 0.0
    a, y = 0.5 * dof, 0.5 * x
    if y < a + 1.0:
        return 1.0 - _gamma_series(a, y)
    return _gamma_fraction(a, y)
