"""Result records of a wheel design: the optimum, its operating points, the checks."""

from __future__ import annotations

from dataclasses import dataclass, field


@dataclass(frozen=True)
class OperatingPoint:
    """The optimal wheel on one soil.

    Attributes
    ----------
    soil : str
        The soil's name.
    slip : float [-]
        Operating slip s.
    sinkage : float [m]
        h with Fz(h, s) = W.
    sinkage_ratio : float [-]
        h/r.
    drawbar_pull, vertical_force : float [N]
    torque : float [N m]
    power : float or None [W]
        T v / (r (1 - s)) at the spec's speed (None without a speed).
    limit_ratio, limit_slip : float [-]
        The NLP's point (h_lim/r, s_lim) with DP >= 0 that bounds the tractive limit
        from below (docs/design.md); where the limit constraint is active it is the limit.
    """

    soil: str
    slip: float
    sinkage: float
    sinkage_ratio: float
    drawbar_pull: float
    vertical_force: float
    torque: float
    power: float | None
    limit_ratio: float
    limit_slip: float

    def as_dict(self) -> dict:
        return dict(self.__dict__)


@dataclass(frozen=True)
class DesignResult:
    """The outcome of a design NLP.

    Attributes
    ----------
    status : str
        "optimal" (IPOPT converged and every post-check passed), "infeasible" (a
        requirement cannot be met: see ``infeasible`` and ``message``),
        "solver-failed" (IPOPT failed from every start, no requirement shown
        impossible) or "check-failed" (IPOPT converged but a post-check against the
        numeric model failed: see ``checks``). Only "optimal" has numbers.
    message : str
        One line: the optimum, or what cannot be met and the best that can.
    objective : str
        "mass", "torque" or "power".
    value : float or None
        The optimal objective [kg, N m or W] (worst case over soils for torque/power).
    radius, width, mass : float or None [m, m, kg]
    points : tuple of OperatingPoint
        One per soil.
    active_constraints : tuple of str
        Constraints at their bound at the optimum (soil name in brackets when there are
        several soils): "drawbar_pull", "torque_max", "power_max", "tractive_limit",
        "mass_max", "radius_min", "radius_max", "width_min", "width_max", "slip_min",
        "slip_max".
    multipliers : dict
        For each active constraint, d(optimal objective)/d(its bound), in objective
        units per unit of the bound (per N of required drawbar pull, per N m of
        torque_max, per m of a radius bound, per unit of the limit margin, ...).
    sensitivities : dict
        d(optimal objective)/d(parameter) from the parameter multipliers: "load" (per
        N), "density", "rim_thickness", "side_thickness", and "soil" {soil name:
        {parameter: value}} per unit of each Soil field (friction_angle per degree).
    checks : dict
        Post-checks against the numeric model, per soil: the sinkage of
        :func:`tracopt.sinkage_for_load` at the optimal slip, the forces of
        :func:`tracopt.wheel_forces`, the certified :func:`tracopt.tractive_limit` and
        the margin achieved.
    infeasible : tuple of str
        Requirements that cannot be met (status "infeasible").
    solver : dict
        IPOPT statistics: return status, iterations, starts, successes, times [s].
    """

    status: str
    message: str
    objective: str
    value: float | None = None
    radius: float | None = None
    width: float | None = None
    mass: float | None = None
    points: tuple = ()
    active_constraints: tuple = ()
    multipliers: dict = field(default_factory=dict)
    sensitivities: dict = field(default_factory=dict)
    checks: dict = field(default_factory=dict)
    infeasible: tuple = ()
    solver: dict = field(default_factory=dict, compare=False)
    # the primal-dual solution, for warm starts (tracopt.design.pareto)
    x: tuple = field(default=(), compare=False, repr=False)
    lam_x: tuple = field(default=(), compare=False, repr=False)
    lam_g: tuple = field(default=(), compare=False, repr=False)

    @property
    def ok(self) -> bool:
        return self.status == "optimal"

    @property
    def optimum(self) -> dict | None:
        """The optimum as a JSON-ready dict (first soil's operating point), or None."""
        if not self.ok:
            return None
        pt = self.points[0]
        d = {"radius": self.radius, "width": self.width, "slip": pt.slip,
             "sinkage": pt.sinkage, "mass": self.mass, "drawbar_pull": pt.drawbar_pull,
             "torque": pt.torque}
        if pt.power is not None:
            d["power"] = pt.power
        if len(self.points) > 1:
            d["soils"] = {p.soil: p.as_dict() for p in self.points}
        return d

    def as_dict(self) -> dict:
        """Status, optimum, active constraints, multipliers, sensitivities, checks."""
        return {"status": self.status, "message": self.message, "objective": self.objective,
                "value": self.value, "optimum": self.optimum,
                "active_constraints": list(self.active_constraints),
                "multipliers": self.multipliers, "sensitivities": self.sensitivities,
                "infeasible": list(self.infeasible), "checks": self.checks,
                "points": [p.as_dict() for p in self.points],
                "solver": {k: v for k, v in self.solver.items() if k != "starts_detail"}}
