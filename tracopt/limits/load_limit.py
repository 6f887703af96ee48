"""The critical load: the heaviest wheel load at which the wheel still pulls at some slip.

A wheel carrying the load W at slip s sinks to the load-balance sinkage h(W, s), the
first equilibrium Fz(h, s) = W from the surface (:func:`tracopt.sinkage_for_load`).
The critical load over a slip set S is

    W* = sup { W : DP(h(W, s), s) >= 0 for some s in S },

the question a rover designer asks first: how heavy may the wheel's share of the
vehicle be on this soil before it cannot pull at any slip?

Relation to the tractive limit. The sinkages reachable as first equilibria at slip s
are the record points of Fz(., s) (Fz(h, s) >= Fz(h', s) for every h' < h), and the load
there is Fz(h, s). So, per slip,

    W(s) = sup { Fz(h, s) : h a record point, DP(h, s) >= 0 },     W* = max over S of W(s).

Where Fz increases with h (every driving slip sampled, docs/limits.md), every h is a
record point and W(s) = Fz(h_s, s) with h_s the at-slip tractive limit (the last root of
DP(., s)). W* is then *not* in general Fz at the interval limit h* and its worst slip
s*: the interval limit maximises h/r, the critical load maximises Fz(h_s, s), and Fz
depends on s at fixed h (through the shear's share tau sin(theta) of Fz and theta_m),
so the critical slip can differ from the worst slip. Where Fz(., s) has an interior
maximum (strong braking), a window of DP >= 0 that extends past that maximum ends, as
far as loads go, at the maximum: W(s) is the peak of Fz.

The method, for N wheels at once (radius and width broadcast):

1. every slip of a grid (:data:`CRITICAL_SLIPS` uniform slips, slips at multiples of
   K / r next to s = 0, where DP and Fz vary on that scale, and a finer grid at braking
   slips) gets W(s) (:mod:`tracopt.limits.slip_loads`): DP and Fz on a scan of sinkage
   ratios, the last scanned record point with DP >= 0, then Newton's method on
   DP(., s) = 0 (or bisection on dFz/dh = 0 at a peak of Fz) in the next cell, on the
   accurate model;
2. the slopes dW/ds (from dDP/dh, dDP/ds, dFz/dh and a difference quotient of Fz in s)
   give the cells to search: those next to a grid maximum of W (the ends included) and
   those whose end slopes show an interior maximum; a golden-section search in each;
3. certificate, on the accurate model and the load balance of
   :func:`tracopt.numeric.loadbalance.first_equilibrium`: at W*(1 - tol) the first
   equilibrium at the critical slip pulls (DP >= 0); at W*(1 + tol) it does not (or the
   load is not carried there), and no slip of the grid pulls either.

Unlike the tractive limit, the maximum over slip has no derived bound here (W(s) is
built from a root and a difference of two integrals): it relies on the grid and its
slope rule, see docs/limits.md for what was measured. A problem that cannot be
certified is an error ("not-certified") or NaN with that status in a grid.

References
----------
.. [1] K. Nagaoka, N. Mizukami, T. Kubota, "Prediction of Tractive Limitations of a
   Rigid Wheel on Loose Soil", 2012 (Eqs. 1-2, the load balance Fz = W).
"""

from __future__ import annotations

import operator
from dataclasses import dataclass, field

import numpy as np

from .. import optim
from ..common import validation as v
from ..common.errors import InputError
from ..common.version import __version__
from ..common.work import check_work
from ..model.soil import Soil
from ..model.wheel import Wheel
from ..numeric.engine import evaluate
from ..numeric.loadbalance import MAX_SINKAGE_RATIO, first_equilibrium
from ..parallel.failures import SweepError, failed_message
from ..parallel.pool import resolve_workers
from ..parallel.sweep import check_version, chunk_bounds, run_sweep
from .certify import confirm_no_traction
from .result import MAX_RATIO, TractiveLimitError
from .slip import BRAKING_SPACING, check_interval, slip_grid
from .slip_loads import Wheels, load_slopes, slip_loads
from .surface import ATLAS_INPUTS, spec_problems, surface_spec

