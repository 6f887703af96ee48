"""Robust designs: one wheel that meets every requirement on each soil of a set.

The design NLP (:mod:`tracopt.design.nlp`) takes any number of soils: the radius and
width are shared, and each soil has its own operating slip, its own load-balance
sinkage and its own tractive-limit point, with every constraint replicated per soil;
a torque or power objective becomes the worst case over the soils (an epigraph
variable). A soil known only within parameter ranges becomes a finite set:

* :func:`soil_corners`: the 2^d corners of the box of d ranged parameters. The forces
  are monotonic in most parameters (DP grows with phi and c and shrinks with K), so
  the worst case usually sits at a corner; that is an assumption, not a theorem.
* :func:`soil_samples`: a Latin-hypercube sample inside the box (seeded), for ranges
  where the worst case may be interior, optionally with the corners added.

:func:`check_soil_box` evaluates a finished design on fresh samples of the box with the
numeric model (no NLP), so the assumption can be checked after the fact.
"""

from __future__ import annotations

import itertools

import numpy as np

from ..common.errors import InputError
from ..model.soil import Soil
from ..model.wheel import Wheel
from ..numeric.forces import wheel_forces
from ..numeric.loadbalance import LoadNotCarriedError, sinkage_for_load
from .optimize import design
from .result import DesignResult
from .spec import DesignSpec

_FIELDS = Soil.parameter_names


def _ranges(base: Soil, ranges: dict) -> list[tuple[str, float, float]]:
    if not isinstance(base, Soil):
        raise InputError(f"base must be a tracopt.Soil, got {base!r}")  # noqa: TRY004 (house rule: ValueError)
    if not isinstance(ranges, dict) or not ranges:
        raise InputError(f"ranges must be a non-empty dict {{parameter: (lo, hi)}}, "
                         f"got {ranges!r}")
    out = []
    for name, value in ranges.items():
        if name not in _FIELDS:
            raise InputError(f"ranges: unknown soil parameter {name!r}; allowed: "
                             f"{', '.join(_FIELDS)}")
        try:
            lo, hi = (float(x) for x in value)
        except (TypeError, ValueError):
            raise InputError(f"ranges[{name!r}] must be a (lo, hi) pair, got {value!r}") from None
        if not lo <= hi:
            raise InputError(f"ranges[{name!r}] must satisfy lo <= hi, got ({lo:g}, {hi:g})")
        for x in (lo, hi):  # both ends must make a valid soil
            base.replace(**{name: x})
        out.append((name, lo, hi))
    return out


def _label(base: Soil, values: dict) -> str:
    inner = ", ".join(f"{k}={v:.4g}" for k, v in values.items())
    return f"{base.name or 'soil'}[{inner}]"


def soil_corners(base: Soil, ranges: dict) -> tuple:
    """The soils at the 2^d corners of a box of soil parameters.

    Parameters
    ----------
    base : Soil
        The parameters not ranged.
    ranges : dict
        {Soil field: (lo, hi)} (friction_angle in degrees), d <= 6 entries.

    Returns
    -------
    tuple of Soil
        Named "<base>[field=value, ...]".

    Examples
    --------
    >>> import tracopt
    >>> corners = soil_corners(tracopt.soils.get("lunar"),
    ...                        {"cohesion": (100, 250), "friction_angle": (30, 40)})
    >>> [s.name for s in corners]  # doctest: +NORMALIZE_WHITESPACE
    ['lunar[cohesion=100, friction_angle=30]', 'lunar[cohesion=100, friction_angle=40]',
     'lunar[cohesion=250, friction_angle=30]', 'lunar[cohesion=250, friction_angle=40]']
    """
    box = _ranges(base, ranges)
    if len(box) > 6:
        raise InputError(f"ranges: at most 6 parameters for corners (2^6 soils), got {len(box)}")
    soils = []
    for corner in itertools.product(*[(lo, hi) if lo < hi else (lo,) for _, lo, hi in box]):
        values = {name: x for (name, _, _), x in zip(box, corner)}
        soils.append(base.replace(**values, name=_label(base, values)))
    return tuple(soils)


