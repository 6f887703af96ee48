"""Soil-adaptive MPC (tracopt.mpc.adaptive) in closed loop, and its problem files.

Closed loops assert properties (not stuck, no violation of the true soil's limit,
statuses), never stored trajectories. The default run shortens the two scenarios of
issue 15; the full ones are marked slow.
"""

import json
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

import tracopt
from tracopt.app.kinds.mpc import build_controllers
from tracopt.app.problems import ProblemError, load_problem, parse_problem
from tracopt.common.errors import InputError
from tracopt.mpc.adaptive import AdaptiveMPC
from tracopt.mpc.augmented import EstimatorSettings
from tracopt.mpc.mhe import MovingHorizonEstimator
from tracopt.mpc.simulate import simulate

ROOT = Path(__file__).resolve().parents[1]
WRONG = ROOT / "problems" / "mpc-adaptive-wrong-soil.toml"
CHANGE = ROOT / "problems" / "mpc-adaptive-soil-change.toml"
WEAKENS = ROOT / "problems" / "mpc-adaptive-soil-weakens.toml"


def _short(path, duration, controllers, **scenario):
    """The problem file with a shorter scenario and some of its controllers."""
    p = load_problem(path)
    sc = replace(p.scenario, duration=duration, **scenario)
    return replace(p, scenario=sc, controllers=tuple(controllers))


def _check(run, oracle=None):
    assert not run.stuck, run.controller
    assert run.true_limit_violations == 0, run.controller
    assert np.all(np.isfinite(run.speed))
    if oracle is not None:
        assert run.true_limit.tolist() == oracle.true_limit.tolist()


def test_wrong_soil_short_closed_loop():
    # 3 s of the wrong-soil scenario: the MPC told the truth and both adaptive MPCs
    # keep moving within the true limit; the estimators run every step
    p = _short(WRONG, 3.0, ["oracle", "adaptive-mhe", "adaptive-ekf"])
    runs = [simulate(c, p.scenario) for c in build_controllers(p)]
    for run in runs:
        _check(run, runs[0])
    for run in runs[1:]:
        e = run.estimation
        assert e is not None and e.time.size == 30 and e.failures == 0
        assert np.all(e.bound <= 0.9 * e.limit + 1e-12)       # the margin, and more
        assert np.all((e.lower <= e.values) & (e.values <= e.upper))
        m = run.metrics()
        assert set(m["estimate_error"]) == {"friction_angle", "shear_deformation_modulus"}
        assert m["estimator_time_ms"]["median"] > 0.0


def test_soil_change_short_closed_loop():
    # the soil-change scenario compressed: lunar soil at 2 s, dry sand again at 4 s
    p = _short(CHANGE, 6.0, ["oracle", "adaptive-mhe", "adaptive-ekf"],
               soil_changes=((2.0, tracopt.soils.get("lunar")),
                             (4.0, tracopt.soils.get("dry-sand"))),
               external_force=((0.0, 0.3), (1.0, 0.7), (2.0, 0.5), (3.0, 2.5), (4.0, 0.3),
                               (5.0, 0.7)))
    runs = [simulate(c, p.scenario) for c in build_controllers(p)]
    for run in runs:
        _check(run, runs[0])
    # the true limit under the wheel: dry sand, lunar soil, dry sand (0.337, 0.565)
    tl = runs[0].true_limit
    assert tl[5] == pytest.approx(0.3373, abs=1e-4) and tl[25] == pytest.approx(0.5651, abs=1e-4)
    assert tl[45] == tl[5]
    for run in runs[1:]:
        assert run.estimation.change_times == (0.0, 2.0, 4.0)
        assert run.estimation.failures == 0


