"""Solving batches of surface points: the full method and the neighbour start.

The methods of :mod:`tracopt.limits.surface` (its module notes describe them) on
arrays of N problems (radius, width, soil rows): :func:`solve_points` by the coarse
scan, bisection and certificate, then IPOPT for the rest; :func:`solve_lines` for whole
lines of a grid, started from solved neighbours.
"""

from __future__ import annotations

import time

import numpy as np

from ..model.contact import SCAN_QUADRATURE
from ..model.soil import Soil
from ..model.wheel import Wheel
from ..numeric.engine import evaluate
from .certify import confirm_no_limit, confirm_no_traction, settle
from .curvature import cell_curvature_bound, slip_curvature_bound
from .result import MAX_RATIO, TractiveLimitError
from .scan import drawbar_pull
from .slip import _reach, slip_grid
from .tractive import tractive_limit

#: The coarse rows of a neighbour start begin at the cell of (prediction - this margin).
NEIGHBOUR_MARGIN = 0.02


def solve_points(r, b, P, lo, hi, scan_slips, soil, t):
    """The full method on a batch, then IPOPT for its "retry" points."""
    hr, s, st, tt = _solve_chunk(r, b, P, lo, hi, scan_slips)
    for key, val in tt.items():
        t[key] += val
    ipopt = np.zeros(r.size, bool)
    for k in np.flatnonzero(st == "retry"):  # IPOPT multi-start for the rest
        ipopt[k] = True
        t4 = time.perf_counter()
        try:
            res = tractive_limit(Wheel(float(r[k]), float(b[k])), Soil.from_vector(P[k], name=soil.name),
                                 (lo, hi) if lo != hi else lo)
            hr[k], s[k], st[k] = res.sinkage_ratio, res.slip, res.status
        except TractiveLimitError as exc:
            st[k] = exc.status
        t["fallback"] += time.perf_counter() - t4
    return hr, s, st, ipopt


#: Sinkage ratios of the coarse scan of surfaces, refined by bisection.
COARSE_RATIOS = np.array([0.002, 0.02, 0.06, 0.12, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9,
                          0.96, MAX_RATIO])
BISECTIONS = 3


def _solve_chunk(r, b, P, lo, hi, scan_slips):
    """Vectorised limits of a batch: scan, bisection, polish and certificate, statuses.

    Returns (h/r, worst slip, status, timings); status "retry" marks the points to be
    solved again by the IPOPT multi-start.
    """
    t0 = time.perf_counter()
    slips = slip_grid(lo, hi, scan_slips)
    m, status, row_m = last_nonnegative_row(r, b, P, slips, lo, hi)
    st = status.astype(object)
    hr = np.full(r.size, np.nan)
    s = np.full(r.size, np.nan)
    idx = np.flatnonzero(status == "ok")
    t = {"scan": 0.0, "settle": 0.0, "status": 0.0}
    t1 = t0
    if idx.size:
        mi = m[idx]
        a_lo, a_hi = COARSE_RATIOS[mi], COARSE_RATIOS[mi + 1]
        s0 = slips[np.argmax(row_m[idx], axis=1)]
        ri, bi, Pi = r[idx], b[idx], P[idx]
        for _ in range(BISECTIONS):  # narrow the bracket of max_s DP >= 0
            mid = 0.5 * (a_lo + a_hi)
            vals = (
                drawbar_pull(mid[:, None], slips[None, :], ri[:, None], bi[:, None],
                             Pi[:, None, :], SCAN_QUADRATURE))
            pos = vals.max(axis=1) >= 0
            s0 = np.where(pos, slips[np.argmax(vals, axis=1)], s0)
            a_lo, a_hi = np.where(pos, mid, a_lo), np.where(pos, a_hi, mid)
        t1 = time.perf_counter()
        # the coarse scan may misplace the sign change slightly: allow the next cell
        upper = np.minimum(a_hi + (a_hi - a_lo), MAX_RATIO)
        hr_p, s_p, good, _ = settle(a_lo, s0, lo, hi, ri, bi, Pi, np.zeros_like(a_lo), upper)
        hr[idx[good]], s[idx[good]], st[idx[good]] = hr_p[good], s_p[good], "optimal"
        st[idx[~good]] = "retry"
    t2 = time.perf_counter()
    # "no-limit" and "no-traction" of the coarse scan, confirmed on the accurate model
    for name, confirm in (("no-limit", confirm_no_limit), ("no-traction", confirm_no_traction)):
        k = np.flatnonzero(status == name)
        if k.size:
            yes = confirm(lo, hi, r[k], b[k], P[k])[0]
            st[k] = np.where(yes, name, "retry")
    t3 = time.perf_counter()
    t = {"scan": t1 - t0, "settle": t2 - t1, "status": t3 - t2}
    return hr, s, st, t


