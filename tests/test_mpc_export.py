"""The exported C controller (tracopt.mpc.export_c, tracopt.mpc.CController).

Tests that compile C skip, with a message, where no C compiler or make exists. The
builds use the flags the exported Makefile ships (its default CFLAGS); the controller's
shared library is cached by the hash of its sources (tracopt.mpc.ccontroller), so a
second run does not compile again. The long closed loops and the demo are in
tests/test_mpc_export_slow.py.
"""

import os
import re
import subprocess
from pathlib import Path

import numpy as np
import pytest

import tracopt
from tracopt.app.cli import main
from tracopt.common.errors import InputError
from tracopt.mpc import CController, OCPSettings, Scenario, export_c, simulate
from tracopt.mpc.ccontroller import BuildError, build_tools
from tracopt.mpc.export import DEFAULT_CFLAGS, project
from tracopt.mpc.layout import initial_guess, layout, shift
from tracopt.mpc.rti import RTI
from tracopt.mpc.simulate import sinkage_limit
from tracopt.mpc.step import fallback_torque

ROOT = Path(__file__).resolve().parents[1]
LUNAR = tracopt.soils.get("lunar")
WHEEL = tracopt.Wheel(0.1, 0.1)
TABLE = OCPSettings(prediction_forces="table")
BOUND = (1 - TABLE.margin) * sinkage_limit(WHEEL, LUNAR)
STATE = [0.1, 1.45, 0.028]
#: OSQP solved to 1e-10, polished: the reference QP solutions of the equivalence test
TIGHT = {"eps_abs": 1e-10, "eps_rel": 1e-10, "polishing": True, "max_iter": 100000}


@pytest.fixture(scope="module")
def tools():
    try:
        return build_tools()
    except BuildError as exc:
        pytest.skip(f"no C build tools: {exc}")


@pytest.fixture(scope="module")
def project_dir(tools, tmp_path_factory):
    """An exported table-mode project with its library built by `make libtracopt_mpc.a`."""
    out = tmp_path_factory.mktemp("c") / "mpc"
    export_c(TABLE, WHEEL, LUNAR, out, demo=False)
    subprocess.run([tools[1], "-C", str(out), "libtracopt_mpc.a"], check=True,
                   capture_output=True, env={**os.environ, "CC": tools[0]})
    return out


@pytest.fixture(scope="module")
def controller(tools):
    return CController(TABLE)


def test_export_writes_the_documented_project(tmp_path):
    res = export_c(TABLE, WHEEL, LUNAR, tmp_path / "out", demo=False)
    assert set(res.files) >= {"Makefile", "README.md", "tracopt_mpc.h", "tracopt_mpc.c",
                              "tracopt_dqp.h", "tracopt_dqp.c", "tracopt_mpc_data.h",
                              "tracopt_mpc_qpdata.c", "tracopt_mpc_table.c"}
    header = (res.folder / "tracopt_mpc.h").read_text()
    data = (res.folder / "tracopt_mpc_data.h").read_text()
    # every soil count and name from tracopt.Soil.parameter_names, nothing hard-coded
    names = tracopt.Soil.parameter_names
    assert f"Soil: {len(names)} parameters" in header
    assert f"#define TRACOPT_MPC_N_SOIL {len(names)} " in data
    for i, name in enumerate(names):
        assert re.search(rf"\[{i}\] {name} \[", header), name
        assert f"#define TRACOPT_MPC_SOIL_{name.upper()} {i} " in data
    assert "friction_angle [rad]" in header  # the vector is SI
    for word in ("TRACOPT_MPC_QP_MAX_ITER", "TRACOPT_MPC_QP_FAILED", "Fallback torque",
                 "[m/s]", "[N m]", "[N]"):
        assert word in header
    makefile = (res.folder / "Makefile").read_text()
    assert f"CFLAGS ?= {DEFAULT_CFLAGS}" in makefile and "-march=native" not in DEFAULT_CFLAGS
    assert "-Werror" in makefile


