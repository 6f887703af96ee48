"""DP on grids of (h/r, s) for arrays of wheel-soil problems, and the bracket of a limit.

The vectorised building blocks of :mod:`tracopt.limits`: each function takes N
problems as arrays of radius [m], width [m] and soil parameter rows (N, 10) in
:attr:`tracopt.Soil.parameter_names` order (SI, phi in rad).
"""

from __future__ import annotations

import numpy as np

from ..numeric.engine import evaluate
from .result import MAX_RATIO

#: Sinkage ratios of the bracketing scan.
SCAN_RATIOS = np.concatenate([[0.002, 0.01, 0.02], np.linspace(0.04, 0.96, 47), [MAX_RATIO]])


def drawbar_pull(hr, s, r, b, P, quadrature=None):
    """DP [N] at sinkage ratio ``hr`` and slip ``s`` (arrays, broadcast) on the compiled model.

    ``quadrature`` None is the accurate model; :data:`tracopt.contact.SCAN_QUADRATURE`
    the cheap one of scans (~1e-5 relative).
    """
    return evaluate("dp", hr * r, s, r, b, P, quadrature)[0]


def drawbar_pull_derivatives(hr, s, r, b, P):
    """DP and its first and second derivatives with respect to (h/r, s).

    Returns (DP, dDP/d(h/r), dDP/ds, d2DP/d(h/r)2, d2DP/d(h/r)ds, d2DP/ds2), exact (from
    the symbolic model), on the accurate model.
    """
    dp, d_h, d_s, d_hh, d_hs, d_ss = evaluate("dp_derivatives", hr * r, s, r, b, P)
    return dp, d_h * r, d_s, d_hh * r * r, d_hs * r, d_ss


def drawbar_pull_kkt(hr, s, r, b, P):
    """DP, dDP/d(h/r), dDP/ds, d2DP/d(h/r)ds and d2DP/ds2 on the accurate model (exact):
    :func:`drawbar_pull_derivatives` without d2DP/d(h/r)2, for the KKT polish."""
    dp, d_h, d_s, d_hs, d_ss = evaluate("dp_kkt", hr * r, s, r, b, P)
    return dp, d_h * r, d_s, d_hs * r, d_ss


def drawbar_pull_slip_derivatives(hr, s, r, b, P):
    """DP, dDP/ds and d2DP/ds2 on the accurate model (exact, from the symbolic model):
    what the branch and bound over slip needs, cheaper than
    :func:`drawbar_pull_derivatives`."""
    return evaluate("dp_slip_derivatives", hr * r, s, r, b, P)


def drawbar_pull_gradient(hr, s, r, b, P):
    """DP, dDP/d(h/r) and dDP/ds on the accurate model (exact), ~30 % of the cost of
    :func:`drawbar_pull_derivatives`."""
    dp, d_h, d_s = evaluate("dp_gradient", hr * r, s, r, b, P)
    return dp, d_h * r, d_s


def expand(x, n):
    """``x`` broadcast to N problems along a new first axis (a view, no copy)."""
    return np.broadcast_to(np.asarray(x, float), (n,) + np.shape(x)[1:])


def scan(r, b, P, ratios, slips, quadrature=None):
    """DP on the grid ratios x slips for each of N problems: array (N, M, K)."""
    r = np.asarray(r, float)[:, None, None]
    b = np.asarray(b, float)[:, None, None]
    P = np.asarray(P, float)[:, None, None, :]
    return drawbar_pull(np.asarray(ratios)[None, :, None], np.asarray(slips)[None, None, :],
                        r, b, P, quadrature)


def bracket(dp_grid, ratios):
    """Index m of the last scanned ratio with max_s DP >= 0 and a status per problem."""
    d = dp_grid.max(axis=-1)  # (N, M)
    nonneg = d >= 0
    has = nonneg.any(axis=1)
    m = np.where(has, d.shape[1] - 1 - np.argmax(nonneg[:, ::-1], axis=1), -1)
    status = np.where(~has, "no-traction", np.where(m == len(ratios) - 1, "no-limit", "ok"))
    return m, status
