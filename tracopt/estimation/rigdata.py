"""Single-wheel test data: the CSV format, its reader and the :class:`RigData` record.

The format (docs/estimation.md): a UTF-8 CSV file (a byte order mark is allowed),
lines ended by ``\n``, ``\r\n`` or ``\r`` (other characters, such as a form feed,
end no line), ``#`` comment lines and blank lines ignored, a header row of ``name [unit]`` cells, then one row per steady-state run (or
per time sample of a run, with a ``run`` column naming the run). Columns:

==================  =====================  ===============================================
column              units accepted         meaning
==================  =====================  ===============================================
slip                -, %                   slip s in [-1, 1] (Eq. 3 of [1])
velocity            m/s, mm/s              forward velocity v of the axle, >= 0
angular_velocity    rad/s, deg/s, rpm      wheel angular velocity omega, >= 0
drawbar_pull        N, kN                  drawbar pull DP
rail_force          N, kN                  external force EF_g of the guide rail
load                N, kN                  vertical wheel load W, > 0
sinkage             m, mm, cm              sinkage h, > 0 (and < r when r is known)
torque              N m, N mm              driving torque T
run                 (none)                 label of a run whose rows are time samples
time                s                      time of a sample (kept, not used by the fit)
drawbar_pull_std    N, kN                  standard deviation of the row's DP, > 0
torque_std          N m, N mm              standard deviation of the row's T, > 0
sinkage_std         m, mm, cm              standard deviation of the row's h, > 0
load_std            N, kN                  standard deviation of the row's W, > 0
radius              m, mm, cm              radius r of the row's wheel, > 0
width               m, mm, cm              width b of the row's wheel, > 0
==================  =====================  ===============================================

The slip comes from the ``slip`` column or, where it is absent, from ``velocity`` and
``angular_velocity`` with the wheel radius (Eq. 3, both branches, see
:func:`tracopt.model.kinematics.slip_from_velocities`). DP comes from
``drawbar_pull`` or, where absent, from ``rail_force`` (steady state: DP - EF_g = 0).
Every other column is optional. An empty cell means "not measured in this row" (NaN).
The ``*_std`` columns weight the fit row by row (docs/estimation.md); ``radius`` and
``width`` give each row its own wheel, so that one soil is fitted to several wheels at
once (an empty cell: the wheel given to the fit).

Bad rows: a row with the wrong number of cells, a cell that is not a number, a value
out of range (forces, loads and torques beyond 1e9 N or N m in size, velocities beyond
1e3 m/s, angular velocities beyond 1e5 rad/s: :data:`MAX_MAGNITUDE`), or no slip or no
DP at all, is a *bad row*. ``on_bad_row="error"`` (the
default) raises :class:`RigDataError` naming the file, the line and the reason;
``on_bad_row="skip"`` leaves the row out and records ``(line, reason)`` in
:attr:`RigData.skipped`. No row is dropped silently: every data line of the file is
either in the result (``RigData.lines``) or in ``skipped``.

References
----------
.. [1] K. Nagaoka, N. Mizukami, T. Kubota, "Prediction of Tractive Limitations of a
   Rigid Wheel on Loose Soil", 2012, Sec. 5, Eq. (3), Fig. 2.
"""

from __future__ import annotations

import csv
import io
import math
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..common.errors import InputError
from ..model.kinematics import slip_from_velocities

