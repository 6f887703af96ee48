"""What one soil fit is fitted to: the rows and quantities used, the parameters, their
start, bounds and starts.

:func:`fit_setup` checks the arguments of a fit and gathers them in a
:class:`FitSetup`, the one input of the fit's NLP (:mod:`~tracopt.estimation.nlp`)
and of its numeric residuals (:mod:`~tracopt.estimation.residuals`). Rows a sinkage
model cannot use (no measured sinkage for "measured", no load for "load") are left
out and listed; a quantity enters the residuals where it is measured.

References
----------
.. [1] K. Nagaoka, N. Mizukami, T. Kubota, "Prediction of Tractive Limitations of a
   Rigid Wheel on Loose Soil", 2012, Sec. 5, Eq. (9) (slip–sinkage h = h0 + c3 s).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..common.errors import InputError
from ..model.soil import SOIL_PARAMETERS, Soil
from ..model.wheel import Wheel
from .parameters import (
    ALLOWED_RESIDUALS,
    DEFAULT_RESIDUALS,
    QUANTITIES,
    SPECS,
    check_parameters,
    from_z,
    parameter_bounds,
    start_values,
    to_z,
    z_bounds,
)
from .replicates import replicate_groups
from .rigdata import STD_COLUMNS, RigData


@dataclass(frozen=True, eq=False)
class FitSetup:
    """The checked inputs of one fit (rows in the order they enter the NLP).

    Attributes
    ----------
    wheel : Wheel
    soil : Soil
        Start of the fitted soil parameters and values of the fixed ones.
    parameters : tuple of str
        The fitted parameters, in the order of the fitting coordinates z.
    model : str
        The sinkage model, one of :data:`~tracopt.estimation.parameters.SINKAGE_MODELS`.
    start : dict name -> float
        Public start values of every fittable parameter.
    bounds : dict name -> (lo, hi)
        Public bounds of the fitted parameters.
    z_lower, z_upper : ndarray (k,)
        Bounds of z (:func:`~tracopt.estimation.parameters.z_bounds`).
    rows : ndarray of int
        Indices into the data of the rows used.
    excluded : tuple of (int, str)
        Rows the sinkage model cannot use, with the reason.
    slip : ndarray (M,) [-]
    measured : dict quantity -> ndarray (M,)
        The residual quantities with at least one measured value (NaN: not measured).
    index : dict quantity -> ndarray of int
        Rows where each of ``measured`` is finite.
    count : int
        m, the number of measured values in the residuals.
    sinkage : ndarray (M,) [m] or None
        Measured sinkage of the rows (None without a sinkage column).
    load : ndarray (M,) [N] or None
        Measured load of the rows (None without a load column).
    radius, width : ndarray (M,) [m]
        The wheel of each row: the data's ``radius``/``width`` columns where given,
        else the ``wheel``'s.
    std : dict quantity -> ndarray (M,)
        Per-row standard deviations of the quantities that have a ``*_std`` column.
    groups : ndarray of int (M,)
        Replicate group of each row (same slip within ``slip_tolerance``, wheel and
        load; :func:`~tracopt.estimation.replicates.replicate_groups`).
    time_samples : bool
        The rows are time samples of runs (a ``run`` column): they are not independent
        replicates.
    observed : dict quantity -> ndarray (M,)
        Every measured quantity of the rows (DP, T, h, W), residual or not (NaN: not
        measured).
    """

    wheel: Wheel
    soil: Soil
    parameters: tuple
    model: str
    start: dict
    bounds: dict
    z_lower: np.ndarray
    z_upper: np.ndarray
    rows: np.ndarray
    excluded: tuple
    slip: np.ndarray
    measured: dict
    index: dict
    count: int
    sinkage: np.ndarray | None
    load: np.ndarray | None
    radius: np.ndarray = None
    width: np.ndarray = None
    std: dict = None
    groups: np.ndarray = None
    time_samples: bool = False
    observed: dict = None

    @property
    def quantities(self) -> tuple:
        """The residual quantities, in the order of the NLP's weights."""
        return tuple(self.measured)

    @property
    def z_start(self) -> np.ndarray:
        """z at the start values."""
        return np.array([to_z(p, self.start[p]) for p in self.parameters])

    def values(self, z) -> dict:
        """Public values of every fittable parameter at z (the fixed ones at the start).

        Examples
        --------
        >>> import tracopt
        >>> data = tracopt.estimation.rig_data([0.1, 0.3, 0.5], [1.0, 2.0, 3.0],
        ...                                    sinkage=[0.02] * 3)
        >>> setup = fit_setup(data, tracopt.Wheel(0.1, 0.1), tracopt.soils.get("dry-sand"),
        ...                   ["friction_angle", "k_phi"])
        >>> v = setup.values([3.0, 14.0])      # z = phi / 10 deg, ln k_phi
        >>> v["friction_angle"], round(v["k_phi"]), v["n"]
        (30.0, 1202604, 1.1)
        >>> setup.soil_with(v).friction_angle
        30.0
        """
        vals = dict(self.start)
        for p, zi in zip(self.parameters, z):
            vals[p] = from_z(p, float(zi))
        return vals

    def soil_with(self, values: dict) -> Soil:
        """The soil with the soil parameters of ``values`` (from :meth:`values`)."""
        return self.soil.replace(**{k: values[k] for k in SOIL_PARAMETERS})

    def model_sinkage(self, z, y=None) -> np.ndarray:
        """Sinkage of each row [m] at the NLP point (z, y), y = h/r of the load balance.

        Examples
        --------
        >>> import tracopt
        >>> data = tracopt.estimation.rig_data([0.0, 0.5], [1.0, 2.0], sinkage=[0.02, 0.03])
        >>> setup = fit_setup(data, tracopt.Wheel(0.1, 0.1), tracopt.soils.get("dry-sand"),
        ...                   ["base_sinkage"], sinkage="slip-sinkage")
        >>> setup.model_sinkage([1.5]).round(12)   # h0 = 0.015 m, c3 = 0.02 m: Eq. (9)
        array([0.015, 0.025])
        """
        if self.model == "measured":
            return self.sinkage
        if self.model == "load":
            return np.asarray(y, dtype=float) * self.radius
        vals = self.values(z)
        return vals["base_sinkage"] + vals["slip_coefficient"] * self.slip

    def start_points(self, count: int, seed: int) -> list:
        """``count`` starts in z: the start values first, then uniform random points.

        The box is ln(value) -+ ln(10) for log-scaled parameters and value -+ 1/4 of the
        bound range for the others, within the bounds (``numpy.random.default_rng(seed)``).

        Examples
        --------
        >>> import tracopt
        >>> data = tracopt.estimation.rig_data([0.1, 0.5], [1.0, 2.0], sinkage=[0.02] * 2)
        >>> setup = fit_setup(data, tracopt.Wheel(0.1, 0.1), tracopt.soils.get("dry-sand"),
        ...                   "friction_angle")
        >>> pts = setup.start_points(3, seed=0)
        >>> len(pts), float(pts[0][0]), all(abs(p[0] - 2.8) <= 1.375 for p in pts)
        (3, 2.8, True)
        """
        rng = np.random.default_rng(seed)
        lo, hi = self.z_lower, self.z_upper
        z0 = self.z_start
        half = np.array([math.log(10.0) if SPECS[p].log else
                         0.25 * (to_z(p, self.bounds[p][1]) - to_z(p, self.bounds[p][0]))
                         for p in self.parameters])
        pts = [np.clip(z0, lo, hi)]
        while len(pts) < count:
            pts.append(rng.uniform(np.maximum(lo, z0 - half), np.minimum(hi, z0 + half)))
        return pts


