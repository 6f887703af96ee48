"""Regression tests of issue 12: every failure of the hostile probes, one test (or more) each.

Items 1 (Ctrl-C) and 2's interrupted runs are in tests/test_interrupts.py; the random
probes in tests/test_properties.py. Tests of items whose code issue 11 rewrote
(tracopt/limits, tracopt/numeric/loadbalance.py) pass on the merged code.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import tracopt
from tracopt.app.cli import build_parser, join_negative_values, main
from tracopt.app.problems import ProblemError, load_problem, parse_problem
from tracopt.app.runner import solve
from tracopt.common.errors import InputError, OutputError, TracoptError, WorkLimitError
from tracopt.common.io import output_folder

ROOT = Path(__file__).resolve().parents[1]
PROBLEMS = ROOT / "problems"
RIG = PROBLEMS / "data" / "rig-synthetic.csv"
WHEEL, SAND = tracopt.Wheel(0.1, 0.1), tracopt.soils.get("dry-sand")
HEAD = 'kind = "forces"\n[wheel]\nradius = 0.1\nwidth = 0.1\n[soil]\nname = "dry-sand"\n'


def cli(capsys, *argv):
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


def one_error_line(code, err):
    """Exit status 2 and exactly one line ``tracopt: error: ...``, no traceback."""
    assert code == 2, err
    assert err.startswith("tracopt: error: ") and err.count("\n") == 1, err
    assert "Traceback" not in err
    return err


def strict_json(text):
    """Parse RFC 8259 JSON: NaN, Infinity and -Infinity are refused."""
    def refuse(name):
        raise AssertionError(f"non-standard JSON constant {name}")
    return json.loads(text, parse_constant=refuse)


def write(tmp_path, text, name="p.toml"):
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


# ---------------------------------------------------------------------------------------
# item 2: outputs whole (the folder mechanics; interrupted runs: tests/test_interrupts.py)
# ---------------------------------------------------------------------------------------

def _listing(folder: Path) -> dict:
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir())}


def test_output_folder_replaces_a_previous_tracopt_folder_whole(tmp_path):
    out = tmp_path / "rep"
    out.mkdir()
    (out / "results.json").write_text(json.dumps({"figures": ["old.png"]}))
    (out / "index.html").write_text("old")
    (out / "old.png").write_bytes(b"old")
    with output_folder(out) as folder:
        (folder / "new.png").write_bytes(b"new")
        (folder / "results.json").write_text(json.dumps({"figures": ["new.png"]}))
        assert _listing(out)["index.html"] == b"old"  # nothing of the new run in place yet
    assert sorted(_listing(out)) == ["new.png", "results.json"]  # old.png went with its run
    assert sorted(p.name for p in tmp_path.iterdir()) == ["rep"]  # no temporary sibling


def test_output_folder_keeps_files_it_did_not_write(tmp_path):
    out = tmp_path / "mine"
    out.mkdir()
    (out / "notes.txt").write_text("the user's")
    with output_folder(out) as folder:
        (folder / "summary.json").write_text(json.dumps({"files": ["summary.json"]}))
    assert _listing(out) == {"notes.txt": b"the user's",
                             "summary.json": b'{"files": ["summary.json"]}'}


def test_output_folder_failure_leaves_the_previous_folder(tmp_path):
    out = tmp_path / "rep"
    out.mkdir()
    (out / "summary.json").write_text(json.dumps({"files": ["a.csv", "summary.json"]}))
    (out / "a.csv").write_text("old")
    before = _listing(out)
    with pytest.raises(RuntimeError, match="boom"):
        with output_folder(out) as folder:
            (folder / "a.csv").write_text("new")
            raise RuntimeError("boom")
    assert _listing(out) == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["rep"]


def test_output_folder_removes_temporaries_of_killed_processes(tmp_path):
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"],
                          capture_output=True, text=True, check=True)
    pid = int(dead.stdout)
    stale = tmp_path / f".rep.tracopt-{pid}-abc123"  # a run killed with SIGKILL
    stale.mkdir()
    (stale / "fig.png").write_bytes(b"half")
    alive = tmp_path / f".rep.tracopt-{os.getpid()}-zzz"  # a live process's: kept
    alive.mkdir()
    with output_folder(tmp_path / "rep") as folder:
        (folder / "x").write_text("x")
    assert sorted(p.name for p in tmp_path.iterdir()) == [alive.name, "rep"]


def test_output_folder_restores_a_folder_a_killed_commit_moved_aside(tmp_path):
    dead = int(subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"],
                              capture_output=True, text=True, check=True).stdout)
    aside = tmp_path / f".rep.tracopt-{dead}-old1" / "rep"  # killed between two renames
    aside.mkdir(parents=True)
    (aside / "summary.json").write_text('{"files": ["summary.json"]}')
    with pytest.raises(RuntimeError):
        with output_folder(tmp_path / "rep"):
            raise RuntimeError("stop before the commit")
    assert (tmp_path / "rep" / "summary.json").read_text() == '{"files": ["summary.json"]}'


@pytest.mark.slow  # a whole report; tests/test_interrupts.py interrupts one by default
def test_report_writes_nothing_into_out_until_it_is_complete(tmp_path, monkeypatch):
    """Before: the PNGs were written one by one before results.json and index.html."""
    from tracopt.app.report import claims

    out = tmp_path / "rep"
    out.mkdir()
    (out / "results.json").write_text(json.dumps({"figures": ["fig03_entry_angle.png"]}))
    (out / "index.html").write_text("old page")
    (out / "fig03_entry_angle.png").write_bytes(b"old figure")
    before = _listing(out)

    def fail(D):
        assert not any(p.name.startswith(".") for p in out.iterdir())
        raise RuntimeError("the claims failed after every figure was drawn")

    monkeypatch.setattr(claims, "evaluate", fail)
    with pytest.raises(RuntimeError, match="claims failed"):
        tracopt.app.report.write_report(out, progress=False)
    assert _listing(out) == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["rep"]


def test_compile_cache_temporaries_removed_on_sigterm(tmp_path):
    """SIGTERM during a compilation (under the CLI's handler): no temporary file stays."""
    script = f"""
import os, signal, sys, threading, time
os.environ["TRACOPT_CACHE_DIR"] = {str(tmp_path / "cache")!r}
import casadi as ca
from tracopt.common import interrupts
from tracopt.numeric.compile import compiled
x = ca.SX.sym("x", 40)
e = x
for k in range(60):
    e = ca.sin(e * (1 + 0.01 * k)) + ca.cos(e) * x
f = ca.Function("tracopt_test_sigterm_{os.getpid()}", [x], [ca.sum1(e)])
def killer():
    folder = {str(tmp_path / "cache")!r}
    for _ in range(2000):
        if os.path.isdir(folder) and any(n.endswith(".so.tmp") for n in os.listdir(folder)):
            time.sleep(0.05)
            os.kill(os.getpid(), signal.SIGTERM)
            return
        time.sleep(0.005)
threading.Thread(target=killer, daemon=True).start()
try:
    with interrupts.handled():
        compiled(f)
    print("finished")
except KeyboardInterrupt as exc:
    print("stopped", interrupts.exit_status(exc))
"""
    proc = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                          timeout=600)
    assert proc.returncode == 0, proc.stderr
    files = sorted(p.name for p in (tmp_path / "cache").iterdir())
    if proc.stdout.strip() == "finished":  # the compiler was faster than the signal
        assert all(f.endswith(".so") for f in files)
    else:
        assert proc.stdout.strip() == "stopped 143"
        assert files == []  # before: a *.so.tmp and the .c source stayed


