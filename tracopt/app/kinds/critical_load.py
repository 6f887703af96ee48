"""The "critical-load" kind of problem file (``tracopt run``): schema, parsing, solving.

The critical load W* of a fleet of wheel sizes on one soil: for every radius x width of
two grids, the largest wheel load at which the wheel still pulls (DP >= 0 at the
load-balance sinkage) at some slip of the set (:func:`tracopt.critical_load`, whose
vectorised grid form solves all sizes at once; docs/limits.md). Schema (every key
checked; docs/problems.md)::

    kind = "critical-load"
    [soil]                  # a built-in soil with overrides, or every parameter
    name = "lunar"
    [critical_load]
    radius = { start = 0.05, stop = 0.5, num = 10 }   # grid [m], strictly increasing
    width = [0.05, 0.1, 0.2]                          # grid [m], strictly increasing
    slip = [0.0, 1.0]       # one slip s or [lo, hi] (default [0, 1])

Output: ``critical_load.csv`` (one row a wheel), ``critical_load.npz`` (arrays of shape
(radii, widths)), ``critical_load.png`` (W* and the critical slip against r, one line a
width) and ``summary.json``. A size without a certified value is NaN with its status
("no-traction", "no-limit", "not-certified"), not an error.
"""

from __future__ import annotations

import io
from dataclasses import dataclass

import numpy as np

from ...common.io import atomic_savefig, atomic_write_bytes, atomic_write_text, csv_text
from ...limits.load_limit import CriticalLoadGrid, critical_load
from ...model.soil import Soil
from ...model.wheel import Wheel
from ..checks import SoilSpec, parse_soil
from ..problems import Problem, Solved, Work

SECTIONS = ("soil", "critical_load")
FORMATS = ("csv", "npz", "png")

_KEYS = ("radius", "width", "slip")
_BASE = "critical_load"


@dataclass(frozen=True)
class CriticalLoadProblem(Problem):
    """A critical-load problem file, parsed: the grids [m] and the slip set."""

    soil: SoilSpec
    radius: tuple
    width: tuple
    slip: object  # float or (lo, hi)


def parse(err, table: dict, common: dict) -> CriticalLoadProblem:
    """Validate the [soil] and [critical_load] sections (nothing is computed)."""
    soil = parse_soil(err, err.section(table, "soil"))
    sec = err.section(table, "critical_load")
    err.keys(sec, "[critical_load]", _KEYS, ("radius", "width"))
    grids = {}
    for key in ("radius", "width"):
        vals = err.grid(sec, "[critical_load]", key, increasing=True)
        for x in vals:
            if not x > 0.0:
                err.fail(f"[critical_load] {key} must be > 0 m, got {x:g}")
        grids[key] = vals
    for r in (grids["radius"][0], grids["radius"][-1]):  # the extremes make valid wheels
        for b in (grids["width"][0], grids["width"][-1]):
            err.api("[critical_load]", Wheel, r, b)
    slip = err.slip(sec.get("slip", [0.0, 1.0]), "[critical_load] slip")
    return CriticalLoadProblem(**common, soil=soil, radius=grids["radius"],
                               width=grids["width"], slip=slip)


def work(p: CriticalLoadProblem) -> Work:
    """The size of a critical-load problem: radius x width critical loads."""
    nr, nb = len(p.radius), len(p.width)
    return Work("critical-load", nr * nb,
                f"[critical_load] radius x width ({nr:,} x {nb:,})")


def solve(p: CriticalLoadProblem, progress) -> Solved:
    """The critical loads of every radius x width, their table, arrays and figure."""
    grid = critical_load(soil=p.soil.soil, radius=np.asarray(p.radius)[:, None],
                         width=np.asarray(p.width)[None, :], slip=p.slip, progress=progress,
                         max_points=len(p.radius) * len(p.width))  # checked by work()
    status, counts = np.unique(grid.status, return_counts=True)
    ok = grid.status == "optimal"
    results = {"shape": list(grid.shape), "points": int(grid.load.size),
               "slip_interval": list(grid.slip_interval),
               "status_counts": dict(zip(status.tolist(), counts.tolist())),
               "load_min": float(grid.load[ok].min()) if ok.any() else None,
               "load_max": float(grid.load[ok].max()) if ok.any() else None,
               "radius": list(p.radius), "width": list(p.width),
               "load": grid.load, "sinkage": grid.sinkage,
               "sinkage_ratio": grid.sinkage_ratio, "critical_slip": grid.slip,
               "status": grid.status}
    inputs = {"soil": p.soil.as_dict(), "radius": list(p.radius), "width": list(p.width),
              "slip": p.slip}
    lo, hi = grid.slip_interval
    where = f"s = {lo:g}" if lo == hi else f"s in [{lo:g}, {hi:g}]"
    lines = [f"  {len(p.radius)} radii x {len(p.width)} widths = {grid.load.size} wheels, "
             f"{where}: " + ", ".join(f"{c} {s}" for s, c in zip(status, counts))
             + (f"; W* from {results['load_min']:.6g} N to {results['load_max']:.6g} N"
                if ok.any() else "")]
    for i in sorted({0, len(p.radius) - 1}):
        for j in sorted({0, len(p.width) - 1}):
            lines.append(f"    r = {p.radius[i]:g} m, b = {p.width[j]:g} m: "
                         + (f"W* = {grid.load[i, j]:.6g} N at critical slip "
                            f"{grid.slip[i, j]:.4g}, h/r = {grid.sinkage_ratio[i, j]:.4f}"
                            if ok[i, j] else f"no value ({grid.status[i, j]})"))
    files = []
    if "csv" in p.output.formats:
        text = _csv(grid)
        files.append((f"{_BASE}.csv", lambda path: atomic_write_text(path, text)))
    if "npz" in p.output.formats:
        data = _npz(grid)
        files.append((f"{_BASE}.npz", lambda path: atomic_write_bytes(path, data)))
    if "png" in p.output.formats:
        fig = figure(grid, p.title)
        files.append((f"{_BASE}.png", lambda path: atomic_savefig(fig, path, dpi=110)))
    return Solved(grid, inputs, results, lines, files)


