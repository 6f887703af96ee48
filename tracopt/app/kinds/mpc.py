"""The ``mpc`` problem kind of ``tracopt run``: closed-loop scenarios of the MPC.

Sections (all required, each may be empty to take the defaults):

* ``[wheel]`` radius, width; ``[soil]`` as for every kind (the controller's soil);
* ``[dynamics]`` mass, inertia, sinkage_model, zero_slip_sinkage, slip_sinkage, load,
  sinkage_time (see :class:`tracopt.mpc.dynamics.WheelDynamics`);
* ``[controller]`` horizon, dt, margin, slip_max, torque_max, torque_rate,
  speed_weight, prediction_forces ("quadrature", the default, or "table": see
  :class:`tracopt.mpc.ocp.OCPSettings`; "table" serves rti and rti-c only), substeps
  (RK4 steps of the prediction per interval, default 1), slip_smoothing (delta of the
  smooth max(s, 0) of the prediction, default 0; > 0 serves the IPOPT controllers
  only: firm soils, docs/mpc.md),
  baseline_torque, pi_slip, pi_gain, pi_integral_gain, controllers (a list from
  baseline, pi, nmpc, rti, rti-c, oracle, adaptive-mhe, adaptive-ekf; default the
  first four; rti-c is the exported C controller,
  :class:`tracopt.mpc.ccontroller.CController`, built with the system's C compiler and
  make), rti_qp_backend ("osqp", the default, or "qpsolvers": the QP back end of the
  RTI, see :class:`tracopt.mpc.rti.RTI`);
* ``[controller.estimator]`` (optional; the adaptive controllers, see
  :class:`tracopt.mpc.augmented.EstimatorSettings`): parameters (list of soil
  parameter names), horizon, iterations, bounds ({name = [lower, upper]}, public
  units), prior_std and random_walk ({name = value}, coordinates),
  measurement_noise, process_noise, initial_state_std ({speed, angular_speed,
  sinkage}), uncertainty_factor, change_threshold (the MHE's test for a soil
  change; ``inf`` turns it off), limit_points ({axis = grid points} of the
  interpolated limit, :mod:`tracopt.mpc.interpolated_limit`);
  ``[controller.estimator.mhe]`` and ``[controller.estimator.ekf]`` (optional): the
  keys of ``[controller.estimator]`` but parameters, bounds and limit_points (shared:
  the interpolated limit is one), for that estimator only (tables such as
  random_walk merged entry by entry with the shared ones);
* ``[scenario]`` duration, speed_reference, external_force (a number, or a list of
  [time, force] pairs), soil_change ({time, name} of a built-in soil, or a list of
  them), initial_speed, initial_slip, plant_substeps, mismatch ({parameter = value}
  of the plant soil), informed, stuck_speed, noise ({speed, angular_speed, sinkage}:
  sensor noise, speeds relative, sinkage in m), seed.

``--json`` prints ``{"controllers": {NAME: metrics}}`` (see
:meth:`tracopt.mpc.simulate.ClosedLoopResult.metrics`); the entry of rti-c has also
``c_step_us`` ({"median", "max"}: the step time measured in C, microseconds).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from ...model.soil import SOIL_PARAMETERS
from ...model.wheel import Wheel
from ..checks import SoilSpec, parse_soil, parse_wheel
from ..problems import Problem, Solved, Work

SECTIONS = ("wheel", "soil", "dynamics", "controller", "scenario")
FORMATS = ("png", "csv")
CONTROLLERS = ("baseline", "pi", "nmpc", "rti", "rti-c", "oracle", "adaptive-mhe",
               "adaptive-ekf")
#: The controllers of a problem that names none.
DEFAULT_CONTROLLERS = ("baseline", "pi", "nmpc", "rti")
#: Controllers that need the estimator's settings and the interpolated limit.
ADAPTIVE = ("adaptive-mhe", "adaptive-ekf")

_DYNAMICS = ("mass", "inertia", "sinkage_model", "zero_slip_sinkage", "slip_sinkage", "load",
             "sinkage_time")
_OCP = ("horizon", "dt", "margin", "slip_max", "torque_max", "torque_rate", "speed_weight",
        "slip_smoothing")
_OCP_TEXT = ("prediction_forces",)
_CONTROLLER = _OCP + _OCP_TEXT + ("substeps", "baseline_torque", "pi_slip", "pi_gain", "pi_integral_gain",
                                  "controllers", "rti_qp_backend", "estimator")
_SCENARIO = ("duration", "speed_reference", "external_force", "soil_change", "initial_speed",
             "initial_slip", "plant_substeps", "mismatch", "informed", "stuck_speed", "noise",
             "seed")
_ESTIMATOR = ("parameters", "horizon", "iterations", "bounds", "prior_std", "random_walk",
              "measurement_noise", "process_noise", "initial_state_std", "uncertainty_factor",
              "change_threshold", "limit_points")
#: Estimators that may override the shared settings ([controller.estimator.NAME]).
_ESTIMATORS = ("mhe", "ekf")
#: Keys an override may not hold: the interpolated limit is built once from them.
_SHARED = ("parameters", "bounds", "limit_points")
_SENSORS = ("speed", "angular_speed", "sinkage")


@dataclass(frozen=True)
class MPCProblem(Problem):
    """A closed-loop MPC scenario, run for each of ``controllers``."""

    wheel: Wheel
    soil: SoilSpec
    settings: object      # OCPSettings
    scenario: object      # Scenario
    controllers: tuple
    baseline_torque: float
    pi: tuple             # (slip_ref, gain, integral_gain)
    rti_qp_backend: str = "osqp"
    estimator: object = None     # EstimatorSettings
    limit_grids: tuple = ()      # ((axis, grid values), ...) of the interpolated limit
    estimators: tuple = ()       # ((name, EstimatorSettings), ...): per-estimator overrides

    def estimator_for(self, name: str):
        """The settings of estimator ``name`` ("mhe", "ekf"): its override or the shared."""
        return dict(self.estimators).get(name, self.estimator)


def parse(err, table, common) -> MPCProblem:
    """Validate the sections of an "mpc" problem (the contract: :mod:`tracopt.app.kinds`)."""
    from ...mpc.ocp import OCPSettings
    from ...mpc.simulate import Scenario

    wheel = parse_wheel(err, err.section(table, "wheel"))
    soil = parse_soil(err, err.section(table, "soil"))
    dyn_sec = err.section(table, "dynamics")
    err.keys(dyn_sec, "[dynamics]", _DYNAMICS)
    dyn_kw = {}
    for k, v in dyn_sec.items():
        if k == "sinkage_model":
            dyn_kw[k] = err.text(dyn_sec, k, "[dynamics]")
        else:
            dyn_kw[k] = err.number(v, f"[dynamics] {k}")
    from ...mpc.dynamics import WheelDynamics

    dyn = err.api("[dynamics]", WheelDynamics, wheel=wheel, **dyn_kw)
    con = err.section(table, "controller")
    err.keys(con, "[controller]", _CONTROLLER)
    ocp_kw = {k: err.number(con[k], f"[controller] {k}") for k in _OCP if k in con}
    ocp_kw.update({k: err.text(con, k, "[controller]") for k in _OCP_TEXT if k in con})
    if "horizon" in ocp_kw:
        if ocp_kw["horizon"] != int(ocp_kw["horizon"]):
            err.fail(f"[controller] horizon must be an integer >= 1, got {con['horizon']!r}")
        ocp_kw["horizon"] = int(ocp_kw["horizon"])
    if "substeps" in con:
        ocp_kw["substeps"] = err.integer(con["substeps"], "[controller] substeps")
    settings = err.api("[controller]", OCPSettings, dynamics=dyn, **ocp_kw)
    names = con.get("controllers", list(DEFAULT_CONTROLLERS))
    if not isinstance(names, list) or not names or any(n not in CONTROLLERS for n in names):
        err.fail(f"[controller] controllers must be a non-empty list from "
                 f"{', '.join(CONTROLLERS)}, got {names!r}")
    if settings.prediction_forces != "quadrature" and "nmpc" in names:
        err.fail(f"[controller] prediction_forces = {settings.prediction_forces!r} serves rti "
                 f"and rti-c only: remove nmpc from controllers")
    if settings.slip_smoothing and any(n in ("rti", "rti-c") for n in names):
        err.fail(f"[controller] slip_smoothing = {settings.slip_smoothing:g} serves the IPOPT "
                 f"controllers only (nmpc, oracle, adaptive-mhe, adaptive-ekf): remove rti "
                 f"and rti-c from controllers")
    baseline_torque = err.number(con.get("baseline_torque", settings.torque_max),
                                 "[controller] baseline_torque")
    pi = tuple(err.number(con.get(k, d), f"[controller] {k}")
               for k, d in (("pi_slip", 0.3), ("pi_gain", 5.0), ("pi_integral_gain", 10.0)))
    from ...mpc.rti import DEFAULT_QP_BACKEND, QP_BACKENDS

    backend = con.get("rti_qp_backend", DEFAULT_QP_BACKEND)
    if backend not in QP_BACKENDS:
        err.fail(f"[controller] rti_qp_backend must be one of "
                 f"{', '.join(repr(b) for b in QP_BACKENDS)}, got {backend!r}")
    sc = err.section(table, "scenario")
    err.keys(sc, "[scenario]", _SCENARIO)
    kw = {}
    for k in ("duration", "speed_reference", "initial_speed", "initial_slip", "stuck_speed"):
        if k in sc:
            kw[k] = err.number(sc[k], f"[scenario] {k}")
    if "plant_substeps" in sc:
        kw["plant_substeps"] = err.integer(sc["plant_substeps"], "[scenario] plant_substeps")
    if "informed" in sc:
        if not isinstance(sc["informed"], bool):
            err.fail(f"[scenario] informed must be true or false, got {sc['informed']!r}")
        kw["informed"] = sc["informed"]
    force = sc.get("external_force", 0.0)
    if isinstance(force, list):
        pairs = []
        for i, item in enumerate(force):
            if not isinstance(item, list) or len(item) != 2:
                err.fail(f"[scenario] external_force[{i}] must be a [time, force] pair, "
                         f"got {item!r}")
            pairs.append((err.number(item[0], f"[scenario] external_force[{i}] time"),
                          err.number(item[1], f"[scenario] external_force[{i}] force")))
        if not pairs or pairs[0][0] != 0.0:
            err.fail("[scenario] external_force must be a number or a list of [time, force] "
                     "pairs starting at time 0")
        kw["external_force"] = tuple(pairs)
    else:
        kw["external_force"] = ((0.0, err.number(force, "[scenario] external_force")),)
    if "soil_change" in sc:
        changes = sc["soil_change"]
        if isinstance(changes, dict):
            changes = [changes]
        if not isinstance(changes, list) or not changes:
            err.fail(f"[scenario] soil_change must be a table {{time, name}} or a list of "
                     f"them, got {changes!r}")
        out = []
        for change in changes:
            if not isinstance(change, dict):
                err.fail(f"[scenario] soil_change must be a table {{time, name}}, got {change!r}")
            err.keys(change, "[scenario] soil_change", ("time", "name"), ("time", "name"))
            new = parse_soil(err, {"name": change["name"]}).soil
            out.append((err.number(change["time"], "[scenario] soil_change time"), new))
        kw["soil_changes"] = tuple(sorted(out, key=lambda c: c[0]))
    if "mismatch" in sc:
        mm = sc["mismatch"]
        if not isinstance(mm, dict):
            err.fail(f"[scenario] mismatch must be a table {{parameter = value}}, got {mm!r}")
        err.keys(mm, "[scenario] mismatch", SOIL_PARAMETERS)
        kw["mismatch"] = tuple((k, err.number(v, f"[scenario] mismatch {k}"))
                               for k, v in mm.items())
        err.api("[scenario] mismatch", soil.soil.replace, **dict(kw["mismatch"]))
    if "noise" in sc:
        kw["noise"] = _sensors(err, sc["noise"], "[scenario] noise", (0.0, 0.0, 0.0))
    if "seed" in sc:
        kw["seed"] = err.integer(sc["seed"], "[scenario] seed", lo=0)
    scenario = err.api("[scenario]", Scenario, soil=soil.soil, **kw)
    if round(scenario.duration / settings.dt) < 1:  # no control step at all
        err.fail(f"[scenario] duration must be at least one control period ([controller] "
                 f"dt = {settings.dt:g} s), got {scenario.duration:g} s")
    estimator, grids, estimators = None, (), ()
    if "estimator" in con or any(name in ADAPTIVE for name in names):
        estimator, grids, estimators = _estimator(err, con.get("estimator", {}), settings,
                                                  soil.soil)
    return MPCProblem(**common, wheel=wheel, soil=soil, settings=settings, scenario=scenario,
                      controllers=tuple(dict.fromkeys(names)), baseline_torque=baseline_torque,
                      pi=pi, rti_qp_backend=backend, estimator=estimator, limit_grids=grids,
                      estimators=estimators)


def _plain(value):
    """A settings value for JSON: tuples as lists (nested)."""
    return [_plain(v) for v in value] if isinstance(value, tuple) else value


def _sensors(err, value, where: str, defaults: tuple) -> tuple:
    """A {speed, angular_speed, sinkage} table as a tuple (defaults for missing keys)."""
    if not isinstance(value, dict):
        err.fail(f"{where} must be a table {{speed, angular_speed, sinkage}}, got {value!r}")
    err.keys(value, where, _SENSORS)
    return tuple(err.number(value[k], f"{where} {k}") if k in value else d
                 for k, d in zip(_SENSORS, defaults))


def _per_parameter(err, value, where: str, names: tuple, pair: bool = False):
    """A {parameter = value} table as a tuple in ``names`` order (None: all defaults)."""
    from ...mpc.augmented import DEFAULT_BOUNDS, DEFAULT_PRIOR_STD, DEFAULT_RANDOM_WALK

    if not isinstance(value, dict):
        err.fail(f"{where} must be a table {{parameter = value}}, got {value!r}")
    err.keys(value, where, names)
    defaults = {"bounds": DEFAULT_BOUNDS, "prior_std": DEFAULT_PRIOR_STD,
                "random_walk": DEFAULT_RANDOM_WALK}[where.split()[-1]]
    out = []
    for n in names:
        if n in value:
            v = value[n]
            if pair:
                if not isinstance(v, list) or len(v) != 2:
                    err.fail(f"{where} {n} must be a [lower, upper] pair, got {v!r}")
                v = (err.number(v[0], f"{where} {n} lower"), err.number(v[1], f"{where} {n} upper"))
            else:
                v = err.number(v, f"{where} {n}")
        elif n in defaults:
            v = defaults[n]
        else:
            err.fail(f"{where} must give {n} (no default)")
        out.append(v)
    return tuple(out)


def _estimator(err, sec, settings, soil) -> tuple:
    """[controller.estimator]: (EstimatorSettings, grids of the interpolated limit,
    ((name, EstimatorSettings), ...) of the [controller.estimator.NAME] overrides)."""
    from ...mpc.interpolated_limit import AXES, DEFAULT_POINTS, default_grid

    where = "[controller.estimator]"
    if not isinstance(sec, dict):
        err.fail(f"{where} must be a table, got {sec!r}")
    err.keys(sec, where, _ESTIMATOR + _ESTIMATORS)
    shared = {k: v for k, v in sec.items() if k not in _ESTIMATORS}
    est = _estimator_settings(err, shared, where, settings)
    overrides = []
    for name in _ESTIMATORS:
        if name not in sec:
            continue
        sub, at = sec[name], f"{where[:-1]}.{name}]"
        if not isinstance(sub, dict):
            err.fail(f"{at} must be a table, got {sub!r}")
        err.keys(sub, at, tuple(k for k in _ESTIMATOR if k not in _SHARED))
        merged = {**shared, **{k: ({**shared[k], **v} if isinstance(v, dict)
                                   and isinstance(shared.get(k), dict) else v)
                               for k, v in sub.items()}}  # tables entry by entry
        overrides.append((name, _estimator_settings(err, merged, at, settings)))
    points = sec.get("limit_points", {})
    if not isinstance(points, dict):
        err.fail(f"{where} limit_points must be a table {{axis = points}}, got {points!r}")
    axes = tuple(a for a in AXES if a in est.parameters)
    err.keys(points, f"{where} limit_points", axes)
    grids = []
    for a in axes:
        k = err.integer(points.get(a, DEFAULT_POINTS[a]), f"{where} limit_points {a}", lo=4)
        lo, hi = est.bounds[est.parameters.index(a)]
        grids.append((a, tuple(float(x) for x in err.api(where, default_grid, a, lo, hi, k))))
    for a, b in zip(est.parameters, est.bounds):
        if not b[0] <= getattr(soil, a) <= b[1]:
            err.fail(f"{where} bounds of {a} ({b[0]:g}, {b[1]:g}) must contain the [soil] "
                     f"value {getattr(soil, a):g}")
    return est, tuple(grids), tuple(overrides)


def _estimator_settings(err, sec, where: str, settings):
    """The EstimatorSettings of an estimator table (shared keys merged in)."""
    from ...mpc.augmented import EstimatorSettings

    kw = {}
    names = sec.get("parameters", ["friction_angle", "shear_deformation_modulus"])
    if not isinstance(names, list) or not all(isinstance(n, str) for n in names):
        err.fail(f"{where} parameters must be a list of soil parameter names, got {names!r}")
    kw["parameters"] = names = tuple(names)
    for key in ("horizon", "iterations"):
        if key in sec:
            kw[key] = err.integer(sec[key], f"{where} {key}")
    if "uncertainty_factor" in sec:
        kw["uncertainty_factor"] = err.number(sec["uncertainty_factor"],
                                              f"{where} uncertainty_factor")
    if "change_threshold" in sec:  # inf (TOML's infinity) turns the test off
        ct = sec["change_threshold"]
        kw["change_threshold"] = (math.inf if isinstance(ct, float) and ct == math.inf
                                  else err.number(ct, f"{where} change_threshold"))
    est_defaults = EstimatorSettings.__dataclass_fields__
    for key in ("measurement_noise", "process_noise", "initial_state_std"):
        if key in sec:
            kw[key] = _sensors(err, sec[key], f"{where} {key}", est_defaults[key].default)
    for key in ("bounds", "prior_std", "random_walk"):
        if key in sec:
            kw[key] = _per_parameter(err, sec[key], f"{where} {key}", names, pair=key == "bounds")
    return err.api(where, EstimatorSettings, dynamics=settings.dynamics, dt=settings.dt, **kw)


def work(problem: MPCProblem) -> Work:
    """The size of the scenario: controllers x control steps x (horizon + plant substeps)."""
    steps = round(problem.scenario.duration / problem.settings.dt)
    per_step = problem.settings.horizon + problem.scenario.plant_substeps
    n = len(problem.controllers)
    return Work("mpc", n * steps * per_step,
                f"{n} controllers x {steps:,} control steps ([scenario] duration / "
                f"[controller] dt) x (horizon {problem.settings.horizon:,} + plant_substeps "
                f"{problem.scenario.plant_substeps:,})")


def build_controllers(problem: MPCProblem) -> list:
    """The controllers named in the problem, in its order."""
    from ...mpc.adaptive import AdaptiveMPC, Oracle
    from ...mpc.baselines import ConstantTorque, SlipPI
    from ...mpc.ccontroller import CController
    from ...mpc.ekf import ExtendedKalmanFilter
    from ...mpc.mhe import MovingHorizonEstimator
    from ...mpc.nmpc import NMPC
    from ...mpc.rti import RTI

    st = problem.settings
    nominal = problem.scenario.soil
    limit = []  # built once, on first use, for both adaptive controllers

    def adaptive(estimator):
        if not limit:
            from ...mpc.interpolated_limit import interpolated_limit

            limit.append(interpolated_limit(st.dynamics.wheel, nominal, problem.limit_grids))
        return AdaptiveMPC(st, estimator(problem.estimator_for(estimator.name), nominal),
                           limit[0])

    make = {"baseline": lambda: ConstantTorque(st, problem.baseline_torque),
            "pi": lambda: SlipPI(st, problem.pi[0], problem.pi[1], problem.pi[2]),
            "nmpc": lambda: NMPC(st), "rti": lambda: RTI(st, qp_backend=problem.rti_qp_backend),
            "rti-c": lambda: CController(st),
            "oracle": lambda: Oracle(st),
            "adaptive-mhe": lambda: adaptive(MovingHorizonEstimator),
            "adaptive-ekf": lambda: adaptive(ExtendedKalmanFilter)}
    return [make[name]() for name in problem.controllers]


def solve(problem: MPCProblem, progress) -> Solved:
    """Simulate the scenario with each controller; the metrics, the figures and the CSVs."""
    from ...common.io import atomic_savefig, atomic_write_text, csv_text
    from ...mpc.figures import closed_loop_figure, estimation_figure
    from ...mpc.simulate import simulate

    controllers = build_controllers(problem)
    runs = [simulate(c, problem.scenario) for c in controllers]
    metrics = {r.controller: r.metrics() for r in runs}
    c_times = {c.name: np.asarray(c.c_step_us) for c in controllers if hasattr(c, "c_step_us")}
    for name, us in c_times.items():  # the C controller's step, timed in C
        metrics[name]["c_step_us"] = {"median": float(np.median(us)), "max": float(us.max())}
    results = {"controllers": metrics}
    lines = _table(metrics)
    for name in c_times:
        t = metrics[name]["c_step_us"]
        lines.append(f"  {name}: step measured in C (clock_gettime): median {t['median']:.1f} us, "
                     f"max {t['max']:.1f} us")
    st, sc = problem.settings, problem.scenario
    inputs = {"wheel": dataclasses.asdict(problem.wheel), "soil": problem.soil.as_dict(),
              "horizon": st.horizon, "dt": st.dt, "margin": st.margin,
              "duration": sc.duration, "speed_reference": sc.speed_reference,
              "external_force": [list(p) for p in sc.external_force],
              "soil_changes": [[t, s.name] for t, s in sc.soil_changes],
              "mismatch": dict(sc.mismatch), "controllers": list(problem.controllers),
              "rti_qp_backend": problem.rti_qp_backend,
              "prediction_forces": st.prediction_forces}
    adaptive = [r for r in runs if r.estimation is not None]
    if adaptive:
        est = problem.estimator
        inputs.update({"noise": list(sc.noise), "seed": sc.seed,
                       "estimator": {"parameters": list(est.parameters),
                                     "horizon": est.horizon, "iterations": est.iterations,
                                     "bounds": [list(b) for b in est.bounds],
                                     "uncertainty_factor": est.uncertainty_factor}})
        for name, o in problem.estimators:  # the overrides: what differs from the shared
            inputs["estimator"][name] = {
                f.name: _plain(getattr(o, f.name)) for f in dataclasses.fields(o)
                if f.name not in ("dynamics", "quadrature")
                and getattr(o, f.name) != getattr(est, f.name)}
    files = []
    if "png" in problem.output.formats:
        fig = closed_loop_figure(runs, problem.title)
        files.append(("closed_loop.png", lambda path: atomic_savefig(fig, path, dpi=100)))
        if adaptive:
            efig = estimation_figure(adaptive, problem.title)
            files.append(("estimates.png", lambda path: atomic_savefig(efig, path, dpi=100)))
    if "csv" in problem.output.formats:
        text = csv_text(["controller", "time", "speed", "angular_speed", "slip", "sinkage_ratio",
                          "torque", "limit"],
                         [[r.controller, *(float(v[k]) for v in (r.time, r.speed, r.angular_speed,
                                                                  r.slip, r.sinkage_ratio,
                                                                  r.torque, r.limit))]
                          for r in runs for k in range(r.time.size - 1)])
        files.append(("closed_loop.csv", lambda path: atomic_write_text(path, text)))
        if adaptive:
            etext = _estimates_csv(adaptive, csv_text)
            files.append(("estimates.csv", lambda path: atomic_write_text(path, etext)))
    return Solved(runs, inputs, results, lines, files)


def _table(metrics: dict) -> list:
    """The text summary: one line a controller."""
    head = (f"  {'controller':<12} {'stuck':>5} {'max h/r':>8} {'limit':>7} {'viol.':>5} "
            f"{'true v.':>7} {'dist. m':>8} {'median ms':>9} {'max ms':>8} {'fail':>4}"
            f" {'est. ms':>8} {'phi err':>8} {'K err':>7}")
    lines = [head]
    for name, m in metrics.items():
        t = m["solve_time_ms"]
        line = (f"  {name:<12} {m['stuck']!s:>5} {m['max_sinkage_ratio']:8.4f} "
                f"{m['sinkage_ratio_limit']:7.4f} {m['limit_violations']:5d} "
                f"{m['true_limit_violations']:7d} {m['distance']:8.3f} {t['median']:9.3f} "
                f"{t['max']:8.3f} {m['failures']:4d}")
        if "estimate_error" in m:
            e = m["estimate_error"]
            line += (f" {m['estimator_time_ms']['median']:8.3f} "
                     f"{e['friction_angle']:+8.2f} {e['shear_deformation_modulus']:+7.1%}")
        lines.append(line)
    return lines


def _estimates_csv(runs, csv_text) -> str:
    """One row a step and adaptive controller: estimates, 2-sigma bands, truth, limits."""
    names = runs[0].estimation.parameters
    header = (["controller", "time"]
              + [f"{n}{suffix}" for n in names for suffix in ("", "_lower", "_upper", "_true")]
              + ["estimated_limit", "worst_limit", "bound", "true_limit", "estimator_ms",
                 "estimator_success"])
    rows = []
    for r in runs:
        e = r.estimation
        for k in range(e.time.size):
            rows.append([r.controller, float(e.time[k]),
                         *[float(a[k, j]) for j in range(len(names))
                           for a in (e.values, e.lower, e.upper, e.truth)],
                         float(e.limit[k]), float(e.worst[k]), float(e.bound[k]),
                         float(r.limit[k]), float(e.estimator_time[k] * 1e3),
                         bool(e.success[k])])
    return csv_text(header, rows)