@pytest.mark.parametrize("changes, words", [
    ({"settings": "OCPSettings()"}, ["settings must be a tracopt.mpc.OCPSettings", "str"]),
    ({"wheel": 0.1}, ["wheel must be a tracopt.Wheel", "float"]),
    ({"soil": "lunar"}, ["soil must be a tracopt.Soil", "str"]),
    ({"cflags": "-O2; rm -rf /"}, ["cflags must be compiler flags", "-O2; rm -rf /"]),
    ({"force": "yes"}, ["force must be True or False", "'yes'"]),
    ({"scenario": 3}, ["scenario must be a tracopt.mpc.Scenario or None", "int"]),
    ({"out_dir": ""}, ["out_dir must be a folder name", "''"]),
])
def test_bad_export_options_are_one_input_error(tmp_path, changes, words):
    args = {"settings": TABLE, "wheel": WHEEL, "soil": LUNAR, "out_dir": tmp_path / "o"}
    kwargs = {k: changes.pop(k) for k in ("cflags", "force", "scenario") if k in changes}
    args.update(changes)
    with pytest.raises(InputError) as exc:
        export_c(*args.values(), **kwargs)
    for w in words:
        assert w in str(exc.value)
    assert not (tmp_path / "o").exists()


def test_export_is_written_whole_or_not_at_all(tmp_path, monkeypatch):
    out = tmp_path / "out"
    (tmp_path / "file").write_text("x")
    with pytest.raises(InputError, match="exists and is not a folder"):
        export_c(TABLE, WHEEL, LUNAR, tmp_path / "file", demo=False)
    out.mkdir()
    (out / "old.txt").write_text("old")
    with pytest.raises(InputError, match="exists and is not empty"):
        export_c(TABLE, WHEEL, LUNAR, out, demo=False)
    real = project._write

    def broken(folder, *args):  # a failure half-way: some files written, then an error
        real(folder, *args)
        raise RuntimeError("injected")

    monkeypatch.setattr(project, "_write", broken)
    with pytest.raises(RuntimeError, match="injected"):
        export_c(TABLE, WHEEL, LUNAR, out, demo=False, force=True)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["file", "out"]  # no temporaries
    assert [p.name for p in out.iterdir()] == ["old.txt"]  # the old folder untouched
    monkeypatch.setattr(project, "_write", real)
    export_c(TABLE, WHEEL, LUNAR, out, demo=False, force=True)
    assert not (out / "old.txt").exists() and (out / "tracopt_mpc.h").exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["file", "out"]


def test_cli_export_mpc(tmp_path, capsys):
    out = tmp_path / "proj"
    assert main(["export-mpc", str(ROOT / "problems" / "mpc-stuck-risk.toml"), "--out",
                 str(out)]) == 0
    assert f"make -C {out} run" in capsys.readouterr().out
    scenario = (out / "demo_scenario.h").read_text()
    assert "#define DEMO_STEPS 80" in scenario  # 8 s at 0.1 s: the problem's scenario
    assert main(["export-mpc", str(ROOT / "problems" / "mpc-stuck-risk.toml"), "--out",
                 str(out)]) == 2  # not empty, no --force
    assert "exists and is not empty" in capsys.readouterr().err
    assert main(["export-mpc", str(ROOT / "problems" / "limit-nominal.toml"), "--out",
                 str(tmp_path / "x")]) == 2
    assert "needs a problem of kind 'mpc'" in capsys.readouterr().err


def test_library_builds_with_warnings_as_errors(project_dir):
    # C99 with -Wall -Wextra -Werror -pedantic and the shipped CFLAGS (the fixture's make
    # would have failed on any warning); the library holds the controller objects
    makefile = (project_dir / "Makefile").read_text()
    assert "WARN = -std=c99 -Wall -Wextra -Werror -pedantic" in makefile
    assert (project_dir / "libtracopt_mpc.a").stat().st_size > 0


