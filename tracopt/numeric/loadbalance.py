"""The load-balance sinkage: h such that Fz(h, s) = W (Eq. 2 in [1]).

References
----------
.. [1] K. Nagaoka, N. Mizukami, T. Kubota, "Prediction of Tractive Limitations of a
   Rigid Wheel on Loose Soil", 2012.
.. [2] M. G. Bekker, *Introduction to Terrain-Vehicle Systems*, 1969 (the rigid-wheel
   sinkage estimate used as a starting guess).
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from ..common import validation as v
from ..common.errors import InputError
from ..model.contact import DEFAULT_QUADRATURE, SCAN_QUADRATURE
from ..model.soil import Soil
from ..model.wheel import Wheel
from ..parallel.pool import resolve_workers, thread_map
from .engine import evaluate
from .forces import MIN_SINKAGE_RATIO, check_slip, prepare_kernels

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


#: Sinkage ratios of the accurate scan that locates the largest vertical force of a state
#: whose load no point of the bracketing scan carries (then refined by bisection on the
#: sign of dFz/dh).
_PEAK_GRID = np.concatenate([np.linspace(0.01, 0.975, 40), [MAX_SINKAGE_RATIO]])


class LoadNotCarriedError(InputError):
    """The wheel cannot carry the load at any sinkage below h/r = 1."""


#: Batches of at least this many loads are split over threads by default (``workers=None``).
PARALLEL_LOADS = 1 << 14


def sinkage_for_load(wheel: Wheel, soil: Soil, load, slip, *,
                     workers: int | None = None) -> np.ndarray:
    """Sinkage [m] at which the vertical force equals the wheel load: the first equilibrium.

    Solves Fz(h, s) = W (Eq. 2 in [1]) for h in (0, r) elementwise and returns the
    smallest root, the first equilibrium from the surface: the wheel sinks from h = 0
    until it carries its load. Where Fz is not monotonic in h (under strong braking,
    near s = -1, Fz can peak and fall again towards h/r = 1), a load between the
    deeper values of Fz and its peak has a second, deeper equilibrium, which is not
    returned. The roots come from a bracketing scan in h/r and safeguarded Newton
    iterations on the compiled model with its exact derivative dFz/dh.

    Parameters
    ----------
    wheel : Wheel
    soil : Soil
    load : float or array_like [N]
        Wheel load W > 0.
    slip : float or array_like [-]
        Slip s in [-1, 1]; broadcast with ``load``.
    workers : int, optional
        Threads for large batches (1: this thread only); default all local cores
        (``$TRACOPT_WORKERS`` if set) from :data:`PARALLEL_LOADS` loads on. Every load
        is solved independently of the others: the numbers are bitwise the same.

    Returns
    -------
    ndarray [m]
        Sinkage, relative accuracy ~1e-12 in h (the model itself is ~1e-9 accurate).
        NaN where ``load`` or ``slip`` is NaN.

    Raises
    ------
    LoadNotCarriedError
        (a ValueError) if some load exceeds the largest Fz over h/r in (0, 1) at its
        slip: the message gives the load, the slip, that largest load and the sinkage
        ratio where the wheel carries it.

    Notes
    -----
    The first root is the first sign change of Fz - W on the scan (:data:`_GRID`, with
    the accurate model wherever the cheap scan is not clear), so a load that Fz
    exceeds only between two scanned ratios below the reported root would be missed.
    Fz was found increasing in h at every driving slip sampled (3000 random soils, 400
    ratios, docs/limits.md) and, under braking, to rise to a single maximum; a load
    carried at no scanned ratio is checked against that maximum, located on
    :data:`_PEAK_GRID` and refined on the sign of dFz/dh.

    Examples
    --------
    >>> import tracopt
    >>> wheel, soil = tracopt.Wheel(0.1, 0.1), tracopt.soils.get("lunar")
    >>> h = tracopt.sinkage_for_load(wheel, soil, 60.0, 0.3)
    >>> fz = tracopt.wheel_forces(wheel, soil, h, 0.3).vertical_force
    >>> round(float(fz), 9)
    60.0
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
    _check_resolved(w[ok], s[ok], r, b, p)
    res = _first_equilibria(w[ok], s[ok], r, b, p, workers)
    bad = np.flatnonzero(~res.carried)
    if bad.size:
        k = bad[0]
        raise LoadNotCarriedError(
            f"load {w[ok][k]:g} N cannot be carried at slip {s[ok][k]:g}: the wheel "
            f"(r={r:g} m, b={b:g} m) on this soil carries at most {res.peak_load[k]:g} N, "
            f"at h/r = {res.peak_ratio[k]:.6g}, for h/r in (0, 1)")
    out[ok] = res.sinkage
    return out.reshape(shape)


def _check_resolved(wi, si, r, b, p):
    """Refuse loads the wheel carries below h/r = MIN_SINKAGE_RATIO (see forces.py): the
    model is not accurate there (a load of 1e-20 N gave h = 5.6e-18 m and Fz = 6e-22 N)."""
    fz_first = evaluate("forces", _GRID[0] * r, si, r, b, p, SCAN_QUADRATURE)[1]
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


