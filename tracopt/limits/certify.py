"""The certificate of a tractive limit, written once for single limits and surfaces.

A limit h* over the slip interval [lo, hi] (one slip when lo == hi) is certified on
the accurate model when

* above: DP(h* + tol, s) < 0 for every slip of the interval, proven by the branch and
  bound of :func:`tracopt.limits.slip.maximise_over_slip` with threshold 0 (started
  from the ends of the interval, s = 0 inside it and the worst slip,
  :data:`CERTIFY_SLIPS`);
* below: DP(h* - tol, s*) >= 0 at the reported worst slip s*, a witness.

Between them max_s DP changes sign within tol of h*. That it does not become positive
again at a larger h/r is what the bracketing scan of each solver checks (see
docs/limits.md: max_s DP was found unimodal in h/r on random wheels and soils).

"no-limit" and "no-traction" are reported only when confirmed here on the accurate
model: "no-limit" by a witness DP >= 0 at h/r = :data:`MAX_RATIO`; "no-traction" by a
search of max_s DP over h/r in [:data:`MIN_RATIO`, :data:`MAX_RATIO`] that finds it
negative everywhere.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .result import MAX_RATIO, MIN_RATIO, TOLERANCE
from .scan import (
    SCAN_RATIOS,
    drawbar_pull,
    drawbar_pull_gradient,
    drawbar_pull_kkt,
    expand,
)
from .slip import BRAKING_ZERO, maximise_over_slip

#: Sinkage ratios below the scans' smallest, searched before "no-traction" is reported.
LOW_RATIOS = np.geomspace(MIN_RATIO, SCAN_RATIOS[0], 13)[:-1]

#: Golden-section steps of the search in h/r that confirms "no-traction".
GOLDEN_STEPS = 40

#: Slips of the starting grid of the certificate's branch and bound over the driving part
#: of the interval: its ends (and s = 0 inside it); the worst slip s* is added. The
#: proof does not rest on the grid (every cell is covered by the curvature bound of
#: :mod:`tracopt.limits.curvature` or split), so it only sets the cost: at h* + tol DP is
#: ~ -tol |dDP/dh| at s* and falls away from it, and the search spends its evaluations
#: around s*, not on a grid elsewhere (on the 40^3 benchmark surface 11.3 evaluations a
#: point from this grid against 16.0 from 9 slips). Braking slips keep their grid
#: (:data:`tracopt.limits.slip.BRAKING_SPACING`), which has no derived bound.
CERTIFY_SLIPS = 2

#: Restarts of the polish from a witness that the certificate found above a limit.
RESTARTS = 3


def polish(hr, s, lo, hi, r, b, P, hr_lo, hr_hi, iterations=40):
    """Newton's method on the KKT conditions of max h/r s.t. DP >= 0, lo <= s <= hi.

    At the limit DP(h, s*) = 0 and either dDP/ds = 0 (interior worst slip) or s* is a
    bound with dDP/ds pointing out of the interval. Vectorised over N problems; the
    sinkage ratio is kept in [hr_lo, hr_hi]. Returns (hr, s, converged).

    A problem at one slip, or at an end of its interval, needs only DP and its gradient
    for its step in h (a third of the cost of the second derivatives); the second
    derivatives are evaluated only where dDP/ds points into the interval there.
    """
    hr, s = np.array(hr, float), np.array(s, float)
    n = hr.size
    r, b, P = expand(r, n), expand(b, n), expand(P, n)
    hr_lo, hr_hi = np.array(hr_lo, float), np.array(hr_hi, float)
    fixed = lo == hi
    converged = np.zeros(n, bool)
    last = np.full(n, np.nan)  # the previous Newton step in h/r (NaN: none)
    for _ in range(iterations):
        act = ~converged
        if not act.any():
            break
        i = np.flatnonzero(act)
        dp, d_h, d_s, d_hs, d_ss = _kkt_derivatives(hr[i], s[i], lo, hi, r[i], b[i], P[i])
        # keep the bracket: DP >= 0 below the limit (max_s DP >= DP(h, s) at any slip);
        # DP < 0 puts h above it only at one slip or at an end of the interval where
        # dDP/ds points out of it: at a slip still moving inwards DP < 0 says nothing
        # (a prediction's slip 0.93 with DP < 0 at h/r 0.4 capped a limit at slip 1
        # above 0.4 there, and its polish ran 40 bisections into the cap)
        settled = (np.ones(i.size, bool) if fixed else
                   ((s[i] <= lo + 1e-10) & (d_s <= 0)) | ((s[i] >= hi - 1e-10) & (d_s >= 0)))
        hr_lo[i] = np.where(dp >= 0, np.maximum(hr_lo[i], hr[i]), hr_lo[i])
        hr_hi[i] = np.where((dp < 0) & settled, np.minimum(hr_hi[i], hr[i]), hr_hi[i])
        with np.errstate(divide="ignore", invalid="ignore"):
            dh_1d = -dp / d_h  # Newton on DP(h, s) = 0 at fixed s
        if fixed:
            dh, ds = dh_1d, np.zeros(i.size)
        else:
            s_i = s[i]
            at_lo = (s_i <= lo + 1e-10) & (d_s <= 0)
            at_hi = (s_i >= hi - 1e-10) & (d_s >= 0)
            bound = at_lo | at_hi
            det = d_h * d_ss - d_s * d_hs
            with np.errstate(divide="ignore", invalid="ignore"):
                dh_int = (-dp * d_ss + d_s * d_s) / det
                ds_int = (-d_h * d_s + d_hs * dp) / det
            # the 2x2 KKT Newton step, only towards a maximum in s (d_ss < 0) and only
            # while it stays inside the interval; otherwise the bound becomes active
            interior = ~bound & (d_ss < 0) & np.isfinite(dh_int) & np.isfinite(ds_int)
            leaves = interior & ((s_i + ds_int < lo) | (s_i + ds_int > hi))
            interior &= ~leaves
            climb = np.where(d_ss < 0, -d_s / np.where(d_ss < 0, d_ss, -1.0),
                             np.sign(d_s) * 0.05)
            dh = np.where(interior, dh_int, dh_1d)
            ds = np.where(interior, ds_int, np.where(bound, 0.0, climb))
            s[i] = np.where(at_lo, lo, np.where(at_hi, hi, s_i))
        new_hr = hr[i] + np.nan_to_num(dh)
        # a step onto an end of the bracket is kept: at a root DP is within rounding of
        # 0 and the end was set from this very point (a step of ~1e-19 rounds to it);
        # sending such a point to the midpoint restarted a bisection from there
        outside = (new_hr < hr_lo[i]) | (new_hr > hr_hi[i]) | ~np.isfinite(new_hr)
        new_hr = np.where(outside, 0.5 * (hr_lo[i] + hr_hi[i]), new_hr)
        new_s = np.clip(s[i] + np.nan_to_num(ds), lo, hi)
        # at an interior worst slip, dDP/ds = 0: an error ds in s moves h/r by only
        # O(ds^2), so 1e-7 in s is ample for 1e-13 in h/r
        step = np.abs(new_hr - hr[i])
        done = (step <= 1e-12) & (np.abs(new_s - s[i]) <= 1e-7)
        # quadratic convergence (a Newton step after a Newton step, the second at most
        # 1e-6): the next step, ~ step^2 / last^2 * step, is below 1e-14; it need not be
        # evaluated (the certificate checks the result either way)
        with np.errstate(divide="ignore", invalid="ignore"):
            quad = (step <= 1e-6) & (step * step * step <= 1e-14 * last[i] * last[i])
        done |= quad & ~outside & (np.abs(new_s - s[i]) <= 1e-7)
        done |= (hr_hi[i] - hr_lo[i] <= 1e-13)
        last[i] = np.where(outside, np.nan, step)
        hr[i], s[i] = new_hr, new_s
        converged[i[done]] = True
    return hr, s, converged


def _kkt_derivatives(hr, s, lo, hi, r, b, P):
    """DP, dDP/dh, dDP/ds, d2DP/dh ds, d2DP/ds2 for the polish; the second derivatives
    NaN (not evaluated) where the step is in h alone: one slip, or a slip at an end of the
    interval with dDP/ds pointing out of it (the rule of :func:`polish`).

    On an interval [lo, 0] the end s = 0 is evaluated just below it
    (:data:`tracopt.limits.slip.BRAKING_ZERO`): DP is continuous there but its slope has
    a kink, and the driving side's slope (s = 0 is a driving state) pointed the polish
    back into the interval at a limit on that end, so that it went between s = 0 and
    s = -1 until its iterations ran out."""
    n = hr.size
    if lo < 0.0 and hi == 0.0:  # the braking side of s = 0: its one-sided slopes at s = 0
        s = np.where(s >= 0.0, BRAKING_ZERO, s)
    dp, d_h, d_s = np.empty(n), np.empty(n), np.empty(n)
    d_hs, d_ss = np.full(n, np.nan), np.full(n, np.nan)
    end = (np.ones(n, bool) if lo == hi
           else (s <= lo + 1e-10) | (s >= hi - 1e-10))
    k = np.flatnonzero(end)
    if k.size:
        dp[k], d_h[k], d_s[k] = drawbar_pull_gradient(hr[k], s[k], r[k], b[k], P[k])
    if lo != hi:  # at an end with dDP/ds pointing inwards: the full KKT step
        inward = end & ~(((s <= lo + 1e-10) & (d_s <= 0)) | ((s >= hi - 1e-10) & (d_s >= 0)))
        k = np.flatnonzero(~end | inward)
        if k.size:
            dp[k], d_h[k], d_s[k], d_hs[k], d_ss[k] = drawbar_pull_kkt(
                hr[k], s[k], r[k], b[k], P[k])
    return dp, d_h, d_s, d_hs, d_ss


@dataclass(frozen=True)
class Certificate:
    """The certificate of N limits (see the module notes), elementwise.

    Attributes
    ----------
    ok : ndarray of bool
        Both sides hold.
    max_dp_above : ndarray [N]
        The largest DP found at h* + tol (a witness if >= 0).
    slip_above : ndarray
        Where it was found.
    proven_above : ndarray of bool
        DP < 0 at h* + tol proven for every slip.
    dp_below : ndarray [N]
        DP(h* - tol, s*).
    evaluations : int
    """

    ok: np.ndarray
    max_dp_above: np.ndarray
    slip_above: np.ndarray
    proven_above: np.ndarray
    dp_below: np.ndarray
    evaluations: int

    def details(self, k: int = 0) -> dict:
        """The certificate of problem ``k`` as plain numbers (for ``details``)."""
        return {"max_dp_above": float(self.max_dp_above[k]),
                "slip_above": float(self.slip_above[k]),
                "proven_above": bool(self.proven_above[k]),
                "dp_below": float(self.dp_below[k]), "max_dp_below": float(self.dp_below[k])}


def certify(hr, s, lo, hi, r, b, P, tol=TOLERANCE) -> Certificate:
    """Certify N limits h* with worst slips s* (module notes).

    Examples
    --------
    >>> import tracopt
    >>> soil, wheel = tracopt.soils.get("dry-sand"), tracopt.Wheel(0.1, 0.1)
    >>> lim = tracopt.tractive_limit(wheel, soil, 1.0)
    >>> cert = certify([lim.sinkage_ratio], [1.0], 1.0, 1.0, 0.1, 0.1,
    ...                soil.parameter_vector())
    >>> bool(cert.ok[0]), bool(cert.max_dp_above[0] < 0 <= cert.dp_below[0])
    (True, True)
    """
    hr, s = np.atleast_1d(np.asarray(hr, float)), np.atleast_1d(np.asarray(s, float))
    n = hr.size
    r, b, P = expand(r, n), expand(b, n), np.broadcast_to(np.asarray(P, float), (n, np.shape(P)[-1]))
    below = drawbar_pull(hr - tol, s, r, b, P)
    if lo == hi:
        above = drawbar_pull(hr + tol, s, r, b, P)
        proven, slip_above, evals = above < 0, s.copy(), 2 * n
    else:
        res = maximise_over_slip(hr + tol, lo, hi, r, b, P, threshold=np.zeros(n), include=s,
                                 points=CERTIFY_SLIPS)
        above, proven, slip_above, evals = res.value, res.proven, res.slip, res.evaluations + n
    ok = proven & (below >= 0) & np.isfinite(hr)
    return Certificate(ok, above, slip_above, proven, below, evals)


def settle(hr, s, lo, hi, r, b, P, hr_lo, hr_hi, restarts: int = RESTARTS):
    """Polish and certify N limits; restart from a witness found above a limit.

    A witness above h* (a slip where DP(h* + tol) >= 0: a limit of another slip basin)
    starts the polish again from there, with h* + tol as the lower end of its bracket.

    Returns (hr, s, ok, certificate) with the last certificate of each problem.
    """
    hr, s = np.array(hr, float), np.array(s, float)
    n = hr.size
    r, b, P = expand(r, n), expand(b, n), np.broadcast_to(np.asarray(P, float), (n, np.shape(P)[-1]))
    hr_lo, hr_hi = np.array(hr_lo, float), np.array(hr_hi, float)
    ok = np.zeros(n, bool)
    out_hr, out_s = np.full(n, np.nan), np.full(n, np.nan)
    cert_parts = {}
    todo = np.arange(n)
    for attempt in range(restarts + 1):
        hr_p, s_p, conv = polish(hr[todo], s[todo], lo, hi, r[todo], b[todo], P[todo],
                                 hr_lo[todo], hr_hi[todo])
        cert = certify(hr_p, s_p, lo, hi, r[todo], b[todo], P[todo])
        good = conv & cert.ok
        out_hr[todo], out_s[todo], ok[todo] = hr_p, s_p, good
        for key in ("max_dp_above", "slip_above", "proven_above", "dp_below"):
            cert_parts.setdefault(key, np.zeros(n, bool if key == "proven_above" else float))
            cert_parts[key][todo] = getattr(cert, key)
        again = ~good & (cert.max_dp_above >= 0)  # a witness above: another basin
        if attempt == restarts or not again.any():
            break
        todo = todo[again]
        hr[todo] = hr_p[again] + TOLERANCE
        s[todo] = cert.slip_above[again]
        hr_lo[todo] = hr[todo]
        hr_hi[todo] = MAX_RATIO
    final = Certificate(ok, cert_parts["max_dp_above"], cert_parts["slip_above"],
                        cert_parts["proven_above"], cert_parts["dp_below"], 0)
    return out_hr, out_s, ok, final


def confirm_no_limit(lo, hi, r, b, P):
    """Witnesses DP >= 0 at h/r = :data:`MAX_RATIO` on the accurate model, per problem.

    Returns (confirmed, slip of the witness): False where DP < 0 at every slip there.
    """
    n = np.size(r)
    r, b, P = expand(r, n), expand(b, n), np.broadcast_to(np.asarray(P, float), (n, np.shape(P)[-1]))
    hr = np.full(n, MAX_RATIO)
    if lo == hi:
        dp = drawbar_pull(hr, np.full(n, lo), r, b, P)
        return dp >= 0, np.full(n, lo)
    res = maximise_over_slip(hr, lo, hi, r, b, P, threshold=np.zeros(n))
    return res.witness, res.slip


def confirm_no_traction(lo, hi, r, b, P):
    """Search max_s DP over h/r in [MIN_RATIO, MAX_RATIO] for a positive value, per problem.

    max_s DP is evaluated at :data:`LOW_RATIOS` and the scan ratios, then a
    golden-section search in h/r (log h/r below the scan ratios) runs in the two cells
    around the largest value; max_s DP is unimodal in h/r on every case sampled
    (docs/limits.md), so this finds its maximum.

    Returns (confirmed, h/r of a witness, slip of the witness): confirmed where no
    witness DP >= 0 was found; the witness is NaN there.
    """
    n = np.size(r)
    r, b, P = expand(r, n), expand(b, n), np.broadcast_to(np.asarray(P, float), (n, np.shape(P)[-1]))
    ratios = np.concatenate([LOW_RATIOS, SCAN_RATIOS])
    m = ratios.size
    rows = np.repeat(np.arange(n), m)
    vals, slips = _max_dp(np.tile(ratios, n), lo, hi, r[rows], b[rows], P[rows])
    vals, slips = vals.reshape(n, m), slips.reshape(n, m)
    j = vals.argmax(axis=1)
    w_hr = np.where(vals[np.arange(n), j] >= 0, ratios[j], np.nan)
    w_s = np.where(np.isfinite(w_hr), slips[np.arange(n), j], np.nan)
    # golden section on log(h/r) over the two cells around the grid maximum
    x_lo = np.log(ratios[np.maximum(j - 1, 0)])
    x_hi = np.log(ratios[np.minimum(j + 1, m - 1)])
    g = 0.5 * (np.sqrt(5.0) - 1.0)
    x1, x2 = x_hi - g * (x_hi - x_lo), x_lo + g * (x_hi - x_lo)
    f1, s1 = _max_dp(np.exp(x1), lo, hi, r, b, P)
    f2, s2 = _max_dp(np.exp(x2), lo, hi, r, b, P)
    for _ in range(GOLDEN_STEPS):
        for f, x, sl in ((f1, x1, s1), (f2, x2, s2)):  # any witness on the way counts
            hit = np.isnan(w_hr) & (f >= 0)
            w_hr, w_s = np.where(hit, np.exp(x), w_hr), np.where(hit, sl, w_s)
        left = f1 >= f2  # the maximum lies in [x_lo, x2]
        x_hi = np.where(left, x2, x_hi)
        x_lo = np.where(left, x_lo, x1)
        nx = np.where(left, x_hi - g * (x_hi - x_lo), x_lo + g * (x_hi - x_lo))
        fn, sn = _max_dp(np.exp(nx), lo, hi, r, b, P)
        x1, f1, s1, x2, f2, s2 = (np.where(left, nx, x2), np.where(left, fn, f2),
                                  np.where(left, sn, s2), np.where(left, x1, nx),
                                  np.where(left, f1, fn), np.where(left, s1, sn))
    for f, x, sl in ((f1, x1, s1), (f2, x2, s2)):
        hit = np.isnan(w_hr) & (f >= 0)
        w_hr, w_s = np.where(hit, np.exp(x), w_hr), np.where(hit, sl, w_s)
    return np.isnan(w_hr), w_hr, w_s


def _max_dp(hr, lo, hi, r, b, P):
    """max_s DP at each h/r (to 1e-12 of |DP|) and where."""
    hr = np.atleast_1d(hr)
    if lo == hi:
        return drawbar_pull(hr, np.full(hr.size, lo), r, b, P), np.full(hr.size, lo)
    res = maximise_over_slip(hr, lo, hi, r, b, P)
    return res.value, res.slip
