"""Property-based tests (hypothesis, issue 12): random CLI arguments for every verb,
random mutations of every bundled problem file and of a rig CSV, random API inputs at
and beyond the documented domain.

The properties: the command exits with status 0 and valid output, or 2 with exactly one
line ``tracopt: error: ...`` and nothing on stdout; never a traceback (an exception out
of ``main`` fails the test), never a hang beyond the work limit (every request is
bounded by ``--max-points``), strict JSON, and no partial output files (a failed run
leaves no folder; a finished one holds exactly the files its summary lists, and no
temporary file or folder is left beside it). The API either returns finite numbers for
valid input (NaN only where the input is NaN) or raises one ``InputError`` (or the
``SolverError`` it documents).

Each test runs twice: a bounded number of examples in the default run, and
``TRACOPT_HYPOTHESIS_SCALE`` (default 20) times more under the ``slow`` marker, which
also runs the expensive commands in full (``tracopt report``, fits, MPC and design
problems). Both are derandomised, so that a CI run is reproducible; ``make
test-explore`` (``TRACOPT_HYPOTHESIS_EXPLORE=1``) runs the slow ones with fresh random
examples, to hunt, and each failure it finds becomes a regression test of its own.
"""

from __future__ import annotations

import contextlib
import io
import json
import math
import os
import tempfile
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, example, given, settings
from hypothesis import strategies as st

import tracopt
from tracopt.app.cli import main
from tracopt.common.errors import InputError, SolverError, TracoptError

ROOT = Path(__file__).resolve().parents[1]
PROBLEMS = ROOT / "problems"
BUNDLED = sorted(PROBLEMS.glob("*.toml"))
RIG_TEXT = (PROBLEMS / "data" / "rig-synthetic.csv").read_text(encoding="utf-8")
SCALE = int(os.environ.get("TRACOPT_HYPOTHESIS_SCALE", "20"))
#: Fresh random examples on every run (hunting; ``make test-explore``). By default every
#: run draws the same examples, so that CI is reproducible: a failure found by hunting
#: becomes a regression test of its own.
EXPLORE = os.environ.get("TRACOPT_HYPOTHESIS_EXPLORE", "") not in ("", "0")
PROFILES = [pytest.param(False, id="default"),
            pytest.param(True, id="slow", marks=pytest.mark.slow)]
WHEEL, SAND = tracopt.Wheel(0.1, 0.1), tracopt.soils.get("dry-sand")


def budget(slow: bool, examples: int):
    """The settings of one property: ``examples`` by default, SCALE times more if slow."""
    return settings(max_examples=examples * SCALE if slow else examples, deadline=None,
                    database=None, derandomize=not (slow and EXPLORE), print_blob=True,
                    suppress_health_check=list(HealthCheck))


# ---------------------------------------------------------------------------------------
# running the command line in-process, and its properties
# ---------------------------------------------------------------------------------------

def run_cli(argv: list[str]) -> tuple[int, str, str]:
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            code = main(argv)
        except SystemExit as exc:  # argparse's --help
            code = exc.code or 0
    return code, out.getvalue(), err.getvalue()


def strict_json(text: str):
    def refuse(name):
        raise AssertionError(f"non-standard JSON constant {name}")
    return json.loads(text, parse_constant=refuse)


def check_outcome(code: int, out: str, err: str, argv) -> None:
    """Exit 0 with valid output, or 2 with exactly one error line and nothing else."""
    assert code in (0, 2), (argv, code, err)
    assert "Traceback" not in err, (argv, err)
    if code == 2:
        assert out == "", (argv, out)
        assert err.startswith("tracopt: error: "), (argv, err)
        assert len(err.splitlines()) == 1 and err.endswith("\n"), (argv, err)
        assert len(err.strip()) > len("tracopt: error:"), (argv, err)
    else:
        assert "tracopt: error" not in err, (argv, err)
        if "--json" in argv:
            strict_json(out)
        else:
            assert out.strip(), argv


