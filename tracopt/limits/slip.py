"""Slip intervals and the maximum of DP over slip (the worst slip of a limit)."""

from __future__ import annotations

import numpy as np

from ..common import validation as v
from ..common.errors import InputError
from .scan import drawbar_pull, drawbar_pull_derivatives, expand


def check_interval(slip) -> tuple[float, float]:
    """A slip s or an interval (lo, hi), checked: returns (lo, hi), lo == hi for one slip.

    Raises :class:`tracopt.common.errors.InputError` naming the value unless
    -1 <= lo <= hi <= 1.
    """
    if isinstance(slip, np.ndarray) and slip.ndim == 0:  # a 0-d array is one slip
        slip = slip[()]
    if isinstance(slip, (tuple, list, np.ndarray)):
        if len(slip) != 2:
            raise InputError(f"slip must be a number or a (lo, hi) pair, got {slip!r}")
        lo, hi = (v.real("slip", x) for x in slip)
        if not -1.0 <= lo <= hi <= 1.0:
            raise InputError(f"slip interval must satisfy -1 <= lo <= hi <= 1, "
                             f"got ({lo:g}, {hi:g})")
        return lo, hi
    s = v.real("slip", slip)
    if not -1.0 <= s <= 1.0:
        raise InputError(f"slip must be in [-1, 1], got {s:g}")
    return s, s


def slip_grid(lo: float, hi: float, points: int) -> np.ndarray:
    """``points`` equally spaced slips over [lo, hi], with s = 0 added inside the interval
    (the kink of the model between braking and driving); [lo] for one slip."""
    if lo == hi:
        return np.array([lo])
    g = np.linspace(lo, hi, points)
    if lo < 0.0 < hi:
        g = np.unique(np.concatenate([g, [0.0]]))
    return g


def max_over_slip(hr, lo, hi, r, b, P, points=33, newton=10, margin=None):
    """max over s in [lo, hi] of DP(h/r, s), per problem (1-d arrays of length N).

    A grid of ``points`` slips, then Newton's method on dDP/ds = 0 from every interior
    local maximum of the grid (kept inside its grid cell) whose grid value exceeds
    ``-margin`` (all of them if ``margin`` is None). Returns (maximum, argmax).
    """
    hr = np.asarray(hr, float)
    n = hr.size
    r, b, P = expand(r, n), expand(b, n), expand(P, n)
    if lo == hi:
        s = np.full(n, lo)
        return drawbar_pull(hr, s, r, b, P), s
    grid = slip_grid(lo, hi, points)
    vals = drawbar_pull(hr[:, None], grid[None, :], r[:, None], b[:, None], P[:, None, :])
    best = vals.max(axis=1)
    arg = grid[vals.argmax(axis=1)]
    local = (vals[:, 1:-1] >= vals[:, :-2]) & (vals[:, 1:-1] >= vals[:, 2:])
    if margin is not None:
        local &= vals[:, 1:-1] > -np.asarray(margin, float).reshape(-1, 1)
    rows, cols = np.nonzero(local)
    if rows.size:
        s = grid[1:-1][cols]
        s_lo, s_hi = grid[cols], grid[cols + 2]
        h_i, r_i, b_i, P_i = hr[rows], r[rows], b[rows], P[rows]
        for _ in range(newton):
            _, _, d_s, _, _, d_ss = drawbar_pull_derivatives(h_i, s, r_i, b_i, P_i)
            with np.errstate(divide="ignore", invalid="ignore"):
                step = np.where(d_ss < 0, -d_s / d_ss, 0.0)
            s = np.clip(s + np.nan_to_num(step), s_lo, s_hi)
        val = drawbar_pull(h_i, s, r_i, b_i, P_i)
        order = np.argsort(val)  # ascending: the largest value per row is written last
        better = val[order] > best[rows[order]]
        best_rows = rows[order][better]
        best[best_rows] = val[order][better]
        arg[best_rows] = s[order][better]
    return best, arg
