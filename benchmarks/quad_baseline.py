"""A plain scipy.integrate.quad implementation of the model: the speed baseline.

Straightforward, as a user would write it from docs/model.md: one ``quad`` call per
integral and region, split at theta_m (and, under braking, at the sign change of j),
tolerance epsrel = 1e-10. It is not the test reference (tests/reference.py), which
is slower still.
"""

import math

from scipy import integrate, optimize


def forces(r, b, n, k_c, k_phi, c, phi_deg, K, c1, c2, h, s):
    k = (k_c / b + k_phi) * r**n
    tf = math.acos(1 - h / r)
    tm = (c1 + c2 * s) * tf
    tan_phi = math.tan(math.radians(phi_deg))
    cf = math.cos(tf)

    def sigma(t):
        ts = t if t >= tm else tf - (t / tm) * (tf - tm)
        return k * max(math.cos(ts) - cf, 0.0) ** n

    def tau(t):
        if s >= 0:
            j = r * ((tf - t) - (1 - s) * (math.sin(tf) - math.sin(t)))
        elif s > -1:
            j = r * ((tf - t) - (math.sin(tf) - math.sin(t)) / (1 + s))
        else:
            j = -math.inf
        return (c + sigma(t) * tan_phi) * (1 - math.exp(-abs(j) / K)) * math.copysign(1, j)

    points = [tm]
    if -1 < s < 0:
        def g(t):
            return (1 + s) * (tf - t) - (math.sin(tf) - math.sin(t))
        if g(0) < 0 and cf < 1 + s:
            points.append(optimize.brentq(g, 0, math.acos(1 + s)))
    edges = [0.0, *sorted(points), tf]

    def q(f):
        return sum(integrate.quad(f, a, e, epsabs=0, epsrel=1e-10, limit=200)[0]
                   for a, e in zip(edges[:-1], edges[1:]) if e > a)

    dp = r * b * q(lambda t: tau(t) * math.cos(t) - sigma(t) * math.sin(t))
    fz = r * b * q(lambda t: tau(t) * math.sin(t) + sigma(t) * math.cos(t))
    torque = r * r * b * q(tau)
    return dp, fz, torque