def check_folder(out: Path, code: int, argv) -> None:
    """No partial output: a failed run made no folder, a finished one is complete."""
    parent = out.parent
    assert not [p.name for p in parent.iterdir() if p.name.startswith(f".{out.name}.")], argv
    if code != 0:
        assert not out.exists(), (argv, sorted(p.name for p in out.iterdir()))
        return
    names = sorted(p.name for p in out.iterdir())
    assert not [n for n in names if n.startswith(".") or n.endswith(".tmp")], (argv, names)
    if (out / "summary.json").exists():
        summary = strict_json((out / "summary.json").read_text())
        assert names == sorted(summary["files"]), (argv, names)
    else:  # tracopt report
        res = strict_json((out / "results.json").read_text())
        assert names == sorted(["results.json", "index.html", *res["figures"]]), argv


@contextlib.contextmanager
def scratch():
    """A fresh working folder (relative outputs land there), removed afterwards."""
    here = os.getcwd()
    with tempfile.TemporaryDirectory() as tmp:
        os.chdir(tmp)
        try:
            yield Path(tmp)
        finally:
            os.chdir(here)


# ---------------------------------------------------------------------------------------
# strategies of hostile values
# ---------------------------------------------------------------------------------------

SPECIAL = ["0", "-0", "1", "-1", "0.5", "-0.5", "1e308", "-1e308", "5e-324", "1e-17",
           "nan", "inf", "-inf", "-1.0000001", "1.0000001", "1e9", "-1e9", "0.0999999",
           "", " ", "abc", "0x10", "1_000", "--1", "1e", ".", "-", "１", "0.1\n2", "NaN"]
NUMBER = st.one_of(st.sampled_from(SPECIAL),
                   st.floats(allow_nan=True, allow_infinity=True).map(repr),
                   st.integers(-10**20, 10**20).map(str),
                   st.floats(-2.0, 2.0).map(lambda x: f"{x:.6g}"),
                   st.text(max_size=6))
SMALL_LIST = st.one_of(NUMBER, st.lists(st.one_of(st.sampled_from(SPECIAL[:22]),
                                                  st.floats(-1.5, 1.5).map(lambda x: f"{x:.4g}")),
                                        min_size=0, max_size=4).map(",".join))
SINKAGES = st.one_of(SMALL_LIST, st.lists(st.floats(1e-7, 0.11).map(lambda x: f"{x:.6g}"),
                                          min_size=1, max_size=3).map(",".join))
SLIPS = st.one_of(SMALL_LIST, st.lists(st.floats(-1.0, 1.0).map(lambda x: f"{x:.6g}"),
                                       min_size=1, max_size=3).map(",".join))
LOADS = st.one_of(SMALL_LIST, st.lists(st.floats(1e-6, 2000.0).map(lambda x: f"{x:.6g}"),
                                       min_size=1, max_size=3).map(",".join))
SOIL_NAME = st.one_of(st.sampled_from(["dry-sand", "lunar", "mud", "", "DRY-SAND"]),
                      st.text(max_size=8))
COUNT = st.one_of(st.sampled_from(["1", "3", "1000", "0", "-5", "1e7", "2.5", "x", ""]),
                  st.integers(-3, 10**7).map(str))
OVERRIDES = {f"--{k.replace('_', '-')}": NUMBER for k in tracopt.Soil.parameter_names}
WHEEL_OPTIONS = {"--soil": SOIL_NAME, "--radius": NUMBER, "--width": NUMBER, **OVERRIDES}


@st.composite
def argv_of(draw, verb: str, required: dict, optional: dict, flags=("--json",)):
    """An argv for ``verb``: each required option usually there, optional ones sometimes,
    flags sometimes, now and then an unknown option or a stray value."""
    parts = []
    for opt, values in required.items():
        if draw(st.integers(0, 19)):  # 95 %
            parts.append([opt, draw(values)])
    for opt, values in optional.items():
        if not draw(st.integers(0, 5)):  # 1 in 6
            parts.append([opt, draw(values)])
    for flag in flags:
        if draw(st.booleans()):
            parts.append([flag])
    if not draw(st.integers(0, 9)):
        parts.append([draw(st.sampled_from(["--bogus", "-x", "extra", "--slip"]))])
    parts = draw(st.permutations(parts))
    return [verb] + [x for part in parts for x in part]


# ---------------------------------------------------------------------------------------
# every verb of the command line
# ---------------------------------------------------------------------------------------

