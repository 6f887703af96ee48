"""Small checks shared by the records and the public functions.

Every check raises :class:`ValueError` whose message names the parameter, the
offending value and what is allowed, e.g. ``friction_angle must be in (0, 90)
degrees, got 95``.
"""

from __future__ import annotations

import math

import numpy as np

from .errors import InputError


def number_text(value) -> str:
    """A value for a message: short (``%g``) where that is exact, else in full.

    Examples
    --------
    >>> number_text(95.0), number_text(-1.0000001), number_text(5e-324), number_text("x")
    ('95', '-1.0000001', '5e-324', "'x'")
    """
    if isinstance(value, str):
        return repr(value)
    x = float(value)
    short, full = f"{x:g}", repr(x)
    exact = math.isnan(x) or float(short) == x
    return short if exact and len(short) <= len(full) else full


def real(name: str, value) -> float:
    """Return ``value`` as a finite float or raise a ValueError naming ``name``."""
    if isinstance(value, (bool, np.bool_)) or value is None:
        raise InputError(f"{name} must be a real number, got {value!r}")
    try:
        x = float(value)
    except (TypeError, ValueError, OverflowError):
        raise InputError(f"{name} must be a real number, got {value!r}") from None
    if not math.isfinite(x):
        raise InputError(f"{name} must be finite, got {number_text(x)}")
    return x


def positive(name: str, value, unit: str = "") -> float:
    x = real(name, value)
    if x <= 0.0:
        raise InputError(f"{name} must be > 0{unit}, got {number_text(x)}")
    return x


def nonnegative(name: str, value, unit: str = "") -> float:
    x = real(name, value)
    if x < 0.0:
        raise InputError(f"{name} must be >= 0{unit}, got {number_text(x)}")
    return x


def open_interval(name: str, value, lo: float, hi: float, unit: str = "") -> float:
    x = real(name, value)
    if not lo < x < hi:
        raise InputError(f"{name} must be in ({lo:g}, {hi:g}){unit}, got {number_text(x)}")
    return x


def interval(name: str, value, lo: float, hi: float, *, lo_open: bool, hi_open: bool,
             unit: str = "") -> float:
    """``value`` as a finite float in an interval with open or closed ends, or raise.

    Examples
    --------
    >>> interval("margin", 0.0, 0.0, 1.0, lo_open=False, hi_open=True)
    0.0
    >>> interval("margin", 1.0, 0.0, 1.0, lo_open=False, hi_open=True)
    Traceback (most recent call last):
    ...
    tracopt.common.errors.InputError: margin must be in [0, 1), got 1
    """
    x = real(name, value)
    below = x <= lo if lo_open else x < lo
    above = x >= hi if hi_open else x > hi
    if below or above:
        raise InputError(f"{name} must be in {'(' if lo_open else '['}{lo:g}, {hi:g}"
                         f"{')' if hi_open else ']'}{unit}, got {number_text(x)}")
    return x


def count(name: str, value, lo: int = 1) -> int:
    """``value`` as an integer >= ``lo`` (a bool or a float is not a count), or raise.

    Examples
    --------
    >>> count("chunk", 1000)
    1000
    >>> count("scan_slips", 1, 2)
    Traceback (most recent call last):
    ...
    tracopt.common.errors.InputError: scan_slips must be an integer >= 2, got 1
    """
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)) \
            or value < lo:
        raise InputError(f"{name} must be an integer >= {lo}, got {value!r}")
    return int(value)


def real_array(name: str, value) -> np.ndarray:
    """Return ``value`` as a float64 array; NaN passes (it propagates), +-inf does not.

    None, booleans, complex numbers and objects that are not numbers are refused (numpy
    would turn None into NaN and True into 1); the masked elements of a masked array
    become NaN (not measured).

    Examples
    --------
    >>> real_array("x", np.ma.masked_array([1.0, 2.0], mask=[False, True]))
    array([ 1., nan])
    >>> real_array("x", [0.1, None])
    Traceback (most recent call last):
    ...
    tracopt.common.errors.InputError: x must be a real number or an array of them, got [0.1, None]
    """
    bad = InputError(f"{name} must be a real number or an array of them, got {_short(value)}")
    if isinstance(value, np.ma.MaskedArray):
        if value.dtype.kind not in "iuf":
            raise bad
        value = value.astype(float).filled(np.nan)
    try:
        raw = np.asarray(value)
        kind = raw.dtype.kind
        if kind == "O":  # None, or numbers mixed with other objects
            if not all(isinstance(x, (int, float, np.integer, np.floating))
                       and not isinstance(x, (bool, np.bool_)) for x in raw.flat):
                raise bad
        elif kind not in "iufUS":  # booleans, complex numbers, dates, ...
            raise bad
        a = np.asarray(raw, dtype=float)
    except (TypeError, ValueError, OverflowError):
        raise bad from None
    if np.isinf(a).any():
        bad = a[np.isinf(a)].flat[0]
        raise InputError(f"{name} must be finite, got {number_text(bad)}")
    return a


def _short(value) -> str:
    text = repr(value)
    return text if len(text) <= 80 else text[:77] + "..."


def array_in(name: str, a: np.ndarray, lo: float, hi: float, *, lo_open: bool, hi_open: bool,
             allowed: str) -> None:
    """Raise if any non-NaN element of ``a`` is outside the interval (NaN is let through)."""
    finite = a[~np.isnan(a)]
    if finite.size == 0:
        return
    bad_lo = finite <= lo if lo_open else finite < lo
    bad_hi = finite >= hi if hi_open else finite > hi
    bad = bad_lo | bad_hi
    if bad.any():
        raise InputError(f"{name} must be {allowed}, got {number_text(finite[bad][0])}")
