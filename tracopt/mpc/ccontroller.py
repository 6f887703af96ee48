"""The exported C controller, run from Python: :class:`CController` (ctypes).

The controller of :func:`tracopt.mpc.export_c` for some settings, built as a shared
library with the exported Makefile (``make shared``: its own CFLAGS, the flags a user
ships), cached on disk, loaded with ctypes, stepped from
:func:`tracopt.mpc.simulate` like every other controller. It is the Python RTI
(:class:`tracopt.mpc.rti.RTI`) step for step: the same OCP, linearisation point, QP and
fallback; only the QP solver differs (the C library's condensed interior point instead
of OSQP). Each step's time is measured in C as well (``clock_gettime`` around
``tracopt_mpc_step``): :attr:`CController.c_step_us`.

The build cache: ``<cache>/mpc-c/<key>/`` (:func:`tracopt.numeric.compile.cache_dir`),
the key a hash of the exported sources, the compiler and the flags; a build goes into a
temporary sibling folder renamed when complete (whole or not at all).
"""

from __future__ import annotations

import ctypes
import hashlib
import os
import shutil
import subprocess
import tempfile
import time
from functools import cache
from pathlib import Path

import numpy as np

from ..common.errors import InputError, TracoptError
from ..model.soil import Soil
from ..numeric.compile import cache_dir, compiler
from .layout import initial_guess, layout
from .ocp import OCPSettings
from .step import StepResult

#: Status strings of the C status codes (tracopt_mpc.h); OSQP's words where they mean the same.
STATUS = {0: "solved", 1: "maximum iterations reached", 2: "not solved (numerical)",
          3: "bad input", 4: "no soil", 5: "bad structure"}


class BuildError(TracoptError, RuntimeError):
    """The C controller could not be built (no compiler or make, or a failed build)."""


class _Options(ctypes.Structure):
    _fields_ = [("tol", ctypes.c_double), ("max_iter", ctypes.c_int), ("shift_plan", ctypes.c_int),
                ("warm_start", ctypes.c_int)]


class _Params(ctypes.Structure):
    _fields_ = [("speed_reference", ctypes.c_double), ("external_force", ctypes.c_double),
                ("bound", ctypes.c_double)]


class _Info(ctypes.Structure):
    _fields_ = [("status", ctypes.c_int), ("iterations", ctypes.c_int),
                ("qp_residual", ctypes.c_double), ("qp_mu", ctypes.c_double)]


def build_tools() -> tuple:
    """(C compiler, make) on this machine, or a BuildError naming what is missing."""
    cc, make = compiler(), shutil.which("make")
    if cc is None or make is None:
        missing = " and ".join(n for n, v in (("a C compiler", cc), ("make", make)) if v is None)
        raise BuildError(f"the C controller needs {missing} (none found on the PATH)")
    return cc, make


def _key(folder: Path, cc: str, cflags: str) -> str:
    h = hashlib.sha256()
    for p in sorted(folder.iterdir()):
        h.update(p.name.encode() + b"\0" + p.read_bytes() + b"\0")
    h.update(cc.encode() + b"\0" + cflags.encode())
    return h.hexdigest()[:16]


@cache
def built_library(settings: OCPSettings, cflags: str | None = None) -> Path:
    """The shared library of the exported controller of ``settings`` (built if not cached).

    :func:`tracopt.mpc.export_c` (without the demo) into a temporary folder, keyed by
    the hash of its files, the compiler and the flags; ``make shared`` with
    ``CFLAGS`` = ``cflags`` (default: the Makefile's own,
    :data:`tracopt.mpc.export.DEFAULT_CFLAGS`). Returns ``<folder>/libtracopt_mpc.so``.

    Raises
    ------
    BuildError
        Without a compiler or make, or if the build fails (with the compiler's message).
    """
    from .export import DEFAULT_CFLAGS, export_c

    cc, make = build_tools()
    flags = DEFAULT_CFLAGS if cflags is None else cflags
    root = cache_dir() / "mpc-c"
    root.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(dir=root, prefix=".export-") as tmp:
        src = Path(tmp) / "src"
        export_c(settings, settings.dynamics.wheel, _any_soil(), src, cflags=flags, demo=False)
        key = _key(src, cc, flags)
        target = root / key
        lib = target / "libtracopt_mpc.so"
        if lib.exists():
            return lib
        env = {**os.environ, "CC": cc}
        result = subprocess.run([make, "-C", str(src), "shared", f"CFLAGS={flags}"],
                                capture_output=True, text=True, env=env, check=False)
        if result.returncode != 0:
            raise BuildError(f"building the C controller failed: "
                             f"{(result.stderr or result.stdout).strip()[-400:]}")
        try:
            os.replace(src, target)  # whole or not at all (another process may have won)
        except OSError:
            if not lib.exists():
                raise
    return lib


