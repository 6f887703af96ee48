"""Solving a parsed problem and writing its results (``tracopt run``).

:func:`solve` takes a problem of :func:`tracopt.app.problems.load_problem`, checks its size
against the work limit (:func:`work`), calls the solver of its kind (the built-in kinds
here, the others in :mod:`tracopt.app.kinds`), and only when everything is computed
writes the files into a temporary folder, ``summary.json`` last, which then replaces the
output folder (:func:`tracopt.common.io.output_folder`): the folder holds the previous
results or the new ones, never a mix, also when the run is interrupted. The
solvers call only the public API (:func:`tracopt.tractive_limit`,
:func:`tracopt.limit_surface`, :func:`tracopt.wheel_forces`,
:func:`tracopt.sinkage_for_load`, :func:`tracopt.app.report.write_report`).
"""

from __future__ import annotations

import dataclasses
import io
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..common.errors import InputError, OutputError, SolverError, WorkLimitError
from ..common.io import (
    atomic_savefig,
    atomic_write_bytes,
    atomic_write_json,
    atomic_write_text,
    csv_text,
    jsonable,
    output_folder,
)
from ..common.work import check_work
from ..limits.surface import limit_surface
from ..limits.tractive import TractiveLimitError, tractive_limit
from ..numeric.forces import wheel_forces
from ..numeric.loadbalance import sinkage_for_load
from .figures import curves_figure, surface_figure
from .problems import (
    ForcesProblem,
    LimitProblem,
    Problem,
    ProblemError,
    ReportProblem,
    RunOptions,
    SinkageProblem,
    Solved,
    SurfaceProblem,
    Work,
    plugin_module,
)

__all__ = ["RunResult", "check_size", "solve", "work"]


@dataclass(frozen=True)
class RunResult:
    """What :func:`solve` computed and wrote.

    Attributes
    ----------
    problem : Problem
    out : Path
        The output folder.
    files : tuple of str
        Files written in ``out``, ``summary.json`` last.
    summary : dict
        The content of ``summary.json`` (JSON-ready).
    text : str
        A short human-readable summary.
    data : object
        The API result: a list of LimitResult, a LimitSurface, a ForceResult, ...
    """

    problem: Problem
    out: Path
    files: tuple
    summary: dict
    text: str
    data: object = field(default=None, compare=False)


def solve(problem: Problem, out=None, *, progress: bool | None = None, workers=None,
          scheduler=None, chunks=None) -> RunResult:
    """Solve a problem and write its results.

    Parameters
    ----------
    problem : Problem
        From :func:`tracopt.app.problems.load_problem` or ``parse_problem``.
    out : str or os.PathLike, optional
        Output folder; default the problem's ``[output] dir``.
    progress : bool, optional
        Progress bar for limit surfaces and the report (default: when stderr is a
        terminal).
    workers, scheduler, chunks : optional
        Override the problem's ``[run]`` (:class:`tracopt.app.problems.RunOptions`):
        local worker processes, a Dask scheduler address, the folder of a sweep's
        resumable chunks (docs/scaling.md).

    Returns
    -------
    RunResult

    Raises
    ------
    ProblemError
        A value the model rejects (an InputError, e.g. a load the wheel cannot carry),
        named with the problem's file.
    tracopt.common.errors.WorkLimitError
        The problem is bigger than its work limit (:func:`work`), before anything is
        computed.
    tracopt.common.errors.SolverError
        A failed computation, e.g. a tractive limit that does not exist or could not be
        certified (``.status``), its message starting with the problem's file.
    tracopt.common.errors.OutputError
        The results cannot be written; the output folder is left as it was.

    Examples
    --------
    >>> import tempfile
    >>> from tracopt.app.problems import parse_problem
    >>> problem = parse_problem({"kind": "forces", "wheel": {"radius": 0.1, "width": 0.1},
    ...                          "soil": {"name": "dry-sand"},
    ...                          "forces": {"sinkage_ratio": 0.1, "slip": [0.0, 0.5, 1.0]},
    ...                          "output": {"formats": ["csv"]}})
    >>> with tempfile.TemporaryDirectory() as tmp:
    ...     result = solve(problem, out=tmp)
    >>> result.files
    ('forces.csv', 'summary.json')
    >>> result.data.drawbar_pull.shape, result.summary["kind"]
    ((1, 3), 'forces')
    """
    out = Path(out) if out is not None else problem.output.dir
    problem = with_run_options(problem, workers, scheduler, chunks)
    head = {"problem": problem.origin, "kind": problem.kind, "title": problem.title,
            "out": str(out)}
    plugin = plugin_module(problem.kind)
    check_size(problem)
    with output_folder(out) as folder:  # replaces ``out`` when everything is written
        if isinstance(problem, ReportProblem):
            from .report import write_report  # matplotlib only when needed

            rep = write_report(out, progress=progress)  # into ``folder`` (nested, see io)
            solved = Solved(rep, {}, {k: v for k, v in rep.items() if k != "text"},
                            (rep["text"],))
            names = list(rep["files"])
        else:
            solver = plugin.solve if plugin is not None else _SOLVERS[type(problem)]
            try:
                solved = solver(problem, progress)
            except (ProblemError, OutputError, WorkLimitError):  # named already
                raise
            except InputError as exc:  # e.g. LoadNotCarriedError: the file asked for it
                raise ProblemError(problem.origin, str(exc)) from exc
            except SolverError as exc:  # e.g. no tractive limit: name the file
                named = _named(exc, problem.origin)
                if named is exc:
                    raise
                raise named from exc
            names = []
        for name, write in solved.files:  # everything is computed: now write, each whole
            write(folder / name)
            names.append(name)
        names.append("summary.json")
        top = solved.results if plugin is not None else {}
        summary = jsonable({**head, "files": names, "inputs": solved.inputs,
                            "results": solved.results, **top})
        atomic_write_json(folder / "summary.json", summary)
    label = problem.title or f"{problem.kind} problem {problem.origin}"
    text = "\n".join([f"{label}\nresults in {out}/ ({', '.join(names)})", *solved.lines])
    return RunResult(problem, out, tuple(names), summary, text, solved.data)