#: Uniform slips of the grid over an interval (before the refinements near s = 0).
CRITICAL_SLIPS = 17

#: Slips added next to s = 0, as multiples of K / r (the slip scale of the shear there).
NEAR_ZERO = 2.0 ** np.arange(-3, 7)

#: Relative tolerance of the critical load (the certificate's offsets in W).
LOAD_RTOL = 1e-9


@dataclass(frozen=True)
class CriticalLoad:
    """The critical load of one wheel (see :func:`critical_load`).

    Attributes
    ----------
    load : float [N]
        W*, the largest load at which the wheel still pulls at some slip of the set.
    sinkage : float [m]
        The load-balance sinkage h(W*, s_c) at the critical slip.
    sinkage_ratio : float
        h / r there.
    slip : float
        The critical slip s_c, where the wheel pulls last.
    status : str
        "optimal" for a certified result.
    slip_interval : tuple
        (lo, hi); lo == hi for one slip.
    radius, width : float [m]
    details : dict
        The certificate: DP at the first equilibria of W*(1 -+ tol), the grid's largest
        DP at W*(1 + tol), and whether s_c is limited by DP = 0 ("dp-root") or by the
        peak of Fz ("load-peak").
    """

    load: float
    sinkage: float
    sinkage_ratio: float
    slip: float
    status: str
    slip_interval: tuple
    radius: float
    width: float
    details: dict = field(default_factory=dict, compare=False)


@dataclass(frozen=True)
class CriticalLoadGrid:
    """Critical loads over broadcast arrays of radius and width (NaN where not found).

    Attributes
    ----------
    load, sinkage, sinkage_ratio, slip : ndarray
        As in :class:`CriticalLoad`, of the broadcast shape of radius and width.
    status : ndarray of str
        "optimal", "no-traction", "no-limit" or "not-certified".
    radius, width : ndarray [m]
        Broadcast to that shape.
    soil : Soil
    slip_interval : tuple
    """

    load: np.ndarray
    sinkage: np.ndarray
    sinkage_ratio: np.ndarray
    slip: np.ndarray
    status: np.ndarray
    radius: np.ndarray
    width: np.ndarray
    soil: Soil
    slip_interval: tuple

    @property
    def shape(self):
        return self.load.shape


