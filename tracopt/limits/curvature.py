"""An upper bound on d2DP/ds2 at driving slips, from the normal stress alone.

Drawbar pull, Eq. (1) of [1], is DP = r b int_0^theta_f (tau cos(theta) - sigma sin(theta))
dtheta with tau = (c + sigma tan(phi)) g(j), g(j) = 1 - exp(-j/K) (Eq. 7) and, for a
driving slip 0 <= s <= 1, the shear displacement j = r [D + s (sin(theta_f) - sin(theta))]
(Eq. 8, D = (theta_f - theta) - (sin(theta_f) - sin(theta)) >= 0): j is linear in s and
g is concave in j, so the shear term is concave in s wherever sigma does not depend on s.
Slip enters sigma through theta_m = (c1 + c2 s) theta_f (Eq. 6), in the rear region
0 <= theta < theta_m (Eq. 5, Wong and Reece's form [2]), and, with a slip-dependent
sinkage exponent n(s) = n + n_slip_driving s ([3]), everywhere through
sigma = (k_c/b + k_phi) h(theta)^n(s): then d ln(sigma)/ds gains n_slip_driving ln h. Differentiating twice under the
integral (sigma is continuous at theta_m, so the moving break point adds one boundary
term) and writing E = exp(-j/K), x = j_s / K:

    d2DP/ds2 = r b int [ tan(phi) cos(theta) (sigma_ss g + 2 sigma_s E x)
                          - (c + sigma tan(phi)) cos(theta) E x^2 - sigma_ss sin(theta) ]
               + r b theta_m'^2 sigma_u(theta_m) (tan(phi) g cos(theta_m) - sin(theta_m)),

with sigma_s, sigma_ss the derivatives of sigma at fixed theta and sigma_u = d sigma /
d theta_m. The terms in x are at most E tan(phi) sigma_s^2 / sigma over all real x
(c >= 0), and g = 1 - E with 0 <= E <= 1, cos(theta) >= 0 for h/r <= 1, sigma_u < 0 at
theta_m. Hence

    d2DP/ds2 <= M = r b { int_0^theta_m [ tan(phi) cos(theta) max(sigma_ss, sigma_s^2/sigma)
                                          - sigma_ss sin(theta) ] dtheta
                          + theta_m'^2 |sigma_u(theta_m)| sin(theta_m) },

where, with n(s), the integral runs over the whole contact 0 <= theta <= theta_f (in
the front region sigma_ss = sigma_s^2 / sigma = sigma (n_slip_driving ln h)^2): a bound
that does not depend on K, on the cohesion or on the shear at all: the fast
variation of DP with slip near s = 0 (on the scale K / r, where the issue's narrow
peaks live) comes from the shear and is concave. With c2 = 0 and a constant n the bound
is <= 0: DP is then concave in s. The bound holds for the exact integrals; the compiled quadrature
(~1e-9 relative) satisfies it to far within :data:`SAFETY` (tests/test_limits_curvature.py
checks the compiled second derivative against it on random wheels and soils).

M varies slowly with s (only through theta_m): over the slips of a grid cell its
maximum lies at one of the cell's ends to within 1e-4 relative on random wheels and
soils; :func:`cell_curvature_bound` uses the larger end value times :data:`SAFETY`.

References
----------
.. [1] K. Nagaoka, N. Mizukami, T. Kubota, "Prediction of Tractive Limitations of a
   Rigid Wheel on Loose Soil", 2012.
.. [2] J. Y. Wong, A. R. Reece, "Prediction of rigid wheel performance based on the
   analysis of soil-wheel stresses, Part I", J. Terramechanics 4(1), 1967.
.. [3] L. Ding, H. Gao, Z. Deng et al., "Experimental study and analysis on driving wheels'
   performance for planetary exploration rovers moving in deformable soil",
   J. Terramechanics 48(1), 2011 (the slip-dependent sinkage exponent).
"""

from __future__ import annotations

from types import SimpleNamespace

import casadi as ca
import numpy as np

from ..model.soil import SOIL_PARAMETERS
from ..numeric.engine import evaluate, has_kind, register_kind

#: Factor on the computed bound: covers its own quadrature (< 0.3 % with the nodes
#: below), its variation inside a grid cell (< 1e-4) and the deviation of the compiled
#: model's second derivative from the exact one.
SAFETY = 1.25