def soil_samples(base: Soil, ranges: dict, count: int, *, seed: int = 0,
                 corners: bool = False) -> tuple:
    """A Latin-hypercube sample of ``count`` soils in a box of soil parameters.

    Parameters
    ----------
    base : Soil
    ranges : dict
        {Soil field: (lo, hi)}.
    count : int
        Samples, >= 1.
    seed : int
        Seed of numpy's random generator (the sample is reproducible).
    corners : bool
        Also include the corners of the box.

    Returns
    -------
    tuple of Soil
        The corners first (if asked), then the samples, named as by :func:`soil_corners`.

    Examples
    --------
    >>> import tracopt
    >>> sample = soil_samples(tracopt.soils.get("lunar"), {"friction_angle": (30, 40)}, 3)
    >>> sorted(int((s.friction_angle - 30) // (10 / 3)) for s in sample)  # one in each third
    [0, 1, 2]
    """
    box = _ranges(base, ranges)
    if isinstance(count, bool) or not isinstance(count, int) or count < 1:
        raise InputError(f"count must be an integer >= 1, got {count!r}")
    rng = np.random.default_rng(seed)
    # one stratum per sample and parameter, strata shuffled independently per parameter
    u = (np.stack([rng.permutation(count) for _ in box], axis=1)
         + rng.random((count, len(box)))) / count
    soils = []
    for row in u:
        values = {name: lo + t * (hi - lo) for (name, lo, hi), t in zip(box, row)}
        soils.append(base.replace(**values, name=_label(base, values)))
    return (soil_corners(base, ranges) if corners else ()) + tuple(soils)


def robust_design(spec: DesignSpec, soils=None, *, base: Soil | None = None,
                  ranges: dict | None = None, sampling: str = "corners", count: int = 8,
                  seed: int = 0, starts: int = 9, workers: int | None = None) -> DesignResult:
    """A wheel that meets ``spec`` on every soil of a set, or of a box of soils.

    Parameters
    ----------
    spec : DesignSpec
    soils : sequence of Soil, optional
        An explicit set (e.g. dry sand and lunar soil).
    base, ranges : Soil, dict, optional
        Instead of ``soils``: a box of soil parameters around ``base``.
    sampling : {"corners", "samples", "both"}
        How the box becomes a set (see :func:`soil_corners`, :func:`soil_samples`).
    count, seed : int
        Latin-hypercube samples and their seed.
    starts : int
        Multi-start size.
    workers : int, optional
        Local worker processes for the multi-start (see :func:`tracopt.design.design`).

    Returns
    -------
    DesignResult
        One :class:`OperatingPoint` per soil of the set.

    Examples
    --------
    >>> import tracopt
    >>> from tracopt.design import DesignSpec, robust_design
    >>> spec = DesignSpec(load=50.0, drawbar_pull_fraction=0.15, slip_max=0.3)
    >>> res = robust_design(spec, base=tracopt.soils.get("lunar"),
    ...                     ranges={"cohesion": (100, 250)}, starts=1)
    >>> res.status, [p.soil for p in res.points]
    ('optimal', ['lunar[cohesion=100]', 'lunar[cohesion=250]'])
    >>> print(f"r = {res.radius:.4f} m, b = {res.width:.4f} m, m = {res.mass:.4f} kg")
    r = 0.1834 m, b = 0.0300 m, m = 0.7575 kg
    """
    if (soils is None) == (ranges is None):
        raise InputError("give either soils (a set) or base and ranges (a box), not both "
                         "or neither")
    if soils is None:
        soils = box_soils(base, ranges, sampling, count, seed)
    return design(spec, soils, starts=starts, workers=workers)


def box_soils(base, ranges, sampling="corners", count=8, seed=0) -> tuple:
    """The soil set of a box by ``sampling`` ("corners", "samples" or "both")."""
    if sampling == "corners":
        return soil_corners(base, ranges)
    if sampling in ("samples", "both"):
        return soil_samples(base, ranges, count, seed=seed, corners=sampling == "both")
    raise InputError(f"sampling must be 'corners', 'samples' or 'both', got {sampling!r}")


def check_soil_box(result: DesignResult, spec: DesignSpec, base: Soil, ranges: dict,
                   count: int = 64, seed: int = 1, slips: int = 61) -> dict:
    """Drawbar-pull margin of a design on fresh samples of a soil box (numeric model).

    For each sampled soil, the best DP - DP_req over a grid of ``slips`` operating
    slips in [slip_min, slip_max], with the sinkage from :func:`tracopt.sinkage_for_load`.
    Returns {"worst_margin" [N], "worst_soil", "samples", "failed"} where "failed"
    counts soils on which the requirement is not met at any grid slip (or the load is
    not carried).
    """
    if not result.ok:
        raise InputError(f"check_soil_box needs an optimal design, got status {result.status!r}")
    wheel = Wheel(result.radius, result.width)
    s = np.linspace(spec.slip_min, spec.slip_max, slips)
    worst, worst_soil, failed = np.inf, None, 0
    for soil in soil_samples(base, ranges, count, seed=seed):
        try:
            h = sinkage_for_load(wheel, soil, spec.load, s)
        except LoadNotCarriedError:
            failed += 1
            continue
        margin = float(np.max(wheel_forces(wheel, soil, h, s).drawbar_pull)
                       - spec.required_drawbar_pull)
        failed += margin < 0
        if margin < worst:
            worst, worst_soil = margin, soil.name
    return {"worst_margin": worst, "worst_soil": worst_soil, "samples": count,
            "failed": int(failed)}
