"""The RTI controller as a self-contained C project: :func:`export_c`.

:func:`~tracopt.mpc.export.project.export_c` writes the generated C of the QP data
(:mod:`tracopt.mpc.export.cdata`), the condensed dense QP solver, the controller step and
its documented header, a demo and a Makefile (the C sources under ``csrc/``, package
data). :class:`tracopt.mpc.ccontroller.CController` builds and runs the same project from
Python. See docs/mpc.md, "Deploying the controller".
"""

from .project import DEFAULT_CFLAGS, ExportResult, export_c

__all__ = ["DEFAULT_CFLAGS", "ExportResult", "export_c"]
