"""The ``mpc`` problem kind of ``tracopt run``: closed-loop scenarios of the MPC.

Sections (all required, each may be empty to take the defaults):

* ``[wheel]`` radius, width; ``[soil]`` as for every kind (the controller's soil);
* ``[dynamics]`` mass, inertia, sinkage_model, zero_slip_sinkage, slip_sinkage, load,
  sinkage_time (see :class:`tracopt.mpc.dynamics.WheelDynamics`);
* ``[controller]`` horizon, dt, margin, slip_max, torque_max, torque_rate,
  speed_weight, prediction_forces ("quadrature", the default, or "table": see
  :class:`tracopt.mpc.ocp.OCPSettings`; "table" serves rti and rti-c only),
  baseline_torque, pi_slip, pi_gain, pi_integral_gain, controllers (a list from
  baseline, pi, nmpc, rti, rti-c; default the first four; rti-c is the exported C
  controller, :class:`tracopt.mpc.ccontroller.CController`, built with the system's C
  compiler and make), rti_qp_backend ("osqp", the default, or "qpsolvers": the QP back
  end of the RTI, see :class:`tracopt.mpc.rti.RTI`);
* ``[scenario]`` duration, speed_reference, external_force (a number, or a list of
  [time, force] pairs), soil_change ({time, name} of a built-in soil), initial_speed,
  initial_slip, plant_substeps, mismatch ({parameter = value} of the plant soil),
  informed, stuck_speed.

``--json`` prints ``{"controllers": {NAME: metrics}}`` (see
:meth:`tracopt.mpc.simulate.ClosedLoopResult.metrics`); the entry of rti-c has also
``c_step_us`` ({"median", "max"}: the step time measured in C, microseconds).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from ...model.soil import SOIL_PARAMETERS
from ...model.wheel import Wheel
from ..checks import SoilSpec, parse_soil, parse_wheel
from ..problems import Problem, Solved, Work

SECTIONS = ("wheel", "soil", "dynamics", "controller", "scenario")
FORMATS = ("png", "csv")
CONTROLLERS = ("baseline", "pi", "nmpc", "rti", "rti-c")
#: The controllers of a problem that names none.
DEFAULT_CONTROLLERS = ("baseline", "pi", "nmpc", "rti")

_DYNAMICS = ("mass", "inertia", "sinkage_model", "zero_slip_sinkage", "slip_sinkage", "load",
             "sinkage_time")
_OCP = ("horizon", "dt", "margin", "slip_max", "torque_max", "torque_rate", "speed_weight")
_OCP_TEXT = ("prediction_forces",)
_CONTROLLER = _OCP + _OCP_TEXT + ("baseline_torque", "pi_slip", "pi_gain", "pi_integral_gain",
                      "controllers", "rti_qp_backend")
_SCENARIO = ("duration", "speed_reference", "external_force", "soil_change", "initial_speed",
             "initial_slip", "plant_substeps", "mismatch", "informed", "stuck_speed")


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
    settings = err.api("[controller]", OCPSettings, dynamics=dyn, **ocp_kw)
    names = con.get("controllers", list(DEFAULT_CONTROLLERS))
    if not isinstance(names, list) or not names or any(n not in CONTROLLERS for n in names):
        err.fail(f"[controller] controllers must be a non-empty list from "
                 f"{', '.join(CONTROLLERS)}, got {names!r}")
    if settings.prediction_forces != "quadrature" and "nmpc" in names:
        err.fail(f"[controller] prediction_forces = {settings.prediction_forces!r} serves rti "
                 f"and rti-c only: remove nmpc from controllers")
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
        change = sc["soil_change"]
        if not isinstance(change, dict):
            err.fail(f"[scenario] soil_change must be a table {{time, name}}, got {change!r}")
        err.keys(change, "[scenario] soil_change", ("time", "name"), ("time", "name"))
        new = parse_soil(err, {"name": change["name"]}).soil
        kw["soil_changes"] = ((err.number(change["time"], "[scenario] soil_change time"), new),)
    if "mismatch" in sc:
        mm = sc["mismatch"]
        if not isinstance(mm, dict):
            err.fail(f"[scenario] mismatch must be a table {{parameter = value}}, got {mm!r}")
        err.keys(mm, "[scenario] mismatch", SOIL_PARAMETERS)
        kw["mismatch"] = tuple((k, err.number(v, f"[scenario] mismatch {k}"))
                               for k, v in mm.items())
        err.api("[scenario] mismatch", soil.soil.replace, **dict(kw["mismatch"]))
    scenario = err.api("[scenario]", Scenario, soil=soil.soil, **kw)
    if round(scenario.duration / settings.dt) < 1:  # no control step at all
        err.fail(f"[scenario] duration must be at least one control period ([controller] "
                 f"dt = {settings.dt:g} s), got {scenario.duration:g} s")
    return MPCProblem(**common, wheel=wheel, soil=soil, settings=settings, scenario=scenario,
                      controllers=tuple(dict.fromkeys(names)), baseline_torque=baseline_torque,
                      pi=pi, rti_qp_backend=backend)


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
    from ...mpc.baselines import ConstantTorque, SlipPI
    from ...mpc.ccontroller import CController
    from ...mpc.nmpc import NMPC
    from ...mpc.rti import RTI

    st = problem.settings
    make = {"baseline": lambda: ConstantTorque(st, problem.baseline_torque),
            "pi": lambda: SlipPI(st, problem.pi[0], problem.pi[1], problem.pi[2]),
            "nmpc": lambda: NMPC(st), "rti": lambda: RTI(st, qp_backend=problem.rti_qp_backend),
            "rti-c": lambda: CController(st)}
    return [make[name]() for name in problem.controllers]


def solve(problem: MPCProblem, progress) -> Solved:
    """Simulate the scenario with each controller; the metrics, the figure and the CSV."""
    from ...common.io import atomic_savefig, atomic_write_text, csv_text
    from ...mpc.figures import closed_loop_figure
    from ...mpc.simulate import simulate

    controllers = build_controllers(problem)
    runs = [simulate(c, problem.scenario) for c in controllers]
    metrics = {r.controller: r.metrics() for r in runs}
    c_times = {c.name: np.asarray(c.c_step_us) for c in controllers if hasattr(c, "c_step_us")}
    for name, us in c_times.items():  # the C controller's step, timed in C
        metrics[name]["c_step_us"] = {"median": float(np.median(us)), "max": float(us.max())}
    results = {"controllers": metrics}
    head = (f"  {'controller':<10} {'stuck':>5} {'max h/r':>8} {'limit':>7} {'viol.':>5} "
            f"{'dist. m':>8} {'median ms':>9} {'max ms':>8} {'fail':>4}")
    lines = [head]
    for name, m in metrics.items():
        t = m["solve_time_ms"]
        lines.append(f"  {name:<10} {m['stuck']!s:>5} {m['max_sinkage_ratio']:8.4f} "
                     f"{m['sinkage_ratio_limit']:7.4f} {m['limit_violations']:5d} "
                     f"{m['distance']:8.3f} {t['median']:9.3f} {t['max']:8.3f} "
                     f"{m['failures']:4d}")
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
    files = []
    if "png" in problem.output.formats:
        fig = closed_loop_figure(runs, problem.title)
        files.append(("closed_loop.png", lambda path: atomic_savefig(fig, path, dpi=100)))
    if "csv" in problem.output.formats:
        text = csv_text(["controller", "time", "speed", "angular_speed", "slip", "sinkage_ratio",
                          "torque", "limit"],
                         [[r.controller, *(float(v[k]) for v in (r.time, r.speed, r.angular_speed,
                                                                  r.slip, r.sinkage_ratio,
                                                                  r.torque, r.limit))]
                          for r in runs for k in range(r.time.size - 1)])
        files.append(("closed_loop.csv", lambda path: atomic_write_text(path, text)))
    return Solved(runs, inputs, results, lines, files)