#: Gauss-Legendre nodes on [0, 1] for the rear region, mapped by theta = theta_m t^3,
#: which smooths the theta^n behaviour of the integrand at theta = 0. The max() in the
#: integrand has kinks, so the rule converges slowly: 16 nodes give the bound to 0.4 %
#: (against 200 nodes, on random wheels, soils and states), well inside SAFETY.
_NODES, _WEIGHTS = np.polynomial.legendre.leggauss(16)
_T = 0.5 * (_NODES + 1.0)
_MAP = 3.0
#: The nodes the compiled kernel is built with (a test may set others on the module).
_KERNEL_T, _KERNEL_WEIGHTS = _T, _WEIGHTS


def slip_curvature_bound(hr, s, r, b, P) -> np.ndarray:
    """M(h/r, s) >= d2DP/ds2 [N] at driving slips (module notes), elementwise.

    Parameters
    ----------
    hr : array_like
        Sinkage ratio h/r in (0, 1].
    s : array_like
        Driving slip in [0, 1] (the bound does not hold for braking slips).
    r, b : array_like [m]
    P : array_like, shape (..., 8) or (..., 10)
        Soil rows in :attr:`tracopt.Soil.parameter_names` order (phi in rad); the
        slip-dependent exponent n(s) = n + n_slip_driving s (column 8) is included.

    Returns
    -------
    ndarray [N]
        The bound of the module notes (without :data:`SAFETY`), broadcast shape. Computed
        by a compiled kernel of the same formula (:func:`curvature_function`, through
        :func:`tracopt.numeric.engine.evaluate`; equal to the numpy form to ~1e-13
        relative, tests/test_limits_curvature.py), or in numpy where the nodes differ
        from the kernel's (a test's own quadrature).

    Examples
    --------
    >>> import tracopt
    >>> soil = tracopt.soils.get("dry-sand")
    >>> m = slip_curvature_bound(0.3, [0.0, 1.0], 0.1, 0.1, soil.parameter_vector())
    >>> bool((m > 0).all()), bool(m[1] > m[0])
    (True, True)
    """
    P = np.asarray(P, float)
    hr, s, r, b = (np.asarray(x, float) for x in (hr, s, r, b))
    n1 = P[..., 8] if P.shape[-1] > 8 else np.zeros(P.shape[:-1])
    front = bool(np.any(n1 != 0.0))
    if _T is _KERNEL_T and _WEIGHTS is _KERNEL_WEIGHTS:
        kind = _KINDS[front]
        if not has_kind(kind):
            register_kind(kind, lambda mode, quadrature, f=front: curvature_function(f), 1)
        return evaluate(kind, hr, s, r, b, P)[0]
    cols = [P[..., i] for i in (0, 1, 2, 4, 6, 7)] + [n1]
    tm, tj = _T**_MAP, _MAP * 0.5 * _T ** (_MAP - 1) * _WEIGHTS
    return _bound(hr, s, r, b, cols, _NUMPY, tm, tj, front)


#: Engine kinds of the compiled bound: without and with the front region of n(s).
_KINDS = {False: "slip_curvature_bound", True: "slip_curvature_bound_ns"}


#: The operations of :func:`_bound` on numpy arrays (the nodes on a new last axis) and
#: on CasADi SX scalars (the nodes as a row).
_NUMPY = SimpleNamespace(sin=np.sin, cos=np.cos, exp=np.exp, log=np.log, tan=np.tan,
                         arccos=np.arccos, maximum=np.maximum,
                         node=lambda x: np.asarray(x)[..., None],
                         total=lambda x: x.sum(axis=-1))
_CASADI = SimpleNamespace(sin=ca.sin, cos=ca.cos, exp=ca.exp, log=ca.log, tan=ca.tan,
                          arccos=ca.acos, maximum=ca.fmax, node=lambda x: x, total=ca.sum2)