@pytest.mark.parametrize("slow", PROFILES)
def test_cli_forces_random_arguments(slow):
    @budget(slow, 60)
    @given(argv=argv_of("forces", {"--sinkage": SINKAGES, "--slip": SLIPS},
                        {**WHEEL_OPTIONS, "--max-points": COUNT}))
    @example(argv=["forces", "--sinkage", "0.01,0.02", "--slip", "-0.5,nan", "--json"])
    @example(argv=["forces", "--sinkage", "1e-7", "--slip", "0", "--soil", "lunar"])
    def prop(argv):
        code, out, err = run_cli(argv)
        check_outcome(code, out, err, argv)
        if code == 0 and "--json" in argv:
            for row in strict_json(out)["states"]:
                finite = all(row[k] is not None for k in ("sinkage", "slip"))
                if finite:  # NaN only where an input was NaN
                    assert row["drawbar_pull"] is not None and row["vertical_force"] is not None
    prop()


@pytest.mark.parametrize("slow", PROFILES)
def test_cli_limit_random_arguments(slow):
    @budget(slow, 25)
    @given(argv=argv_of("limit", {}, {**WHEEL_OPTIONS, "--slip": SLIPS},
                        flags=("--json", "--load")))
    @example(argv=["limit", "--slip", "-0.5,0.5", "--json", "--load"])
    @example(argv=["limit", "--slip", "-1e-3", "--soil", "lunar", "--radius", "1e308"])
    def prop(argv):
        code, out, err = run_cli(argv)
        check_outcome(code, out, err, argv)
        if code == 0 and "--json" in argv:
            lim = strict_json(out)["limit"]
            assert lim["status"] == "optimal"
            assert 0.0 < lim["sinkage_ratio"] < 1.0 and -1.0 <= lim["worst_slip"] <= 1.0
    prop()


@pytest.mark.parametrize("slow", PROFILES)
def test_cli_sinkage_random_arguments(slow):
    @budget(slow, 40)
    @given(argv=argv_of("sinkage", {"--load": LOADS, "--slip": SLIPS},
                        {**WHEEL_OPTIONS, "--max-points": COUNT}))
    @example(argv=["sinkage", "--load", "30,1e-20", "--slip", "0.2", "--json"])
    @example(argv=["sinkage", "--load", "30", "--slip", "-1,1", "--soil", "lunar"])
    def prop(argv):
        code, out, err = run_cli(argv)
        check_outcome(code, out, err, argv)
    prop()


@pytest.mark.parametrize("slow", PROFILES)
def test_cli_soils_random_arguments(slow):
    @budget(slow, 10)
    @given(argv=argv_of("soils", {}, {"--soil": SOIL_NAME}))
    def prop(argv):
        code, out, err = run_cli(argv)
        check_outcome(code, out, err, argv)
    prop()


#: Output folders that must fail (relative to the scratch folder): a file, below a
#: file, a place that takes no folders, an empty name.
BAD_OUT = ["file", "file/sub", "/proc/tracopt-test/x", "", " "]


@pytest.mark.parametrize("slow", PROFILES)
def test_cli_report_random_arguments(slow):
    outs = st.sampled_from(BAD_OUT + (["rep", "a/b/rep", "file2"] if slow else []))

    @budget(slow, 8 if not slow else 1)  # a report that runs takes 10 s
    @given(argv=argv_of("report", {"--out": outs}, {}))
    def prop(argv):
        if not slow and "--out" not in argv:  # the default folder: a whole report (10 s)
            argv = argv + ["--out", "file"]
        with scratch() as tmp:
            (tmp / "file").write_text("a file")
            code, out, err = run_cli(argv)
            check_outcome(code, out, err, argv)
            if "--out" in argv and code == 0:
                check_folder(tmp / argv[argv.index("--out") + 1], code, argv)
            assert (tmp / "file").read_text() == "a file"
    prop()


