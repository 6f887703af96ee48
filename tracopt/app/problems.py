"""Declarative problem files: the schema, loading and validation (``tracopt run``).

A problem file states *what* to compute — a tractive limit, a limit surface, forces
over a grid of sinkage and slip, load-balance sinkage, the report, or one of the
kinds of :mod:`tracopt.app.kinds` (mpc, design, fit) — and where to put the results;
the schema is in ``docs/problems.md``. Data flows one way:

    TOML file --load_problem--> frozen Problem --tracopt.app.runner.solve--> RunResult + files

:func:`load_problem` checks every key and value before anything is solved: a misspelt
key or a bad value raises :class:`ProblemError` (an ``InputError``, also a ``ValueError``)
whose message names the file, the section, the key and what is allowed, e.g.
``problems/x.toml: unknown key 'raduis' in [wheel]; allowed: radius, width``.

Solving and writing is :func:`tracopt.app.runner.solve` (this module does not import
it); what a kind's solver returns for it is :class:`Solved`. The checks every kind
shares (the validator, ``[wheel]``, ``[soil]``) are in :mod:`tracopt.app.checks`, the
kinds defined next to their domain (mpc, design, fit) in :mod:`tracopt.app.kinds`.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass
from pathlib import Path

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10
    import tomli as tomllib

from ..common.errors import InputError
from ..common.work import max_points_value
from ..model.wheel import Wheel
from .checks import ProblemError, SoilSpec, Validator, did_you_mean, parse_soil, parse_wheel

__all__ = ["KINDS", "PLUGIN_KINDS", "ForcesProblem", "LimitProblem", "Output", "Problem",
           "ProblemError", "ReportProblem", "RunOptions", "SinkageProblem", "SoilSpec",
           "Solved", "SurfaceProblem", "Work", "load_problem", "parse_problem", "plugin_module"]

#: Problem kinds -> (sections required besides [output], result formats allowed).
KINDS = {
    "limit": (("wheel", "soil", "limit"), ("csv",)),
    "limit-surface": (("soil", "surface"), ("npz", "csv", "png")),
    "forces": (("wheel", "soil", "forces"), ("csv", "npz", "png")),
    "sinkage": (("wheel", "soil", "sinkage"), ("csv", "npz", "png")),
    "report": ((), ()),
}

#: Problem kinds defined next to their domain: kind -> module. What such a module
#: provides (the contract of a problem kind) is in :mod:`tracopt.app.kinds`.
PLUGIN_KINDS = {
    "mpc": "tracopt.app.kinds.mpc",
    "design": "tracopt.app.kinds.design",
    "fit": "tracopt.app.kinds.fit",
    "critical-load": "tracopt.app.kinds.critical_load",
    "atlas": "tracopt.app.kinds.atlas",
}
_TOP = ("kind", "title", "description", "output", "limits", "run")
_SURFACE_AXES = ("friction_angle", "shear_deformation_modulus", "cohesion", "n")


# ---------------------------------------------------------------------------------------
# the parsed problem
# ---------------------------------------------------------------------------------------

@dataclass(frozen=True)
class Output:
    """Where and in which formats the results go (``summary.json`` is always written)."""

    dir: Path
    formats: tuple


@dataclass(frozen=True)
class RunOptions:
    """How a problem is run (``[run]``, overridden by ``tracopt run`` options): local
    worker processes (None: all local cores for sweeps big enough), a Dask scheduler
    address, and a folder for the resumable chunks of a sweep (docs/scaling.md)."""

    workers: int | None = None
    scheduler: str | None = None
    chunks: Path | None = None


@dataclass(frozen=True)
class Problem:
    """Fields shared by every kind.

    ``max_points`` is the work limit of the file (``[limits] max_points``, or
    ``tracopt run --max-points``), None for the default of its kind
    (:mod:`tracopt.common.work`).
    """

    kind: str
    origin: str
    title: str
    description: str
    output: Output
    max_points: int | None
    run: RunOptions


@dataclass(frozen=True)
class LimitProblem(Problem):
    """Tractive limits of one wheel: each slip is a number (at-slip) or a (lo, hi) pair."""

    wheel: Wheel
    soil: SoilSpec
    slips: tuple


@dataclass(frozen=True)
class SurfaceProblem(Problem):
    """A limit surface; ``axes`` is ((name, values), ...), radius first."""

    soil: SoilSpec
    axes: tuple
    width: float
    slip: object  # float or (lo, hi)


@dataclass(frozen=True)
class ForcesProblem(Problem):
    """DP, Fz and T over the grid sinkage [m] x slip."""

    wheel: Wheel
    soil: SoilSpec
    sinkage: tuple
    slip: tuple


@dataclass(frozen=True)
class SinkageProblem(Problem):
    """Load-balance sinkage over the grid load [N] x slip."""

    wheel: Wheel
    soil: SoilSpec
    load: tuple
    slip: tuple


@dataclass(frozen=True)
class ReportProblem(Problem):
    """The report of ``tracopt report``."""


@dataclass(frozen=True)
class Solved:
    """What a problem solver computed, before anything is written.

    Returned by the solver of every kind, built-in or of :mod:`tracopt.app.kinds`;
    :func:`tracopt.app.runner.solve` writes ``files`` and ``summary.json`` from it.

    Attributes
    ----------
    data : object
        The API result (a list of LimitResult, a LimitSurface, a ForceResult, ...):
        ``RunResult.data``.
    inputs : dict
        The inputs as resolved (soil parameters after overrides, grids as lists):
        ``summary.json`` ``inputs``.
    results : dict
        The numbers: ``summary.json`` ``results`` (a plugin kind's also at its top level).
    lines : tuple of str
        The human-readable summary, one line each.
    files : tuple of (str, callable)
        ``(name, write)`` pairs: ``write(path)`` writes the file whole or not at all.
    """

    data: object
    inputs: dict
    results: dict
    lines: tuple = ()
    files: tuple = ()

    def __post_init__(self):
        object.__setattr__(self, "lines", tuple(self.lines))
        object.__setattr__(self, "files", tuple(self.files))


@dataclass(frozen=True)
class Work:
    """The size of a problem, checked against its work limit before it is solved.

    Attributes
    ----------
    kind : str
        A key of :data:`tracopt.common.work.DEFAULT_MAX_POINTS` (what a point is).
    points : int
    what : str
        The request in words, for the message (e.g. ``"[surface] 20 x 20 x 20"``).
    """

    kind: str
    points: int
    what: str


# ---------------------------------------------------------------------------------------
# parsing and validation
# ---------------------------------------------------------------------------------------

def load_problem(path, *, max_points: int | None = None) -> Problem:
    r"""Read and validate a problem file.

    Parameters
    ----------
    path : str or os.PathLike
        A TOML file in the schema of ``docs/problems.md`` (UTF-8, with or without a
        byte order mark).
    max_points : int, optional
        Work limit, instead of the file's ``[limits] max_points``
        (``tracopt run --max-points``).

    Returns
    -------
    Problem
        A LimitProblem, SurfaceProblem, ForcesProblem, SinkageProblem or ReportProblem,
        or the problem of a kind of :mod:`tracopt.app.kinds` (MPCProblem, ...).

    Raises
    ------
    ProblemError
        If the file cannot be read, is not TOML, or has an unknown key or a bad value;
        the message names the file, the key and what is allowed.

    Examples
    --------
    >>> import pathlib, tempfile
    >>> with tempfile.TemporaryDirectory() as tmp:
    ...     path = pathlib.Path(tmp) / "limit.toml"
    ...     _ = path.write_text('kind = "limit"\n[wheel]\nradius = 0.1\nwidth = 0.1\n'
    ...                         '[soil]\nname = "lunar"\n[limit]\nslip = [0.0, 1.0]\n')
    ...     problem = load_problem(path)
    >>> problem.kind, problem.slips, problem.output.formats
    ('limit', ((0.0, 1.0),), ('csv',))
    """
    origin = str(path)
    try:
        data = Path(path).read_bytes()
    except OSError as exc:
        raise ProblemError(origin, f"cannot read the problem file: {exc.strerror or exc}") from None
    try:
        table = tomllib.loads(data.decode("utf-8-sig"))  # a byte order mark is not TOML
    except UnicodeDecodeError:
        raise ProblemError(origin, "not a UTF-8 text file") from None
    except tomllib.TOMLDecodeError as exc:
        raise ProblemError(origin, f"invalid TOML: {exc}") from None
    except RecursionError:  # tomllib recurses once per level of nested arrays or tables
        raise ProblemError(origin, "invalid TOML: arrays or tables nested too deeply") from None
    if max_points is not None:
        try:
            max_points = max_points_value(max_points)
        except InputError as exc:
            raise ProblemError(origin, f"--max-points: {exc}") from None
    return parse_problem(table, origin, max_points=max_points)


def parse_problem(table: dict, origin: str = "<string>", *,
                  max_points: int | None = None) -> Problem:
    """Validate a problem already parsed from TOML (a dict); see :func:`load_problem`.

    Parameters
    ----------
    table : dict
        The problem as ``tomllib.loads`` returns it.
    origin : str
        Where it comes from (a file name): the start of every error message.
    max_points : int, optional
        Work limit, instead of the table's ``[limits] max_points``.

    Returns
    -------
    Problem

    Raises
    ------
    ProblemError
        An unknown key or a bad value, named with its section.

    Examples
    --------
    >>> p = parse_problem({"kind": "forces", "wheel": {"radius": 0.1, "width": 0.1},
    ...                    "soil": {"name": "dry-sand", "friction_angle": 30.0},
    ...                    "forces": {"sinkage": [0.01, 0.02], "slip": 0.5}})
    >>> p.sinkage, p.slip, p.soil.soil.friction_angle
    ((0.01, 0.02), (0.5,), 30.0)
    >>> parse_problem({"kind": "limit", "wheel": {"raduis": 0.1},
    ...                "soil": {"name": "lunar"}, "limit": {"slip": 1.0}},
    ...               "x.toml")  # doctest: +ELLIPSIS
    Traceback (most recent call last):
        ...
    tracopt.app.checks.ProblemError: x.toml: unknown key 'raduis' in [wheel]; allowed: ...
    """
    err = Validator(origin)
    if not isinstance(table, dict):
        err.fail("a problem must be a TOML table")
    every = {**KINDS, **PLUGIN_KINDS}
    if "kind" not in table:
        err.fail(f"missing key 'kind'; allowed: {_names(every)}")
    kind = table["kind"]
    if not isinstance(kind, str) or kind not in every:
        err.fail(f"kind must be one of {_names(every)}, got {kind!r}"
                 + did_you_mean(kind, every))
    plugin = plugin_module(kind)
    required, formats = (plugin.SECTIONS, plugin.FORMATS) if plugin else KINDS[kind]
    allowed = _TOP[:3] + required + _TOP[3:]
    for key in table:
        if key not in allowed:
            used = next((k for k, (req, _) in KINDS.items() if key in req), None)
            why = (f"[{key}] is not used by kind {kind!r}" if used else
                   f"unknown key {key!r} at top level")
            err.fail(f"{why}; allowed: {', '.join(allowed)}" + did_you_mean(key, allowed))
    for key in required:
        if key not in table:
            err.fail(f"missing section [{key}] (kind {kind!r} needs {_sections(required)})")
    if max_points is None:
        max_points = _limits(err, table.get("limits", {}))
    err.max_points = max_points
    common = {"kind": kind, "origin": origin,
              "title": err.text(table, "title", "top level"),
              "description": err.text(table, "description", "top level"),
              "output": _output(err, table.get("output", {}), kind, formats, origin),
              "max_points": max_points, "run": _run_options(err, table.get("run", {}))}
    if plugin is not None:
        return plugin.parse(err, table, common)
    if kind == "report":
        return ReportProblem(**common)
    soil = parse_soil(err, err.section(table, "soil"))
    if kind == "limit-surface":
        return _surface(err, err.section(table, "surface"), soil, common)
    wheel = parse_wheel(err, err.section(table, "wheel"))
    if kind == "limit":
        return _limit(err, table["limit"], wheel, soil, common)
    if kind == "forces":
        return _forces(err, err.section(table, "forces"), wheel, soil, common)
    return _sinkage(err, err.section(table, "sinkage"), wheel, soil, common)


def _limits(err: Validator, sec) -> int | None:
    """The ``[limits]`` table: ``max_points``, the work limit (docs/errors.md)."""
    if not isinstance(sec, dict):
        err.fail(f"limits must be a table [limits], got {sec!r}")
    err.keys(sec, "[limits]", ("max_points",))
    if "max_points" not in sec:
        return None
    try:
        return max_points_value(sec["max_points"], "[limits] max_points")
    except InputError as exc:
        err.fail(str(exc))


def _names(keys) -> str:
    return ", ".join(repr(k) for k in keys)


def _sections(keys) -> str:
    return ", ".join(f"[{k}]" for k in keys)


def _output(err: Validator, sec, kind: str, formats: tuple, origin: str) -> Output:
    if not isinstance(sec, dict):
        err.fail(f"output must be a table [output], got {sec!r}")
    err.keys(sec, "[output]", ("dir", "formats") if formats else ("dir",))
    default = "report" if kind == "report" else f"results/{Path(origin).stem}"
    out = err.text(sec, "dir", "[output]") or default
    chosen = sec.get("formats", list(formats))
    if not isinstance(chosen, list) or not all(isinstance(f, str) for f in chosen):
        err.fail(f"[output] formats must be a list of strings from {_names(formats)}, "
                 f"got {chosen!r}")
    for f in chosen:
        if f not in formats:
            err.fail(f"[output] formats: {f!r} is not available for kind {kind!r}; "
                     f"allowed: {', '.join(formats)}" + did_you_mean(f, formats))
    return Output(Path(out), tuple(dict.fromkeys(chosen)))


def _run_options(err: Validator, sec) -> RunOptions:
    if not isinstance(sec, dict):
        err.fail(f"run must be a table [run], got {sec!r}")
    err.keys(sec, "[run]", ("workers", "scheduler", "chunks"))
    workers = err.integer(sec["workers"], "[run] workers") if "workers" in sec else None
    scheduler = err.text(sec, "scheduler", "[run]") or None
    if scheduler is not None and "://" not in scheduler:
        err.fail(f"[run] scheduler must be a Dask scheduler address such as "
                 f"'tcp://host:8786', got {scheduler!r}")
    chunks = err.text(sec, "chunks", "[run]")
    return RunOptions(workers, scheduler, Path(chunks) if chunks else None)


def _slips(err: Validator, sec: dict, where: str) -> tuple:
    vals = err.grid(sec, where, "slip")
    for s in vals:
        if not -1.0 <= s <= 1.0:
            err.fail(f"{where} slip must be in [-1, 1], got {s:g}")
    return vals


def _limit(err: Validator, value, wheel: Wheel, soil: SoilSpec, common: dict) -> LimitProblem:
    entries = value if isinstance(value, list) else [value]
    if not entries:
        err.fail("[[limit]] must have at least one entry")
    slips = []
    for i, sec in enumerate(entries, 1):
        where = "[limit]" if isinstance(value, dict) else f"[[limit]] #{i}"
        if not isinstance(sec, dict):
            err.fail(f"limit must be a table [limit] or an array of tables [[limit]], "
                     f"got {sec!r}")
        err.keys(sec, where, ("slip",), ("slip",))
        slips.append(err.slip(sec["slip"], f"{where} slip"))
    return LimitProblem(**common, wheel=wheel, soil=soil, slips=tuple(slips))


def _forces(err: Validator, sec: dict, wheel: Wheel, soil: SoilSpec, common: dict):
    err.keys(sec, "[forces]", ("sinkage", "sinkage_ratio", "slip"), ("slip",))
    given = [k for k in ("sinkage", "sinkage_ratio") if k in sec]
    if len(given) != 1:
        err.fail("[forces] needs exactly one of sinkage [m] or sinkage_ratio [-], got "
                 + (" and ".join(given) or "neither"))
    ratio = given[0] == "sinkage_ratio"
    scale = wheel.radius if ratio else 1.0
    h = err.grid(sec, "[forces]", given[0])
    bound = "1)" if ratio else f"radius={wheel.radius:g}) m"
    for x in h:
        if not 0.0 < x * scale < wheel.radius:
            err.fail(f"[forces] {given[0]} must be in (0, {bound}, got {x:g}")
    return ForcesProblem(**common, wheel=wheel, soil=soil, sinkage=tuple(x * scale for x in h),
                         slip=_slips(err, sec, "[forces]"))


def _sinkage(err: Validator, sec: dict, wheel: Wheel, soil: SoilSpec, common: dict):
    err.keys(sec, "[sinkage]", ("load", "slip"), ("load", "slip"))
    load = err.grid(sec, "[sinkage]", "load")
    for x in load:
        if not x > 0.0:
            err.fail(f"[sinkage] load must be > 0 N, got {x:g}")
    return SinkageProblem(**common, wheel=wheel, soil=soil, load=load,
                          slip=_slips(err, sec, "[sinkage]"))


def _surface(err: Validator, sec: dict, soil: SoilSpec, common: dict) -> SurfaceProblem:
    err.keys(sec, "[surface]", ("radius",) + _SURFACE_AXES + ("width", "slip"), ("radius",))
    radius = err.grid(sec, "[surface]", "radius", increasing=True)
    for r in radius:
        if not r > 0.0:
            err.fail(f"[surface] radius must be > 0 m, got {r:g}")
    width = err.number(sec.get("width", 0.1), "[surface] width")
    err.api("[surface]", Wheel, radius[0], width)
    axes = [("radius", radius)]
    given = dict(soil.overrides)
    for name in _SURFACE_AXES:
        if name in sec:
            if name in given:
                err.fail(f"[surface] {name} sweeps the {name} set in [soil]; "
                         f"set it in one place")
            vals = err.grid(sec, "[surface]", name, increasing=True)
            for x in vals:  # every value must make a valid soil
                err.api("[surface]", soil.soil.replace, **{name: x})
            axes.append((name, vals))
    slip = err.slip(sec.get("slip", [0.0, 1.0]), "[surface] slip")
    return SurfaceProblem(**common, soil=soil, axes=tuple(axes), width=width, slip=slip)


def plugin_module(kind: str):
    """The module that defines problem kind ``kind`` (None for the built-in kinds).

    Imported on first use (the kinds import casadi NLPs and their domain); the contract
    such a module fulfils is in :mod:`tracopt.app.kinds`.

    Examples
    --------
    >>> plugin_module("limit") is None  # built in
    True
    >>> plugin_module("design").__name__
    'tracopt.app.kinds.design'
    """
    if kind not in PLUGIN_KINDS:
        return None
    import importlib

    return importlib.import_module(PLUGIN_KINDS[kind])