# ---------------------------------------------------------------------------------------
# item 3: one-line errors instead of tracebacks
# ---------------------------------------------------------------------------------------

def test_report_out_an_existing_file_or_below_one(tmp_path, capsys):
    file = tmp_path / "file"
    file.write_text("not a folder")
    err = one_error_line(*cli(capsys, "report", "--out", file)[::2])
    assert f"{file}: it exists and is not a folder" in err
    err = one_error_line(*cli(capsys, "report", "--out", file / "sub")[::2])
    assert f"cannot create the output folder {file / 'sub'}: {file} is not a folder" in err
    assert file.read_text() == "not a folder"


def test_report_out_unwritable_parent(capsys):
    # /proc takes no new folders, also for root (chmod would not stop root)
    err = one_error_line(*cli(capsys, "report", "--out", "/proc/tracopt-test/rep")[::2])
    assert "cannot create the output folder /proc/tracopt-test/rep" in err


def test_run_out_missing_parent_is_created(tmp_path, capsys):
    path = write(tmp_path, HEAD + "[forces]\nsinkage_ratio = 0.1\nslip = 0.5\n"
                 '[output]\nformats = ["csv"]\n')
    out = tmp_path / "a" / "b" / "c"
    code, stdout, err = cli(capsys, "run", path, "--out", out)
    assert code == 0, err
    assert sorted(p.name for p in out.iterdir()) == ["forces.csv", "summary.json"]