def fit_setup(data: RigData, wheel: Wheel, soil: Soil, parameters, *,
              sinkage: str = "measured", base_sinkage: float | None = None,
              slip_coefficient: float | None = None, bounds: dict | None = None,
              residuals=None, slip_tolerance: float = 0.005) -> FitSetup:
    """Check the inputs of a fit and gather them (arguments as for
    :func:`tracopt.estimation.fit_soil`, whose caller-facing checks come first).

    Returns
    -------
    FitSetup

    Raises
    ------
    InputError
        Bad parameters, start values or bounds; a column the sinkage model needs is
        missing; a residual the model cannot use; m <= k measured values.

    Examples
    --------
    >>> import tracopt
    >>> data = tracopt.estimation.rig_data([0.1, 0.3, 0.5, -0.2], [-9.2, -3.8, -0.1, -21.0],
    ...                                    sinkage=[0.02, 0.02, float("nan"), 0.02])
    >>> setup = fit_setup(data, tracopt.Wheel(0.1, 0.1), tracopt.soils.get("dry-sand"),
    ...                   "friction_angle")
    >>> setup.rows, setup.excluded, setup.quantities, setup.count
    (array([0, 1, 3]), ((2, 'no sinkage in this row'),), ('drawbar_pull',), 3)
    """
    parameters = check_parameters(parameters, sinkage)
    if not (isinstance(slip_tolerance, (int, float)) and slip_tolerance >= 0):
        raise InputError(f"slip_tolerance must be >= 0, got {slip_tolerance!r}")
    radius, width = _row_wheels(data, wheel)
    if sinkage == "slip-sinkage":
        base_sinkage, slip_coefficient = slip_sinkage_start(data, wheel, base_sinkage,
                                                            slip_coefficient)
    start = start_values(soil, base_sinkage, slip_coefficient)
    bnds = parameter_bounds(parameters, bounds, float(radius.min()), start)
    need = {"measured": "sinkage", "load": "load"}.get(sinkage)
    col = getattr(data, need) if need else None
    if need and col is None:
        raise InputError(f"the {sinkage!r} sinkage model needs a {need!r} column in the data")
    use = np.isfinite(col) if need else np.ones(len(data), dtype=bool)
    excluded = tuple((int(i), f"no {need} in this row") for i in np.flatnonzero(~use))
    rows = np.flatnonzero(use)
    if rows.size == 0:
        raise InputError(f"no row of the data can be used: every one of the {len(data)} "
                         f"rows lacks the {need} that the {sinkage!r} sinkage model needs")
    if sinkage == "slip-sinkage":
        _check_slip_sinkage_start(data.slip[rows], radius[rows], start)
    measured = {}
    for q in _residuals(residuals, sinkage):
        x = getattr(data, q)
        if x is not None and np.isfinite(x[rows]).any():
            measured[q] = x[rows]
    index = {q: np.flatnonzero(np.isfinite(x)) for q, x in measured.items()}
    m, k = sum(i.size for i in index.values()), len(parameters)
    if m <= k:
        raise InputError(f"{m} measured values cannot determine {k} parameters "
                         f"and their uncertainty: need more than {k}")
    std = _row_std(data, rows, measured, index)
    lo, hi = z_bounds(parameters, bnds, start)
    load = data.load[rows] if data.load is not None else None
    keys = [radius[rows], width[rows]] + ([load] if load is not None else [])
    return FitSetup(
        wheel=wheel, soil=soil, parameters=parameters, model=sinkage, start=start,
        bounds=bnds, z_lower=lo, z_upper=hi, rows=rows, excluded=excluded,
        slip=data.slip[rows], measured=measured, index=index, count=m,
        sinkage=data.sinkage[rows] if data.sinkage is not None else None,
        load=load, radius=radius[rows], width=width[rows], std=std,
        groups=replicate_groups(data.slip[rows], keys, slip_tolerance),
        time_samples=data.run is not None,
        observed={q: (np.full(rows.size, np.nan) if getattr(data, q) is None
                      else getattr(data, q)[rows]) for q in QUANTITIES})