def test_controller_objects_need_no_heap(project_dir, tools):
    # static check: the undefined symbols of the linked controller objects (ld -r) are
    # libm and the C library's mem* functions, no allocator
    out = subprocess.run([tools[1], "-s", "-C", str(project_dir), "symbols"], check=True,
                         capture_output=True, text=True).stdout
    symbols = set(out.split()) - {"U"}
    assert symbols and not symbols & {"malloc", "calloc", "realloc", "free"}, symbols
    assert symbols <= {"acos", "exp", "expm1", "fmax", "fmin", "log", "log1p", "memcpy",
                       "memmove", "memset", "pow", "sin", "cos", "sincos", "sqrt", "tan",
                       "tanh", "floor", "atan2", "asin"}, symbols


HARNESS = r"""
#include <stdio.h>
#include <stdlib.h>
#include "tracopt_mpc.h"
void *__real_malloc(size_t n);
void *__real_calloc(size_t n, size_t m);
void *__real_realloc(void *p, size_t n);
void __real_free(void *p);
static long calls = 0;
static int on = 0;
void *__wrap_malloc(size_t n) { calls += on; return __real_malloc(n); }
void *__wrap_calloc(size_t n, size_t m) { calls += on; return __real_calloc(n, m); }
void *__wrap_realloc(void *p, size_t n) { calls += on; return __real_realloc(p, n); }
void __wrap_free(void *p) { calls += on; __real_free(p); }
static tracopt_mpc_mem mem;
int main(void) {
  double x[3] = {0.1, 1.45, 0.028}, u = 3.0, soil[TRACOPT_MPC_N_SOIL];
  tracopt_mpc_params par = {0.1, 3.0, BOUND};
  tracopt_mpc_info info;
  int k, i, ok = 0;
  if (tracopt_mpc_init(&mem, NULL)) return 2;
  on = 1;
  for (k = 0; k < 30; ++k) {
    if (k % 10 == 0) {  /* soil changes: the table is rebuilt */
      for (i = 0; i < TRACOPT_MPC_N_SOIL; ++i) soil[i] = tracopt_mpc_export_soil[i] * (1 + 0.01 * k / 10);
      if (tracopt_mpc_set_soil(&mem, soil)) return 3;
    }
    if (tracopt_mpc_step(&mem, x, u, &par, &u, &info) == TRACOPT_MPC_OK) ++ok;
    x[0] += 0.1 * 0.01 * (0.1 - x[0]);  /* a crude plant: enough to move the state */
  }
  on = 0;
  printf("%ld %d\n", calls, ok);
  return 0;
}
"""


def test_no_heap_calls_after_init(project_dir, tools):
    # a counting allocator (-Wl,--wrap=malloc,...) around 30 steps and 3 soil changes:
    # no call after tracopt_mpc_init
    (project_dir / "harness.c").write_text(HARNESS.replace("BOUND", repr(BOUND)))
    exe = project_dir / "harness"
    subprocess.run([tools[0], "-std=c99", "-Wall", "-Wextra", "-Werror", *DEFAULT_CFLAGS.split(),
                    "-o", str(exe), str(project_dir / "harness.c"),
                    str(project_dir / "libtracopt_mpc.a"),
                    "-Wl,--wrap=malloc,--wrap=calloc,--wrap=realloc,--wrap=free", "-lm"],
                   check=True, capture_output=True, cwd=project_dir)
    calls, solved = (int(v) for v in subprocess.run([str(exe)], check=True, capture_output=True,
                                                     text=True).stdout.split())
    assert calls == 0 and solved == 30