def _mutate_rig(draw) -> str:
    lines = RIG_TEXT.splitlines(keepends=True)
    for _ in range(draw(st.integers(0, 3))):
        op = draw(st.sampled_from(["cell", "drop", "dup", "insert", "header", "bom", "ends",
                                   "truncate"]))
        k = draw(st.integers(0, len(lines) - 1))
        if op == "cell" and "," in lines[k]:
            cells = lines[k].rstrip("\n").split(",")
            j = draw(st.integers(0, len(cells) - 1))
            cells[j] = draw(st.one_of(st.sampled_from(SPECIAL), st.text(max_size=5)))
            lines[k] = ",".join(cells) + "\n"
        elif op == "drop":
            del lines[k]
        elif op == "dup":
            lines.insert(k, lines[k])
        elif op == "insert":
            lines.insert(k, draw(st.sampled_from(["\n", "# c\n", "\x0c\n", "a,b\n", "\u2028\n",
                                                  "1,2,3,4,5,6,7\n", ",,,,,\n"])))
        elif op == "header":
            lines[0] = draw(st.sampled_from(["slip [%],drawbar_pull [kN]\n", "slip,dp\n",
                                             "slip [-],slip [-]\n", "\n", "run,time [s]\n"]))
        elif op == "bom":
            lines[0] = "\ufeff" + lines[0]
        elif op == "ends":
            lines = [ln.replace("\n", draw(st.sampled_from(["\r\n", "\r", "\n"])))
                     for ln in lines]
        elif op == "truncate":
            lines = lines[:k + 1]
        if not lines:
            lines = ["\n"]
    return "".join(lines)


@st.composite
def rig_texts(draw):
    return _mutate_rig(draw)


@pytest.mark.parametrize("slow", PROFILES)
def test_cli_fit_random_arguments(slow):
    params = st.one_of(st.sampled_from(["friction_angle", "friction_angle,k_phi",
                                        "shear_deformation_modulus", "radius", ""]),
                       st.text(max_size=8))

    @budget(slow, 2)  # a fit takes seconds
    @given(rig=rig_texts(), argv=argv_of(
        "fit", {"DATA": st.just("rig.csv"), "--radius": st.sampled_from(["0.1", "-1", "x"]),
                "--width": st.sampled_from(["0.1", "1e308"]), "--fit": params},
        {"--sinkage": st.sampled_from(["measured", "load", "slip-sinkage", "x"]),
         "--starts": st.sampled_from(["1", "2", "0", "1000000"]),
         "--on-bad-row": st.sampled_from(["error", "skip", "x"]),
         "--noise": st.sampled_from(["drawbar_pull=0.5", "torque=-1", "x", "a=1:2"]),
         "--bounds": st.sampled_from(["friction_angle=20:45", "friction_angle=45:20", "x=1"]),
         "--residuals": st.sampled_from(["drawbar_pull", "torque", "drawbar_pull,sinkage"]),
         "--vehicle-loads": st.sampled_from(["40,40", "-1", ""]),
         "--resistance": st.sampled_from(["-1e9", "0", "nan"]),
         "--max-points": st.sampled_from(["100", "1e9"]),
         "--out": st.sampled_from(["out", "file/sub"])}))
    @example(rig=RIG_TEXT, argv=["fit", "DATA", "rig.csv", "--radius", "0.1", "--width", "0.1",
                                 "--fit", "friction_angle", "--starts", "1", "--out", "out",
                                 "--json"])
    def prop(rig, argv):
        argv = [a for a in argv if a != "DATA"]  # the data file is a positional argument
        # a million starts with the limit raised to 1e9 would run them all: not a probe
        assume("--starts" not in argv or argv[argv.index("--starts") + 1] != "1000000"
               or "--max-points" not in argv)
        with scratch() as tmp:
            (tmp / "rig.csv").write_text(rig, encoding="utf-8")
            (tmp / "file").write_text("a file")
            code, out, err = run_cli(argv)
            check_outcome(code, out, err, argv)
            if "--out" in argv and argv[argv.index("--out") + 1] == "out":
                check_folder(tmp / "out", code, argv)
    prop()


# ---------------------------------------------------------------------------------------
# random mutations of every bundled problem file
# ---------------------------------------------------------------------------------------

TOML_VALUES = ["0", "-1", "1e308", "1e-300", "nan", "inf", "-inf", "9223372036854775807",
               "1e9", "1000000000", "0.5", "2", '""', '"x"', '"lunar"', '"dry-sand"',
               "true", "[]", "[1, 2]", "[0.5, 0.1]", "[[1, 2]]", "{}",
               "{ start = 0.0, stop = 1.0, num = 3 }",
               "{ start = 0.0, stop = 1.0, num = 100000000 }", '"\\u2028"', "[1e-20]"]