def test_fit_solver_failure_is_one_line(capsys, monkeypatch):
    """A FitError (a SolverError) is the user's: one line, exit 2, nothing written."""
    from tracopt.app.kinds import fit as kind
    from tracopt.estimation import FitError

    def fail(*args, **kwargs):
        raise FitError("no start of the fit converged (IPOPT: Infeasible_Problem_Detected)",
                       "Infeasible_Problem_Detected")

    monkeypatch.setattr(kind, "fit_soil", fail)
    err = one_error_line(*cli(capsys, "fit", RIG, "--radius", "0.1", "--width", "0.1", "--fit",
                              "friction_angle")[::2])
    assert err == ("tracopt: error: no start of the fit converged (IPOPT: "
                   "Infeasible_Problem_Detected)\n")


@pytest.mark.slow
def test_fit_solver_failure_of_the_probe_is_one_line(capsys):
    code, out, err = cli(capsys, "fit", RIG, "--radius", "0.1", "--width", "0.1", "--fit",
                         "friction_angle,shear_deformation_modulus", "--n", "5",
                         "--sinkage", "load", "--starts", "1")
    one_error_line(code, err)
    assert "the fit" in err or "no start of the fit converged" in err


@pytest.mark.slow
def test_fit_of_identical_rows_is_one_line(tmp_path, capsys):
    rows = [ln for ln in RIG.read_text().splitlines() if not ln.startswith("#")]
    path = tmp_path / "same.csv"
    path.write_text("\n".join([rows[0]] + [rows[1]] * 30) + "\n")
    code, out, err = cli(capsys, "fit", path, "--radius", "0.1", "--width", "0.1", "--fit",
                         "friction_angle,shear_deformation_modulus")
    if code != 0:  # a fit that cannot converge: one line; one that does: a valid result
        one_error_line(code, err)


def test_toml_nested_1000_deep_is_a_problem_error(tmp_path, capsys):
    path = write(tmp_path, 'kind = "limit"\nx = ' + "[" * 1000 + "]" * 1000 + "\n")
    err = one_error_line(*cli(capsys, "run", path)[::2])
    assert f"{path}: invalid TOML: arrays or tables nested too deeply" in err


def test_cache_dir_that_is_a_file(tmp_path):
    file = tmp_path / "cache"
    file.write_text("")
    env = {**os.environ, "TRACOPT_CACHE_DIR": str(file)}
    env.pop("TRACOPT_NO_COMPILE", None)
    proc = subprocess.run([sys.executable, "-m", "tracopt", "forces", "--sinkage", "0.01",
                           "--slip", "0.1"], capture_output=True, text=True, env=env,
                          timeout=600)
    one_error_line(proc.returncode, proc.stderr)
    assert f"the compile cache folder {file} cannot be used" in proc.stderr
    assert "TRACOPT_CACHE_DIR" in proc.stderr


# ---------------------------------------------------------------------------------------
# item 4: work limits
# ---------------------------------------------------------------------------------------

def test_surface_of_three_1000_point_axes_refused_at_once():
    with pytest.raises(WorkLimitError) as info:
        tracopt.limit_surface(SAND, radius=np.linspace(0.05, 1, 1000),
                              friction_angle=np.linspace(20, 40, 1000),
                              shear_deformation_modulus=np.linspace(0.005, 0.05, 1000))
    msg = str(info.value)
    assert "1000 x 1000 x 1000" in msg and "1,000,000,000 tractive limits" in msg
    assert "GB of memory" in msg and "max_points=" in msg


def test_surface_api_max_points_raises_the_limit():
    with pytest.raises(WorkLimitError, match="more than the work limit of 3"):
        tracopt.limit_surface(SAND, radius=[0.1, 0.2], friction_angle=[25, 30],
                              max_points=3)
    surf = tracopt.limit_surface(SAND, radius=[0.1, 0.2], friction_angle=[25, 30],
                                 max_points=4)
    assert surf.status.tolist() == [["optimal"] * 2] * 2


def test_a_surface_file_whose_limit_is_raised_runs_beyond_the_api_default(tmp_path, capsys):
    # the file's [limits] max_points (checked by the runner) reaches limit_surface:
    # before, a surface over the API's default of 100,000 points was refused there
    # with a hint at the Python keyword, after the file's own check had passed
    path = write(tmp_path, 'kind = "limit-surface"\n[soil]\nname = "dry-sand"\n[surface]\n'
                 'radius = {start = 0.05, stop = 1.0, num = 101}\n'
                 'friction_angle = {start = 20.0, stop = 45.0, num = 1000}\n'
                 '[output]\nformats = ["npz"]\n[limits]\nmax_points = 101000\n')
    code, out, err = cli(capsys, "run", path, "--out", tmp_path / "out", "--json")
    assert code == 0, err
    res = json.loads(out)["results"]
    assert res["points"] == 101000 and res["shape"] == [101, 1000]
    with np.load(tmp_path / "out" / "surface.npz") as d:
        assert d["sinkage_ratio"].shape == (101, 1000)


