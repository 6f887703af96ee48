"""Output written once: whole-or-nothing files and folders, strict JSON, CSV text.

* Files are written to a temporary file beside the target and renamed into place, so
  a file is either complete or absent (:func:`atomic_write_bytes`).
* Folders (the results of ``tracopt report``, ``run``, ``fit``) are written into a
  temporary sibling and put in place at the end (:func:`output_folder`), so a folder
  holds either the previous results or the new ones, never a mix.
* JSON is strict (RFC 8259): non-finite numbers become ``null`` (:func:`jsonable`,
  :func:`json_text`). CSV floats are written with ``repr`` (round-trip exact).
"""

from __future__ import annotations

import contextlib
import csv
import ctypes
import errno
import io
import json
import math
import os
import re
import shutil
import tempfile
from pathlib import Path

import numpy as np

from . import interrupts
from .errors import OutputError


def atomic_write_bytes(path, data: bytes) -> Path:
    """Write ``data`` to ``path`` so that the file is either complete or absent."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
        # mkstemp creates 0600; give the file the permissions a plain open() would
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def jsonable(x):
    """``x`` as plain JSON values: numpy scalars and arrays to Python numbers and lists,
    non-finite floats to None (``null``), paths and numpy strings to str, dict keys to str.

    Examples
    --------
    >>> jsonable({"a": np.array([1.0, np.nan]), 2: np.int64(3)})
    {'a': [1.0, None], '2': 3}
    """
    if isinstance(x, dict):
        return {str(k): jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [jsonable(v) for v in x]
    if isinstance(x, np.ndarray):
        return jsonable(x.tolist())
    if isinstance(x, (np.floating, float)):
        return float(x) if math.isfinite(x) else None
    if isinstance(x, np.bool_):
        return bool(x)
    if isinstance(x, np.integer):
        return int(x)
    if isinstance(x, (np.str_, Path)):
        return str(x)
    return x


def csv_text(header, rows, *, nonfinite: str | None = None) -> str:
    """CSV text of a header and rows; floats (numpy's too) written with ``repr``.

    Parameters
    ----------
    header : sequence of str
    rows : iterable of sequences
    nonfinite : str, optional
        What a NaN or infinite float is written as (default its repr, ``nan``/``inf``).

    Examples
    --------
    >>> print(csv_text(["x", "y"], [[0.1, "a"], [float("nan"), 2]], nonfinite=""), end="")
    x,y
    0.1,a
    ,2
    """
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(header)
    for row in rows:
        w.writerow([_cell(x, nonfinite) for x in row])
    return buf.getvalue()


def _cell(x, nonfinite):
    if isinstance(x, (float, np.floating)):
        x = float(x)
        if nonfinite is not None and not math.isfinite(x):
            return nonfinite
        return repr(x)
    return x


def atomic_write_text(path, text: str) -> Path:
    return atomic_write_bytes(path, text.encode("utf-8"))


def atomic_write_json(path, obj) -> Path:
    """Write ``obj`` as strict JSON (non-finite numbers as ``null``), whole or not at all."""
    return atomic_write_text(path, json_text(obj) + "\n")


def json_text(obj, indent: int | None = 2) -> str:
    """``obj`` as strict JSON text: :func:`jsonable` first, so NaN and inf are ``null``.

    Examples
    --------
    >>> json_text({"x": [1.0, float("nan"), float("inf")]}, indent=None)
    '{"x": [1.0, null, null]}'
    """
    return json.dumps(jsonable(obj), indent=indent, allow_nan=False)


def atomic_savefig(fig, path, **kwargs) -> Path:
    """Save a matplotlib figure whole or not at all."""
    buf = io.BytesIO()
    fmt = Path(path).suffix.lstrip(".") or "png"
    fig.savefig(buf, format=fmt, **kwargs)
    return atomic_write_bytes(path, buf.getvalue())


# ---------------------------------------------------------------------------------------
# whole output folders
# ---------------------------------------------------------------------------------------

#: The files a tracopt folder lists: ``summary.json`` (``files``, of ``tracopt run`` and
#: ``fit``) and ``results.json`` (``figures``, of ``tracopt report``).
_MANIFESTS = ("summary.json", "results.json")

#: Output folders being written: target -> its temporary folder (for nested use).
_ACTIVE: dict = {}


def _stage_pattern(name: str):
    return re.compile(rf"^\.{re.escape(name)}\.tracopt-(\d+)-[A-Za-z0-9_]+$")


@contextlib.contextmanager
def output_folder(out):
    """Write a folder whole: yield a temporary folder that replaces ``out`` at the end.

    The temporary folder is a hidden sibling of ``out`` (``.NAME.tracopt-PID-XXXX``, same
    file system). When the body returns, a signal recorded meanwhile is raised
    (:func:`tracopt.common.interrupts.check`: the previous folder stays), else the
    folder is committed:

    * ``out`` absent: the temporary folder is renamed to ``out``;
    * ``out`` empty or holding only files tracopt wrote (listed by its
      ``summary.json`` or ``results.json``): the two folders are exchanged in one step
      (``renameat2(RENAME_EXCHANGE)`` on Linux, else two renames) and the old one is
      removed, so files of the previous run that the new one does not write go too;
    * ``out`` holding other files too (or a symbolic link, the working folder or one
      above it): each new file is renamed into ``out``, whole; the other files stay.

    The commit runs with signals held (:func:`tracopt.common.interrupts.deferred`): a
    signal that arrives during it is raised after it, with the new folder in place. If
    the body raises, the temporary folder is removed and ``out`` is untouched. Temporary
    siblings of processes that no longer exist (killed with SIGKILL) are removed.

    Nested for the same folder (``tracopt run`` of a report: the runner's folder, and
    :func:`tracopt.app.report.write_report` inside it), the inner one yields the outer
    one's temporary folder and leaves the commit to it.

    Parameters
    ----------
    out : str or os.PathLike
        The folder; its parents are created if needed.

    Yields
    ------
    pathlib.Path
        The temporary folder to write into.

    Raises
    ------
    tracopt.common.errors.OutputError
        ``out`` is empty, exists and is not a folder, a parent cannot be created, or the folder
        cannot be written (also for an ``OSError`` of the body); the message names the
        folder and the reason.

    Examples
    --------
    >>> import pathlib, tempfile
    >>> with tempfile.TemporaryDirectory() as tmp:
    ...     out = pathlib.Path(tmp) / "results"
    ...     with output_folder(out) as folder:
    ...         _ = (folder / "a.txt").write_text("new")
    ...         before = out.exists()
    ...     after = sorted(p.name for p in pathlib.Path(tmp).iterdir())
    >>> before, after
    (False, ['results'])
    """
    if str(out).strip() == "":  # Path("") is the working folder: a mistake, not a choice
        raise OutputError("the output folder must not be empty; give a folder name")
    out = Path(out)
    target = Path(os.path.abspath(out))
    if target in _ACTIVE:  # nested: write into the enclosing temporary folder
        yield _ACTIVE[target]
        return
    if target.exists() and not target.is_dir():
        raise OutputError(f"cannot write the results to {out}: it exists and is not a folder")
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        blocking = next((p for p in target.parents if p.exists() and not p.is_dir()), None)
        why = f"{blocking} is not a folder" if blocking else exc.strerror or str(exc)
        raise OutputError(f"cannot create the output folder {out}: {why}") from None
    _remove_stale_stages(target)
    try:
        stage = Path(tempfile.mkdtemp(prefix=f".{target.name}.tracopt-{os.getpid()}-",
                                      dir=target.parent))
    except OSError as exc:
        raise OutputError(f"cannot write the results to {out}: {exc.strerror or exc}") from None
    try:
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(stage, 0o777 & ~umask)  # mkdtemp's 0700: give a plain mkdir's permissions
        _ACTIVE[target] = stage
        try:
            yield stage
        except OSError as exc:
            raise OutputError(f"cannot write the results to {out}: "
                              f"{exc.strerror or exc}") from None
        finally:
            del _ACTIVE[target]
        interrupts.check()  # an interrupt before the commit: the previous folder stays
        with interrupts.deferred():
            try:
                _commit(stage, target)
            except OSError as exc:
                raise OutputError(f"cannot write the results to {out}: "
                                  f"{exc.strerror or exc}") from None
    finally:
        shutil.rmtree(stage, ignore_errors=True)


def _commit(stage: Path, target: Path) -> None:
    if not target.exists():
        os.rename(stage, target)
        return
    if _replaceable(target):
        if _exchange(stage, target):
            return  # the old folder is now ``stage``: removed by the caller
        old = Path(tempfile.mkdtemp(prefix=f".{target.name}.tracopt-{os.getpid()}-",
                                    dir=target.parent))
        os.rename(target, old / target.name)
        os.rename(stage, target)
        shutil.rmtree(old, ignore_errors=True)
        return
    for item in sorted(stage.iterdir()):  # a folder with files of its own: file by file
        os.replace(item, target / item.name)


def _replaceable(target: Path) -> bool:
    """Whether ``target`` is empty or holds only files tracopt wrote (and is not the
    working folder or above it)."""
    cwd = Path(os.path.abspath(os.getcwd()))
    if target.is_symlink() or target == cwd or target in cwd.parents:
        return False  # a link (to a folder elsewhere) or the working folder: file by file
    entries = list(target.iterdir())
    if not entries:
        return True
    ours = set()
    for name in _MANIFESTS:
        try:
            data = json.loads((target / name).read_text(encoding="utf-8"))
        except (OSError, ValueError):
            continue
        if not isinstance(data, dict):
            continue
        listed = data.get("files") if name == "summary.json" else data.get("figures")
        if isinstance(listed, list):
            ours.update(str(x) for x in listed)
            ours.add(name)
            if name == "results.json":
                ours.add("index.html")
    return all(p.is_file() and not p.is_symlink() and p.name in ours for p in entries)


def _exchange(a: Path, b: Path) -> bool:
    """Swap two folders in one step (Linux ``renameat2``); False where not available."""
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        renameat2 = libc.renameat2
    except (OSError, AttributeError):
        return False
    at_fdcwd, rename_exchange = -100, 2
    if renameat2(at_fdcwd, os.fsencode(a), at_fdcwd, os.fsencode(b), rename_exchange) == 0:
        return True
    code = ctypes.get_errno()
    if code in (errno.EINVAL, errno.ENOSYS, errno.EOPNOTSUPP):  # no exchange here
        return False
    raise OSError(code, os.strerror(code), str(b))


def _remove_stale_stages(target: Path) -> None:
    """Remove temporary siblings of ``target`` left by processes that no longer run; a
    previous folder that a killed commit had moved aside (``target`` absent, the sibling
    holding ``NAME``) is put back first."""
    pattern = _stage_pattern(target.name)
    try:
        siblings = sorted(target.parent.iterdir())
    except OSError:
        return
    for path in siblings:
        m = pattern.match(path.name)
        if not m or _alive(int(m.group(1))):
            continue
        with contextlib.suppress(OSError):
            if not target.exists() and (path / target.name).is_dir():
                os.rename(path / target.name, target)
        shutil.rmtree(path, ignore_errors=True)


def _alive(pid: int) -> bool:
    if pid == os.getpid():
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except OSError:  # e.g. EPERM: it exists
        return True
    return True