TOML_LINES = ["[limits]\nmax_points = 3\n", "junk = 1\n", "[extra]\n", "kind = \"limit\"\n",
              "[output]\nformats = [\"pdf\"]\n", "[[limit]]\nslip = 0.5\n", "x = [[[[1]]]]\n"]


@st.composite
def problem_texts(draw):
    path = draw(st.sampled_from(BUNDLED))
    lines = path.read_text(encoding="utf-8").splitlines(keepends=True)
    for _ in range(draw(st.integers(1, 3))):
        k = draw(st.integers(0, max(len(lines) - 1, 0)))
        op = draw(st.sampled_from(["value", "value", "value", "drop", "dup", "insert",
                                   "truncate", "bom"]))
        if op == "value" and lines and "=" in lines[k] and not lines[k].lstrip().startswith("#"):
            key = lines[k].split("=", 1)[0]
            lines[k] = f"{key}= {draw(st.sampled_from(TOML_VALUES))}\n"
        elif op == "drop" and lines:
            del lines[k]
        elif op == "dup" and lines:
            lines.insert(k, lines[k])
        elif op == "insert":
            lines.insert(k, draw(st.sampled_from(TOML_LINES)))
        elif op == "truncate":
            lines = lines[:k]
        elif op == "bom" and lines:
            lines[0] = "\ufeff" + lines[0]
    return path.name, "".join(lines)


#: Kinds whose bundled problems run in seconds (the default run solves only those).
CHEAP_KINDS = ("forces", "sinkage", "limit", "limit-surface")


@pytest.mark.parametrize("slow", PROFILES)
def test_run_random_mutations_of_bundled_problems(slow):
    from tracopt.app.problems import load_problem
    from tracopt.app.runner import check_size, work

    @budget(slow, 40)
    @given(named=problem_texts(), as_json=st.booleans())
    @example(named=("forces-nominal.toml", (PROBLEMS / "forces-nominal.toml").read_text()),
             as_json=True)
    @example(named=("limit-nominal.toml", (PROBLEMS / "limit-nominal.toml").read_text()
                    + "[limits]\nmax_points = 1\n"), as_json=False)
    def prop(named, as_json):
        name, text = named
        with scratch() as tmp:
            problem_dir = tmp / "problems"
            problem_dir.mkdir()
            (problem_dir / "data").symlink_to(PROBLEMS / "data")
            path = problem_dir / name
            path.write_text(text, encoding="utf-8")
            try:  # the file alone: a clean error or a problem
                problem = load_problem(path, max_points=3000)
                check_size(problem)
            except TracoptError as exc:
                assert str(exc).startswith(str(path)), str(exc)
                problem = None
            size = work(problem) if problem is not None else None
            if not slow and problem is not None and (
                    problem.kind not in CHEAP_KINDS or size is None or size.points > 400):
                return  # valid but too long for the default run
            argv = ["run", str(path), "--out", str(tmp / "out"), "--max-points", "3000"]
            argv += ["--json"] if as_json else []
            code, out, err = run_cli(argv)
            check_outcome(code, out, err, argv)
            check_folder(tmp / "out", code, argv)
    prop()


# ---------------------------------------------------------------------------------------
# random mutations of a rig CSV
# ---------------------------------------------------------------------------------------

@pytest.mark.parametrize("slow", PROFILES)
def test_rig_csv_random_mutations(slow):
    from tracopt.estimation.rigdata import RigDataError, parse_rig_csv

    @budget(slow, 100)
    @given(text=rig_texts(), policy=st.sampled_from(["error", "skip"]),
           radius=st.sampled_from([None, 0.1, 0.01]))
    def prop(text, policy, radius):
        n_lines = len(text.replace("\r\n", "\n").replace("\r", "\n").split("\n"))
        try:
            d = parse_rig_csv(text, radius=radius, on_bad_row=policy, origin="rig.csv")
        except RigDataError as exc:
            msg = str(exc)
            assert msg.startswith("rig.csv"), msg
            head = msg.split(" ", 1)[0]
            if head.count(":") >= 2:  # rig.csv:LINE: names a line of the file
                assert 1 <= int(head.split(":")[1]) <= n_lines, msg
            return
        assert len(d) >= 1 and np.all(np.abs(d.slip) <= 1.0)
        assert np.all(np.isfinite(d.drawbar_pull))
        assert len(set(d.lines)) == len(d.lines) and all(1 <= k <= n_lines for k in d.lines)
        if policy == "skip":  # every data line is used or reported, none silently dropped
            assert not set(d.lines) & {k for k, _ in d.skipped}
        for name in ("drawbar_pull", "rail_force", "load", "torque"):
            x = getattr(d, name)
            if x is not None:
                assert np.all(np.abs(x[np.isfinite(x)]) <= 1e9)
    prop()