def test_wheel_forces_api_work_limit():
    with pytest.raises(WorkLimitError, match=r"grid of shape \(100000, 1000\)"):
        tracopt.wheel_forces(WHEEL, SAND, np.full((100000, 1), 0.01), np.zeros((1, 1000)))
    res = tracopt.wheel_forces(WHEEL, SAND, [0.01, 0.02], 0.3, max_points=2)
    assert res.drawbar_pull.shape == (2,)


@pytest.mark.parametrize("section,words", [
    ("[forces]\nsinkage_ratio = {start = 0.01, stop = 0.5, num = 1000000000}\nslip = 0.5\n",
     "[forces] sinkage_ratio.num = 1,000,000,000 is more than the work limit"),
    ("[forces]\nsinkage_ratio = {start = 0.01, stop = 0.5, num = 5000}\n"
     "slip = {start = 0, stop = 1, num = 5000}\n",
     "[forces] sinkage x slip (5000 x 5000) is 25,000,000 states"),
])
def test_forces_grid_refused_before_allocating(tmp_path, capsys, section, words):
    path = write(tmp_path, HEAD + section)
    err = one_error_line(*cli(capsys, "run", path, "--out", tmp_path / "out")[::2])
    assert words in err and "[limits]" in err and "--max-points" in err
    assert not (tmp_path / "out").exists()


def test_surface_axes_of_1e7_refused(tmp_path):
    path = write(tmp_path, 'kind = "limit-surface"\n[soil]\nname = "dry-sand"\n[surface]\n'
                 'radius = {start = 0.05, stop = 1.0, num = 10000000}\n')
    with pytest.raises(WorkLimitError, match=r"\[surface\] radius.num = 10,000,000 is more "
                                             r"than the work limit of 1,000,000 points"):
        load_problem(path)  # before any grid is made
    path = write(tmp_path, 'kind = "limit-surface"\n[soil]\nname = "dry-sand"\n[surface]\n'
                 'radius = {start = 0.05, stop = 1.0, num = 1000}\n'
                 'friction_angle = {start = 20, stop = 40, num = 1000}\n')
    with pytest.raises(WorkLimitError, match=r"\(1000 x 1000\) is 1,000,000 tractive limits"):
        solve(load_problem(path), tmp_path / "out")
    assert not (tmp_path / "out").exists()


def test_limits_table_and_max_points_option(tmp_path, capsys):
    grid = "[forces]\nsinkage_ratio = [0.1, 0.2, 0.3]\nslip = [0.0, 0.5]\n"
    path = write(tmp_path, HEAD + grid + "[limits]\nmax_points = 5\n")
    err = one_error_line(*cli(capsys, "run", path, "--out", tmp_path / "o1")[::2])
    assert "(3 x 2) is 6 states" in err and "work limit of 5" in err
    code, out, err = cli(capsys, "run", path, "--out", tmp_path / "o2", "--max-points", "6")
    assert code == 0, err  # the option overrides the file
    err = one_error_line(*cli(capsys, "forces", "--sinkage", "0.01,0.02", "--slip", "0,1",
                              "--max-points", "3")[::2])
    assert "--sinkage x --slip (2 x 2) is 4 states" in err and "--max-points N" in err
    with pytest.raises(ProblemError, match=r"\[limits\] max_points must be an integer >= 1"):
        parse_problem({"kind": "report", "limits": {"max_points": 0}}, "x.toml")
    with pytest.raises(ProblemError, match=r"unknown key 'points' in \[limits\]"):
        parse_problem({"kind": "report", "limits": {"points": 3}}, "x.toml")


def _mpc(tmp_path, **changes):
    text = (PROBLEMS / "mpc-stuck-risk.toml").read_text()
    for old, new in changes.items():
        text = text.replace(old, new)
    return write(tmp_path, text, "mpc.toml")


