"""Compiled numeric evaluation of CasADi functions, cached on disk.

Both compiled back ends of tracopt, CasADi's generated C (:func:`compiled`) and the
SIMD kernels of :mod:`tracopt.numeric.simd`, go through one cache,
:func:`shared_library`:

* the key is a hash of the C source, the compiler flags, the compiler and the CPU
  (:func:`cache_key`; ``-march=native`` code belongs to the CPU it was built on);
* a library is built into a temporary file in the cache folder and renamed to its
  final name ``<name>_<key>.so`` in one step (``os.replace``), so that a library is
  there whole or not at all, also when several processes build it at once;
* the temporary files are removed on any failure (a failed compilation, an
  interrupt or, under the command line, SIGTERM: see :mod:`tracopt.common.interrupts`;
  a missing compiler program); those of a process killed outright (SIGKILL) never
  match a library's name and are removed by a later build once a day old;
* a cache folder that cannot be created or written (``TRACOPT_CACHE_DIR`` naming a
  file, a read-only folder) is an :class:`tracopt.common.errors.OutputError` that says
  how to fix it;
* a build that fails is reported by one ``RuntimeWarning`` per function (the caller
  then falls back to a slower path with the same results).

For :func:`compiled`, a ``casadi.Function`` built in SX is turned into C code
(``Function.generate``), compiled with the system C compiler into a shared library and
loaded with ``casadi.external``; later processes reuse the library at no cost. Where no
compiler is found, or compilation fails, the SX function itself is used (slower, same
results).

The cache folder is ``$TRACOPT_CACHE_DIR`` or ``~/.cache/tracopt``; set
``TRACOPT_NO_COMPILE=1`` to skip compilation altogether.
"""

from __future__ import annotations

import hashlib
import os
import platform
import shutil
import subprocess
import sys
import tempfile
import warnings
from pathlib import Path
from typing import Sequence

import casadi as ca

from ..common.errors import OutputError

#: Flags for the shared library. No -ffast-math: NaN must propagate.
#: -fno-semantic-interposition lets the compiler inline CasADi's helper functions.
CFLAGS = ("-O3", "-fPIC", "-shared", "-march=native", "-fno-semantic-interposition",
          "-fno-math-errno")

#: Names of the libraries whose failed build was already reported (one warning each).
_WARNED: set[str] = set()

#: Age [s] after which a temporary file of a build is taken for a killed build's.
STALE_AGE = 86400.0


def cache_dir() -> Path:
    """Folder of the compiled artefacts (``$TRACOPT_CACHE_DIR`` or ``~/.cache/tracopt``)."""
    return Path(os.environ.get("TRACOPT_CACHE_DIR", Path.home() / ".cache" / "tracopt"))


def compiler() -> str | None:
    """The C compiler to use (``$CC``, else cc/gcc/clang on the PATH), or None."""
    for name in (os.environ.get("CC"), "cc", "gcc", "clang"):
        if name and shutil.which(name):
            return shutil.which(name)
    return None


def cpu_signature() -> str:
    """Processor model and feature flags (Linux), else the platform's description."""
    try:
        with open("/proc/cpuinfo") as fh:
            lines = [ln for ln in fh if ln.startswith(("model name", "flags"))][:2]
        return platform.machine() + "".join(lines)
    except OSError:
        return platform.machine() + platform.processor()


def cache_key(source: bytes, flags: str, cc: str, cpu: str | None = None) -> str:
    """The cache key of a library: 16 hex digits of SHA-256(source, flags, cc, CPU).

    Parameters
    ----------
    source : bytes
        The C source.
    flags : str
        The compiler flags that the key records, space-separated.
    cc : str
        Path of the compiler.
    cpu : str, optional
        :func:`cpu_signature` (default: this machine's).

    Examples
    --------
    >>> import hashlib
    >>> key = cache_key(b"int x;", "-O2", "/usr/bin/cc", "x86_64")
    >>> key == hashlib.sha256(b"int x;-O2/usr/bin/ccx86_64").hexdigest()[:16]
    True
    """
    cpu = cpu_signature() if cpu is None else cpu
    return hashlib.sha256(source + flags.encode() + cc.encode() + cpu.encode()).hexdigest()[:16]


def warn_once(name: str, message: str) -> None:
    """Emit ``message`` as a RuntimeWarning, once per process for each ``name``."""
    if name in _WARNED:
        return
    _WARNED.add(name)
    warnings.warn(message, RuntimeWarning, stacklevel=3)


