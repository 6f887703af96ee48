"""Sweeps on a Dask cluster (dask.distributed, an optional dependency: docs/scaling.md).

Imported only when a sweep is given ``scheduler=`` (``import dask.distributed`` takes
~1 s); without Dask installed that is one InputError naming the extra to install.

* ``scheduler`` is a ``distributed.Client`` (used as it is) or an address
  ``tcp://host:8786`` (a client is opened for the sweep, trying for 10 s or
  ``$TRACOPT_CONNECT_TIMEOUT``, and closed after it). An address that cannot be
  reached, or a malformed one, is one InputError after at most that time.
* one task a chunk, keyed ``<chunk name>-<sweep hash>``; the workers return arrays and
  the client writes them, so workers need no access to the output folder.
* every worker runs ``warm`` (loading the compiled kernels, or compiling them once per
  machine) when it starts, through a worker plugin: unlike ``client.run`` a plugin
  also runs on a worker that its nanny restarts, and it does not fail the sweep when a
  worker dies meanwhile.
* a worker that dies is restarted by its nanny and its tasks are rerun by the scheduler
  (up to ``distributed.scheduler.allowed-failures`` deaths a task, default 3). A task
  that exceeds that fails with ``KilledWorker``, and so can an innocent task that
  happened to be on the same worker: every chunk that failed so is run once more alone,
  and only one that fails again is reported.
"""

from __future__ import annotations

import os

from ..common.errors import InputError
from .failures import CHUNK_ERRORS, failure_text
from .store import chunk_name, sweep_hash

#: The examples need Dask (conftest.py skips them without it).
__doctest_requires__ = ("distributed", "yaml")

#: What to install for ``scheduler=``.
EXTRA = "pip install 'tracopt[distributed]'"

#: Environment variable: seconds to try to reach a scheduler (default 10).
TIMEOUT_ENV = "TRACOPT_CONNECT_TIMEOUT"

#: Dask settings for the processes of a cluster that runs CPU-bound sweeps
#: (docs/scaling.md, "Dask settings for sweeps"). Dask's defaults suit interactive work:
#:
#: * every worker samples its task thread's stack every 10 ms (the profiler), and every
#:   process times its event loop every 20 ms, reads its system metrics every 0.5 s and
#:   (a nanny) its worker's memory every 0.1 s: ~0.14 s of CPU a second on an idle
#:   2-worker LocalCluster. The event loop is still checked every second here (Dask warns
#:   of a stall beyond 3 s), and a nanny still restarts a worker past its memory limit,
#:   within a second;
#: * a nanny starts its worker with ``MALLOC_TRIM_THRESHOLD_=65536``, which makes glibc
#:   hand freed memory back at once and map every array of 128 KiB or more afresh: a
#:   40^3 surface then takes 4.6x the page faults and +7 % CPU in one process. ``None``
#:   unsets it (Dask's rule); a worker's memory then stays near its peak between chunks
#:   (~250 MiB, "Memory per worker").
SWEEP_SETTINGS = {
    "distributed.worker.profile.enabled": False,
    "distributed.admin.tick.interval": "1s",
    "distributed.admin.system-monitor.interval": "5s",
    "distributed.worker.memory.monitor-interval": "1s",
    "distributed.nanny.pre-spawn-environ.MALLOC_TRIM_THRESHOLD_": None,
}


def sweep_config_yaml() -> str:
    """:data:`SWEEP_SETTINGS` as a Dask configuration file, for ``dask scheduler`` and
    ``dask worker`` started from a shell: save it as, e.g.,
    ``~/.config/dask/tracopt-sweeps.yaml`` on every machine of the cluster (or in the
    folder ``$DASK_CONFIG`` names) before starting them.

    (Environment variables cannot carry the settings: Dask lowercases their names, so
    they cannot unset ``MALLOC_TRIM_THRESHOLD_``.)

    Examples
    --------
    >>> print(sweep_config_yaml())  # doctest: +ELLIPSIS
    # Dask settings for tracopt's CPU-bound sweeps (docs/scaling.md)
    distributed:
      admin:
        system-monitor:
          interval: 5s
        tick:
          interval: 1s
    ...
    """
    _distributed()  # one clear error without Dask (PyYAML comes with it)
    import yaml

    nested: dict = {}
    for key, value in SWEEP_SETTINGS.items():
        *path, last = key.split(".")
        d = nested
        for part in path:
            d = d.setdefault(part, {})
        d[last] = value
    return ("# Dask settings for tracopt's CPU-bound sweeps (docs/scaling.md)\n"
            + yaml.safe_dump(nested, default_flow_style=False))


