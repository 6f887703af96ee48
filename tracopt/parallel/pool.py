"""Local parallelism: how many workers, the persistent process pool, thread maps.

Why processes for sweeps (docs/scaling.md has the measurements): every compiled call of
tracopt releases the GIL (the SIMD kernels called through ctypes, CasADi functions,
IPOPT), but a limit surface or a critical-load grid spends only 58-70 % of its time in
them; the rest is numpy on small arrays and Python, which hold the GIL, so two threads
gain at most ~1.4-1.5x (Amdahl) and IPOPT, which the surface falls back to, is not safe
from two threads sharing one cached solver. Processes have none of this: a pool of
worker processes, started with the *forkserver* method (``fork`` is unsafe once the
parent has threads, e.g. a Dask client's), created on first use and kept for the life
of the process, each worker loading the compiled kernels once (``warm``).

Large batches of one compiled call (:func:`tracopt.wheel_forces` on 10^6 states) spend
~90 % inside the GIL-free kernel and would have to copy their arrays to processes:
they use threads (:func:`thread_map`).

A script that uses worker processes must guard its main code with
``if __name__ == "__main__":`` (Python's rule for the spawn and forkserver start
methods); ``workers=1`` or ``TRACOPT_WORKERS=1`` runs serially.
"""

from __future__ import annotations

import atexit
import concurrent.futures as cf
import multiprocessing as mp
import operator
import os
import threading

from ..common.errors import InputError

#: Environment variable giving the default number of local workers (else all cores).
WORKERS_ENV = "TRACOPT_WORKERS"

#: Modules the forkserver imports once, so that each worker starts with them loaded.
PRELOAD = ["numpy", "casadi", "tracopt"]

_POOLS: dict = {}
_LOCK = threading.Lock()


def local_cores() -> int:
    """The cores this process may run on (its CPU affinity), at least 1.

    Examples
    --------
    >>> local_cores() >= 1
    True
    """
    try:
        return max(len(os.sched_getaffinity(0)), 1)
    except AttributeError:  # pragma: no cover - not Linux
        return max(os.cpu_count() or 1, 1)


def default_workers() -> int:
    """``$TRACOPT_WORKERS`` if set (a positive integer), else :func:`local_cores`."""
    text = os.environ.get(WORKERS_ENV, "").strip()
    if not text:
        return local_cores()
    try:
        n = int(text)
    except ValueError:
        n = 0
    if n < 1:
        raise InputError(f"environment variable {WORKERS_ENV} must be a positive integer, "
                         f"got {text!r}")
    return n


def resolve_workers(workers, work: float = 1.0, worth: float = 0.0) -> int:
    """The number of local workers to use.

    Parameters
    ----------
    workers : int or None
        A positive integer, or None: :func:`default_workers` if the sweep is worth it
        (``work >= worth``), else 1.
    work, worth : float
        The size of the sweep and the size from which parallel work pays off, in any
        common unit (points, states).

    Examples
    --------
    >>> resolve_workers(3), resolve_workers(None, work=10, worth=1000)
    (3, 1)
    >>> resolve_workers(0)
    Traceback (most recent call last):
        ...
    tracopt.common.errors.InputError: workers must be an integer >= 1 (or None for all local cores), got 0
    """
    if workers is None:
        return default_workers() if work >= worth else 1
    try:
        n = -1 if isinstance(workers, bool) else operator.index(workers)
    except TypeError:
        n = -1
    if n < 1:
        raise InputError(f"workers must be an integer >= 1 (or None for all local cores), "
                         f"got {workers!r}")
    return n


def _start_worker(warm):
    if warm is not None:
        warm()


def process_pool(workers: int, warm=None) -> cf.ProcessPoolExecutor:
    """The persistent pool of ``workers`` local worker processes (forkserver), per ``warm``.

    ``warm`` (a picklable module-level function or None) runs once in every worker when
    it starts, e.g. to load the compiled kernels. The pool is created on first use and
    shut down when the interpreter exits; a broken pool (a worker died) is replaced by
    the next call.
    """
    key = (workers, warm)
    with _LOCK:
        pool = _POOLS.get(key)
        if pool is not None and not getattr(pool, "_broken", False):
            return pool
        if pool is not None:
            pool.shutdown(wait=False, cancel_futures=True)
        ctx = mp.get_context("forkserver")
        ctx.set_forkserver_preload(PRELOAD)
        pool = cf.ProcessPoolExecutor(workers, mp_context=ctx, initializer=_start_worker,
                                      initargs=(warm,))
        _POOLS[key] = pool
        return pool


def discard_pool(pool) -> None:
    """Shut down ``pool`` (e.g. after an interrupt) and forget it; the next sweep starts
    a fresh one."""
    with _LOCK:
        for key, p in list(_POOLS.items()):
            if p is pool:
                del _POOLS[key]
    procs = list((getattr(pool, "_processes", None) or {}).values())  # before shutdown
    pool.shutdown(wait=False, cancel_futures=True)  # (which may set _processes to None)
    for proc in procs:  # stop running tasks too
        if proc.is_alive():
            proc.terminate()


@atexit.register
def shutdown_pools() -> None:
    """Shut down every pool of this process (also run at interpreter exit)."""
    with _LOCK:
        pools = list(_POOLS.values())
        _POOLS.clear()
    for pool in pools:
        pool.shutdown(wait=True, cancel_futures=True)


def thread_map(fn, items, workers: int) -> list:
    """``[fn(x) for x in items]`` on ``workers`` threads, results in the order of ``items``.

    For calls that spend their time in compiled code releasing the GIL (module notes).

    Examples
    --------
    >>> thread_map(lambda x: x * x, range(5), 2)
    [0, 1, 4, 9, 16]
    """
    items = list(items)
    if workers <= 1 or len(items) <= 1:
        return [fn(x) for x in items]
    with cf.ThreadPoolExecutor(min(workers, len(items))) as ex:
        return list(ex.map(fn, items))
