"""The built-in soil database: named parameter sets, each with its source.

The database is the CSV file ``tracopt/model/data/soils.csv``, one soil a row, in SI units
(the header states them). It holds the two nominal soils of the paper [1] (``dry-sand``,
``lunar``) and the Bekker-form terrain values of Wong's table [2] (``dry-sand-lll``,
``clayey-soil-thailand-38``, ``snow-us``, ...). Every row carries a full citation
(``source``) and says which values were assumed or converted (``notes``); see
``docs/soils.md`` for the table, the provenance of each row and how to add a soil.

>>> from tracopt import soils
>>> soils.get("dry-sand").friction_angle
28.0
>>> soils.names()[:2]
['dry-sand', 'lunar']

All sets are in Bekker's form, p = (k_c / b + k_phi) z^n, the form the model uses,
Eq. (5) in [1]. Sets published in Reece's form, p = (k_c' c + k_phi' gamma b)(z / b)^n,
have other units and meanings and must be converted before they are added.

References
----------
.. [1] K. Nagaoka, N. Mizukami, T. Kubota, "Prediction of Tractive Limitations of a
   Rigid Wheel on Loose Soil", 2012 (Tables 1 and 2; their k_c/k_phi labels are
   swapped, see docs/model.md).
.. [2] J. Y. Wong, *Theory of Ground Vehicles*, 3rd ed., Wiley, 2001, and 4th ed.,
   Wiley, 2008, Table 2.3.
"""

from __future__ import annotations

import csv
import difflib
import functools
import io
import os
import re
from dataclasses import dataclass
from importlib import resources

from ..common.errors import InputError
from .soil import Soil

__all__ = [
    "COLUMNS",
    "OPTIONAL",
    "UNITS",
    "SoilDataError",
    "SoilRecord",
    "UnknownSoilError",
    "citation",
    "get",
    "names",
    "read_soils",
    "record",
    "table",
]

#: The columns of the soil file, in order, with the unit each numeric column is stored in.
#: The header cell of a column with a unit reads ``"<column> [<unit>]"``.
UNITS: dict[str, str | None] = {
    "name": None,
    "description": None,
    "n": "-",
    "k_c": "N/m^(n+1)",
    "k_phi": "N/m^(n+2)",
    "cohesion": "Pa",
    "friction_angle": "deg",
    "shear_deformation_modulus": "m",
    "c1": "-",
    "c2": "-",
    "n_slip_driving": "-",
    "n_slip_braking": "-",
    "source": None,
    "notes": None,
}

#: Column names in file order.
COLUMNS: tuple[str, ...] = tuple(UNITS)
#: Columns a file may leave out (header and rows): the slopes of the slip-dependent
#: sinkage exponent n(s) (Ding et al., 2011), 0 when absent or empty.
OPTIONAL: tuple[str, ...] = ("n_slip_driving", "n_slip_braking")

_NUMERIC = Soil.parameter_names
_REQUIRED_TEXT = ("description", "source")
_NAME = re.compile(r"[a-z0-9]+(?:-[a-z0-9]+)*\Z")
_BUILTIN = "data/soils.csv"


def _header_cell(column: str) -> str:
    unit = UNITS[column]
    return column if unit is None else f"{column} [{unit}]"


class SoilDataError(InputError):
    """A soil file that cannot be read: names the file, the line and the column.

    Attributes
    ----------
    origin : str
        The file (path or description) the text came from.
    line : int
        1-based line number where the offending record starts.
    column : str or None
        The offending column, or None when the fault is not in one column.
    reason : str
        What is wrong, without the location.
    """

    def __init__(self, origin: str, line: int, column: str | None, reason: str) -> None:
        self.origin = origin
        self.line = line
        self.column = column
        self.reason = reason
        where = f"{origin}, line {line}" + (f", column {column!r}" if column else "")
        super().__init__(f"{where}: {reason}")


class UnknownSoilError(KeyError, InputError):
    """A soil name that is not in the database; the message lists the valid names.

    It is both a :class:`KeyError` (a failed look-up) and a :class:`ValueError` (a bad
    argument), so either can be caught.
    """

    def __str__(self) -> str:  # KeyError would print the repr of the message
        return str(self.args[0]) if self.args else ""