def critical_load(wheel: Wheel | None = None, soil: Soil | None = None, slip=(0.0, 1.0), *,
                  radius=None, width=None, progress: bool | None = None,
                  chunk: int = 256, max_points: int | None = None,
                  workers: int | None = None, scheduler=None, out=None):
    """The largest wheel load at which DP >= 0 at the load-balance sinkage for some slip.

    Parameters
    ----------
    wheel : Wheel, optional
        One wheel: the result is a :class:`CriticalLoad` and a failure raises.
    soil : Soil
    slip : float or (float, float)
        One slip s in [-1, 1] or a slip interval (lo, hi); default all driving slips.
    radius, width : array_like [m], optional
        Instead of ``wheel``: arrays, broadcast together; the result is a
        :class:`CriticalLoadGrid` with NaN and the status where no value was found.
    progress : bool, optional
        Progress bar for grids (default: when stderr is a terminal).
    chunk : int
        Wheels solved per vectorised batch (one task of a parallel sweep), >= 1.
    max_points : int, optional
        Work limit for grids: the most wheels (default 10^5,
        :data:`tracopt.common.work.DEFAULT_MAX_POINTS`).
    workers : int, optional
        Grids: local worker processes (1: serially in this process); default all local
        cores (``$TRACOPT_WORKERS`` if set) for grids of at least
        :data:`PARALLEL_WHEELS` wheels, else 1. The numbers do not depend on it.
    scheduler : distributed.Client or str, optional
        Grids: run the chunks on this Dask cluster (docs/scaling.md).
    out : str or os.PathLike, optional
        Grids: write each finished chunk into this resumable folder (docs/scaling.md).

    Returns
    -------
    CriticalLoad or CriticalLoadGrid

    Raises
    ------
    TractiveLimitError
        For one wheel: "no-traction" (DP < 0 at every equilibrium: no load pulls),
        "no-limit" (some slip still pulls at h/r = 0.995, the deepest sinkage
        considered) or "not-certified".

    Examples
    --------
    >>> import tracopt
    >>> from tracopt.limits import critical_load
    >>> wheel, soil = tracopt.Wheel(0.1, 0.1), tracopt.soils.get("lunar")
    >>> at_one = critical_load(wheel, soil, slip=1.0)
    >>> round(at_one.load, 3), round(at_one.sinkage_ratio, 4), at_one.status
    (213.99, 0.5621, 'optimal')
    >>> over = critical_load(wheel, soil, slip=(0.0, 1.0))  # the critical slip is interior
    >>> round(over.load, 3), round(over.slip, 3)
    (230.811, 0.634)
    >>> grid = critical_load(soil=soil, radius=[0.1, 0.2], width=0.1, slip=1.0)
    >>> grid.status.tolist(), bool(abs(grid.load[0] - at_one.load) < 1e-9 * at_one.load)
    (['optimal', 'optimal'], True)
    """
    if not isinstance(soil, Soil):
        raise InputError(f"soil must be a tracopt.Soil, got {type(soil).__name__}")
    lo, hi = check_interval(slip)
    if wheel is not None:
        if not isinstance(wheel, Wheel):
            raise InputError(f"wheel must be a tracopt.Wheel, got {type(wheel).__name__}")
        if radius is not None or width is not None:
            raise InputError("give either wheel or radius and width, not both")
        out = _solve(np.array([wheel.radius]), np.array([wheel.width]),
                     soil.parameter_vector(), lo, hi)
        st = str(out["status"][0])
        if st != "optimal":
            raise TractiveLimitError(_message(st, wheel, lo, hi, out), st)
        load, hr = float(out["load"][0]), float(out["sinkage_ratio"][0])
        return CriticalLoad(load, hr * wheel.radius, hr, float(out["slip"][0]), st, (lo, hi),
                            wheel.radius, wheel.width, out["details"][0])
    if radius is None or width is None:
        raise InputError("critical_load needs a wheel, or radius and width arrays")
    chunk = v.count("chunk", chunk)
    rad, wid = v.real_array("radius", radius), v.real_array("width", width)
    try:
        rad, wid = np.broadcast_arrays(rad, wid)
    except ValueError:
        raise InputError(f"radius and width must broadcast together, got shapes "
                         f"{rad.shape} and {wid.shape}") from None
    if rad.size == 0:
        raise InputError("radius and width must not be empty")
    check_work("critical-load", rad.size, max_points,
               what=f"critical loads of {' x '.join(map(str, rad.shape)) or '1'} wheels")
    for x in np.unique(rad):
        for y in (float(np.min(wid)), float(np.max(wid))):
            Wheel(float(x), y)  # names a radius or width out of range (or NaN)
    shape = rad.shape
    spec = {"kind": "critical-load", "soil": [float(x) for x in soil.parameter_vector()],
            "radius": [float(x) for x in rad.ravel()], "width": [float(x) for x in wid.ravel()],
            "slip": [lo, hi], "tracopt": __version__}
    total = rad.size
    run = run_sweep(critical_chunk, spec, chunk_bounds(total, chunk),
                    workers=resolve_workers(workers, total, PARALLEL_WHEELS) if scheduler is None
                    else 1, scheduler=scheduler, out=out, shape=shape, progress=progress,
                    label="critical load", warm=_warm)
    if run.failed:
        raise SweepError(failed_message("critical load", run.failed, out), run.failed)
    res = run.assemble()
    hr = res["sinkage_ratio"].reshape(shape)
    return CriticalLoadGrid(res["load"].reshape(shape), hr * rad, hr,
                            res["slip"].reshape(shape), res["status"].astype(str).reshape(shape),
                            rad, wid, soil, (lo, hi))


