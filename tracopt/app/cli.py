"""The ``tracopt`` command line: parses arguments and calls the public API, nothing else.

A :class:`tracopt.common.errors.TracoptError` — a bad argument (:class:`UsageError`), a
bad value or file (``InputError``), a computation without a trustworthy result
(``SolverError``), an output folder that cannot be written (``OutputError``), a request
beyond the work limit (``WorkLimitError``) — prints one line ``tracopt: error: ...``
naming the value and what is allowed, and exits with status 2 (no traceback). Ctrl-C,
SIGTERM and SIGHUP stop the command (:mod:`tracopt.common.interrupts`): the exit status
is 128 + the signal's number (130, 143, 129) and the output folders are left as they
were. Any other exception is a bug in tracopt: it propagates with its traceback (exit
status 1 from Python). ``--json`` prints strict JSON (``null`` for NaN and infinities).
docs/errors.md has the details.
"""

from __future__ import annotations

import argparse
import math
import re
import sys

import numpy as np

from ..common import interrupts
from ..common.errors import InputError, OutputError, TracoptError
from ..common.io import json_text
from ..common.work import check_work, max_points_value
from ..limits.load_limit import critical_load
from ..limits.tractive import TractiveLimitError, tractive_limit
from ..model import soils
from ..model.soil import Soil
from ..model.wheel import Wheel
from ..numeric.forces import wheel_forces
from ..numeric.loadbalance import sinkage_for_load

_SOIL_OVERRIDES = Soil.parameter_names


class UsageError(TracoptError):
    """A bad command-line value (reported in one line, exit status 2)."""


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, exit 2, no usage dump
        raise UsageError(message)


def _floats(text: str) -> list[float]:
    """'0.1,-0.5' -> [0.1, -0.5]; an empty list or an empty item is refused."""
    items = [x.strip() for x in text.split(",")]
    try:
        if not all(items):
            raise ValueError
        return [float(x) for x in items]
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number or comma-separated numbers, "
                                         f"got {text!r}") from None


def _count(text: str) -> int:
    """A work limit: an integer >= 1, also written like 1e7."""
    try:
        return max_points_value(float(text) if any(c in text for c in ".eE") else int(text))
    except (ValueError, OverflowError):
        raise argparse.ArgumentTypeError(f"expected an integer >= 1, got {text!r}") from None


#: A value that starts like a negative number (argparse would take it for an option).
_NEGATIVE = re.compile(r"^-(\d|\.\d|inf|nan)", re.IGNORECASE)


def join_negative_values(argv: list[str]) -> list[str]:
    """``['--slip', '-0.5,0.5']`` -> ``['--slip=-0.5,0.5']``: negative values of options.

    argparse takes ``-0.5,0.5`` or ``-1e-3`` for an option (only plain negative numbers
    like ``-0.5`` are recognised); joined to their option they are values.

    Examples
    --------
    >>> join_negative_values(["forces", "--slip", "-1e-3", "--sinkage", "0.01"])
    ['forces', '--slip=-1e-3', '--sinkage', '0.01']
    """
    out, i = [], 0
    while i < len(argv):
        a = argv[i]
        if (a.startswith("--") and a != "--" and "=" not in a and i + 1 < len(argv)
                and _NEGATIVE.match(argv[i + 1])):
            out.append(f"{a}={argv[i + 1]}")
            i += 2
        else:
            out.append(a)
            i += 1
    return out


def _add_max_points(p: argparse.ArgumentParser, what: str) -> None:
    p.add_argument("--max-points", type=_count, default=None,
                   help=f"work limit: the most {what} (default in docs/errors.md)")


