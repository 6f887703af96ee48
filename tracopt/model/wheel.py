"""The rigid wheel record."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

from ..common import validation as v

#: The wheel dimensions the model accepts [m]: outside, its numbers overflow or lose
#: their accuracy (radius 1e308: NaN; width 1e308: Fz = inf; 5e-324: NaN).
DIMENSION_RANGE = (1e-6, 1e3)


@dataclass(frozen=True)
class Wheel:
    """A rigid, smooth wheel (no grousers), validated on construction.

    Parameters
    ----------
    radius : float [m]
        Wheel radius r, in [1e-6, 1000] m (:data:`DIMENSION_RANGE`).
    width : float [m]
        Wheel width b, in [1e-6, 1000] m.

    Examples
    --------
    >>> wheel = Wheel(radius=0.1, width=0.05)
    >>> wheel.replace(width=0.08)
    Wheel(radius=0.1, width=0.08)
    >>> Wheel(0.1, 0.0)
    Traceback (most recent call last):
    ...
    tracopt.common.errors.InputError: width must be > 0 m, got 0
    >>> Wheel(1e308, 0.1)
    Traceback (most recent call last):
    ...
    tracopt.common.errors.InputError: radius must be in [1e-06, 1000] m, got 1e+308
    """

    radius: float
    width: float

    def __post_init__(self) -> None:
        lo, hi = DIMENSION_RANGE
        for name in ("radius", "width"):
            x = v.positive(name, getattr(self, name), " m")
            v.interval(name, x, lo, hi, lo_open=False, hi_open=False, unit=" m")
            object.__setattr__(self, name, x)

    def replace(self, **changes) -> Wheel:
        """Return a copy with some dimensions changed (validated again)."""
        return dataclasses.replace(self, **changes)
