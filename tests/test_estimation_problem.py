"""The "fit" problem kind, the `tracopt fit` command and the fit example."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from tracopt.app.cli import main
from tracopt.app.kinds.fit import FitProblem
from tracopt.app.problems import ProblemError, load_problem, parse_problem
from tracopt.app.runner import solve

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT / "problems" / "data" / "rig-synthetic.csv"
# the bundled data come from dry sand (Table 1): phi = 28 deg, K = 0.025 m
BASE = {"kind": "fit", "data": {"file": str(DATA)}, "wheel": {"radius": 0.1, "width": 0.1},
        "soil": {"name": "dry-sand", "friction_angle": 31.0},
        "fit": {"parameters": ["friction_angle"], "starts": 1}}


def test_bundled_problem_parses():
    p = load_problem(ROOT / "problems" / "fit-synthetic.toml")
    assert isinstance(p, FitProblem)
    assert p.data_file == ROOT / "problems" / "data" / "rig-synthetic.csv"
    assert p.parameters == ("friction_angle", "shear_deformation_modulus", "k_phi")
    assert p.sinkage == "load" and p.vehicle_loads == (40.0,) * 4 and p.resistance == 10.0


@pytest.mark.parametrize("change, message", [
    ({"fit": {"parameters": ["phi"]}}, r"\[fit\] parameters: cannot fit 'phi'"),
    ({"fit": {"parameters": ["n"], "sinkage": "guess"}}, r"\[fit\] sinkage must be one of"),
    ({"fit": {"parameters": ["n"], "bounds": {"k_c": [1, 2]}}}, "'k_c' is not fitted"),
    ({"fit": {"parameters": ["n"], "noise": {"speed": 1.0}}}, "unknown quantity 'speed'"),
    ({"fit": {"parameters": ["n"], "stars": 3}}, "unknown key 'stars' in \\[fit\\].*starts"),
    ({"fit": {"parameters": ["n"], "residuals": ["slip"]}}, "residuals"),
    ({"data": {"file": "x.csv", "on_bad_row": "drop"}}, "on_bad_row must be one of"),
    ({"fit": {"parameters": ["base_sinkage"]}}, "belongs to sinkage = 'slip-sinkage'"),
])
def test_bad_values_name_section_and_key(change, message):
    with pytest.raises(ProblemError, match=message):
        parse_problem({**BASE, **change}, "f.toml")


def test_solve_writes_files_and_summary(tmp_path):
    res = solve(parse_problem(BASE, "f.toml"), out=tmp_path)
    assert set(res.files) == {"predicted.csv", "parameters.csv", "data.png", "residuals.png",
                              "summary.json"}
    summary = json.loads((tmp_path / "summary.json").read_text())
    fit = summary["fit"]  # the plugin's results are at the top level too
    est, se = fit["estimate"]["friction_angle"], fit["standard_error"]["friction_angle"]
    assert abs(est - 28.0) < 4 * se  # a false alarm has probability ~6e-5
    assert summary["analysis"]["rows"] == 48 and summary["analysis"]["groups"] == 16
    assert (tmp_path / "data.png").read_bytes()[:4] == b"\x89PNG"
    assert "friction_angle" in res.text


def test_cli_fit_json_and_errors(tmp_path, capsys):
    args = ["fit", str(DATA), "--radius", "0.1", "--width", "0.1", "--fit", "friction_angle",
            "--friction-angle", "31", "--starts", "1"]
    assert main(args + ["--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["fit"]["parameters"] == ["friction_angle"]
    lo, hi = out["fit"]["interval"]["friction_angle"]
    assert lo < out["fit"]["estimate"]["friction_angle"] < hi
    assert main(args + ["--out", str(tmp_path / "o")]) == 0
    assert (tmp_path / "o" / "summary.json").exists()
    capsys.readouterr()
    assert main(["fit", str(DATA), "--radius", "0.1", "--width", "0.1", "--fit", "phi"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "cannot fit 'phi'" in err
    bad = tmp_path / "bad.csv"
    bad.write_text("slip [-],drawbar_pull [N]\n0.1,1\n0.2,x\n")
    assert main(["fit", str(bad), "--radius", "0.1", "--width", "0.1", "--fit", "n"]) == 2
    assert "bad.csv:3: bad row" in capsys.readouterr().err


def test_fit_example_runs(tmp_path):
    proc = subprocess.run([sys.executable, str(ROOT / "examples" / "fit_rig_data.py"),
                           str(tmp_path)], capture_output=True, text=True, cwd=tmp_path,
                          timeout=300, check=False)
    assert proc.returncode == 0, proc.stderr
    assert "self-propelled point" in proc.stdout and "95 % CI" in proc.stdout
    assert (tmp_path / "rig_residuals.png").stat().st_size > 0


def test_skipped_rows_are_counted_in_the_summary(tmp_path):
    lines = DATA.read_text().splitlines()
    header = next(i for i, ln in enumerate(lines) if ln.startswith("velocity"))
    lines.insert(header + 3, "0.02,0.1,oops,40,16,0.1")  # a sensor dropout
    bad = tmp_path / "rig.csv"
    bad.write_text("\n".join(lines) + "\n")
    with pytest.raises(ProblemError, match=f"rig.csv:{header + 4}: bad row"):
        solve(parse_problem({**BASE, "data": {"file": str(bad)}}, "f.toml"), out=tmp_path / "a")
    res = solve(parse_problem({**BASE, "data": {"file": str(bad), "on_bad_row": "skip"}},
                              "f.toml"), out=tmp_path / "b")
    skipped = res.summary["analysis"]["skipped_rows"]
    assert skipped == [[header + 4, "rail_force is not a number: 'oops'"]]
    assert res.summary["analysis"]["rows"] == 48  # nothing else lost
    assert "1 bad rows skipped" in res.text


def _small_full_range_csv(tmp_path):
    """Two repeats at six slips over [-0.6, 0.8], DP, load and sinkage, from dry sand."""
    import numpy as np

    import tracopt

    wheel, soil = tracopt.Wheel(0.1, 0.1), tracopt.soils.get("dry-sand")
    rng = np.random.default_rng(0)
    s = np.repeat([-0.6, -0.2, 0.1, 0.3, 0.5, 0.8], 2)
    h = tracopt.sinkage_for_load(wheel, soil, 40.0, s)
    dp = tracopt.wheel_forces(wheel, soil, h, s).drawbar_pull + rng.normal(0, 0.3, s.size)
    hmm = 1e3 * h + rng.normal(0, 0.2, s.size)
    path = tmp_path / "rig.csv"
    path.write_text("slip [-],drawbar_pull [N],load [N],sinkage [mm]\n" + "".join(
        f"{float(a)!r},{float(b)!r},40,{float(c)!r}\n" for a, b, c in zip(s, dp, hmm)))
    return path


def test_cli_fit_compare_prints_one_table(tmp_path, capsys):
    path = _small_full_range_csv(tmp_path)
    args = ["fit", str(path), "--radius", "0.1", "--width", "0.1", "--fit", "friction_angle",
            "--friction-angle", "31", "--starts", "1", "--compare"]
    assert main(args + ["--out", str(tmp_path / "o")]) == 0
    out = capsys.readouterr().out
    head = next(ln for ln in out.splitlines() if "LOF p" in ln)
    for col in ("phi [deg]", "rms DP [N]", "rms h [mm]", "LOF p", "AIC", "BIC"):
        assert col in head
    labels = ["measured", "measured + n(s)", "measured + c", "measured + n(s) + c", "load",
              "load + n(s)", "slip-sinkage", "slip-sinkage + n(s) + c"]
    rows = [ln.strip().split("  ")[0] for ln in out.splitlines()]
    for label in labels:
        assert label in rows
    assert "least BIC:" in out
    for name in ("comparison.csv", "comparison_residuals.png", "summary.json"):
        assert (tmp_path / "o" / name).stat().st_size > 0
    summary = json.loads((tmp_path / "o" / "summary.json").read_text())
    assert len(summary["comparison"]["rows"]) == 12
