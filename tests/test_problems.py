"""Problem files (tracopt/app/problems.py, runner.py, checks.py) and ``tracopt run``:
parsing, errors, results on disk."""

from __future__ import annotations

import ast
import json
import subprocess
import sys
import types
from pathlib import Path

import numpy as np
import pytest

import tracopt
from tracopt.app.checks import Validator
from tracopt.app.cli import main
from tracopt.app.problems import (
    ForcesProblem,
    LimitProblem,
    Problem,
    ProblemError,
    ReportProblem,
    SinkageProblem,
    Solved,
    SurfaceProblem,
    load_problem,
    plugin_module,
)
from tracopt.app.runner import solve

ROOT = Path(__file__).resolve().parents[1]
PROBLEMS = ROOT / "problems"
BUNDLED = sorted(PROBLEMS.glob("*.toml"))

WHEEL = '[wheel]\nradius = 0.1\nwidth = 0.1\n'
SOIL = '[soil]\nname = "dry-sand"\n'
LIMIT = 'kind = "limit"\n' + WHEEL + SOIL + '[limit]\nslip = 1.0\n'
TINY_SURFACE = '''kind = "limit-surface"
title = "tiny"
[soil]
name = "dry-sand"
[surface]
radius = [0.1, 0.3]
friction_angle = { start = 25.0, stop = 30.0, num = 2 }
width = 0.1
slip = [0.0, 1.0]
'''


def write(tmp_path, text, name="problem.toml"):
    path = tmp_path / name
    path.write_text(text)
    return path


def run(capsys, *argv):
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


# --------------------------------------------------------------------------------------
# the bundled files
# --------------------------------------------------------------------------------------

def test_bundled_problem_files_exist():
    names = {p.name for p in BUNDLED}
    assert {"paper.toml", "limit-surface-dry-sand.toml", "limit-nominal.toml",
            "forces-nominal.toml"} <= names


@pytest.mark.parametrize("path", BUNDLED, ids=lambda p: p.name)
def test_bundled_problem_file_parses(path):
    problem = load_problem(path)  # parsing only: the big surface is not solved here
    assert problem.origin == str(path) and problem.title
    builtin = (LimitProblem, SurfaceProblem, ForcesProblem, SinkageProblem, ReportProblem)
    plugin = plugin_module(problem.kind)
    assert isinstance(problem, builtin) if plugin is None else isinstance(problem, Problem)


def test_canonical_surface_is_the_issues_grid():
    p = load_problem(PROBLEMS / "limit-surface-dry-sand.toml")
    axes = dict(p.axes)
    assert list(axes) == ["radius", "friction_angle", "shear_deformation_modulus"]
    assert [len(v) for v in axes.values()] == [20, 20, 20]
    assert (axes["radius"][0], axes["radius"][-1]) == (0.05, 1.0)
    assert (axes["friction_angle"][0], axes["friction_angle"][-1]) == (20.0, 45.0)
    assert (axes["shear_deformation_modulus"][0],
            axes["shear_deformation_modulus"][-1]) == (0.005, 0.05)
    assert p.width == 0.1 and p.slip == (0.0, 1.0) and p.soil.soil == tracopt.soils.get("dry-sand")
    assert p.output.formats == ("npz", "csv", "png")


def test_limit_nominal_has_both_definitions():
    p = load_problem(PROBLEMS / "limit-nominal.toml")
    assert p.slips == (1.0, (0.0, 1.0))
    assert p.wheel == tracopt.Wheel(0.1, 0.1)


# --------------------------------------------------------------------------------------
# errors: the message names the file, the key and what is allowed
# --------------------------------------------------------------------------------------