def _first_equilibria(w, s, r, b, p, workers) -> Equilibrium:
    """:func:`first_equilibrium` of the states, on threads for large batches."""
    threads = resolve_workers(workers, w.size, PARALLEL_LOADS)
    if threads <= 1 or w.size < PARALLEL_LOADS // 4:
        return first_equilibrium(w, s, r, b, p)
    prepare_kernels([("forces", SCAN_QUADRATURE), ("forces", DEFAULT_QUADRATURE),
                     ("load", DEFAULT_QUADRATURE)], bool((s < 0).any()))
    step = -(-w.size // (4 * threads))
    parts = thread_map(lambda a: first_equilibrium(w[a:a + step], s[a:a + step], r, b, p),
                       range(0, w.size, step), threads)
    return Equilibrium(*(np.concatenate([getattr(q, f) for q in parts]) for f in
                         ("sinkage", "carried", "peak_load", "peak_ratio")))


@dataclass(frozen=True)
class Equilibrium:
    """Result of :func:`first_equilibrium`, elementwise.

    Attributes
    ----------
    sinkage : ndarray [m]
        The first equilibrium; NaN where the load is not carried.
    carried : ndarray of bool
        The load is at most the largest Fz over h/r in (0, 1).
    peak_load : ndarray [N]
        That largest Fz, where it was needed (the load is carried at no scanned ratio
        short of h/r = 1), else NaN.
    peak_ratio : ndarray
        The h/r where it is reached (NaN likewise).
    """

    sinkage: np.ndarray
    carried: np.ndarray
    peak_load: np.ndarray
    peak_ratio: np.ndarray


def first_equilibrium(load, slip, r, b, p) -> Equilibrium:
    """The first equilibrium Fz(h, s) = W of each state, vectorised (no input checks).

    ``load``, ``slip`` are 1-d arrays of the states (no NaN); ``r``, ``b`` scalars or
    arrays of the states [m]; ``p`` a soil vector or rows, one per state. The method
    of :func:`sinkage_for_load`; a load that is not carried is reported in
    ``carried``, not raised.

    Examples
    --------
    >>> import numpy as np, tracopt
    >>> p = tracopt.soils.get("lunar").parameter_vector()
    >>> eq = first_equilibrium(np.array([60.0, 1e6]), np.array([0.3, 0.3]), 0.1, 0.1, p)
    >>> eq.carried.tolist(), bool(np.isnan(eq.sinkage[1]))
    ([True, False], True)
    """
    wi, si = np.asarray(load, float), np.asarray(slip, float)
    m = wi.size
    r, b, p = _states(r), _states(b), np.asarray(p, float)
    # coarse scan of Fz over _GRID (see _load_balance); the deepest point decides whether
    # W is carried there, with the accurate model wherever the coarse value is not clear
    hr = np.broadcast_to(_GRID[:, None], (_GRID.size, m))
    fz_grid = evaluate("forces", hr * r, si[None, :], r, b, p, SCAN_QUADRATURE)[1]
    with np.errstate(over="ignore"):  # a load near the largest float: inf, not carried
        near = np.flatnonzero(~(fz_grid[-1] >= wi * (1 + SCAN_MARGIN)))
    below_peak = np.zeros(0, int)  # states not carried at h/r -> 1: Fz may peak earlier
    if near.size:
        rn = _pick(r, near)
        fz_end = evaluate("forces", MAX_SINKAGE_RATIO * rn, si[near], rn, _pick(b, near),
                          _pick_soil(p, near))[1]
        below_peak = near[~(fz_end >= wi[near])]
    h = np.full(m, np.nan)
    carried = np.ones(m, bool)
    peak_load, peak_ratio = np.full(m, np.nan), np.full(m, np.nan)
    if below_peak.size:
        k = below_peak
        peak_ratio[k], peak_load[k] = peak_vertical_force(si[k], _pick(r, k), _pick(b, k),
                                                          _pick_soil(p, k))
        carried[k] = peak_load[k] >= wi[k]
    if below_peak.size:
        regular = np.ones(m, bool)
        regular[below_peak] = False
        f_idx = np.flatnonzero(regular)
        args = (wi[f_idx], si[f_idx], _pick(r, f_idx), _pick(b, f_idx), _pick_soil(p, f_idx),
                hr[:, f_idx], fz_grid[:, f_idx])
    else:  # the common case: every state is solved from the coarse scan, no copies
        f_idx = np.arange(m)
        args = (wi, si, r, b, p, hr, fz_grid)
    if f_idx.size:
        h_f, unsure = _load_balance(*args, SCAN_QUADRATURE)
        if unsure.any():  # a bracket of the coarse scan that did not hold: scan accurately
            sub = np.flatnonzero(unsure)
            cols = f_idx[sub]
            rc, bc, pc = _pick(r, cols), _pick(b, cols), _pick_soil(p, cols)
            fz_sub = evaluate("forces", hr[:, cols] * rc, si[None, cols], rc, bc, pc)[1]
            h_f[sub] = _load_balance(wi[cols], si[cols], rc, bc, pc, hr[:, cols], fz_sub,
                                     None)[0]
        if below_peak.size:
            h[f_idx] = h_f
        else:
            h = h_f
    k = below_peak[carried[below_peak]]
    if k.size:  # the first equilibrium lies below the peak: scan up to it, accurately
        rk, bk, pk = _pick(r, k), _pick(b, k), _pick_soil(p, k)
        hr_n = np.minimum(_GRID[:, None], peak_ratio[None, k])
        fz_n = evaluate("forces", hr_n * rk, si[None, k], rk, bk, pk)[1]
        h[k] = _load_balance(wi[k], si[k], rk, bk, pk, hr_n, fz_n, None)[0]
    return Equilibrium(h, carried, peak_load, peak_ratio)


def _states(x):
    """A wheel dimension: a float for all states, or a 1-d array of one per state."""
    x = np.asarray(x, float)
    return float(x) if x.ndim == 0 else x


def _pick(x, idx):
    """A per-state array at the states ``idx``; a float (one value for all) unchanged."""
    return x if isinstance(x, float) else x[idx]


def _pick_soil(p, idx):
    """Soil rows at the states ``idx``; one soil vector (for all states) unchanged."""
    return p if p.ndim == 1 else p[idx]


def peak_vertical_force(slip, r, b, p):
    """The largest Fz over h/r in (0, 1) at each slip, and the h/r where it is reached.

    Fz on :data:`_PEAK_GRID` (accurate model), then bisection on the sign of dFz/dh in
    the two cells around the largest value (60 halvings: to ~1e-18 in h/r).

    Examples
    --------
    >>> import tracopt
    >>> soil = tracopt.soils.get("dry-sand").replace(n=0.3, k_phi=2.3e4, cohesion=1385.0,
    ...                                               friction_angle=27.75)
    >>> hr, fz = peak_vertical_force([-1.0], 0.058, 0.05, soil.parameter_vector())
    >>> round(float(hr[0]), 2), round(float(fz[0]), 2)
    (0.72, 20.21)
    """
    si = np.atleast_1d(np.asarray(slip, float))
    r, b, p = _states(r), _states(b), np.asarray(p, float)
    g = _PEAK_GRID
    fz = evaluate("forces", g[:, None] * r, si[None, :], r, b, p)[1]
    j = np.argmax(fz, axis=0)
    cols = np.arange(si.size)
    lo = g[np.maximum(j - 1, 0)]
    hi = g[np.minimum(j + 1, g.size - 1)]
    best_hr, best = g[j].copy(), fz[j, cols].copy()
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        f_mid, d_mid = evaluate("load", mid * r, si, r, b, p)
        rising = d_mid > 0
        lo, hi = np.where(rising, mid, lo), np.where(rising, hi, mid)
        better = f_mid > best
        best_hr, best = np.where(better, mid, best_hr), np.where(better, f_mid, best)
    return best_hr, best


def _load_balance(wi, si, r, b, p, hr_grid, fz_grid, scan_quadrature):
    """Safeguarded Newton for Fz(h, s) = W from a bracketing scan of Fz on ``hr_grid``.

    ``hr_grid`` and ``fz_grid`` (grid x states) are the scanned sinkage ratios and Fz
    there, computed with ``scan_quadrature`` (None: the accurate model); the last row is
    known to carry W. With a cheaper scan quadrature (~1e-5 relative), a grid point
    bounds the root only where its Fz differs from W by more than :data:`SCAN_MARGIN`
    relative. Newton's method runs on the accurate model with its exact dFz/dh. The
    bracket is the first grid point that carries W and the last one before it that
    does not: the first equilibrium. Returns the sinkage and the states whose result is
    unsure: ended by bracket collapse rather than a Newton step, with an end of the
    bracket never confirmed by the accurate model (none when ``scan_quadrature`` is
    None).
    """
    m = wi.size
    coarse = scan_quadrature is not None
    margin = SCAN_MARGIN if coarse else 0.0
    above = fz_grid >= wi * (1 + margin)
    above[-1] = True
    first = np.argmax(above, axis=0)  # first grid point surely carrying W
    rows = np.arange(hr_grid.shape[0])[:, None]
    n_below = ((fz_grid < wi * (1 - margin)) & (rows < first)).sum(axis=0)  # Fz rises with h
    cols = np.arange(m)
    hi = hr_grid[first, cols] * r
    prev = np.maximum(n_below - 1, 0)
    lo = np.where(n_below > 0, hr_grid[prev, cols] * r, 0.0)
    f_hi = fz_grid[first, cols] - wi
    f_lo = np.where(n_below > 0, fz_grid[prev, cols] - wi, -wi)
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
        fz, dfz = evaluate("load", h[idx], si[idx], _pick(r, idx), _pick(b, idx),
                           _pick_soil(p, idx))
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
