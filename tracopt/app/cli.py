"""The ``tracopt`` command line: parses arguments and calls the public API, nothing else.

A :class:`tracopt.common.errors.TracoptError` — a bad argument (:class:`UsageError`), a
bad value or file (``InputError``), a computation without a trustworthy result
(``SolverError``) — prints one line ``tracopt: error: ...`` naming the value and what is
allowed, and exits with status 2 (no traceback). Any other exception is a bug in
tracopt: it propagates with its traceback (exit status 1 from Python).
"""

from __future__ import annotations

import argparse
import json
import sys

import numpy as np

from ..common.errors import InputError, TracoptError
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
    try:
        return [float(x) for x in text.split(",") if x.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number or comma-separated numbers, "
                                         f"got {text!r}") from None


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
    p = sub.add_parser("sinkage", help="sinkage at which the wheel carries a load")
    _add_wheel_soil(p)
    p.add_argument("--load", type=_floats, required=True, help="wheel load W [N]")
    p.add_argument("--slip", type=_floats, required=True, help="slip s in [-1, 1]")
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
    p.add_argument("--noise", type=_pairs, default=None,
                   help="noise std per quantity, e.g. drawbar_pull=0.5,torque=0.05")
    p.add_argument("--bounds", type=_pairs, default=None,
                   help="bounds, e.g. friction_angle=20:45")
    p.add_argument("--residuals", default=None,
                   help="quantities compared with the data, e.g. drawbar_pull,torque,sinkage")
    p.add_argument("--vehicle-loads", type=_floats, default=None,
                   help="wheel loads [N] of a vehicle on the fitted soil: its steady slip")
    p.add_argument("--resistance", type=float, default=0.0,
                   help="external resistance of the vehicle [N] (0)")
    p.add_argument("--out", default=None, help="write figures, CSV and summary here")
    p.add_argument("--json", action="store_true", help="print the summary as JSON")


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
    h, s = np.meshgrid(np.asarray(args.sinkage), np.asarray(args.slip), indexing="ij")
    res = wheel_forces(wheel, soil, h.ravel(), s.ravel())
    rows = [dict(sinkage=float(a), sinkage_ratio=float(a / wheel.radius), slip=float(b),
                 drawbar_pull=float(c), vertical_force=float(d), torque=float(e),
                 entry_angle_deg=float(np.degrees(f)), max_stress_angle_deg=float(np.degrees(g)))
            for a, b, c, d, e, f, g in zip(res.sinkage, res.slip, res.drawbar_pull,
                                           res.vertical_force, res.torque, res.entry_angle,
                                           res.max_stress_angle)]
    if args.json:
        print(json.dumps({"soil": soil.name, "radius": wheel.radius, "width": wheel.width,
                          "states": rows}, indent=2))
    else:
        print(f"soil {soil.name or args.soil}, wheel r = {wheel.radius:g} m, b = {wheel.width:g} m")
        print(_table(["h [m]", "h/r", "s", "DP [N]", "Fz [N]", "T [N m]", "theta_f [deg]",
                      "theta_m [deg]"], [list(r.values()) for r in rows]))
    return 0


def _cmd_sinkage(args) -> int:
    wheel, soil = Wheel(args.radius, args.width), _soil(args)
    w, s = np.meshgrid(np.asarray(args.load), np.asarray(args.slip), indexing="ij")
    h = sinkage_for_load(wheel, soil, w.ravel(), s.ravel())
    res = wheel_forces(wheel, soil, h, s.ravel())
    rows = [dict(load=float(a), slip=float(b), sinkage=float(c), sinkage_ratio=float(c / wheel.radius),
                 drawbar_pull=float(d), torque=float(e))
            for a, b, c, d, e in zip(w.ravel(), s.ravel(), h, res.drawbar_pull, res.torque)]
    if args.json:
        print(json.dumps({"soil": soil.name, "radius": wheel.radius, "width": wheel.width,
                          "states": rows}, indent=2))
    else:
        print(f"soil {soil.name or args.soil}, wheel r = {wheel.radius:g} m, b = {wheel.width:g} m")
        print(_table(["W [N]", "s", "h [m]", "h/r", "DP [N]", "T [N m]"],
                     [list(r.values()) for r in rows]))
    return 0


def _cmd_soils(args) -> int:
    rows = soils.table()
    if args.json:
        print(json.dumps(rows, indent=2))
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
        print(json.dumps(summary, indent=2))
    else:
        print(summary["text"])
    return 0


def _cmd_run(args) -> int:
    from .problems import load_problem
    from .runner import solve  # matplotlib only when needed

    problem = load_problem(args.file)
    try:
        result = solve(problem, out=args.out, workers=args.workers, scheduler=args.scheduler,
                       chunks=args.chunks)
    except OSError as exc:  # e.g. an output folder that cannot be written
        raise InputError(f"{args.file}: cannot write the results: {exc}") from None
    print(json.dumps(result.summary, indent=2) if args.json else result.text)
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
        vehicle_loads=args.vehicle_loads, resistance=args.resistance)
    try:
        text, summary = fit_problem.run(problem, args.out)
    except OSError as exc:
        raise InputError(f"cannot write the results: {exc}") from None
    print(json.dumps(summary, indent=2) if args.json else text)
    return 0


_COMMANDS = {"forces": _cmd_forces, "sinkage": _cmd_sinkage, "soils": _cmd_soils,
             "report": _cmd_report, "run": _cmd_run, "fit": _cmd_fit}


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``tracopt`` command; returns the exit status.

    Parameters
    ----------
    argv : list of str, optional
        The arguments after ``tracopt`` (default ``sys.argv[1:]``).

    Returns
    -------
    int
        0 on success; 2 for a :class:`tracopt.common.errors.TracoptError`, printed as
        one line ``tracopt: error: ...`` on stderr; 130 on an interrupt. Any other
        exception is a bug and propagates with its traceback.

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
    try:
        args = build_parser().parse_args(argv)
        return _COMMANDS[args.command](args)
    except TracoptError as exc:  # the user's to fix; anything else is a bug: traceback
        msg = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        print(f"tracopt: error: {msg}", file=sys.stderr)
        return 2
    except BrokenPipeError:  # e.g. piped into head
        sys.stderr.close()
        return 0
    except KeyboardInterrupt:  # pragma: no cover
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