@pytest.mark.parametrize("text,words", [
    ('kind = "limit"\n[wheel]\nraduis = 0.1\nwidth = 0.1\n' + SOIL + '[limit]\nslip = 1\n',
     ["unknown key 'raduis' in [wheel]; allowed: radius, width", "did you mean 'radius'"]),
    (LIMIT.replace('name = "dry-sand"', 'name = "dry-sand"\nfriction_angel = 30'),
     ["unknown key 'friction_angel' in [soil]", "friction_angle"]),
    (LIMIT + '[output]\ndri = "x"\n', ["unknown key 'dri' in [output]; allowed: dir, formats"]),
    (LIMIT + '[limt]\nslip = 1\n', ["unknown key 'limt' at top level", "did you mean 'limit'"]),
    (LIMIT.replace('[limit]\nslip', '[limit]\nslipp'), ["unknown key 'slipp' in [limit]",
                                                       "allowed: slip"]),
    (TINY_SURFACE.replace("num = 2", "nmu = 2"),
     ["unknown key 'nmu' in [surface] friction_angle; allowed: start, stop, num, spacing"]),
    (TINY_SURFACE.replace("width = 0.1", "widht = 0.1"), ["unknown key 'widht' in [surface]"]),
    (TINY_SURFACE + WHEEL, ["[wheel] is not used by kind 'limit-surface'"]),
    ('kind = "limt"\n', [("kind must be one of 'limit', 'limit-surface', 'forces', "
                          "'sinkage', 'report', 'mpc', 'design', 'fit', 'critical-load', "
                          "'atlas', got 'limt'")]),
    ('title = "no kind"\n', ["missing key 'kind'"]),
    ('kind = "forces"\n' + WHEEL + SOIL, ["missing section [forces]"]),
    ('kind = "report"\n[output]\nformats = ["png"]\n',
     ["unknown key 'formats' in [output]; allowed: dir"]),
])
def test_misspelt_or_missing_key_names_key_and_file(tmp_path, text, words):
    path = write(tmp_path, text)
    with pytest.raises(ProblemError) as info:
        load_problem(path)
    msg = str(info.value)
    assert msg.startswith(f"{path}: ")
    for w in words:
        assert w in msg
    assert "\n" not in msg


@pytest.mark.parametrize("text,words", [
    (LIMIT.replace("radius = 0.1", "radius = -0.1"), "[wheel] radius must be > 0 m, got -0.1"),
    (LIMIT.replace("radius = 0.1", 'radius = "big"'), "[wheel] radius must be a number, got 'big'"),
    (LIMIT.replace("radius = 0.1", "radius = true"), "[wheel] radius must be a number, got True"),
    (LIMIT.replace("radius = 0.1", "radius = nan"), "[wheel] radius must be finite"),
    (LIMIT.replace('"dry-sand"', '"mud"'), "[soil] name: unknown soil 'mud'"),
    (LIMIT.replace('"dry-sand"', '"dry-sand"\nfriction_angle = 95'),
     "[soil] friction_angle must be in (0, 90) degrees, got 95"),
    (LIMIT.replace('name = "dry-sand"', 'n = 1.0'), "[soil] needs a name"),
    (LIMIT.replace("slip = 1.0", "slip = 1.5"), "[limit] slip must be in [-1, 1], got 1.5"),
    (LIMIT.replace("slip = 1.0", "slip = [1.0, 0.0]"), "-1 <= lo <= hi <= 1"),
    (LIMIT.replace("slip = 1.0", "slip = [0, 0.5, 1]"), "a number in [-1, 1] or a [lo, hi] pair"),
    (LIMIT.replace("slip = 1.0", 'slip = "all"'), "[limit] slip must be a number, got 'all'"),
    (LIMIT + '[output]\nformats = ["pdf"]\n',
     "[output] formats: 'pdf' is not available for kind 'limit'; allowed: csv"),
    (LIMIT + '[output]\ndir = 3\n', "dir ([output]) must be a string, got 3"),
    (TINY_SURFACE.replace("radius = [0.1, 0.3]", "radius = [0.3, 0.1]"),
     "[surface] radius must be strictly increasing"),
    (TINY_SURFACE.replace("radius = [0.1, 0.3]", "radius = []"), "[surface] radius must not be empty"),
    (TINY_SURFACE.replace("num = 2", "num = 0"), "[surface] friction_angle.num must be an integer >= 1"),
    (TINY_SURFACE.replace("stop = 30.0", "stop = 95.0"),
     "[surface] friction_angle must be in (0, 90) degrees, got 95"),
    (TINY_SURFACE.replace('name = "dry-sand"', 'name = "dry-sand"\nfriction_angle = 30'),
     "[surface] friction_angle sweeps the friction_angle set in [soil]"),
    ('kind = "forces"\n' + WHEEL + SOIL + '[forces]\nsinkage = [0.01, 0.2]\nslip = 0.5\n',
     "[forces] sinkage must be in (0, radius=0.1) m, got 0.2"),
    ('kind = "forces"\n' + WHEEL + SOIL + '[forces]\nsinkage = 0.01\nsinkage_ratio = 0.1\n'
     'slip = 0.5\n', "exactly one of sinkage [m] or sinkage_ratio [-]"),
    ('kind = "sinkage"\n' + WHEEL + SOIL + '[sinkage]\nload = [10, -3]\nslip = 0.5\n',
     "[sinkage] load must be > 0 N, got -3"),
    ('kind = "limit"\n[wheel]\nradius = 0.1\nwidth = ', "invalid TOML"),
])
def test_bad_value_names_key_and_file(tmp_path, text, words):
    path = write(tmp_path, text)
    with pytest.raises(ProblemError) as info:
        load_problem(path)
    assert str(info.value).startswith(f"{path}: ")
    assert words in str(info.value)
    assert isinstance(info.value, ValueError)


