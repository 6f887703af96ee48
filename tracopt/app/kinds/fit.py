"""The "fit" problem kind of ``tracopt run`` (and of ``tracopt fit``).

Schema (docs/estimation.md)::

    kind = "fit"
    [data]   file = "data/rig.csv"         # relative to the problem file
             on_bad_row = "error"          # or "skip"
             slip_tolerance = 0.005        # grouping of repeated runs
    [wheel]  radius, width                 # m
    [soil]   name and/or parameters        # start values and fixed parameters
    [fit]    parameters = ["friction_angle", "shear_deformation_modulus"]
             sinkage = "measured"          # "load", "slip-sinkage"
             residuals = ["drawbar_pull", "torque"]   # default: those measured
             starts = 8, seed = 0, confidence = 0.95
             base_sinkage, slip_coefficient   # m, slip-sinkage start values
             bounds = { friction_angle = [20, 45] }
             noise = { drawbar_pull = 0.5, torque = 0.05 }   # or "replicates"
             intervals = "auto"            # "profile", "wald"
             compare = false               # true: every sinkage model, with n(s) and c
    [fit.vehicle] loads = [40, 40, 60, 60], resistance = 10.0   # optional (N)
    [output] dir, formats = ["csv", "png"]
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ...common.errors import InputError
from ...common.io import atomic_savefig, atomic_write_text, csv_text, jsonable
from ...estimation.analysis import average_runs, self_propelled_point
from ...estimation.compare import compare_models
from ...estimation.fit import (
    ALLOWED_RESIDUALS,
    FITTABLE,
    INTERVAL_METHODS,
    QUANTITIES,
    SINKAGE_MODELS,
    UNITS,
    fit_soil,
)
from ...estimation.multiwheel import steady_slip
from ...estimation.rigdata import BAD_ROW_POLICIES, read_rig_data
from ...model.wheel import Wheel
from ..checks import SoilSpec, parse_soil, parse_wheel
from ..problems import Problem, Solved, Work

SECTIONS = ("data", "wheel", "soil", "fit")
FORMATS = ("csv", "png")
_DATA_KEYS = ("file", "on_bad_row", "slip_tolerance")
_FIT_KEYS = ("parameters", "sinkage", "starts", "seed", "confidence", "base_sinkage",
             "slip_coefficient", "bounds", "noise", "residuals", "vehicle", "intervals",
             "compare")


@dataclass(frozen=True)
class FitProblem(Problem):
    """A fit of soil parameters to rig data (see the module docstring)."""

    data_file: Path
    on_bad_row: str
    slip_tolerance: float
    wheel: Wheel
    soil: SoilSpec
    parameters: tuple
    sinkage: str
    starts: int
    seed: int
    confidence: float
    base_sinkage: float | None
    slip_coefficient: float | None
    bounds: tuple  # ((name, (lo, hi)), ...)
    noise: tuple | str  # ((quantity, sigma), ...), or "replicates"
    residuals: tuple | None
    vehicle_loads: tuple | None
    resistance: float
    intervals: str = "auto"
    compare: bool = False

    @property
    def noise_argument(self):
        """The ``noise`` argument of :func:`tracopt.estimation.fit_soil`."""
        return self.noise if isinstance(self.noise, str) else (dict(self.noise) or None)


def parse(err, table: dict, common: dict) -> FitProblem:
    """Validate the sections of a "fit" problem (one ProblemError per bad key/value)."""
    data = err.section(table, "data")
    err.keys(data, "[data]", _DATA_KEYS, ("file",))
    file = err.text(data, "file", "[data]")
    if not file:
        err.fail("[data] file must name the rig data CSV file")
    origin = common["origin"]
    base = Path(origin).parent if origin != "<string>" else Path(".")
    path = Path(file) if Path(file).is_absolute() else base / file
    bad = data.get("on_bad_row", "error")
    if bad not in BAD_ROW_POLICIES:
        err.fail(f"[data] on_bad_row must be one of {', '.join(BAD_ROW_POLICIES)}, got {bad!r}")
    tol = err.number(data.get("slip_tolerance", 0.005), "[data] slip_tolerance")
    if tol < 0:
        err.fail(f"[data] slip_tolerance must be >= 0, got {tol:g}")
    wheel = parse_wheel(err, err.section(table, "wheel"))
    soil = parse_soil(err, err.section(table, "soil"))
    sec = err.section(table, "fit")
    err.keys(sec, "[fit]", _FIT_KEYS, ("parameters",))
    params = sec["parameters"]
    if isinstance(params, str):
        params = [params]
    if not isinstance(params, list) or not params or not all(isinstance(p, str) for p in params):
        err.fail(f"[fit] parameters must be a non-empty list of names from "
                 f"{', '.join(FITTABLE)}, got {params!r}")
    for p in params:
        if p not in FITTABLE:
            err.fail(f"[fit] parameters: cannot fit {p!r}; allowed: {', '.join(FITTABLE)}")
    if len(set(params)) != len(params):
        err.fail(f"[fit] parameters lists a name twice: {params!r}")
    sinkage = sec.get("sinkage", "measured")
    if sinkage not in SINKAGE_MODELS:
        err.fail(f"[fit] sinkage must be one of {', '.join(SINKAGE_MODELS)}, got {sinkage!r}")
    if sinkage != "slip-sinkage":
        for p in ("base_sinkage", "slip_coefficient"):
            if p in params or p in sec:
                err.fail(f"[fit] {p} belongs to sinkage = 'slip-sinkage', not {sinkage!r}")
    starts = err.integer(sec.get("starts", 8), "[fit] starts", 1)
    seed = err.integer(sec.get("seed", 0), "[fit] seed", 0)
    conf = err.number(sec.get("confidence", 0.95), "[fit] confidence")
    if not 0 < conf < 1:
        err.fail(f"[fit] confidence must be in (0, 1), got {conf:g}")
    h0 = err.number(sec["base_sinkage"], "[fit] base_sinkage") if "base_sinkage" in sec else None
    c3 = (err.number(sec["slip_coefficient"], "[fit] slip_coefficient")
          if "slip_coefficient" in sec else None)
    bounds = err.section(sec, "bounds")
    out_b = []
    for k, v in bounds.items():
        if k not in params:
            err.fail(f"[fit] bounds: {k!r} is not fitted; fitted: {', '.join(params)}")
        if not isinstance(v, list) or len(v) != 2:
            err.fail(f"[fit] bounds.{k} must be a [lo, hi] pair, got {v!r}")
        lo, hi = (err.number(x, f"[fit] bounds.{k}") for x in v)
        if not lo < hi:
            err.fail(f"[fit] bounds.{k} must have lo < hi, got {v!r}")
        out_b.append((k, (lo, hi)))
    if sec.get("noise") == "replicates":
        out_n = "replicates"
    else:
        if isinstance(sec.get("noise"), str):
            err.fail(f"[fit] noise must be a table of standard deviations or 'replicates', "
                     f"got {sec['noise']!r}")
        noise = err.section(sec, "noise")
        out_n = []
        for k, v in noise.items():
            if k not in QUANTITIES:
                err.fail(f"[fit] noise: unknown quantity {k!r}; allowed: "
                         f"{', '.join(QUANTITIES)}")
            x = err.number(v, f"[fit] noise.{k}")
            if not x > 0:
                err.fail(f"[fit] noise.{k} must be > 0, got {x:g}")
            out_n.append((k, x))
        out_n = tuple(out_n)
    intervals = sec.get("intervals", "auto")
    if intervals not in INTERVAL_METHODS:
        err.fail(f"[fit] intervals must be one of {', '.join(INTERVAL_METHODS)}, got "
                 f"{intervals!r}")
    compare = sec.get("compare", False)
    if not isinstance(compare, bool):
        err.fail(f"[fit] compare must be true or false, got {compare!r}")
    residuals = sec.get("residuals")
    if residuals is not None:
        allowed = ALLOWED_RESIDUALS[sinkage]
        if (not isinstance(residuals, list) or not residuals
                or not all(isinstance(q, str) and q in allowed for q in residuals)
                or "drawbar_pull" not in residuals):
            err.fail(f"[fit] residuals must be a list from {', '.join(allowed)} (sinkage = "
                     f"{sinkage!r}) including 'drawbar_pull', got {residuals!r}")
        residuals = tuple(residuals)
    loads, resistance = None, 0.0
    if "vehicle" in sec:
        veh = err.section(sec, "vehicle")
        err.keys(veh, "[fit.vehicle]", ("loads", "resistance"), ("loads",))
        loads = err.grid(veh, "[fit.vehicle]", "loads")
        for x in loads:
            if not x > 0:
                err.fail(f"[fit.vehicle] loads must be > 0 N, got {x:g}")
        resistance = err.number(veh.get("resistance", 0.0), "[fit.vehicle] resistance")
    return FitProblem(**common, data_file=path, on_bad_row=bad, slip_tolerance=tol,
                      wheel=wheel, soil=soil, parameters=tuple(params), sinkage=sinkage,
                      starts=starts, seed=seed, confidence=conf, base_sinkage=h0,
                      slip_coefficient=c3, bounds=tuple(out_b), noise=out_n,
                      residuals=residuals, vehicle_loads=loads, resistance=resistance,
                      intervals=intervals, compare=compare)


def work(p: FitProblem) -> Work:
    """The size of a fit: starts x lines of the data file (an upper bound of its rows)."""
    try:
        with open(p.data_file, "rb") as fh:
            rows = sum(1 for _ in fh)
    except OSError:  # solve() reports the file that cannot be read
        rows = 1
    return Work("fit", p.starts * max(rows, 1),
                f"[fit] starts x data rows ({p.starts:,} x {rows:,})")


def _fitted_self_propelled_point(fit, data):
    """DP = 0 of the fitted model: on a dense slip grid (error ~1e-7 in s) where the
    model gives the sinkage at any slip, else between the rows' predictions."""
    if fit.sinkage_model != "measured":
        s = np.linspace(float(data.slip.min()), float(data.slip.max()), 2001)
        load = float(np.nanmean(data.load)) if data.load is not None else None
        try:
            return self_propelled_point(s, fit.predict(s, load=load)["drawbar_pull"])
        except InputError:  # e.g. the mean load is not carried at some slip
            pass
    return self_propelled_point(fit.slip, fit.predicted["drawbar_pull"])


