"""The exported C controller in the three bundled mpc scenarios (slow: builds and closed loops).

Run with ``pytest -m slow tests/test_mpc_export_slow.py``. Skipped where no C compiler
or make exists.
"""

import dataclasses
import json
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from tracopt.app.problems import load_problem
from tracopt.mpc import CController, export_c, simulate
from tracopt.mpc.ccontroller import BuildError, build_tools
from tracopt.mpc.rti import RTI

pytestmark = pytest.mark.slow
ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = ("stuck-risk", "force-step", "soil-change")
TIGHT = {"eps_abs": 1e-10, "eps_rel": 1e-10, "polishing": True, "max_iter": 100000}


@pytest.fixture(scope="module")
def tools():
    try:
        return build_tools()
    except BuildError as exc:
        pytest.skip(f"no C build tools: {exc}")


def _problem(name, forces):
    problem = load_problem(ROOT / "problems" / f"mpc-{name}.toml")
    return problem, dataclasses.replace(problem.settings, prediction_forces=forces)


def _same_metrics(a, b):
    """The closed-loop metrics of `tracopt run` agree (to the digits its table prints)."""
    for key in ("stuck", "limit_violations", "failures", "sinkage_ratio_limit"):
        assert a[key] == b[key], key
    assert a["max_sinkage_ratio"] == pytest.approx(b["max_sinkage_ratio"], abs=1e-4)
    assert a["distance"] == pytest.approx(b["distance"], abs=1e-3)


@pytest.mark.parametrize("forces", ["table", "quadrature"])
@pytest.mark.parametrize("name", SCENARIOS)
def test_c_controller_gives_the_python_rtis_closed_loop(tools, name, forces):
    # the same controller in C and in Python (OSQP at its closed-loop tolerance 1e-4):
    # the same metrics; torques within OSQP's accuracy at 1e-4 (<= 0.03 N m, docs/mpc.md)
    problem, st = _problem(name, forces)
    c = simulate(CController(st), problem.scenario)
    p = simulate(RTI(st), problem.scenario)
    _same_metrics(c.metrics(), p.metrics())
    assert np.abs(c.torque - p.torque).max() < 0.03


@pytest.mark.parametrize("forces", ["table", "quadrature"])
def test_first_torque_equals_the_python_rti_along_a_closed_loop(tools, forces):
    # at every step of the stuck-risk loop of the Python RTI: the same state and the same
    # linearisation point (its shifted plan) for both, solved to 1e-9 (C) and 1e-10
    # (OSQP, polished): first torques within 1e-6 N m
    from tracopt.mpc.layout import shift

    problem, st = _problem("stuck-risk", forces)
    c = CController(st, tol=1e-9)
    sc = dataclasses.replace(problem.scenario, duration=3.0)

    class Compare:  # the loop's controller, and at each step both reference solves
        name, settings = "rti", st

        def reset(self):
            self.loop, self.plan = RTI(st), None

        def step(self, x, u_prev, v_ref, f_ext, soil, bound):
            guess = None if self.plan is None else shift(st, self.plan)
            ref = RTI(st, osqp_options=TIGHT).step(x, u_prev, v_ref, f_ext, soil, bound,
                                                     guess=guess)
            got = c.step(x, u_prev, v_ref, f_ext, soil, bound, guess=guess)
            assert ref.success and got.success
            assert abs(got.torque - ref.torque) <= 1e-6
            res = self.loop.step(x, u_prev, v_ref, f_ext, soil, bound)
            self.plan = res.plan
            return res

    assert simulate(Compare(), sc).failures == 0


_ROW = re.compile(r"^\s+rti-c\s+(True|False)\s+([\d.]+)\s+([\d.]+)\s+(\d+)\s+([\d.]+)\s+"
                  r"[\d.]+\s+[\d.]+\s+(\d+)\s*$", re.M)


@pytest.mark.parametrize("name", SCENARIOS)
def test_demo_reproduces_the_closed_loop_of_tracopt_run(tools, name, tmp_path):
    # the exported project's demo (C controller against the C plant, built by its own
    # Makefile with the shipped CFLAGS) prints the metrics table of tracopt run: the same
    # numbers as the Python RTI's closed loop; no heap call after init (exit status 0)
    problem, st = _problem(name, "table")
    out = tmp_path / "proj"
    export_c(st, problem.wheel, problem.soil.soil, out, scenario=problem.scenario,
             title=problem.title)
    run = subprocess.run([tools[1], "-C", str(out), "run"], capture_output=True, text=True,
                         env={**os.environ, "CC": tools[0]})
    assert run.returncode == 0, run.stderr[-2000:]
    assert "heap calls after tracopt_mpc_init: 0" in run.stdout
    stuck, max_hr, limit, viol, dist, fail = _ROW.search(run.stdout).groups()
    ref = simulate(RTI(st), problem.scenario).metrics()
    assert (stuck == "True", int(viol), int(fail)) == (ref["stuck"], ref["limit_violations"],
                                                      ref["failures"])
    # printed to 4 (h/r) and 3 (distance) digits: the rounding plus the C-Python agreement
    assert float(limit) == pytest.approx(ref["sinkage_ratio_limit"], abs=5e-5)
    assert float(max_hr) == pytest.approx(ref["max_sinkage_ratio"], abs=1.5e-4)
    assert float(dist) == pytest.approx(ref["distance"], abs=1.5e-3)


def test_tracopt_run_json_has_c_step_us(tools, tmp_path):
    problem = (ROOT / "problems" / "mpc-stuck-risk.toml").read_text().replace(
        'controllers = ["baseline", "pi", "nmpc", "rti"]', 'controllers = ["rti", "rti-c"]')
    path = tmp_path / "p.toml"
    path.write_text(problem)
    out = subprocess.run([sys.executable, "-m", "tracopt", "run", str(path), "--json", "--out",
                          str(tmp_path / "o")], capture_output=True, text=True, check=True)
    c = json.loads(out.stdout)["controllers"]
    assert set(c["rti-c"]) == set(c["rti"]) | {"c_step_us"}
    for key in ("stuck", "limit_violations", "failures"):
        assert c["rti-c"][key] == c["rti"][key]
