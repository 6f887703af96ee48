"""Slip intervals and the maximum of DP over slip, found and bounded by branch and bound.

For one sinkage ratio, max over s in [lo, hi] of DP(h, s) is what both the tractive
limit over an interval and its certificate need. A grid of slips alone misses a peak
narrower than its spacing (near s = 0 the shear develops on the slip scale K / r, which
is 0.002 for r = 1.5 m, K = 3 mm), and Newton's method started only from interior grid
maxima misses a peak next to an end of the interval. :func:`maximise_over_slip` does
not depend on the width of a peak:

* DP and dDP/ds (and d2DP/ds2 at braking slips) are evaluated at the slips of a grid
  (ends, s = 0 and any extra slips included);
* on each cell [a, b] of driving slips, d2DP/ds2 <= M (:mod:`tracopt.limits.curvature`,
  a bound derived from the normal stress alone), so DP(s) <= q_a(s) = DP(a) +
  DP'(a)(s - a) + M (s - a)^2 / 2 and DP(s) <= q_b(s) likewise: the cell cannot reach
  a level L where both bounds stay below L, i.e. where the reaches of q_a and q_b
  below L cover the cell;
* a cell that is not covered is split at the edge of its uncovered part next to its
  better end (and its middle if that part is wide), or, when its end slopes show an
  interior maximum (DP'(a) > 0 > DP'(b)), at the zero of dDP/ds (Newton or secant);
  the new points are evaluated, for all problems and cells at once, until every cell
  is covered.

With ``threshold`` the level is that threshold: the search ends with a witness (a slip
where DP >= threshold) or with the proof, on the model, that DP < threshold at every
slip of the interval. Without it the level is the best value found plus ``atol``: the
maximum is then known to within ``atol``. Every grid maximum, the ends included, thus
has its neighbouring cells searched whenever they could hold a larger value, and so
has every cell whose end slopes show an interior maximum.

Braking slips (s < 0) have no curvature bound (there the shear function is convex on
the part of the rim where j < 0); their cells are searched with M = 0, i.e. as if DP
were concave between grid points: a maximum there is found when its cell's end values
or end slopes show it. docs/limits.md states what this assumes.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..common import validation as v
from ..common.errors import InputError
from .curvature import SAFETY, cell_curvature_bound, slip_curvature_bound
from .scan import (
    drawbar_pull_derivatives,
    drawbar_pull_gradient,
    drawbar_pull_slip_derivatives,
    expand,
)

#: Slips of the grid that starts every branch and bound (limits, surfaces, certificates:
#: the same resolution everywhere). The branch and bound refines where needed, so the
#: grid sets the cost, not what is found.
GRID_SLIPS = 9

#: Rounds of refinement before a problem is declared unresolved.
MAX_ROUNDS = 60

#: Cells a problem may have open at once before it is declared unresolved.
MAX_CELLS = 64

#: Slips at which the curvature bound is evaluated over the driving part of an interval
#: when the sinkage exponent depends on slip (n_slip_driving != 0): its largest value on
#: them is within 5 % of its maximum over the interval on random wheels and soils
#: (tests/test_limits_curvature.py), inside SAFETY.
PROBE_SLIPS = 65

#: Largest spacing of the starting grid at braking slips, which have no derived bound:
#: with it the search found the maximum over [-1, 0] on 800 random wheels, soils and
#: sinkages exactly as a 4001-slip grid did (docs/limits.md).
BRAKING_SPACING = 0.025

#: Braking slips, in units of K / r below s = 0, added to the starting grid when the
#: sinkage exponent has a braking slope (n_slip_braking != 0).
BRAKING_NEAR_ZERO = np.geomspace(0.0625, 16.0, 9)

#: The slip just below 0 at which the braking side of s = 0 is evaluated (the model has
#: a kink at s = 0: the braking and driving shear displacements differ in slope).
BRAKING_ZERO = -1e-300


def check_interval(slip) -> tuple[float, float]:
    """A slip s or an interval (lo, hi), checked: returns (lo, hi), lo == hi for one slip.

    Raises :class:`tracopt.common.errors.InputError` naming the value unless
    -1 <= lo <= hi <= 1.

    Examples
    --------
    >>> check_interval(0.5), check_interval((0, 1))
    ((0.5, 0.5), (0.0, 1.0))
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
    (the kink of the model between braking and driving); [lo] for one slip.

    Examples
    --------
    >>> slip_grid(-1.0, 1.0, 4).round(3).tolist()
    [-1.0, -0.333, 0.0, 0.333, 1.0]
    """
    if lo == hi:
        return np.array([lo])
    g = np.linspace(lo, hi, points)
    if lo < 0.0 < hi:
        g = np.unique(np.concatenate([g, [0.0]]))
    return g


@dataclass(frozen=True)
class SlipMaximum:
    """Result of :func:`maximise_over_slip`, one entry per problem.

    Attributes
    ----------
    value : ndarray [N]
        The largest DP found.
    slip : ndarray
        Where it was found.
    proven : ndarray of bool
        Every cell of the interval was covered: DP < level everywhere else, where the
        level is ``threshold`` (if given) or ``value + atol``.
    witness : ndarray of bool
        ``value >= threshold`` (always False without a threshold).
    evaluations : int
        States evaluated (DP with its derivatives), all problems together.
    """

    value: np.ndarray
    slip: np.ndarray
    proven: np.ndarray
    witness: np.ndarray
    evaluations: int


def _reach(f, slope, M, level):
    """Distance t >= 0 over which f + slope t + M t^2 / 2 stays below ``level`` (f < level)."""
    gap = level - f
    root = np.sqrt(np.maximum(slope * slope + 2.0 * M * gap, 0.0))
    with np.errstate(divide="ignore", invalid="ignore"):
        up = 2.0 * gap / (slope + root)          # stable where slope >= 0
        down = (root - slope) / M                 # stable where slope < 0 (M > 0)
        flat = np.where(slope < 0, np.inf, gap / slope)  # M == 0: a tangent line
    t = np.where(slope >= 0, up, np.where(M > 0, down, np.inf))
    t = np.where(M > 0, t, flat)
    return np.where(gap > 0, np.nan_to_num(t, nan=0.0, posinf=np.inf), 0.0)


def maximise_over_slip(hr, lo, hi, r, b, P, *, threshold=None, atol=None,
                       points: int = GRID_SLIPS, include=None,
                       rounds: int = MAX_ROUNDS) -> SlipMaximum:
    """max over s in [lo, hi] of DP(h/r, s) for N problems, by branch and bound.

    Parameters
    ----------
    hr : array_like, shape (N,)
        Sinkage ratios.
    lo, hi : float
        The slip interval (lo < hi).
    r, b : array_like [m]
        Radius and width per problem (or one value).
    P : array_like, shape (N, 10) or (10,) (or 8 columns: no n(s))
        Soil rows (SI, phi in rad).
    threshold : array_like [N], optional
        Stop at a witness DP >= threshold, or prove DP < threshold everywhere.
    atol : array_like [N], optional
        Without ``threshold``: find the maximum to within ``atol`` (default 1e-12 of
        |DP| + 1e-15 N).
    points : int
        Slips of the starting grid.
    include : array_like, shape (N,) or (N, m), optional
        Extra slips per problem (for example a known worst slip) added to the grid.
    rounds : int
        Refinement rounds before a problem counts as unresolved.

    Returns
    -------
    SlipMaximum

    Examples
    --------
    >>> import tracopt
    >>> soil = tracopt.soils.get("dry-sand")
    >>> res = maximise_over_slip([0.3], 0.0, 1.0, 0.1, 0.1, soil.parameter_vector())
    >>> bool(res.proven[0]), round(float(res.value[0]), 4) > 0
    (True, True)
    """
    hr = np.atleast_1d(np.asarray(hr, float))
    n = hr.size
    r, b = expand(r, n).astype(float), expand(b, n).astype(float)
    P = np.broadcast_to(np.asarray(P, float), (n, np.shape(P)[-1]))
    base = slip_grid(lo, hi, points)
    if lo < 0.0:  # braking slips: no derived curvature bound, a finer grid
        top = min(hi, 0.0)
        dense = np.linspace(lo, top, int(np.ceil((top - lo) / BRAKING_SPACING)) + 1)
        base = np.unique(np.concatenate([base, dense]))
    if lo < 0.0 < hi:  # evaluate both sides of the kink at s = 0
        base = np.sort(np.concatenate([base, [BRAKING_ZERO]]))
    grid = np.broadcast_to(base, (n, base.size))
    if lo < 0.0 and P.shape[-1] > 9 and np.any(P[:, 9] != 0.0):
        # a braking slope of n(s) moves DP on the scale K / r just below s = 0, where the
        # shear displacement also changes fast: slips there, geometrically spaced
        near = -(P[:, 5] / r)[:, None] * BRAKING_NEAR_ZERO[None, :]
        near = np.clip(near, lo, min(hi, 0.0))
        grid = np.sort(np.concatenate([grid, near], axis=1), axis=1)
    if include is not None:
        extra = np.asarray(include, float).reshape(n, -1)
        extra = np.clip(np.where(np.isfinite(extra), extra, lo), lo, hi)
        grid = np.sort(np.concatenate([grid, extra], axis=1), axis=1)
    k = grid.shape[1]
    # a slip given twice (an included slip on the grid, e.g. a worst slip at an end) is
    # evaluated once: its columns copy the first (the same state, the same numbers)
    first = np.ones((n, k), bool)
    first[:, 1:] = grid[:, 1:] != grid[:, :-1]
    rows, cols = np.nonzero(first)
    f, f_s, f_ss = (np.zeros((n, k)) for _ in range(3))
    f[rows, cols], f_s[rows, cols], f_ss[rows, cols] = _derivatives(
        hr[rows], grid[rows, cols], r[rows], b[rows], P[rows], lo)
    evaluations = rows.size
    src = np.maximum.accumulate(np.where(first, np.arange(k), 0), axis=1)
    f, f_s, f_ss = (np.take_along_axis(x, src, axis=1) for x in (f, f_s, f_ss))
    best = f.max(axis=1)
    j = f.argmax(axis=1)
    arg = grid[np.arange(n), j]
    if threshold is None:
        thr = np.full(n, -np.inf)
        tol = (1e-12 * np.abs(f).max(axis=1) + 1e-15 if atol is None
               else np.broadcast_to(np.asarray(atol, float), (n,)).copy())
    else:
        thr = np.broadcast_to(np.asarray(threshold, float), (n,)).astype(float)
        tol = np.zeros(n)
    # the curvature bound of each problem's driving cells: its larger value at the two
    # ends of the driving part of the interval (see tracopt.limits.curvature); with a
    # slip-dependent exponent M(s) need not be largest at an end: the largest value on
    # PROBE_SLIPS slips of that part
    m_row = np.zeros(n)
    if hi > 0.0:
        n_slip = P.shape[-1] > 8 and bool(np.any(np.asarray(P)[..., 8] != 0.0))
        probe = (np.linspace(max(lo, 0.0), hi, PROBE_SLIPS) if n_slip
                 else np.array([max(lo, 0.0), hi]))
        m_all = slip_curvature_bound(hr[:, None], probe[None, :], r[:, None], b[:, None],
                                     P[:, None, :])
        m_row = cell_curvature_bound(m_all.max(axis=1), m_all.max(axis=1))
    # cells between consecutive grid slips (of positive width), as flat arrays
    wide = first[:, 1:].ravel()
    cp = np.repeat(np.arange(n), k - 1)[wide]
    ca, cb = grid[:, :-1].ravel()[wide], grid[:, 1:].ravel()[wide]
    fa, fb = f[:, :-1].ravel()[wide], f[:, 1:].ravel()[wide]
    sa, sb = f_s[:, :-1].ravel()[wide], f_s[:, 1:].ravel()[wide]
    qa, qb = f_ss[:, :-1].ravel()[wide], f_ss[:, 1:].ravel()[wide]
    has_thr = threshold is not None
    unresolved = np.zeros(n, bool)
    fields = ("cp", "ca", "cb", "fa", "fb", "sa", "sb", "qa", "qb")
    cells = dict(zip(fields, (cp, ca, cb, fa, fb, sa, sb, qa, qb)))
    for round_ in range(rounds + 1):
        cp = cells["cp"]
        level = np.maximum(thr, best + tol)
        done = (best >= thr) & has_thr  # a witness ends the search of its problem
        # braking cells have no derived bound: the larger second derivative at their ends
        sampled = SAFETY * np.maximum(np.maximum(cells["qa"], cells["qb"]), 0.0)
        M = np.where(cells["ca"] >= 0.0, m_row[cp], sampled)
        ra = _reach(cells["fa"], cells["sa"], M, level[cp])
        rb = _reach(cells["fb"], -cells["sb"], M, level[cp])
        keep = (ra + rb <= cells["cb"] - cells["ca"]) & ~done[cp] & ~unresolved[cp]
        counts = np.bincount(cp[keep], minlength=n)
        stop = (counts > MAX_CELLS) | ((counts > 0) & (round_ == rounds))
        unresolved |= stop
        keep &= ~stop[cp]
        cells = {key: val[keep] for key, val in cells.items()}
        ra, rb = ra[keep], rb[keep]
        if cells["cp"].size == 0:
            break
        cells, pts, vals = _refine(cells, ra, rb, hr, r, b, P, lo)
        evaluations += pts.size
        prob, pf = vals
        order = np.argsort(pf)  # ascending: the largest value per problem is written last
        better = pf[order] > best[prob[order]]
        w = prob[order][better]
        best[w], arg[w] = pf[order][better], pts[order][better]
    witness = (best >= thr) & has_thr
    proven = ~unresolved & ~witness & np.isfinite(best)  # NaN states prove nothing
    return SlipMaximum(best, arg, proven, witness, int(evaluations))


def _refine(cells, ra, rb, hr, r, b, P, lo):
    """Split the open cells at their :func:`_split_points`, evaluate the new points and
    return the new cells with (problem, DP) of the points."""
    cp, ca, cb = cells["cp"], cells["ca"], cells["cb"]
    pts, owner = _split_points(ca, cb, cells["fa"], cells["fb"], cells["sa"], cells["sb"],
                               cells["qa"], cells["qb"], ra, rb)
    prob = cp[owner]
    pf, ps, pss = _derivatives(hr[prob], pts, r[prob], b[prob], P[prob], lo)
    # the new cells: the boundaries of each open cell, sorted, taken pairwise
    m = ca.size
    own = np.concatenate([np.arange(m), owner, np.arange(m)])
    pos = np.concatenate([ca, pts, cb])
    val = np.concatenate([cells["fa"], pf, cells["fb"]])
    slo = np.concatenate([cells["sa"], ps, cells["sb"]])
    cur = np.concatenate([cells["qa"], pss, cells["qb"]])
    order = np.lexsort((pos, own))
    own, pos, val, slo, cur = own[order], pos[order], val[order], slo[order], cur[order]
    pair = own[:-1] == own[1:]
    new = {"cp": cp[own[:-1][pair]], "ca": pos[:-1][pair], "cb": pos[1:][pair],
           "fa": val[:-1][pair], "fb": val[1:][pair], "sa": slo[:-1][pair],
           "sb": slo[1:][pair], "qa": cur[:-1][pair], "qb": cur[1:][pair]}
    return new, pts, (prob, pf)


#: A cell is split past the edge of its uncovered part next to its better end, at this
#: multiple of that end's reach: near a worst slip in a certificate, where DP is ~ -tol
#: |dDP/dh| and falls away quadratically, a point at 1.7 times the reach still covers
#: back to the edge under the curvature bound and reaches farther ahead (interior worst
#: slips of the 40^3 benchmark surface: 14.4 evaluations a certificate instead of 15.9;
#: from 2.0 on gaps are left and it costs more again).
OVERSHOOT = 1.7


def _split_points(ca, cb, fa, fb, sa, sb, qa, qb, ra, rb):
    """Points at which to split the open cells, and the cell each belongs to.

    A cell whose end slopes show an interior maximum (DP'(a) > 0 > DP'(b)) is split at
    the zero of DP' (kept inside the uncovered part): the Newton point from its better
    end where d2DP/ds2 was evaluated (braking slips), else the zero of the secant of
    DP' between the ends;
    any other cell at the edge of its uncovered part [a + reach_a, b - reach_b] next to
    its better end (the end whose bound is the weakest: next to a worst slip, where DP
    is within tol |dDP/dh| of 0 in a certificate, the reaches grow geometrically from
    there), placed :data:`OVERSHOOT` times that end's reach from it, and also at its
    middle when that part is more than half the cell. The other edge would mostly be
    covered by the new point's reach: splitting at one edge a round takes more rounds
    but fewer evaluations (8.5 instead of 11.2 a point for the certificates of the 40^3
    benchmark surface).
    """
    ga, gb = ca + ra, cb - rb
    width = cb - ca
    inner = np.maximum(gb - ga, 0.0)
    bracket = (sa > 0) & (sb < 0)
    with np.errstate(divide="ignore", invalid="ignore"):
        na = np.where(qa < 0, ca - sa / qa, np.nan)
        nb = np.where(qb < 0, cb - sb / qb, np.nan)
        cross = (fb - fa + sa * ca - sb * cb) / (sa - sb)  # where the tangents meet
        secant = ca + sa * (cb - ca) / (sa - sb)  # the zero of DP' interpolated
    newton = np.where(fa >= fb, na, nb)
    newton = np.where(np.isfinite(newton), newton, secant)
    newton = np.where(np.isfinite(newton), newton, cross)
    newton = np.where(np.isfinite(newton), newton, 0.5 * (ga + gb))
    pad = 1e-3 * inner
    newton = np.clip(newton, ga + pad, gb - pad)
    idx = np.arange(ca.size)
    # past the edge by OVERSHOOT times the better end's reach (at most to the middle of
    # the uncovered part): the new point's bound also reaches back over the gap left
    mid = 0.5 * (ga + gb)
    edge = np.where(fa >= fb, np.minimum(ca + OVERSHOOT * ra, mid),
                    np.maximum(cb - OVERSHOOT * rb, mid))
    edge = np.where(inner > 0, edge, np.where(fa >= fb, ga, gb))
    pts = [newton[bracket], edge[~bracket]]
    owner = [idx[bracket], idx[~bracket]]
    wide = ~bracket & (inner > 0.5 * width)
    pts.append(0.5 * (ga + gb)[wide])
    owner.append(idx[wide])
    pts, owner = np.concatenate(pts), np.concatenate(owner)
    # edge points that coincide with the cell's ends add nothing
    inside = (pts > ca[owner]) & (pts < cb[owner])
    pts, owner = pts[inside], owner[inside]
    if pts.size == 0 or np.bincount(owner, minlength=ca.size).min() == 0:
        lonely = np.setdiff1d(idx, owner)  # at least one point per open cell
        pts = np.concatenate([pts, 0.5 * (ca + cb)[lonely]])
        owner = np.concatenate([owner, lonely])
    return pts, owner


def _derivatives(hr, s, r, b, P, lo):
    """DP, dDP/ds, d2DP/ds2 on the accurate model, flat arrays.

    d2DP/ds2 is needed only where the sampled curvature of braking cells uses it (s <= 0
    in an interval with braking slips); elsewhere it is NaN and DP with its gradient,
    a third of the cost, is evaluated.
    """
    f, f_s, f_ss = np.empty(s.size), np.empty(s.size), np.full(s.size, np.nan)
    need = s <= 0.0 if lo < 0.0 else np.zeros(s.size, bool)
    k = np.flatnonzero(~need)
    if k.size:
        f[k], _, f_s[k] = drawbar_pull_gradient(hr[k], s[k], r[k], b[k], P[k])
    k = np.flatnonzero(need)
    if k.size:
        f[k], f_s[k], f_ss[k] = drawbar_pull_slip_derivatives(hr[k], s[k], r[k], b[k], P[k])
    return f, f_s, f_ss


def max_over_slip(hr, lo, hi, r, b, P, points: int = GRID_SLIPS, include=None):
    """max over s in [lo, hi] of DP(h/r, s) per problem: (maximum, argmax), to 1e-12.

    The value of :func:`maximise_over_slip` without a threshold; one slip (lo == hi)
    is evaluated directly.

    Examples
    --------
    >>> import tracopt
    >>> soil = tracopt.soils.get("dry-sand")
    >>> dp, s = max_over_slip([0.3, 0.6], 0.0, 1.0, 0.1, 0.1, soil.parameter_vector())
    >>> bool(dp[0] > 0 > dp[1])
    True
    """
    hr = np.atleast_1d(np.asarray(hr, float))
    if lo == hi:
        n = hr.size
        s = np.full(n, lo)
        dp = drawbar_pull_derivatives(hr, s, expand(r, n), expand(b, n),
                                      np.broadcast_to(np.asarray(P, float), (n, np.shape(P)[-1])))[0]
        return dp, s
    res = maximise_over_slip(hr, lo, hi, r, b, P, points=points, include=include)
    return res.value, res.slip
