"""The ``mpc`` problem kind: parsing, errors, and the stuck-risk run of issue 4."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

from tracopt.app.problems import ProblemError, load_problem, parse_problem

ROOT = Path(__file__).resolve().parents[1]
PROBLEMS = ["mpc-stuck-risk.toml", "mpc-force-step.toml", "mpc-soil-change.toml"]


@pytest.mark.parametrize("name", PROBLEMS)
def test_problem_files_parse(name):
    p = load_problem(ROOT / "problems" / name)
    assert p.kind == "mpc" and p.settings.horizon == 20


def _table(**changes):
    t = {"kind": "mpc", "wheel": {"radius": 0.1, "width": 0.1}, "soil": {"name": "lunar"},
         "dynamics": {}, "controller": {}, "scenario": {}}
    for key, value in changes.items():
        t[key] = {**t[key], **value}
    return t


@pytest.mark.parametrize("changes, words", [
    ({"controller": {"horizn": 20}}, ["unknown key 'horizn'", "[controller]", "horizon"]),
    ({"controller": {"controllers": ["lqr"]}}, ["controllers", "baseline, pi, nmpc, rti"]),
    ({"controller": {"margin": 1.5}}, ["[controller]", "margin", "1.5"]),
    ({"controller": {"rti_qp_backend": "cvxopt"}},
     ["[controller] rti_qp_backend", "'qpsolvers', 'osqp'", "'cvxopt'"]),
    ({"dynamics": {"mass": -2}}, ["[dynamics]", "mass", "-2"]),
    ({"scenario": {"external_force": [[1.0, 2.0]]}}, ["external_force", "time 0"]),
    ({"scenario": {"soil_change": {"time": 1.0, "name": "mars"}}}, ["[soil] name"]),
    ({"scenario": {"mismatch": {"cohesion": -5}}}, ["mismatch", "cohesion"]),
])
def test_bad_values_are_one_problem_error(changes, words):
    with pytest.raises(ProblemError) as exc:
        parse_problem(_table(**changes), "x.toml")
    for w in words:
        assert w in str(exc.value)


@pytest.mark.parametrize("backend", [None, "qpsolvers", "osqp"])
def test_rti_qp_backend_reaches_the_controller(backend):
    from tracopt.app.kinds.mpc import build_controllers

    changes = {"controller": {"controllers": ["rti"]}}
    if backend is not None:
        changes["controller"]["rti_qp_backend"] = backend
    p = parse_problem(_table(**changes), "x.toml")
    (rti,) = build_controllers(p)
    assert rti.qp_backend == (backend or "osqp")  # the persistent OSQP solver unless asked


@pytest.mark.slow
def test_stuck_risk_json(tmp_path):
    out = subprocess.run([sys.executable, "-m", "tracopt", "run",
                          str(ROOT / "problems" / "mpc-stuck-risk.toml"), "--json",
                          "--out", str(tmp_path)], capture_output=True, text=True, check=True)
    summary = json.loads(out.stdout)
    c = summary["controllers"]
    assert set(c) == {"baseline", "pi", "nmpc", "rti"}
    assert c["baseline"]["stuck"] and c["baseline"]["limit_violations"] > 0
    for name in ("nmpc", "rti"):
        assert not c[name]["stuck"] and c[name]["limit_violations"] == 0
        assert c[name]["failures"] == 0
    assert (tmp_path / "closed_loop.png").stat().st_size > 0
