"""Limit surfaces: the tractive limit over a grid of wheel radius and soil parameters.

The surface is solved as N independent limit problems (see :mod:`tracopt.limits.tractive`),
all at once: one vectorised bracketing scan (cheap quadrature; its rows from the top,
those the curvature bound proves negative at every slip not evaluated at its slips), a
few bisections, the vectorised Newton solve of the KKT conditions started from the scan
(the conditions IPOPT solves in :func:`tracopt.tractive_limit`) and the same
certificate as a single limit (:func:`tracopt.limits.certify.settle`: branch and bound
over slip above the limit, a witness below, a restart from any slip basin found above).
"no-limit" and "no-traction" of the cheap scan are confirmed on the accurate model. A
point that fails any step is solved again by the IPOPT multi-start of
:func:`tracopt.tractive_limit`, and if that fails too it is NaN with its status.

**Neighbour start** (the default, ``start="neighbour"``). The grid is solved as lines
along its last axis. Every :data:`tracopt.limits.surface_points.STRIDE`-th point of a
line and its last are solved by the full method above; the others in rounds, each
point from the two solved points around it (4, then 2, then 1 apart), all lines of a
chunk in one batch a round: h/r and the worst slip interpolated linearly in the axis
value (one "optimal" neighbour: its values; two "no-limit" ones: 0.995). Only the coarse
rows from the cell of (prediction - 0.02) up to h/r = 0.995 are scanned: the bracket
is the *last* coarse ratio with max_s DP >= 0, so rows below the lowest nonnegative
evaluated row cannot change it, and it is the full scan's (the same states) whenever
an evaluated row is nonnegative (the rows above the prediction's cell are first tried
by :func:`tracopt.limits.surface_points.proven_negative`, the prediction's row by DP at
the scan slip nearest the predicted worst slip, the rows below it only where no row from
it up is nonnegative: the same bracket); the bisections are skipped and the polish
starts from the prediction. The certificate is the same call
(:func:`tracopt.limits.certify.settle`), "no-limit" is confirmed alike, and any point
whose rows hold no nonnegative value, or that fails the certificate, goes to the full
method (then IPOPT). A point's result depends only on its line, so chunks of whole
lines give the same numbers however the sweep is cut and wherever it runs.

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
import math
import operator
import time
from dataclasses import dataclass, field

import numpy as np

from ..common import validation as v
from ..common.errors import InputError
from ..common.io import atomic_write_bytes, atomic_write_text, csv_text
from ..common.version import __version__
from ..common.work import check_work
from ..model.soil import Soil
from ..model.wheel import Wheel
from ..parallel.failures import SweepError, failed_message
from ..parallel.pool import resolve_workers
from ..parallel.store import sweep_hash
from ..parallel.sweep import check_version, chunk_bounds, run_sweep
from .slip import check_interval
from .surface_points import solve_lines, solve_points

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
        Seconds spent per stage (wall clock, summed over the chunks), and ``cpu``: the
        CPU seconds of the chunks, summed over the processes that ran them.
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
        rows = ([params["radius"], params.get("width", self.width),
                 *[params.get(k, getattr(self.soil, k)) for k in base], *self.slip_interval,
                 hr, s, st] for params, hr, s, st in self.points())
        atomic_write_text(path, csv_text(header, rows))


#: Surfaces of at least this many points use all local cores by default (``workers=None``):
#: below, starting the worker processes (2-7 s on a loaded 2-core machine, once per
#: process) costs about what they save.
PARALLEL_POINTS = 20000

#: Largest chunk (points) of a sweep; chunks are whole lines of the last axis, and a
#: sweep on W workers is cut into at least 2 W chunks where the lines allow it. Larger
#: chunks cost less per point (every round of the neighbour start is one batch, whose
#: kernel calls have a fixed cost of ~0.2 ms each); more chunks balance the workers.
CHUNK_POINTS = 16000

#: Ways to start a point: from its solved neighbour (default) or from the full scan.
STARTS = ("neighbour", "scan")


def limit_surface(soil: Soil, radius, friction_angle=None, shear_deformation_modulus=None,
                  width: float = 0.1, slip=(0.0, 1.0), *, cohesion=None, n=None,
                  progress: bool | None = None, chunk: int | None = None,
                  scan_slips: int = 9, max_points: int | None = None, start: str = "neighbour",
                  workers: int | None = None, scheduler=None, out=None) -> LimitSurface:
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
        last axis; default up to :data:`CHUNK_POINTS`, at least 2 chunks a worker.
    scan_slips : int
        Slips of the bracketing scan, >= 2.
    max_points : int, optional
        Work limit: the most grid points (default 10^5, :mod:`tracopt.common.work`);
        a larger grid raises ``WorkLimitError`` before anything is allocated.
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
    if start not in STARTS:
        raise InputError(f"start must be one of {', '.join(STARTS)}, got {start!r}")
    scan_slips = v.count("scan_slips", scan_slips, 2)
    if chunk is not None:
        chunk = v.count("chunk", chunk)
    if radius is None:
        raise InputError("radius must be a number or a non-empty 1-d array of numbers [m], "
                         "got None")
    given = {"radius": radius, "friction_angle": friction_angle,
             "shear_deformation_modulus": shear_deformation_modulus, "cohesion": cohesion,
             "n": n}
    arrays = _grid_axes(given, "", "a limit surface", max_points)
    rad = arrays.pop("radius")
    for x in rad:  # validates width and every radius
        Wheel(float(x), width)
    sweeps = {}
    for name, arr in arrays.items():
        for x in arr:  # every value must make a valid soil
            soil.replace(**{name: float(x)})
        sweeps[name] = arr
    axes = {"radius": rad, **sweeps}
    return _limit_sweep(soil, axes, float(width), (lo, hi), scan_slips, start, chunk, workers,
                        scheduler, out, progress)


#: What :func:`limit_atlas` can sweep: the wheel's radius and width [m] and every soil
#: parameter (:attr:`tracopt.Soil.parameter_names`; the friction angle in degrees).
ATLAS_INPUTS = ("radius", "width") + Soil.parameter_names


def limit_atlas(soil: Soil, axes: dict, slip=(0.0, 1.0), *, progress: bool | None = None,
                chunk: int | None = None, scan_slips: int = 9, start: str = "neighbour",
                workers: int | None = None, scheduler=None, out=None,
                max_points: int | None = None) -> LimitSurface:
    """Tractive limit over a grid of any wheel and soil inputs (an atlas).

    Parameters
    ----------
    soil : Soil
        Base soil: the parameters that are not axes.
    axes : dict of str -> array_like
        The axes in order (the last is solved as lines, see the module notes), from
        :data:`ATLAS_INPUTS`; ``radius`` and ``width`` [m] must be given (one value is
        an axis of length 1).
    slip, progress, chunk, scan_slips, start, workers, scheduler, out, max_points
        As for :func:`limit_surface`.

    Returns
    -------
    LimitSurface
        With ``axes`` in the given order (``width`` among them; ``.width`` is its first
        value).

    Examples
    --------
    >>> import tracopt
    >>> atlas = limit_atlas(tracopt.soils.get("dry-sand"),
    ...                     {"radius": [0.1], "width": [0.1, 0.2], "k_phi": [1e6, 2e6]},
    ...                     progress=False)
    >>> atlas.shape, atlas.status.ravel().tolist().count("optimal")
    ((1, 2, 2), 4)
    """
    if not isinstance(soil, Soil):
        raise InputError(f"soil must be a tracopt.Soil, got {type(soil).__name__}")
    if not isinstance(axes, dict):
        raise InputError(f"axes must be a dict of input name -> values, got {axes!r}")
    lo, hi = check_interval(slip)
    if start not in STARTS:
        raise InputError(f"start must be one of {', '.join(STARTS)}, got {start!r}")
    for name in axes:
        if name not in ATLAS_INPUTS:
            raise InputError(f"atlas axis {name!r} is not an input; allowed: "
                             f"{', '.join(ATLAS_INPUTS)}")
    for name in ("radius", "width"):
        if name not in axes:
            raise InputError(f"an atlas needs a {name} axis (one value is an axis of length 1)")
    arrays = _grid_axes(axes, "atlas axis ", "a limit atlas", max_points)
    checked = {}
    for name, arr in arrays.items():
        for x in arr:
            if name in ("radius", "width"):
                v.positive(name, x, " m")
            else:
                soil.replace(**{name: float(x)})
        checked[name] = arr
    Wheel(float(checked["radius"].min()), float(checked["width"].min()))
    return _limit_sweep(soil, checked, None, (lo, hi), _count("scan_slips", scan_slips, 2),
                        start, chunk, workers, scheduler, out, progress)


def _grid_axes(given: dict, label: str, what: str, max_points) -> dict:
    """The axes of a surface or an atlas as 1-d float arrays (None: not an axis), checked
    (numbers, non-empty, no NaN) and sized against the work limit before anything else.

    Examples
    --------
    >>> _grid_axes({"radius": [0.1, 0.2], "n": None}, "", "a limit surface", None)
    {'radius': array([0.1, 0.2])}
    """
    arrays = {}
    for name, vals in given.items():
        if vals is None:
            continue
        arr = np.atleast_1d(v.real_array(f"{label}{name}", vals))
        if arr.ndim != 1 or arr.size == 0 or np.isnan(arr).any():
            raise InputError(f"{label}{name} must be a number or a non-empty 1-d array of "
                             f"numbers (no NaN), got {vals!r}")
        arrays[name] = arr
    sizes = [a.size for a in arrays.values()]
    check_work("surface", math.prod(sizes), max_points,
               what=f"{what} of {' x '.join(map(str, sizes))} points")
    return arrays


def _limit_sweep(soil, axes, width, slip, scan_slips, start, chunk, workers, scheduler, out,
                 progress) -> LimitSurface:
    """Run the sweep of a surface or an atlas (axes checked) and assemble it."""
    lo, hi = slip
    spec = surface_spec(soil, axes, width, slip, scan_slips, start)
    shape = tuple(len(a) for a in spec["axes"].values())
    total, line = int(np.prod(shape)), shape[-1]
    local = resolve_workers(workers, total, PARALLEL_POINTS) if scheduler is None else 1
    if chunk is None:
        target = min(CHUNK_POINTS, -(-total // (2 * local))) if local > 1 else CHUNK_POINTS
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
    b = width if width is not None else float(spec["axes"]["width"][0])
    return LimitSurface(dict(spec_axes(spec)), res["sinkage_ratio"].reshape(shape),
                        res["slip"].reshape(shape), res["status"].astype(str).reshape(shape),
                        soil, b, (lo, hi), timings, int(res["fallback"].sum()))


def surface_spec(soil: Soil, axes: dict, width, slip, scan_slips: int, start: str) -> dict:
    """The inputs of a surface or an atlas as a small JSON-ready dict (what a worker
    rebuilds the points from, and what identifies the sweep in an output folder);
    ``width`` None when it is an axis."""
    return {"kind": "limit-surface", "soil": [float(x) for x in soil.parameter_vector()],
            "soil_name": soil.name,
            "axes": {k: [float(x) for x in vals] for k, vals in axes.items()},
            "width": None if width is None else float(width),
            "slip": [float(slip[0]), float(slip[1])], "scan_slips": int(scan_slips),
            "start": start, "tracopt": __version__}


def spec_axes(spec: dict):
    """(name, ndarray) of the axes of a surface spec, in order."""
    return [(k, np.asarray(vals, float)) for k, vals in spec["axes"].items()]


def spec_problems(spec: dict):
    """Radius, width and soil rows (N, 8) of every point of a surface spec, C order."""
    axes = spec_axes(spec)
    mesh = dict(zip((k for k, _ in axes),
                    (m.ravel() for m in np.meshgrid(*(a for _, a in axes), indexing="ij"))))
    n = int(np.prod([a.size for _, a in axes]))
    P = np.tile(np.asarray(spec["soil"], float), (n, 1))
    for k, m in mesh.items():
        if k not in ("radius", "width"):
            P[:, Soil.parameter_names.index(k)] = np.radians(m) if k == "friction_angle" else m
    b = mesh["width"] if "width" in mesh else np.full(n, spec["width"])
    return mesh["radius"], b, P


_PROBLEMS: dict = {}


def surface_chunk(spec: dict, start: int, stop: int) -> dict:
    """The points [start, stop) of a surface spec (one task of a sweep; whole lines).

    Returns per-point arrays: sinkage_ratio, slip, status, fallback (IPOPT used) and the
    seconds of each stage spread over the chunk's points (``t_scan``, ...).
    """
    check_version(spec)
    key = sweep_hash(spec)
    if key not in _PROBLEMS:  # rebuilt once per process and sweep
        _PROBLEMS.clear()
        _PROBLEMS[key] = spec_problems(spec)
    R, B, P = (x[start:stop] for x in _PROBLEMS[key])
    lo, hi = spec["slip"]
    soil = Soil.from_vector(spec["soil"], name=spec["soil_name"])
    t = dict.fromkeys(("scan", "settle", "status", "fallback"), 0.0)
    cpu = time.process_time()
    axis = spec["axes"][list(spec["axes"])[-1]]
    if spec["start"] == "neighbour" and len(axis) > 2:
        hr, s, st, ipopt = solve_lines(R, B, P, axis, lo, hi, spec["scan_slips"], soil, t)
    else:
        hr, s, st, ipopt = solve_points(R, B, P, lo, hi, spec["scan_slips"], soil, t)
    m = stop - start
    out = {"sinkage_ratio": hr, "slip": s, "status": np.asarray(st, dtype="U16"),
           "fallback": ipopt}
    t["cpu"] = time.process_time() - cpu  # this chunk's CPU time (of its process)
    out.update({f"t_{k}": np.full(m, val / m) for k, val in t.items()})
    return out


def warm_kernels() -> None:
    """Load the compiled kernels of surfaces (run once in every worker process)."""
    from ..model import soils

    limit_surface(soils.get("dry-sand"), [0.1, 0.2], [25.0], [0.01], progress=False,
                  workers=1)


def _count(name: str, value, lo: int) -> int:
    """An integer >= lo, else an InputError naming ``name``."""
    try:
        k = -1 if isinstance(value, bool) else operator.index(value)
    except TypeError:
        k = lo - 1
    if k < lo:
        raise InputError(f"{name} must be an integer >= {lo}, got {value!r}")
    return k