def _analysis(data, avg, spp, fitted_spp=None) -> dict:
    return {
        "rows": len(data), "skipped_rows": [list(x) for x in data.skipped],
        "slip_source": data.slip_source, "groups": int(avg.slip.size),
        "self_propelled_slip": spp.slip, "self_propelled_crossings": list(spp.crossings),
        "fitted_self_propelled_slip": None if fitted_spp is None else fitted_spp.slip,
        "averages": {"slip": avg.slip.tolist(), "runs": avg.runs.tolist(),
                     **{f"{k}_mean": v.tolist() for k, v in avg.mean.items()},
                     **{f"{k}_std": v.tolist() for k, v in avg.std.items()}},
    }


def _data_line(data, avg, spp, fitted_spp=None) -> str:
    return (f"  data: {len(data)} rows from {data.source}"
            + (f", {len(data.skipped)} bad rows skipped" if data.skipped else "")
            + f"; {avg.slip.size} slip groups; self-propelled point s = "
            + (f"{spp.slip:.4f}" if spp.found else "none (DP does not cross 0)")
            + (f" (fitted model: {fitted_spp.slip:.4f})"
               if fitted_spp is not None and fitted_spp.found else ""))


def _fit_lines(fit) -> list:
    """The text report of one fit: parameters with intervals, noise, tests, warnings."""
    method = {"profile": "profile likelihood", "wald": "linearised"}[fit.interval_method]
    lines = [(f"  fit ({fit.sinkage_model} sinkage, {fit.successes}/{fit.starts} starts "
              f"converged, {fit.agreeing} to the best; {fit.status}; dof {fit.dof}; "
              f"{method} intervals; identifiable: {'yes' if fit.identifiable else 'no'}):")]
    for q in fit.parameters:
        lo, hi = fit.interval[q]
        note = fit.interval_notes.get(q)
        lines.append(f"    {q:<26} = {fit.estimate[q]:<12.6g} se {fit.standard_error[q]:<10.3g}"
                     f" {100 * fit.confidence:g} % CI [{lo:.6g}, {hi:.6g}]"
                     + (f" ({note})" if note else ""))
    rms = fit.rms_residual
    lines.append("  residual rms: " + ", ".join(
        f"{q} {rms[q] * (1e3 if q == 'sinkage' else 1):.4g} {'mm' if q == 'sinkage' else UNITS[q]}"
        f" (noise {fit.noise[q] * (1e3 if q == 'sinkage' else 1):.4g}, {fit.noise_source[q]})"
        for q in fit.residuals))
    lof = fit.lack_of_fit
    if lof is not None:
        lines.append(f"  lack of fit against the repeated runs: F = {lof.f:.3g} on "
                     f"{lof.dof_lof:g} and {lof.dof_pe:g} dof, p = {lof.p_value:.3g}"
                     if lof.available else f"  lack of fit: not tested ({lof.reason})")
    return lines + [f"  warning: {w}" for w in fit.warnings]


