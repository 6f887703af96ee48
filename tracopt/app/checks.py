"""The checks every problem kind shares: the error, the validator, [wheel] and [soil].

A problem file is checked value by value before anything is solved; a failed check
raises :class:`ProblemError`, whose message names the file, the section, the key and
what is allowed. :class:`Validator` holds those checks for one file and is handed to
every kind's ``parse`` (``err``); :func:`parse_wheel` and :func:`parse_soil` read the
two sections most kinds have. Used by :mod:`tracopt.app.problems` and the kinds of
:mod:`tracopt.app.kinds`.
"""

from __future__ import annotations

import dataclasses
import difflib
import itertools
import math
from dataclasses import dataclass

import numpy as np

from ..common.errors import InputError, WorkLimitError
from ..common.work import HOW
from ..model import soils
from ..model.soil import Soil
from ..model.wheel import Wheel

__all__ = ["ProblemError", "SoilSpec", "Validator", "did_you_mean", "parse_soil",
           "parse_wheel"]

_SOIL_PARAMS = Soil.parameter_names
#: The parameters a soil without a name must give (the others have defaults).
_SOIL_REQUIRED = tuple(k for k in _SOIL_PARAMS
                       if Soil.__dataclass_fields__[k].default is dataclasses.MISSING)
_GRID_FORMS = "a number, a list of numbers or a table {start, stop, num[, spacing]}"
#: The most points of a grid {start, stop, num} without a [limits] max_points.
GRID_POINTS = 10**6


class ProblemError(InputError):
    """A problem file that cannot be read or has a bad key or value.

    Attributes
    ----------
    origin : str
        The file (as given) or ``"<string>"``.
    reason : str
        What is wrong and what is allowed, without the file name.
    """

    def __init__(self, origin: str, reason: str):
        self.origin = origin
        self.reason = reason
        super().__init__(f"{origin}: {reason}")


@dataclass(frozen=True)
class SoilSpec:
    """The ``[soil]`` section: a built-in soil (or none) with overrides, and the result."""

    name: str | None
    overrides: tuple  # ((parameter, value), ...)
    soil: Soil

    def as_dict(self) -> dict:
        """Name, overrides and every parameter of the resolved soil (JSON-ready)."""
        return {"name": self.name, "overrides": dict(self.overrides),
                **{k: getattr(self.soil, k) for k in _SOIL_PARAMS}}