def _add_wheel_soil(p: argparse.ArgumentParser) -> None:
    p.add_argument("--soil", default="dry-sand",
                   help="soil name from 'tracopt soils' (default dry-sand)")
    p.add_argument("--radius", type=float, default=0.1, help="wheel radius r [m] (0.1)")
    p.add_argument("--width", type=float, default=0.1, help="wheel width b [m] (0.1)")
    for key in _SOIL_OVERRIDES:
        p.add_argument(f"--{key.replace('_', '-')}", dest=key, type=float, default=None,
                       help=f"override the soil's {key}")
    p.add_argument("--json", action="store_true", help="print JSON instead of a table")


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of the ``tracopt`` command (bad arguments raise UsageError).

    Examples
    --------
    >>> args = build_parser().parse_args(["forces", "--sinkage", "0.02", "--slip", "0.5"])
    >>> args.command, args.sinkage, args.slip, args.soil
    ('forces', [0.02], [0.5], 'dry-sand')
    """
    parser = _Parser(prog="tracopt", description="Terramechanics of rigid wheels on loose "
                     "soil: forces, sinkage, tractive limits.")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    p = sub.add_parser("forces", help="drawbar pull, vertical force and torque")
    _add_wheel_soil(p)
    p.add_argument("--sinkage", type=_floats, required=True,
                   help="sinkage h [m], one value or comma-separated")
    p.add_argument("--slip", type=_floats, required=True,
                   help="slip s in [-1, 1], one value or comma-separated")
    _add_max_points(p, "states (sinkage x slip), 10^7")
    p = sub.add_parser("sinkage", help="sinkage at which the wheel carries a load")
    _add_wheel_soil(p)
    p.add_argument("--load", type=_floats, required=True, help="wheel load W [N]")
    p.add_argument("--slip", type=_floats, required=True, help="slip s in [-1, 1]")
    _add_max_points(p, "states (load x slip), 10^6")
    p = sub.add_parser("soils", help="list the built-in soils")
    p.add_argument("--json", action="store_true", help="print JSON instead of a table")
    p = sub.add_parser("report", help="the main job: analysis of the bundled soils")
    p.add_argument("--out", default="report", help="output folder (default report/)")
    p.add_argument("--json", action="store_true", help="print the summary as JSON")
    p = sub.add_parser("run", help="solve a TOML problem file (docs/problems.md)")
    p.add_argument("file", help="problem file, e.g. problems/limit-nominal.toml")
    p.add_argument("--out", default=None,
                   help="output folder (default: [output] dir of the file)")
    p.add_argument("--json", action="store_true", help="print the summary as JSON")
    _add_max_points(p, "points of the problem (overrides its [limits] max_points)")
    p.add_argument("--workers", type=int, default=None,
                   help="local worker processes for sweeps (default: [run] workers, else "
                   "all cores for large sweeps; 1 = serial)")
    p.add_argument("--scheduler", default=None,
                   help="run sweeps on this Dask scheduler, e.g. tcp://host:8786 "
                   "(pip install 'tracopt[distributed]'; docs/scaling.md)")
    p.add_argument("--chunks", default=None,
                   help="folder of the sweep's resumable chunks (default: [run] chunks); "
                   "a rerun computes only the missing ones")
    _add_fit(sub)
    _add_limit(sub)
    p = sub.add_parser("export-mpc", help="write the RTI controller of an mpc problem as a C "
                       "project (docs/mpc.md, deploying the controller)")
    p.add_argument("file", help="an mpc problem file, e.g. problems/mpc-stuck-risk.toml")
    p.add_argument("--out", required=True, help="the project folder (new or empty)")
    p.add_argument("--force", action="store_true", help="replace a non-empty --out folder")
    p.add_argument("--cflags", default=None,
                   help="default CFLAGS of the exported Makefile (default: portable -O3 "
                   "-fno-math-errno)")
    return parser


def _pairs(text: str) -> dict:
    """'a=1,b=2' -> {'a': 1.0, 'b': 2.0}; 'a=1:2' -> {'a': (1.0, 2.0)}."""
    out = {}
    for item in (x.strip() for x in text.split(",") if x.strip()):
        key, sep, value = item.partition("=")
        try:
            if not sep:
                raise ValueError
            nums = [float(v) for v in value.split(":")]
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected name=value[,name=value...] (bounds: "
                                             f"name=lo:hi), got {item!r}") from None
        out[key.strip()] = tuple(nums) if len(nums) > 1 else nums[0]
    return out


def _add_fit(sub) -> None:
    p = sub.add_parser("fit", help="fit soil parameters to single-wheel test data "
                       "(docs/estimation.md)")
    p.add_argument("data", help="rig data CSV file (format in docs/estimation.md)")
    p.add_argument("--radius", type=float, required=True, help="wheel radius r [m]")
    p.add_argument("--width", type=float, required=True, help="wheel width b [m]")
    p.add_argument("--fit", required=True, help="comma-separated parameters to fit, e.g. "
                   "friction_angle,shear_deformation_modulus")
    p.add_argument("--soil", default="dry-sand",
                   help="soil for the start and the fixed parameters (default dry-sand)")
    for key in _SOIL_OVERRIDES:
        p.add_argument(f"--{key.replace('_', '-')}", dest=key, type=float, default=None,
                       help=f"start (or fixed) value of {key}")
    p.add_argument("--sinkage", default="measured",
                   help="sinkage model: measured (default), load or slip-sinkage")
    p.add_argument("--starts", type=int, default=8, help="multi-start count (8)")
    p.add_argument("--seed", type=int, default=0, help="seed of the random starts (0)")
    p.add_argument("--on-bad-row", default="error", help="error (default) or skip")
    p.add_argument("--noise", type=_noise, default=None,
                   help="noise std per quantity, e.g. drawbar_pull=0.5,torque=0.05, or "
                   "'replicates' (the scatter of repeated runs); default: per-row *_std "
                   "columns, else estimated from the residuals")
    p.add_argument("--bounds", type=_pairs, default=None,
                   help="bounds, e.g. friction_angle=20:45")
    p.add_argument("--residuals", default=None,
                   help="quantities compared with the data, e.g. drawbar_pull,torque,sinkage")
    p.add_argument("--vehicle-loads", type=_floats, default=None,
                   help="wheel loads [N] of a vehicle on the fitted soil: its steady slip")
    p.add_argument("--resistance", type=float, default=0.0,
                   help="external resistance of the vehicle [N] (0)")
    p.add_argument("--intervals", default="auto",
                   help="auto (default: profile likelihood for up to 3 parameters), "
                   "profile, or wald (linearised, fast)")
    p.add_argument("--compare", action="store_true",
                   help="fit every sinkage model the data allow, each with and without "
                   "n(s) and cohesion, and print one table (parameters, rms per signal, "
                   "lack-of-fit p, AIC, BIC)")
    p.add_argument("--out", default=None, help="write figures, CSV and summary here")
    p.add_argument("--json", action="store_true", help="print the summary as JSON")
    _add_max_points(p, "starts x data rows, 10^6")


def _noise(text: str):
    """--noise: 'replicates' or name=value pairs."""
    return "replicates" if text.strip() == "replicates" else _pairs(text)


def _soil(args):
    soil = soils.get(args.soil)
    changes = {k: getattr(args, k) for k in _SOIL_OVERRIDES if getattr(args, k) is not None}
    return soil.replace(**changes) if changes else soil


def _table(headers: list[str], rows: list[list]) -> str:
    cells = [[h for h in headers]] + [[f"{x:.6g}" if isinstance(x, float) else str(x)
                                       for x in row] for row in rows]
    widths = [max(len(r[i]) for r in cells) for i in range(len(headers))]
    lines = ["  ".join(c.rjust(w) for c, w in zip(r, widths)) for r in cells]
    lines.insert(1, "  ".join("-" * w for w in widths))
    return "\n".join(lines)


def _cmd_forces(args) -> int:
    wheel, soil = Wheel(args.radius, args.width), _soil(args)
    check_work("forces", len(args.sinkage) * len(args.slip), args.max_points, how="cli",
               what=f"--sinkage x --slip ({len(args.sinkage)} x {len(args.slip)})")
    h, s = np.meshgrid(np.asarray(args.sinkage), np.asarray(args.slip), indexing="ij")
    res = wheel_forces(wheel, soil, h.ravel(), s.ravel(), max_points=args.max_points)
    rows = [dict(sinkage=float(a), sinkage_ratio=float(a / wheel.radius), slip=float(b),
                 drawbar_pull=float(c), vertical_force=float(d), torque=float(e),
                 entry_angle_deg=float(np.degrees(f)), max_stress_angle_deg=float(np.degrees(g)))
            for a, b, c, d, e, f, g in zip(res.sinkage, res.slip, res.drawbar_pull,
                                           res.vertical_force, res.torque, res.entry_angle,
                                           res.max_stress_angle)]
    if args.json:
        print(json_text({"soil": soil.name, "radius": wheel.radius, "width": wheel.width,
                         "states": rows}))
    else:
        print(f"soil {soil.name or args.soil}, wheel r = {wheel.radius:g} m, b = {wheel.width:g} m")
        print(_table(["h [m]", "h/r", "s", "DP [N]", "Fz [N]", "T [N m]", "theta_f [deg]",
                      "theta_m [deg]"], [list(r.values()) for r in rows]))
    return 0


def _cmd_sinkage(args) -> int:
    wheel, soil = Wheel(args.radius, args.width), _soil(args)
    check_work("sinkage", len(args.load) * len(args.slip), args.max_points, how="cli",
               what=f"--load x --slip ({len(args.load)} x {len(args.slip)})")
    w, s = np.meshgrid(np.asarray(args.load), np.asarray(args.slip), indexing="ij")
    h = sinkage_for_load(wheel, soil, w.ravel(), s.ravel())
    res = wheel_forces(wheel, soil, h, s.ravel(), max_points=args.max_points)
    rows = [dict(load=float(a), slip=float(b), sinkage=float(c), sinkage_ratio=float(c / wheel.radius),
                 drawbar_pull=float(d), torque=float(e))
            for a, b, c, d, e in zip(w.ravel(), s.ravel(), h, res.drawbar_pull, res.torque)]
    if args.json:
        print(json_text({"soil": soil.name, "radius": wheel.radius, "width": wheel.width,
                         "states": rows}))
    else:
        print(f"soil {soil.name or args.soil}, wheel r = {wheel.radius:g} m, b = {wheel.width:g} m")
        print(_table(["W [N]", "s", "h [m]", "h/r", "DP [N]", "T [N m]"],
                     [list(r.values()) for r in rows]))
    return 0


def _cmd_soils(args) -> int:
    rows = soils.table()
    if args.json:
        print(json_text(rows))
        return 0
    print(_table(["name", "n", "k_c", "k_phi", "c [Pa]", "phi [deg]", "K [m]", "c1", "c2"],
                 [[r["name"], r["n"], r["k_c"], r["k_phi"], r["cohesion"], r["friction_angle"],
                   r["shear_deformation_modulus"], r["c1"], r["c2"]] for r in rows]))
    print("\nsources: 'tracopt soils --json' or docs/soils.md")
    return 0


def _cmd_report(args) -> int:
    from .report import write_report  # matplotlib only when needed

    summary = write_report(args.out)
    if args.json:
        print(json_text(summary))
    else:
        print(summary["text"])
    return 0


def _cmd_run(args) -> int:
    from .problems import load_problem
    from .runner import solve  # matplotlib only when needed

    problem = load_problem(args.file, max_points=args.max_points)
    result = solve(problem, out=args.out, workers=args.workers, scheduler=args.scheduler,
                   chunks=args.chunks)  # an unwritable folder: OutputError
    print(json_text(result.summary) if args.json else result.text)
    return 0


def _cmd_fit(args) -> int:
    from .kinds import fit as fit_problem  # casadi NLPs, matplotlib: on demand

    bounds = args.bounds or {}
    for key, value in bounds.items():
        if not isinstance(value, tuple) or len(value) != 2:
            raise InputError(f"--bounds {key} must be lo:hi, got {value!r}")
    overrides = {k: getattr(args, k) for k in _SOIL_OVERRIDES if getattr(args, k) is not None}
    problem = fit_problem.cli_problem(
        args.data, radius=args.radius, width=args.width,
        parameters=[x.strip() for x in args.fit.split(",") if x.strip()], soil=args.soil,
        overrides=overrides, sinkage=args.sinkage, starts=args.starts, seed=args.seed,
        on_bad_row=args.on_bad_row, noise=args.noise, bounds=bounds,
        residuals=[x.strip() for x in args.residuals.split(",")] if args.residuals else None,
        vehicle_loads=args.vehicle_loads, resistance=args.resistance,
        max_points=args.max_points, intervals=args.intervals, compare=args.compare)
    text, summary = fit_problem.run(problem, args.out)  # an unwritable folder: OutputError
    print(json_text(summary) if args.json else text)
    return 0


# --- tracopt limit: the tractive limit and the critical load of one wheel ---------------

def _slip_set(text: str):
    """'1' -> 1.0 (one slip); '0,1' -> (0.0, 1.0) (an interval); else an argument error."""
    vals = _floats(text)
    if len(vals) == 1:
        return vals[0]
    if len(vals) == 2:
        return (vals[0], vals[1])
    raise argparse.ArgumentTypeError(f"expected one slip s or an interval lo,hi, got {text!r}")


def _add_limit(sub) -> None:
    p = sub.add_parser("limit", help="tractive limit of a wheel (docs/limits.md); with "
                       "--load also its critical load")
    _add_wheel_soil(p)
    p.add_argument("--slip", type=_slip_set, default=(0.0, 1.0),
                   help="one slip s in [-1, 1] (the largest h/r with DP(h, s) = 0; s = 1 "
                   "is the paper's converging minimal h/r) or an interval lo,hi (beyond the "
                   "limit DP < 0 at every slip in it); default 0,1")
    p.add_argument("--load", action="store_true",
                   help="also the critical load: the largest wheel load W at which the "
                   "wheel still pulls (DP >= 0 at the load-balance sinkage) at some slip")


def _slip_words(lo: float, hi: float) -> str:
    return f"s = {lo:g}" if lo == hi else f"s in [{lo:g}, {hi:g}]"


def _cmd_limit(args) -> int:
    wheel, soil = Wheel(args.radius, args.width), _soil(args)
    try:  # everything is computed before anything is printed
        lim = tractive_limit(wheel, soil, args.slip)
    except TractiveLimitError as exc:
        raise TractiveLimitError(f"tractive limit, status {exc.status}: {exc}",
                                 exc.status) from None
    crit = None
    if args.load:
        try:
            crit = critical_load(wheel, soil, args.slip)
        except TractiveLimitError as exc:
            raise TractiveLimitError(f"critical load, status {exc.status}: {exc}",
                                     exc.status) from None
    lo, hi = lim.slip_interval
    out = {"soil": soil.name, "soil_parameters": soil.as_dict(), "radius": wheel.radius,
           "width": wheel.width, "slip": args.slip,
           "limit": {"definition": lim.definition, "slip_interval": [lo, hi],
                     "sinkage_ratio": lim.sinkage_ratio, "sinkage": lim.sinkage,
                     "worst_slip": lim.slip, "entry_angle_deg": math.degrees(lim.entry_angle),
                     "status": lim.status}}
    if crit is not None:
        out["critical_load"] = {"load": crit.load, "sinkage": crit.sinkage,
                                "sinkage_ratio": crit.sinkage_ratio, "critical_slip": crit.slip,
                                "status": crit.status,
                                "limited_by": crit.details.get("limited_by")}
    if args.json:
        print(json_text(out))
        return 0
    where = _slip_words(lo, hi)
    print(f"soil {soil.name or args.soil}, wheel r = {wheel.radius:g} m, b = {wheel.width:g} m, "
          f"{where}")
    what = ("the largest h/r with DP(h, s) = 0" if lo == hi else
            "beyond it DP < 0 at every slip of the interval")
    print(f"tractive limit ({what}):")
    L = out["limit"]
    print(_table(["h/r", "h [m]", "worst slip", "theta_f [deg]", "status"],
                 [[f"{L['sinkage_ratio']:.9f}", L["sinkage"], L["worst_slip"],
                   L["entry_angle_deg"], L["status"]]]))
    if crit is not None:
        C = out["critical_load"]
        print(f"critical load (the largest W with DP >= 0 at the load-balance sinkage at "
              f"some slip, {where}):")
        print(_table(["W [N]", "h [m]", "h/r", "critical slip", "status"],
                     [[f"{C['load']:.9g}", C["sinkage"], f"{C['sinkage_ratio']:.6f}",
                       C["critical_slip"], C["status"]]]))
    return 0


def _cmd_export_mpc(args) -> int:
    from ..mpc.export import export_c
    from .problems import load_problem

    problem = load_problem(args.file)
    if problem.kind != "mpc":
        raise InputError(f"{args.file}: export-mpc needs a problem of kind 'mpc', got "
                         f"{problem.kind!r}")
    try:
        res = export_c(problem.settings, problem.wheel, problem.soil.soil, args.out,
                       scenario=problem.scenario, cflags=args.cflags, force=args.force,
                       title=problem.title or args.file)
    except OSError as exc:  # e.g. a folder that cannot be written
        raise OutputError(f"{args.out}: cannot write the C project: {exc}") from None
    print(f"wrote {len(res.files)} files to {res.folder} (prediction forces "
          f"{res.settings.prediction_forces}, N = {res.settings.horizon}, CFLAGS {res.cflags})")
    print(f"build and run the demo: make -C {res.folder} run")
    return 0


_COMMANDS = {"forces": _cmd_forces, "sinkage": _cmd_sinkage, "soils": _cmd_soils,
             "report": _cmd_report, "run": _cmd_run, "fit": _cmd_fit, "limit": _cmd_limit,
             "export-mpc": _cmd_export_mpc}


def main(argv: list[str] | None = None, exiting: bool = False) -> int:
    """Entry point of the ``tracopt`` command; returns the exit status.

    Parameters
    ----------
    argv : list of str, optional
        The arguments after ``tracopt`` (default ``sys.argv[1:]``).
    exiting : bool, optional
        The process exits right after (the program ``tracopt``, :func:`entry`): SIGINT,
        SIGTERM and SIGHUP stay caught until the end and are ignored once the command
        has returned (its output is whole then), instead of getting their previous
        handlers back (:func:`tracopt.common.interrupts.handled`).

    Returns
    -------
    int
        0 on success; 2 for a :class:`tracopt.common.errors.TracoptError`, printed as
        one line ``tracopt: error: ...`` on stderr; 128 + the signal's number when
        SIGINT (130), SIGTERM (143) or SIGHUP (129) stopped it, the output folders as
        they were. Any other exception is a bug and propagates with its traceback.

    Examples
    --------
    >>> main(["sinkage", "--soil", "lunar", "--load", "60", "--slip", "0.3"])
    ... # doctest: +ELLIPSIS, +NORMALIZE_WHITESPACE
    soil lunar, wheel r = 0.1 m, b = 0.1 m
    W [N]    s  h [m]  h/r  DP [N]  T [N m]
    ...
    0
    >>> main(["forces", "--sinkage", "0.2", "--slip", "0.5"])  # h > r: one line on stderr
    2
    """
    argv = sys.argv[1:] if argv is None else [str(a) for a in argv]
    with interrupts.handled(exiting=exiting):  # SIGINT, SIGTERM, SIGHUP: unwind, 128 + signal
        try:
            args = build_parser().parse_args(join_negative_values(argv))
            status = _COMMANDS[args.command](args)
            interrupts.check()  # a signal some library swallowed: still an interrupt
            return status
        except TracoptError as exc:  # the user's to fix; anything else is a bug: traceback
            msg = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
            print(f"tracopt: error: {msg}", file=sys.stderr)
            return 2
        except BrokenPipeError:  # e.g. piped into head
            sys.stderr.close()
            return 0
        except KeyboardInterrupt as exc:  # Ctrl-C or a termination signal
            status = interrupts.exit_status(exc)
            print(f"tracopt: stopped by {_signal_name(status - 128)}", file=sys.stderr)
            return status


def entry() -> None:
    """The program ``tracopt`` (``python -m tracopt``): :func:`main`, then exit with
    its status; a signal after the command has returned no longer changes anything.

    Examples
    --------
    >>> import subprocess, sys
    >>> subprocess.run([sys.executable, "-m", "tracopt", "soils"], capture_output=True,
    ...                check=True).returncode
    0
    """
    sys.exit(main(exiting=True))


def _signal_name(signum: int) -> str:
    import signal

    try:
        return signal.Signals(signum).name
    except ValueError:  # pragma: no cover
        return f"signal {signum}"


if __name__ == "__main__":  # pragma: no cover
    entry()
