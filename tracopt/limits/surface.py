"""Limit surfaces: the tractive limit over a grid of wheel radius and soil parameters.

The surface is solved as N independent limit problems (see :mod:`tracopt.limits.tractive`),
all at once: one vectorised bracketing scan (cheap quadrature), a few bisections, the
vectorised Newton solve of the KKT conditions started from the scan (the conditions
IPOPT solves in :func:`tracopt.tractive_limit`) and the same certificate as a single
limit (:func:`tracopt.limits.certify.settle`: branch and bound over slip above the
limit, a witness below, a restart from any slip basin found above). "no-limit" and
"no-traction" of the cheap scan are confirmed on the accurate model. A point that
fails any step is solved again by the IPOPT multi-start of :func:`tracopt.tractive_limit`,
and if that fails too it is NaN with its status.

**Neighbour start** (the default, ``start="neighbour"``). The grid is solved as lines
along its last axis; the first point of each line by the full method above, each next
point from its solved neighbours: h/r and the worst slip extrapolated linearly from
the two before it (constant after one, 0.995 after a "no-limit" neighbour). Only the
coarse rows from the cell of (prediction - :data:`NEIGHBOUR_MARGIN`) up to h/r = 0.995
are scanned: the bracket is the *last* coarse ratio with max_s DP >= 0, so rows below
the lowest nonnegative evaluated row cannot change it, and it is the full scan's
(evaluated on the same states) whenever an evaluated row is nonnegative; the
bisections are skipped and the polish starts from the prediction. The certificate is
the same call (:func:`tracopt.limits.certify.settle`), and any point where the
prediction's rows hold no nonnegative value, whose "no-limit" is not confirmed or
that fails the certificate goes to the full method (then IPOPT). A point's result
depends only on its line, so chunks of whole lines give the same numbers however
the sweep is cut and wherever it runs.

**Parallel and distributed sweeps** (docs/scaling.md): the lines are cut into chunks
run by :func:`tracopt.parallel.sweep.run_sweep`, serially, on local worker processes
(``workers=``, default all local cores for surfaces of at least
:data:`PARALLEL_POINTS` points) or on a Dask cluster (``scheduler=``), written into a
resumable folder of npz chunks with ``out=``. The numbers are bitwise those of the
serial run.
"""

from __future__ import annotations

import io
import itertools
import operator
import time
from dataclasses import dataclass, field

import numpy as np

from ..common import validation as v
from ..common.errors import InputError
from ..common.io import atomic_write_bytes, atomic_write_text, csv_text
from ..common.version import __version__
from ..model.contact import SCAN_QUADRATURE
from ..model.soil import Soil
from ..model.wheel import Wheel
from ..parallel.failures import SweepError, failed_message
from ..parallel.pool import resolve_workers
from ..parallel.store import sweep_hash
from ..parallel.sweep import chunk_bounds, run_sweep
from .certify import confirm_no_limit, confirm_no_traction, settle
from .result import MAX_RATIO, TractiveLimitError
from .scan import bracket, drawbar_pull, scan
from .slip import check_interval, slip_grid
from .tractive import tractive_limit

#: Soil parameters that can be swept; each becomes an axis of the surface.
SWEEPABLE = ("friction_angle", "shear_deformation_modulus", "cohesion", "n")


