"""The "design" kind of problem file (``tracopt run``): schema, parsing, solving.

Schema (every key checked; see docs/design.md)::

    kind = "design"
    [soil]                       # one of:
    name = "lunar"               #   a built-in soil, with optional overrides (as elsewhere)
    names = ["dry-sand", "lunar"]  # a set of built-in soils (robust design)
    # or a box around name/parameters: ranges = {friction_angle = [30, 40], ...},
    # sampling = "corners" | "samples" | "both", count = 8, seed = 0
    [design]
    objective = "mass"           # mass | torque | power
    load = 50.0                  # N
    radius = [0.05, 0.4]         # m
    width = [0.03, 0.3]          # m
    slip_max = 0.3               # slip_min = 0 by default
    speed = 0.05                 # m/s, for power
    starts = 9                   # multi-start size
    [design.mass]                # density [kg/m^3], rim_thickness, side_thickness [m]
    [design.requirements]        # drawbar_pull [N], drawbar_pull_fraction, slope [deg],
                                 # torque_max, power_max, mass_max, limit_margin, limit_slip
    [design.pareto]              # second = "drawbar_pull", points = 9 (optional)
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from ...common.errors import InputError
from ...common.io import atomic_savefig, atomic_write_text, csv_text
from ...design.optimize import design
from ...design.pareto import SECOND, pareto_front
from ...design.robust import box_soils, check_soil_box
from ...design.spec import OBJECTIVES, DesignSpec, MassModel
from ...model import soils as soil_db
from ...model.soil import Soil
from ..checks import parse_soil
from ..problems import Problem, Solved, Work

SECTIONS = ("soil", "design")
FORMATS = ("csv", "png")

_DESIGN_KEYS = ("objective", "load", "radius", "width", "slip_max", "slip_min", "speed",
                "starts", "mass", "requirements", "pareto")
_REQ_KEYS = ("drawbar_pull", "drawbar_pull_fraction", "slope", "torque_max", "power_max",
             "mass_max", "limit_margin", "limit_slip")
_MASS_KEYS = ("density", "rim_thickness", "side_thickness")
_SOIL_EXTRA = ("names", "ranges", "sampling", "count", "seed")
_SOIL_PARAMS = Soil.parameter_names


@dataclass(frozen=True)
class DesignProblem(Problem):
    """A design problem file, parsed."""

    spec: DesignSpec
    soils: tuple
    soil_info: dict
    starts: int
    pareto: tuple | None  # (second, points)
    box: tuple | None  # (base soil, ranges) of a soil box


def _pair(err, value, where):
    if not isinstance(value, list) or len(value) != 2:
        err.fail(f"{where} must be a [lo, hi] pair of numbers, got {value!r}")
    return tuple(err.number(x, where) for x in value)


def _soils(err, sec):
    err.keys(sec, "[soil]", ("name",) + _SOIL_PARAMS + _SOIL_EXTRA)
    if "names" in sec:
        other = [k for k in sec if k != "names"]
        if other:
            err.fail(f"[soil] names (a set of built-in soils) cannot be combined with "
                     f"{', '.join(other)}")
        names = sec["names"]
        if not isinstance(names, list) or not names or not all(isinstance(n, str) for n in names):
            err.fail(f"[soil] names must be a non-empty list of soil names, got {names!r}")
        try:
            soils = tuple(soil_db.get(n) for n in names)
        except InputError as exc:  # UnknownSoilError lists the valid names
            err.fail(f"[soil] names: {exc}")
        return soils, {"names": names}, None
    base_sec = {k: v for k, v in sec.items() if k not in _SOIL_EXTRA}
    spec = parse_soil(err, base_sec)
    if "ranges" not in sec:
        for k in ("sampling", "count", "seed"):
            if k in sec:
                err.fail(f"[soil] {k} needs ranges = {{parameter = [lo, hi], ...}}")
        return (spec.soil,), spec.as_dict(), None
    ranges = sec["ranges"]
    if not isinstance(ranges, dict) or not ranges:
        err.fail(f"[soil] ranges must be a table {{parameter = [lo, hi], ...}}, got {ranges!r}")
    err.keys(ranges, "[soil.ranges]", _SOIL_PARAMS)
    box = {k: _pair(err, v, f"[soil.ranges] {k}") for k, v in ranges.items()}
    sampling = sec.get("sampling", "corners")
    if sampling not in ("corners", "samples", "both"):
        err.fail(f"[soil] sampling must be 'corners', 'samples' or 'both', got {sampling!r}")
    count = err.integer(sec.get("count", 8), "[soil] count")
    seed = err.integer(sec.get("seed", 0), "[soil] seed", lo=0)
    soils = err.api("[soil.ranges]", box_soils, spec.soil, box, sampling, count, seed)
    info = {**spec.as_dict(), "ranges": {k: list(v) for k, v in box.items()},
            "sampling": sampling, "count": count, "seed": seed, "soils": len(soils)}
    return soils, info, (spec.soil, box)


def parse(err, table: dict, common: dict) -> DesignProblem:
    """Validate the [soil] and [design] sections of a design problem."""
    soils, info, box = _soils(err, err.section(table, "soil"))
    sec = err.section(table, "design")
    err.keys(sec, "[design]", _DESIGN_KEYS, ("load",))
    kw = {}
    objective = sec.get("objective", "mass")
    if objective not in OBJECTIVES:
        err.fail(f"[design] objective must be one of {', '.join(OBJECTIVES)}, got {objective!r}")
    kw["objective"] = objective
    for key in ("load", "slip_max", "slip_min", "speed"):
        if key in sec:
            kw[key] = err.number(sec[key], f"[design] {key}")
    for key in ("radius", "width"):
        if key in sec:
            kw[key] = _pair(err, sec[key], f"[design] {key}")
    starts = err.integer(sec.get("starts", 9), "[design] starts")
    mass = err.section(sec, "mass")
    err.keys(mass, "[design.mass]", _MASS_KEYS)
    kw["mass_model"] = err.api("[design.mass]", MassModel,
                               **{k: err.number(v, f"[design.mass] {k}") for k, v in mass.items()})
    req = err.section(sec, "requirements")
    err.keys(req, "[design.requirements]", _REQ_KEYS)
    for key in _REQ_KEYS[:2] + _REQ_KEYS[3:7]:
        if key in req:
            kw[key] = err.number(req[key], f"[design.requirements] {key}")
    if "slope" in req:
        if "drawbar_pull_fraction" in req:
            err.fail("[design.requirements] give slope [deg] or drawbar_pull_fraction, not both")
        slope = err.number(req["slope"], "[design.requirements] slope")
        if not 0.0 <= slope < 90.0:
            err.fail(f"[design.requirements] slope must be in [0, 90) degrees, got {slope:g}")
        kw["drawbar_pull_fraction"] = math.sin(math.radians(slope))  # DP >= W sin(slope)
    if "limit_slip" in req:
        value = req["limit_slip"]
        kw["limit_slip"] = (_pair(err, value, "[design.requirements] limit_slip")
                            if isinstance(value, list) else
                            err.number(value, "[design.requirements] limit_slip"))
    spec = err.api("[design]", DesignSpec, **kw)
    pareto = None
    if "pareto" in sec:
        par = err.section(sec, "pareto")
        err.keys(par, "[design.pareto]", ("second", "points"))
        second = par.get("second", "drawbar_pull")
        if second not in SECOND or second == objective:
            allowed = [k for k in SECOND if k != objective]
            err.fail(f"[design.pareto] second must be one of {', '.join(allowed)}, got {second!r}")
        if second == "power" and spec.speed is None:
            err.fail("[design.pareto] second = 'power' needs [design] speed [m/s]")
        pareto = (second, err.integer(par.get("points", 9), "[design.pareto] points", lo=2))
    return DesignProblem(**common, spec=spec, soils=tuple(soils), soil_info=info,
                         starts=starts, pareto=pareto, box=box)


def work(problem: DesignProblem) -> Work:
    """The size of a design problem: NLP solves (starts x (1 + Pareto points)) x soils."""
    points = problem.pareto[1] if problem.pareto else 0
    n = len(problem.soils)
    return Work("design", problem.starts * (1 + points) * n,
                f"[design] starts x (1 + [design.pareto] points) x soils "
                f"({problem.starts:,} x {1 + points:,} x {n:,})")


def solve(problem: DesignProblem, progress) -> Solved:
    """Solve a design problem: the optimum, its checks and (if asked) the front."""
    spec, soils = problem.spec, problem.soils
    res = design(spec, soils, starts=problem.starts, workers=problem.run.workers)
    results = res.as_dict()
    lines = [f"  {res.status}: {res.message}"]
    files = []
    if res.ok:
        for pt in res.points:
            c = res.checks[pt.soil]
            lim = (f"limit h/r = {c['limit']:.6f} (margin {c['limit_margin']:.3f})"
                   if c.get("limit") is not None else f"limit: {c.get('limit_status')}")
            lines.append(f"  {pt.soil}: s = {pt.slip:.4f}, h = {1e3 * pt.sinkage:.3f} mm "
                         f"(h/r = {pt.sinkage_ratio:.4f}), DP = {pt.drawbar_pull:.4f} N, "
                         f"T = {pt.torque:.4f} N m; {lim}")
        if problem.box is not None:
            results["box_check"] = check_soil_box(res, spec, *problem.box)
            bc = results["box_check"]
            lines.append(f"  soil box, {bc['samples']} fresh samples: worst DP margin "
                         f"{bc['worst_margin']:.4g} N, {bc['failed']} failed")
    front = None
    if problem.pareto is not None and res.ok:
        second, points = problem.pareto
        front = pareto_front(spec, soils, second=second, points=points, starts=problem.starts)
        results["pareto"] = {"first": front.first, "second": second, "points": front.rows(),
                             "warm_starts": front.warm_starts}
        ok = sum(r.ok for r in front.results)
        lines.append(f"  Pareto front {front.first} vs {second}: {ok}/{points} points, "
                     f"{front.warm_starts} warm-started")
    if "csv" in problem.output.formats and res.ok:
        rows = [[p.soil, res.radius, res.width, res.mass, p.slip, p.sinkage, p.sinkage_ratio,
                 p.drawbar_pull, p.torque, res.checks[p.soil].get("limit")] for p in res.points]
        text = csv_text(["soil", "radius [m]", "width [m]", "mass [kg]", "slip", "sinkage [m]",
                          "sinkage_ratio", "drawbar_pull [N]", "torque [N m]",
                          "tractive_limit_ratio"], rows)
        files.append(("design.csv", lambda path: atomic_write_text(path, text)))
        if front is not None:
            files.append(("pareto.csv", front.save_csv))
    if "png" in problem.output.formats and res.ok:
        from ...design.figures import design_figure

        fig = design_figure(res, spec, soils, problem.title)
        files.append(("design.png", lambda path: atomic_savefig(fig, path, dpi=110)))
        if front is not None:
            req = spec.required_drawbar_pull if front.second == "drawbar_pull" else None
            pfig = front.figure(problem.title, req)
            files.append(("pareto.png", lambda path: atomic_savefig(pfig, path, dpi=110)))
    inputs = {"spec": spec.as_dict(), "soil": problem.soil_info, "starts": problem.starts,
              "pareto": list(problem.pareto) if problem.pareto else None}
    return Solved(res, inputs, results, lines, files)