def work(problem: Problem) -> Work | None:
    """The size of ``problem`` for its work limit (None: a kind without a bound).

    Built-in kinds: forces and sinkage count their grid states, limit and
    limit-surface their tractive limits; a kind of :mod:`tracopt.app.kinds` gives its
    own with an optional ``work(problem)``.

    Examples
    --------
    >>> from tracopt.app.problems import parse_problem
    >>> p = parse_problem({"kind": "forces", "wheel": {"radius": 0.1, "width": 0.1},
    ...                    "soil": {"name": "lunar"},
    ...                    "forces": {"sinkage_ratio": [0.1, 0.2], "slip": [0.0, 0.5, 1.0]}})
    >>> work(p)
    Work(kind='forces', points=6, what='[forces] sinkage x slip (2 x 3)')
    """
    if isinstance(problem, ForcesProblem):
        return Work("forces", len(problem.sinkage) * len(problem.slip),
                    f"[forces] sinkage x slip ({len(problem.sinkage)} x {len(problem.slip)})")
    if isinstance(problem, SinkageProblem):
        return Work("sinkage", len(problem.load) * len(problem.slip),
                    f"[sinkage] load x slip ({len(problem.load)} x {len(problem.slip)})")
    if isinstance(problem, SurfaceProblem):
        sizes = [len(v) for _, v in problem.axes]
        return Work("surface", math.prod(sizes),
                    f"[surface] {' x '.join(k for k, _ in problem.axes)} "
                    f"({' x '.join(map(str, sizes))})")
    if isinstance(problem, LimitProblem):
        return Work("surface", len(problem.slips), f"[limit] ({len(problem.slips)} entries)")
    plugin = plugin_module(problem.kind)
    size = getattr(plugin, "work", None)
    return size(problem) if size is not None else None


def check_size(problem: Problem) -> None:
    """Refuse a problem bigger than its work limit (:func:`work`, ``problem.max_points``).

    Raises
    ------
    tracopt.common.errors.WorkLimitError
        Its message starts with the problem's file and says how to raise the limit.

    Examples
    --------
    >>> from tracopt.app.problems import parse_problem
    >>> p = parse_problem({"kind": "forces", "wheel": {"radius": 0.1, "width": 0.1},
    ...                    "soil": {"name": "lunar"}, "limits": {"max_points": 5},
    ...                    "forces": {"sinkage_ratio": [0.1, 0.2], "slip": [0.0, 0.5, 1.0]}})
    >>> check_size(p)
    Traceback (most recent call last):
    ...
    tracopt.common.errors.WorkLimitError: ...
    """
    size = work(problem)
    if size is None:
        return
    try:
        check_work(size.kind, size.points, problem.max_points, what=size.what, how="file")
    except WorkLimitError as exc:
        raise WorkLimitError(f"{problem.origin}: {exc}") from None


def _named(exc: SolverError, origin: str) -> SolverError:
    """``exc`` with its message starting with the problem's file (same class, status)."""
    if str(exc).startswith(f"{origin}:"):
        return exc
    try:
        return type(exc)(f"{origin}: {exc}", exc.status)
    except TypeError:  # a subclass with another constructor
        return SolverError(f"{origin}: {exc}", exc.status)