@dataclass(frozen=True)
class SoilRecord:
    """One row of a soil file: the validated soil with its documentation.

    Parameters
    ----------
    name : str
        Kebab-case identifier, e.g. ``"dry-sand"``.
    description : str
        What the soil is (origin, moisture content).
    soil : Soil
        The parameters, in SI units, with ``soil.name == name``.
    source : str
        Full citation of where the values come from.
    notes : str
        Which values were converted, assumed or cross-checked (may be empty).
    """

    name: str
    description: str
    soil: Soil
    source: str
    notes: str

    def as_dict(self) -> dict[str, str | float]:
        """All columns of the row, keyed by :data:`COLUMNS` (numbers in the file's SI units).

        Returns
        -------
        dict
            ``{"name": ..., "description": ..., "n": ..., "k_c": ..., ..., "source": ...,
            "notes": ...}`` in file order; ``friction_angle`` in degrees.
        """
        row: dict[str, str | float] = {"name": self.name, "description": self.description}
        for column in _NUMERIC:
            row[column] = getattr(self.soil, column)
        row["source"] = self.source
        row["notes"] = self.notes
        return row


def _parse(text: str, origin: str) -> list[SoilRecord]:
    """Parse the text of a soil file; raise :class:`SoilDataError` on the first fault."""
    reader = csv.reader(io.StringIO(text), strict=True)
    records: list[SoilRecord] = []
    first_line: dict[str, int] = {}
    columns = COLUMNS
    header_seen = False
    end = 0
    while True:
        start = end + 1
        try:
            row = next(reader)
        except StopIteration:
            break
        except csv.Error as exc:
            raise SoilDataError(origin, start, None, f"malformed CSV: {exc}") from None
        end = reader.line_num
        if not row or all(not cell.strip() for cell in row):
            continue  # blank line
        cells = [cell.strip() for cell in row]
        if not header_seen:
            columns = _check_header(cells, origin, start)
            header_seen = True
            continue
        if len(cells) != len(columns):
            if len(cells) < len(columns):
                column = columns[len(cells)]
                reason = (f"{len(cells)} fields, expected {len(columns)}: "
                          f"column {column!r} and after are missing")
            else:
                column = None
                reason = f"{len(cells)} fields, expected {len(columns)}: extra fields at the end"
            raise SoilDataError(origin, start, column, reason)
        fields = dict(zip(columns, cells))
        records.append(_record(fields, origin, start, first_line))
    if not header_seen:
        raise SoilDataError(origin, 1, None, "empty file: no header row")
    return records


def _check_header(cells: list[str], origin: str, line: int) -> tuple[str, ...]:
    """The columns of a file from its header: :data:`COLUMNS`, or those without the
    :data:`OPTIONAL` ones; anything else is a :class:`SoilDataError`."""
    columns = COLUMNS
    optional_cell = _header_cell(OPTIONAL[0])
    if optional_cell not in cells:  # a file without the optional columns
        columns = tuple(c for c in COLUMNS if c not in OPTIONAL)
    expected = [_header_cell(c) for c in columns]
    for i, want in enumerate(expected):
        got = cells[i] if i < len(cells) else None
        if got != want:
            shown = "nothing" if got is None else repr(got)
            raise SoilDataError(origin, line, columns[i],
                                f"header cell {i + 1} must be {want!r}, got {shown}")
    if len(cells) > len(expected):
        raise SoilDataError(origin, line, None,
                            f"header has {len(cells)} cells, expected {len(expected)}: "
                            f"{', '.join(expected)}")
    return columns


def _record(fields: dict[str, str], origin: str, line: int,
            first_line: dict[str, int]) -> SoilRecord:
    name = fields["name"]
    if not _NAME.match(name):
        raise SoilDataError(origin, line, "name",
                            f"name must be kebab-case (lower-case letters, digits and single "
                            f"hyphens, e.g. 'dry-sand'), got {name!r}")
    if name in first_line:
        raise SoilDataError(origin, line, "name",
                            f"duplicate name {name!r}, first defined on line {first_line[name]}")
    for column in _REQUIRED_TEXT:
        if not fields[column]:
            what = "a full citation" if column == "source" else "a description"
            raise SoilDataError(origin, line, column, f"{column} is empty; every row needs {what}")
    values: dict[str, float] = {}
    for column in _NUMERIC:
        cell = fields.get(column, "")
        if not cell and column in OPTIONAL:
            values[column] = 0.0  # constant sinkage exponent
            continue
        if not cell:
            raise SoilDataError(origin, line, column, f"{column} is empty")
        try:
            values[column] = float(cell)
        except ValueError:
            raise SoilDataError(origin, line, column,
                                f"{column} must be a number in {UNITS[column]}, got {cell!r}") from None
    try:
        soil = Soil(**values, name=name)
    except ValueError as exc:
        message = str(exc)
        column = next((c for c in _NUMERIC if re.match(rf"{re.escape(c)}\b", message)), None)
        raise SoilDataError(origin, line, column, message) from None
    first_line[name] = line
    return SoilRecord(name=name, description=fields["description"], soil=soil,
                      source=fields["source"], notes=fields["notes"])


