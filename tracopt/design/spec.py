"""What a wheel design problem asks: the objective, the requirements, the bounds.

A :class:`DesignSpec` is a frozen, validated record; the NLP of :mod:`tracopt.design.nlp`
is built from it. Units are SI throughout (N, m, kg, W); slips are dimensionless.

The wheel mass is that of a thin aluminium shell (default density 2700 kg/m^3): a rim
of thickness t_rim and two side discs of thickness t_side,

    m = rho (2 pi r b t_rim + 2 pi r^2 t_side).

Drive power at axle speed v: with slip s = 1 - v/(r omega) (Eq. 3 in [1]) the wheel
turns at omega = v / (r (1 - s)), so P = T omega = T v / (r (1 - s)).

References
----------
.. [1] K. Nagaoka, N. Mizukami, T. Kubota, "Prediction of Tractive Limitations of a
   Rigid Wheel on Loose Soil", 2012, Eq. (3).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from ..common import validation as v
from ..common.errors import InputError
from ..limits.tractive import MAX_RATIO

#: Objectives that can be minimised (drawbar pull is maximised, see pareto).
OBJECTIVES = ("mass", "torque", "power")


@dataclass(frozen=True)
class MassModel:
    """Thin-shell wheel: a rim and two side discs of one material.

    Parameters
    ----------
    density : float [kg/m^3]
        rho, > 0 (aluminium: 2700).
    rim_thickness : float [m]
        t_rim, > 0.
    side_thickness : float [m]
        t_side, >= 0 (0: an open rim).

    Examples
    --------
    >>> print(f"{MassModel().mass(0.1, 0.05):.4f} kg")  # aluminium, r = 0.1 m, b = 0.05 m
    0.3393 kg
    """

    density: float = 2700.0
    rim_thickness: float = 0.002
    side_thickness: float = 0.001

    def __post_init__(self):
        object.__setattr__(self, "density", v.positive("density", self.density, " kg/m^3"))
        object.__setattr__(self, "rim_thickness",
                           v.positive("rim_thickness", self.rim_thickness, " m"))
        object.__setattr__(self, "side_thickness",
                           v.nonnegative("side_thickness", self.side_thickness, " m"))

    def mass(self, radius, width):
        """m = rho (2 pi r b t_rim + 2 pi r^2 t_side) [kg]; numbers or CasADi symbols."""
        return self.density * 2 * math.pi * radius * (width * self.rim_thickness
                                                      + radius * self.side_thickness)


def _bounds(name: str, value, unit: str) -> tuple[float, float]:
    try:
        lo, hi = value
    except (TypeError, ValueError):
        raise InputError(f"{name} must be a (lo, hi) pair{unit}, got {value!r}") from None
    lo, hi = v.positive(f"{name} lower bound", lo, unit), v.positive(f"{name} upper bound", hi, unit)
    if not lo <= hi:
        raise InputError(f"{name} bounds must satisfy lo <= hi, got ({lo:g}, {hi:g}){unit}")
    return lo, hi


def _optional_positive(name: str, value, unit: str):
    return None if value is None else v.positive(name, value, unit)


@dataclass(frozen=True)
class DesignSpec:
    """A wheel design problem (the soils are given separately).

    Parameters
    ----------
    load : float [N]
        Wheel load W > 0; the sinkage satisfies Fz(h, s) = W (Eq. 2 in [1]).
    objective : {"mass", "torque", "power"}
        Minimised: the wheel mass [kg], the drive torque T [N m] or the drive power
        P = T v / (r (1 - s)) [W] at ``speed``; over a set of soils, the worst
        (largest) torque or power.
    radius, width : (float, float) [m]
        Bounds on r and b.
    slip_max : float [-]
        The operating slip s satisfies ``slip_min <= s <= slip_max``, 0 <= slip_min <=
        slip_max < 1 (driving).
    slip_min : float [-]
    drawbar_pull : float [N]
        Required drawbar pull, absolute part: DP >= drawbar_pull + drawbar_pull_fraction W.
    drawbar_pull_fraction : float [-]
        Required drawbar pull as a fraction of W (a slope of angle a: sin a). The
        required DP, drawbar_pull + drawbar_pull_fraction W, must be >= 0: a wheel
        allowed to pull less than nothing (DP < 0 at its slip) is past its tractive
        limit, and its "optimum" would sit at the deepest sinkage allowed.
    torque_max : float [N m], optional
        T <= torque_max.
    power_max : float [W], optional
        P <= power_max (needs ``speed``).
    mass_max : float [kg], optional
        m <= mass_max.
    speed : float [m/s], optional
        Axle speed v, needed for the power objective or ``power_max``.
    limit_margin : float [-], optional
        If given, h/r <= (1 - limit_margin) (h/r)_lim, where (h/r)_lim is the tractive
        limit of the wheel (r, b) on the soil by the definition ``limit_slip``; 0 <=
        limit_margin < 1. None: no limit constraint.
    limit_slip : float or (float, float) [-]
        The limit's definition (docs/model.md): a slip s in [0, 1] (largest h/r with
        DP(h, s) = 0), or an interval (lo, hi) in [0, 1] (smallest h/r beyond which
        DP < 0 for every slip in it; default (0, 1), the paper's definition).
    mass_model : MassModel

    Examples
    --------
    The lightest wheel that carries 50 N and pulls 15 % of it at a slip of at most 0.3:

    >>> spec = DesignSpec(load=50.0, drawbar_pull_fraction=0.15, slip_max=0.3)
    >>> spec.required_drawbar_pull, spec.radius, spec.width
    (7.5, (0.05, 0.4), (0.03, 0.3))
    >>> DesignSpec(load=50.0, objective="power")
    Traceback (most recent call last):
    ...
    tracopt.common.errors.InputError: speed [m/s] is needed for the power objective or power_max, got None
    """

    load: float
    objective: str = "mass"
    radius: tuple = (0.05, 0.4)
    width: tuple = (0.03, 0.3)
    slip_max: float = 0.3
    slip_min: float = 0.0
    drawbar_pull: float = 0.0
    drawbar_pull_fraction: float = 0.0
    torque_max: float | None = None
    power_max: float | None = None
    mass_max: float | None = None
    speed: float | None = None
    limit_margin: float | None = None
    limit_slip: object = (0.0, 1.0)
    mass_model: MassModel = MassModel()

    def __post_init__(self):
        set_ = object.__setattr__
        set_(self, "load", v.positive("load", self.load, " N"))
        if self.objective not in OBJECTIVES:
            raise InputError(f"objective must be one of {', '.join(OBJECTIVES)}, "
                             f"got {self.objective!r}")
        set_(self, "radius", _bounds("radius", self.radius, " m"))
        set_(self, "width", _bounds("width", self.width, " m"))
        s_lo, s_hi = v.real("slip_min", self.slip_min), v.real("slip_max", self.slip_max)
        if not 0.0 <= s_lo <= s_hi < 1.0:
            raise InputError(f"slips must satisfy 0 <= slip_min <= slip_max < 1, got "
                             f"slip_min={s_lo:g}, slip_max={s_hi:g}")
        set_(self, "slip_min", s_lo)
        set_(self, "slip_max", s_hi)
        set_(self, "drawbar_pull", v.real("drawbar_pull", self.drawbar_pull))
        set_(self, "drawbar_pull_fraction",
             v.real("drawbar_pull_fraction", self.drawbar_pull_fraction))
        if self.required_drawbar_pull < 0.0:
            raise InputError(
                f"the required drawbar pull drawbar_pull + drawbar_pull_fraction * load must "
                f"be >= 0 N (a wheel with DP < 0 is past its tractive limit), got "
                f"{self.drawbar_pull:g} + {self.drawbar_pull_fraction:g} * {self.load:g} = "
                f"{self.required_drawbar_pull:g} N")
        set_(self, "torque_max", _optional_positive("torque_max", self.torque_max, " N m"))
        set_(self, "power_max", _optional_positive("power_max", self.power_max, " W"))
        set_(self, "mass_max", _optional_positive("mass_max", self.mass_max, " kg"))
        set_(self, "speed", _optional_positive("speed", self.speed, " m/s"))
        if (self.objective == "power" or self.power_max is not None) and self.speed is None:
            raise InputError("speed [m/s] is needed for the power objective or power_max, "
                             "got None")
        if self.limit_margin is not None:
            m = v.real("limit_margin", self.limit_margin)
            if not 0.0 <= m < 1.0:
                raise InputError(f"limit_margin must be in [0, 1), got {m:g}")
            set_(self, "limit_margin", m)
        set_(self, "limit_slip", _limit_slip(self.limit_slip))
        if not isinstance(self.mass_model, MassModel):
            raise InputError(f"mass_model must be a MassModel, got {self.mass_model!r}")  # noqa: TRY004 (house rule: ValueError)

    @property
    def required_drawbar_pull(self) -> float:
        """DP the wheel must reach [N]: drawbar_pull + drawbar_pull_fraction * load."""
        return self.drawbar_pull + self.drawbar_pull_fraction * self.load

    def replace(self, **changes) -> DesignSpec:
        """A copy with some fields changed (validated again)."""
        import dataclasses

        return dataclasses.replace(self, **changes)

    def as_dict(self) -> dict:
        """JSON-ready fields."""
        d = {k: getattr(self, k) for k in self.__dataclass_fields__ if k != "mass_model"}
        d["mass_model"] = {k: getattr(self.mass_model, k)
                           for k in self.mass_model.__dataclass_fields__}
        d["required_drawbar_pull"] = self.required_drawbar_pull
        return d


def _limit_slip(value):
    if isinstance(value, (tuple, list)):
        if len(value) != 2:
            raise InputError(f"limit_slip must be a slip or a (lo, hi) pair, got {value!r}")
        lo, hi = (v.real("limit_slip", x) for x in value)
        if not 0.0 <= lo <= hi <= 1.0:
            raise InputError(f"limit_slip interval must satisfy 0 <= lo <= hi <= 1, "
                             f"got ({lo:g}, {hi:g})")
        return (lo, hi)
    s = v.real("limit_slip", value)
    if not 0.0 <= s <= 1.0:
        raise InputError(f"limit_slip must be in [0, 1] (driving), got {s:g}")
    return (s, s)


__all__ = ["MAX_RATIO", "OBJECTIVES", "DesignSpec", "MassModel"]