# ---------------------------------------------------------------------------------------
# random API inputs at and beyond the documented domain
# ---------------------------------------------------------------------------------------

HOSTILE = st.one_of(st.none(), st.booleans(), st.text(max_size=4), st.just([]),
                    st.just([[0.01], [0.02, 0.03]]), st.just({"a": 1}), st.just(1j),
                    st.floats(allow_nan=True, allow_infinity=True),
                    st.lists(st.floats(allow_nan=True, allow_infinity=True), max_size=4))


def _array_or_hostile(elements):
    return st.one_of(elements, st.lists(elements, min_size=1, max_size=4),
                     st.lists(elements, min_size=1, max_size=3).map(
                         lambda x: np.ma.masked_array(x, mask=[i % 2 == 1
                                                               for i in range(len(x))])),
                     HOSTILE)


DIMENSION = st.one_of(st.floats(1e-7, 2e3), st.sampled_from([1e-6, 1e3, 0.0, -0.1, 1e308,
                                                             5e-324, math.nan]))


def _soil(draw):
    base = tracopt.soils.get(draw(st.sampled_from(["dry-sand", "lunar"])))
    if draw(st.booleans()):
        return base
    name = draw(st.sampled_from(["friction_angle", "shear_deformation_modulus", "cohesion",
                                 "n", "c1", "c2"]))
    lo, hi = {"friction_angle": (-10, 100), "shear_deformation_modulus": (-0.01, 0.1),
              "cohesion": (-100, 5000), "n": (-0.5, 1.8), "c1": (-0.1, 1.1),
              "c2": (-0.1, 0.6)}[name]
    return base.replace(**{name: draw(st.floats(lo, hi))})


@st.composite
def soils_or_errors(draw):
    try:
        return _soil(draw)
    except InputError:
        return None


@pytest.mark.parametrize("slow", PROFILES)
def test_wheel_forces_random_inputs(slow):
    @budget(slow, 60)
    @example(r=0.1, b=0.1, soil=SAND, h=np.ma.masked_array([0.01, 0.02], mask=[False, True]),
             s=[[-1.0], [math.nan], [1.0]])
    @given(r=DIMENSION, b=DIMENSION, soil=soils_or_errors(),
           h=_array_or_hostile(st.floats(-0.01, 0.12) | st.sampled_from([1e-7, 1e-17,
                                                                         math.nan])),
           s=_array_or_hostile(st.floats(-1.1, 1.1) | st.sampled_from([-1.0, 0.0, 1.0,
                                                                       math.nan])))
    def prop(r, b, soil, h, s):
        assume(soil is not None)
        try:
            wheel = tracopt.Wheel(r, b)
            res = tracopt.wheel_forces(wheel, soil, h, s)
        except InputError:
            return
        hh, ss = np.broadcast_arrays(np.ma.filled(np.ma.asarray(h, float), np.nan),
                                     np.ma.filled(np.ma.asarray(s, float), np.nan))
        given_nan = np.isnan(hh) | np.isnan(ss)
        for out in (res.drawbar_pull, res.vertical_force, res.torque, res.entry_angle):
            assert np.array_equal(np.isnan(out), given_nan)  # NaN exactly where given
            assert np.all(np.isfinite(out[~given_nan]))
    prop()