def _any_soil() -> Soil:
    """The soil recorded in a cached build (not part of the controller: set at run time)."""
    from ..model import soils

    return soils.get("lunar")


class CController:
    """The exported C controller (:func:`tracopt.mpc.export_c`) as a tracopt controller.

    Parameters
    ----------
    settings : OCPSettings
        The controller (as for :class:`tracopt.mpc.rti.RTI`).
    tol : float
        Interior-point tolerance (scaled units of the QP, ``tracopt_mpc_options.tol``).
    max_iter : int
        Interior-point iteration cap a step.
    warm_start : bool
        Start the interior point from the last solved QP's slacks and multipliers
        (``tracopt_mpc_options.warm_start``; 2-3 iterations a step instead of 5, the same
        solution to ``tol``); False: always the cold start.
    cflags : str, optional
        Compiler flags of the build (default: those of the exported Makefile).

    Attributes
    ----------
    c_step_us : list of float
        The wall time of each step since :meth:`reset`, measured in C around
        ``tracopt_mpc_step`` [us] (the soil's table, if rebuilt, is not part of it).
    set_soil_us : list of float
        The time of each ``tracopt_mpc_set_soil`` call since :meth:`reset` [us].
    memory_bytes : int
        sizeof(tracopt_mpc_mem): the controller's whole memory.

    Notes
    -----
    ``step`` calls ``tracopt_mpc_set_soil`` when the soil's parameters change (the
    table of ``prediction_forces="table"`` is rebuilt there, outside the C step time,
    inside the wrapper's ``solve_time``).

    Examples
    --------
    Not run here (it generates and compiles C code):

    >>> import tracopt
    >>> from tracopt.mpc import CController, OCPSettings
    >>> c = CController(OCPSettings(prediction_forces="table"))  # doctest: +SKIP
    >>> res = c.step([0.1, 1.45, 0.028], 3.0, 0.1, 3.0, tracopt.soils.get("lunar"), 0.5)
    ... # doctest: +SKIP
    >>> res.success, res.status  # doctest: +SKIP
    (True, 'solved')
    """

    name = "rti-c"

    def __init__(self, settings: OCPSettings, *, tol: float = 1e-6, max_iter: int = 30,
                 warm_start: bool = True, cflags: str | None = None):
        if not isinstance(settings, OCPSettings):
            raise InputError(f"settings must be a tracopt.mpc.OCPSettings, got "
                             f"{type(settings).__name__}")
        if not (isinstance(tol, (int, float)) and np.isfinite(tol) and tol > 0):
            raise InputError(f"tol must be a number > 0, got {tol!r}")
        if isinstance(max_iter, bool) or not isinstance(max_iter, int) or max_iter < 1:
            raise InputError(f"max_iter must be an integer >= 1, got {max_iter!r}")
        if not isinstance(warm_start, bool):
            raise InputError(f"warm_start must be True or False, got {warm_start!r}")
        self.settings = settings
        self.library = built_library(settings, cflags)
        lib = self._lib = ctypes.CDLL(str(self.library))
        ptr, dbl = ctypes.c_void_p, ctypes.POINTER(ctypes.c_double)
        lib.tracopt_mpc_mem_size.restype = ctypes.c_ulong
        lib.tracopt_mpc_init.argtypes = [ptr, ctypes.POINTER(_Options)]
        lib.tracopt_mpc_set_options.argtypes = [ptr, ctypes.POINTER(_Options)]
        lib.tracopt_mpc_set_soil_timed.argtypes = [ptr, dbl, dbl]
        lib.tracopt_mpc_step_timed.argtypes = [ptr, dbl, ctypes.c_double,
                                               ctypes.POINTER(_Params), dbl,
                                               ctypes.POINTER(_Info), dbl]
        lib.tracopt_mpc_reset.argtypes = [ptr]
        lib.tracopt_mpc_set_guess.argtypes = [ptr, dbl]
        lib.tracopt_mpc_plan.argtypes = [ptr]
        lib.tracopt_mpc_plan.restype = dbl
        self.memory_bytes = int(lib.tracopt_mpc_mem_size())
        self._mem = (ctypes.c_double * (self.memory_bytes // 8 + 1))()
        self._options = _Options(float(tol), max_iter, 1, int(warm_start))
        status = lib.tracopt_mpc_init(self._mem, ctypes.byref(self._options))
        if status != 0:
            raise BuildError(f"tracopt_mpc_init failed: {STATUS.get(status, status)}")
        self._lay = layout(settings)
        self._x = (ctypes.c_double * 3)()
        self._u = ctypes.c_double()
        self._us = ctypes.c_double()
        self._params = _Params()
        self._info = _Info()
        self._soil_vector = None
        self._soil = None
        self.reset()

    def reset(self):
        """Forget the plan (the soil stays set) and the recorded times."""
        self._lib.tracopt_mpc_reset(self._mem)
        self.c_step_us = []
        self.set_soil_us = []

    def _plan(self):
        p = self._lib.tracopt_mpc_plan(self._mem)
        return None if not p else np.ctypeslib.as_array(p, (self._lay.n_w,)).copy()

    def step(self, x, u_prev, v_ref, f_ext, soil, bound, *, shift_guess: bool = True,
             guess=None) -> StepResult:
        """One step (arguments and result as :meth:`tracopt.mpc.rti.RTI.step`)."""
        t0 = time.perf_counter()
        lib, lay = self._lib, self._lay
        if soil is not self._soil:
            vector = np.asarray(soil.parameter_vector(), float)
            if self._soil_vector is None or not np.array_equal(vector, self._soil_vector):
                status = lib.tracopt_mpc_set_soil_timed(
                    self._mem, vector.ctypes.data_as(ctypes.POINTER(ctypes.c_double)),
                    ctypes.byref(self._us))
                if status != 0:
                    raise InputError(f"the soil was refused by tracopt_mpc_set_soil: "
                                     f"{STATUS.get(status, status)}")
                self.set_soil_us.append(self._us.value)
                self._soil_vector = vector
            self._soil = soil
        if int(shift_guess) != self._options.shift_plan:
            self._options.shift_plan = int(bool(shift_guess))
            lib.tracopt_mpc_set_options(self._mem, ctypes.byref(self._options))
        if guess is not None:
            w = np.ascontiguousarray(guess, float)
            if w.shape != (lay.n_w,):
                raise InputError(f"guess must have {lay.n_w} entries, got shape {w.shape}")
            lib.tracopt_mpc_set_guess(self._mem, w.ctypes.data_as(ctypes.POINTER(ctypes.c_double)))
        xs = np.asarray(x, float).ravel()
        for i in range(3):
            self._x[i] = xs[i]
        self._params.speed_reference, self._params.external_force = v_ref, f_ext
        self._params.bound = bound
        status = lib.tracopt_mpc_step_timed(self._mem, self._x, float(u_prev),
                                            ctypes.byref(self._params), ctypes.byref(self._u),
                                            ctypes.byref(self._info), ctypes.byref(self._us))
        self.c_step_us.append(self._us.value)
        plan = self._plan()
        if plan is None:
            plan = initial_guess(self.settings, xs, u_prev) if guess is None else np.array(guess)
        return StepResult(float(self._u.value), status == 0, STATUS.get(status, str(status)),
                          time.perf_counter() - t0, int(self._info.iterations), plan)
