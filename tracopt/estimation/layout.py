"""Which branch of the model evaluates each row of a fit, and the sinkage bounds that
keep a load-balance row on its branch.

A fit evaluates each row with a branch of :func:`tracopt.model.contact.force_function`
chosen from its slip and sinkage, not with the "general" mode, whose ``if_else`` has NaN
reverse-mode derivatives through the unused branch (0 * NaN = NaN in the adjoint):

* "driving" for s >= 0;
* for s < 0, "braking_root" or "braking_noroot" as the shear displacement j of
  Eq. (8) does or does not change sign inside the contact
  (:func:`tracopt.model.contact.braking_has_interior_zero`).

With u = 1 + s, j changes sign inside the contact for h/r in (y_a, y_b): cos θf < u
gives h/r > -s = y_a, and u θf < sin θf gives θf < θ1 with sin(θ1)/θ1 = u, i.e.
h/r < 1 - cos θ1 = y_b (Eqs. 4 and 8 of [1]).

References
----------
.. [1] K. Nagaoka, N. Mizukami, T. Kubota, "Prediction of Tractive Limitations of a
   Rigid Wheel on Loose Soil", 2012, Eqs. (4), (8).
"""

from __future__ import annotations

import numpy as np

from ..model.contact import braking_has_interior_zero

#: The branches, in the order the NLP maps its row blocks.
MODES = ("driving", "braking_root", "braking_noroot")
#: Relative margin between a braking row's sinkage bound and its layout switch.
LAYOUT_MARGIN = 1e-7
#: Bounds of h/r of a load-balance row.
SINKAGE_RATIO_RANGE = (1e-4, 0.99)


def row_layout(slip, sinkage, radius: float) -> np.ndarray:
    """Branch of the model for each row at sinkage ``sinkage`` [m].

    Depends on h and s only (module docstring).

    Returns
    -------
    ndarray of str, one of :data:`MODES` per row

    Examples
    --------
    >>> row_layout([0.3, -0.5, -0.05, -0.05], [0.02, 0.02, 0.02, 0.01], 0.1).tolist()
    ['driving', 'braking_noroot', 'braking_noroot', 'braking_root']
    """
    slip = np.asarray(slip, dtype=float)
    with np.errstate(invalid="ignore"):  # h outside (0, 2r) at a wild iterate: NaN
        theta_f = np.arccos(1.0 - np.asarray(sinkage, dtype=float) / radius)
    root = braking_has_interior_zero(theta_f, np.minimum(slip, 0.0))
    return np.where(slip >= 0, "driving", np.where(root, "braking_root", "braking_noroot"))


def switch_ratio(slip) -> tuple[np.ndarray, np.ndarray]:
    """The h/r interval (y_a, y_b) in which a braking row's shear displacement changes
    sign inside the contact (module docstring); NaN for driving rows.

    θ1 by bisection (80 halvings of (0, π]): sin x / x decreases on (0, π].

    Examples
    --------
    >>> ya, yb = switch_ratio([-0.05, 0.2])
    >>> round(float(ya[0]), 12), round(float(yb[0]), 6), bool(np.isnan(ya[1]))
    (0.05, 0.148476, True)
    """
    slip = np.asarray(slip, dtype=float)
    s = np.minimum(slip, 0.0)
    u = np.maximum(1.0 + s, 1e-12)
    lo, hi = np.full(s.shape, 1e-12), np.full(s.shape, np.pi)
    for _ in range(80):
        mid = 0.5 * (lo + hi)
        above = np.sin(mid) / mid > u  # mid < theta_1
        lo, hi = np.where(above, mid, lo), np.where(above, hi, mid)
    braking = slip < 0
    return np.where(braking, -s, np.nan), np.where(braking, 1.0 - np.cos(lo), np.nan)


def sinkage_ratio_bounds(modes, switch, y) -> tuple[np.ndarray, np.ndarray]:
    """Bounds of h/r per row that keep each braking row on the side of its layout.

    Parameters
    ----------
    modes : ndarray of str
        The layout the rows are evaluated with (:func:`row_layout`).
    switch : (ndarray, ndarray)
        (y_a, y_b) of :func:`switch_ratio`.
    y : ndarray
        The current h/r: a "braking_noroot" row with a root interval stays below or
        above it, on the side y is.

    Returns
    -------
    (lo, hi) : ndarray, ndarray
        Within :data:`SINKAGE_RATIO_RANGE`, :data:`LAYOUT_MARGIN` away from the switch.

    Examples
    --------
    >>> slip = np.array([-0.05, 0.2])
    >>> lo, hi = sinkage_ratio_bounds(np.array(["braking_root", "driving"]),
    ...                               switch_ratio(slip), np.array([0.1, 0.1]))
    >>> [round(float(x), 4) for x in lo], [round(float(x), 4) for x in hi]
    ([0.05, 0.0001], [0.1485, 0.99])
    """
    modes = np.asarray(modes)
    lo, hi = np.full(modes.size, SINKAGE_RATIO_RANGE[0]), np.full(modes.size,
                                                                   SINKAGE_RATIO_RANGE[1])
    ya, yb = switch
    root, noroot = modes == "braking_root", modes == "braking_noroot"
    lo[root] = np.maximum(lo[root], ya[root] * (1 + LAYOUT_MARGIN))
    hi[root] = np.minimum(hi[root], yb[root] * (1 - LAYOUT_MARGIN))
    gap = noroot & (ya < yb)  # a root interval exists: stay below or above it
    below = gap & (y <= ya)
    above = gap & (y >= yb)
    hi[below] = np.minimum(hi[below], ya[below] * (1 - LAYOUT_MARGIN))
    lo[above] = np.maximum(lo[above], yb[above] * (1 + LAYOUT_MARGIN))
    return lo, hi


def blocks(modes) -> list:
    """(mode, row indices) of each branch present in ``modes``, in :data:`MODES` order.

    Examples
    --------
    >>> blocks(np.array(["driving", "braking_noroot", "driving"]))
    [('driving', array([0, 2])), ('braking_noroot', array([1]))]
    """
    modes = np.asarray(modes)
    return [(m, np.flatnonzero(modes == m)) for m in MODES if (modes == m).any()]