@pytest.mark.parametrize("slow", PROFILES)
def test_sinkage_for_load_random_inputs(slow):
    @budget(slow, 25)
    @example(r=0.1, soil=SAND, load=[1.0, 30.0, math.nan], s=0.3)
    @given(r=DIMENSION, soil=soils_or_errors(),
           load=_array_or_hostile(st.floats(-1.0, 1e5) | st.sampled_from([1e-300, 1e-20,
                                                                          math.nan])),
           s=st.floats(-1.0, 1.0) | st.sampled_from([math.nan, 1.5]))
    def prop(r, soil, load, s):
        assume(soil is not None)
        try:
            wheel = tracopt.Wheel(r, 0.1)
            h = tracopt.sinkage_for_load(wheel, soil, load, s)
        except InputError:
            return
        w = np.broadcast_to(np.ma.filled(np.ma.asarray(load, float), np.nan), np.shape(h))
        ok = ~(np.isnan(w) | np.isnan(s))
        assert np.array_equal(np.isnan(h), ~ok)
        assert np.all((h[ok] >= 1e-6 * wheel.radius) & (h[ok] < wheel.radius))
    prop()


@pytest.mark.parametrize("slow", PROFILES)
def test_tractive_limit_random_inputs(slow):
    slips = st.one_of(st.floats(-1.2, 1.2), st.tuples(st.floats(-1.1, 1.1), st.floats(-1.1, 1.1)),
                      st.just(np.array(1.0)), st.just(np.array([0.0, 1.0])), HOSTILE)

    @budget(slow, 5)
    @given(r=st.floats(0.02, 1.0) | DIMENSION, soil=soils_or_errors(), slip=slips,
           scan=st.sampled_from([33, 2, 1, 0, 9.5]))
    @example(r=0.1, soil=SAND, slip=np.array(1.0), scan=33)
    @example(r=0.3, soil=tracopt.soils.get("lunar"), slip=(-0.5, 1.0), scan=2)
    def prop(r, soil, slip, scan):
        assume(soil is not None)
        try:
            lim = tracopt.tractive_limit(tracopt.Wheel(r, 0.1), soil, slip, scan_slips=scan)
        except (InputError, SolverError):  # SolverError: TractiveLimitError, documented
            return
        assert lim.status == "optimal" and 0.0 < lim.sinkage_ratio < 0.995
    prop()


@pytest.mark.parametrize("slow", PROFILES)
def test_limit_surface_random_inputs(slow):
    axis = st.one_of(st.lists(st.floats(0.03, 0.5), min_size=1, max_size=2, unique=True),
                     st.just([]), st.just(["0.1"]), st.just([0.1, math.nan]), HOSTILE)

    @budget(slow, 4)
    @given(radius=axis, phi=st.none() | st.lists(st.floats(15.0, 45.0), min_size=1,
                                                 max_size=2) | HOSTILE,
           chunk=st.sampled_from([1000, 1, 0, -1]), max_points=st.sampled_from([None, 1, 3]))
    @example(radius=[0.1, 0.2], phi=[12.0, 30.0], chunk=1, max_points=None)
    def prop(radius, phi, chunk, max_points):
        try:
            surf = tracopt.limit_surface(SAND, radius=radius, friction_angle=phi, chunk=chunk,
                                         max_points=max_points)
        except InputError:
            return
        ok = surf.status == "optimal"
        assert np.all(np.isfinite(surf.sinkage_ratio[ok]))
        assert np.all(np.isnan(surf.sinkage_ratio[~ok]))
    prop()


@pytest.mark.parametrize("slow", PROFILES)
def test_records_random_values(slow):
    from tracopt.design import DesignSpec, MassModel

    value = st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.integers(-5, 10),
                      st.none(), st.booleans(), st.text(max_size=3))

    @budget(slow, 60)
    @given(load=value, fraction=value, slip_max=value, density=value, radius=value)
    def prop(load, fraction, slip_max, density, radius):
        for build in (lambda: DesignSpec(load=load, drawbar_pull_fraction=fraction,
                                         slip_max=slip_max),
                      lambda: MassModel(density=density),
                      lambda: tracopt.Wheel(radius, 0.1)):
            try:
                rec = build()
            except InputError:
                continue
            if isinstance(rec, DesignSpec):
                assert rec.required_drawbar_pull >= 0.0 and rec.load > 0
            if isinstance(rec, tracopt.Wheel):
                assert 1e-6 <= rec.radius <= 1e3
    prop()