def proven_negative(hr, r, b, P, lo, hi):
    """Where DP(h/r, s) < 0 at every slip of [lo, hi] on the scans' model
    (:data:`tracopt.model.contact.SCAN_QUADRATURE`) is proven by the curvature bound:
    DP <= DP(hi) + DP'(hi)(s - hi) + M (s - hi)^2 / 2 (M of
    :mod:`tracopt.limits.curvature` at the two ends, times its SAFETY, as in the branch and
    bound over slip) stays below 0 over the interval, or with the same bound from lo it
    covers the rest. A row of the coarse scan proven so is negative at its scan slips
    too; False (not proven) decides nothing.

    Only for driving intervals (0 <= lo < hi) and a constant sinkage exponent; False
    elsewhere. DP and dDP/ds at hi for every problem, at lo only where hi alone does
    not suffice (~20 % of the rows above a limit on the 40^3 benchmark surface; 4 % are
    not proven).
    """
    n = np.size(hr)
    out = np.zeros(n, bool)
    if n == 0 or not 0.0 <= lo < hi or (P.shape[-1] > 8 and np.any(P[:, 8] != 0.0)):
        return out
    m = cell_curvature_bound(slip_curvature_bound(hr, lo, r, b, P),
                             slip_curvature_bound(hr, hi, r, b, P))
    f1, _, d1 = evaluate("dp_gradient", hr * r, hi, r, b, P, SCAN_QUADRATURE)
    reach = _reach(f1, -d1, m, 0.0)
    out = reach > hi - lo
    k = np.flatnonzero(~out & (f1 < 0))
    if k.size:
        f0, _, d0 = evaluate("dp_gradient", hr[k] * r[k], lo, r[k], b[k], P[k],
                             SCAN_QUADRATURE)
        out[k] = (f0 < 0) & (_reach(f0, d0, m[k], 0.0) + reach[k] > hi - lo)
    return out


def _row_values(hr, r, b, P, slips, lo, hi, prove):
    """DP of the coarse rows ``hr`` (one a problem) at the scan slips, NaN where
    :func:`proven_negative` proved a row negative (tried where ``prove``)."""
    vals = np.full((np.size(hr), slips.size), np.nan)
    proven = np.zeros(np.size(hr), bool)
    k = np.flatnonzero(prove)
    if k.size:
        proven[k] = proven_negative(hr[k], r[k], b[k], P[k], lo, hi)
    k = np.flatnonzero(~proven)
    if k.size:
        vals[k] = drawbar_pull(hr[k][:, None], slips[None, :], r[k][:, None], b[k][:, None],
                               P[k][:, None, :], SCAN_QUADRATURE)
    return vals


#: Coarse rows evaluated a round by :func:`last_nonnegative_row`, from the top.
ROWS_A_ROUND = 3


def last_nonnegative_row(r, b, P, slips, lo, hi):
    """The bracket of the coarse scan of N problems: the index m of the last coarse
    ratio with max_s DP >= 0 (cheap quadrature), the status ("ok", "no-limit",
    "no-traction") and DP at the slips of row m (NaN where there is none).

    The same m and statuses as :func:`tracopt.limits.scan.bracket` of the whole scan:
    the rows are evaluated from the top, :data:`ROWS_A_ROUND` a round, and a problem
    stops at its first nonnegative row (the rows below the last nonnegative one cannot
    change it); a problem without traction evaluates every row. A row that
    :func:`proven_negative` proves negative at every slip is not evaluated at the scan
    slips (over [lo, hi]).
    """
    n, last = r.size, COARSE_RATIOS.size - 1
    m = np.full(n, -1)
    row_m = np.full((n, slips.size), np.nan)
    todo = np.arange(n)
    top = last + 1
    while top > 0 and todo.size:
        rows = np.arange(max(top - ROWS_A_ROUND, 0), top)
        pt = np.repeat(todo, rows.size)
        vals = _row_values(np.tile(COARSE_RATIOS[rows], todo.size), r[pt], b[pt], P[pt],
                           slips, lo, hi, np.ones(pt.size, bool))
        vals = vals.reshape(todo.size, rows.size, slips.size)
        nonneg = vals.max(axis=-1) >= 0  # (points, rows); NaN (proven < 0) is not
        has = nonneg.any(axis=1)
        j = rows.size - 1 - np.argmax(nonneg[:, ::-1], axis=1)  # the highest nonneg row
        hit = np.flatnonzero(has)
        m[todo[hit]] = rows[j[hit]]
        row_m[todo[hit]] = vals[hit, j[hit], :]
        todo = todo[~has]
        top = rows[0]
    status = np.where(m < 0, "no-traction", np.where(m == last, "no-limit", "ok"))
    return m, status, row_m