def _bound(hr, s, r, b, cols, xp, tm, tj, front: bool):
    """The bound M of the module notes, written once for numpy arrays and CasADi SX.

    ``cols`` are the soil parameters (n, k_c, k_phi, phi, c1, c2, n_slip_driving); ``tm``
    and ``tj`` the mapped nodes t^3 on [0, 1] and their weights times the map's
    derivative; ``front``: add the front region (a slip-dependent exponent).
    """
    n0, k_c, k_phi, phi, c1, c2, n1 = cols
    # n(s) = n + n_slip_driving s at driving slips (Soil, Ding et al. 2011); zero: the paper
    n = n0 + n1 * s
    tf = xp.arccos(1.0 - hr)
    u = (c1 + c2 * s) * tf  # theta_m
    du = c2 * tf  # d theta_m / ds
    k = (k_c / b + k_phi) * r**n
    tf_, u_, du_, k_, n_, n1_, r_ = (xp.node(x) for x in (tf, u, du, k, n, n1, r))
    tan_phi = xp.node(xp.tan(phi))
    theta = u_ * tm
    jac = u_ * tj
    e = theta * ((tf_ - u_) / u_)  # theta_f - psi, psi the mapped angle of the rear region
    sin_p, cos_p = xp.sin(tf_ - e), xp.cos(tf_ - e)
    C = 2.0 * xp.sin(tf_ - 0.5 * e) * xp.sin(0.5 * e)  # cos(psi) - cos(theta_f) > 0
    psi_u = theta * (tf_ / u_**2)
    psi_uu = -2.0 * psi_u / u_
    # sigma = k C^n = (k_c/b + k_phi) (r C)^n(s); with q = C_u / C (d/d theta_m at fixed
    # theta) and L = ln(r C): d ln(sigma)/ds = a = n1 L + n q u', and
    # sigma_ss = sigma (a^2 + a_s), a_s = 2 n1 q u' + n u'^2 dq/du, sigma_s^2/sigma = sigma a^2
    sigma = k_ * xp.exp(n_ * xp.log(C))
    q = -sin_p * psi_u / C
    q_u = (-(cos_p * psi_u**2 + sin_p * psi_uu) * C - (sin_p * psi_u) ** 2) / C**2
    a = n1_ * xp.log(r_ * C) + n_ * q * du_
    a_s = 2.0 * n1_ * q * du_ + n_ * du_**2 * q_u
    sig_ss, sig_s2 = sigma * (a**2 + a_s), sigma * a**2
    integrand = tan_phi * xp.cos(theta) * xp.maximum(sig_ss, sig_s2) - sig_ss * xp.sin(theta)
    rear = xp.total(integrand * jac)
    out = rear
    if front:  # the front region: sigma depends on s through n(s) only
        gap = tf_ - u_
        th = tf_ - gap * tm
        jf = gap * tj
        Cf = 2.0 * xp.sin(0.5 * (tf_ + th)) * xp.sin(0.5 * (tf_ - th))
        sig_f = k_ * xp.exp(n_ * xp.log(Cf)) * (n1_ * xp.log(r_ * Cf)) ** 2  # = sigma_ss
        out = out + xp.total(sig_f * (tan_phi * xp.cos(th) - xp.sin(th)) * jf)
    c_u = 2.0 * xp.sin(0.5 * (tf + u)) * xp.sin(0.5 * (tf - u))  # cos(theta_m) - cos(theta_f)
    boundary = du**2 * k * n * c_u ** (n - 1) * xp.sin(u) ** 2 * tf / u
    return r * b * (out + boundary)


def curvature_function(front: bool = False) -> ca.Function:
    """The bound M as a ``casadi.Function`` (hr, s, r, b, soil) -> M (SX), for a compiled
    kernel: the formula of :func:`_bound` with this module's nodes; ``front`` adds the
    front region of a slip-dependent exponent."""
    hr, s, r, b = (ca.SX.sym(x) for x in ("hr", "s", "r", "b"))
    p = ca.SX.sym("soil", len(SOIL_PARAMETERS))
    cols = [p[i] for i in (0, 1, 2, 4, 6, 7, 8)]
    tm = ca.DM(_KERNEL_T**_MAP).T
    tj = ca.DM(_MAP * 0.5 * _KERNEL_T ** (_MAP - 1) * _KERNEL_WEIGHTS).T
    m = _bound(hr, s, r, b, cols, _CASADI, tm, tj, front)
    name = "tracopt_slip_curvature" + ("_ns" if front else "")
    return ca.Function(name, [hr, s, r, b, p], [m], ["hr", "s", "r", "b", "soil"], ["M"])


def cell_curvature_bound(m_left, m_right) -> np.ndarray:
    """The bound used on a slip cell: the larger of its end values times :data:`SAFETY`.

    Never below zero (a negative bound would claim strict concavity, which is true but
    not needed).

    Examples
    --------
    >>> cell_curvature_bound([1.0, -2.0], [3.0, -1.0]).tolist()
    [3.75, 0.0]
    """
    return SAFETY * np.maximum(np.maximum(m_left, m_right), 0.0)
