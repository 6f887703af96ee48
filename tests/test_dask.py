"""Sweeps on a Dask cluster (issue 16, items 2, 3 and 5): a LocalCluster of 2 worker
processes, skipped cleanly where dask.distributed is not installed.

One short test runs by default (the same numbers as serial); the kill, poison-chunk and
resume tests start their own clusters and are slow.
"""

from __future__ import annotations

import os
import signal
import threading
import time

import numpy as np
import pytest
from test_parallel import same_surface, squares

import tracopt
from tracopt.common.errors import InputError
from tracopt.parallel.cluster import SWEEP_SETTINGS, local_cluster, sweep_config_yaml
from tracopt.parallel.failures import SweepError
from tracopt.parallel.store import ChunkStore, chunk_name
from tracopt.parallel.sweep import chunk_bounds, run_sweep

distributed = pytest.importorskip("distributed")

DRY = tracopt.soils.get("dry-sand")
GRID = ([0.08, 0.3], [22.0, 31.0, 44.0], np.linspace(0.006, 0.05, 10))
#: 40 lines of 10 points: 40 chunks of one line for the kill test
BIG = (np.linspace(0.06, 0.9, 5), np.linspace(20.0, 44.0, 8), np.linspace(0.006, 0.05, 10))


def cluster(**config):
    import dask

    with dask.config.set(config):
        lc = distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                      dashboard_address=None)
    return lc, distributed.Client(lc)


@pytest.fixture(scope="module")
def client():
    lc = local_cluster(2)
    c = distributed.Client(lc)
    yield c
    c.close()
    lc.close()


def _settings():
    import os

    import dask

    return ({key: dask.config.get(key) for key in SWEEP_SETTINGS},
            os.environ.get("MALLOC_TRIM_THRESHOLD_"), os.environ.get("OMP_NUM_THREADS"))


def test_the_local_cluster_runs_every_process_with_the_sweep_settings(client):
    import dask

    assert SWEEP_SETTINGS["distributed.worker.profile.enabled"] is False
    on_workers = client.run(_settings)
    assert len(on_workers) == 2
    for settings, trim, omp in on_workers.values():
        assert settings == SWEEP_SETTINGS
        assert trim is None  # glibc's own malloc policy in the workers
        assert omp == "1"  # Dask's other pre-spawn variables are kept
    # set only while the cluster started: this process keeps Dask's defaults
    assert dask.config.get("distributed.worker.profile.enabled") is True
    assert dask.config.get("distributed.nanny.pre-spawn-environ.MALLOC_TRIM_THRESHOLD_") == 65536


def test_the_sweep_config_file_reads_back_as_the_settings(tmp_path):
    import copy

    import dask

    (tmp_path / "tracopt-sweeps.yaml").write_text(sweep_config_yaml())
    found = dask.config.collect(paths=[str(tmp_path)], env={})
    merged = copy.deepcopy(dask.config.config)  # as Dask merges a file over its defaults
    dask.config.update(merged, found)
    for key, value in SWEEP_SETTINGS.items():
        assert dask.config.get(key, config=merged) == value, key
    assert dask.config.get("distributed.nanny.pre-spawn-environ.OMP_NUM_THREADS",
                           config=merged) == 1  # the defaults beside it are kept


@pytest.mark.parametrize("bad", [0, -1, 1.5, True, "2"])
def test_a_bad_number_of_local_workers_is_one_input_error(bad):
    with pytest.raises(InputError, match=f"n_workers must be an integer >= 1, got {bad!r}"):
        local_cluster(bad)


def test_surface_on_a_local_cluster_equals_serial_bitwise(client, tmp_path):
    serial = tracopt.limit_surface(DRY, *GRID, progress=False, workers=1)
    on_dask = tracopt.limit_surface(DRY, *GRID, progress=False, scheduler=client, chunk=10,
                                    out=tmp_path / "s")
    assert same_surface(serial, on_dask)
    assert len(list((tmp_path / "s" / "chunks").iterdir())) == 6
    # by address too (a client of its own, closed afterwards)
    by_address = tracopt.limit_surface(DRY, *GRID, progress=False, chunk=20,
                                       scheduler=client.scheduler.address)
    assert same_surface(serial, by_address)


def test_bad_scheduler_address_is_one_input_error(tmp_path):
    t = time.perf_counter()
    with pytest.raises(InputError, match="cannot reach the Dask scheduler 'tcp://127.0.0.1:1'"):
        run_sweep(squares, {"scale": 1.0}, chunk_bounds(4, 2), scheduler="tcp://127.0.0.1:1",
                  connect_timeout=1.0)
    assert time.perf_counter() - t < 20  # the timeout, not Dask's default 30 s
    with pytest.raises(InputError, match="scheduler address 'nonsense' is malformed"):
        tracopt.limit_surface(DRY, [0.1], [30.0], scheduler="nonsense", progress=False)
    with pytest.raises(InputError, match="scheduler must be"):
        tracopt.limit_surface(DRY, [0.1], [30.0], scheduler=42, progress=False)
    # an unwritable output folder is reported before any connection is tried
    (tmp_path / "file").write_text("x")
    with pytest.raises(InputError, match="cannot write the sweep output folder"):
        tracopt.limit_surface(DRY, [0.1], [30.0], scheduler="tcp://127.0.0.1:1",
                              out=tmp_path / "file" / "o", progress=False)


