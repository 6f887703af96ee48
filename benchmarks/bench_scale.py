"""Sweeps on all cores and on Dask: points/s of a limit surface, measured in one run.

    python benchmarks/bench_scale.py [--n 40] [--repeat 3] [--no-dask] [--dask-defaults]
                                     [--baseline DIR]

The n x n x n surface of benchmarks/bench_surface.py (dry sand, b = 0.1 m, slips [0, 1];
r in [0.05, 1] m, phi in [20, 45] deg, K in [0.005, 0.05] m), solved in this process,
alternating, ``--repeat`` times:

* ``scan``: serially with the full scan start (``start="scan"``, the method before the
  neighbour start), CPU time per point: the baseline of the per-point cost;
* ``serial``: serially with the neighbour start (the default), CPU time per point and
  wall-clock points/s: the baseline of the speed-ups;
* ``2 local workers``: ``workers=2`` (the pool started and warmed before the timing);
* ``2-worker LocalCluster``: ``scheduler=`` a ``dask.distributed.LocalCluster`` of two
  worker processes, :func:`tracopt.parallel.cluster.local_cluster` (Dask's settings for
  sweeps, ``SWEEP_SETTINGS``; started and warmed before the timing);
* ``LocalCluster, Dask defaults`` (with ``--dask-defaults``): the same with Dask's
  default settings, in a second cluster started after the first one is closed (an idle
  cluster's timers would load the machine); its serial reference is timed again next to
  it (``serial (defaults phase)``).

* ``baseline`` (with ``--baseline DIR``, e.g. a worktree of the previous version): the
  serial neighbour-start surface computed by the tracopt of ``DIR`` (put first on
  ``sys.path``) in a child process started for each repetition, CPU time of the child's
  computation only; its statuses and h/r are compared with this version's.

Every parallel result is checked bitwise against the serial one. Printed per
repetition: wall and CPU time, points/s, ratios against the serial run of the same
repetition, and the 1-minute load average before and after (the machine is shared: a
load above the number of cores slows every wall-clock number); then the medians. The
CPU seconds of the chunks summed over the workers show how much the work itself grew
when two processes ran at once.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time

import numpy as np

import tracopt
from tracopt.limits.surface import warm_kernels
from tracopt.parallel.pool import process_pool

#: The child of ``--baseline``: the serial surface of another checkout of tracopt.
BASELINE = """
import sys, time, json
sys.path.insert(0, sys.argv[1])
import numpy as np, tracopt
assert tracopt.__file__.startswith(sys.argv[1]), tracopt.__file__
n = int(sys.argv[2])
grid = (np.linspace(0.05, 1.0, n), np.linspace(20.0, 45.0, n), np.linspace(0.005, 0.05, n))
soil = tracopt.soils.get("dry-sand")
tracopt.limit_surface(soil, [0.1, 0.2], [25.0], [0.01], progress=False, workers=1)
c, t = time.process_time(), time.perf_counter()
s = tracopt.limit_surface(soil, *grid, progress=False, workers=1)
cpu, wall = time.process_time() - c, time.perf_counter() - t
np.savez(sys.argv[3], sinkage_ratio=s.sinkage_ratio, slip=s.slip, status=s.status.astype(str))
print(json.dumps({"cpu": cpu, "wall": wall, "chunk_cpu": s.timings.get("cpu", float("nan"))}))
"""


def run_baseline(path, n, rec):
    """The serial surface of the tracopt at ``path`` in a child process: its arrays."""
    with tempfile.TemporaryDirectory() as tmp:
        out = os.path.join(tmp, "baseline.npz")
        load0 = os.getloadavg()[0]
        proc = subprocess.run([sys.executable, "-c", BASELINE, os.path.abspath(path), str(n),
                               out], capture_output=True, text=True, check=True)
        load1 = os.getloadavg()[0]
        r = json.loads(proc.stdout.strip().splitlines()[-1])
        rec.setdefault("baseline", []).append({**r, "load": (load0, load1)})
        with np.load(out) as d:
            return {k: d[k] for k in d.files}


def same(a, b) -> bool:
    return (np.array_equal(a.sinkage_ratio, b.sinkage_ratio, equal_nan=True)
            and np.array_equal(a.slip, b.slip, equal_nan=True)
            and np.array_equal(a.status, b.status))


def start_cluster(soil, sweep: bool):
    """(client, cluster) of 2 worker processes, with Dask's settings for sweeps or its
    defaults, started and warmed."""
    from dask.distributed import Client, LocalCluster

    from tracopt.parallel.cluster import local_cluster

    t = time.perf_counter()
    if sweep:
        cluster = local_cluster(2)
    else:
        cluster = LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                               dashboard_address=None)
    client = Client(cluster)
    tracopt.limit_surface(soil, [0.1, 0.2], [30.0], np.linspace(0.01, 0.02, 4),
                          scheduler=client, progress=False, chunk=4)
    print(f"LocalCluster of 2 workers ({'settings for sweeps' if sweep else 'Dask defaults'}) "
          f"started and warmed in {time.perf_counter() - t:.2f} s")
    return client, cluster


def timed(label, rec, fn, client=None):
    """Run ``fn``, record its wall and CPU times; with a Dask ``client`` also the CPU
    of every process of the cluster (its workers' and this process's, which holds a
    LocalCluster's scheduler and nannies)."""
    load0 = os.getloadavg()[0]
    w0 = client.run(time.process_time) if client is not None else {}
    t, c = time.perf_counter(), time.process_time()
    out = fn()
    wall, cpu = time.perf_counter() - t, time.process_time() - c
    w1 = client.run(time.process_time) if client is not None else {}
    load1 = os.getloadavg()[0]
    total = cpu + sum(w1[k] - w0[k] for k in w0 if k in w1) if client is not None else cpu
    rec.setdefault(label, []).append({"wall": wall, "cpu": cpu, "load": (load0, load1),
                                      "chunk_cpu": out.timings.get("cpu", float("nan")),
                                      "all_cpu": total})
    return out


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--n", type=int, default=40)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--no-dask", action="store_true")
    ap.add_argument("--dask-defaults", action="store_true",
                    help="also time a LocalCluster with Dask's default settings")
    ap.add_argument("--baseline", metavar="DIR",
                    help="also time the serial surface of the tracopt in DIR (a checkout)")
    args = ap.parse_args()
    soil = tracopt.soils.get("dry-sand")
    n = args.n
    grid = (np.linspace(0.05, 1.0, n), np.linspace(20.0, 45.0, n), np.linspace(0.005, 0.05, n))
    N = n ** 3
    warm_kernels()
    t = time.perf_counter()
    pool = process_pool(2, warm_kernels)
    list(pool.map(abs, range(4)))  # both workers started and warm
    print(f"local pool of 2 workers started and warmed in {time.perf_counter() - t:.2f} s")
    client = cluster = None
    if not args.no_dask:
        client, cluster = start_cluster(soil, sweep=True)
    rec = {}
    kw = {"progress": False}
    try:
        for rep in range(args.repeat):
            scan = timed("scan", rec, lambda: tracopt.limit_surface(
                soil, *grid, start="scan", workers=1, **kw))
            serial = timed("serial", rec, lambda: tracopt.limit_surface(
                soil, *grid, workers=1, **kw))
            if args.baseline:
                old = run_baseline(args.baseline, n, rec)
                ok = np.array_equal(old["status"], serial.status.astype(str))
                both = (serial.status == "optimal") & (old["status"] == "optimal")
                dmax = float(np.max(np.abs(old["sinkage_ratio"][both]
                                           - serial.sinkage_ratio[both]), initial=0.0))
                smax = float(np.max(np.abs(old["slip"][both] - serial.slip[both]),
                                    initial=0.0))
                nan = np.array_equal(np.isnan(old["sinkage_ratio"]),
                                     np.isnan(serial.sinkage_ratio))
                print(f"rep {rep}: baseline vs this version: statuses equal {ok}, "
                      f"max |dh/r| {dmax:.2e}, max |d slip| {smax:.2e} ({int(both.sum())} "
                      f"points optimal in both), NaN at the same points {nan}")
            local = timed("2 local workers", rec, lambda: tracopt.limit_surface(
                soil, *grid, workers=2, **kw))
            runs = [("2 local workers", local)]
            if client is not None:
                dask = timed("2-worker LocalCluster", rec, lambda: tracopt.limit_surface(
                    soil, *grid, scheduler=client, **kw), client)
                runs.append(("2-worker LocalCluster", dask))
            ok = np.array_equal(scan.status, serial.status)
            both = serial.status == "optimal"
            dmax = float(np.max(np.abs(scan.sinkage_ratio[both] - serial.sinkage_ratio[both])))
            print(f"rep {rep}: scan vs neighbour start: statuses equal {ok}, "
                  f"max |dh/r| {dmax:.2e}; fallbacks {scan.fallbacks} / {serial.fallbacks}")
            for label, res in runs:
                print(f"  {label}: bitwise equal to serial {same(serial, res)}")
            base = rec["serial"][-1]["wall"]
            for label in rec:
                r = rec[label][-1]
                print(f"  {label:22s} wall {r['wall']:6.2f} s ({N / r['wall']:7.0f} points/s, "
                      f"{base / r['wall']:.2f}x serial), CPU here {1e6 * r['cpu'] / N:6.1f} "
                      f"us/point, chunk CPU {r['chunk_cpu']:6.2f} s, load "
                      f"{r['load'][0]:.2f}->{r['load'][1]:.2f}", flush=True)
        if client is not None and args.dask_defaults:
            client.close()
            cluster.close()
            client, cluster = start_cluster(soil, sweep=False)
            for _ in range(args.repeat):
                serial = timed("serial (defaults phase)", rec, lambda: tracopt.limit_surface(
                    soil, *grid, workers=1, **kw))
                dask = timed("LocalCluster, Dask defaults", rec, lambda: tracopt.limit_surface(
                    soil, *grid, scheduler=client, **kw), client)
                base = rec["serial (defaults phase)"][-1]["wall"]
                for label in ("serial (defaults phase)", "LocalCluster, Dask defaults"):
                    r = rec[label][-1]
                    print(f"  {label:28s} wall {r['wall']:6.2f} s ({base / r['wall']:.2f}x "
                          f"serial), chunk CPU {r['chunk_cpu']:6.2f} s, load "
                          f"{r['load'][0]:.2f}->{r['load'][1]:.2f}, bitwise equal to serial "
                          f"{same(serial, dask) if label != 'serial (defaults phase)' else '-'}",
                          flush=True)
    finally:
        if client is not None:
            client.close()
            cluster.close()
    med = {k: {f: float(np.median([r[f] for r in v])) for f in ("wall", "cpu", "chunk_cpu",
                                                                 "all_cpu")}
           for k, v in rec.items()}
    loads = [x for v in rec.values() for r in v for x in r["load"]]
    print(f"\nmedians over {args.repeat} runs, {n}^3 = {N} points, load average "
          f"{min(loads):.2f}-{max(loads):.2f} on {os.cpu_count()} cores:")
    for label, m in med.items():
        ref = med["serial (defaults phase)" if "defaults" in label else "serial"]["wall"]
        print(f"  {label:28s} {N / m['wall']:7.0f} points/s ({ref / m['wall']:.2f}x "
              f"serial), chunk CPU {1e6 * m['chunk_cpu'] / N:6.1f} us/point")
    print(f"  per-point CPU, one core: scan start {1e6 * med['scan']['cpu'] / N:.1f} us, "
          f"neighbour start {1e6 * med['serial']['cpu'] / N:.1f} us "
          f"(ratio {med['serial']['cpu'] / med['scan']['cpu']:.3f})")
    if "baseline" in med:
        print(f"  per-point CPU, one core: baseline {1e6 * med['baseline']['cpu'] / N:.1f} us, "
              f"this version {1e6 * med['serial']['cpu'] / N:.1f} us (ratio "
              f"{med['serial']['cpu'] / med['baseline']['cpu']:.3f})")
    if "LocalCluster, Dask defaults" in med:
        print(f"  LocalCluster, Dask defaults: "
              f"{med['serial (defaults phase)']['wall'] / med['LocalCluster, Dask defaults']['wall']:.2f}x "
              f"its serial run (Dask's settings for sweeps: "
              f"{med['serial']['wall'] / med['2-worker LocalCluster']['wall']:.2f}x)")
    for label in ("2 local workers", "2-worker LocalCluster", "LocalCluster, Dask defaults"):
        if label in med:
            ref = "serial (defaults phase)" if "defaults" in label else "serial"
            est = med[ref]["chunk_cpu"] / (med[label]["chunk_cpu"] / 2)
            print(f"  {label}: with two free cores and balanced chunks at most {est:.2f}x "
                  f"(serial chunk CPU / half the parallel chunk CPU)")
            if "Cluster" in label:
                extra = med[label]["all_cpu"] / med[ref]["cpu"] - 1
                print(f"    CPU of all the cluster's processes: {med[label]['all_cpu']:.2f} s, "
                      f"{100 * extra:+.1f} % of the serial run's {med[ref]['cpu']:.2f} s "
                      f"(at most {2 / (1 + extra):.2f}x on two free cores)")


if __name__ == "__main__":
    main()