def _row_wheels(data: RigData, wheel: Wheel) -> tuple[np.ndarray, np.ndarray]:
    """Radius and width [m] of each row: the data's columns, the wheel where empty."""
    out = []
    for name in ("radius", "width"):
        col = getattr(data, name, None)
        base = getattr(wheel, name)
        out.append(np.full(len(data), base) if col is None
                   else np.where(np.isnan(col), base, col).astype(float))
    radius = out[0]
    if data.sinkage is not None:
        bad = np.flatnonzero(~(data.sinkage < radius) & np.isfinite(data.sinkage))
        if bad.size:
            i = int(bad[0])
            raise InputError(f"row {i}: sinkage {data.sinkage[i]:g} m must be < the wheel "
                             f"radius {radius[i]:g} m")
    return radius, out[1]


def _row_std(data: RigData, rows, measured: dict, index: dict) -> dict:
    """Per-row standard deviations of the residual quantities with a ``*_std`` column;
    every measured value of such a quantity must have one."""
    out = {}
    for q in measured:
        col = getattr(data, STD_COLUMNS[q], None)
        if col is None:
            continue
        sd = col[rows]
        missing = index[q][~np.isfinite(sd[index[q]])]
        if missing.size:
            raise InputError(f"{STD_COLUMNS[q]} is missing in row {int(rows[missing[0]])} "
                             f"(and {missing.size - 1} more) where {q} is measured: give "
                             f"it wherever {q} is, or leave the column out")
        out[q] = sd
    return out