def solve(p: FitProblem, progress=None) -> Solved:
    """Read the data, analyse it, fit (or compare the models), and prepare the files
    (see tracopt.app.runner.solve)."""
    data = read_rig_data(p.data_file, radius=p.wheel.radius, on_bad_row=p.on_bad_row)
    avg = average_runs(data, slip_tolerance=p.slip_tolerance)
    spp = self_propelled_point(avg.slip, avg.mean["drawbar_pull"])
    if p.compare:
        return _solve_comparison(p, data, avg, spp, progress)
    from ...estimation.figures import data_figure, residual_figure  # matplotlib only when needed

    fit = fit_soil(data, p.wheel, p.soil.soil, p.parameters, sinkage=p.sinkage,
                   base_sinkage=p.base_sinkage, slip_coefficient=p.slip_coefficient,
                   bounds=dict(p.bounds) or None, noise=p.noise_argument,
                   residuals=p.residuals, starts=p.starts, seed=p.seed,
                   confidence=p.confidence, intervals=p.intervals,
                   slip_tolerance=p.slip_tolerance)
    fitted_spp = _fitted_self_propelled_point(fit, data)
    analysis = _analysis(data, avg, spp, fitted_spp)
    results = {"fit": fit.as_dict(), "analysis": analysis}
    lines = [_data_line(data, avg, spp, fitted_spp)] + _fit_lines(fit)
    data_obj = {"fit": fit, "data": data, "averages": avg, "self_propelled": spp}
    if p.vehicle_loads is not None:
        st = steady_slip(p.wheel, fit.soil, list(p.vehicle_loads), p.resistance)
        results["vehicle"] = {"loads": list(p.vehicle_loads), "resistance": p.resistance,
                              "status": st.status, "slip": st.slip,
                              "drawbar_pulls": None if st.drawbar_pulls is None
                              else st.drawbar_pulls.tolist(),
                              "max_total_drawbar_pull": st.max_total_drawbar_pull,
                              "max_slip": st.max_slip}
        data_obj["vehicle"] = st
        lines.append(f"  vehicle of {len(p.vehicle_loads)} wheels against R = "
                     f"{p.resistance:g} N on the fitted soil: "
                     + (f"steady slip {st.slip:.6f}" if st.slip is not None else
                        f"{st.status} (largest total DP {st.max_total_drawbar_pull:.4g} N at "
                        f"s = {st.max_slip:.3g})"))
    inputs = {"data": str(p.data_file), "wheel": {"radius": p.wheel.radius,
                                                  "width": p.wheel.width},
              "soil": p.soil.as_dict(), "parameters": list(p.parameters),
              "sinkage": p.sinkage, "starts": p.starts, "seed": p.seed,
              "bounds": {k: list(v) for k, v in p.bounds}, "noise": p.noise_argument,
              "intervals": p.intervals}
    files = []
    if "csv" in p.output.formats:
        qs = list(QUANTITIES)
        rows = [[int(i), float(s), float(fit.radius[j]), float(fit.width[j])]
                + [float(fit.measured[q][j]) for q in qs]
                + [float(fit.predicted[q][j]) for q in qs]
                for j, (i, s) in enumerate(zip(fit.rows_used, fit.slip))]
        text = csv_text(["row", "slip [-]", "radius [m]", "width [m]"]
                        + [f"{q} [{u}]" for q, u in zip(qs, [UNITS[q] for q in qs])]
                        + [f"predicted_{q} [{u}]" for q, u in zip(qs, [UNITS[q] for q in qs])], rows,
                        nonfinite="")
        files.append(("predicted.csv", lambda path: atomic_write_text(path, text)))
        ptext = csv_text(["parameter", "unit", "estimate", "standard_error", "ci_low", "ci_high"],
                         [[q, fit.as_dict()["units"][q], fit.estimate[q], fit.standard_error[q],
                           *map(float, fit.interval[q])] for q in fit.parameters],
                         nonfinite="")
        files.append(("parameters.csv", lambda path: atomic_write_text(path, ptext)))
    if "png" in p.output.formats:
        f1 = data_figure(data, avg, fit, p.title)
        f2 = residual_figure(fit)
        files.append(("data.png", lambda path: atomic_savefig(f1, path, dpi=110)))
        files.append(("residuals.png", lambda path: atomic_savefig(f2, path, dpi=110)))
    return Solved(data_obj, inputs, results, lines, files)