@pytest.mark.parametrize("old,new,words", [
    ("duration = 8.0", "duration = 1e9", "10,000,000,000 control steps"),
    ("horizon = 20", "horizon = 1000000", "horizon 1,000,000"),
    ("dt = 0.1", "dt = 1e-9", "8,000,000,000 control steps"),
])
def test_mpc_work_limit(tmp_path, old, new, words):
    with pytest.raises(WorkLimitError) as info:
        solve(load_problem(_mpc(tmp_path, **{old: new})), tmp_path / "out")
    assert words in str(info.value) and str(info.value).startswith(str(tmp_path / "mpc.toml"))
    assert not (tmp_path / "out").exists()


def test_mpc_duration_shorter_than_a_control_period(tmp_path):
    with pytest.raises(ProblemError, match=r"\[scenario\] duration must be at least one "
                                           r"control period \(\[controller\] dt = 0.1 s\), "
                                           r"got 1e-09 s"):
        load_problem(_mpc(tmp_path, **{"duration = 8.0": "duration = 1e-9"}))


def test_pareto_points_1e6_refused(tmp_path):
    text = (PROBLEMS / "design-robust-wheel.toml").read_text().replace("points = 7",
                                                                      "points = 1000000")
    with pytest.raises(WorkLimitError, match="NLP solves, more than the work limit"):
        solve(load_problem(write(tmp_path, text)), tmp_path / "out")


def test_fit_starts_1e6_refused(capsys):
    err = one_error_line(*cli(capsys, "fit", RIG, "--radius", "0.1", "--width", "0.1",
                              "--fit", "friction_angle", "--starts", "1000000")[::2])
    assert "[fit] starts x data rows (1,000,000 x" in err and "--max-points" in err


# ---------------------------------------------------------------------------------------
# item 5: strict JSON
# ---------------------------------------------------------------------------------------

def test_forces_json_null_for_nan(capsys):
    code, out, err = cli(capsys, "forces", "--sinkage", "0.01", "--slip", "0.1,nan", "--json")
    assert code == 0, err
    data = strict_json(out)  # before: NaN
    assert data["states"][1]["slip"] is None and data["states"][1]["drawbar_pull"] is None
    assert isinstance(data["states"][0]["drawbar_pull"], float)


def test_every_json_option_prints_strict_json(tmp_path, capsys):
    code, out, _ = cli(capsys, "soils", "--json")
    assert code == 0 and strict_json(out)
    code, out, _ = cli(capsys, "sinkage", "--load", "30", "--slip", "nan,0.2", "--json")
    assert code == 0 and strict_json(out)["states"][0]["sinkage"] is None
    path = write(tmp_path, HEAD + "[forces]\nsinkage_ratio = 0.1\nslip = 0.5\n")
    code, out, _ = cli(capsys, "run", path, "--out", tmp_path / "o", "--json")
    assert code == 0 and strict_json(out) == strict_json((tmp_path / "o" / "summary.json")
                                                         .read_text())


# ---------------------------------------------------------------------------------------
# item 6: no wrong or NaN numbers for legal inputs
# ---------------------------------------------------------------------------------------

@pytest.mark.parametrize("ratio", [3e-17, 1e-16, 1e-9, 9.99e-7])
def test_sinkage_below_the_resolved_ratio_is_refused(ratio):
    # before: NaN at h/r <= 3e-17 (at s = 0 only for 1e-16), errors of 1e-5 at 1e-9
    with pytest.raises(InputError, match=r"sinkage must be at least 1e-06 r = 1e-07 m"):
        tracopt.wheel_forces(WHEEL, SAND, ratio * WHEEL.radius, [0.0, 0.5])


def test_sinkage_at_the_resolved_ratio_is_accurate():
    """At h/r = 1e-6 (the smallest allowed) against the independent quad reference."""
    from reference import reference_forces

    s = SAND
    for slip in (-0.5, 0.0, 0.5):
        h = 1e-6 * WHEEL.radius
        ref = reference_forces(0.1, 0.1, s.n, s.k_c, s.k_phi, s.cohesion, s.friction_angle,
                               s.shear_deformation_modulus, s.c1, s.c2, h, slip)
        got = tracopt.wheel_forces(WHEEL, s, h, slip)
        scale = max(abs(ref.vertical_force), abs(ref.drawbar_pull))
        # measured 1.6e-9 at s = 0 (3e-8 at r = 0.01 m): the quadrature near the surface
        assert abs(float(got.vertical_force) - ref.vertical_force) <= 1e-8 * scale
        assert abs(float(got.drawbar_pull) - ref.drawbar_pull) <= 1e-8 * scale


@pytest.mark.parametrize("radius,width,name", [(1e308, 0.1, "radius"), (0.1, 1e308, "width"),
                                               (0.1, 5e-324, "width"), (2e3, 0.1, "radius")])
