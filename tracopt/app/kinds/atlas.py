"""The "atlas" kind of problem file (``tracopt run``): limits over any wheel and soil inputs.

Schema (every key checked; docs/scaling.md)::

    kind = "atlas"
    [soil]                         # the base soil: a name and overrides, as elsewhere
    name = "dry-sand"
    [atlas]
    radius = { start = 0.05, stop = 0.5, num = 10 }   # m, required (a grid)
    width = [0.1, 0.2]             # m, a grid (default 0.1)
    friction_angle = { start = 25.0, stop = 40.0, num = 10 }   # any soil parameter as
    k_phi = [5e5, 1e6, 2e6]        # a grid (tracopt.Soil.parameter_names; phi in deg)
    limits = [[0.0, 1.0], 1.0]     # the definitions: [lo, hi] an interval, s a slip
                                   # (default [[0.0, 1.0]])
    critical_load = false          # also the critical load per point and definition
    start = "neighbour"            # or "scan" (tracopt.limit_surface)
    [run]                          # optional: workers, scheduler, chunks (docs/scaling.md)

The axes are the inputs in the file's order, those with a single value first (the last
axis is solved as lines, from neighbours). Results: ``atlas.npz`` (axes and, per
definition, h/r, worst slip, status and the critical load), ``atlas.csv`` (one row a
point) and ``atlas.png`` (pairwise slices of h/r through the middle of the other axes,
and the table of statuses); ``summary.json`` has the status counts and ranges.
"""

from __future__ import annotations

import io
import itertools
from dataclasses import dataclass

import numpy as np

from ...common.io import atomic_savefig, atomic_write_bytes, atomic_write_text, csv_text
from ...limits.load_limit import critical_load_atlas
from ...limits.surface import ATLAS_INPUTS, STARTS, limit_atlas
from ...model.soil import Soil
from ..checks import parse_soil
from ..problems import Problem, Solved, Work

SECTIONS = ("soil", "atlas")
FORMATS = ("npz", "csv", "png")

_OPTIONS = ("limits", "critical_load", "start")

#: Largest number of pairwise slices drawn.
MAX_PANELS = 6


@dataclass(frozen=True)
class AtlasProblem(Problem):
    """An atlas problem file, parsed: ``axes`` ((name, values), ...) in solving order."""

    soil: object  # SoilSpec
    axes: tuple
    limits: tuple
    critical_load: bool
    start: str


def parse(err, table: dict, common: dict) -> AtlasProblem:
    """Validate the [soil] and [atlas] sections of an atlas problem."""
    soil = parse_soil(err, err.section(table, "soil"))
    sec = err.section(table, "atlas")
    err.keys(sec, "[atlas]", ATLAS_INPUTS + _OPTIONS, ("radius",))
    axes = []
    for name in sec:
        if name in _OPTIONS:
            continue
        if name in dict(soil.overrides):
            err.fail(f"[atlas] {name} sweeps the {name} set in [soil]; set it in one place")
        vals = err.grid(sec, "[atlas]", name, increasing=True)
        for x in vals:
            if name in ("radius", "width"):
                if not x > 0.0:
                    err.fail(f"[atlas] {name} must be > 0 m, got {x:g}")
            else:  # every value must make a valid soil
                err.api("[atlas]", soil.soil.replace, **{name: x})
        axes.append((name, vals))
    if "width" not in sec:
        axes.append(("width", (0.1,)))
    axes.sort(key=lambda a: len(a[1]) > 1)  # single values first (stable: file order)
    raw = sec.get("limits", [[0.0, 1.0]])
    if not isinstance(raw, list) or not raw:
        err.fail(f"[atlas] limits must be a non-empty list of slips s or intervals [lo, hi], "
                 f"got {raw!r}")
    limits = tuple(dict.fromkeys(err.slip(x, "[atlas] limits entry") for x in raw))
    crit = sec.get("critical_load", False)
    if not isinstance(crit, bool):
        err.fail(f"[atlas] critical_load must be true or false, got {crit!r}")
    start = sec.get("start", "neighbour")
    if start not in STARTS:
        err.fail(f"[atlas] start must be one of {', '.join(STARTS)}, got {start!r}")
    return AtlasProblem(**common, soil=soil, axes=tuple(axes), limits=limits,
                        critical_load=crit, start=start)


