"""The sweep driver: chunks run serially, on local processes or on Dask; stored; assembled.

:func:`run_sweep` runs ``task(spec, start, stop) -> dict of arrays`` for every chunk
``(start, stop)`` of a flat range of points and returns the chunks' arrays in chunk
order (:class:`SweepRun`), whatever the order in which they finished. With ``out`` the
chunks are written as they finish into a resumable folder
(:class:`tracopt.parallel.store.ChunkStore`), and a run into a folder that already
holds some chunks of the same sweep computes only the missing ones.

What counts as a chunk that failed (reported by name in :attr:`SweepRun.failed` and
``failed.json``; every other chunk is kept): a :class:`tracopt.common.errors.TracoptError`,
a ``MemoryError`` or ``OSError`` raised by the task, and the death of the worker
process running it. A worker that dies takes the chunks it held with it, so those
chunks are run once more, one at a time, before any of them is reported: only a chunk
that kills its worker every time fails. Any other exception is a bug and propagates
with its traceback, as does an interrupt (the chunks already written stay).
"""

from __future__ import annotations

import concurrent.futures as cf
from dataclasses import dataclass, field

import numpy as np

from ..common import interrupts
from ..common.errors import InputError
from ..common.progress import Progress
from .failures import CHUNK_ERRORS, failure_text
from .pool import discard_pool, process_pool
from .store import ChunkStore, chunk_name


@dataclass(frozen=True)
class SweepRun:
    """What :func:`run_sweep` did.

    Attributes
    ----------
    parts : list of dict or None
        The arrays of each chunk in chunk order (None for a failed chunk).
    failed : dict
        {chunk name: error text} of the chunks that failed for good.
    computed : tuple of int
        The chunks computed by this run (the others were read from ``out``).
    engine : str
        "serial", "processes" or "dask".
    workers : int
        Local worker processes used (0 on Dask).
    """

    parts: list
    failed: dict
    computed: tuple
    engine: str
    workers: int
    info: dict = field(default_factory=dict, compare=False)

    def assemble(self) -> dict:
        """The chunks' arrays concatenated in chunk order (every chunk must be present)."""
        if self.failed or any(p is None for p in self.parts):
            raise InputError("the sweep is incomplete: " + ", ".join(self.failed))
        keys = self.parts[0].keys()
        return {k: np.concatenate([p[k] for p in self.parts]) for k in keys}