def _check_slip_sinkage_start(slip, radius, start) -> None:
    """The slip–sinkage start h0 + c3 s must lie in (0, r) at every row (Eq. 9)."""
    h = start["base_sinkage"] + start["slip_coefficient"] * slip
    bad = np.flatnonzero(~((h > 0) & (h < radius)))
    if bad.size:
        i = int(bad[0])
        raise InputError(f"the slip-sinkage start h0 + c3 s = {h[i]:g} m at slip "
                         f"{slip[i]:g} is outside (0, r = {radius[i]:g} m): change "
                         f"base_sinkage or slip_coefficient")


def _residuals(residuals, sinkage):
    """The residual quantities asked for, checked against the sinkage model."""
    if residuals is None:
        return DEFAULT_RESIDUALS[sinkage]
    allowed = ALLOWED_RESIDUALS[sinkage]
    residuals = tuple(residuals)
    for q in residuals:
        if q not in allowed:
            raise InputError(f"residual {q!r} is not available with sinkage="
                             f"{sinkage!r}; allowed: {', '.join(allowed)}")
    if "drawbar_pull" not in residuals:
        raise InputError("residuals must include 'drawbar_pull'")
    return residuals


def slip_sinkage_start(data: RigData, wheel: Wheel, base_sinkage, slip_coefficient):
    """Start values (h0, c3) [m] of the slip–sinkage model h = h0 + c3 s (Eq. 9).

    Given values are checked; a missing one comes from a straight-line least-squares
    fit of the measured sinkage against slip (c3 clipped at 0; a constant without a
    spread of slips).

    Returns
    -------
    (float, float)

    Examples
    --------
    >>> from tracopt.estimation import rig_data
    >>> import tracopt
    >>> data = rig_data([0.0, 0.5, 1.0], [1.0, 2.0, 3.0], sinkage=[0.010, 0.014, 0.018])
    >>> h0, c3 = slip_sinkage_start(data, tracopt.Wheel(0.1, 0.1), None, None)
    >>> round(h0, 12), round(c3, 12)
    (0.01, 0.008)
    """
    h0, c3 = base_sinkage, slip_coefficient
    if h0 is None or c3 is None:
        if not data.available("sinkage"):
            raise InputError("the 'slip-sinkage' model needs start values base_sinkage and "
                             "slip_coefficient [m], or a sinkage column to estimate them")
        ok = np.isfinite(data.sinkage)
        s, h = data.slip[ok], data.sinkage[ok]
        if np.ptp(s) > 0:
            slope, icpt = np.polyfit(s, h, 1)
        else:
            slope, icpt = 0.0, float(h.mean())
        h0 = float(icpt) if h0 is None else h0
        c3 = max(float(slope), 0.0) if c3 is None else c3
    for name, x in (("base_sinkage", h0), ("slip_coefficient", c3)):
        if not (isinstance(x, (int, float)) and math.isfinite(x)):
            raise InputError(f"{name} must be a number [m], got {x!r}")
    if not 0 < h0 < wheel.radius:
        raise InputError(f"base_sinkage must be in (0, r={wheel.radius:g}) m, got {h0:g}")
    if c3 < 0:
        raise InputError(f"slip_coefficient must be >= 0 m, got {c3:g}")
    return float(h0), float(c3)