def with_run_options(problem: Problem, workers=None, scheduler=None, chunks=None) -> Problem:
    """``problem`` with its ``[run]`` options overridden where a value is given."""
    run = problem.run
    if workers is not None:
        from ..parallel.pool import resolve_workers

        try:
            resolve_workers(workers)
        except InputError as exc:
            raise ProblemError(problem.origin, f"--workers: {exc}") from None
    new = RunOptions(workers if workers is not None else run.workers,
                     scheduler if scheduler is not None else run.scheduler,
                     Path(chunks) if chunks is not None else run.chunks)
    return problem if new == run else dataclasses.replace(problem, run=new)


def _npz_writer(arrays: dict):
    def write(path):
        buf = io.BytesIO()
        np.savez(buf, **arrays)
        atomic_write_bytes(path, buf.getvalue())
    return write


def _wheel_soil(p) -> dict:
    return {"wheel": {"radius": p.wheel.radius, "width": p.wheel.width},
            "soil": p.soil.as_dict()}


def _solve_limit(p: LimitProblem, progress):
    res = []
    for slip in p.slips:
        try:
            res.append(tractive_limit(p.wheel, p.soil.soil, slip))
        except TractiveLimitError as exc:
            raise TractiveLimitError(f"{p.origin}: [limit] {_slip_text(slip)}: {exc}",
                                     exc.status) from None
    rows = [{"definition": r.definition, "slip_interval": r.slip_interval,
             "sinkage_ratio": r.sinkage_ratio, "sinkage": r.sinkage, "worst_slip": r.slip,
             "entry_angle_deg": math.degrees(r.entry_angle), "status": r.status,
             "starts": r.starts} for r in res]
    lines = [f"  {_slip_text(r['slip_interval'])}: h/r = {r['sinkage_ratio']:.9f} "
             f"(h = {1e3 * r['sinkage']:.4g} mm, theta_f = {r['entry_angle_deg']:.3f} deg), "
             f"worst slip {r['worst_slip']:.6g}, {r['status']}" for r in rows]
    files = []
    if "csv" in p.output.formats:
        text = csv_text(["definition", "slip_lo", "slip_hi", "radius [m]", "width [m]",
                         "sinkage_ratio", "sinkage [m]", "worst_slip", "entry_angle [deg]",
                         "status"],
                        [[r["definition"], *map(float, r["slip_interval"]), p.wheel.radius,
                          p.wheel.width, r["sinkage_ratio"], r["sinkage"], r["worst_slip"],
                          r["entry_angle_deg"], r["status"]] for r in rows])
        files.append(("limits.csv", lambda path: atomic_write_text(path, text)))
    return Solved(res, _wheel_soil(p), {"limits": rows}, lines, files)


def _slip_text(slip) -> str:
    if isinstance(slip, tuple) and slip[0] != slip[1]:
        return f"s in [{slip[0]:g}, {slip[1]:g}]"
    return f"s = {slip[0] if isinstance(slip, tuple) else slip:g}"


def _solve_surface(p: SurfaceProblem, progress):
    axes = dict(p.axes)
    surf = limit_surface(p.soil.soil, radius=list(axes.pop("radius")), width=p.width,
                         slip=p.slip, progress=progress, workers=p.run.workers,
                         scheduler=p.run.scheduler, out=p.run.chunks,
                         max_points=math.prod(len(v) for _, v in p.axes),  # checked by work()
                         **{k: list(v) for k, v in axes.items()})
    hr = surf.sinkage_ratio[np.isfinite(surf.sinkage_ratio)]
    status, counts = np.unique(surf.status, return_counts=True)
    results = {"shape": list(surf.shape), "points": int(surf.sinkage_ratio.size),
               "status": dict(zip(status.tolist(), counts.tolist())),
               "sinkage_ratio_min": float(hr.min()) if hr.size else None,
               "sinkage_ratio_max": float(hr.max()) if hr.size else None,
               "slip_interval": list(surf.slip_interval), "timings_s": surf.timings,
               "fallbacks": surf.fallbacks}
    inputs = {"soil": p.soil.as_dict(), "width": p.width, "slip": p.slip,
              "axes": {k: list(v) for k, v in p.axes}}
    t = sum(v for k, v in surf.timings.items() if k != "cpu")
    lines = [f"  {' x '.join(map(str, surf.shape))} = {surf.sinkage_ratio.size} points "
             f"({', '.join(surf.axes)}): "
             + ", ".join(f"{c} {s}" for s, c in results["status"].items())
             + (f"; h/r from {hr.min():.4f} to {hr.max():.4f}" if hr.size else "")
             + f"; {t:.1f} s, {surf.fallbacks} IPOPT fallbacks"]
    files = []
    if "npz" in p.output.formats:
        files.append(("surface.npz", surf.save_npz))
    if "csv" in p.output.formats:
        files.append(("surface.csv", surf.save_csv))
    if "png" in p.output.formats:
        fig = surface_figure(surf, p.title)
        files.append(("surface.png", lambda path: atomic_savefig(fig, path, dpi=110)))
    return Solved(surf, inputs, results, lines, files)