@dataclass(frozen=True)
class LimitSurface:
    """Tractive limits over a parameter grid.

    Attributes
    ----------
    axes : dict of str -> ndarray
        The swept parameters in axis order: ``radius`` [m] first, then soil
        parameters (friction_angle in degrees, shear_deformation_modulus in m, ...).
    sinkage_ratio : ndarray
        h/r at the limit, shape (len(axis) for each axis); NaN where no limit was found.
    slip : ndarray
        The worst slip at each point.
    status : ndarray of str
        "optimal", or why the point has no value ("no-traction", "no-limit",
        "solver-failed", "not-certified").
    soil : Soil
        The base soil (its other parameters are kept).
    width : float [m]
    slip_interval : tuple
    timings : dict
        Seconds spent per stage.
    """

    axes: dict
    sinkage_ratio: np.ndarray
    slip: np.ndarray
    status: np.ndarray
    soil: Soil
    width: float
    slip_interval: tuple
    timings: dict = field(default_factory=dict, compare=False)
    fallbacks: int = 0

    @property
    def shape(self):
        return self.sinkage_ratio.shape

    def points(self):
        """Rows (parameters..., sinkage_ratio, slip, status) over the whole grid."""
        names = list(self.axes)
        for idx in itertools.product(*(range(len(a)) for a in self.axes.values())):
            yield ({n: float(self.axes[n][i]) for n, i in zip(names, idx)},
                   float(self.sinkage_ratio[idx]), float(self.slip[idx]), str(self.status[idx]))

    def save_npz(self, path) -> None:
        """Write the surface and its parameters to ``path`` (.npz), whole or not at all."""
        buf = io.BytesIO()
        soil = self.soil.as_dict()
        np.savez(buf, sinkage_ratio=self.sinkage_ratio, slip=self.slip,
                 status=self.status.astype(str), axis_names=np.array(list(self.axes)),
                 width=self.width, slip_interval=np.array(self.slip_interval),
                 soil_name=self.soil.name, **{f"axis_{k}": v_ for k, v_ in self.axes.items()},
                 **{f"soil_{k}": v_ for k, v_ in soil.items()})
        atomic_write_bytes(path, buf.getvalue())

    def save_csv(self, path) -> None:
        """Write one row per grid point with all parameters, whole or not at all."""
        base = list(Soil.parameter_names)
        header = (["radius [m]", "width [m]"] + base
                  + ["slip_lo", "slip_hi", "sinkage_ratio", "worst_slip", "status"])
        rows = ([params["radius"], self.width,
                 *[params.get(k, getattr(self.soil, k)) for k in base], *self.slip_interval,
                 hr, s, st] for params, hr, s, st in self.points())
        atomic_write_text(path, csv_text(header, rows))


#: Surfaces of at least this many points use all local cores by default (``workers=None``):
#: below, starting the worker processes costs more than they save.
PARALLEL_POINTS = 8000

#: Largest chunk (points) of a sweep; chunks are whole lines of the last axis, and a
#: sweep on W workers is cut into at least 4 W chunks where the lines allow it (no-limit
#: points are cheap, so equal point counts are not equal work).
CHUNK_POINTS = 8000

#: The coarse rows of a neighbour start begin at the cell of (prediction - this margin).
NEIGHBOUR_MARGIN = 0.02

#: Ways to start a point: from its solved neighbour (default) or from the full scan.
STARTS = ("neighbour", "scan")