#: Column name -> {unit: factor to SI}.
UNITS = {
    "slip": {"-": 1.0, "%": 0.01},
    "velocity": {"m/s": 1.0, "mm/s": 1e-3},
    "angular_velocity": {"rad/s": 1.0, "deg/s": math.pi / 180.0, "rpm": math.pi / 30.0},
    "drawbar_pull": {"N": 1.0, "kN": 1e3},
    "rail_force": {"N": 1.0, "kN": 1e3},
    "load": {"N": 1.0, "kN": 1e3},
    "sinkage": {"m": 1.0, "mm": 1e-3, "cm": 1e-2},
    "torque": {"N m": 1.0, "N mm": 1e-3},
    "time": {"s": 1.0},
    "drawbar_pull_std": {"N": 1.0, "kN": 1e3},
    "torque_std": {"N m": 1.0, "N mm": 1e-3},
    "sinkage_std": {"m": 1.0, "mm": 1e-3, "cm": 1e-2},
    "load_std": {"N": 1.0, "kN": 1e3},
    "radius": {"m": 1.0, "mm": 1e-3, "cm": 1e-2},
    "width": {"m": 1.0, "mm": 1e-3, "cm": 1e-2},
}
#: The per-row standard deviation column of each measured quantity.
STD_COLUMNS = {"drawbar_pull": "drawbar_pull_std", "torque": "torque_std",
               "sinkage": "sinkage_std", "load": "load_std"}
#: Optional per-row columns (not plain measurements): standard deviations and the wheel.
_EXTRA = (*STD_COLUMNS.values(), "radius", "width")
#: Numeric columns of a :class:`RigData` (SI).
QUANTITIES = tuple(UNITS)
#: Largest magnitude of a value of a column (SI): beyond it a value is a unit or data
#: error (a rail force of 1e308 N "fits exactly": its residual overflows).
MAX_MAGNITUDE = {"drawbar_pull": 1e9, "rail_force": 1e9, "load": 1e9, "torque": 1e9,
                 "velocity": 1e3, "angular_velocity": 1e5}
#: Policies for bad rows.
BAD_ROW_POLICIES = ("error", "skip")
_HEADER = re.compile(r"^\s*([A-Za-z_]+)\s*(?:\[\s*([^\]]*?)\s*\])?\s*$")


class RigDataError(InputError):
    """A rig data file that cannot be read, or a bad row (with its line number)."""