@pytest.mark.parametrize("name", ["adaptive-ekf", "adaptive-mhe"])
def test_soil_weakens_short_closed_loop(name):
    # firm lunar soil (no limit) -> lunar soil at 4 s, unannounced; 3 s after the change:
    # the adaptive MPC is not stuck, keeps within the true limit (0.5651, by
    # tractive_limit), and its estimate is within 2 deg / 20 % of the plant's soil
    # (phi 35 deg, K 17.8 mm) within 3 s of the change (issue 15, target 2). Its NMPC
    # predicts with 4 RK4 steps and the smoothed max(s, 0) (the problem file): on the
    # firm soil the former prediction failed IPOPT at most steps (docs/mpc.md). The
    # MHE restarts its window at the change (before that, its window fitted one soil
    # to both and the wheel stopped at 5.6 s)
    p = _short(WEAKENS, 7.0, [name])
    assert p.settings.substeps == 4 and p.settings.slip_smoothing == 0.01
    (c,) = build_controllers(p)
    run = simulate(c, p.scenario)
    _check(run)
    if name == "adaptive-mhe":
        assert [k for k in c.estimator.changes if k > 5] == [41]  # the sample at 4.1 s
    assert run.failures <= 3, run.statuses  # 59 of 70 before the option
    assert run.true_limit[:39].tolist() == [0.995] * 39          # firm: no limit
    assert run.true_limit[45] == pytest.approx(0.5651, abs=1e-4)  # lunar soil
    settle = run.estimation.settling_times()
    assert settle[1][0] == 4.0 and settle[1][1] is not None and settle[1][1] <= 3.0
    truth = run.estimation.truth[-1]
    assert truth.tolist() == [35.0, 0.0178]


def test_nmpc_and_the_baselines_see_the_same_noisy_sensors():
    # the noise is one seeded sequence: two runs of the same controller are identical,
    # and the sensors are noisy (the PI reacts to them)
    p = _short(WRONG, 1.0, ["pi"])
    a = simulate(build_controllers(p)[0], p.scenario)
    b = simulate(build_controllers(p)[0], p.scenario)
    assert a.torque.tolist() == b.torque.tolist()
    quiet = simulate(build_controllers(p)[0], replace(p.scenario, noise=(0.0, 0.0, 0.0)))
    assert quiet.torque.tolist() != a.torque.tolist()


def test_failed_estimator_steps_are_counted(monkeypatch):
    # an estimator whose every update fails: counted, and the controller runs on the
    # fallback estimate (bound from the grown covariance) without stopping the loop
    p = _short(WRONG, 1.0, ["adaptive-mhe"])
    (ctrl,) = build_controllers(p)
    from tracopt.mpc import mhe as module

    monkeypatch.setattr(module.MovingHorizonEstimator, "_gauss_newton", lambda self, X, t: None)
    run = simulate(ctrl, p.scenario)
    e = run.estimation
    assert e.failures == 10 and run.metrics()["estimator_failures"] == 10
    assert np.all(np.diff(e.upper[:, 0] - e.lower[:, 0]) > 0)  # uncertainty grows
    assert np.all(np.diff(e.bound) <= 1e-12)                    # the bound tightens


def test_adaptive_controller_checks_its_parts():
    p = load_problem(WRONG)
    (ctrl,) = build_controllers(replace(p, controllers=("adaptive-mhe",)))
    lunar = tracopt.soils.get("lunar")
    other = MovingHorizonEstimator(EstimatorSettings(), lunar, compiled=False)
    with pytest.raises(InputError, match="nominal soil"):
        AdaptiveMPC(p.settings, other, ctrl.limit)


# problem files ------------------------------------------------------------------------

def test_adaptive_problem_files_parse():
    for path in (WRONG, CHANGE, WEAKENS):
        p = load_problem(path)
        assert p.controllers == ("oracle", "nmpc", "adaptive-mhe", "adaptive-ekf", "pi",
                                 "baseline")
        assert p.scenario.noise == (0.01, 0.01, 0.0005) and not p.scenario.informed
        assert p.estimator.horizon >= 10
    change = load_problem(CHANGE)
    assert [(t, s.name) for t, s in change.scenario.soil_changes] == \
        [(4.0, "lunar"), (10.0, "dry-sand")]
    assert [a for a, _ in change.limit_grids] == ["friction_angle", "shear_deformation_modulus"]
    # the firm told soil: 4 RK4 steps and the smoothed max(s, 0); soil-change keeps the
    # defaults (dry sand and lunar soil: one step is stable, no slip near 0)
    for path in (WRONG, WEAKENS):
        st = load_problem(path).settings
        assert (st.substeps, st.slip_smoothing) == (4, 0.01)
    assert (change.settings.substeps, change.settings.slip_smoothing) == (1, 0.0)


def _table(**changes):
    t = {"kind": "mpc", "wheel": {"radius": 0.1, "width": 0.1}, "soil": {"name": "lunar"},
         "dynamics": {}, "controller": {"controllers": ["adaptive-mhe"]}, "scenario": {}}
    for key, value in changes.items():
        t[key] = {**t[key], **value}
    return t