def test_wheel_dimensions_outside_the_model(radius, width, name):
    # before: radius 1e308 gave NaN, width 1e308 Fz = inf, width 5e-324 NaN
    with pytest.raises(InputError, match=rf"{name} must be in \[1e-06, 1000\] m"):
        tracopt.Wheel(radius, width)


@pytest.mark.parametrize("load", [1e-300, 1e-20])
def test_sinkage_for_load_of_a_negligible_load(load):
    # before: h ~ 5.6e-18 m, where Fz is 6e-22 N or NaN
    with pytest.raises(InputError, match="too small at slip 0.3"):
        tracopt.sinkage_for_load(WHEEL, SAND, load, 0.3)


def test_sinkage_problem_of_a_negligible_load_exits_2(tmp_path, capsys):
    path = write(tmp_path, HEAD.replace('"forces"', '"sinkage"')
                 + "[sinkage]\nload = [1e-300]\nslip = 0.5\n")
    err = one_error_line(*cli(capsys, "run", path, "--out", tmp_path / "o")[::2])
    assert "too small" in err and not (tmp_path / "o").exists()  # before: null DP, exit 0


# ---------------------------------------------------------------------------------------
# item 7: CLI lists
# ---------------------------------------------------------------------------------------

@pytest.mark.parametrize("slip", ["-0.5,0.5", "-1e-3", "-.5", "-1"])
def test_negative_values_of_options(capsys, slip):
    code, out, err = cli(capsys, "forces", "--sinkage", "0.01", "--slip", slip, "--json")
    assert code == 0, err
    got = [r["slip"] for r in strict_json(out)["states"]]
    assert got == [float(x) for x in slip.split(",")]


def test_negative_resistance_of_fit_parses():
    args = build_parser().parse_args(join_negative_values(
        ["fit", "d.csv", "--radius", "0.1", "--width", "0.1", "--fit", "friction_angle",
         "--resistance", "-1e9", "--vehicle-loads", "40,40"]))
    assert args.resistance == -1e9 and args.vehicle_loads == [40.0, 40.0]


@pytest.mark.parametrize("value", ["", ",", "0.1,,0.2", " "])
def test_empty_lists_are_refused(capsys, value):
    err = one_error_line(*cli(capsys, "forces", "--sinkage", "0.01", "--slip", value)[::2])
    assert "expected a number or comma-separated numbers" in err  # before: an empty table


# ---------------------------------------------------------------------------------------
# item 8: rig CSV and TOML text
# ---------------------------------------------------------------------------------------

def test_rig_csv_with_a_byte_order_mark(tmp_path):
    path = tmp_path / "rig.csv"
    path.write_bytes(b"\xef\xbb\xbf" + b"slip [-],drawbar_pull [N]\n0.1,1.5\n0.2,2.5\n")
    from tracopt.estimation import read_rig_data

    d = read_rig_data(path)
    assert d.slip.tolist() == [0.1, 0.2] and d.lines == (2, 3)


def test_rig_csv_line_numbers_after_form_feed_and_line_separator():
    from tracopt.estimation.rigdata import parse_rig_csv

    text = "slip [-],drawbar_pull [N]\n0.1,1\n\x0c\n0.2,2\u2028\n0.3,x\n"
    with pytest.raises(InputError) as info:
        parse_rig_csv(text, origin="r.csv")
    # the bad cell is on line 5 as an editor counts (the form feed and U+2028 end no
    # line); before: splitlines() put it on line 7
    assert str(info.value).startswith("r.csv:5: bad row: drawbar_pull is not a number: 'x'")
    d = parse_rig_csv("slip [-],drawbar_pull [N]\r\n0.1,1\r\n\x0c\r\n0.2,2\r0.3,3\n")
    assert d.lines == (2, 4, 5)


@pytest.mark.parametrize("cell", ["1e308", "-2e9"])
def test_rig_csv_absurd_rail_force_is_a_bad_row(cell):
    from tracopt.estimation.rigdata import parse_rig_csv

    with pytest.raises(InputError, match=r"<string>:3: bad row: rail_force must be at most "
                                         r"1e\+09 N in size"):
        parse_rig_csv(f"slip [-],rail_force [N]\n0.1,1\n0.2,{cell}\n")


def test_toml_with_a_byte_order_mark(tmp_path):
    path = tmp_path / "bom.toml"
    path.write_bytes(b"\xef\xbb\xbf" + (HEAD + "[forces]\nsinkage = 0.01\nslip = 0.5\n").encode())
    assert load_problem(path).sinkage == (0.01,)  # before: invalid TOML at line 1, column 1