@dataclass(frozen=True)
class RigData:
    """Single-wheel test data, SI units, one entry per accepted row.

    Attributes
    ----------
    slip : ndarray [-]
        Slip of each row, in [-1, 1].
    drawbar_pull : ndarray [N]
        DP of each row (from ``drawbar_pull``, else ``rail_force``: DP = EF_g).
    load, sinkage, torque, velocity, angular_velocity, rail_force, time : ndarray or None
        The optional columns (None where the column is absent; NaN for empty cells).
        Units N, m, N m, m/s, rad/s, N, s.
    run : tuple of str or None
        Run labels (rows of one run are time samples of one steady state).
    lines : tuple of int
        Line number in the source of each row (1-based; None for data built in memory).
    skipped : tuple of (int, str)
        Bad rows left out under ``on_bad_row="skip"``: line number and reason.
    source : str
        The file name, or ``"<memory>"``.
    slip_source : str
        "slip" (measured) or "velocities" (Eq. 3).
    columns : tuple of str
        The columns of the source, in order.
    drawbar_pull_std, torque_std, sinkage_std, load_std : ndarray or None
        Per-row standard deviations of DP [N], T [N m], h [m], W [N] (NaN: not given).
    radius, width : ndarray or None
        Per-row wheel radius and width [m] (NaN: the wheel given to the fit).
    """

    slip: np.ndarray
    drawbar_pull: np.ndarray
    load: np.ndarray | None = None
    sinkage: np.ndarray | None = None
    torque: np.ndarray | None = None
    velocity: np.ndarray | None = None
    angular_velocity: np.ndarray | None = None
    rail_force: np.ndarray | None = None
    time: np.ndarray | None = None
    run: tuple | None = None
    lines: tuple = ()
    skipped: tuple = ()
    source: str = "<memory>"
    slip_source: str = "slip"
    columns: tuple = field(default=())
    drawbar_pull_std: np.ndarray | None = None
    torque_std: np.ndarray | None = None
    sinkage_std: np.ndarray | None = None
    load_std: np.ndarray | None = None
    radius: np.ndarray | None = None
    width: np.ndarray | None = None

    def __len__(self) -> int:
        return int(self.slip.size)

    def available(self, name: str) -> bool:
        """Whether quantity ``name`` has at least one measured (finite) value.

        Examples
        --------
        >>> d = rig_data([0.1, 0.2], [1.0, 2.0], sinkage=[float("nan")] * 2)
        >>> d.available("drawbar_pull"), d.available("sinkage"), d.available("torque")
        (True, False, False)
        """
        x = getattr(self, name)
        return x is not None and bool(np.isfinite(x).any())

    def subset(self, index) -> RigData:
        """The rows selected by ``index`` (a boolean mask or integer array).

        Examples
        --------
        >>> d = rig_data([0.1, -0.2, 0.5], [1.0, -3.0, 2.0], run=["a", "b", "c"])
        >>> part = d.subset(d.slip > 0)
        >>> part.slip, part.run
        (array([0.1, 0.5]), ('a', 'c'))
        """
        idx = np.arange(len(self))[index]
        arrays = {k: (None if getattr(self, k) is None else np.asarray(getattr(self, k))[idx])
                  for k in ("slip", "drawbar_pull", "load", "sinkage", "torque", "velocity",
                            "angular_velocity", "rail_force", "time", *_EXTRA)}
        run = None if self.run is None else tuple(self.run[i] for i in idx)
        lines = tuple(self.lines[i] for i in idx) if self.lines else ()
        return RigData(**arrays, run=run, lines=lines, skipped=self.skipped,
                       source=self.source, slip_source=self.slip_source, columns=self.columns)

    def to_csv(self) -> str:
        """The data in the CSV format of this module (SI units), as text.

        Examples
        --------
        >>> print(rig_data([0.1, -0.2], [1.5, -3.0], sinkage=[0.01, float("nan")]).to_csv())
        slip [-],drawbar_pull [N],sinkage [m]
        0.1,1.5,0.01
        -0.2,-3.0,
        <BLANKLINE>
        """
        names = [k for k in ("run", "time", "slip", "velocity", "angular_velocity",
                             "drawbar_pull", "rail_force", "load", "sinkage", "torque",
                             *_EXTRA)
                 if getattr(self, k) is not None]
        unit = {"run": None, "torque": "N m", "torque_std": "N m", "slip": "-"}
        header = [k if k == "run" else f"{k} [{unit.get(k) or next(iter(UNITS[k]))}]"
                  for k in names]
        buf = io.StringIO()
        w = csv.writer(buf, lineterminator="\n")
        w.writerow(header)
        for i in range(len(self)):
            row = []
            for k in names:
                x = getattr(self, k)[i]
                row.append(x if k == "run" else ("" if not np.isfinite(x) else repr(float(x))))
            w.writerow(row)
        return buf.getvalue()


def rig_data(slip, drawbar_pull, *, load=None, sinkage=None, torque=None, run=None,
             source: str = "<memory>", drawbar_pull_std=None, torque_std=None,
             sinkage_std=None, load_std=None, radius=None, width=None) -> RigData:
    """Build :class:`RigData` from arrays (SI units), validated like a file.

    Parameters
    ----------
    slip : array_like [-]
        In [-1, 1].
    drawbar_pull : array_like [N]
    load, sinkage, torque : array_like, optional
        [N] (> 0), [m] (> 0), [N m]; NaN marks a value not measured.
    run : sequence of str, optional
    drawbar_pull_std, torque_std, sinkage_std, load_std : array_like, optional
        Per-row standard deviations [N], [N m], [m], [N] (> 0; NaN: not given).
    radius, width : array_like, optional
        Per-row wheel [m] (> 0; NaN: the wheel given to the fit; sinkage < radius).

    Returns
    -------
    RigData

    Raises
    ------
    ValueError
        Naming the array, the first bad index and value, and what is allowed.

    Examples
    --------
    >>> d = rig_data([0.1, 0.5], [-2.0, 1.0], load=[40.0, 40.0], torque=[0.3, float("nan")])
    >>> len(d), d.columns, d.sinkage is None
    (2, ('slip', 'drawbar_pull', 'load', 'torque'), True)
    >>> rig_data([0.1, 2.0], [1.0, 1.0])
    Traceback (most recent call last):
    ...
    tracopt.common.errors.InputError: slip[1] slip must be in [-1, 1], got 2
    """
    s = _array("slip", slip)
    m = s.size
    out = {"slip": s, "drawbar_pull": _array("drawbar_pull", drawbar_pull, m)}
    extra = {"drawbar_pull_std": drawbar_pull_std, "torque_std": torque_std,
             "sinkage_std": sinkage_std, "load_std": load_std, "radius": radius,
             "width": width}
    for name, x in (("load", load), ("sinkage", sinkage), ("torque", torque),
                    *extra.items()):
        out[name] = None if x is None else _array(name, x, m, allow_nan=True)
    for name, x in out.items():
        if x is None:
            continue
        for i, value in enumerate(x):
            why = _range_problem(name, value, None)
            if not why and name == "sinkage" and out.get("radius") is not None:
                why = _range_problem(name, value, out["radius"][i])
            if why:
                raise InputError(f"{name}[{i}] {why}")
    if run is not None:
        run = tuple(str(x) for x in run)
        if len(run) != m:
            raise InputError(f"run must have {m} labels like slip, got {len(run)}")
    return RigData(**out, run=run, source=source,
                   columns=tuple(k for k, v in out.items() if v is not None))