#: Grids of at least this many wheels use all local cores by default (``workers=None``).
PARALLEL_WHEELS = 512


def critical_load_atlas(soil: Soil, axes: dict, slip=(0.0, 1.0), *,
                        progress: bool | None = None, chunk: int = 256,
                        workers: int | None = None, scheduler=None,
                        out=None, max_points: int | None = None) -> CriticalLoadGrid:
    """Critical loads over a grid of any wheel and soil inputs (the axes of
    :func:`tracopt.limits.surface.limit_atlas`, radius and width among them).

    Returns a :class:`CriticalLoadGrid` of the grid's shape (``radius`` and ``width``
    broadcast to it; ``soil`` the base soil), NaN with the status where no value was
    found; ``chunk``, ``workers``, ``scheduler``, ``out`` and ``max_points`` as for
    :func:`critical_load`.

    Examples
    --------
    >>> import tracopt
    >>> from tracopt.limits.load_limit import critical_load_atlas
    >>> grid = critical_load_atlas(tracopt.soils.get("lunar"),
    ...                            {"radius": [0.1], "width": [0.1], "cohesion": [170.0]},
    ...                            slip=1.0, progress=False)
    >>> round(float(grid.load[0, 0, 0]), 3)  # the lunar soil's own cohesion
    213.99
    """
    if not isinstance(soil, Soil):
        raise InputError(f"soil must be a tracopt.Soil, got {type(soil).__name__}")
    lo, hi = check_interval(slip)
    bad = [k for k in axes if k not in ATLAS_INPUTS] + [
        k for k in ("radius", "width") if k not in axes]
    if bad:
        raise InputError(f"atlas axes must include radius and width and come from "
                         f"{', '.join(ATLAS_INPUTS)}; got {list(axes)}")
    spec = surface_spec(soil, axes, None, (lo, hi), 2, "scan")
    spec["kind"] = "critical-load-atlas"
    shape = tuple(len(a) for a in spec["axes"].values())
    total = int(np.prod(shape))
    check_work("critical-load", total, max_points,
               what=f"critical loads of an atlas of {' x '.join(map(str, shape))} points")
    run = run_sweep(critical_atlas_chunk, spec, chunk_bounds(total, _positive_count("chunk", chunk)),
                    workers=resolve_workers(workers, total, PARALLEL_WHEELS) if scheduler is None
                    else 1, scheduler=scheduler, out=out, shape=shape, progress=progress,
                    label="critical load", warm=_warm)
    if run.failed:
        raise SweepError(failed_message("critical load", run.failed, out), run.failed)
    res = run.assemble()
    r, b, _ = spec_problems(spec)
    hr = res["sinkage_ratio"].reshape(shape)
    return CriticalLoadGrid(res["load"].reshape(shape), hr * r.reshape(shape), hr,
                            res["slip"].reshape(shape), res["status"].astype(str).reshape(shape),
                            r.reshape(shape), b.reshape(shape), soil, (lo, hi))


def critical_atlas_chunk(spec: dict, start: int, stop: int) -> dict:
    """The points [start, stop) of a critical-load atlas spec (one task of a sweep)."""
    check_version(spec)
    r, b, P = (x[start:stop] for x in spec_problems(spec))
    out = _solve(r, b, P[0] if r.size == 1 else P, *spec["slip"])
    return _chunk_arrays(out)


def critical_chunk(spec: dict, start: int, stop: int) -> dict:
    """The wheels [start, stop) of a critical-load grid spec (one task of a sweep)."""
    check_version(spec)
    r = np.asarray(spec["radius"][start:stop], float)
    b = np.asarray(spec["width"][start:stop], float)
    out = _solve(r, b, np.asarray(spec["soil"], float), *spec["slip"])
    return _chunk_arrays(out)