# ---------------------------------------------------------------------------------------
# item 9: design requirements
# ---------------------------------------------------------------------------------------

def test_negative_drawbar_pull_requirement_refused(tmp_path, capsys):
    from tracopt.design import DesignSpec

    with pytest.raises(InputError, match=r"required drawbar pull .* must be >= 0 N .* "
                                         r"got 0 \+ -1.5 \* 50 = -75 N"):
        DesignSpec(load=50.0, drawbar_pull_fraction=-1.5)
    text = (PROBLEMS / "design-lunar-wheel.toml").read_text().replace(
        "drawbar_pull_fraction = 0.15", "drawbar_pull_fraction = -1.5")
    err = one_error_line(*cli(capsys, "run", write(tmp_path, text), "--out", tmp_path / "o")[::2])
    assert "[design] the required drawbar pull" in err  # before: an "optimal" wheel, exit 0
    assert DesignSpec(load=50.0, drawbar_pull=-0.01, drawbar_pull_fraction=0.15)  # total >= 0


# ---------------------------------------------------------------------------------------
# item 10: API gaps
# ---------------------------------------------------------------------------------------

def test_tractive_limit_of_a_0d_array_slip():
    a = tracopt.tractive_limit(WHEEL, SAND, slip=np.array(1.0))
    b = tracopt.tractive_limit(WHEEL, SAND, slip=1.0)
    assert a.sinkage_ratio == b.sinkage_ratio


def test_limit_surface_radius_given_as_text():
    a = tracopt.limit_surface(SAND, radius=["0.1"])
    b = tracopt.limit_surface(SAND, radius=[0.1])
    np.testing.assert_array_equal(a.sinkage_ratio, b.sinkage_ratio)


@pytest.mark.parametrize("kwargs,words", [
    ({"radius": []}, "radius must be a number or a non-empty 1-d array"),
    ({"radius": [0.1], "chunk": 0}, "chunk must be an integer >= 1, got 0"),
    ({"radius": [0.1], "chunk": -1}, "chunk must be an integer >= 1, got -1"),
    ({"radius": [0.1], "scan_slips": 0}, "scan_slips must be an integer >= 2, got 0"),
    ({"radius": [0.1], "scan_slips": 1}, "scan_slips must be an integer >= 2, got 1"),
    ({"radius": [0.1, float("nan")]}, "radius must be a number or a non-empty 1-d array"),
])
def test_limit_surface_arguments_named(kwargs, words):
    with pytest.raises(InputError, match=words.replace("(", r"\(").replace("[", r"\[")):
        tracopt.limit_surface(SAND, **kwargs)


@pytest.mark.parametrize("scan_slips", [0, 1, 2.5, True])
def test_tractive_limit_scan_slips_named(scan_slips):
    # before: scan_slips=1 reported "no-traction" for a wheel whose limit is 0.337
    with pytest.raises(InputError, match="scan_slips must be an integer >= 2"):
        tracopt.tractive_limit(WHEEL, SAND, slip=(0.0, 1.0), scan_slips=scan_slips)


@pytest.mark.parametrize("value", [None, [0.01, None], True, np.array([True]), 1j,
                                   "abc", {"h": 1}])
def test_wheel_forces_refuses_what_is_not_a_number(value):
    # before: None became NaN silently, True became 1
    with pytest.raises(InputError, match="sinkage must be a real number or an array of them"):
        tracopt.wheel_forces(WHEEL, SAND, value, 0.3)


def test_masked_elements_are_nan():
    h = np.ma.masked_array([0.01, 0.02, 0.03], mask=[False, True, False])
    res = tracopt.wheel_forces(WHEEL, SAND, h, 0.3)
    ref = tracopt.wheel_forces(WHEEL, SAND, [0.01, 0.03], 0.3)
    assert np.isnan(res.drawbar_pull[1])  # before: the mask was ignored
    assert res.drawbar_pull[[0, 2]].tolist() == ref.drawbar_pull.tolist()


# ---------------------------------------------------------------------------------------
# item 11: messages
# ---------------------------------------------------------------------------------------

def test_slip_just_below_minus_one_is_quoted_in_full(capsys):
    err = one_error_line(*cli(capsys, "forces", "--sinkage", "0.01", "--slip",
                              "-1.0000001")[::2])
    assert err.endswith("slip must be in [-1, 1], got -1.0000001\n")  # before: "got -1"


def test_tiny_width_is_quoted_as_given(capsys):
    err = one_error_line(*cli(capsys, "forces", "--sinkage", "0.01", "--slip", "0.1",
                              "--width", "5e-324")[::2])
    assert err.endswith("width must be in [1e-06, 1000] m, got 5e-324\n")