def shared_library(name: str, source: bytes | str, flags: Sequence[str], *,
                   libraries: Sequence[str] = ("m",), key_flags: str | None = None,
                   fallback: str = "using a slower path", verbose: bool = False
                   ) -> Path | None:
    """The cached shared library of a C source, built on a cache miss.

    Parameters
    ----------
    name : str
        The library's name: the file is ``cache_dir() / f"{name}_{key}.so"``.
    source : bytes or str
        The C source.
    flags : sequence of str
        Compiler flags (with ``-shared -fPIC``).
    libraries : sequence of str
        Libraries linked (``-l<name>``), after the source.
    key_flags : str, optional
        The flags as the key records them; default ``" ".join(flags)``. (The SIMD
        kernels record only their ISA flags, as their keys always have: see
        :data:`tracopt.numeric.simd.BASE_FLAGS`.)
    fallback : str
        What the caller does instead, for the warning of a failed build.
    verbose : bool
        Print where a library was built.

    Returns
    -------
    pathlib.Path or None
        The library, or None where no compiler exists or the build failed (then one
        RuntimeWarning per ``name`` says why). Temporary files never stay behind.
    """
    cc = compiler()
    if cc is None:
        warn_once("<no compiler>", f"no C compiler found: tracopt evaluates its model without "
                  f"compiled code ({fallback}; correct, but slower)")
        return None
    code = source.encode() if isinstance(source, str) else bytes(source)
    key = cache_key(code, " ".join(flags) if key_flags is None else key_flags, cc)
    folder = cache_dir()
    target = folder / f"{name}_{key}.so"
    if target.exists():
        return target
    temporary = []
    try:
        try:
            folder.mkdir(parents=True, exist_ok=True)
            _remove_stale(folder)
            fd, c_file = tempfile.mkstemp(prefix=f"{name}_{key}.", suffix=".c", dir=folder)
            temporary.append(c_file)
            with os.fdopen(fd, "wb") as fh:
                fh.write(code)
            fd, partial = tempfile.mkstemp(prefix=f"{name}_{key}.", suffix=".so.tmp",
                                           dir=folder)
            os.close(fd)
            temporary.append(partial)
        except OSError as exc:
            raise OutputError(f"the compile cache folder {folder} cannot be used "
                              f"({exc.strerror or exc}): set TRACOPT_CACHE_DIR to a writable "
                              f"folder, or TRACOPT_NO_COMPILE=1 to run without compiled "
                              f"code") from None
        cmd = [cc, *flags, c_file, "-o", partial, *(f"-l{lib}" for lib in libraries)]
        try:
            result = subprocess.run(cmd, capture_output=True, text=True, check=False)
        except OSError as exc:  # the compiler could not be started
            warn_once(name, f"compiling {name} failed ({exc}); {fallback}")
            return None
        if result.returncode != 0:
            warn_once(name, f"compiling {name} failed ({result.stderr.strip()[:200]}); "
                      f"{fallback}")
            return None
        os.chmod(partial, 0o755)  # mkstemp's 0600 would keep the library from others
        os.replace(partial, target)  # atomic: a library is there whole or not at all
        temporary.remove(partial)
    finally:
        for path in temporary:
            Path(path).unlink(missing_ok=True)
    if verbose:
        print(f"tracopt: compiled {name} -> {target}", file=sys.stderr)
    return target


def _remove_stale(folder: Path) -> None:
    """Remove temporary build files (``*.c``, ``*.so.tmp``) older than :data:`STALE_AGE`."""
    import time

    now = time.time()
    for path in folder.glob("tracopt_*"):
        if path.name.endswith((".c", ".so.tmp")):
            try:
                if now - path.stat().st_mtime > STALE_AGE:
                    path.unlink()
            except OSError:  # another process removed it, or it is not ours to remove
                pass


def compiled(function: ca.Function, *, verbose: bool = False,
             derivatives: tuple = ()) -> ca.Function:
    """Return a compiled equivalent of ``function``, or ``function`` itself as fallback.

    Parameters
    ----------
    function : casadi.Function
        An SX (or MX) function (its derivatives are not generated, only its
        evaluation, unless listed in ``derivatives``).
    verbose : bool
        Print where the library was built.
    derivatives : tuple of casadi.Function
        Derivative functions of ``function`` under CasADi's names (e.g.
        ``function.reverse(1)``, named ``adj1_<name>``), generated into the same
        library: ``casadi.external`` then offers those derivatives.

    Notes
    -----
    The library is :func:`shared_library` of CasADi's C code with :data:`CFLAGS`; a
    failed build warns once per function name and returns ``function``.

    Examples
    --------
    >>> import casadi as ca
    >>> x = ca.SX.sym("x")
    >>> f = compiled(ca.Function("tracopt_example_square", [x], [x * x]))
    >>> float(f(3.0))
    9.0
    """
    if os.environ.get("TRACOPT_NO_COMPILE"):
        return function
    name = function.name()
    with tempfile.TemporaryDirectory() as tmp:
        gen = ca.CodeGenerator(f"{name}.c", {"with_header": False})
        gen.add(function)
        for extra in derivatives:
            gen.add(extra)
        gen.generate(f"{tmp}{os.sep}")
        code = (Path(tmp) / f"{name}.c").read_bytes()
    target = shared_library(name, code, CFLAGS, libraries=("m",),
                            fallback="using the uncompiled model", verbose=verbose)
    if target is None:
        return function
    return ca.external(name, str(target))