def _chunk_arrays(out: dict) -> dict:
    """The arrays a critical-load chunk returns (statuses as fixed-width strings)."""
    return {k: np.asarray(out[k], dtype="U16" if k == "status" else float)
            for k in ("load", "sinkage_ratio", "slip", "status")}


def _warm() -> None:
    """Load the compiled kernels of critical loads (once in every worker process)."""
    from ..model import soils

    _solve(np.array([0.1, 0.2]), np.array([0.1, 0.1]), soils.get("lunar").parameter_vector(),
           0.0, 1.0)


def _positive_count(name, value) -> int:
    try:
        k = -1 if isinstance(value, bool) else operator.index(value)
    except TypeError:
        k = 0
    if k < 1:
        raise InputError(f"{name} must be an integer >= 1, got {value!r}")
    return k


def _message(status, wheel, lo, hi, out) -> str:
    where = f"the wheel (r={wheel.radius:g} m, b={wheel.width:g} m), slip in [{lo:g}, {hi:g}]"
    if status == "no-traction":
        return (f"no critical load: DP < 0 at every load-balance sinkage for {where}; "
                "no load lets the wheel pull")
    if status == "no-limit":
        return (f"no critical load below h/r = {MAX_RATIO:g}: {where} still pulls at that "
                f"sinkage at slip {out['details'][0].get('deep_slip', float('nan')):g}")
    return f"the critical load of {where} could not be certified: {out['details'][0]}"


# -- the vectorised solver ------------------------------------------------------------------


def _slip_points(lo, hi, scale):
    """Per-problem slip grids (N, G): uniform, multiples of K/r next to 0, braking grid."""
    n = scale.size
    if lo == hi:
        return np.full((n, 1), lo)
    base = slip_grid(lo, hi, CRITICAL_SLIPS)
    if lo < 0.0:
        top = min(hi, 0.0)
        base = np.unique(np.concatenate(
            [base, np.linspace(lo, top, int(np.ceil((top - lo) / BRAKING_SPACING)) + 1)]))
    near = scale[:, None] * NEAR_ZERO[None, :]
    extra = [near] if hi > 0 else []
    if lo < 0:
        extra.append(-near)
    grid = np.concatenate([np.broadcast_to(base, (n, base.size))] + extra, axis=1)
    return np.sort(np.clip(grid, lo, hi), axis=1)


def _solve(r, b, soil, lo, hi) -> dict:
    """Critical loads of N wheels on one soil: arrays and per-problem details."""
    n = r.size
    soil = np.asarray(soil, float)
    P = np.broadcast_to(soil, (n, soil.shape[-1]))
    grid = _slip_points(lo, hi, P[:, 5] / r)
    g = grid.shape[1]
    col = np.repeat(np.arange(n), g)
    wheels = (Wheels(float(r[0]), float(b[0]), soil, True) if n == 1
              else Wheels(r, b, P, False))
    cols = wheels.take(col)
    S = grid.ravel()
    W, hr, peak, last, deep = slip_loads(S, cols)
    Wg = W.reshape(n, g)
    jbest = Wg.argmax(axis=1)
    pick = np.arange(n) * g + jbest
    best, s_best, hr_best, peak_best = W[pick], S[pick], hr[pick], peak[pick]
    if g > 1:
        found = _search(grid, W, hr, peak, last, lo, hi, cols, wheels)
        better = found[0] > best
        best, s_best, hr_best, peak_best = (np.where(better, f, o) for f, o in
                                            zip(found, (best, s_best, hr_best, peak_best)))
    status = np.where(np.isfinite(best), "optimal", "no-traction").astype(object)
    details = [{} for _ in range(n)]
    # a slip that still pulls at the deepest scanned sinkage: "no-limit" unless another
    # slip's critical load exceeds what that slip carries at all (h/r -> 1)
    dg = deep.reshape(n, g)
    if dg.any():
        k, j = np.nonzero(dg)
        sub = wheels.take(k)
        cap = sub.forces(np.full(k.size, MAX_SINKAGE_RATIO), grid[k, j])[1]
        cap_max = np.full(n, -np.inf)
        np.maximum.at(cap_max, k, cap)
        nolim = dg.any(axis=1) & ~(best > cap_max)
        status[nolim] = "no-limit"
        for i in np.flatnonzero(nolim):
            details[i]["deep_slip"] = float(grid[i, np.flatnonzero(dg[i])[0]])
    # no pulling equilibrium on the grid: confirm that DP < 0 everywhere
    none = np.flatnonzero(status == "no-traction")
    if none.size:
        yes = confirm_no_traction(lo, hi, r[none], b[none], P[none])[0]
        status[none[~yes]] = "not-certified"  # traction between scanned points
    ok = np.flatnonzero(status == "optimal")
    if ok.size:
        good, cert = _certify(best[ok], s_best[ok], grid[ok], wheels.take(ok))
        status[ok[~good]] = "not-certified"
        for q, i in enumerate(ok):
            details[i].update({key: float(val[q]) for key, val in cert.items()})
            details[i]["limited_by"] = "load-peak" if peak_best[i] else "dp-root"
    fin = status == "optimal"
    return {"load": np.where(fin, best, np.nan), "sinkage_ratio": np.where(fin, hr_best, np.nan),
            "slip": np.where(fin, s_best, np.nan), "status": status.astype(str),
            "details": details}


