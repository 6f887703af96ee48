"""The atlas problem kind and the ``[run]`` options of problem files (issue 16, item 4).

The atlas's numbers are checked against tractive_limit and critical_load of single
wheels (independent methods: IPOPT from its own scan; the critical load's own search);
the file's errors each as one ProblemError naming the key.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

import tracopt
from tracopt.app.cli import main
from tracopt.app.problems import ProblemError, RunOptions, load_problem, parse_problem
from tracopt.app.runner import solve
from tracopt.limits.load_limit import critical_load

ATLAS = '''kind = "atlas"
title = "tiny atlas"
[soil]
name = "lunar"
[atlas]
radius = [0.1, 0.2]
k_phi = [4e5, 8e5]
friction_angle = { start = 30.0, stop = 40.0, num = 3 }
limits = [[0.0, 1.0], 1.0]
critical_load = true
[run]
workers = 1
'''


def write(tmp_path, text, name="atlas.toml"):
    path = tmp_path / name
    path.write_text(text)
    return path


def test_atlas_problem_writes_limits_and_critical_loads(tmp_path):
    problem = load_problem(write(tmp_path, ATLAS))
    assert problem.run == RunOptions(workers=1)
    # single values first, then the file's order: the last axis is solved as lines
    assert [k for k, _ in problem.axes] == ["width", "radius", "k_phi", "friction_angle"]
    res = solve(problem, out=tmp_path / "out", progress=False)
    assert res.files == ("atlas.npz", "atlas.csv", "atlas.png", "summary.json")
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert summary["results"]["shape"] == [1, 2, 2, 3]
    assert set(summary["results"]["limits"]) == {"over_0_1", "at_1"}
    data = np.load(tmp_path / "out" / "atlas.npz")
    assert data["axis_names"].tolist() == ["width", "radius", "k_phi", "friction_angle"]
    soil = tracopt.soils.get("lunar")
    for i, r in enumerate([0.1, 0.2]):
        for j, kp in enumerate([4e5, 8e5]):
            for k, phi in enumerate([30.0, 35.0, 40.0]):
                s = soil.replace(k_phi=kp, friction_angle=phi)
                wheel = tracopt.Wheel(r, 0.1)
                for slip, name in (((0.0, 1.0), "over_0_1"), (1.0, "at_1")):
                    lim = tracopt.tractive_limit(wheel, s, slip)
                    assert data[f"status_{name}"][0, i, j, k] == "optimal"
                    assert abs(data[f"sinkage_ratio_{name}"][0, i, j, k]
                               - lim.sinkage_ratio) < 1e-9
                if (i, j, k) in ((0, 0, 0), (1, 1, 2)):  # the critical load at two corners
                    cl = critical_load(wheel, s, slip=1.0)
                    assert data["critical_load_at_1"][0, i, j, k] == pytest.approx(
                        cl.load, rel=1e-9)
    rows = (tmp_path / "out" / "atlas.csv").read_text().splitlines()
    assert len(rows) == 1 + 12 and rows[0].startswith("width [m],radius [m],k_phi,")


@pytest.mark.parametrize("key,value,message", [
    ("radius", [0.1, 0.2], None),
    ("radios", [0.1], "unknown key 'radios' in [atlas]"),
    ("limits", [], "limits must be a non-empty list"),
    ("limits", [2.0], "must be in [-1, 1]"),
    ("critical_load", 1, "critical_load must be true or false"),
    ("start", "guess", "start must be one of"),
    ("friction_angle", [95.0], "[atlas]"),
    ("width", [-0.1], "width must be > 0 m"),
])
def test_atlas_errors_name_the_key(key, value, message):
    table = {"kind": "atlas", "soil": {"name": "dry-sand"},
             "atlas": {"radius": [0.1], key: value}}
    if message is None:
        assert parse_problem(table).kind == "atlas"
        return
    with pytest.raises(ProblemError) as info:
        parse_problem(table, "a.toml")
    assert message in str(info.value) and str(info.value).startswith("a.toml: ")


@pytest.mark.parametrize("run,message", [
    ({"workers": 0}, "[run] workers must be an integer >= 1"),
    ({"workers": 1.5}, "[run] workers must be an integer >= 1"),
    ({"scheduler": "localhost"}, "[run] scheduler must be a Dask scheduler address"),
    ({"chunks": 3}, "chunks ([run]) must be a string"),
    ({"wokers": 2}, "unknown key 'wokers' in [run]"),
])
def test_run_section_errors(run, message):
    table = {"kind": "limit", "wheel": {"radius": 0.1, "width": 0.1},
             "soil": {"name": "lunar"}, "limit": {"slip": 1.0}, "run": run}
    with pytest.raises(ProblemError) as info:
        parse_problem(table, "r.toml")
    assert message in str(info.value)


def test_cli_run_options_are_one_line_errors(tmp_path, capsys):
    path = write(tmp_path, ATLAS.replace("workers = 1", ""))
    assert main(["run", str(path), "--workers", "0", "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "workers must be an integer >= 1" in err[0]
    assert main(["run", str(path), "--scheduler", "nonsense", "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1
    assert "scheduler address 'nonsense' is malformed" in err[0] or "tracopt[distributed]" in err[0]
    (tmp_path / "file").write_text("x")
    assert main(["run", str(path), "--chunks", str(tmp_path / "file" / "c"), "--workers", "1",
                 "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "cannot write the sweep output folder" in err[0]


def test_surface_problem_resumes_from_its_chunks(tmp_path):
    text = '''kind = "limit-surface"
[soil]
name = "dry-sand"
[surface]
radius = [0.1, 0.3]
friction_angle = [25.0, 30.0, 35.0]
[output]
formats = ["npz"]
'''
    path = write(tmp_path, text, "surf.toml")
    a = solve(load_problem(path), out=tmp_path / "a", chunks=tmp_path / "c", workers=1,
              progress=False)
    names = sorted(p.name for p in (tmp_path / "c" / "chunks").iterdir())
    assert names == ["c00000000.npz"]
    b = solve(load_problem(path), out=tmp_path / "b", chunks=tmp_path / "c", progress=False)
    assert np.array_equal(a.data.sinkage_ratio, b.data.sinkage_ratio)