def _solve_forces(p: ForcesProblem, progress):
    h = np.asarray(p.sinkage)[:, None]
    s = np.asarray(p.slip)[None, :]
    res = wheel_forces(p.wheel, p.soil.soil, h, s, workers=p.run.workers)
    hh, ss = np.broadcast_arrays(h, s)
    cols = {"sinkage": hh, "sinkage_ratio": hh / p.wheel.radius, "slip": ss,
            "drawbar_pull": res.drawbar_pull, "vertical_force": res.vertical_force,
            "torque": res.torque, "entry_angle_deg": np.degrees(res.entry_angle),
            "max_stress_angle_deg": np.degrees(res.max_stress_angle)}
    results = {k: v.tolist() for k, v in cols.items()}
    lines = [(f"  {hh.size} states ({h.size} sinkages x {s.size} slips): DP from "
              f"{res.drawbar_pull.min():.4g} to {res.drawbar_pull.max():.4g} N, Fz from "
              f"{res.vertical_force.min():.4g} to {res.vertical_force.max():.4g} N")]
    files = []
    if "csv" in p.output.formats:
        text = csv_text(["sinkage [m]", "sinkage_ratio", "slip", "drawbar_pull [N]",
                         "vertical_force [N]", "torque [N m]", "entry_angle [deg]",
                         "max_stress_angle [deg]"], zip(*(c.ravel() for c in cols.values())))
        files.append(("forces.csv", lambda path: atomic_write_text(path, text)))
    if "npz" in p.output.formats:
        files.append(("forces.npz", _npz_writer(cols)))
    if "png" in p.output.formats:
        fig = curves_figure(p, ss[0], [(f"h/r = {x:.3g}", y, z) for x, y, z in
                                        zip(hh[:, 0] / p.wheel.radius, res.drawbar_pull,
                                            res.vertical_force)],
                             "vertical force Fz [N]")
        files.append(("forces.png", lambda path: atomic_savefig(fig, path, dpi=110)))
    return Solved(res, {**_wheel_soil(p), "sinkage": p.sinkage, "slip": p.slip}, results,
                  lines, files)


def _solve_sinkage(p: SinkageProblem, progress):
    w = np.asarray(p.load)[:, None]
    s = np.asarray(p.slip)[None, :]
    ww, ss = np.broadcast_arrays(w, s)
    h = sinkage_for_load(p.wheel, p.soil.soil, ww, ss, workers=p.run.workers)
    res = wheel_forces(p.wheel, p.soil.soil, h, ss, workers=p.run.workers)
    cols = {"load": ww, "slip": ss, "sinkage": h, "sinkage_ratio": h / p.wheel.radius,
            "drawbar_pull": res.drawbar_pull, "torque": res.torque}
    results = {k: np.asarray(v).tolist() for k, v in cols.items()}
    lines = [f"  W = {x:g} N: h/r from {r.min():.4f} to {r.max():.4f}, DP from "
             f"{d.min():.4g} to {d.max():.4g} N"
             for x, r, d in zip(p.load, cols["sinkage_ratio"], res.drawbar_pull)]
    files = []
    if "csv" in p.output.formats:
        text = csv_text(["load [N]", "slip", "sinkage [m]", "sinkage_ratio", "drawbar_pull [N]",
                         "torque [N m]"], zip(*(np.ravel(c) for c in cols.values())))
        files.append(("sinkage.csv", lambda path: atomic_write_text(path, text)))
    if "npz" in p.output.formats:
        files.append(("sinkage.npz", _npz_writer(cols)))
    if "png" in p.output.formats:
        fig = curves_figure(p, ss[0], [(f"W = {x:g} N", d, r) for x, d, r in
                                        zip(p.load, res.drawbar_pull, cols["sinkage_ratio"])],
                             "sinkage ratio h/r [-]")
        files.append(("sinkage.png", lambda path: atomic_savefig(fig, path, dpi=110)))
    return Solved(res, {**_wheel_soil(p), "load": p.load, "slip": p.slip}, results,
                  lines, files)


_SOLVERS = {LimitProblem: _solve_limit, SurfaceProblem: _solve_surface,
            ForcesProblem: _solve_forces, SinkageProblem: _solve_sinkage}
