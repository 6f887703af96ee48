"""Limit surfaces: the tractive limit over a grid of wheel radius and soil parameters.

The surface is solved as N independent limit problems (see :mod:`tracopt.limits.tractive`),
all at once: one vectorised bracketing scan (cheap quadrature), a few bisections, the
vectorised Newton solve of the KKT conditions started from the scan (the conditions
IPOPT solves in :func:`tracopt.tractive_limit`) and the same certificate as a single
limit (:func:`tracopt.limits.certify.settle`: branch and bound over slip above the
limit, a witness below, a restart from any slip basin found above). "no-limit" and
"no-traction" of the cheap scan are confirmed on the accurate model. A point that
fails any step is solved again by the IPOPT multi-start of :func:`tracopt.tractive_limit`,
and if that fails too it is NaN with its status.
"""

from __future__ import annotations

import io
import itertools
import math
import time
from dataclasses import dataclass, field

import numpy as np

from ..common import validation as v
from ..common.errors import InputError
from ..common.io import atomic_write_bytes, atomic_write_text, csv_text
from ..common.progress import Progress
from ..common.work import check_work
from ..model.contact import SCAN_QUADRATURE
from ..model.soil import Soil
from ..model.wheel import Wheel
from .certify import confirm_no_limit, confirm_no_traction, settle
from .result import MAX_RATIO, TractiveLimitError
from .scan import bracket, drawbar_pull, scan
from .slip import check_interval, slip_grid
from .tractive import tractive_limit

#: Soil parameters that can be swept; each becomes an axis of the surface.
SWEEPABLE = ("friction_angle", "shear_deformation_modulus", "cohesion", "n")


@dataclass(frozen=True)
class LimitSurface:
    """Tractive limits over a parameter grid.

    Attributes
    ----------
    axes : dict of str -> ndarray
        The swept parameters in axis order: ``radius`` [m] first, then soil
        parameters (friction_angle in degrees, shear_deformation_modulus in m, ...).
    sinkage_ratio : ndarray
        h/r at the limit, shape (len(axis) for each axis); NaN where no limit was found.
    slip : ndarray
        The worst slip at each point.
    status : ndarray of str
        "optimal", or why the point has no value ("no-traction", "no-limit",
        "solver-failed", "not-certified").
    soil : Soil
        The base soil (its other parameters are kept).
    width : float [m]
    slip_interval : tuple
    timings : dict
        Seconds spent per stage.
    """

    axes: dict
    sinkage_ratio: np.ndarray
    slip: np.ndarray
    status: np.ndarray
    soil: Soil
    width: float
    slip_interval: tuple
    timings: dict = field(default_factory=dict, compare=False)
    fallbacks: int = 0

    @property
    def shape(self):
        return self.sinkage_ratio.shape

    def points(self):
        """Rows (parameters..., sinkage_ratio, slip, status) over the whole grid."""
        names = list(self.axes)
        for idx in itertools.product(*(range(len(a)) for a in self.axes.values())):
            yield ({n: float(self.axes[n][i]) for n, i in zip(names, idx)},
                   float(self.sinkage_ratio[idx]), float(self.slip[idx]), str(self.status[idx]))

    def save_npz(self, path) -> None:
        """Write the surface and its parameters to ``path`` (.npz), whole or not at all."""
        buf = io.BytesIO()
        soil = self.soil.as_dict()
        np.savez(buf, sinkage_ratio=self.sinkage_ratio, slip=self.slip,
                 status=self.status.astype(str), axis_names=np.array(list(self.axes)),
                 width=self.width, slip_interval=np.array(self.slip_interval),
                 soil_name=self.soil.name, **{f"axis_{k}": v_ for k, v_ in self.axes.items()},
                 **{f"soil_{k}": v_ for k, v_ in soil.items()})
        atomic_write_bytes(path, buf.getvalue())

    def save_csv(self, path) -> None:
        """Write one row per grid point with all parameters, whole or not at all."""
        base = list(Soil.parameter_names)
        header = (["radius [m]", "width [m]"] + base
                  + ["slip_lo", "slip_hi", "sinkage_ratio", "worst_slip", "status"])
        rows = ([params["radius"], self.width,
                 *[params.get(k, getattr(self.soil, k)) for k in base], *self.slip_interval,
                 hr, s, st] for params, hr, s, st in self.points())
        atomic_write_text(path, csv_text(header, rows))