def work(problem: AtlasProblem) -> Work:
    """The size of an atlas: its points x limit definitions (x 2 with critical loads)."""
    points = int(np.prod([len(v) for _, v in problem.axes]))
    n = len(problem.limits) * (2 if problem.critical_load else 1)
    return Work("surface", points * n,
                f"[atlas] {' x '.join(k for k, _ in problem.axes)} "
                f"({' x '.join(str(len(v)) for _, v in problem.axes)}) x {n} limit "
                f"definitions{' and critical loads' if problem.critical_load else ''}")


def tag(slip) -> str:
    """A short name of a limit definition: ``over_0_1`` for [0, 1], ``at_1`` for s = 1.

    Examples
    --------
    >>> tag((0.0, 1.0)), tag(1.0), tag((-0.5, 0.5))
    ('over_0_1', 'at_1', 'over_-0.5_0.5')
    """
    if isinstance(slip, tuple):
        return f"over_{slip[0]:g}_{slip[1]:g}"
    return f"at_{slip:g}"


def solve(problem: AtlasProblem, progress) -> Solved:
    """Solve every limit definition (and critical load) of an atlas problem."""
    axes = {k: list(v) for k, v in problem.axes}
    run = problem.run
    soil = problem.soil.soil
    shape = tuple(len(v) for v in axes.values())
    columns, results, lines = {}, {"shape": list(shape), "points": int(np.prod(shape)),
                                   "axes": list(axes), "limits": {}}, []
    surfaces = {}
    for slip in problem.limits:
        name = tag(slip)
        out = run.chunks / name if run.chunks is not None else None
        surf = limit_atlas(soil, axes, slip, progress=progress, start=problem.start,
                           workers=run.workers, scheduler=run.scheduler, out=out,
                           max_points=int(np.prod(shape)))  # checked by work()
        surfaces[name] = surf
        columns[f"sinkage_ratio_{name}"] = surf.sinkage_ratio
        columns[f"worst_slip_{name}"] = surf.slip
        columns[f"status_{name}"] = surf.status
        entry = {"slip": list(slip) if isinstance(slip, tuple) else slip,
                 "status": _counts(surf.status), "fallbacks": surf.fallbacks,
                 **_range("sinkage_ratio", surf.sinkage_ratio)}
        if problem.critical_load:
            crit = critical_load_atlas(soil, axes, slip, progress=progress,
                                       workers=run.workers, scheduler=run.scheduler,
                                       out=run.chunks / f"{name}-load" if run.chunks else None,
                                       max_points=int(np.prod(shape)))
            columns[f"critical_load_{name}"] = crit.load
            columns[f"critical_slip_{name}"] = crit.slip
            columns[f"critical_status_{name}"] = crit.status
            entry.update({"critical_status": _counts(crit.status),
                          **_range("critical_load", crit.load)})
        results["limits"][name] = entry
        lines.append(f"  {name}: " + ", ".join(f"{c} {s}" for s, c in entry["status"].items())
                     + (f"; h/r from {entry['sinkage_ratio_min']:.4f} to "
                        f"{entry['sinkage_ratio_max']:.4f}"
                        if entry["sinkage_ratio_min"] is not None else "")
                     + (f"; critical load from {entry['critical_load_min']:.4g} to "
                        f"{entry['critical_load_max']:.4g} N"
                        if entry.get("critical_load_min") is not None else ""))
    lines.insert(0, f"  {' x '.join(map(str, shape))} = {results['points']} points "
                    f"({', '.join(axes)})")
    inputs = {"soil": problem.soil.as_dict(), "axes": axes, "start": problem.start,
              "limits": [list(s) if isinstance(s, tuple) else s for s in problem.limits],
              "critical_load": problem.critical_load}
    files = []
    fmt = problem.output.formats
    if "npz" in fmt:
        files.append(("atlas.npz", _npz(axes, columns)))
    if "csv" in fmt:
        text = _csv(axes, soil, columns)
        files.append(("atlas.csv", lambda path: atomic_write_text(path, text)))
    if "png" in fmt:
        fig = atlas_figure(surfaces, results, problem.title)
        files.append(("atlas.png", lambda path: atomic_savefig(fig, path, dpi=110)))
    return Solved(surfaces, inputs, results, lines, files)