def local_cluster(n_workers: int = 2, **kwargs):
    """A ``distributed.LocalCluster`` of ``n_workers`` worker processes of one thread each,
    started with :data:`SWEEP_SETTINGS`; its client is ``distributed.Client(cluster)``.

    Parameters
    ----------
    n_workers : int
        Worker processes, >= 1.
    **kwargs
        Passed to ``LocalCluster`` (e.g. ``memory_limit=``); ``dashboard_address``
        defaults to None (no dashboard).

    Returns
    -------
    distributed.LocalCluster
        Close it when done (``cluster.close()``, or use it as a context manager).
    """
    distributed = _distributed()
    import dask

    if isinstance(n_workers, bool) or not isinstance(n_workers, int) or n_workers < 1:
        raise InputError(f"n_workers must be an integer >= 1, got {n_workers!r}")
    kwargs.setdefault("dashboard_address", None)
    with dask.config.set(SWEEP_SETTINGS):  # the nannies pass the config to their workers
        return distributed.LocalCluster(n_workers=n_workers, threads_per_worker=1,
                                        processes=True, **kwargs)


def connect_timeout(value=None) -> float:
    """``value``, else ``$TRACOPT_CONNECT_TIMEOUT``, else 10 [s]."""
    if value is None:
        text = os.environ.get(TIMEOUT_ENV, "").strip()
        try:
            value = float(text) if text else 10.0
        except ValueError:
            raise InputError(f"{TIMEOUT_ENV} must be a number of seconds, got {text!r}") from None
    if not value > 0:
        raise InputError(f"the scheduler connect timeout must be > 0 s, got {value!r}")
    return float(value)


def _distributed():
    try:
        import distributed
    except ImportError:
        raise InputError(f"scheduler= needs Dask's distributed scheduler, an optional "
                         f"dependency: {EXTRA}") from None
    return distributed


def connect(scheduler, timeout: float | None = None):
    """(client, opened here) for a ``distributed.Client`` or a scheduler address.

    Raises InputError when the address is malformed or cannot be reached in ``timeout``
    seconds.
    """
    distributed = _distributed()
    if isinstance(scheduler, distributed.Client):
        return scheduler, False
    timeout = connect_timeout(timeout)
    if not isinstance(scheduler, str) or not scheduler.strip():
        raise InputError(f"scheduler must be a dask.distributed Client or an address such "
                         f"as 'tcp://host:8786', got {scheduler!r}")
    try:  # a malformed address fails here, before a Client exists (whose clean-up at
        # exit would wait for its own time-out and print a traceback)
        from distributed.comm import parse_address
        from distributed.comm.addressing import parse_host_port

        scheme, location = parse_address(scheduler.strip())
        if scheme in ("tcp", "tls"):
            parse_host_port(location)
    except ValueError as exc:
        raise InputError(f"scheduler address {scheduler!r} is malformed ({exc}); expected "
                         f"an address such as 'tcp://host:8786'") from None
    try:
        client = distributed.Client(scheduler, timeout=timeout, set_as_default=False)
    except (OSError, ValueError, TimeoutError) as exc:
        reason = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise InputError(f"cannot reach the Dask scheduler {scheduler!r} within "
                         f"{timeout:g} s: {reason}") from None
    return client, True


def _plugin_class():
    distributed = _distributed()

    class Warm(distributed.WorkerPlugin):
        """Runs a sweep's ``warm`` function on every worker when it starts."""

        def __init__(self, warm):
            self.warm = warm

        def setup(self, worker):
            if self.warm is not None:
                self.warm()

    return Warm


def run_on_cluster(scheduler, task, spec, bounds, todo, done, fail, warm=None,
                   timeout: float | None = None) -> None:
    """Run the chunks ``todo`` on the cluster; ``done(i, arrays)`` / ``fail(i, text)``
    are called in the client as each chunk finishes (see the module notes)."""
    distributed = _distributed()
    client, own = connect(scheduler, timeout)
    tag = sweep_hash({"spec": spec, "chunks": [list(b) for b in bounds]})[:12]
    futures = []
    try:
        if warm is not None:
            # one plugin per warm function (registering the same name again replaces it)
            client.register_plugin(_plugin_class()(warm),
                                   name=f"tracopt-warm-{warm.__module__}.{warm.__qualname__}")
        futures = [client.submit(task, spec, *bounds[i], key=f"{chunk_name(i)}-{tag}",
                                 pure=False) for i in todo]
        killed = _collect(distributed, futures, todo, done, fail)
        for i in sorted(killed):  # alone now: only the culprit fails again
            futures = [client.submit(task, spec, *bounds[i], key=f"{chunk_name(i)}-{tag}-alone",
                                     pure=False)]
            for j, text in _collect(distributed, futures, [i], done, fail).items():
                fail(j, text)
    except BaseException:
        if not own:  # an interrupt or a bug: nothing of this sweep keeps running
            client.cancel(futures)
        raise
    finally:
        if own:
            client.close()


def _collect(distributed, futures, todo, done, fail) -> dict:
    """Results as they finish; returns {chunk: error} of those that failed with
    KilledWorker."""
    index = {f.key: i for f, i in zip(futures, todo)}
    killed = {}
    for f in distributed.as_completed(futures):
        i = index[f.key]
        if f.status == "error":
            exc = f.exception()
            if isinstance(exc, distributed.KilledWorker):
                killed[i] = failure_text(exc)  # perhaps a bystander of the chunk that kills
            elif isinstance(exc, CHUNK_ERRORS):
                fail(i, failure_text(exc))
            else:
                raise exc
        else:
            done(i, f.result())
        f.release()
    return killed