def _array(name, x, size=None, allow_nan=False):
    a = np.asarray(x, dtype=float).ravel()
    if size is not None and a.size != size:
        raise InputError(f"{name} must have {size} values like slip, got {a.size}")
    if a.size == 0:
        raise InputError(f"{name} must not be empty")
    bad = ~np.isfinite(a) if not allow_nan else np.isinf(a)
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        raise InputError(f"{name}[{i}] must be finite, got {a[i]!r}")
    return a


def _range_problem(name: str, x: float, radius: float | None) -> str | None:
    """Why value ``x`` of column ``name`` (SI) is out of range, or None."""
    if math.isnan(x):
        return None
    if name == "slip" and not -1.0 <= x <= 1.0:
        return f"slip must be in [-1, 1], got {x:g}"
    if name == "load" and not x > 0.0:
        return f"load must be > 0 N, got {x:g}"
    if name == "sinkage" and not x > 0.0:
        return f"sinkage must be > 0 m, got {x:g}"
    if name == "sinkage" and radius is not None and not x < radius:
        return f"sinkage must be < the wheel radius {radius:g} m, got {x:g}"
    if name in ("velocity", "angular_velocity") and x < 0.0:
        return f"{name} must be >= 0, got {x:g}"
    if name in MAX_MAGNITUDE and not abs(x) <= MAX_MAGNITUDE[name]:
        unit = {"velocity": " m/s", "angular_velocity": " rad/s", "torque": " N m"}.get(name,
                                                                                     " N")
        return f"{name} must be at most {MAX_MAGNITUDE[name]:g}{unit} in size, got {x:g}"
    if name in _EXTRA and not x > 0.0:
        return f"{name} must be > 0, got {x:g}"
    return None


def _parse_header(cells, origin, line):
    cols = []
    for cell in cells:
        m = _HEADER.match(cell)
        name = m.group(1) if m else cell.strip()
        unit = m.group(2) if m else None
        if name == "run":
            if unit:
                raise RigDataError(f"{origin}:{line}: column 'run' takes no unit, got [{unit}]")
            cols.append(("run", None))
            continue
        if not m or name not in UNITS:
            raise RigDataError(
                f"{origin}:{line}: unknown column {cell.strip()!r}; allowed: "
                + ", ".join(f"{k} [{'|'.join(u)}]" for k, u in UNITS.items()) + ", run")
        if unit is None or unit not in UNITS[name]:
            raise RigDataError(f"{origin}:{line}: column {name!r} needs its unit in "
                               f"brackets, one of {', '.join(f'[{u}]' for u in UNITS[name])}; "
                               f"got {cell.strip()!r}")
        cols.append((name, UNITS[name][unit]))
    names = [c[0] for c in cols]
    dup = next((n for n in names if names.count(n) > 1), None)
    if dup:
        raise RigDataError(f"{origin}:{line}: column {dup!r} appears twice")
    if "slip" not in names and not {"velocity", "angular_velocity"} <= set(names):
        raise RigDataError(f"{origin}:{line}: the data need a 'slip [-]' column or both "
                           f"'velocity [m/s]' and 'angular_velocity [rad/s]'")
    if "drawbar_pull" not in names and "rail_force" not in names:
        raise RigDataError(f"{origin}:{line}: the data need a 'drawbar_pull [N]' or a "
                           f"'rail_force [N]' column")
    return cols