def _points(n_steps=6):
    """(x, u_prev, w_bar): states and linearisation points of a short closed loop.

    The first at a cold start (the held state and input), then each step's shifted plan
    of the Python RTI in the stuck-risk loop: what the RTI linearises at.
    """
    from tracopt.mpc.dynamics import plant_step_function
    from tracopt.mpc.simulate import initial_state, initial_torque

    sc = Scenario(LUNAR, duration=1.0, external_force=((0.0, 3.0),), initial_slip=0.2)
    plant = plant_step_function(TABLE.dynamics, TABLE.dt, 20)
    x, u = initial_state(TABLE, sc), initial_torque(TABLE, sc)
    rti = RTI(TABLE)
    out = [(x, u, initial_guess(TABLE, x, u))]
    for _ in range(n_steps):
        res = rti.step(x, u, 0.1, 3.0, LUNAR, BOUND)
        u = res.torque
        x = np.asarray(plant(x, u, 3.0, LUNAR.parameter_vector())).ravel()
        out.append((x, u, shift(TABLE, res.plan)))
    return out


def test_table_qp_data_equal_the_python_rtis(controller):
    # the exported QP data with table forces (a C driver: the spline evaluated in C, the
    # chain rule through the forces in generated stages) against the Python RTI's
    # qp_nonzeros_function (CasADi's AD through the spline's polynomial) at the closed
    # loop's linearisation points and perturbed ones: every nonzero of P, q, G, h, A, b
    # to 1e-12 relative to the output's largest entry
    import ctypes

    import casadi as ca

    from tracopt.mpc.codegen import qp_nonzeros_function, table_function
    from tracopt.mpc.layout import NP, PARAMETERS

    fn = qp_nonzeros_function(TABLE)
    lib = ctypes.CDLL(str(controller.library))
    ptr = ctypes.POINTER(ctypes.c_double)
    raw = np.asarray(table_function(TABLE)(LUNAR.parameter_vector())).ravel()
    tab = np.zeros_like(raw)
    lib.tracopt_mpc_qpdata_layout(raw.ctypes.data_as(ptr), tab.ctypes.data_as(ptr))
    assert sorted(tab) == sorted(raw)  # a reordering
    rng = np.random.default_rng(3)
    work = np.zeros(100000)
    iw = (ctypes.c_int * 64)()
    points = [(x, u, w) for x, u, w in _points(3)]
    points += [(x, u, w * (1 + 0.05 * rng.standard_normal(w.size))) for x, u, w in points]
    for x, u_prev, w_bar in points:
        p = np.zeros(NP)
        p[PARAMETERS.state] = x
        p[PARAMETERS.torque] = u_prev
        p[PARAMETERS.speed_reference] = 0.1
        p[PARAMETERS.external_force] = 3.0
        p[PARAMETERS.soil] = LUNAR.parameter_vector()
        p[PARAMETERS.bound] = BOUND
        ref = [np.asarray(ca.DM(o).nonzeros()) for o in fn(w_bar, p, raw)]
        got = [np.zeros(fn.nnz_out(i)) for i in range(fn.n_out())]
        w_c, p_c = np.ascontiguousarray(w_bar, float), np.ascontiguousarray(p, float)
        args = (ptr * 3)(*(a.ctypes.data_as(ptr) for a in (w_c, p_c, tab)))
        res = (ptr * 6)(*(g.ctypes.data_as(ptr) for g in got))
        assert lib.tracopt_mpc_qpdata(args, res, iw, work.ctypes.data_as(ptr), 0) == 0
        for name, g, r in zip(fn.name_out(), got, ref):
            np.testing.assert_allclose(g, r, rtol=0, atol=1e-12 * max(1.0, np.abs(r).max()),
                                       err_msg=name)