def _grid_problems(soil: Soil, radius, width, sweeps: dict):
    axes = {"radius": np.asarray(radius, float)}
    axes.update({k: np.asarray(val, float) for k, val in sweeps.items()})
    mesh = np.meshgrid(*axes.values(), indexing="ij")
    shape = mesh[0].shape
    flat = {k: m.ravel() for k, m in zip(axes, mesh)}
    n = mesh[0].size
    base = soil.parameter_vector()
    P = np.tile(np.asarray(base, float), (n, 1))
    for k, vals in flat.items():
        if k == "radius":
            continue
        col = Soil.parameter_names.index(k)
        P[:, col] = np.radians(vals) if k == "friction_angle" else vals
    return axes, shape, flat["radius"], np.full(n, float(width)), P


def limit_surface(soil: Soil, radius, friction_angle=None, shear_deformation_modulus=None,
                  width: float = 0.1, slip=(0.0, 1.0), *, cohesion=None, n=None,
                  progress: bool | None = None, chunk: int = 1000,
                  scan_slips: int = 9, max_points: int | None = None) -> LimitSurface:
    """Tractive limit over a grid of radius and soil parameters.

    Parameters
    ----------
    soil : Soil
        Base soil; swept parameters replace its values, the others are kept.
    radius : array_like [m]
    friction_angle : array_like [deg], optional
    shear_deformation_modulus : array_like [m], optional
    width : float [m]
    slip : float or (float, float)
        As in :func:`tracopt.tractive_limit`; default the paper's definition over
        all driving slips [0, 1].
    cohesion : array_like [Pa], optional
    n : array_like, optional
        Further axes (after the first three, in this order).
    progress : bool, optional
        Show a progress bar (default: when stderr is a terminal).
    chunk : int
        Points solved per vectorised batch, >= 1.
    scan_slips : int
        Slips of the bracketing scan, >= 2.
    max_points : int, optional
        Work limit: the most grid points (default 10^5, :mod:`tracopt.common.work`);
        a larger grid raises ``WorkLimitError`` before anything is allocated.

    Returns
    -------
    LimitSurface
        ``sinkage_ratio`` of shape (len(radius), len(friction_angle), len(K), ...) for
        the axes given. Every point is certified as a single limit is
        (:func:`tracopt.limits.certify.certify`), or NaN with its status.

    Examples
    --------
    >>> import tracopt
    >>> surf = tracopt.limit_surface(tracopt.soils.get("dry-sand"), radius=[0.1, 0.5],
    ...                              friction_angle=[25.0, 35.0], progress=False)
    >>> surf.sinkage_ratio.round(4).tolist(), surf.status.tolist()[0]
    ([[0.2725, 0.5373], [0.3689, 0.7382]], ['optimal', 'optimal'])
    """
    if not isinstance(soil, Soil):
        raise InputError(f"soil must be a tracopt.Soil, got {type(soil).__name__}")
    lo, hi = check_interval(slip)
    chunk, scan_slips = v.count("chunk", chunk), v.count("scan_slips", scan_slips, 2)
    given = {"radius": radius, "friction_angle": friction_angle,
             "shear_deformation_modulus": shear_deformation_modulus, "cohesion": cohesion,
             "n": n}
    arrays = {}
    for name, vals in given.items():
        if vals is not None:
            arr = np.atleast_1d(v.real_array(name, vals))
            if arr.ndim != 1 or arr.size == 0 or np.isnan(arr).any():
                raise InputError(f"{name} must be a number or a non-empty 1-d array of "
                                 f"numbers (no NaN), got {vals!r}")
            arrays[name] = arr
    sizes = [a.size for a in arrays.values()]
    check_work("surface", math.prod(sizes), max_points,
               what=f"a limit surface of {' x '.join(map(str, sizes))} points")
    rad = arrays.pop("radius")
    for x in rad:  # validates width and every radius
        Wheel(float(x), width)
    sweeps = {}
    for name, arr in arrays.items():
        for x in arr:  # every value must make a valid soil
            soil.replace(**{name: float(x)})
        sweeps[name] = arr
    axes, shape, r_all, b_all, P_all = _grid_problems(soil, rad, width, sweeps)
    total = r_all.size
    hr_out = np.full(total, np.nan)
    s_out = np.full(total, np.nan)
    st_out = np.empty(total, dtype=object)
    timings = {"scan": 0.0, "settle": 0.0, "status": 0.0, "fallback": 0.0}
    fallbacks = 0
    with Progress(total, "limit surface", enabled=progress) as bar:
        for start in range(0, total, chunk):
            sl = slice(start, min(start + chunk, total))
            r, b, P = r_all[sl], b_all[sl], P_all[sl]
            hr, s, st, t = _solve_chunk(r, b, P, lo, hi, scan_slips)
            for key, val in t.items():
                timings[key] += val
            for k in np.flatnonzero(st == "retry"):  # IPOPT multi-start for the rest
                fallbacks += 1
                t4 = time.perf_counter()
                try:
                    res = tractive_limit(Wheel(float(r[k]), float(b[k])),
                                         _soil_from_row(soil, P[k]), (lo, hi) if lo != hi else lo)
                    hr[k], s[k], st[k] = res.sinkage_ratio, res.slip, res.status
                except TractiveLimitError as exc:
                    st[k] = exc.status
                timings["fallback"] += time.perf_counter() - t4
            hr_out[sl], s_out[sl], st_out[sl] = hr, s, st
            bar.update(r.size)
    return LimitSurface(axes, hr_out.reshape(shape), s_out.reshape(shape),
                        np.asarray(st_out, dtype=str).reshape(shape), soil, float(width),
                        (lo, hi), timings, fallbacks)


