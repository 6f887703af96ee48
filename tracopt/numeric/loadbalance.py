"""The load-balance sinkage: h such that Fz(h, s) = W (Eq. 2 in [1]).

References
----------
.. [1] K. Nagaoka, N. Mizukami, T. Kubota, "Prediction of Tractive Limitations of a
   Rigid Wheel on Loose Soil", 2012.
.. [2] M. G. Bekker, *Introduction to Terrain-Vehicle Systems*, 1969 (the rigid-wheel
   sinkage estimate used as a starting guess).
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from ..common import validation as v
from ..common.errors import InputError
from ..model.contact import SCAN_QUADRATURE
from ..model.soil import Soil
from ..model.wheel import Wheel
from .engine import evaluate
from .forces import MIN_SINKAGE_RATIO, check_slip

#: Largest sinkage ratio searched by the load balance: the wheel "cannot carry" a
#: load that needs h/r at or beyond this value.
MAX_SINKAGE_RATIO = 1.0 - 1e-9


#: Relative tolerance on the sinkage returned by :func:`sinkage_for_load`.
SINKAGE_RTOL = 1e-12


#: Sinkage ratios of the bracketing scan (the smallest bracketed root is returned).
_GRID = np.array([0.01, 0.08, 0.25, 0.5, 0.8, MAX_SINKAGE_RATIO])


#: A point of the coarse scan (see :data:`tracopt.model.contact.SCAN_QUADRATURE`, ~1e-5
#: relative) bounds the root only where its Fz differs from the load by more than this.
SCAN_MARGIN = 0.02


class LoadNotCarriedError(InputError):
    """The wheel cannot carry the load at any sinkage below h/r = 1."""


def sinkage_for_load(wheel: Wheel, soil: Soil, load, slip) -> np.ndarray:
    """Sinkage [m] at which the vertical force equals the wheel load.

    Solves Fz(h, s) = W (Eq. 2 in [1]) for h in (0, r) elementwise, by a bracketing
    scan in h/r followed by safeguarded Newton iterations on the compiled model and
    its exact derivative dFz/dh; the smallest root is returned (the wheel sinks from
    the surface until it carries its load).

    Parameters
    ----------
    wheel : Wheel
    soil : Soil
    load : float or array_like [N]
        Wheel load W > 0.
    slip : float or array_like [-]
        Slip s in [-1, 1]; broadcast with ``load``.

    Returns
    -------
    ndarray [m]
        Sinkage, relative accuracy ~1e-12 in h (the model itself is ~1e-9 accurate).
        NaN where ``load`` or ``slip`` is NaN.

    Raises
    ------
    LoadNotCarriedError
        (a ValueError) if some load exceeds Fz at h/r = 1 - 1e-9 for its slip: the
        message gives the load, the slip and the largest load the wheel carries.

    Examples
    --------
    >>> import tracopt
    >>> wheel, soil = tracopt.Wheel(0.1, 0.1), tracopt.soils.get("dry-sand")
    >>> tracopt.sinkage_for_load(wheel, soil, load=[30.0, 60.0], slip=0.3).round(6)
    array([0.013517, 0.020841])
    """
    if not isinstance(wheel, Wheel) or not isinstance(soil, Soil):
        raise InputError("sinkage_for_load needs a tracopt.Wheel and a tracopt.Soil")
    w = v.real_array("load", load)
    v.array_in("load", w, 0.0, np.inf, lo_open=True, hi_open=True, allowed="> 0 N")
    s = check_slip(slip)
    w, s = np.broadcast_arrays(w, s)
    shape = w.shape
    w, s = w.ravel().astype(float), s.ravel().astype(float)
    r, b, p = wheel.radius, wheel.width, soil.parameter_vector()
    out = np.full(w.shape, np.nan)
    ok = ~(np.isnan(w) | np.isnan(s))
    if not ok.any():
        return out.reshape(shape)
    wi, si = w[ok], s[ok]
    # coarse scan of Fz over _GRID (see _load_balance); the deepest point decides whether
    # W is carried at all, with the accurate model wherever the coarse value is not clear
    hr = np.broadcast_to(_GRID[:, None], (_GRID.size, wi.size))
    fz_grid = evaluate("forces", hr * r, si[None, :], r, b, p, SCAN_QUADRATURE)[1]
    _check_resolved(wi, si, r, b, p, fz_grid[0])
    near = np.flatnonzero(~(fz_grid[-1] >= wi * (1 + SCAN_MARGIN)))
    if near.size:
        fz_max = evaluate("forces", MAX_SINKAGE_RATIO * r, si[near], r, b, p)[1]
        bad = np.flatnonzero(~(fz_max >= wi[near]))
        if bad.size:
            i = near[bad[0]]
            raise LoadNotCarriedError(
                f"load {wi[i]:g} N cannot be carried at slip {si[i]:g}: the wheel "
                f"(r={r:g} m, b={b:g} m) on this soil carries at most {fz_max[bad[0]]:g} N "
                f"below h/r = 1")
    h, unsure = _load_balance(wi, si, r, b, p, fz_grid, SCAN_QUADRATURE)
    if unsure.any():  # a bracket of the coarse scan that did not hold: scan accurately
        sub = np.flatnonzero(unsure)
        fz_sub = evaluate("forces", hr[:, sub] * r, si[None, sub], r, b, p)[1]
        h[sub] = _load_balance(wi[sub], si[sub], r, b, p, fz_sub, None)[0]
    out[ok] = h
    return out.reshape(shape)


def _check_resolved(wi, si, r, b, p, fz_first):
    """Refuse loads the wheel carries below h/r = MIN_SINKAGE_RATIO (see forces.py): the
    model is not accurate there (a load of 1e-20 N gave h = 5.6e-18 m and Fz = 6e-22 N)."""
    cand = np.flatnonzero(~(wi > fz_first))  # Fz at the first grid point carries the rest
    if not cand.size:
        return
    fz_min = evaluate("forces", MIN_SINKAGE_RATIO * r, si[cand], r, b, p)[1]
    bad = np.flatnonzero(~(wi[cand] >= fz_min))
    if bad.size:
        i, f = cand[bad[0]], fz_min[bad[0]]
        raise InputError(f"load {v.number_text(wi[i])} N is too small at slip {si[i]:g}: the "
                         f"wheel (r={r:g} m, b={b:g} m) carries {f:g} N already at the smallest "
                         f"sinkage the model resolves, h/r = {MIN_SINKAGE_RATIO:g}")


def _load_balance(wi, si, r, b, p, fz_grid, scan_quadrature):
    """Safeguarded Newton for Fz(h, s) = W from a bracketing scan of Fz over :data:`_GRID`.

    ``fz_grid`` (grid x states) is Fz on the grid, computed with ``scan_quadrature``
    (None: the accurate model); its last row is known to carry W. With a cheaper scan
    quadrature (~1e-5 relative), a grid point bounds the root only where its Fz differs
    from W by more than :data:`SCAN_MARGIN` relative. Newton's method runs on the
    accurate model with its exact dFz/dh. Returns the sinkage and the states whose
    result is unsure: ended by
    bracket collapse rather than a Newton step, with an end of the bracket never
    confirmed by the accurate model (none when ``scan_quadrature`` is None).
    """
    m = wi.size
    coarse = scan_quadrature is not None
    margin = SCAN_MARGIN if coarse else 0.0
    above = fz_grid >= wi * (1 + margin)
    above[-1] = True
    first = np.argmax(above, axis=0)  # first grid point surely carrying W
    rows = np.arange(_GRID.size)[:, None]
    n_below = ((fz_grid < wi * (1 - margin)) & (rows < first)).sum(axis=0)  # Fz rises with h
    cols = np.arange(m)
    hi = _GRID[first] * r
    lo = np.where(n_below > 0, _GRID[np.maximum(n_below - 1, 0)] * r, 0.0)
    f_hi = fz_grid[first, cols] - wi
    f_lo = np.where(n_below > 0, fz_grid[np.maximum(n_below - 1, 0), cols] - wi, -wi)
    h = lo - f_lo * (hi - lo) / (f_hi - f_lo)  # the secant point of the bracket
    h = np.where((h > lo) & (h < hi), h, 0.5 * (lo + hi))
    sure = sure_bracket_ends(n_below, first, coarse)
    return _newton(wi, si, r, b, p, h, lo, hi, sure)


def sure_bracket_ends(n_below, first, coarse: bool) -> list:
    """Which ends of the load-balance brackets are known to hold, as boolean arrays.

    An end is sure when the accurate model gave it (no coarse scan), when the lower end
    is h = 0 (Fz(0) = 0 < W) or the upper end is the deepest grid point (checked to
    carry W on the accurate model). Returns [lower, upper].
    """
    exact = not coarse
    return [np.asarray(n_below == 0) | exact, np.asarray(first == _GRID.size - 1) | exact]


def _newton(wi, si, r, b, p, h, lo, hi, sure):
    """Newton's method on Fz(h, s) - W safeguarded by the brackets [lo, hi] (in place)."""
    m = wi.size
    sure_lo, sure_hi = sure
    active = np.ones(m, dtype=bool)
    unsure = np.zeros(m, dtype=bool)
    prev = np.full(m, np.inf)  # the previous step of each state
    for _ in range(100):
        idx = np.flatnonzero(active)
        if idx.size == 0:
            break
        fz, dfz = evaluate("load", h[idx], si[idx], r, b, p)
        res = fz - wi[idx]
        pos = res > 0
        hi[idx] = np.where(pos, h[idx], hi[idx])
        lo[idx] = np.where(pos, lo[idx], h[idx])
        sure_hi[idx] |= pos
        sure_lo[idx] |= ~pos
        with np.errstate(divide="ignore", invalid="ignore"):
            newton = h[idx] - res / dfz
        inside = (newton >= lo[idx]) & (newton <= hi[idx]) & np.isfinite(newton)
        new = np.where(inside, newton, 0.5 * (lo[idx] + hi[idx]))
        new = np.where(res == 0, h[idx], new)  # an exact root stays where it is
        step = np.abs(new - h[idx])
        # Newton converges quadratically: once a Newton step (inside the bracket) is
        # below 1e-7 h after one below 1e-3 h, the error left after it is ~(1e-7)^2 h,
        # so it is taken without another evaluation to confirm it
        quadratic = inside & (step <= 1e-7 * new) & (prev[idx] <= 1e-3 * new)
        prev[idx] = step
        h[idx] = new
        converged = (inside & (step <= SINKAGE_RTOL * new)) | (res == 0) | quadratic
        collapsed = (hi[idx] - lo[idx] <= SINKAGE_RTOL * new) | (step <= SINKAGE_RTOL * new)
        done = converged | collapsed
        unsure[idx] = done & ~converged & ~(sure_lo[idx] & sure_hi[idx])
        active[idx[done]] = False
    if active.any():  # pragma: no cover - safeguarded Newton always converges here
        raise RuntimeError("load-balance sinkage did not converge")
    return h, unsure


def bekker_sinkage_guess(radius, width, soil_params, load):
    """Bekker's closed-form rigid-wheel sinkage, z = [3W / ((3-n)(k_c + b k_phi) sqrt(2r))]^(2/(2n+1)).

    A starting guess only (it neglects shear and the rear contact) [2]; works on SX.
    """
    n, k_c, k_phi = soil_params[0], soil_params[1], soil_params[2]
    z = (3 * load / ((3 - n) * (k_c + width * k_phi) * ca.sqrt(2 * radius))) ** (2 / (2 * n + 1))
    return ca.fmin(z, 0.5 * radius)