def _solve_comparison(p: FitProblem, data, avg, spp, progress=None) -> Solved:
    """The model comparison of ``tracopt fit --compare`` (``[fit] compare = true``)."""
    from ...estimation.figures import comparison_figure  # matplotlib only when needed

    step = None if progress is None else (lambda i, n, label: progress(i, n))
    cmp = compare_models(data, p.wheel, p.soil.soil, p.parameters,
                         bounds=dict(p.bounds) or None, noise=p.noise_argument,
                         residuals=p.residuals, starts=p.starts, seed=p.seed,
                         confidence=p.confidence, slip_tolerance=p.slip_tolerance,
                         progress=step)
    best = cmp.best("bic")
    lines = [_data_line(data, avg, spp),
             f"  model comparison ({len(cmp.variants)} variants, base parameters "
             f"{', '.join(p.parameters)}; estimates +- standard error):"]
    lines += ["  " + ln for ln in cmp.table().splitlines()]
    if best is not None:
        lines.append(f"  least BIC: {best.label}")
    results = {"comparison": cmp.as_dict(), "analysis": _analysis(data, avg, spp)}
    inputs = {"data": str(p.data_file), "wheel": {"radius": p.wheel.radius,
                                                  "width": p.wheel.width},
              "soil": p.soil.as_dict(), "parameters": list(p.parameters), "compare": True,
              "starts": p.starts, "seed": p.seed, "noise": p.noise_argument}
    files = []
    if "csv" in p.output.formats:
        rows = cmp.rows()
        keys = ["model", "k", "rms_drawbar_pull", "rms_torque", "rms_sinkage",
                "lack_of_fit_p", "aic", "bic", "identifiable", "warnings", "error"]
        names = sorted({k for r in rows for k in r if isinstance(r.get(k), tuple)})
        table = [[r.get(k, "") for k in keys]
                 + [x for n in names for x in (r[n] if n in r else ("", ""))] for r in rows]
        text = csv_text(keys + [f"{n}{suffix}" for n in names for suffix in ("", "_se")],
                        table, nonfinite="")
        files.append(("comparison.csv", lambda path: atomic_write_text(path, text)))
    if "png" in p.output.formats:
        fig = comparison_figure(cmp, p.title)
        files.append(("comparison_residuals.png",
                      lambda path: atomic_savefig(fig, path, dpi=110)))
    return Solved({"comparison": cmp, "data": data, "averages": avg}, inputs, results, lines,
                  files)