def test_first_torque_equals_the_python_rti(controller):
    # at the same state and linearisation point, the C controller (interior point to
    # 1e-9) and the Python RTI (OSQP to 1e-10, polished): the same QP, so the same first
    # torque to the solvers' accuracy: 1e-6 N m (the issue's bound)
    c = CController(TABLE, tol=1e-9)
    for x, u_prev, w_bar in _points():
        ref = RTI(TABLE, osqp_options=TIGHT).step(x, u_prev, 0.1, 3.0, LUNAR, BOUND,
                                                    guess=w_bar)
        got = c.step(x, u_prev, 0.1, 3.0, LUNAR, BOUND, guess=w_bar)
        assert ref.success and got.success, (ref.status, got.status)
        assert abs(got.torque - ref.torque) <= 1e-6, (got.torque, ref.torque)


def test_whole_plan_with_active_bound_rows_equals_osqp(controller):
    # the interior point's whole solution, not only the first torque, where bound rows
    # are active: sinkage rows at their bound (positive slacks: a tight bound, a fast
    # reference) and torques at their lower bound (a deep wheel, a low reference). C at
    # tol 1e-9 against OSQP at 1e-10, polished (an independent solver): every torque
    # and slack within 1e-6
    lay = layout(TABLE)
    c = CController(TABLE, tol=1e-9)
    active = {"slack": 0, "torque at 0": 0}
    for x, u_prev, v_ref, bound in (([0.1, 1.45, 0.028], 15.0, 0.1, BOUND),
                                    ([0.1, 1.45, 0.028], 15.0, 0.3, 0.3),
                                    ([0.02, 1.9, 0.035], 0.5, 0.4, 0.36)):
        w_bar = initial_guess(TABLE, x, u_prev)
        ref = RTI(TABLE, osqp_options=TIGHT).step(x, u_prev, v_ref, 3.0, LUNAR, bound,
                                                    guess=w_bar)
        got = c.step(x, u_prev, v_ref, 3.0, LUNAR, bound, guess=w_bar)
        assert ref.success and got.success, (ref.status, got.status)
        active["slack"] += int((ref.plan[lay.e] > 1e-6).sum())
        active["torque at 0"] += int((ref.plan[lay.u] < 1e-6).sum())
        np.testing.assert_allclose(got.plan[lay.u], ref.plan[lay.u], rtol=0, atol=1e-6)
        np.testing.assert_allclose(got.plan[lay.e], ref.plan[lay.e], rtol=0, atol=1e-6)
    assert active["slack"] > 0 and active["torque at 0"] > 0, active


def test_warm_start_solves_the_same_qps_in_fewer_iterations(controller):
    # the interior point started from the last solved QP's slacks and multipliers (the
    # default) and from the cold start: along the closed loop's linearisation points,
    # at tol 1e-9, both give OSQP's first torque (1e-10, polished: an independent
    # solver) to 1e-6 N m, and the warm start needs fewer iterations in all
    warm, cold = CController(TABLE, tol=1e-9), CController(TABLE, tol=1e-9, warm_start=False)
    iterations = {"warm": 0, "cold": 0}
    for x, u_prev, w_bar in _points():
        ref = RTI(TABLE, osqp_options=TIGHT).step(x, u_prev, 0.1, 3.0, LUNAR, BOUND,
                                                    guess=w_bar)
        for name, c in (("warm", warm), ("cold", cold)):
            got = c.step(x, u_prev, 0.1, 3.0, LUNAR, BOUND, guess=w_bar)
            assert got.success, (name, got.status)
            assert abs(got.torque - ref.torque) <= 1e-6, (name, got.torque, ref.torque)
            iterations[name] += got.iterations
    assert iterations["warm"] < iterations["cold"], iterations
    with pytest.raises(InputError, match="warm_start must be True or False, got 1"):
        CController(TABLE, warm_start=1)


def test_generic_index_lists_give_the_same_steps(controller):
    # the interior point's loops over the slacks with index lists (built with
    # -DTRACOPT_DQP_GENERIC) and without (the regular structure of the OCP: slack g is
    # group g's and bound row g's): the same arithmetic, so the same plans bit for bit
    generic = CController(TABLE, cflags=f"{DEFAULT_CFLAGS} -DTRACOPT_DQP_GENERIC")
    regular = CController(TABLE)
    for x, u_prev, w_bar in _points(3):
        a = regular.step(x, u_prev, 0.1, 3.0, LUNAR, BOUND, guess=w_bar)
        b = generic.step(x, u_prev, 0.1, 3.0, LUNAR, BOUND, guess=w_bar)
        assert a.success and b.success
        np.testing.assert_array_equal(a.plan, b.plan)
        assert a.iterations == b.iterations