def parse_rig_csv(text: str, *, radius: float | None = None, on_bad_row: str = "error",
                  origin: str = "<string>") -> RigData:
    """Parse rig data from CSV text; see :func:`read_rig_data`.

    Examples
    --------
    Units are converted to SI on reading; an empty cell is a value not measured:

    >>> text = '''# slip in percent, sinkage in mm
    ... slip [%],drawbar_pull [kN],sinkage [mm]
    ... 10,0.002,12.5
    ... -50,-0.01,
    ... '''
    >>> d = parse_rig_csv(text, radius=0.1)
    >>> d.slip, d.drawbar_pull, d.sinkage, d.lines
    (array([ 0.1, -0.5]), array([  2., -10.]), array([0.0125,    nan]), (3, 4))
    """
    if on_bad_row not in BAD_ROW_POLICIES:
        raise InputError(f"on_bad_row must be one of {BAD_ROW_POLICIES}, got {on_bad_row!r}")
    if radius is not None and not (isinstance(radius, (int, float)) and radius > 0):
        raise InputError(f"radius must be > 0 m, got {radius!r}")
    cols, rows, lines, skipped = None, [], [], []
    for line, cells in _records(text):
        if cols is None:
            cols = _parse_header(cells, origin, line)
            continue
        try:
            rows.append(_parse_row(cells, cols, radius))
            lines.append(line)
        except ValueError as exc:
            if on_bad_row == "error":
                raise RigDataError(f"{origin}:{line}: bad row: {exc} (on_bad_row='skip' "
                                   f"leaves such rows out and counts them)") from None
            skipped.append((line, str(exc)))
    if cols is None:
        raise RigDataError(f"{origin}: no header row (expected e.g. 'slip [-],drawbar_pull [N]')")
    if not rows:
        raise RigDataError(f"{origin}: no valid data rows" +
                           (f" ({len(skipped)} bad rows skipped)" if skipped else ""))
    names = [c[0] for c in cols]
    table = {n: np.array([r[n] for r in rows], dtype=float) for n in names if n != "run"}
    if "slip" in table:
        slip, source = table["slip"], "slip"
    else:
        row_r = table.get("radius")
        if row_r is not None and radius is not None:
            row_r = np.where(np.isnan(row_r), radius, row_r)
        if radius is None and (row_r is None or np.isnan(row_r).any()):
            raise RigDataError(f"{origin}: slip from velocity and angular_velocity needs "
                               f"the wheel radius")
        slip = slip_from_velocities(table["velocity"], table["angular_velocity"],
                                    radius if row_r is None else row_r)
        source = "velocities"
    dp = table.get("drawbar_pull", table.get("rail_force"))
    if "drawbar_pull" in table and "rail_force" in table:  # rail force fills the gaps
        dp = np.where(np.isfinite(dp), dp, table["rail_force"])
    return RigData(
        slip=slip, drawbar_pull=dp, load=table.get("load"), sinkage=table.get("sinkage"),
        torque=table.get("torque"), velocity=table.get("velocity"),
        angular_velocity=table.get("angular_velocity"), rail_force=table.get("rail_force"),
        time=table.get("time"), run=tuple(r["run"] for r in rows) if "run" in names else None,
        lines=tuple(lines), skipped=tuple(skipped), source=origin, slip_source=source,
        columns=tuple(names), **{k: table.get(k) for k in _EXTRA})


#: What ends a line of a CSV file (``str.splitlines`` would also split at a form feed,
#: U+2028 and others, and count lines differently from every editor).
_LINE_END = re.compile(r"\r\n|\r|\n")