def test_missing_file_is_a_problem_error(tmp_path):
    with pytest.raises(ProblemError, match="cannot read the problem file"):
        load_problem(tmp_path / "nope.toml")


# --------------------------------------------------------------------------------------
# tracopt run
# --------------------------------------------------------------------------------------

def _no_partial_files(folder: Path):
    assert not [p for p in folder.iterdir() if p.name.startswith(".") or p.suffix == ".tmp"]


def test_run_tiny_surface_json(tmp_path, capsys):
    path = write(tmp_path, TINY_SURFACE)
    out = tmp_path / "out"
    code, stdout, err = run(capsys, "run", path, "--json", "--out", out)
    assert code == 0, err
    summary = json.loads(stdout)
    assert summary == json.loads((out / "summary.json").read_text())
    assert summary["files"] == ["surface.npz", "surface.csv", "surface.png", "summary.json"]
    assert summary["kind"] == "limit-surface" and summary["out"] == str(out)
    assert sorted(p.name for p in out.iterdir()) == sorted(summary["files"])
    _no_partial_files(out)
    # the numbers are those of the public API called directly
    ref = tracopt.limit_surface(tracopt.soils.get("dry-sand"), radius=[0.1, 0.3],
                                friction_angle=[25.0, 30.0], width=0.1, slip=(0.0, 1.0))
    data = np.load(out / "surface.npz")
    np.testing.assert_array_equal(data["sinkage_ratio"], ref.sinkage_ratio)
    assert summary["results"]["status"] == {"optimal": 4}
    assert summary["results"]["sinkage_ratio_max"] == float(np.nanmax(ref.sinkage_ratio))
    assert len((out / "surface.csv").read_text().splitlines()) == 1 + 4
    assert (out / "surface.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_run_limit_text_and_files(tmp_path, capsys):
    path = write(tmp_path, LIMIT.replace("slip = 1.0", "slip = 1.0\n[[limit]]\nslip = [0.0, 1.0]")
                 .replace("[limit]", "[[limit]]", 1))
    out = tmp_path / "limits"
    code, stdout, err = run(capsys, "run", path, "--out", out)
    assert code == 0, err
    assert f"results in {out}/ (limits.csv, summary.json)" in stdout
    assert "s = 1: h/r = " in stdout and "s in [0, 1]: h/r = " in stdout
    summary = json.loads((out / "summary.json").read_text())
    ref = tracopt.tractive_limit(tracopt.Wheel(0.1, 0.1), tracopt.soils.get("dry-sand"), 1.0)
    first = summary["results"]["limits"][0]
    assert first["sinkage_ratio"] == ref.sinkage_ratio and first["status"] == "optimal"
    assert [r["definition"] for r in summary["results"]["limits"]] == ["at-slip",
                                                                       "over-interval"]
    rows = (out / "limits.csv").read_text().splitlines()
    assert len(rows) == 3 and rows[1].startswith("at-slip,1.0,1.0,0.1,0.1,")
    _no_partial_files(out)


def test_run_forces_and_sinkage(tmp_path):
    wheel, soil = tracopt.Wheel(0.1, 0.1), tracopt.soils.get("dry-sand")
    p = load_problem(write(tmp_path, 'kind = "forces"\n' + WHEEL + SOIL +
                           '[forces]\nsinkage_ratio = [0.1, 0.2]\nslip = [0.0, 0.5, 1.0]\n'))
    res = solve(p, tmp_path / "forces")
    h = np.array([[0.1], [0.2]]) * wheel.radius  # as the problem computes h from h/r
    ref = tracopt.wheel_forces(wheel, soil, h, np.array([0.0, 0.5, 1.0]))
    np.testing.assert_array_equal(res.data.drawbar_pull, ref.drawbar_pull)
    assert res.files == ("forces.csv", "forces.npz", "forces.png", "summary.json")
    assert np.load(tmp_path / "forces" / "forces.npz")["drawbar_pull"].shape == (2, 3)
    p = load_problem(write(tmp_path, 'kind = "sinkage"\n' + WHEEL + SOIL +
                           '[sinkage]\nload = 30\nslip = [0.2, 0.8]\n[output]\nformats = ["csv"]\n'))
    res = solve(p, tmp_path / "sinkage")
    assert res.files == ("sinkage.csv", "summary.json")
    h = res.summary["results"]["sinkage"][0]
    fz = tracopt.wheel_forces(wheel, soil, h, [0.2, 0.8]).vertical_force
    np.testing.assert_allclose(fz, 30.0, rtol=1e-10)  # load balance (solver: 1e-12 in h)


def test_report_kind_calls_write_report(tmp_path, monkeypatch):
    import tracopt.app.report

    calls = []

    def fake(out, progress=None):
        calls.append(out)
        return {"out": str(out), "files": ["index.html"], "text": "report written"}

    monkeypatch.setattr(tracopt.app.report, "write_report", fake)
    res = solve(load_problem(PROBLEMS / "paper.toml"), tmp_path / "rep")
    assert calls == [tmp_path / "rep"]
    assert res.files == ("index.html", "summary.json") and "report written" in res.text


def test_default_output_dir_is_results_stem(tmp_path):
    p = load_problem(write(tmp_path, LIMIT, name="my-limit.toml"))
    assert p.output.dir == Path("results/my-limit") and p.output.formats == ("csv",)


def test_failed_limit_writes_nothing_and_exits_2(tmp_path, capsys):
    # phi = 10 deg at s = 0: the wheel never pulls, TractiveLimitError("no-traction")
    path = write(tmp_path, LIMIT.replace('"dry-sand"', '"dry-sand"\nfriction_angle = 10')
                 .replace("slip = 1.0", "slip = 0.0"))
    out = tmp_path / "out"
    code, stdout, err = run(capsys, "run", path, "--out", out)
    assert code == 2 and stdout == ""
    assert err.startswith(f"tracopt: error: {path}: [limit] s = 0: no tractive limit")
    assert err.count("\n") == 1
    assert not out.exists()
    with pytest.raises(tracopt.TractiveLimitError) as info:
        solve(load_problem(path), out)
    assert info.value.status == "no-traction"


@pytest.mark.parametrize("text,words", [
    ('kind = "limit"\n[wheel]\nraduis = 0.1\nwidth = 0.1\n' + SOIL + '[limit]\nslip = 1\n',
     "unknown key 'raduis' in [wheel]; allowed: radius, width"),
    ("kind = 'limit\n", "invalid TOML"),
    ('kind = "sinkage"\n' + WHEEL + SOIL + '[sinkage]\nload = 1e6\nslip = 0.5\n',
     "cannot be carried"),
])
def test_cli_bad_file_one_line_exit_2(tmp_path, capsys, text, words):
    path = write(tmp_path, text)
    code, stdout, err = run(capsys, "run", path, "--out", tmp_path / "out")
    assert code == 2 and stdout == ""
    assert err.startswith(f"tracopt: error: {path}: ") and words in err
    assert err.count("\n") == 1 and "Traceback" not in err
    assert not (tmp_path / "out").exists()


def test_cli_missing_file_console_script(tmp_path):
    proc = subprocess.run([sys.executable, "-m", "tracopt", "run", str(tmp_path / "x.toml")],
                          capture_output=True, text=True, check=False)
    assert proc.returncode == 2
    assert proc.stderr == (f"tracopt: error: {tmp_path / 'x.toml'}: cannot read the problem "
                           "file: No such file or directory\n")


def test_report_kind_passes_progress_to_write_report(tmp_path, monkeypatch):
    # write_report is called with what it takes (no signature inspection in the runner)
    import tracopt.app.report

    seen = []

    def fake(out, progress=None):
        seen.append(progress)
        return {"out": str(out), "files": [], "text": "report written"}

    monkeypatch.setattr(tracopt.app.report, "write_report", fake)
    solve(load_problem(PROBLEMS / "paper.toml"), tmp_path / "rep", progress=False)
    assert seen == [False]


# --------------------------------------------------------------------------------------
# the shape of problems / runner / kinds (issue 10)
# --------------------------------------------------------------------------------------

def test_problems_does_not_import_the_runner():
    import tracopt.app.problems as problems

    assert not hasattr(problems, "solve")  # solve lives in tracopt.app.runner only
    tree = ast.parse(Path(problems.__file__).read_text(encoding="utf-8"))
    targets = [node.module or "" for node in ast.walk(tree) if isinstance(node, ast.ImportFrom)]
    targets += [a.name for node in ast.walk(tree) if isinstance(node, ast.Import)
                for a in node.names]
    assert not [t for t in targets if "runner" in t]
    proc = subprocess.run([sys.executable, "-c", "import sys, tracopt.app.problems; "
                           "print('tracopt.app.runner' in sys.modules)"],
                          capture_output=True, text=True, check=True)
    assert proc.stdout.strip() == "False"


def test_plugin_kind_contract(tmp_path, monkeypatch):
    """A kind registered in PLUGIN_KINDS: parse via the validator, solve -> Solved."""
    import tracopt.app.problems as problems
    from tracopt.app.checks import parse_wheel
    from tracopt.common.io import atomic_write_text

    written = []

    def parse(err, table, common):
        sec = err.section(table, "echo")
        err.keys(sec, "[echo]", ("x",), ("x",))
        wheel = parse_wheel(err, err.section(table, "wheel"))
        return EchoProblem(**common, x=err.number(sec["x"], "[echo] x"), wheel=wheel)

    def solve_echo(problem, progress):
        def write(path):
            written.append(path.name)
            atomic_write_text(path, str(problem.x))
        return Solved(data=problem.x, inputs={"x": problem.x}, results={"twice": 2 * problem.x},
                      lines=[f"  x = {problem.x:g}"], files=[("echo.txt", write)])

    from dataclasses import dataclass

    @dataclass(frozen=True)
    class EchoProblem(problems.Problem):
        x: float
        wheel: object

    kind = types.ModuleType("echo_kind")
    kind.SECTIONS, kind.FORMATS = ("echo", "wheel"), ("txt",)
    kind.parse, kind.solve = parse, solve_echo
    monkeypatch.setitem(sys.modules, "echo_kind", kind)
    monkeypatch.setitem(problems.PLUGIN_KINDS, "echo", "echo_kind")
    table = {"kind": "echo", "echo": {"x": 1.5}, "wheel": {"radius": 0.1, "width": 0.1}}
    with pytest.raises(ProblemError, match=r"^e.toml: unknown key 'y' in \[echo\]"):
        problems.parse_problem({**table, "echo": {"x": 1, "y": 2}}, "e.toml")
    with pytest.raises(ProblemError, match=r"^e.toml: \[wheel\] radius must be > 0 m"):
        problems.parse_problem({**table, "wheel": {"radius": -1, "width": 0.1}}, "e.toml")
    p = problems.parse_problem(table, "e.toml")
    res = solve(p, tmp_path / "echo")
    assert written == ["echo.txt"] and res.data == 1.5
    assert res.files == ("echo.txt", "summary.json") and res.text.endswith("  x = 1.5")
    summary = json.loads((tmp_path / "echo" / "summary.json").read_text())
    assert summary["results"] == {"twice": 3.0} and summary["twice"] == 3.0  # top level too
    assert summary["inputs"] == {"x": 1.5}


def test_validator_api_turns_only_input_errors_into_problem_errors():
    err = Validator("x.toml")
    with pytest.raises(ProblemError, match=r"^x.toml: \[wheel\] radius must be > 0 m, got -1"):
        err.api("[wheel]", tracopt.Wheel, -1.0, 0.1)

    def bug():
        raise ValueError("an internal ValueError")

    with pytest.raises(ValueError, match="internal") as info:
        err.api("[wheel]", bug)
    assert not isinstance(info.value, ProblemError)


def test_bug_in_a_solver_is_not_a_problem_error(tmp_path, monkeypatch):
    import tracopt.app.runner as runner

    def bug(*args, **kwargs):
        raise ValueError("operands could not be broadcast together")

    monkeypatch.setattr(runner, "wheel_forces", bug)
    path = write(tmp_path, 'kind = "forces"\n' + WHEEL + SOIL
                 + '[forces]\nsinkage = 0.01\nslip = 0.5\n')
    with pytest.raises(ValueError, match="broadcast") as info:  # not exit 2: a bug
        main(["run", str(path), "--out", str(tmp_path / "out")])
    assert not isinstance(info.value, ProblemError)
    assert not (tmp_path / "out").exists()