def test_iteration_cap_returns_its_status_and_the_fallback(controller):
    c = CController(TABLE, max_iter=1)
    res = c.step(STATE, 3.0, 0.1, 3.0, LUNAR, BOUND)
    assert not res.success and res.status == "maximum iterations reached"
    assert res.iterations == 1
    assert res.torque == fallback_torque(TABLE, None, 3.0)  # no plan: u_prev held
    res = c.step(STATE, 16.0, 0.1, 3.0, LUNAR, BOUND)
    assert res.torque == fallback_torque(TABLE, None, 16.0) == 15.0  # within the bounds


def test_qp_not_solved_returns_its_status_and_the_plans_fallback(controller):
    # an external force estimate of 1e300 N overflows the QP data: the QP is not solved
    # (status 2), the torque is the fallback of the last plan (its next torque), as in
    # the Python RTI (tracopt.mpc.step.fallback_torque)
    c = CController(TABLE)
    first = c.step(STATE, 3.0, 0.1, 3.0, LUNAR, BOUND)
    assert first.success
    res = c.step(STATE, first.torque, 0.1, 1e300, LUNAR, BOUND)
    assert not res.success and res.status == "not solved (numerical)"
    assert res.torque == fallback_torque(TABLE, first.plan, first.torque)
    np.testing.assert_array_equal(res.plan, shift(TABLE, first.plan))  # the plan shifted
    bad = c.step([0.1, np.nan, 0.028], first.torque, 0.1, 3.0, LUNAR, BOUND)
    assert bad.status == "bad input" and np.isfinite(bad.torque)
    assert c.step(STATE, first.torque, 0.1, 3.0, LUNAR, BOUND).success  # it recovers


def test_short_closed_loop_is_the_python_rtis(controller):
    # 2 s of the stuck-risk loop: the same closed-loop properties; torques within the
    # Python RTI's own solver accuracy (OSQP at 1e-4: up to 0.03 N m, docs/mpc.md)
    sc = Scenario(LUNAR, duration=2.0, external_force=((0.0, 3.0),), initial_slip=0.2)
    c, p = simulate(controller, sc), simulate(RTI(TABLE), sc)
    assert c.failures == p.failures == 0
    assert np.abs(c.torque - p.torque).max() < 0.03
    assert c.sinkage_ratio.max() == pytest.approx(p.sinkage_ratio.max(), abs=1e-4)
    assert len(controller.c_step_us) == 20 and min(controller.c_step_us) > 0


def test_tracopt_run_accepts_rti_c(controller):
    from tracopt.app.kinds.mpc import solve
    from tracopt.app.problems import parse_problem

    table = {"kind": "mpc", "wheel": {"radius": 0.1, "width": 0.1}, "soil": {"name": "lunar"},
             "dynamics": {}, "controller": {"controllers": ["rti", "rti-c"],
                                            "prediction_forces": "table"},
             "scenario": {"duration": 0.5, "external_force": 3.0, "initial_slip": 0.2},
             "output": {"formats": ["csv"]}}
    solved = solve(parse_problem(table, "x.toml"), None)
    m = solved.results["controllers"]
    assert set(m["rti-c"]) == set(m["rti"]) | {"c_step_us"}
    assert set(m["rti-c"]["c_step_us"]) == {"median", "max"}
    assert m["rti-c"]["c_step_us"]["max"] >= m["rti-c"]["c_step_us"]["median"] > 0
    assert any("rti-c: step measured in C" in line for line in solved.lines)
