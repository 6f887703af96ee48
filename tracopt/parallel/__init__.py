"""Sweeps on all local cores and on Dask clusters (docs/scaling.md).

The layer just above :mod:`tracopt.common`: it knows nothing of the model. A sweep is a
*task function* ``task(spec, start, stop) -> dict of arrays`` over a flat range of
points cut into chunks, a small picklable ``spec`` from which every worker rebuilds its
points itself (no arrays travel to the workers), and a driver that runs the chunks

* serially (``workers=1``),
* on a persistent pool of local worker processes (:mod:`tracopt.parallel.pool`,
  ``workers=N``; the forkserver start method), or
* on a Dask cluster (:mod:`tracopt.parallel.cluster`, ``scheduler=``; Dask is an
  optional dependency, imported only then),

writes each finished chunk whole into a resumable folder of npz chunks
(:mod:`tracopt.parallel.store`) when asked, and assembles the chunks in grid order,
whatever the order in which they finished (:func:`tracopt.parallel.sweep.run_sweep`).
Results do not depend on how a sweep is cut or where a chunk ran: each task function
computes every point independently of the other chunks.
"""
