"""The fittable parameters: names, units, scaling, default bounds, residual quantities.

A fitted parameter p enters the NLP of a fit as a scaled coordinate z: its logarithm
for the parameters that are positive and span decades (k_c, k_phi, K), its value
divided by a typical magnitude for the others,

    z = ln(value)          (log-scaled),     d value / d z = value,
    z = value / typical    (linear),         d value / d z = typical,

the derivative being the factor of the delta method that turns standard errors in z
into public units [1]. Public units are SI except the friction angle, in
degrees as the soil tables publish it (converted by ``to_si``).

References
----------
.. [1] G. A. F. Seber, C. J. Wild, *Nonlinear Regression*, Wiley, 1989.
.. [2] K. Nagaoka, N. Mizukami, T. Kubota, "Prediction of Tractive Limitations of a
   Rigid Wheel on Loose Soil", 2012, Eqs. (5)-(9).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import casadi as ca
import numpy as np

from ..common.errors import InputError
from ..model.soil import SOIL_PARAMETERS, Soil

#: Parameters that can be fitted: the soil's (with the slopes n_slip_driving,
#: n_slip_braking of the sinkage exponent n(s)), then h0 and c3 of Eq. (9).
FITTABLE = SOIL_PARAMETERS + ("base_sinkage", "slip_coefficient")
SINKAGE_MODELS = ("measured", "load", "slip-sinkage")
#: Measured quantities that can enter the residuals.
QUANTITIES = ("drawbar_pull", "torque", "sinkage", "load")
UNITS = {"drawbar_pull": "N", "torque": "N m", "sinkage": "m", "load": "N"}
#: Residuals each sinkage model can use ("load" is Fz(h) - W).
ALLOWED_RESIDUALS = {"measured": ("drawbar_pull", "torque", "load"),
                     "load": ("drawbar_pull", "torque", "sinkage"),
                     "slip-sinkage": ("drawbar_pull", "torque", "sinkage", "load")}
#: Residuals used by default (where measured). Fz - W is left out by default: on a rig
#: the load is a dead weight, exact, and Fz(h_measured) - W carries only the sinkage
#: error through dFz/dh, correlated with nothing else; ask for it with residuals=.
DEFAULT_RESIDUALS = {"measured": ("drawbar_pull", "torque"),
                     "load": ("drawbar_pull", "torque", "sinkage"),
                     "slip-sinkage": ("drawbar_pull", "torque", "sinkage")}


@dataclass(frozen=True)
class ParameterSpec:
    """Unit, scaling and default bounds of one fittable parameter.

    Attributes
    ----------
    unit : str
        Public unit (friction angle in degrees).
    log : bool
        Fitted by its logarithm (z = ln value), else linearly (z = value / typical).
    typical : float
        Typical magnitude of a linear parameter [unit] (1 for log-scaled ones).
    lower, upper : float
        Default bounds [unit]; NaN where the wheel radius sets them (h0, c3).
    to_si : float
        Factor from the public unit to SI (pi/180 for the friction angle).
    """

    unit: str
    log: bool
    typical: float
    lower: float
    upper: float
    to_si: float = 1.0


#: Parameter -> scaling and default bounds (public units: friction angle in degrees).
#: base_sinkage and slip_coefficient have their upper bounds set by the radius.
SPECS = {
    "n": ParameterSpec("-", False, 1.0, 0.3, 2.0),
    "k_c": ParameterSpec("N/m^(n+1)", True, 1.0, 1e-2, 1e7),
    "k_phi": ParameterSpec("N/m^(n+2)", True, 1.0, 1e2, 1e9),
    "cohesion": ParameterSpec("Pa", False, 1000.0, 0.0, 2e4),
    "friction_angle": ParameterSpec("deg", False, 10.0, 5.0, 60.0, math.pi / 180.0),
    "shear_deformation_modulus": ParameterSpec("m", True, 1.0, 1e-4, 0.2),
    "c1": ParameterSpec("-", False, 1.0, 0.01, 0.99),
    "c2": ParameterSpec("-", False, 1.0, 0.0, 0.98),
    "n_slip_driving": ParameterSpec("-", False, 1.0, -2.0, 3.0),
    "n_slip_braking": ParameterSpec("-", False, 1.0, -2.0, 3.0),
    "base_sinkage": ParameterSpec("m", False, 0.01, 1e-5, math.nan),
    "slip_coefficient": ParameterSpec("m", False, 0.01, 0.0, math.nan),
}
#: Margin kept in c1 - c2 > 0 and c1 + c2 < 1 (the Soil's validity conditions, Eq. 6).
C_MARGIN = 1e-3
#: Least sinkage exponent n(+-1) = n + n_slip_* an NLP may reach (the Soil needs > 0).
N_MIN = 0.1
#: The range of n(s) over which the model's accuracy is established (docs/model.md).
EXPONENT_DOMAIN = (0.2, 3.0)
#: Physical limits of each parameter [public unit]: where the model stops meaning
#: anything (phi in (0, 90) deg, K > 0, c >= 0, ...); an interval never crosses one.
#: None: set by other values (n_slip_*: n(+-1) > 0; h0 < r).
PHYSICAL = {
    "n": (0.0, math.inf), "k_c": (0.0, math.inf), "k_phi": (0.0, math.inf),
    "cohesion": (0.0, math.inf), "friction_angle": (0.0, 90.0),
    "shear_deformation_modulus": (0.0, math.inf), "c1": (0.0, 1.0), "c2": (0.0, 1.0),
    "n_slip_driving": None, "n_slip_braking": None, "base_sinkage": None,
    "slip_coefficient": (0.0, math.inf),
}


def physical_bounds(p: str, values: dict, radius: float) -> tuple[float, float]:
    """The physical limits (lo, hi) of parameter ``p`` [public unit] (:data:`PHYSICAL`);
    n_slip_* > -n (n(+-1) > 0), 0 < h0 < r.

    Examples
    --------
    >>> physical_bounds("cohesion", {}, 0.1), physical_bounds("n_slip_braking", {"n": 0.8}, 0.1)
    ((0.0, inf), (-0.8, inf))
    """
    if p in ("n_slip_driving", "n_slip_braking"):
        return -float(values["n"]), math.inf
    if p == "base_sinkage":
        return 0.0, float(radius)
    return PHYSICAL[p]
#: z of a log-scaled parameter whose lower bound is <= 0 (no logarithm exists).
LOG_FLOOR = -50.0


def start_values(soil: Soil, base_sinkage, slip_coefficient) -> dict:
    """Public values of every fittable parameter at the start of a fit.

    Parameters
    ----------
    soil : Soil
        Start of the fitted soil parameters, values of the fixed ones.
    base_sinkage, slip_coefficient : float [m] or None
        h0 and c3 of Eq. (9) (None outside the slip–sinkage model).

    Returns
    -------
    dict name -> float
        Keys :data:`FITTABLE` (friction angle in degrees).

    Examples
    --------
    >>> from tracopt.model.soils import get
    >>> v = start_values(get("dry-sand"), 0.01, None)
    >>> v["friction_angle"], v["base_sinkage"], v["slip_coefficient"]
    (28.0, 0.01, None)
    """
    vals = {k: float(getattr(soil, k)) for k in SOIL_PARAMETERS}
    vals["base_sinkage"], vals["slip_coefficient"] = base_sinkage, slip_coefficient
    return vals


def check_parameters(parameters, sinkage: str) -> tuple:
    """The names of the fitted parameters, checked against :data:`FITTABLE`.

    Parameters
    ----------
    parameters : sequence of str or comma-separated str
    sinkage : str
        The sinkage model: h0 and c3 belong to "slip-sinkage" only.

    Returns
    -------
    tuple of str

    Raises
    ------
    InputError
        An empty list, an unknown or repeated name, or h0/c3 outside "slip-sinkage".

    Examples
    --------
    >>> check_parameters("friction_angle, k_phi", "load")
    ('friction_angle', 'k_phi')
    >>> check_parameters(["phi"], "load")  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    tracopt.common.errors.InputError: cannot fit 'phi'; allowed: n, k_c, k_phi, ...
    """
    if isinstance(parameters, str):
        parameters = [p.strip() for p in parameters.split(",") if p.strip()]
    parameters = tuple(parameters)
    if not parameters:
        raise InputError(f"parameters must name at least one of {', '.join(FITTABLE)}")
    for p in parameters:
        if p not in FITTABLE:
            raise InputError(f"cannot fit {p!r}; allowed: {', '.join(FITTABLE)}")
    dup = next((p for p in parameters if parameters.count(p) > 1), None)
    if dup:
        raise InputError(f"parameter {dup!r} is listed twice")
    if sinkage != "slip-sinkage":
        for p in ("base_sinkage", "slip_coefficient"):
            if p in parameters:
                raise InputError(f"{p} belongs to the 'slip-sinkage' model, not {sinkage!r}")
    return parameters


def parameter_bounds(parameters, user, radius: float, start: dict) -> dict:
    """Bounds of the fitted parameters in public units, the start checked inside them.

    Parameters
    ----------
    parameters : tuple of str
        From :func:`check_parameters`.
    user : dict name -> (lo, hi) or None
        The caller's bounds; the others from :data:`SPECS` (h0 <= 0.95 r, c3 <= r).
    radius : float [m]
        Wheel radius r.
    start : dict
        From :func:`start_values`.

    Returns
    -------
    dict name -> (lo, hi)

    Examples
    --------
    >>> from tracopt.model.soils import get
    >>> start = start_values(get("dry-sand"), 0.02, 0.01)
    >>> parameter_bounds(("friction_angle", "base_sinkage"), {"friction_angle": (20, 40)},
    ...                  0.1, start)
    {'friction_angle': (20.0, 40.0), 'base_sinkage': (1e-05, 0.095)}
    """
    user = dict(user or {})
    for k in user:
        if k not in parameters:
            raise InputError(f"bounds given for {k!r}, which is not fitted; fitted: "
                             f"{', '.join(parameters)}")
    out = {}
    for p in parameters:
        sp = SPECS[p]
        lo, hi = sp.lower, sp.upper
        if p == "base_sinkage":
            hi = 0.95 * radius
        elif p == "slip_coefficient":
            hi = radius
        if p in user:
            try:
                lo, hi = (float(x) for x in user[p])
            except (TypeError, ValueError):
                raise InputError(f"bounds for {p} must be a (lo, hi) pair, "
                                 f"got {user[p]!r}") from None
            if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
                raise InputError(f"bounds for {p} must be finite with lo < hi, got {user[p]!r}")
            if sp.log and lo <= 0:
                raise InputError(f"bounds for {p} must be > 0 (it is fitted by its "
                                 f"logarithm), got {user[p]!r}")
        if not lo <= start[p] <= hi:
            raise InputError(f"the start value of {p}, {start[p]:g} {sp.unit}, is outside "
                             f"its bounds [{lo:g}, {hi:g}]; change the start or the bounds")
        out[p] = (lo, hi)
    return out


def z_bounds(parameters, bounds: dict, start: dict) -> tuple[np.ndarray, np.ndarray]:
    """Bounds of the fitting coordinates z of ``parameters``.

    The bounds of :func:`parameter_bounds` in z; when only one of c1, c2 is fitted,
    narrowed so that c1 - c2 >= C_MARGIN and c1 + c2 <= 1 - C_MARGIN hold with the
    other at its start value (when both are fitted these are constraints of the NLP).
    A log-scaled parameter bounded below by 0 gets z >= :data:`LOG_FLOOR`.

    Returns
    -------
    (lo, hi) : ndarray (k,), ndarray (k,)

    Examples
    --------
    >>> from tracopt.model.soils import get
    >>> start = start_values(get("dry-sand"), None, None)   # c1 = 0.4, c2 = 0.15
    >>> lo, hi = z_bounds(("c2",), {"c2": (0.0, 0.98)}, start)
    >>> float(lo[0]), round(float(hi[0]), 6)
    (0.0, 0.399)
    """
    zlo, zhi = [], []
    for p in parameters:
        lo, hi = bounds[p]
        if p in ("c1", "c2") and not {"c1", "c2"} <= set(parameters):
            other = start["c2" if p == "c1" else "c1"]
            if p == "c1":
                lo, hi = max(lo, other + C_MARGIN), min(hi, 1 - other - C_MARGIN)
            else:
                hi = min(hi, start["c1"] - C_MARGIN, 1 - start["c1"] - C_MARGIN)
        zlo.append(to_z(p, lo) if not (SPECS[p].log and lo <= 0) else LOG_FLOOR)
        zhi.append(to_z(p, hi))
    return np.array(zlo, dtype=float), np.array(zhi, dtype=float)


def to_z(p: str, value: float) -> float:
    """Fitting coordinate z of parameter ``p`` at ``value`` [public unit].

    Examples
    --------
    >>> to_z("friction_angle", 28.0), to_z("k_phi", 1.0)
    (2.8, 0.0)
    """
    sp = SPECS[p]
    return math.log(value) if sp.log else value / sp.typical


def from_z(p: str, z: float) -> float:
    """Value [public unit] of parameter ``p`` at fitting coordinate ``z`` (inverse of
    :func:`to_z`).

    Examples
    --------
    >>> from_z("cohesion", 1.5), from_z("shear_deformation_modulus", 0.0)
    (1500.0, 1.0)
    """
    sp = SPECS[p]
    return math.exp(z) if sp.log else z * sp.typical


def value_expr(p: str, z):
    """:func:`from_z` for a CasADi expression ``z`` (the NLP's variables).

    Examples
    --------
    >>> import casadi as ca
    >>> value_expr("k_c", ca.SX.sym("z"))
    SX(exp(z))
    """
    sp = SPECS[p]
    return ca.exp(z) if sp.log else z * sp.typical


def dvalue_dz(p: str, value: float) -> float:
    """d value / d z of parameter ``p`` at ``value``: the delta-method factor.

    Examples
    --------
    >>> dvalue_dz("k_phi", 2.0e6), dvalue_dz("friction_angle", 28.0)
    (2000000.0, 10.0)
    """
    sp = SPECS[p]
    return value if sp.log else sp.typical