#: Rounds and points of the search of W(s) in a cell: each round evaluates
#: :data:`SEARCH_POINTS` slips across the cell and keeps the two sub-cells around the
#: best; a parabola through the best three points ends it (one round of 65 agrees with
#: three of 33 to 1e-12 relative on random wheels).
SEARCH_ROUNDS = 1
SEARCH_POINTS = 65


def _search(grid, W, hr, peak, last, lo, hi, cols: Wheels, wheels: Wheels):
    """The best W(s) over the cells next to grid maxima (the ends included) and the
    cells whose end slopes show an interior maximum, per problem (-inf where none)."""
    n, g = grid.shape
    S = grid.ravel()
    fin = np.isfinite(W)
    right, left = np.full(W.size, np.nan), np.full(W.size, np.nan)
    if fin.any():
        f = np.flatnonzero(fin)
        right[f], left[f] = load_slopes(S[f], hr[f], peak[f], lo, hi, cols.take(f))
    Wg = W.reshape(n, g)
    tops = optim.grid_maxima(Wg) & np.isfinite(Wg)
    rg, lg = right.reshape(n, g), left.reshape(n, g)
    cells = (tops[:, :-1] | tops[:, 1:]) | ((rg[:, :-1] > 0) & (lg[:, 1:] < 0))
    cells &= np.isfinite(Wg[:, :-1]) | np.isfinite(Wg[:, 1:])
    cells &= grid[:, 1:] > grid[:, :-1]
    out = (np.full(n, -np.inf), np.full(n, np.nan), np.full(n, np.nan), np.zeros(n, bool))
    pi, ci = np.nonzero(cells)
    if pi.size == 0:
        return out
    a, c = grid[pi, ci], grid[pi, ci + 1]
    lg_ = last.reshape(n, g)
    hint = (np.minimum(lg_[pi, ci], lg_[pi, ci + 1]), np.maximum(lg_[pi, ci], lg_[pi, ci + 1]))
    hrg = hr.reshape(n, g)
    x0 = np.where(np.isfinite(hrg[pi, ci]), hrg[pi, ci], hrg[pi, ci + 1])
    q = SEARCH_POINTS
    t = np.linspace(0.0, 1.0, q)
    bw, bs, bh, bp = (np.full(pi.size, -np.inf), a.copy(), np.full(pi.size, np.nan),
                      np.zeros(pi.size, bool))
    sub = wheels.take(np.repeat(pi, q))
    for _ in range(SEARCH_ROUNDS):
        xs = (a[:, None] + (c - a)[:, None] * t[None, :]).ravel()
        fw, fh, fp = slip_loads(xs, sub, (np.repeat(hint[0], q), np.repeat(hint[1], q)),
                            np.repeat(x0, q))[:3]
        fw = fw.reshape(-1, q)
        j = np.argmax(fw, axis=1)
        rows = np.arange(pi.size)
        at = rows * q + j
        better = fw[rows, j] > bw
        bw = np.where(better, fw[rows, j], bw)
        bs = np.where(better, xs[at], bs)
        bh = np.where(better, fh[at], bh)
        bp = np.where(better, fp[at], bp)
        x0 = np.where(np.isfinite(bh), bh, x0)
        step = (c - a) / (q - 1)
        a, c = np.maximum(bs - step, a), np.minimum(bs + step, c)
    # a parabola through the best point and its neighbours of the last round
    xs = xs.reshape(-1, q)
    jl, jr = np.maximum(j - 1, 0), np.minimum(j + 1, q - 1)
    rows = np.arange(pi.size)
    x_l, x_m, x_r = xs[rows, jl], xs[rows, j], xs[rows, jr]
    f_l, f_m, f_r = fw[rows, jl], fw[rows, j], fw[rows, jr]
    with np.errstate(divide="ignore", invalid="ignore"):
        den = (f_l - 2 * f_m + f_r)
        vertex = x_m + 0.5 * (x_r - x_m) * (f_l - f_r) / den
    inner = (jl < j) & (j < jr) & (den < 0) & np.isfinite(vertex)
    vertex = np.where(inner, np.clip(vertex, x_l, x_r), bs)
    # the vertex, checked with a full scan (the hint may not hold everywhere)
    fw, fh, fp = slip_loads(vertex, wheels.take(pi), x0=bh)[:3]
    use = fw >= bw
    bw, bs = np.where(use, fw, bw), np.where(use, vertex, bs)
    bh, bp = np.where(use, fh, bh), np.where(use, fp, bp)
    redo = ~use  # the best of the rounds, checked with a full scan too
    if redo.any():
        k = np.flatnonzero(redo)
        fw2, fh2, fp2 = slip_loads(bs[k], wheels.take(pi[k]), x0=bh[k])[:3]
        bw[k], bh[k], bp[k] = fw2, fh2, fp2
    order = np.argsort(bw)
    best, s_best, hr_best, peak_best = out
    w = pi[order]
    best[w], s_best[w], hr_best[w], peak_best[w] = bw[order], bs[order], bh[order], bp[order]
    return best, s_best, hr_best, peak_best