class Validator:
    """The checks of one problem file; each failed check raises :class:`ProblemError`.

    Every kind's ``parse(err, table, common)`` receives one (``err``) and reads its
    sections through it, so that every message names the file, the section, the key and
    what is allowed.

    Parameters
    ----------
    origin : str
        The file (as given) or ``"<string>"``: the start of every message.
    max_points : int, optional
        The file's work limit (``[limits] max_points``); a grid ``{start, stop, num}``
        may not have more points than it (default :data:`GRID_POINTS`), checked before
        the grid is made.

    Examples
    --------
    >>> err = Validator("x.toml")
    >>> err.grid({"slip": {"start": 0.0, "stop": 1.0, "num": 3}}, "[forces]", "slip")
    (0.0, 0.5, 1.0)
    >>> err.number("big", "[wheel] radius")
    Traceback (most recent call last):
        ...
    tracopt.app.checks.ProblemError: x.toml: [wheel] radius must be a number, got 'big'
    """

    def __init__(self, origin: str, max_points: int | None = None):
        self.origin = origin
        self.max_points = max_points

    def fail(self, reason: str):
        """Raise the ProblemError ``origin: reason``."""
        raise ProblemError(self.origin, reason)

    def section(self, table: dict, name: str) -> dict:
        """The table ``[name]`` of ``table`` ({} if absent); anything else is an error."""
        sec = table.get(name, {})
        if not isinstance(sec, dict):
            self.fail(f"{name} must be a table [{name}], got {sec!r}")
        return sec

    def keys(self, sec: dict, where: str, allowed, required=()) -> None:
        """Every key of ``sec`` in ``allowed`` (with a did-you-mean hint), ``required`` there."""
        for key in sec:
            if key not in allowed:
                self.fail(f"unknown key {key!r} in {where}; allowed: {', '.join(allowed)}"
                          + did_you_mean(key, allowed))
        for key in required:
            if key not in sec:
                self.fail(f"missing key {key!r} in {where}; allowed: {', '.join(allowed)}")

    def text(self, sec: dict, key: str, where: str) -> str:
        """The string ``sec[key]`` ("" if absent)."""
        value = sec.get(key, "")
        if not isinstance(value, str):
            self.fail(f"{key} ({where}) must be a string, got {value!r}")
        return value

    def number(self, value, where: str) -> float:
        """``value`` as a finite float (a bool is not a number)."""
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            self.fail(f"{where} must be a number, got {value!r}")
        if not math.isfinite(value):
            self.fail(f"{where} must be finite, got {value!r}")
        return float(value)

    def integer(self, value, where: str, lo: int = 1) -> int:
        """``value`` as an integer >= ``lo`` (a bool or a float is not an integer)."""
        if isinstance(value, bool) or not isinstance(value, int) or value < lo:
            self.fail(f"{where} must be an integer >= {lo}, got {value!r}")
        return value

    def api(self, where: str, fn, *args, **kwargs):
        """Call a validating constructor; its InputError becomes a ProblemError.

        Only :class:`tracopt.common.errors.InputError` (a value the constructor rejects)
        is the file's fault; any other exception is a bug and propagates unchanged.
        """
        try:
            return fn(*args, **kwargs)
        except InputError as exc:
            self.fail(f"{where} {exc}")

    def grid(self, sec: dict, where: str, key: str, *, increasing: bool = False) -> tuple:
        """A number, a list of numbers, or {start, stop, num[, spacing]} -> tuple of floats."""
        value, name = sec[key], f"{where} {key}"
        if isinstance(value, dict):
            self.keys(value, name, ("start", "stop", "num", "spacing"), ("start", "stop", "num"))
            start = self.number(value["start"], f"{name}.start")
            stop = self.number(value["stop"], f"{name}.stop")
            num = self.integer(value["num"], f"{name}.num")
            limit = self.max_points or GRID_POINTS
            if num > limit:
                raise WorkLimitError(f"{self.origin}: {name}.num = {num:,} is more than the "
                                     f"work limit of {limit:,} points: {HOW['file']}")
            spacing = value.get("spacing", "linear")
            if spacing not in ("linear", "log"):
                self.fail(f"{name}.spacing must be 'linear' or 'log', got {spacing!r}")
            if spacing == "log" and not (start > 0 and stop > 0):
                self.fail(f"{name}: log spacing needs start > 0 and stop > 0, "
                          f"got {start:g}, {stop:g}")
            vals = (np.geomspace if spacing == "log" else np.linspace)(start, stop, num)
        elif isinstance(value, list):
            if not value:
                self.fail(f"{name} must not be empty; give {_GRID_FORMS}")
            vals = [self.number(x, f"{name}[{i}]") for i, x in enumerate(value)]
        elif isinstance(value, (int, float)) and not isinstance(value, bool):
            vals = [self.number(value, name)]
        else:
            self.fail(f"{name} must be {_GRID_FORMS}, got {value!r}")
        vals = tuple(float(x) for x in vals)
        if increasing and any(b <= a for a, b in itertools.pairwise(vals)):
            self.fail(f"{name} must be strictly increasing, got {list(vals)}")
        return vals

    def slip(self, value, where: str):
        """A slip in [-1, 1] or a [lo, hi] interval with -1 <= lo <= hi <= 1."""
        if isinstance(value, list):
            if len(value) != 2:
                self.fail(f"{where} must be a number in [-1, 1] or a [lo, hi] pair, got {value!r}")
            lo, hi = (self.number(x, where) for x in value)
            if not -1.0 <= lo <= hi <= 1.0:
                self.fail(f"{where} interval must satisfy -1 <= lo <= hi <= 1, got {value!r}")
            return (lo, hi)
        s = self.number(value, where)
        if not -1.0 <= s <= 1.0:
            self.fail(f"{where} must be in [-1, 1], got {s:g}")
        return s


def did_you_mean(word, allowed) -> str:
    """" (did you mean 'x'?)" for the closest of ``allowed`` to ``word``, or ""."""
    close = difflib.get_close_matches(str(word), list(allowed), n=1)
    return f" (did you mean {close[0]!r}?)" if close else ""


def parse_wheel(err: Validator, sec: dict) -> Wheel:
    """The ``[wheel]`` section (radius, width, both required) as a :class:`Wheel`."""
    err.keys(sec, "[wheel]", ("radius", "width"), ("radius", "width"))
    return err.api("[wheel]", Wheel, err.number(sec["radius"], "[wheel] radius"),
                   err.number(sec["width"], "[wheel] width"))


def parse_soil(err: Validator, sec: dict) -> SoilSpec:
    """The ``[soil]`` section: a built-in soil ``name`` with parameter overrides, or every
    parameter without a default (``Soil.parameter_names``) when there is no name."""
    err.keys(sec, "[soil]", ("name",) + _SOIL_PARAMS)
    changes = {k: err.number(sec[k], f"[soil] {k}") for k in _SOIL_PARAMS if k in sec}
    if "name" in sec:
        name = sec["name"]
        if not isinstance(name, str):
            err.fail(f"[soil] name must be a string, got {name!r}")
        try:
            base = soils.get(name)
        except InputError as exc:  # UnknownSoilError lists the valid names
            err.fail(f"[soil] name: {exc}")
        soil = err.api("[soil]", base.replace, **changes) if changes else base
    else:
        missing = [k for k in _SOIL_REQUIRED if k not in changes]
        if missing:
            err.fail(f"[soil] needs a name (one of 'tracopt soils') or all of "
                     f"{', '.join(_SOIL_REQUIRED)}; missing: {', '.join(missing)}")
        soil = err.api("[soil]", Soil, **changes, name="custom")
        name = None
    return SoilSpec(name, tuple(changes.items()), soil)