def cli_problem(data_file, *, radius, width, parameters, soil="dry-sand", overrides=None,
                sinkage="measured", starts=8, seed=0, on_bad_row="error", noise=None,
                bounds=None, residuals=None, vehicle_loads=None,
                resistance=0.0, max_points=None, intervals="auto",
                compare=False) -> FitProblem:
    """The FitProblem of ``tracopt fit`` (validated like a problem file).

    ``max_points`` is the work limit (``--max-points``; default in
    :mod:`tracopt.common.work`). Raises :class:`tracopt.app.problems.ProblemError` (a
    ValueError) naming the bad option.
    """
    from ..problems import parse_problem

    fit = {"parameters": list(parameters), "sinkage": sinkage, "starts": starts, "seed": seed,
           "intervals": intervals, "compare": bool(compare)}
    if noise:
        fit["noise"] = noise if isinstance(noise, str) else dict(noise)
    if residuals:
        fit["residuals"] = list(residuals)
    if bounds:
        fit["bounds"] = {k: list(v) for k, v in bounds.items()}
    if vehicle_loads:
        fit["vehicle"] = {"loads": list(vehicle_loads), "resistance": resistance}
    table = {"kind": "fit", "data": {"file": str(data_file), "on_bad_row": on_bad_row},
             "wheel": {"radius": radius, "width": width},
             "soil": {"name": soil, **(overrides or {})}, "fit": fit,
             "output": {"formats": list(FORMATS)}}
    return parse_problem(table, "tracopt fit", max_points=max_points)


def run(problem: FitProblem, out=None):
    """Solve a FitProblem: with ``out``, write the files (tracopt.app.runner.solve);
    without, only compute. Returns (text, JSON-ready summary)."""
    from ..runner import check_size
    from ..runner import solve as run_solve

    if out is not None:
        res = run_solve(problem, out=out)
        return res.text, res.summary
    check_size(problem)  # the work limit, as the runner checks it
    solved = solve(problem)
    text = "\n".join([problem.title or f"fit of {problem.data_file}", *solved.lines])
    return text, jsonable({"kind": "fit", "inputs": solved.inputs, "results": solved.results,
                           **solved.results})