def limit_surface(soil: Soil, radius, friction_angle=None, shear_deformation_modulus=None,
                  width: float = 0.1, slip=(0.0, 1.0), *, cohesion=None, n=None,
                  progress: bool | None = None, chunk: int | None = None,
                  scan_slips: int = 9, start: str = "neighbour", workers: int | None = None,
                  scheduler=None, out=None) -> LimitSurface:
    """Tractive limit over a grid of radius and soil parameters.

    Parameters
    ----------
    soil : Soil
        Base soil; swept parameters replace its values, the others are kept.
    radius : array_like [m]
    friction_angle : array_like [deg], optional
    shear_deformation_modulus : array_like [m], optional
    width : float [m]
    slip : float or (float, float)
        As in :func:`tracopt.tractive_limit`; default the paper's definition over
        all driving slips [0, 1].
    cohesion : array_like [Pa], optional
    n : array_like, optional
        Further axes (after the first three, in this order).
    progress : bool, optional
        Show a progress bar (default: when stderr is a terminal).
    chunk : int, optional
        Points a chunk (a task, and a vectorised batch), rounded to whole lines of the
        last axis; default up to :data:`CHUNK_POINTS`, at least 4 chunks a worker.
    scan_slips : int
        Slips of the bracketing scan.
    start : {"neighbour", "scan"}
        Start each point from its solved neighbour on its line (default) or from the
        full coarse scan and bisection (module notes); both are certified alike.
    workers : int, optional
        Local worker processes; 1 is the serial path in this process; default all local
        cores (``$TRACOPT_WORKERS`` if set) for surfaces of at least
        :data:`PARALLEL_POINTS` points, else 1.
    scheduler : distributed.Client or str, optional
        Run the chunks on this Dask cluster (a client or an address
        ``tcp://host:8786``) instead of locally (``pip install 'tracopt[distributed]'``).
    out : str or os.PathLike, optional
        Write each finished chunk into this folder (docs/scaling.md); a folder that
        holds part of the same sweep is resumed: only the missing chunks are computed.

    Returns
    -------
    LimitSurface
        ``sinkage_ratio`` of shape (len(radius), len(friction_angle), len(K), ...) for
        the axes given. Every point is certified as a single limit is
        (:func:`tracopt.limits.certify.certify`), or NaN with its status. The numbers do
        not depend on ``chunk``, ``workers``, ``scheduler`` or ``out``.

    Raises
    ------
    InputError
        A bad value; an output folder that cannot be written or holds another sweep; a
        scheduler that cannot be reached.
    tracopt.parallel.failures.SweepError
        Chunks failed for good (their names in ``.failed``; the others are kept in
        ``out``).

    Examples
    --------
    >>> import tracopt
    >>> surf = tracopt.limit_surface(tracopt.soils.get("dry-sand"), radius=[0.1, 0.5],
    ...                              friction_angle=[25.0, 35.0], progress=False)
    >>> surf.sinkage_ratio.round(4).tolist(), surf.status.tolist()[0]
    ([[0.2725, 0.5373], [0.3689, 0.7382]], ['optimal', 'optimal'])
    """
    if not isinstance(soil, Soil):
        raise InputError(f"soil must be a tracopt.Soil, got {type(soil).__name__}")
    lo, hi = check_interval(slip)
    Wheel(float(np.min(radius)), width)  # validates width and the smallest radius
    if start not in STARTS:
        raise InputError(f"start must be one of {', '.join(STARTS)}, got {start!r}")
    scan_slips = _count("scan_slips", scan_slips, 2)
    sweeps = {}
    for name, vals in (("friction_angle", friction_angle),
                       ("shear_deformation_modulus", shear_deformation_modulus),
                       ("cohesion", cohesion), ("n", n)):
        if vals is not None:
            arr = np.atleast_1d(np.asarray(vals, float))
            for x in arr:  # every value must make a valid soil
                soil.replace(**{name: float(x)})
            sweeps[name] = arr
    rad = np.atleast_1d(np.asarray(radius, float))
    for x in rad:
        v.positive("radius", x, " m")
    spec = surface_spec(soil, rad, float(width), sweeps, (lo, hi), scan_slips, start)
    shape = tuple(len(a) for a in spec["axes"].values())
    total, line = int(np.prod(shape)), shape[-1]
    local = resolve_workers(workers, total, PARALLEL_POINTS) if scheduler is None else 1
    if chunk is None:
        target = min(CHUNK_POINTS, -(-total // (4 * local))) if local > 1 else CHUNK_POINTS
        chunk = max(target, line)
    else:
        chunk = _count("chunk", chunk, 1)
    bounds = chunk_bounds(total, chunk, line)
    run = run_sweep(surface_chunk, spec, bounds, workers=local, scheduler=scheduler,
                    out=out, shape=shape, progress=progress, label="limit surface",
                    warm=warm_kernels)
    if run.failed:
        raise SweepError(failed_message("limit surface", run.failed, out), run.failed)
    res = run.assemble()
    timings = {k[2:]: float(res[k].sum()) for k in res if k.startswith("t_")}
    return LimitSurface(dict(spec_axes(spec)), res["sinkage_ratio"].reshape(shape),
                        res["slip"].reshape(shape), res["status"].astype(str).reshape(shape),
                        soil, float(width), (lo, hi), timings, int(res["fallback"].sum()))


def surface_spec(soil: Soil, radius, width: float, sweeps: dict, slip, scan_slips: int,
                 start: str) -> dict:
    """The inputs of a surface as a small JSON-ready dict (what a worker rebuilds the
    points from, and what identifies the sweep in an output folder)."""
    axes = {"radius": [float(x) for x in radius]}
    axes.update({k: [float(x) for x in vals] for k, vals in sweeps.items()})
    return {"kind": "limit-surface", "soil": [float(x) for x in soil.parameter_vector()],
            "soil_name": soil.name, "axes": axes, "width": float(width),
            "slip": [float(slip[0]), float(slip[1])], "scan_slips": int(scan_slips),
            "start": start, "tracopt": __version__}


def spec_axes(spec: dict):
    """(name, ndarray) of the axes of a surface spec, radius first."""
    return [(k, np.asarray(vals, float)) for k, vals in spec["axes"].items()]


def spec_problems(spec: dict):
    """Radius, width and soil rows (N, 8) of every point of a surface spec, C order."""
    axes = spec_axes(spec)
    mesh = np.meshgrid(*(a for _, a in axes), indexing="ij")
    n = mesh[0].size
    P = np.tile(np.asarray(spec["soil"], float), (n, 1))
    for (k, _), m in zip(axes[1:], mesh[1:]):
        col = Soil.parameter_names.index(k)
        P[:, col] = np.radians(m.ravel()) if k == "friction_angle" else m.ravel()
    return mesh[0].ravel(), np.full(n, spec["width"]), P


_PROBLEMS: dict = {}


def surface_chunk(spec: dict, start: int, stop: int) -> dict:
    """The points [start, stop) of a surface spec (one task of a sweep; whole lines).

    Returns per-point arrays: sinkage_ratio, slip, status, fallback (IPOPT used) and the
    seconds of each stage spread over the chunk's points (``t_scan``, ...).
    """
    if spec.get("tracopt") != __version__:
        raise InputError(f"this worker runs tracopt {__version__}, the sweep was started "
                         f"with tracopt {spec.get('tracopt')}: install the same version")
    key = sweep_hash(spec)
    if key not in _PROBLEMS:  # rebuilt once per process and sweep
        _PROBLEMS.clear()
        _PROBLEMS[key] = spec_problems(spec)
    R, B, P = (x[start:stop] for x in _PROBLEMS[key])
    lo, hi = spec["slip"]
    soil = Soil.from_vector(spec["soil"], name=spec["soil_name"])
    t = dict.fromkeys(("scan", "settle", "status", "fallback"), 0.0)
    line = len(spec["axes"][list(spec["axes"])[-1]])
    if spec["start"] == "neighbour":
        hr, s, st, ipopt = _solve_lines(R, B, P, line, lo, hi, spec["scan_slips"], soil, t)
    else:
        hr, s, st, ipopt = _full_points(R, B, P, lo, hi, spec["scan_slips"], soil, t)
    m = stop - start
    out = {"sinkage_ratio": hr, "slip": s, "status": np.asarray(st, dtype="U16"),
           "fallback": ipopt}
    out.update({f"t_{k}": np.full(m, val / m) for k, val in t.items()})
    return out


def warm_kernels() -> None:
    """Load the compiled kernels of surfaces (run once in every worker process)."""
    from ..model import soils

    limit_surface(soils.get("dry-sand"), [0.1, 0.2], [25.0], [0.01], progress=False,
                  workers=1)


def _full_points(r, b, P, lo, hi, scan_slips, soil, t):
    """The full method on a batch, then IPOPT for its "retry" points."""
    hr, s, st, tt = _solve_chunk(r, b, P, lo, hi, scan_slips)
    for key, val in tt.items():
        t[key] += val
    ipopt = np.zeros(r.size, bool)
    for k in np.flatnonzero(st == "retry"):  # IPOPT multi-start for the rest
        ipopt[k] = True
        t4 = time.perf_counter()
        try:
            res = tractive_limit(Wheel(float(r[k]), float(b[k])), _soil_from_row(soil, P[k]),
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
    grid = scan(r, b, P, COARSE_RATIOS, slips, SCAN_QUADRATURE)
    m, status = bracket(grid, COARSE_RATIOS)
    st = status.astype(object)
    hr = np.full(r.size, np.nan)
    s = np.full(r.size, np.nan)
    idx = np.flatnonzero(status == "ok")
    t = {"scan": 0.0, "settle": 0.0, "status": 0.0}
    t1 = t0
    if idx.size:
        mi = m[idx]
        a_lo, a_hi = COARSE_RATIOS[mi], COARSE_RATIOS[mi + 1]
        s0 = slips[np.argmax(grid[idx, mi, :], axis=1)]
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


def _solve_lines(r, b, P, line, lo, hi, scan_slips, soil, t):
    """Limits of whole lines of ``line`` points (C order), each point started from its
    solved neighbours (module notes); the first of each line and every point the
    neighbour start gives up on by :func:`_full_points`."""
    ids = np.arange(r.size).reshape(-1, line)
    hr, s = np.full(r.size, np.nan), np.full(r.size, np.nan)
    st = np.empty(r.size, dtype=object)
    ipopt = np.zeros(r.size, bool)

    def full(k):
        hr[k], s[k], st[k], ipopt[k] = _full_points(r[k], b[k], P[k], lo, hi, scan_slips,
                                                     soil, t)

    full(ids[:, 0])
    for j in range(1, line):
        cur, prev = ids[:, j], ids[:, j - 1]
        ok = (st[prev] == "optimal") | (st[prev] == "no-limit")
        pred = np.where(st[prev] == "no-limit", MAX_RATIO, hr[prev])
        s_pred = s[prev].copy()
        if j >= 2:  # linear extrapolation from the two before
            prev2 = ids[:, j - 2]
            both = (st[prev] == "optimal") & (st[prev2] == "optimal")
            pred = np.where(both, 2 * hr[prev] - hr[prev2], pred)
            s_pred = np.where(both, np.clip(2 * s[prev] - s[prev2], lo, hi), s_pred)
        rest = cur[~ok]
        if ok.any():
            c = cur[ok]
            hr[c], s[c], st[c] = _neighbour_step(r[c], b[c], P[c], pred[ok], s_pred[ok], lo, hi,
                                                 scan_slips, t)
            rest = np.concatenate([rest, c[st[c] == "full"]])
        if rest.size:
            full(np.sort(rest))
    return hr, s, st, ipopt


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
    vals = drawbar_pull(COARSE_RATIOS[row][:, None], slips[None, :], r[pt][:, None],
                        b[pt][:, None], P[pt][:, None, :], SCAN_QUADRATURE)
    nonneg = vals.max(axis=1) >= 0
    m = np.full(n, -1)
    np.maximum.at(m, pt[nonneg], row[nonneg])  # the last coarse ratio with max_s DP >= 0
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


def _count(name: str, value, lo: int) -> int:
    """An integer >= lo, else an InputError naming ``name``."""
    try:
        k = -1 if isinstance(value, bool) else operator.index(value)
    except TypeError:
        k = lo - 1
    if k < lo:
        raise InputError(f"{name} must be an integer >= {lo}, got {value!r}")
    return k


def _soil_from_row(soil: Soil, row) -> Soil:
    return Soil.from_vector(row, name=soil.name)
