"""A small dense convex QP with bounds on some variables, by a primal active-set method.

    minimise   1/2 d' H d + g' d     subject to   lower_i <= d_i <= upper_i,  i in B

with H symmetric positive definite (the Gauss–Newton matrix J'J of the moving-horizon
estimator, :mod:`tracopt.mpc.mhe`, made definite by its arrival cost). The primal
active-set method of Nocedal & Wright [1], Algorithm 16.3, specialised to bounds: from a
feasible start, solve the equality-constrained problem with the working set's variables
fixed at their bounds; step to the first bound that blocks and add it, or, at the
minimiser of the working set, drop the bound whose multiplier has the wrong sign. For a
strictly convex QP it ends in finitely many iterations at the global minimiser; the
iteration cap only guards against a bug or a numerically singular H.

References
----------
.. [1] J. Nocedal, S. J. Wright, *Numerical Optimization*, 2nd ed., Springer, 2006,
   Sec. 16.5 (active-set methods for convex QPs).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.linalg import cho_factor, cho_solve

from ..common.errors import InputError


@dataclass(frozen=True)
class BoxQPResult:
    """The solution of :func:`solve_box_qp`.

    Attributes
    ----------
    step : ndarray
        d, the minimiser (NaN where the solve failed).
    active : ndarray of int
        -1 / +1 where a bound is active (lower / upper), 0 elsewhere.
    iterations : int
    status : str
        "solved", "singular" (H not numerically positive definite on the free
        variables) or "iteration-limit".
    """

    step: np.ndarray
    active: np.ndarray
    iterations: int
    status: str

    @property
    def success(self) -> bool:
        return self.status == "solved"


def solve_box_qp(H, g, lower, upper, *, max_iter: int = 50) -> BoxQPResult:
    """Minimise 1/2 d'Hd + g'd subject to lower <= d <= upper (module notes).

    Parameters
    ----------
    H : ndarray (n, n)
        Symmetric positive definite.
    g : ndarray (n,)
    lower, upper : ndarray (n,)
        Bounds; -inf / +inf for an unbounded side. 0 must be feasible
        (lower <= 0 <= upper): d = 0 is the start.
    max_iter : int
        Cap on the active-set iterations.

    Returns
    -------
    BoxQPResult

    Examples
    --------
    min (d0 - 2)^2 + (d1 + 1)^2 with d0 <= 1: d = (1, -1), the bound of d0 active:

    >>> r = solve_box_qp(2 * np.eye(2), np.array([-4.0, 2.0]), np.array([-np.inf, -np.inf]),
    ...                  np.array([1.0, np.inf]))
    >>> r.step.round(12).tolist(), r.active.tolist(), r.status
    ([1.0, -1.0], [1, 0], 'solved')
    """
    H, g = np.asarray(H, float), np.asarray(g, float)
    lo, hi = np.asarray(lower, float), np.asarray(upper, float)
    n = g.size
    if H.shape != (n, n) or lo.shape != (n,) or hi.shape != (n,):
        raise InputError(f"box QP: H must be ({n}, {n}) and the bounds ({n},), got "
                         f"{H.shape}, {lo.shape}, {hi.shape}")
    if np.any(lo > 0.0) or np.any(hi < 0.0):
        raise InputError("box QP: d = 0 must be feasible (lower <= 0 <= upper)")
    d = np.zeros(n)
    active = np.zeros(n, dtype=int)
    tol = 1e-12 * (float(np.max(np.abs(g), initial=0.0)) + float(np.max(np.abs(H), initial=0.0)))
    for it in range(1, max_iter + 1):
        free = active == 0
        p = np.zeros(n)
        if free.any():
            try:
                factor = cho_factor(H[np.ix_(free, free)], lower=True, check_finite=False)
            except np.linalg.LinAlgError:
                return BoxQPResult(np.full(n, np.nan), active, it, "singular")
            p[free] = -cho_solve(factor, (H @ d + g)[free], check_finite=False)
        # the longest step along p (up to 1) that keeps the free variables within bounds
        with np.errstate(divide="ignore", invalid="ignore"):
            to_hi = np.where(free & (p > 0), (hi - d) / p, np.inf)
            to_lo = np.where(free & (p < 0), (lo - d) / p, np.inf)
        alpha_hi, alpha_lo = float(np.min(to_hi)), float(np.min(to_lo))
        if min(alpha_hi, alpha_lo) < 1.0:  # a bound blocks: take it into the working set
            if alpha_hi <= alpha_lo:
                j = int(np.argmin(to_hi))
                d = d + alpha_hi * p
                d[j], active[j] = hi[j], 1
            else:
                j = int(np.argmin(to_lo))
                d = d + alpha_lo * p
                d[j], active[j] = lo[j], -1
            continue
        d = d + p  # the minimiser of the working set: check the active bounds' multipliers
        grad = H @ d + g
        lam = np.where(active == -1, grad, np.where(active == 1, -grad, 0.0))
        worst = int(np.argmin(lam))
        if lam[worst] >= -tol * max(1.0, float(np.max(np.abs(d)))):
            return BoxQPResult(d, active, it, "solved")
        active[worst] = 0
    return BoxQPResult(d, active, max_iter, "iteration-limit")
