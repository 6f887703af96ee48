"""Sweeps on local cores (issue 16): worker counts, the chunk store, the driver, resume.

Results of the parallel paths are compared bitwise with the serial path (the numbers of
the serial path themselves are tested against the brute force and tractive_limit in
test_surface_neighbour.py, test_limits_random.py and test_critical_load.py).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np
import pytest

import tracopt
from tracopt.common.errors import InputError
from tracopt.design import DesignSpec, design
from tracopt.limits.load_limit import critical_load
from tracopt.parallel import pool
from tracopt.parallel.store import ChunkStore, chunk_name
from tracopt.parallel.sweep import chunk_bounds, run_sweep

DRY = tracopt.soils.get("dry-sand")


def squares(spec, start, stop):
    """A toy task: x^2 over the points, a failure where the spec says."""
    x = np.arange(start, stop, dtype=float)
    if start in spec.get("fail_at", ()) and os.path.exists(spec.get("while", "/")):
        raise InputError(f"chunk at {start} refuses")
    if start in spec.get("exit_at", ()):
        os._exit(3)  # the worker process dies
    return {"x": x, "y": x * x * spec["scale"]}


def same_surface(a, b) -> bool:
    return (np.array_equal(a.sinkage_ratio, b.sinkage_ratio, equal_nan=True)
            and np.array_equal(a.slip, b.slip, equal_nan=True)
            and np.array_equal(a.status, b.status))


# -- worker counts ------------------------------------------------------------------------

@pytest.mark.parametrize("bad", [0, -1, 1.5, True, "2", None])
def test_bad_workers_is_one_input_error(bad):
    if bad is None:
        assert pool.resolve_workers(None, 1, 10) == 1  # too small to be worth it
        return
    with pytest.raises(InputError, match="workers must be an integer >= 1"):
        pool.resolve_workers(bad)


def test_default_workers_from_the_environment(monkeypatch):
    monkeypatch.setenv(pool.WORKERS_ENV, "3")
    assert pool.resolve_workers(None, 100, 10) == 3
    monkeypatch.setenv(pool.WORKERS_ENV, "zero")
    with pytest.raises(InputError, match=pool.WORKERS_ENV):
        pool.resolve_workers(None, 100, 10)
    monkeypatch.delenv(pool.WORKERS_ENV)
    assert pool.resolve_workers(None, 100, 10) == pool.local_cores()


def test_limit_surface_rejects_bad_workers_and_chunk():
    with pytest.raises(InputError, match="workers"):
        tracopt.limit_surface(DRY, [0.1], [30.0], workers=0)
    with pytest.raises(InputError, match="chunk"):
        tracopt.limit_surface(DRY, [0.1], [30.0], chunk=0)
    with pytest.raises(InputError, match="start"):
        tracopt.limit_surface(DRY, [0.1], [30.0], start="guess")


def test_importing_tracopt_does_not_import_dask():
    code = ("import sys, tracopt, tracopt.limits.surface, tracopt.app.runner; "
            "print(any(m.split('.')[0] in ('dask', 'distributed') for m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True)
    assert out.stdout.strip() == "False"


def test_scheduler_without_dask_installed_names_the_extra(monkeypatch, tmp_path):
    # as where dask.distributed is not installed: the import fails
    monkeypatch.setitem(sys.modules, "distributed", None)
    with pytest.raises(InputError, match=r"pip install 'tracopt\[distributed\]'"):
        tracopt.limit_surface(DRY, [0.1], [30.0], scheduler="tcp://127.0.0.1:8786",
                              progress=False, out=tmp_path / "o")


def test_dask_tests_skip_cleanly_without_dask():
    # test_dask.py run in a process where dask.distributed cannot be imported
    code = ("import sys; sys.modules['distributed'] = None; import pytest; "
            "sys.exit(pytest.main(['-q', '-p', 'no:cacheprovider', '-m', '', "
            "'--rootdir', %r, %r]))")
    here = os.path.dirname(os.path.abspath(__file__))
    out = subprocess.run([sys.executable, "-c", code % (os.path.dirname(here),
                          os.path.join(here, "test_dask.py"))], capture_output=True,
                         text=True, cwd=here)
    assert out.returncode in (0, 5) and "skipped" in out.stdout, out.stdout + out.stderr
    assert not any(w in out.stdout for w in ("passed", "failed", "error")), out.stdout


# -- the chunk store ----------------------------------------------------------------------

def test_store_writes_whole_chunks_and_knows_its_sweep(tmp_path):
    bounds = chunk_bounds(10, 4)
    store = ChunkStore.open(tmp_path / "s", {"a": 1}, bounds, shape=(10,))
    assert store.missing() == [0, 1, 2]
    store.write(1, {"x": np.arange(4.0, 8.0)})
    assert store.missing() == [0, 2]
    assert np.array_equal(store.read(1)["x"], np.arange(4.0, 8.0))
    index = json.loads((tmp_path / "s" / "sweep.json").read_text())
    assert index["chunk_names"] == ["c00000000", "c00000001", "c00000002"]
    assert index["chunks"] == [[0, 4], [4, 8], [8, 10]] and index["shape"] == [10]
    # a damaged chunk file counts as missing; no temporary file is left behind
    store.file(1).write_bytes(b"not a zip")
    assert ChunkStore.open(tmp_path / "s", {"a": 1}, bounds).missing() == [0, 1, 2]
    assert sorted(p.name for p in (tmp_path / "s" / "chunks").iterdir()) == ["c00000001.npz"]
    # another sweep (other inputs or other chunks) in the same folder: one clear error
    with pytest.raises(InputError, match="holds another sweep"):
        ChunkStore.open(tmp_path / "s", {"a": 2}, bounds)
    with pytest.raises(InputError, match="holds another sweep"):
        ChunkStore.open(tmp_path / "s", {"a": 1}, chunk_bounds(10, 5))


def test_unwritable_output_folder_is_one_input_error(tmp_path):
    (tmp_path / "file").write_text("x")
    with pytest.raises(InputError, match="cannot write the sweep output folder"):
        ChunkStore.open(tmp_path / "file" / "sub", {}, [(0, 1)])
    with pytest.raises(InputError, match="cannot write the sweep output folder"):
        ChunkStore.open(tmp_path / "file", {}, [(0, 1)])
    (tmp_path / "full").mkdir()
    (tmp_path / "full" / "other.txt").write_text("x")
    with pytest.raises(InputError, match="not empty"):
        ChunkStore.open(tmp_path / "full", {}, [(0, 1)])
    with pytest.raises(InputError, match="cannot write the sweep output folder"):
        tracopt.limit_surface(DRY, [0.1], [30.0], out=tmp_path / "file" / "surf",
                              progress=False)


# -- the driver: order, failures, resume --------------------------------------------------

def test_serial_sweep_assembles_in_order_and_reports_failed_chunks(tmp_path):
    bounds = chunk_bounds(23, 5)
    flag = tmp_path / "broken"
    flag.write_text("")
    spec = {"scale": 2.0, "fail_at": [10], "while": str(flag)}
    run = run_sweep(squares, spec, bounds, out=tmp_path / "o")
    assert run.failed == {"c00000002": "InputError: chunk at 10 refuses"}
    assert json.loads((tmp_path / "o" / "failed.json").read_text()) == run.failed
    assert run.parts[2] is None and run.parts[3]["y"][0] == 2.0 * 15 ** 2
    with pytest.raises(InputError, match="incomplete"):
        run.assemble()
    # the cause gone: a rerun computes only that chunk, and failed.json goes away
    flag.unlink()
    again = run_sweep(squares, spec, bounds, out=tmp_path / "o")
    assert again.computed == (2,) and not again.failed
    assert not (tmp_path / "o" / "failed.json").exists()
    assert np.array_equal(again.assemble()["y"], 2.0 * np.arange(23.0) ** 2)


def test_resume_after_an_interrupt_computes_only_the_missing_chunks(tmp_path, monkeypatch):
    spec = {"scale": 1.0}
    bounds = chunk_bounds(40, 4)
    calls = []
    real = ChunkStore.write

    def interrupted(self, i, arrays):
        if len(calls) == 4:
            raise KeyboardInterrupt  # Ctrl-C while writing the fifth chunk
        calls.append(i)
        real(self, i, arrays)

    monkeypatch.setattr(ChunkStore, "write", interrupted)
    with pytest.raises(KeyboardInterrupt):
        run_sweep(squares, spec, bounds, out=tmp_path / "o")
    monkeypatch.setattr(ChunkStore, "write", real)
    assert calls == [0, 1, 2, 3]
    run = run_sweep(squares, spec, bounds, out=tmp_path / "o")
    assert run.computed == tuple(range(4, 10)) and not run.failed
    x = run.assemble()["x"]
    assert np.array_equal(x, np.arange(40.0))
    assert run_sweep(squares, spec, bounds, out=tmp_path / "o").computed == ()


def test_local_processes_same_order_and_failed_chunks_by_name():
    bounds = chunk_bounds(30, 3)
    serial = run_sweep(squares, {"scale": 3.0}, bounds).assemble()
    run = run_sweep(squares, {"scale": 3.0, "fail_at": [6]}, bounds, workers=2)  # "/" exists
    assert run.engine == "processes" and run.failed == {"c00000002": "InputError: chunk at 6 "
                                                                      "refuses"}
    ok = [p for p in run.parts if p is not None]
    assert np.array_equal(np.concatenate([p["y"] for p in ok]),
                          np.delete(serial["y"], np.s_[6:9]))


def test_a_worker_that_dies_fails_only_its_own_chunk():
    # the dying chunk breaks the pool, taking the chunks it held with it; those run
    # again one at a time, and only the culprit is reported
    bounds = chunk_bounds(24, 3)
    run = run_sweep(squares, {"scale": 1.0, "exit_at": [9]}, bounds, workers=2)
    assert list(run.failed) == [chunk_name(3)]
    assert "died" in run.failed[chunk_name(3)]
    assert all(p is not None for i, p in enumerate(run.parts) if i != 3)


class _BreaksWhileSubmitting:
    """A real pool whose submits raise BrokenProcessPool after the first ``sent`` (as
    when a worker dies while the sweep is still submitting, seen under load)."""

    def __init__(self, real, sent):
        self._real, self._left = real, sent
        self._broken = False

    def submit(self, *args):
        if self._left <= 0:
            self._broken = True
            raise pool.cf.process.BrokenProcessPool("a worker died (simulated)")
        self._left -= 1
        return self._real.submit(*args)

    def shutdown(self, **kw):
        pass


@pytest.mark.parametrize("sent", [0, 2])
def test_a_pool_that_breaks_during_the_submits_loses_no_chunk(monkeypatch, sent):
    """Before: BrokenProcessPool from a submit escaped the sweep (seen once in a full
    run at load 6, test_a_worker_that_dies_fails_only_its_own_chunk)."""
    from tracopt.parallel import sweep

    real, calls = sweep.process_pool, []

    def flaky(workers, warm=None):
        calls.append(workers)
        p = real(workers, warm)
        return _BreaksWhileSubmitting(p, sent) if len(calls) == 1 else p

    monkeypatch.setattr(sweep, "process_pool", flaky)
    bounds = chunk_bounds(18, 3)
    run = run_sweep(squares, {"scale": 1.0}, bounds, workers=2)
    assert not run.failed and all(p is not None for p in run.parts)
    assert np.array_equal(np.concatenate([p["y"] for p in run.parts]),
                          np.arange(18.0) ** 2)
    # sent: the rest ran as a sweep on a fresh pool; none sent: each chunk alone
    assert calls[1:] == ([2] if sent else [1] * len(bounds))


# -- the numbers: parallel = serial, bitwise ----------------------------------------------

def test_limit_surface_on_two_processes_equals_serial_bitwise(tmp_path):
    r, phi, K = [0.08, 0.3], [22.0, 31.0, 44.0], np.linspace(0.006, 0.05, 10)
    serial = tracopt.limit_surface(DRY, r, phi, K, progress=False, workers=1)
    par = tracopt.limit_surface(DRY, r, phi, K, progress=False, workers=2, chunk=10,
                                out=tmp_path / "s")
    assert same_surface(serial, par)
    assert sorted(p.name for p in (tmp_path / "s" / "chunks").iterdir()) == [
        f"{chunk_name(i)}.npz" for i in range(6)]
    # resumed from the folder: nothing computed, the same numbers
    again = tracopt.limit_surface(DRY, r, phi, K, progress=False, workers=2, chunk=10,
                                  out=tmp_path / "s")
    assert same_surface(serial, again)
    with pytest.raises(InputError, match="holds another sweep"):
        tracopt.limit_surface(DRY, r, phi, K, width=0.2, progress=False, chunk=10,
                              out=tmp_path / "s")


def test_critical_load_grid_on_two_processes_equals_serial_bitwise():
    soil = tracopt.soils.get("lunar")
    kw = {"soil": soil, "radius": [[0.08], [0.15]], "width": [0.05, 0.1, 0.2], "slip": 1.0,
          "chunk": 2, "progress": False}
    a, b = critical_load(workers=1, **kw), critical_load(workers=2, **kw)
    for key in ("load", "sinkage_ratio", "slip"):
        assert np.array_equal(getattr(a, key), getattr(b, key), equal_nan=True)
    assert np.array_equal(a.status, b.status) and a.shape == (2, 3)


def test_large_force_and_sinkage_batches_on_threads_equal_serial_bitwise():
    wheel = tracopt.Wheel(0.3, 0.1)
    rng = np.random.default_rng(0)
    h, s = rng.uniform(0.001, 0.2, 150_000), rng.uniform(-1.0, 1.0, 150_000)
    a = tracopt.wheel_forces(wheel, DRY, h, s, workers=1)
    b = tracopt.wheel_forces(wheel, DRY, h, s, workers=2)
    for key in ("drawbar_pull", "vertical_force", "torque", "entry_angle", "max_stress_angle"):
        assert np.array_equal(getattr(a, key), getattr(b, key), equal_nan=True)
    load, s2 = rng.uniform(5.0, 60.0, 6000), rng.uniform(-0.5, 1.0, 6000)
    assert np.array_equal(tracopt.sinkage_for_load(wheel, DRY, load, s2, workers=1),
                          tracopt.sinkage_for_load(wheel, DRY, load, s2, workers=4))


@pytest.mark.slow
def test_design_multistart_on_two_processes_equals_serial():
    spec = DesignSpec(load=50.0, drawbar_pull_fraction=0.15, slip_max=0.3)
    a = design(spec, tracopt.soils.get("lunar"), starts=6, workers=1)
    b = design(spec, tracopt.soils.get("lunar"), starts=6, workers=2)
    assert a.status == b.status == "optimal"
    assert (a.radius, a.width, a.mass, a.x) == (b.radius, b.width, b.mass, b.x)
