"""Tractive limits: the sinkage ratio beyond which a wheel cannot pull (paper §4).

Two definitions (docs/model.md, "Tractive limitation"):

* at a slip s: the largest h/r at which DP(h, s) = 0, ``tractive_limit(..., slip=s)``
  (the paper's "converging minimal" h/r is the one at s = 1);
* over a slip interval [lo, hi]: the smallest h/r beyond which DP < 0 for every slip of
  the interval, i.e. sup{h/r : DP(h, s) >= 0 for some s in [lo, hi]},
  ``tractive_limit(..., slip=(lo, hi))``.

Both are NLPs on the symbolic model,

    maximise h/r   subject to   DP(h, s) >= 0,   lo <= s <= hi   (s fixed for the first),

solved with IPOPT. DP is not monotonic in h (negative at shallow sinkage and low slip,
positive in between, negative beyond the limit) and its maximum over s may lie inside
the interval, at s = 0 or at s = 1, so a single local solve is not enough:

1. a scan of DP over a grid of (h/r, s) brackets the last sign change of
   max_s DP(h, s) in h/r, and supplies one start per local maximum in s;
2. IPOPT solves the NLP from each start inside the bracket; the best is kept;
3. the KKT point is polished by Newton's method on DP = 0 (and dDP/ds = 0 for an
   interior worst slip) to ~1e-13 in h/r and certified by
   :func:`tracopt.limits.certify.certify` (DP < 0 at h/r + 1e-9 for every slip, proven
   by branch and bound; DP >= 0 at h/r - 1e-9 at the worst slip); a slip basin found
   above the limit restarts the polish from there.

"no-limit" is reported on a witness DP >= 0 at h/r = 0.995 on the accurate model,
"no-traction" only after a search over h/r in [1e-6, 0.995] found no DP >= 0. A point
that fails any step is an error with its status, never a number.

References
----------
.. [1] K. Nagaoka, N. Mizukami, T. Kubota, "Prediction of Tractive Limitations of a
   Rigid Wheel on Loose Soil", 2012, §4.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from .. import optim
from ..common.errors import InputError
from ..common.validation import count
from ..model.soil import Soil
from ..model.wheel import Wheel
from ..numeric.engine import evaluate
from .certify import confirm_no_traction, settle
from .nlp import solve_limit_nlp
from .result import MAX_RATIO, MIN_RATIO, LimitResult, TractiveLimitError
from .scan import SCAN_RATIOS, bracket, scan
from .slip import check_interval, slip_grid


def tractive_limit(wheel: Wheel, soil: Soil, slip=1.0, *, scan_slips: int = 33) -> LimitResult:
    """The tractive limit of a wheel on a soil, exact in the global sense.

    Parameters
    ----------
    wheel : Wheel
    soil : Soil
    slip : float or (float, float)
        A slip s in [-1, 1]: the largest h/r at which DP(h, s) = 0 (the paper's
        converging minimal h/r is ``slip=1``). A pair (lo, hi): the smallest h/r beyond
        which DP < 0 for every slip in [lo, hi], and the worst slip where that happens.
    scan_slips : int
        Slips of the bracketing scan over an interval, >= 2 (starts of IPOPT; the
        certificate has its own resolution).

    An interval across s = 0 (lo < 0 < hi) is solved as its two sides [lo, 0] and
    [0, hi], each smooth in slip, and the larger limit is returned (``details["sides"]``
    has both): DP has a kink at s = 0 where its maximum over slip can sit.

    Returns
    -------
    LimitResult
        Certified to :data:`TOLERANCE` in h/r (see the module notes and docs/limits.md).

    Raises
    ------
    TractiveLimitError
        With ``.status`` "no-traction" (DP < 0 at every slip of the interval and every
        h/r in [1e-6, 0.995]: the wheel never pulls), "no-limit" (DP >= 0 at h/r =
        0.995 at some slip), "solver-failed" or "not-certified".

    Examples
    --------
    >>> import tracopt
    >>> wheel, soil = tracopt.Wheel(0.1, 0.1), tracopt.soils.get("dry-sand")
    >>> lim = tracopt.tractive_limit(wheel, soil, slip=1.0)
    >>> round(lim.sinkage_ratio, 6), lim.status
    (0.33729, 'optimal')
    >>> over = tracopt.tractive_limit(wheel, soil, slip=(0.0, 1.0))
    >>> over.definition, over.slip
    ('over-interval', 1.0)
    """
    if not isinstance(wheel, Wheel) or not isinstance(soil, Soil):
        raise InputError("tractive_limit needs a tracopt.Wheel and a tracopt.Soil")
    count("scan_slips", scan_slips, 2)
    lo, hi = check_interval(slip)
    if lo < 0.0 < hi:
        return _both_sides(wheel, soil, lo, hi, scan_slips)
    p = soil.parameter_vector()
    r, b, P = np.array([wheel.radius]), np.array([wheel.width]), np.array([p])
    slips = slip_grid(lo, hi, scan_slips)
    grid = scan(r, b, P, SCAN_RATIOS, slips)[0]  # (M, K), accurate model
    m, status = bracket(grid[None], SCAN_RATIOS)
    m, status = int(m[0]), str(status[0])
    if status == "no-limit":  # a scanned DP >= 0 at h/r = MAX_RATIO: a witness
        raise TractiveLimitError(
            f"no tractive limit below h/r = {MAX_RATIO:g}: DP >= 0 there at slip "
            f"{slips[int(np.argmax(grid[-1]))]:g} in [{lo:g}, {hi:g}]", status)
    if status == "no-traction":
        confirmed, w_hr, w_s = confirm_no_traction(lo, hi, r, b, P)
        if confirmed[0]:
            raise TractiveLimitError(
                f"no tractive limit: DP < 0 at every sinkage ratio in [{MIN_RATIO:g}, "
                f"{MAX_RATIO:g}] and slip in [{lo:g}, {hi:g}]; the wheel never pulls", status)
        hr_lo = float(w_hr[0])  # traction found between the scanned points
        above = SCAN_RATIOS[SCAN_RATIOS > hr_lo]
        hr_hi = float(above[0]) if above.size else MAX_RATIO
        starts = [float(w_s[0])]
    else:
        hr_lo, hr_hi = float(SCAN_RATIOS[m]), float(SCAN_RATIOS[m + 1])
        # one start per local maximum of the scanned row with DP >= 0
        starts = ([lo] if lo == hi else
                  [float(x) for x in slips[optim.grid_maxima(grid[m], threshold=0.0)]])
    fz_scale = float(evaluate("forces", hr_lo * wheel.radius, starts[0], wheel.radius,
                              wheel.width, p)[1])
    scale = max(abs(fz_scale), 1e-6)
    runs = optim.multistart(
        lambda s0: solve_limit_nlp(hr_lo, s0, lo, hi, hr_lo, hr_hi, wheel, p, scale), starts,
        key=lambda run: (-run.x[0], -run.x[-1]))  # the largest h/r (then s)
    infos = [{"start_slip": s0, "return_status": run.status, "iterations": run.iterations,
              "sinkage_ratio": float(run.x[0]), "slip": float(run.x[1]) if lo != hi else lo}
             for s0, run in zip(starts, runs.runs)]
    if runs.best is None:  # the polish from the bracket may still find it
        hr0, s0 = hr_lo, starts[0]
    else:
        hr0, s0 = float(runs.best.x[0]), float(runs.best.x[1]) if lo != hi else lo
    hr_p, s_p, ok, cert = settle([hr0], [s0], lo, hi, r, b, P, [hr_lo], [hr_hi])
    details = {"ipopt": infos, "bracket": (hr_lo, hr_hi), **cert.details(0)}
    if not ok[0]:
        if runs.best is None:
            raise TractiveLimitError(f"IPOPT failed from every start: {details}",
                                     "solver-failed")
        raise TractiveLimitError(f"the limit near h/r = {hr_p[0]:.9f} could not be "
                                 f"certified: {details}", "not-certified")
    hr_star = float(hr_p[0])
    return LimitResult(hr_star, float(s_p[0]), math.acos(1 - hr_star), "optimal", (lo, hi),
                       wheel.radius, len(starts), details)


def _both_sides(wheel: Wheel, soil: Soil, lo: float, hi: float, scan_slips: int):
    """The limit over [lo, hi] with lo < 0 < hi: the larger of the limits over [lo, 0]
    and [0, hi].

    DP has a kink at s = 0 (the braking and driving shear displacements, Eq. 8, and the
    two slopes of n(s) differ), and its maximum over slip can sit on it; each side is
    smooth, so each is solved and certified on its own. Beyond the larger limit DP < 0
    on both sides, and at it the worst slip pulls: the union's limit, exactly. No limit
    on one side makes none of the union; a side without traction leaves the other's;
    a side that failed fails the union.
    """
    found, errors = [], []
    for part in ((lo, 0.0), (0.0, hi)):
        try:
            found.append(tractive_limit(wheel, soil, part, scan_slips=scan_slips))
        except TractiveLimitError as exc:
            errors.append((part, exc))
    for status in ("no-limit", "solver-failed", "not-certified"):
        for (a, b), exc in errors:
            if exc.status == status:
                raise TractiveLimitError(f"over [{lo:g}, {hi:g}], on its side [{a:g}, {b:g}]: "
                                         f"{exc}", status)
    if not found:
        raise TractiveLimitError(
            f"no tractive limit: DP < 0 at every sinkage ratio in [{MIN_RATIO:g}, "
            f"{MAX_RATIO:g}] and slip in [{lo:g}, {hi:g}]; the wheel never pulls",
            "no-traction")
    best = max(found, key=lambda res: (res.sinkage_ratio, res.slip))
    sides = [{"slip_interval": res.slip_interval, "sinkage_ratio": res.sinkage_ratio,
              "slip": res.slip} for res in found]
    return dataclasses.replace(best, slip_interval=(lo, hi),
                               starts=sum(res.starts for res in found),
                               details={**best.details, "sides": sides})