@pytest.mark.slow
def test_a_worker_killed_mid_run_and_the_sweep_still_completes(tmp_path):
    lc, c = cluster()
    try:
        pids = list(c.run(os.getpid).values())
        out = tmp_path / "kill"
        serial = tracopt.limit_surface(DRY, *BIG, progress=False, workers=1)
        killed = []

        def killer():  # SIGKILL one worker once two chunks are on disk
            deadline = time.time() + 120
            while time.time() < deadline:
                if (out / "chunks").is_dir() and len(list((out / "chunks").iterdir())) >= 2:
                    os.kill(pids[0], signal.SIGKILL)
                    killed.append(pids[0])
                    return
                time.sleep(0.02)

        th = threading.Thread(target=killer, daemon=True)
        th.start()
        res = tracopt.limit_surface(DRY, *BIG, progress=False, scheduler=c, chunk=10, out=out)
        th.join()
        assert killed, "the worker was not killed during the sweep"
        assert same_surface(serial, res)
        assert not (out / "failed.json").exists()
    finally:
        c.close()
        lc.close()


@pytest.mark.slow
def test_a_chunk_that_kills_its_worker_is_reported_by_name(tmp_path):
    lc, c = cluster(**{"distributed.scheduler.allowed-failures": 1})
    try:
        bounds = chunk_bounds(40, 4)
        with pytest.raises(SweepError) as info:
            run = run_sweep(squares, {"scale": 1.0, "exit_at": [12]}, bounds, scheduler=c,
                            out=tmp_path / "o")
            if run.failed:
                raise SweepError("failed", run.failed)
        assert list(info.value.failed) == [chunk_name(3)]
        assert "KilledWorker" in info.value.failed[chunk_name(3)]
        store = ChunkStore.open(tmp_path / "o", {"scale": 1.0, "exit_at": [12]}, bounds)
        assert store.missing() == [3]  # every other chunk is on disk
    finally:
        c.close()
        lc.close()


@pytest.mark.slow
def test_resume_after_interrupt_on_the_cluster_computes_only_the_missing(tmp_path,
                                                                         monkeypatch):
    lc, c = cluster()
    try:
        real = ChunkStore.write
        count = []

        def interrupted(self, i, arrays):
            if len(count) == 3:
                raise KeyboardInterrupt
            count.append(i)
            real(self, i, arrays)

        monkeypatch.setattr(ChunkStore, "write", interrupted)
        with pytest.raises(KeyboardInterrupt):
            tracopt.limit_surface(DRY, *GRID, progress=False, scheduler=c, chunk=10,
                                  out=tmp_path / "r")
        monkeypatch.setattr(ChunkStore, "write", real)
        spec_bounds = chunk_bounds(60, 10)
        on_disk = sorted(p.name for p in (tmp_path / "r" / "chunks").iterdir())
        assert len(on_disk) == 3
        writes = []
        monkeypatch.setattr(ChunkStore, "write",
                            lambda self, i, a: (writes.append(i), real(self, i, a)))
        res = tracopt.limit_surface(DRY, *GRID, progress=False, scheduler=c, chunk=10,
                                    out=tmp_path / "r")
        done = {int(n[1:9]) for n in on_disk}
        assert sorted(writes) == [i for i in range(len(spec_bounds)) if i not in done]
        assert same_surface(tracopt.limit_surface(DRY, *GRID, progress=False, workers=1), res)
    finally:
        c.close()
        lc.close()


def test_malformed_address_on_the_command_line_is_one_line_and_quick(tmp_path):
    # before: the error line, then a Client's clean-up traceback after a 20 s wait at exit
    import subprocess
    import sys

    path = tmp_path / "s.toml"
    path.write_text('kind = "limit-surface"\n[soil]\nname = "lunar"\n[surface]\n'
                    'radius = [0.1, 0.2]\nfriction_angle = [30.0]\n')
    t = time.perf_counter()
    proc = subprocess.run([sys.executable, "-m", "tracopt", "run", str(path), "--scheduler",
                           "bogus", "--out", str(tmp_path / "o")], capture_output=True,
                          text=True, timeout=120)
    assert proc.returncode == 2, proc.stderr
    assert proc.stderr.splitlines() == [
        f"tracopt: error: {path}: scheduler address 'bogus' is malformed (missing port "
        f"number in address 'bogus'); expected an address such as 'tcp://host:8786'"]
    assert time.perf_counter() - t < 15
    assert not (tmp_path / "o").exists()
