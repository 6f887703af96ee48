"""Closed-loop simulation: a controller against a plant of higher fidelity.

The plant (:func:`tracopt.mpc.dynamics.plant_step_function`) integrates the same
equations as the prediction model with the accurate default quadrature, the general
(driving and braking) force model, and ``plant_substeps`` RK4 steps per control
interval (the prediction model: one RK4 step, the cheap quadrature). Optionally its
soil differs from the controller's by a ``mismatch`` (parameter overrides), and the
soil changes at given times (both plant and controller see the new soil at once when
``informed``, else only the plant).

Each step: measure x (exactly, or with the scenario's sensor ``noise``: y = x +
noise, the same seeded sequence for every controller), ask the controller for u
(timed with ``time.perf_counter``), apply u for dt. A controller's failed solve is
counted; the controller itself applies its documented fallback input (see
:class:`tracopt.mpc.nmpc.StepResult`), the simulation never stops on it. A controller
with ``knows_plant_soil`` (:class:`tracopt.mpc.adaptive.Oracle`) is given the plant's
soil and its limit instead of the scenario's; the estimates of an adaptive controller
(:class:`tracopt.mpc.adaptive.AdaptiveMPC`) are recorded with the truth
(:class:`EstimationTrace`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cache

import numpy as np

from ..common import validation as val
from ..common.errors import InputError
from ..limits.result import MAX_RATIO, TractiveLimitError
from ..limits.tractive import tractive_limit
from ..model.soil import Soil
from .dynamics import plant_step_function, rest_sinkage, state_slip
from .estimates import EstimationTrace
from .ocp import OCPSettings


@dataclass(frozen=True)
class Scenario:
    """A closed-loop run.

    Parameters
    ----------
    soil : Soil
        Soil at t = 0 (the controller's model soil).
    duration : float [s]
    speed_reference : float [m/s]
    external_force : tuple of (time [s], force [N])
        Piecewise-constant rail force F_ext from each time on; the first at t = 0.
    soil_changes : tuple of (time [s], Soil)
        Soil from that time on.
    initial_speed : float [m/s]
    initial_slip : float [-]
        Sets omega0 = v0 / (r (1 - s0)); h0 is the rest sinkage at s0.
    plant_substeps : int
        RK4 steps of the plant per control interval.
    mismatch : tuple of (parameter, value)
        Soil parameters of the plant that differ from the controller's (applied to
        every soil of the run).
    informed : bool
        Whether the controller learns of a soil change.
    stuck_speed : float [m/s]
        The run ends "stuck" if the final speed is below it.
    noise : (float, float, float)
        Sensor noise, standard deviations of the measured speed and angular speed
        (relative: a fraction of the true value) and sinkage (absolute [m]); zero:
        exact measurements.
    seed : int
        Seed of the noise (the same sequence for every controller).

    Examples
    --------
    >>> import tracopt
    >>> sc = Scenario(tracopt.soils.get("lunar"), duration=3.0,
    ...               external_force=((0.0, 0.5), (1.0, 3.0)))
    >>> sc.force_at(0.5), sc.force_at(1.0)
    (0.5, 3.0)
    """

    soil: Soil
    duration: float = 10.0
    speed_reference: float = 0.1
    external_force: tuple = ((0.0, 0.0),)
    soil_changes: tuple = ()
    initial_speed: float = 0.1
    initial_slip: float = 0.1
    plant_substeps: int = 20
    mismatch: tuple = ()
    informed: bool = True
    stuck_speed: float = 0.01
    noise: tuple = (0.0, 0.0, 0.0)
    seed: int = 0

    def __post_init__(self):
        if not isinstance(self.soil, Soil):
            raise InputError(  # noqa: TRY004 (the house rule: bad input is a ValueError)
                f"soil must be a tracopt.Soil, got {type(self.soil).__name__}")
        val.positive("duration", self.duration, " s")
        val.nonnegative("speed_reference", self.speed_reference, " m/s")
        val.nonnegative("initial_speed", self.initial_speed, " m/s")
        val.open_interval("initial_slip", self.initial_slip, -1.0, 1.0)
        if not self.external_force or self.external_force[0][0] != 0.0:
            raise InputError("external_force must start with a (0, force) entry, got "
                             f"{self.external_force!r}")
        for t, f in self.external_force:
            val.nonnegative("external_force time", t, " s")
            val.real("external_force", f)
        for t, s in self.soil_changes:
            val.nonnegative("soil change time", t, " s")
            if not isinstance(s, Soil):
                raise InputError(  # noqa: TRY004
                    f"soil_changes must hold tracopt.Soil, got {type(s).__name__}")
        if isinstance(self.plant_substeps, bool) or not isinstance(self.plant_substeps, int) \
                or self.plant_substeps < 1:
            raise InputError(f"plant_substeps must be an integer >= 1, got {self.plant_substeps!r}")
        noise = tuple(self.noise)
        if len(noise) != 3:
            raise InputError(f"noise must be (speed, angular_speed, sinkage) standard "
                             f"deviations, got {self.noise!r}")
        object.__setattr__(self, "noise", tuple(
            val.nonnegative(f"noise of {k}", x)
            for k, x in zip(("speed", "angular_speed", "sinkage"), noise)))
        if isinstance(self.seed, bool) or not isinstance(self.seed, int):
            raise InputError(f"seed must be an integer, got {self.seed!r}")

    def force_at(self, t: float) -> float:
        """F_ext [N] at time ``t`` [s] (the last entry that has started)."""
        return float([f for s, f in self.external_force if s <= t + 1e-12][-1])

    def soil_at(self, t: float) -> Soil:
        """The (controller's) soil at time ``t`` [s]: the last soil change that has started."""
        soil = self.soil
        for s, new in self.soil_changes:
            if s <= t + 1e-12:
                soil = new
        return soil

    def plant_soil(self, soil: Soil) -> Soil:
        """The plant's version of ``soil``: with the :attr:`mismatch` overrides."""
        return soil.replace(**dict(self.mismatch)) if self.mismatch else soil

    def change_times(self) -> tuple:
        """Times [s] from which the plant's soil is new: 0 and each soil change."""
        return (0.0, *sorted(t for t, _ in self.soil_changes if t > 0.0))

    def measure(self, x, rng) -> np.ndarray:
        """A measurement of the state x with the scenario's :attr:`noise` (``rng``: numpy)."""
        rel_v, rel_w, sd_h = self.noise
        e = rng.standard_normal(3)
        return np.array([x[0] * (1.0 + rel_v * e[0]), x[1] * (1.0 + rel_w * e[1]),
                         x[2] + sd_h * e[2]])


@cache
def sinkage_limit(wheel, soil: Soil) -> float:
    """Tractive limit h/r over slips [0, 1] of this wheel and soil, computed once.

    :func:`tracopt.tractive_limit` (over-interval definition); raises its
    TractiveLimitError where no limit exists.

    Examples
    --------
    Not run here (compiles the force model on first use):

    >>> import tracopt
    >>> round(sinkage_limit(tracopt.Wheel(0.1, 0.1), tracopt.soils.get("lunar")), 4)
    ... # doctest: +SKIP
    0.5651
    """
    return float(tractive_limit(wheel, soil, slip=(0.0, 1.0)).sinkage_ratio)


@cache
def sinkage_bound_limit(wheel, soil: Soil) -> float:
    """:func:`sinkage_limit`, with a value for soils without a limit.

    "no-limit" (the wheel still pulls at h/r = 0.995): 0.995
    (:data:`tracopt.limits.result.MAX_RATIO`, the deepest sinkage the model is
    evaluated at); "no-traction" (it never pulls): 0. Other failures raise.

    Examples
    --------
    Not run here (compiles the force model on first use): lunar soil with phi 10 deg
    higher and K halved still pulls at h/r = 0.995.

    >>> import tracopt
    >>> soil = tracopt.soils.get("lunar").replace(friction_angle=45.0,
    ...                                           shear_deformation_modulus=0.0089)
    >>> sinkage_bound_limit(tracopt.Wheel(0.1, 0.1), soil)  # doctest: +SKIP
    0.995
    """
    try:
        return sinkage_limit(wheel, soil)
    except TractiveLimitError as exc:
        if exc.status == "no-limit":
            return MAX_RATIO
        if exc.status == "no-traction":
            return 0.0
        raise


@dataclass(frozen=True)
class ClosedLoopResult:
    """Trajectories and metrics of one closed-loop run (arrays over the steps).

    Attributes
    ----------
    controller : str
    time : ndarray [s]
        Step start times, plus the final time (states have one more entry than inputs).
    speed, angular_speed, sinkage_ratio, slip : ndarray
        v [m/s], omega [rad/s], h/r [-], s [-] at ``time``.
    torque : ndarray [N m]
        Input applied in each step.
    limit, bound : ndarray [-]
        Tractive limit h/r of the plant soil, and the controller's (1 - margin) limit.
    external_force : ndarray [N]
    solve_time : ndarray [s]
        Per-step controller time.
    failures : int
        Failed solves (fallback applied).
    statuses : tuple of str
    stuck_speed : float [m/s]
    true_limit : ndarray [-]
        Tractive limit of the plant's soil at the end of each step (the soil under
        the wheel when h/r is measured); empty for results built without it.
    estimation : EstimationTrace or None
        The estimates of an adaptive controller.
    """

    controller: str
    time: np.ndarray
    speed: np.ndarray
    angular_speed: np.ndarray
    sinkage_ratio: np.ndarray
    slip: np.ndarray
    torque: np.ndarray
    limit: np.ndarray
    bound: np.ndarray
    external_force: np.ndarray
    solve_time: np.ndarray
    failures: int
    statuses: tuple = field(repr=False)
    stuck_speed: float = 0.01
    true_limit: np.ndarray = field(default_factory=lambda: np.zeros(0), repr=False)
    estimation: EstimationTrace | None = field(default=None, repr=False)

    @property
    def stuck(self) -> bool:
        """v -> 0: the final speed is below ``stuck_speed``."""
        return bool(self.speed[-1] < self.stuck_speed)

    @property
    def limit_violations(self) -> int:
        """Steps whose final h/r exceeds the tractive limit of the plant's soil."""
        return int(np.sum(self.sinkage_ratio[1:] > self.limit))

    @property
    def true_limit_violations(self) -> int:
        """Steps whose final h/r exceeds the limit of the true soil at that time.

        :attr:`limit_violations` compares with the plant soil's limit at the start of
        each step; the two differ only at steps that end after a soil change.
        """
        return int(np.sum(self.sinkage_ratio[1:] > self.true_limit))

    @property
    def distance(self) -> float:
        """Distance travelled [m] (trapezoidal rule on v)."""
        return float(np.trapezoid(self.speed, self.time))

    def metrics(self) -> dict:
        """The JSON summary of ``tracopt run`` for this controller."""
        ms = self.solve_time * 1e3
        out = {"stuck": self.stuck, "max_sinkage_ratio": float(self.sinkage_ratio.max()),
               "sinkage_ratio_limit": float(self.limit.min()),
               "limit_violations": self.limit_violations,
               "true_limit_violations": self.true_limit_violations, "distance": self.distance,
               "solve_time_ms": {"median": float(np.median(ms)), "max": float(ms.max())},
               "failures": int(self.failures)}
        if self.estimation is not None:
            out.update(self.estimation.metrics())
        return out


def initial_state(settings: OCPSettings, scenario: Scenario) -> np.ndarray:
    """The state x(0) = (v0, omega0, h0) of a closed-loop run.

    omega0 = v0 / (r (1 - s0)) from the scenario's initial speed v0 and slip s0; h0 is
    the rest sinkage at s0 of the model's sinkage relation
    (:class:`tracopt.mpc.dynamics.WheelDynamics`): h0 + c3 max(s0, 0) (Eq. 9 in [1]
    of :mod:`tracopt.mpc.dynamics`) for ``sinkage_model="slip"``, the load-balance
    sinkage Fz(h0, s0) = W of the plant's soil at t = 0 (mismatch included,
    :func:`tracopt.sinkage_for_load`) for ``sinkage_model="load"``.

    Parameters
    ----------
    settings : OCPSettings
        Its ``dynamics`` give r, the sinkage model and its parameters.
    scenario : Scenario

    Returns
    -------
    ndarray (nx,)
        v [m/s], omega [rad/s], h [m].

    Examples
    --------
    >>> import tracopt
    >>> sc = Scenario(tracopt.soils.get("lunar"), initial_speed=0.1, initial_slip=0.2)
    >>> initial_state(OCPSettings(), sc).round(6).tolist()  # h0 = 0.01 + 0.07 * 0.2
    [0.1, 1.25, 0.024]
    """
    dyn = settings.dynamics
    v0, s0 = scenario.initial_speed, scenario.initial_slip
    w0 = v0 / (dyn.radius * (1.0 - s0))
    if dyn.sinkage_model == "load":
        from ..numeric.loadbalance import sinkage_for_load

        h0 = float(sinkage_for_load(dyn.wheel, scenario.plant_soil(scenario.soil), dyn.load, s0))
    else:
        h0 = float(rest_sinkage(dyn, s0))
    return np.array([v0, w0, h0])


def initial_torque(settings: OCPSettings, scenario: Scenario) -> float:
    """The input u_prev of a run's first step [N m]: what holds the initial spin.

    The resisting torque T of the plant's soil at :func:`initial_state`, clipped to the
    torque bounds.
    """
    from ..numeric.forces import wheel_forces

    dyn = settings.dynamics
    x = initial_state(settings, scenario)
    s0 = state_slip(dyn, [x])[0]
    torque = wheel_forces(dyn.wheel, scenario.plant_soil(scenario.soil), x[2], s0).torque
    return float(np.clip(torque, settings.torque_min, settings.torque_max))


def simulate(controller, scenario: Scenario, *, progress=None) -> ClosedLoopResult:
    """Run ``controller`` in closed loop on ``scenario``.

    Parameters
    ----------
    controller
        An object with ``settings`` (OCPSettings), ``name``, ``reset()`` and
        ``step(x, u_prev, v_ref, f_ext, soil, bound) -> StepResult``.
    scenario : Scenario
    progress : callable, optional
        Called with the fraction done after each step.

    Returns
    -------
    ClosedLoopResult

    Raises
    ------
    RuntimeError
        If the plant's state becomes non-finite (a bug of the model: the plant never
        leaves its regularised, finite domain).

    Examples
    --------
    Not run here (compiles the plant's force model on first use): a constant 12 N m
    digs the wheel in on lunar soil (the stuck-risk scenario of docs/mpc.md).

    >>> import tracopt
    >>> from tracopt.mpc import ConstantTorque, OCPSettings
    >>> sc = Scenario(tracopt.soils.get("lunar"), duration=8.0,
    ...               external_force=((0.0, 3.0),), initial_slip=0.2)
    >>> run = simulate(ConstantTorque(OCPSettings(), 12.0), sc)  # doctest: +SKIP
    >>> run.stuck, run.limit_violations > 0  # doctest: +SKIP
    (True, True)
    """
    st = controller.settings
    dyn = st.dynamics
    plant = plant_step_function(dyn, st.dt, scenario.plant_substeps)
    n = round(scenario.duration / st.dt)
    x = initial_state(st, scenario)
    controller.reset()
    xs = [x]
    us, lims, bounds, forces, times, statuses = [], [], [], [], [], []
    failures = 0
    u = initial_torque(st, scenario)
    rng = np.random.default_rng(scenario.seed)
    oracle = bool(getattr(controller, "knows_plant_soil", False))
    true_lims, records = [], []
    for k in range(n):
        t = k * st.dt
        true_soil = scenario.soil_at(t)
        plant_soil = scenario.plant_soil(true_soil)
        model_soil = plant_soil if oracle else (true_soil if scenario.informed else scenario.soil)
        model_limit = sinkage_bound_limit(dyn.wheel, model_soil)
        if model_limit == 0.0:  # "no-traction": there is no sinkage bound to keep
            raise TractiveLimitError(
                f"no tractive limit: the wheel (r={dyn.wheel.radius:g} m, "
                f"b={dyn.wheel.width:g} m) pulls at no sinkage and slip in [0, 1] on the "
                f"controller's soil {model_soil.name or ''} at t = {t:g} s, so the MPC has "
                f"no sinkage bound", "no-traction")
        bound = (1.0 - st.margin) * model_limit
        f_ext = scenario.force_at(t)
        y = scenario.measure(x, rng) if any(scenario.noise) else x
        res = controller.step(y, u, scenario.speed_reference, f_ext, model_soil, bound)
        if not res.success:
            failures += 1
        u = float(res.torque)
        x = np.asarray(plant(x, u, f_ext, plant_soil.parameter_vector())).ravel()
        if not np.all(np.isfinite(x)):
            raise RuntimeError(f"the plant state became non-finite at t = {t:g} s: {x}")
        xs.append(x)
        us.append(u)
        lims.append(sinkage_bound_limit(dyn.wheel, plant_soil))
        true_lims.append(sinkage_bound_limit(
            dyn.wheel, scenario.plant_soil(scenario.soil_at((k + 1) * st.dt))))
        estimate = getattr(res, "estimate", None)
        if estimate is not None:
            records.append((t, plant_soil, res))
            bound = res.limit.bound
        bounds.append(bound)
        forces.append(f_ext)
        times.append(res.solve_time)
        statuses.append(res.status)
        if progress is not None:
            progress((k + 1) / n)
    X = np.array(xs)
    trace = _trace(records, scenario) if records else None
    return ClosedLoopResult(
        controller.name, np.arange(n + 1) * st.dt, X[:, 0], X[:, 1], X[:, 2] / dyn.radius,
        state_slip(dyn, X), np.array(us), np.array(lims), np.array(bounds), np.array(forces),
        np.array(times), failures, tuple(statuses), scenario.stuck_speed, np.array(true_lims),
        trace)


def _trace(records, scenario: Scenario) -> EstimationTrace:
    """The :class:`EstimationTrace` of (time, plant soil, AdaptiveStepResult) records."""
    names = records[0][2].estimate.parameters
    bands = [r.estimate.band(2.0) for _, _, r in records]
    return EstimationTrace(
        names, np.array([t for t, _, _ in records]),
        np.array([r.estimate.values() for _, _, r in records]),
        np.array([b[0] for b in bands]), np.array([b[1] for b in bands]),
        np.array([[getattr(soil, n) for n in names] for _, soil, _ in records]),
        np.array([r.estimate.state for _, _, r in records]),
        np.array([r.limit.limit for _, _, r in records]),
        np.array([r.limit.worst for _, _, r in records]),
        np.array([r.limit.bound for _, _, r in records]),
        np.array([r.estimator_time for _, _, r in records]),
        np.array([r.estimate.success for _, _, r in records]), scenario.change_times())