def _certify(W, s, grid, wh: Wheels):
    """At W(1 - tol) the first equilibrium at s pulls; at W(1 + tol) neither it nor any
    slip of the grid does (or the load is not carried there)."""
    n, g = grid.shape
    lo_w, hi_w = W * (1 - LOAD_RTOL), W * (1 + LOAD_RTOL)
    S = np.concatenate([s[:, None], s[:, None], grid], axis=1)  # below, above, grid
    m = S.shape[1]
    loads = np.concatenate([lo_w[:, None], np.repeat(hi_w[:, None], m - 1, axis=1)], axis=1)
    sub = wh if wh.shared else wh.take(np.repeat(np.arange(n), m))
    eq = first_equilibrium(loads.ravel(), S.ravel(), sub.r, sub.b, sub.P)
    h = np.where(eq.carried, eq.sinkage, 0.5 * (sub.r if sub.shared else sub.r))
    dp = evaluate("forces", h, S.ravel(), sub.r, sub.b, sub.P)[0]
    dp = np.where(eq.carried, dp, -np.inf).reshape(n, m)
    good = (dp[:, 0] >= 0) & (dp[:, 1:].max(axis=1) < 0)
    return good, {"dp_below": dp[:, 0], "dp_above": dp[:, 1],
                  "max_dp_above_grid": dp[:, 2:].max(axis=1)}
