"""Write the exported C project: :func:`export_c`.

The folder is written whole or not at all: everything is generated into a temporary
sibling folder, which is renamed to ``out_dir`` at the end (an existing non-empty
``out_dir`` is refused unless ``force``, and then replaced in one rename).
"""

from __future__ import annotations

import dataclasses
import os
import re
import shutil
import tempfile
from dataclasses import dataclass
from pathlib import Path

from ...common.errors import InputError
from ...common.version import __version__
from ...model.soil import Soil
from ...model.wheel import Wheel
from ..codegen import qp_nonzeros_function, table_function
from ..dynamics import plant_step_function
from ..ocp import OCPSettings
from ..simulate import Scenario
from . import qpdata
from .cdata import (
    data_sources,
    generate_function,
    generate_functions,
    scenario_source,
    soil_documentation,
)

#: The C sources shipped with every export (package data, tracopt/mpc/export/csrc).
SOURCES = Path(__file__).parent / "csrc"
#: Compiler flags of the exported Makefile: portable (no -march=native; measured wrong
#: results of one generated function with it, docs/mpc.md), optimised.
DEFAULT_CFLAGS = "-O3 -fno-math-errno"
#: The controller library's sources (the demo adds demo.c, the clock and the plant).
LIBRARY = ("tracopt_mpc.c", "tracopt_dqp.c", "tracopt_mpc_data.c", "tracopt_mpc_qpdata.c")
_SAFE_FLAGS = re.compile(r"^[\w\-=.,+/: ]*$")


@dataclass(frozen=True)
class ExportResult:
    """What :func:`export_c` wrote.

    Attributes
    ----------
    folder : pathlib.Path
        The project folder.
    files : tuple of str
        Its files.
    settings : OCPSettings
        The controller's settings (with the wheel of the export).
    cflags : str
        The Makefile's default CFLAGS.
    demo : bool
        Whether the demo (and its C plant and scenario) is part of it.
    """

    folder: Path
    files: tuple
    settings: OCPSettings
    cflags: str
    demo: bool


def _checked(settings, wheel, soil, out_dir, scenario, cflags, force, demo, title) -> tuple:
    """The export's arguments, validated (one InputError naming the bad one)."""
    if not isinstance(settings, OCPSettings):
        raise InputError(f"settings must be a tracopt.mpc.OCPSettings, got "
                         f"{type(settings).__name__}")
    if not isinstance(wheel, Wheel):
        raise InputError(f"wheel must be a tracopt.Wheel, got {type(wheel).__name__}")
    if not isinstance(soil, Soil):
        raise InputError(f"soil must be a tracopt.Soil, got {type(soil).__name__}")
    if not isinstance(out_dir, (str, os.PathLike)) or not str(out_dir):
        raise InputError(f"out_dir must be a folder name, got {out_dir!r}")
    if scenario is not None and not isinstance(scenario, Scenario):
        raise InputError(f"scenario must be a tracopt.mpc.Scenario or None, got "
                         f"{type(scenario).__name__}")
    if cflags is None:
        cflags = DEFAULT_CFLAGS
    if not isinstance(cflags, str) or not _SAFE_FLAGS.match(cflags):
        raise InputError(f"cflags must be compiler flags (letters, digits and - = . , + / : "
                         f"separated by spaces), got {cflags!r}")
    for name, value in (("force", force), ("demo", demo)):
        if not isinstance(value, bool):
            raise InputError(f"{name} must be True or False, got {value!r}")
    if not isinstance(title, str) or "\n" in title:
        raise InputError(f"title must be one line of text, got {title!r}")
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise InputError(f"out_dir {str(out)!r} exists and is not a folder")
    if out.is_dir() and any(out.iterdir()) and not force:
        raise InputError(f"out_dir {str(out)!r} exists and is not empty (force=True, or "
                         f"--force, replaces it)")
    dyn = dataclasses.replace(settings.dynamics, wheel=wheel)
    settings = dataclasses.replace(settings, dynamics=dyn)
    if scenario is None:  # the stuck-risk scenario of docs/mpc.md on this soil
        scenario = Scenario(soil, duration=8.0, external_force=((0.0, 3.0),), initial_slip=0.2)
    return settings, out, scenario, cflags