#: Points of a line solved by the full method before the neighbour start: every
#: :data:`STRIDE`-th and the last; the others are solved in log2(STRIDE) rounds, each
#: from the two solved points around it, all lines of a chunk in one batch a round.
STRIDE = 8


def line_rounds(line: int) -> list:
    """The points of a line of ``line`` points in the order they are solved:
    ``[(points, left, right), ...]``, ``points`` of the first entry solved by the full
    method (left and right None), the others from their solved neighbours ``left`` and
    ``right`` (indices along the line).

    Examples
    --------
    >>> [r[0].tolist() for r in line_rounds(7)]
    [[0, 6], [4], [2], [1, 3, 5]]
    >>> line_rounds(7)[1][1].tolist(), line_rounds(7)[1][2].tolist()
    ([0], [6])
    """
    solved = np.zeros(line, bool)
    first = np.union1d(np.arange(0, line, STRIDE), [line - 1])
    solved[first] = True
    out = [(first, None, None)]
    d = STRIDE // 2
    while d >= 1:
        pts = np.array([i for i in range(d, line, 2 * d) if not solved[i]], int)
        if pts.size:
            done = np.flatnonzero(solved)
            right = done[np.searchsorted(done, pts)]
            out.append((pts, pts - d, right))
            solved[pts] = True
        d //= 2
    return out


def solve_lines(r, b, P, axis, lo, hi, scan_slips, soil, t):
    """Limits of whole lines along the last axis (values ``axis``, C order): every
    :data:`STRIDE`-th point and the last by :func:`solve_points`, the others from their
    solved neighbours (module notes), and every point the neighbour start gives up on
    by :func:`solve_points` again."""
    line = len(axis)
    ids = np.arange(r.size).reshape(-1, line)
    x = np.asarray(axis, float)
    hr, s = np.full(r.size, np.nan), np.full(r.size, np.nan)
    st = np.empty(r.size, dtype=object)
    ipopt = np.zeros(r.size, bool)

    def full(k):
        hr[k], s[k], st[k], ipopt[k] = solve_points(r[k], b[k], P[k], lo, hi, scan_slips,
                                                     soil, t)

    rounds = line_rounds(line)
    full(ids[:, rounds[0][0]].ravel())
    for pts, left, right in rounds[1:]:
        cur, li, ri = (ids[:, q].ravel() for q in (pts, left, right))
        w = np.broadcast_to((x[pts] - x[left]) / (x[right] - x[left]), ids[:, pts].shape).ravel()
        opt_l, opt_r = st[li] == "optimal", st[ri] == "optimal"
        nol_l, nol_r = st[li] == "no-limit", st[ri] == "no-limit"
        ok = (opt_l | nol_l) & (opt_r | nol_r)
        # linear interpolation between two optimal neighbours, else the optimal one's
        # values, else (both "no-limit") h/r = 0.995 and no slip
        pred = np.where(opt_l & opt_r, hr[li] + w * (hr[ri] - hr[li]),
                        np.where(opt_l, hr[li], np.where(opt_r, hr[ri], MAX_RATIO)))
        s_pred = np.where(opt_l & opt_r, s[li] + w * (s[ri] - s[li]),
                          np.where(opt_l, s[li], np.where(opt_r, s[ri], np.nan)))
        rest = cur[~ok]
        if ok.any():
            c = cur[ok]
            hr[c], s[c], st[c] = _neighbour_step(r[c], b[c], P[c], pred[ok], s_pred[ok], lo, hi,
                                                 scan_slips, t)
            rest = np.concatenate([rest, c[st[c] == "full"]])
        if rest.size:
            full(np.sort(rest))
    return hr, s, st, ipopt