def chunk_bounds(total: int, chunk: int, unit: int = 1) -> list:
    """Chunks ``(start, stop)`` of about ``chunk`` points, each a whole number of ``unit``.

    Examples
    --------
    >>> chunk_bounds(10, 4), chunk_bounds(12, 7, unit=3)
    ([(0, 4), (4, 8), (8, 10)], [(0, 6), (6, 12)])
    """
    step = max(unit, (max(int(chunk), 1) // unit) * unit) if unit > 1 else max(int(chunk), 1)
    return [(a, min(a + step, total)) for a in range(0, total, step)]


def run_sweep(task, spec, bounds, *, workers: int = 1, scheduler=None, out=None,
              shape=None, progress: bool | None = None, label: str = "sweep", warm=None,
              connect_timeout: float | None = None) -> SweepRun:
    """Run ``task`` over the chunks ``bounds``; see the module notes.

    Parameters
    ----------
    task : callable
        ``task(spec, start, stop) -> dict of arrays`` (length ``stop - start`` each), a
        module-level function (it is pickled by reference for the workers).
    spec : dict
        The sweep's inputs, small and JSON-ready: what the task rebuilds its points from,
        and what identifies the sweep in ``out``.
    bounds : list of (start, stop)
    workers : int
        1: serially in this process; more: on that many local worker processes.
    scheduler : distributed.Client or str, optional
        Run on this Dask cluster (a client, or a scheduler address ``tcp://host:8786``)
        instead; ``workers`` is then ignored.
    out : str or os.PathLike, optional
        The resumable output folder.
    shape : tuple, optional
        Recorded in the folder's index.
    progress : bool, optional
        A progress bar over the points (default: when stderr is a terminal).
    label : str
    warm : callable, optional
        Run once in every worker process when it starts (e.g. loads the kernels).
    connect_timeout : float [s], optional
        How long to try to reach ``scheduler`` (default ``$TRACOPT_CONNECT_TIMEOUT``,
        else 10 s).

    Returns
    -------
    SweepRun
    """
    store = ChunkStore.open(out, spec, bounds, shape=shape) if out is not None else None
    parts: list = [None] * len(bounds)
    todo = []
    for i in range(len(bounds)):
        d = store.read(i) if store is not None else None
        if d is None:
            todo.append(i)
        else:
            parts[i] = d
    failed: dict = {}
    total = bounds[-1][1] if bounds else 0

    with Progress(total, label, enabled=progress) as bar:
        bar.update(sum(b - a for i, (a, b) in enumerate(bounds) if parts[i] is not None))

        def done(i, arrays):
            if store is not None:
                store.write(i, arrays)
            parts[i] = arrays
            bar.update(bounds[i][1] - bounds[i][0])

        def fail(i, text):
            failed[chunk_name(i)] = text

        if scheduler is not None:
            from .cluster import run_on_cluster  # Dask only when asked

            engine, used = "dask", 0
            run_on_cluster(scheduler, task, spec, bounds, todo, done, fail, warm,
                           connect_timeout)
        elif workers <= 1 or len(todo) <= 1:
            engine, used = "serial", 1
            for i in todo:
                try:
                    arrays = task(spec, *bounds[i])
                except CHUNK_ERRORS as exc:
                    fail(i, failure_text(exc))
                    continue
                done(i, arrays)
        else:
            engine, used = "processes", workers
            _run_local(task, spec, bounds, todo, workers, warm, done, fail)
    if store is not None:
        store.record_failures({k: failed[k] for k in sorted(failed)})
    failed = {k: failed[k] for k in sorted(failed)}
    return SweepRun(parts, failed, tuple(todo), engine, used,
                    {"out": str(out) if out is not None else None})


def _run_local(task, spec, bounds, todo, workers, warm, done, fail):
    """The chunks ``todo`` on the local process pool; a broken pool's chunks once more,
    one at a time (a worker's death breaks every chunk the pool held), and the chunks
    a pool broken during the submits never received on a fresh pool."""
    pool = process_pool(workers, warm)
    broken, unsent, futures = [], [], {}
    try:
        # the submits start the worker processes: a signal while one starts (its start
        # waits for the forkserver, seconds on a loaded machine) would leave that
        # process unregistered, running on after the sweep stopped; so the signal is
        # raised once the submits returned, and the pool then stops every worker.
        # A worker that dies while later chunks are still being submitted breaks the
        # pool under the submits: those chunks were never sent (not suspects) and run
        # again on a fresh pool below.
        with interrupts.deferred():
            for i in todo:
                if unsent:
                    unsent.append(i)
                    continue
                try:
                    futures[pool.submit(task, spec, *bounds[i])] = i
                except cf.process.BrokenProcessPool:
                    unsent.append(i)
        for f in cf.as_completed(futures):
            i = futures[f]
            try:
                arrays = f.result()
            except cf.process.BrokenProcessPool:
                broken.append(i)
                continue
            except CHUNK_ERRORS as exc:
                fail(i, failure_text(exc))
                continue
            done(i, arrays)
    except BaseException:
        discard_pool(pool)  # an interrupt or a bug: stop the workers' tasks too
        raise
    if unsent and futures:  # some were sent: the rest on a fresh pool, as a sweep
        _run_local(task, spec, bounds, unsent, workers, warm, done, fail)
    elif unsent:  # the pool broke at its first submit: each chunk alone
        broken = sorted(broken + unsent)
    for i in sorted(broken):  # alone, in a fresh pool each time one breaks
        pool = process_pool(1, warm)
        try:
            with interrupts.deferred():  # (as above)
                future = pool.submit(task, spec, *bounds[i])
            arrays = future.result()
        except cf.process.BrokenProcessPool:
            fail(i, "WorkerDied: the worker process running this chunk died "
                    "(also when it was run alone)")
            continue
        except CHUNK_ERRORS as exc:
            fail(i, failure_text(exc))
            continue
        except BaseException:
            discard_pool(pool)
            raise
        done(i, arrays)


def check_version(spec: dict) -> None:
    """Refuse a task whose sweep was started by another version of tracopt (a worker of
    a cluster with another installation would compute other numbers).

    Examples
    --------
    >>> from tracopt.common.version import __version__
    >>> check_version({"tracopt": __version__})
    >>> check_version({"tracopt": "0.0.0"})
    Traceback (most recent call last):
    ...
    tracopt.common.errors.InputError: this worker runs tracopt ..., the sweep was started with tracopt 0.0.0: install the same version
    """
    from ..common.version import __version__

    if spec.get("tracopt") != __version__:
        raise InputError(f"this worker runs tracopt {__version__}, the sweep was started "
                         f"with tracopt {spec.get('tracopt')}: install the same version")