def _records(text):
    """(line number, cells) of the non-blank, non-comment lines."""
    text = text[1:] if text.startswith("\ufeff") else text  # a byte order mark
    for number, raw in enumerate(_LINE_END.split(text), 1):
        if not raw.strip() or raw.lstrip().startswith("#"):
            continue
        yield number, next(csv.reader([raw]))


def _parse_row(cells, cols, radius):
    if len(cells) != len(cols):
        raise InputError(f"{len(cells)} cells, expected {len(cols)} (one per header column)")
    row = {}
    for (name, factor), cell in zip(cols, cells):
        cell = cell.strip()
        if name == "run":
            row["run"] = cell
            continue
        if cell == "":
            row[name] = math.nan
            continue
        try:
            x = float(cell)
        except ValueError:
            raise InputError(f"{name} is not a number: {cell!r}") from None
        if not math.isfinite(x):
            raise InputError(f"{name} must be finite, got {cell!r}")
        x *= factor
        why = _range_problem(name, x, None if name == "sinkage" else radius)
        if why:
            raise InputError(why)
        row[name] = x
    h, r_row = row.get("sinkage", math.nan), row.get("radius", math.nan)
    why = _range_problem("sinkage", h, radius if math.isnan(r_row) else r_row)
    if why:  # sinkage < r, with the row's own wheel where it has one
        raise InputError(why)
    if math.isnan(row.get("slip", math.nan)):
        v, w = row.get("velocity", math.nan), row.get("angular_velocity", math.nan)
        if "slip" in row or math.isnan(v) or math.isnan(w):
            raise InputError("no slip: slip, or velocity and angular_velocity, must be given")
        if v == 0.0 and w == 0.0:
            raise InputError("velocity and angular_velocity are both 0: slip undefined")
    if math.isnan(row.get("drawbar_pull", math.nan)) and math.isnan(row.get("rail_force", math.nan)):
        raise InputError("no drawbar_pull and no rail_force in this row")
    return row


def read_rig_data(path, *, radius: float | None = None, on_bad_row: str = "error") -> RigData:
    """Read a single-wheel test data file in the CSV format of this module.

    Parameters
    ----------
    path : str or os.PathLike
        The CSV file (format in the module docstring and docs/estimation.md).
    radius : float [m], optional
        Wheel radius: needed for slip from velocities (Eq. 3) and to check sinkage < r.
    on_bad_row : {"error", "skip"}
        "error" (default): the first bad row raises :class:`RigDataError` with its line
        number. "skip": bad rows are left out and listed in ``RigData.skipped``.

    Returns
    -------
    RigData

    Raises
    ------
    RigDataError
        (a ValueError) unreadable file, bad header (unknown column, missing unit,
        missing slip or DP column), a bad row under "error", or no valid row.

    Examples
    --------
    Slip from the velocities (Eq. 3) and DP from the rail force, one bad row skipped:

    >>> import pathlib, tempfile
    >>> with tempfile.TemporaryDirectory() as tmp:
    ...     path = pathlib.Path(tmp) / "rig.csv"
    ...     _ = path.write_text("velocity [mm/s],angular_velocity [rad/s],rail_force [N]\\n"
    ...                         "20,0.25,1.5\\n20,0.1,-3\\n20,0.1,oops\\n")
    ...     d = read_rig_data(path, radius=0.1, on_bad_row="skip")
    >>> d.slip.round(12), d.drawbar_pull, d.slip_source
    (array([ 0.2, -0.5]), array([ 1.5, -3. ]), 'velocities')
    >>> d.skipped
    ((4, "rail_force is not a number: 'oops'"),)
    """
    origin = str(path)
    try:
        text = Path(path).read_text(encoding="utf-8-sig")  # with or without a BOM
    except OSError as exc:
        raise RigDataError(f"{origin}: cannot read the rig data: {exc.strerror or exc}") from None
    except UnicodeDecodeError:
        raise RigDataError(f"{origin}: not a UTF-8 text file") from None
    return parse_rig_csv(text, radius=radius, on_bad_row=on_bad_row, origin=origin)