def _neighbour_rows(r, b, P, hr_pred, s_pred, lo, hi, slips, m_lo, pt, row):
    """The last coarse row with max_s DP >= 0 of each of N points among its rows ``row``
    (of point ``pt``, from m_lo up to the top), and DP at the scan slips of the rows
    evaluated there (NaN elsewhere); m = -1 where none is nonnegative.

    The same m as evaluating every row at every scan slip: the rows from the
    prediction's cell m_p up are decided first, those above m_p by
    :func:`proven_negative` where it proves them negative, the row m_p by DP at the scan
    slip nearest the predicted worst slip where that is >= 0 (the row is then nonnegative
    without its other slips), every other row at its scan slips; the rows below m_p
    (down to m_lo) only for the points where none of those is nonnegative (below the
    last nonnegative row, a row cannot change it). Row m is evaluated at every scan slip
    unless the predicted slip decided it.
    """
    n, last = r.size, COARSE_RATIOS.size - 1
    # NaN prediction: searchsorted gives the end, m_p = last (every row below it later)
    m_p = np.clip(np.searchsorted(COARSE_RATIOS, hr_pred, side="right") - 1, m_lo, last)
    vals = np.full((pt.size, slips.size), np.nan)
    nonneg = np.zeros(pt.size, bool)
    probe = np.flatnonzero((row == m_p[pt]) & np.isfinite(s_pred[pt]))
    if probe.size:
        q = pt[probe]
        j = np.abs(slips[None, :] - s_pred[q][:, None]).argmin(axis=1)
        one = drawbar_pull(COARSE_RATIOS[row[probe]][:, None], slips[j][:, None],
                           r[q][:, None], b[q][:, None], P[q][:, None, :],
                           SCAN_QUADRATURE)[:, 0]
        nonneg[probe] = one >= 0
    first = np.flatnonzero((row >= m_p[pt]) & ~nonneg)
    vals[first] = _row_values(COARSE_RATIOS[row[first]], r[pt[first]], b[pt[first]],
                              P[pt[first]], slips, lo, hi, row[first] > m_p[pt[first]])
    nonneg[first] = vals[first].max(axis=1) >= 0  # NaN (proven < 0) is not
    m = np.full(n, -1)
    np.maximum.at(m, pt[nonneg], row[nonneg])  # the last coarse ratio with max_s DP >= 0
    below = np.flatnonzero((row < m_p[pt]) & (m[pt] < 0))
    if below.size:
        q = pt[below]
        vals[below] = drawbar_pull(COARSE_RATIOS[row[below]][:, None], slips[None, :],
                                   r[q][:, None], b[q][:, None], P[q][:, None, :],
                                   SCAN_QUADRATURE)
        hit = vals[below].max(axis=1) >= 0
        np.maximum.at(m, q[hit], row[below][hit])
    return m, vals


def _neighbour_step(r, b, P, hr_pred, s_pred, lo, hi, scan_slips, t):
    """One point of each of N lines from a prediction: (h/r, slip, status), status
    "optimal", "no-limit" (confirmed) or "full" where the full method must decide."""
    t0 = time.perf_counter()
    n, last = r.size, COARSE_RATIOS.size - 1
    slips = slip_grid(lo, hi, scan_slips)
    m_lo = np.clip(np.searchsorted(COARSE_RATIOS, hr_pred - NEIGHBOUR_MARGIN, side="right") - 1,
                   0, last)
    m_lo = np.where(np.isfinite(hr_pred), m_lo, 0)
    counts = last + 1 - m_lo
    pt = np.repeat(np.arange(n), counts)
    first = np.concatenate([[0], np.cumsum(counts)[:-1]])
    row = m_lo[pt] + (np.arange(pt.size) - first[pt])
    m, vals = _neighbour_rows(r, b, P, hr_pred, s_pred, lo, hi, slips, m_lo, pt, row)
    st = np.full(n, "full", dtype=object)
    hr, s = np.full(n, np.nan), np.full(n, np.nan)
    t1 = time.perf_counter()
    t["scan"] += t1 - t0
    k = np.flatnonzero(m == last)  # "no-limit", confirmed on the accurate model
    if k.size:
        yes = confirm_no_limit(lo, hi, r[k], b[k], P[k])[0]
        st[k[yes]] = "no-limit"
    t2 = time.perf_counter()
    t["status"] += t2 - t1
    idx = np.flatnonzero((m >= 0) & (m < last))
    if idx.size == 0:
        return hr, s, st
    mi = m[idx]
    a_lo, a_hi = COARSE_RATIOS[mi], COARSE_RATIOS[mi + 1]
    s0 = np.clip(s_pred[idx], lo, hi)
    nos = np.flatnonzero(~np.isfinite(s0))  # after a no-limit neighbour: row m's best slip
    if nos.size:
        at_m = first[idx[nos]] + (mi[nos] - m_lo[idx[nos]])
        s0[nos] = slips[np.argmax(vals[at_m], axis=1)]
    # the polish from the prediction; the same safeguards and certificate as the full
    # method (whose bisected bracket ends at most 1/8 of the cell below the cell's top)
    upper = np.minimum(a_hi + (a_hi - a_lo) / 8, MAX_RATIO)
    hr0 = np.clip(hr_pred[idx], a_lo, a_hi)
    hr_p, s_p, good, _ = settle(hr0, s0, lo, hi, r[idx], b[idx], P[idx], np.zeros_like(a_lo),
                                upper)
    hr[idx[good]], s[idx[good]], st[idx[good]] = hr_p[good], s_p[good], "optimal"
    t["settle"] += time.perf_counter() - t2
    return hr, s, st