def test_missing_kind_lists_every_kind():
    with pytest.raises(ProblemError) as info:
        parse_problem({"wheel": {}}, "x.toml")
    for kind in ("limit", "limit-surface", "forces", "sinkage", "report", "mpc", "design",
                 "fit"):
        assert f"'{kind}'" in str(info.value)


def test_mpc_without_a_tractive_limit_names_the_file(tmp_path, capsys):
    text = ((PROBLEMS / "mpc-stuck-risk.toml").read_text()
            .replace('name = "lunar"', 'name = "lunar"\nfriction_angle = 3.0\ncohesion = 0.0')
            .replace('controllers = ["baseline", "pi", "nmpc", "rti"]',
                     'controllers = ["baseline"]'))
    path = write(tmp_path, text, "mpc.toml")
    err = one_error_line(*cli(capsys, "run", path, "--out", tmp_path / "o")[::2])
    assert err.startswith(f"tracopt: error: {path}: no tractive limit")


def test_sinkage_of_a_huge_wheel_names_the_radius(capsys):
    err = one_error_line(*cli(capsys, "sinkage", "--load", "10", "--slip", "0.1", "--radius",
                              "1e308")[::2])
    assert err.endswith("radius must be in [1e-06, 1000] m, got 1e+308\n")  # before: "at most nan N"


def test_every_tracopt_error_has_a_class_in_docs_errors():
    text = (ROOT / "docs" / "errors.md").read_text()
    for cls in (TracoptError, InputError, OutputError, WorkLimitError,
                tracopt.TractiveLimitError, ProblemError):
        assert f"`{cls.__name__}`" in text
    for status in ("130", "143", "129", "`2`", "`0`"):
        assert status in text


def test_output_folder_through_a_symbolic_link_keeps_the_link(tmp_path):
    real = tmp_path / "real"
    real.mkdir()
    link = tmp_path / "link"
    link.symlink_to(real)
    with output_folder(link) as folder:
        (folder / "summary.json").write_text('{"files": ["summary.json"]}')
    assert link.is_symlink() and (real / "summary.json").exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["link", "real"]


@pytest.mark.parametrize("kwargs,match", [
    ({"radius": ["abc"], "width": 0.1}, "radius"),
    ({"radius": [], "width": 0.1}, "empty"),
    ({"radius": [0.1, 0.2], "width": [0.1, 0.2, 0.3]}, "broadcast"),
    ({"radius": [0.1, -0.2], "width": 0.1}, "radius"),
    ({"radius": [0.1], "width": float("nan")}, "width"),
    ({"radius": [0.1], "width": 0.1, "chunk": 0}, "chunk"),
    ({"radius": np.full((400, 400), 0.1), "width": 0.1}, "160,000"),
])
def test_critical_load_grid_refuses_bad_arrays_by_name(kwargs, match):
    with pytest.raises(InputError, match=match):
        tracopt.critical_load(soil=tracopt.soils.get("lunar"), slip=1.0, **kwargs)


def test_critical_load_kind_has_a_work_limit(tmp_path):
    f = tmp_path / "cl.toml"
    f.write_text('kind = "critical-load"\n[limits]\nmax_points = 3\n[soil]\nname = "lunar"\n'
                 '[critical_load]\nradius = [0.1, 0.2]\nwidth = [0.1, 0.2]\nslip = 1.0\n')
    with pytest.raises(InputError, match=r"2 x 2.*max_points = N"):
        solve(load_problem(f), out=tmp_path / "out")
    assert not (tmp_path / "out").exists()


def test_limit_surface_without_a_radius_names_it():
    # found by the slow property run: radius=None raised KeyError('radius')
    with pytest.raises(InputError, match="radius must be"):
        tracopt.limit_surface(SAND, radius=None, friction_angle=[30.0])


def test_huge_shear_deformation_modulus_is_refused(capsys):
    # found by the slow property run: K = 1e308 gave DP = null in `tracopt forces --json`
    with pytest.raises(InputError, match="shear_deformation_modulus must be <= 1000 m"):
        tracopt.soils.get("dry-sand").replace(shear_deformation_modulus=1e308)
    err = one_error_line(*cli(capsys, "forces", "--sinkage", "0.0625", "--slip", "0",
                              "--shear-deformation-modulus", "1e308", "--json")[::2])
    assert "shear_deformation_modulus must be <= 1000 m" in err
    assert tracopt.soils.get("dry-sand").replace(shear_deformation_modulus=1e3)  # allowed