@pytest.mark.parametrize("estimator, words", [
    ({"horizn": 20}, ["unknown key 'horizn'", "[controller.estimator]"]),
    ({"parameters": ["friction_angle"]}, ["[controller.estimator]",
                                          "must include friction_angle"]),
    ({"parameters": "friction_angle"}, ["parameters must be a list"]),
    ({"horizon": 0}, ["[controller.estimator] horizon", "integer >= 1"]),
    ({"bounds": {"friction_angle": [40, 30]}}, ["bounds of friction_angle", "lower < upper"]),
    ({"bounds": {"friction_angle": [40, 50]}}, ["must contain the [soil] value 35"]),
    ({"bounds": {"cohesion": [0, 10]}}, ["unknown key 'cohesion'"]),
    ({"measurement_noise": {"speed": -0.01}}, ["measurement_noise of speed", "-0.01"]),
    ({"limit_points": {"friction_angle": 3}}, ["limit_points friction_angle", ">= 4"]),
    ({"uncertainty_factor": "big"}, ["uncertainty_factor must be a number"]),
    ({"change_threshold": -1.0}, ["change_threshold", "> 0", "-1"]),
    ({"change_threshold": "high"}, ["change_threshold must be a number"]),
    ({"change_threshold": float("nan")}, ["change_threshold must be finite"]),
    ({"mhe": 3}, ["[controller.estimator.mhe] must be a table"]),
    ({"ekf": {"parameters": ["friction_angle"]}}, ["unknown key 'parameters'",
                                                   "[controller.estimator.ekf]"]),
    ({"mhe": {"bounds": {"friction_angle": [20, 40]}}}, ["unknown key 'bounds'"]),
    ({"mhe": {"horizon": 0}}, ["[controller.estimator.mhe] horizon", "integer >= 1"]),
    ({"mhe": {"random_walk": {"friction_angle": -0.01}}}, ["random_walk of friction_angle"]),
    ({"ukf": {}}, ["unknown key 'ukf'", "[controller.estimator]"]),
])
def test_bad_estimator_settings_are_one_problem_error(estimator, words):
    with pytest.raises(ProblemError) as exc:
        parse_problem(_table(controller={"controllers": ["adaptive-mhe"],
                                         "estimator": estimator}), "x.toml")
    for w in words:
        assert w in str(exc.value)


@pytest.mark.parametrize("value, expected", [(50, 50.0), (float("inf"), float("inf"))])
def test_change_threshold_from_the_problem_file(value, expected):
    p = parse_problem(_table(controller={"controllers": ["adaptive-mhe"],
                                         "estimator": {"change_threshold": value}}), "x.toml")
    assert p.estimator.change_threshold == expected
    default = parse_problem(_table(), "x.toml").estimator
    assert default.change_threshold == 100.0


def test_per_estimator_settings_from_the_problem_file():
    # [controller.estimator.mhe] overrides the shared keys for the MHE only; the EKF
    # keeps the shared ones; unset keys are the shared values
    p = parse_problem(_table(controller={
        "controllers": ["adaptive-mhe", "adaptive-ekf"],
        "estimator": {"horizon": 15, "random_walk": {"friction_angle": 0.02},
                      "mhe": {"random_walk": {"shear_deformation_modulus": 0.03},
                              "horizon": 12}}}), "x.toml")
    mhe, ekf = p.estimator_for("mhe"), p.estimator_for("ekf")
    assert ekf is p.estimator and ekf.random_walk == (0.02, 0.1) and ekf.horizon == 15
    assert mhe.random_walk == (0.02, 0.03) and mhe.horizon == 12
    assert mhe.parameters == ekf.parameters and mhe.bounds == ekf.bounds
    controllers = build_controllers(p)
    assert [c.estimator.settings for c in controllers] == [mhe, ekf]
    # the bundled soil-change scenario: the MHE's smaller random walk (docs/mpc.md)
    change = load_problem(CHANGE)
    assert change.estimator_for("mhe").random_walk == (0.005236, 0.03)
    assert change.estimator_for("ekf").random_walk == change.estimator.random_walk


def test_json_inputs_name_the_per_estimator_settings(tmp_path):
    # 0.3 s of the soil-change scenario: the summary's inputs hold what the MHE's
    # override changes, nothing else
    text = CHANGE.read_text().replace("duration = 16.0", "duration = 0.3").replace(
        '"oracle", "nmpc", "adaptive-mhe", "adaptive-ekf", "pi", "baseline"', '"adaptive-mhe"')
    path = tmp_path / "short.toml"
    path.write_text(text)
    out = subprocess.run([sys.executable, "-m", "tracopt", "run", str(path), "--json",
                          "--out", str(tmp_path / "out")], capture_output=True, text=True,
                         check=True)
    est = json.loads(out.stdout)["inputs"]["estimator"]
    assert est["horizon"] == 30 and est["mhe"] == {"random_walk": [0.005236, 0.03]}


