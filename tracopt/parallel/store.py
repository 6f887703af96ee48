"""A resumable sweep on disk: a folder of npz chunks with an index (docs/scaling.md).

Layout of an output folder ``OUT/``::

    OUT/sweep.json            the index: format, the sweep's input hash, points, chunk
                              size, shape, chunk names, the inputs; written first
    OUT/chunks/c00000012.npz  one file per finished chunk: its start, stop and the sweep
                              hash, and the chunk's arrays (sinkage_ratio, slip, status...)
    OUT/failed.json           {chunk name: error} of the chunks that failed for good
                              (absent when none did)

Every file is written whole or not at all (a temporary file renamed into place,
:func:`tracopt.common.io.atomic_write_bytes`), by the driver only: workers return
arrays, so a remote worker needs no access to the folder. A chunk counts as done when
its file loads and names this sweep's hash and its own range; anything else (absent,
unreadable, another sweep's) is computed again. The index lists what the folder is
for; which chunks are done is read from the chunk files themselves, so the two can
never disagree after a crash.

Same sweep = same SHA-256 of the canonical JSON of its inputs (:func:`sweep_hash`:
every parameter, the method, the chunking and the tracopt version; floats by repr,
exact). A folder holding another sweep is refused with one InputError, as is a folder
that cannot be written (checked before any work starts).

Why not zarr: it would add ~43 MB of dependencies for this one feature, its current
release needs Python >= 3.12, its string arrays (the statuses) are an extension of its
v3 format, and a "which sweep is this" check would still be ours.
"""

from __future__ import annotations

import hashlib
import io
import json
import zipfile
from pathlib import Path

import numpy as np

from ..common.errors import InputError
from ..common.io import atomic_write_bytes, atomic_write_json, jsonable

#: The format name written into ``sweep.json``.
FORMAT = "tracopt-sweep/1"


def sweep_hash(spec: dict) -> str:
    """SHA-256 (hex) of the canonical JSON of a sweep's inputs.

    Examples
    --------
    >>> sweep_hash({"a": 0.1, "b": [1, 2]}) == sweep_hash({"b": [1, 2], "a": 0.1})
    True
    >>> sweep_hash({"a": 0.1}) == sweep_hash({"a": 0.1000000000000001})
    False
    """
    text = json.dumps(jsonable(spec), sort_keys=True, separators=(",", ":"),
                      allow_nan=False)
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


def chunk_name(i: int) -> str:
    """The name of chunk ``i`` (also its file name without ``.npz``): ``c00000012``."""
    return f"c{i:08d}"


class ChunkStore:
    """The chunks of one sweep in a folder (see the module notes).

    Use :meth:`open`; ``bounds``, ``write``, ``read``, ``missing``, ``record_failures``.
    """

    def __init__(self, path: Path, meta: dict):
        self.path = Path(path)
        self.meta = meta
        self.hash = meta["hash"]
        self.bounds_list = [tuple(b) for b in meta["chunks"]]

    @property
    def count(self) -> int:
        return len(self.bounds_list)

    @classmethod
    def open(cls, path, spec: dict, bounds, *, shape=None) -> ChunkStore:
        """Create the folder ``path`` for this sweep, or reopen it if it holds the same one.

        Parameters
        ----------
        path : str or os.PathLike
        spec : dict
            The sweep's inputs (JSON-ready); hashed.
        bounds : list of (start, stop)
            The chunks.
        shape : sequence of int, optional
            The grid's shape (recorded).

        Raises
        ------
        InputError
            The folder holds another sweep, or cannot be written.
        """
        path = Path(path)
        bounds = [(int(a), int(b)) for a, b in bounds]
        full = {"spec": spec, "chunks": bounds}
        h = sweep_hash(full)
        index = path / "sweep.json"
        try:
            exists = index.is_file()
        except OSError as exc:
            raise InputError(f"cannot use the sweep output folder {path}: "
                             f"{exc.strerror or exc}") from None
        if exists:
            try:
                old = json.loads(index.read_text(encoding="utf-8"))
            except (OSError, ValueError) as exc:
                raise InputError(f"output folder {path} has an unreadable sweep.json ({exc}); "
                                 "choose another folder or delete it") from None
            if not isinstance(old, dict) or old.get("format") != FORMAT \
                    or old.get("hash") != h:
                theirs = str(old.get("hash", "?"))[:12] if isinstance(old, dict) else "?"
                raise InputError(f"output folder {path} holds another sweep (hash {theirs}, "
                                 f"this one {h[:12]}); choose another folder or delete it")
            return cls(path, old)
        if path.exists() and not path.is_dir():
            raise InputError(f"cannot write the sweep output folder {path}: it is a file")
        if path.is_dir() and any(path.iterdir()):
            raise InputError(f"output folder {path} is not empty and holds no sweep; "
                             "choose another folder or delete it")
        meta = {"format": FORMAT, "hash": h, "points": bounds[-1][1] if bounds else 0,
                "shape": [int(x) for x in shape] if shape is not None else None,
                "chunk_names": [chunk_name(i) for i in range(len(bounds))],
                "chunks": bounds, "spec": spec}
        try:
            (path / "chunks").mkdir(parents=True, exist_ok=True)
            atomic_write_json(index, jsonable(meta))
        except OSError as exc:
            raise InputError(f"cannot write the sweep output folder {path}: "
                             f"{exc.strerror or exc}") from None
        return cls(path, meta)

    def bounds(self, i: int) -> tuple:
        return self.bounds_list[i]

    def file(self, i: int) -> Path:
        return self.path / "chunks" / f"{chunk_name(i)}.npz"

    def write(self, i: int, arrays: dict) -> None:
        """Write chunk ``i`` whole or not at all."""
        a, b = self.bounds(i)
        buf = io.BytesIO()
        np.savez(buf, __start=a, __stop=b, __hash=self.hash, **arrays)
        atomic_write_bytes(self.file(i), buf.getvalue())

    def read(self, i: int) -> dict | None:
        """Chunk ``i`` if its file is complete and of this sweep and range, else None."""
        f = self.file(i)
        try:
            with np.load(f, allow_pickle=False) as z:
                d = {k: z[k] for k in z.files}
        except (OSError, ValueError, KeyError, zipfile.BadZipFile, EOFError):
            return None  # absent or unreadable: computed again
        a, b = self.bounds(i)
        try:
            same = (str(d.pop("__hash")) == self.hash and int(d.pop("__start")) == a
                    and int(d.pop("__stop")) == b)
        except KeyError:
            return None
        return d if same else None

    def missing(self) -> list:
        """The chunks still to compute (absent, unreadable or not of this sweep)."""
        return [i for i in range(self.count) if self.read(i) is None]

    def record_failures(self, failed: dict) -> None:
        """Write ``failed.json`` ({chunk name: error}) whole; remove it when empty."""
        f = self.path / "failed.json"
        if failed:
            atomic_write_json(f, failed)
        else:
            f.unlink(missing_ok=True)