def _csv(grid: CriticalLoadGrid) -> str:
    names = list(Soil.parameter_names)
    soil = [getattr(grid.soil, k) for k in names]
    header = (["radius [m]", "width [m]"] + names
              + ["slip_lo", "slip_hi", "load [N]", "sinkage [m]", "sinkage_ratio",
                 "critical_slip", "status"])
    rows = ([r, b, *soil, *grid.slip_interval, w, h, hr, s, st] for r, b, w, h, hr, s, st in
            zip(*(np.ravel(a) for a in (grid.radius, grid.width, grid.load, grid.sinkage,
                                        grid.sinkage_ratio, grid.slip, grid.status))))
    return csv_text(header, rows)


def _npz(grid: CriticalLoadGrid) -> bytes:
    buf = io.BytesIO()
    np.savez(buf, radius=grid.radius[:, 0], width=grid.width[0, :], load=grid.load,
             sinkage=grid.sinkage, sinkage_ratio=grid.sinkage_ratio, slip=grid.slip,
             status=grid.status.astype(str), slip_interval=np.array(grid.slip_interval),
             soil_name=str(grid.soil.name or ""),
             **{f"soil_{k}": v for k, v in grid.soil.as_dict().items()})
    return buf.getvalue()


def _log_axis(axis, x) -> None:
    """A log axis labelled at 1, 2, 5 x 10^k (plain numbers) within the range of ``x``."""
    from matplotlib.ticker import FixedLocator, FuncFormatter, NullFormatter

    axis.axes.set_xscale("log")
    ticks = [m * 10.0 ** k for k in range(-3, 3) for m in (1, 2, 5)]
    ticks = [t for t in ticks if x[0] * 0.999 <= t <= x[-1] * 1.001]
    if len(ticks) >= 2:
        axis.set_major_locator(FixedLocator(ticks))
        axis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:g}"))
        axis.set_minor_formatter(NullFormatter())


def figure(grid: CriticalLoadGrid, title: str = ""):
    """W* (left) and the critical slip (right) against r, one line a width.

    With a single radius the lines run against the width instead. Sizes without a
    certified value are gaps (NaN), their statuses counted in the title. Returns a
    ``matplotlib.figure.Figure`` (object API, no pyplot).

    Examples
    --------
    >>> import tracopt
    >>> grid = tracopt.critical_load(soil=tracopt.soils.get("lunar"), radius=[[0.1], [0.2]],
    ...                              width=[[0.1]], slip=1.0)
    >>> len(figure(grid, "two wheels").axes)
    2
    """
    import matplotlib
    from matplotlib.figure import Figure

    r, b = grid.radius[:, 0], grid.width[0, :]
    load, slip = grid.load, grid.slip
    along_r = r.size > 1 or b.size == 1
    if not along_r:  # lines against the width, one a radius
        x, vals, load, slip = b, r, load.T, slip.T
        xlab, fmt = "wheel width b [m]", "r = {:g} m"
    else:
        x, vals = r, b
        xlab, fmt = "wheel radius r [m]", "b = {:g} m"
    fig = Figure(figsize=(11, 4.4), layout="constrained")
    ax_w, ax_s = fig.subplots(1, 2)
    cm = matplotlib.colormaps["viridis"]
    for j, v in enumerate(vals):
        col = cm(0.1 + 0.8 * j / max(len(vals) - 1, 1))
        ax_w.plot(x, load[:, j], "o-", ms=3, color=col, label=fmt.format(v))
        ax_s.plot(x, slip[:, j], "o-", ms=3, color=col, label=fmt.format(v))
    if np.nanmin(load, initial=np.inf) > 0 and np.nanmax(load, initial=0) > 0:
        ax_w.set_yscale("log")
    ax_w.set_ylabel("critical load W* [N]")
    ax_s.set_ylabel("critical slip s_c [-]")
    lo, hi = grid.slip_interval
    ax_s.set_ylim(lo - 0.05 * max(hi - lo, 0.1), hi + 0.05 * max(hi - lo, 0.1))
    for ax in (ax_w, ax_s):
        if x[0] > 0 and x[-1] >= 5 * x[0]:
            _log_axis(ax.xaxis, x)
        ax.set_xlabel(xlab)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    ax_w.set_title("(a) critical load: the heaviest load that still pulls", fontsize=10)
    ax_s.set_title("(b) the slip where it pulls last", fontsize=10)
    bad = {s: int(np.sum(grid.status == s)) for s in np.unique(grid.status) if s != "optimal"}
    where = f"s = {lo:g}" if lo == hi else f"s in [{lo:g}, {hi:g}]"
    note = ("; no value (gaps): " + ", ".join(f"{n} {s}" for s, n in bad.items())) if bad else ""
    fig.suptitle(f"{title or 'critical load'} ({grid.soil.name or 'soil'}, {where}){note}",
                 fontsize=10)
    return fig