def _counts(status) -> dict:
    names, counts = np.unique(np.asarray(status).ravel(), return_counts=True)
    return dict(zip(names.tolist(), counts.tolist()))


def _range(name, values) -> dict:
    fin = np.asarray(values)[np.isfinite(values)]
    return {f"{name}_min": float(fin.min()) if fin.size else None,
            f"{name}_max": float(fin.max()) if fin.size else None}


def _npz(axes: dict, columns: dict):
    def write(path):
        buf = io.BytesIO()
        np.savez(buf, axis_names=np.array(list(axes)),
                 **{f"axis_{k}": np.asarray(v, float) for k, v in axes.items()},
                 **{k: (v.astype(str) if v.dtype.kind in "OU" else v) for k, v in columns.items()})
        atomic_write_bytes(path, buf.getvalue())
    return write


def _csv(axes: dict, soil: Soil, columns: dict) -> str:
    names = list(axes)
    base = [k for k in Soil.parameter_names if k not in axes]
    header = ([f"{k} [m]" if k in ("radius", "width") else k for k in names] + base
              + list(columns))
    flat = {k: np.asarray(v).ravel() for k, v in columns.items()}
    rows = []
    for i, idx in enumerate(itertools.product(*(range(len(v)) for v in axes.values()))):
        rows.append([axes[n][j] for n, j in zip(names, idx)]
                    + [getattr(soil, k) for k in base]
                    + [x.item() if hasattr(x, "item") else x for x in (c[i] for c in flat.values())])
    return csv_text(header, rows, nonfinite="")


def atlas_figure(surfaces: dict, results: dict, title: str = ""):
    """Pairwise slices of h/r at the limit (first definition) through the middle of the
    other axes, and the table of statuses of every definition.

    Returns a ``matplotlib.figure.Figure``.
    """
    from matplotlib.figure import Figure

    first = next(iter(surfaces.values()))
    names = list(first.axes)
    vary = [d for d, n in enumerate(names) if len(first.axes[n]) > 1]
    pairs = list(itertools.combinations(vary, 2))[:MAX_PANELS]
    if not pairs and vary:
        pairs = [(vary[0], None)]
    panels = max(len(pairs), 1) + 1
    cols = min(panels, 3)
    rows = -(-panels // cols)
    fig = Figure(figsize=(4.4 * cols, 3.6 * rows), layout="constrained")
    axs = fig.subplots(rows, cols, squeeze=False).ravel()
    for ax in axs[panels:]:
        ax.axis("off")
    axs = axs[:panels]
    hr = np.asarray(first.sinkage_ratio, float)
    mid = [len(first.axes[n]) // 2 for n in names]
    for ax, (i, j) in zip(axs, pairs):
        idx = list(mid)
        idx[i] = slice(None)
        if j is not None:
            idx[j] = slice(None)
        z = hr[tuple(idx)]
        xi = np.asarray(first.axes[names[i]])
        if j is None:
            ax.plot(xi, z, "o-")
            ax.set_ylabel("h/r at the limit [-]")
        else:
            xj = np.asarray(first.axes[names[j]])
            mesh = ax.pcolormesh(xi, xj, np.ma.masked_invalid(z).T, shading="nearest",
                                 cmap="viridis")
            fig.colorbar(mesh, ax=ax, label="h/r at the limit [-]")
            ax.set_ylabel(names[j])
        ax.set_xlabel(names[i])
        fixed = [f"{names[d]}={first.axes[names[d]][mid[d]]:.3g}" for d in vary
                 if d not in (i, j)]
        ax.set_title(", ".join(fixed) or "all points", fontsize=8)
    table = axs[-1]
    table.axis("off")
    statuses = sorted({s for e in results["limits"].values() for s in e["status"]})
    cells = [[str(e["status"].get(s, 0)) for s in statuses] for e in results["limits"].values()]
    table.table(cellText=cells, rowLabels=list(results["limits"]), colLabels=statuses,
                loc="center")
    table.set_title("points by status", fontsize=9)
    fig.suptitle(f"{title or 'tractive-limit atlas'} ({first.soil.name or 'soil'}, "
                 f"first definition: {next(iter(results['limits']))})", fontsize=10)
    return fig