def read_soils(path: str | os.PathLike) -> list[SoilRecord]:
    """Read and validate a soil file in the format of the built-in database.

    Parameters
    ----------
    path : str or path-like
        A UTF-8 CSV file whose header is exactly that of ``tracopt/model/data/soils.csv``
        (:data:`COLUMNS` with their units, e.g. ``cohesion [Pa]``), with or without the
        :data:`OPTIONAL` columns ``n_slip_driving [-],n_slip_braking [-]`` after
        ``c2 [-]`` (absent or empty: 0, a constant sinkage exponent). Blank lines are
        ignored.

    Returns
    -------
    list of SoilRecord
        The rows in file order, each with a validated :class:`~tracopt.Soil`.

    Raises
    ------
    SoilDataError
        On the first malformed row: a wrong header or unit, a wrong number of fields,
        a name that is not kebab-case or is repeated, an empty description or source,
        a cell that is not a number, or a value the :class:`~tracopt.Soil` record
        rejects. The message names the file, the line and the column, e.g.
        ``soils.csv, line 4, column 'friction_angle': friction_angle must be in
        (0, 90) degrees, got 95``.
    OSError
        If the file cannot be opened.
    """
    path = os.fspath(path)
    with open(path, encoding="utf-8-sig", newline="") as f:
        text = f.read()
    return _parse(text, origin=str(path))


@functools.cache
def _database() -> tuple[SoilRecord, ...]:
    text = (resources.files(__package__) / _BUILTIN).read_text(encoding="utf-8-sig")
    return tuple(_parse(text, origin=f"{__package__}/{_BUILTIN}"))


@functools.cache
def _index() -> dict[str, SoilRecord]:
    return {r.name: r for r in _database()}


def names() -> list[str]:
    """Names of the built-in soils, in file order.

    Returns
    -------
    list of str
        Kebab-case names, the paper's soils first: ``['dry-sand', 'lunar', ...]``.

    Examples
    --------
    >>> names()[:3]
    ['dry-sand', 'lunar', 'dry-sand-lll']
    """
    return [r.name for r in _database()]


def record(name: str) -> SoilRecord:
    """The full built-in row of a soil: parameters, description, source and notes.

    Parameters
    ----------
    name : str
        A name from :func:`names`.

    Returns
    -------
    SoilRecord

    Raises
    ------
    UnknownSoilError
        If ``name`` is not a built-in soil; the message lists the valid names.
    """
    try:
        return _index()[name]
    except (KeyError, TypeError):
        valid = names()
        close = difflib.get_close_matches(str(name), valid, n=3) if isinstance(name, str) else []
        hint = f"; did you mean {', '.join(repr(c) for c in close)}?" if close else "."
        raise UnknownSoilError(f"unknown soil {name!r}{hint} Valid names: {', '.join(valid)}") from None


def get(name: str) -> Soil:
    """A built-in soil by name.

    Parameters
    ----------
    name : str
        A name from :func:`names`, e.g. ``"dry-sand"`` (the paper's Table 1) or
        ``"lunar"`` (Table 2).

    Returns
    -------
    Soil
        The validated parameters in SI units (friction angle in degrees), with
        ``Soil.name`` set to ``name``. Use :meth:`Soil.replace` for variations.

    Raises
    ------
    UnknownSoilError
        If ``name`` is not a built-in soil; the message lists the valid names.

    Examples
    --------
    >>> soil = get("lunar")
    >>> soil.cohesion, soil.friction_angle, soil.shear_deformation_modulus
    (170.0, 35.0, 0.0178)
    >>> get("dry-snad")
    Traceback (most recent call last):
    ...
    tracopt.model.soils.UnknownSoilError: unknown soil 'dry-snad'; did you mean 'dry-sand'...
    """
    return record(name).soil


def citation(name: str) -> str:
    """The full citation of a built-in soil's values.

    Parameters
    ----------
    name : str
        A name from :func:`names`.

    Returns
    -------
    str
        The ``source`` column of that row.

    Raises
    ------
    UnknownSoilError
        If ``name`` is not a built-in soil.
    """
    return record(name).source


def table() -> list[dict[str, str | float]]:
    """The built-in database as a list of rows, all columns included.

    Returns
    -------
    list of dict
        One dict a soil, in file order, keyed by :data:`COLUMNS` (``name``,
        ``description``, the numeric parameters in the units of :data:`UNITS`,
        ``source``, ``notes``). The dicts are fresh copies.
    """
    return [r.as_dict() for r in _database()]