@pytest.mark.parametrize("scenario, words", [
    ({"noise": {"speed": -1}}, ["noise of speed", "-1"]),
    ({"noise": {"sinkge": 0.001}}, ["unknown key 'sinkge'", "[scenario] noise"]),
    ({"seed": 1.5}, ["[scenario] seed", "integer"]),
    ({"soil_change": [{"time": 1.0, "name": "lunar"}, {"time": 2.0}]}, ["missing key 'name'"]),
])
def test_bad_scenario_values_are_one_problem_error(scenario, words):
    with pytest.raises(ProblemError) as exc:
        parse_problem(_table(scenario=scenario), "x.toml")
    for w in words:
        assert w in str(exc.value)


def _run_json(path, tmp_path):
    out = subprocess.run([sys.executable, "-m", "tracopt", "run", str(path), "--json",
                          "--out", str(tmp_path)], capture_output=True, text=True, check=True)
    return json.loads(out.stdout)["controllers"]


KEYS = {"stuck", "limit_violations", "max_sinkage_ratio", "sinkage_ratio_limit",
        "solve_time_ms", "true_limit_violations"}
ADAPTIVE_KEYS = KEYS | {"estimate_error", "estimator_time_ms"}


@pytest.mark.slow
@pytest.mark.parametrize("path", [WRONG, CHANGE, WEAKENS])
def test_full_scenarios_json(path, tmp_path):
    c = _run_json(path, tmp_path)
    assert set(c) == {"oracle", "nmpc", "adaptive-mhe", "adaptive-ekf", "pi", "baseline"}
    for name, m in c.items():
        assert KEYS <= set(m), name
    for name in ("adaptive-mhe", "adaptive-ekf"):
        assert ADAPTIVE_KEYS <= set(c[name])
        assert set(c[name]["estimator_time_ms"]) == {"median", "max"}
    oracle = c["oracle"]
    assert not oracle["stuck"] and oracle["true_limit_violations"] == 0
    # where the reference manages, the adaptive MPC does too (issue 15, target 1)
    for name in ("adaptive-mhe", "adaptive-ekf"):
        assert not c[name]["stuck"] and c[name]["true_limit_violations"] == 0, name
    for f in ("closed_loop.png", "estimates.png", "closed_loop.csv", "estimates.csv"):
        assert (tmp_path / f).stat().st_size > 0
    if path == CHANGE:
        # back on dry sand (10 s), which phi and K represent, the MHE's estimate is
        # within 2 deg / 20 % within 3 s (issue 15, target 2): 1.4 s with the problem's
        # 3 s window and MHE random walk (1.0-1.4 s with seeds 1-4; 3.8 s before,
        # docs/mpc.md); after the change to lunar soil it is not (not representable)
        settle = dict((t, s) for t, s in c["adaptive-mhe"]["estimate_settling_s"])
        assert settle[10.0] is not None and settle[10.0] <= 3.0, settle


def test_settling_times_of_a_made_up_trace():
    # hand-made errors, changes at 1 s and 2 s: phi 5 deg off until 0.2 s and 2.5 deg
    # off at 0.5 s (an excursion restarts the clock: settled from 0.6 s); after 1 s K is
    # 30 % off to the end of that segment (None); after 2 s always within (0.0)
    from tracopt.mpc.estimates import EstimationTrace

    t = np.round(np.arange(30) * 0.1, 10)
    phi = np.full(30, 35.0)
    K = np.full(30, 0.02)
    phi[:3] = 40.0              # 0.0-0.2 s: 5 deg off
    phi[5] = 37.5               # 0.5 s: 2.5 deg off again -> settled from 0.6 s
    K[10:20] = 0.026            # 1.0-1.9 s: +30 %
    trace = EstimationTrace(("friction_angle", "shear_deformation_modulus"), t,
                            np.c_[phi, K], None, None, np.c_[np.full(30, 35.0),
                                                             np.full(30, 0.02)],
                            None, None, None, None, None, np.ones(30, bool),
                            (0.0, 1.0, 2.0))
    out = trace.settling_times()
    assert out[0] == [0.0, pytest.approx(0.6)]
    assert out[1] == [1.0, None]
    assert out[2] == [2.0, 0.0]
    assert trace.final_error() == {"friction_angle": 0.0, "shear_deformation_modulus": 0.0}