#: Sinkage ratios of the coarse scan of surfaces, refined by bisection.
COARSE_RATIOS = np.array([0.002, 0.02, 0.06, 0.12, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9,
                          0.96, MAX_RATIO])
BISECTIONS = 3


def _solve_chunk(r, b, P, lo, hi, scan_slips):
    """Vectorised limits of a batch: scan, bisection, polish and certificate, statuses.

    Returns (h/r, worst slip, status, timings); status "retry" marks the points to be
    solved again by the IPOPT multi-start.
    """
    t0 = time.perf_counter()
    slips = slip_grid(lo, hi, scan_slips)
    grid = scan(r, b, P, COARSE_RATIOS, slips, SCAN_QUADRATURE)
    m, status = bracket(grid, COARSE_RATIOS)
    st = status.astype(object)
    hr = np.full(r.size, np.nan)
    s = np.full(r.size, np.nan)
    idx = np.flatnonzero(status == "ok")
    t = {"scan": 0.0, "settle": 0.0, "status": 0.0}
    t1 = t0
    if idx.size:
        mi = m[idx]
        a_lo, a_hi = COARSE_RATIOS[mi], COARSE_RATIOS[mi + 1]
        s0 = slips[np.argmax(grid[idx, mi, :], axis=1)]
        ri, bi, Pi = r[idx], b[idx], P[idx]
        for _ in range(BISECTIONS):  # narrow the bracket of max_s DP >= 0
            mid = 0.5 * (a_lo + a_hi)
            vals = (
                drawbar_pull(mid[:, None], slips[None, :], ri[:, None], bi[:, None],
                             Pi[:, None, :], SCAN_QUADRATURE))
            pos = vals.max(axis=1) >= 0
            s0 = np.where(pos, slips[np.argmax(vals, axis=1)], s0)
            a_lo, a_hi = np.where(pos, mid, a_lo), np.where(pos, a_hi, mid)
        t1 = time.perf_counter()
        # the coarse scan may misplace the sign change slightly: allow the next cell
        upper = np.minimum(a_hi + (a_hi - a_lo), MAX_RATIO)
        hr_p, s_p, good, _ = settle(a_lo, s0, lo, hi, ri, bi, Pi, np.zeros_like(a_lo), upper)
        hr[idx[good]], s[idx[good]], st[idx[good]] = hr_p[good], s_p[good], "optimal"
        st[idx[~good]] = "retry"
    t2 = time.perf_counter()
    # "no-limit" and "no-traction" of the coarse scan, confirmed on the accurate model
    for name, confirm in (("no-limit", confirm_no_limit), ("no-traction", confirm_no_traction)):
        k = np.flatnonzero(status == name)
        if k.size:
            yes = confirm(lo, hi, r[k], b[k], P[k])[0]
            st[k] = np.where(yes, name, "retry")
    t3 = time.perf_counter()
    t = {"scan": t1 - t0, "settle": t2 - t1, "status": t3 - t2}
    return hr, s, st, t


def _soil_from_row(soil: Soil, row) -> Soil:
    return Soil.from_vector(row, name=soil.name)