def export_c(settings: OCPSettings, wheel: Wheel, soil: Soil, out_dir, *,
             scenario: Scenario | None = None, cflags: str | None = None, force: bool = False,
             demo: bool = True, title: str = "") -> ExportResult:
    """Write the RTI controller of ``settings`` as a self-contained C project.

    Parameters
    ----------
    settings : OCPSettings
        The controller (the OCP, its prediction model and ``prediction_forces``).
    wheel : Wheel
        The wheel the controller is for: it replaces ``settings.dynamics.wheel``.
    soil : Soil
        The soil of the export: recorded in ``tracopt_mpc_data.h`` and, without
        ``scenario``, the soil of the demo. The controller takes its soil at run time
        (``tracopt_mpc_set_soil``).
    out_dir : str or path
        The project folder; it must not exist or be empty, unless ``force``.
    scenario : Scenario, optional
        The demo's closed loop (default: the stuck-risk scenario of docs/mpc.md on
        ``soil``: 8 s, F_ext = 3 N, v_ref = 0.1 m/s, initial slip 0.2).
    cflags : str, optional
        Default CFLAGS of the Makefile (:data:`DEFAULT_CFLAGS`, portable).
    force : bool
        Replace a non-empty ``out_dir``.
    demo : bool
        Include the demo (its C plant and scenario); without it the project is the
        controller library only.
    title : str
        The demo's title line.

    Returns
    -------
    ExportResult

    Raises
    ------
    InputError
        For a bad argument (one message naming it and what is allowed).

    Notes
    -----
    The project (README.md in it): ``tracopt_mpc.h`` (the API, every argument with its
    unit, the status codes, the fallback torque), ``tracopt_mpc.c`` (the step),
    ``tracopt_dqp.c/.h`` (condensed QP and interior point), ``tracopt_mpc_data.c/.h``
    (sizes, settings, index tables), ``tracopt_mpc_qpdata.c/.h`` (CasADi: the QP data of a
    step; with ``prediction_forces="table"`` a C driver around the generated stages and
    assembly ``tracopt_mpc_qpstages.c/.h``, :mod:`tracopt.mpc.export.qpdata`),
    ``tracopt_mpc_table.c/.h`` (CasADi: soil -> force table, with
    ``prediction_forces="table"``), ``tracopt_mpc_clock.c/.h`` (timing, POSIX), the
    demo ``demo.c``, ``demo_scenario.h`` and ``tracopt_mpc_plant.c/.h`` (CasADi: the
    accurate plant), a Makefile (static library, shared library, demo).

    Examples
    --------
    Not run here (it generates code and computes tractive limits):

    >>> import tracopt
    >>> from tracopt.mpc import OCPSettings, export_c
    >>> res = export_c(OCPSettings(prediction_forces="table"), tracopt.Wheel(0.1, 0.1),
    ...                tracopt.soils.get("lunar"), "mpc_c")  # doctest: +SKIP
    >>> sorted(res.files)[:3]  # doctest: +SKIP
    ['Makefile', 'README.md', 'demo.c']
    """
    settings, out, scenario, cflags = _checked(settings, wheel, soil, out_dir, scenario,
                                               cflags, force, demo, title)
    parent = out.resolve().parent
    parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}.tmp-", dir=parent))
    try:
        _write(tmp, settings, soil, scenario, cflags, demo, title)
        files = tuple(sorted(p.name for p in tmp.iterdir()))
        _replace(tmp, out.resolve())
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return ExportResult(out, files, settings, cflags, demo)


def _replace(new: Path, out: Path) -> None:
    """Move the folder ``new`` to ``out`` (replacing an old ``out`` whole)."""
    os.chmod(new, 0o755)
    if not out.exists():
        os.replace(new, out)
        return
    old = Path(tempfile.mkdtemp(prefix=f".{out.name}.old-", dir=out.parent))
    os.replace(out, old / "x")
    try:
        os.replace(new, out)
    except BaseException:
        os.replace(old / "x", out)
        raise
    finally:
        shutil.rmtree(old, ignore_errors=True)


def _write(folder: Path, settings, soil, scenario, cflags, demo, title) -> None:
    """Generate and copy the project's files into ``folder``."""
    table = settings.prediction_forces == "table"
    library = list(LIBRARY)
    if table:  # the QP data: a C driver around generated stages (tracopt.mpc.export.qpdata)
        sizes = generate_functions(qpdata.stage_functions(settings), qpdata.STAGES, folder)
        (folder / "tracopt_mpc_qpdata.h").write_text(qpdata.driver_header(settings, sizes))
        (folder / "tracopt_mpc_qpdata.c").write_text((SOURCES / qpdata.DRIVER).read_text())
        generate_function(table_function(settings), "tracopt_mpc_table", folder)
        library += [f"{qpdata.STAGES}.c", "tracopt_mpc_table.c"]
    else:
        generate_function(qp_nonzeros_function(settings), "tracopt_mpc_qpdata", folder)
    header, source = data_sources(settings, soil)
    (folder / "tracopt_mpc_data.h").write_text(header)
    (folder / "tracopt_mpc_data.c").write_text(source)
    soil_doc = "".join(f" *   [{i}] {name} [{unit}]\n" for i, name, unit in soil_documentation())
    names = ["tracopt_mpc.h", "tracopt_mpc.c", "tracopt_dqp.h", "tracopt_dqp.c",
             "tracopt_mpc_clock.h", "tracopt_mpc_clock.c", "Makefile", "README.md"]
    if demo:
        names.append("demo.c")
        dyn = settings.dynamics
        plant = plant_step_function(dyn, settings.dt, scenario.plant_substeps, symbolic=True)
        generate_function(plant, "tracopt_mpc_plant", folder)
        (folder / "demo_scenario.h").write_text(
            scenario_source(settings, scenario, title or "tracopt exported controller demo"))
    fill = {"@TRACOPT_VERSION@": __version__, "@N_SOIL@": str(len(Soil.parameter_names)),
            "@SOIL_DOC@": soil_doc, "@CFLAGS@": cflags, "@LIB_SRC@": " ".join(library),
            "@FORCES@": settings.prediction_forces, "@HORIZON@": str(settings.horizon)}
    for name in names:
        text = (SOURCES / name).read_text()
        for key, value in fill.items():
            text = text.replace(key, value)
        if name == "Makefile" and not demo:
            text = text.replace("all: libtracopt_mpc.a demo", "all: libtracopt_mpc.a")
        (folder / name).write_text(text)
