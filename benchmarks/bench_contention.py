"""Does one plant get slower when every core runs one, without any engine in the way?

  python benchmarks/bench_contention.py [--procs 1 16] [--plants 16] [--pin]
      [--demos FILE] [--out FILE]

The runner's speed-up over one worker (``bench_experiments.py``) is bounded by how much
slower one plant runs when ``k`` processes run plants at once. This measures that bound
directly, with plain processes and no Dask (issue 23, ``docs/benchmarks.md``). For each ``k``:

- **pure Python**: ``k`` processes each time the same pure-Python loop (no memory traffic,
  one thread): the machine's own slow-down when all its cores are busy (frequency, shared
  physical cores under the hypervisor);
- **plants**: ``k`` processes (the workers' environment,
  :data:`jaxpick.experiments.WORKER_ENV`) each harvest one warm-up plant and then the same
  plants ``0..plants-1`` (min-max, Pick-One); per plant, the wall time, and the process's CPU
  time over wall time (how many cores one plant keeps busy: extra threads of XLA's runtime
  or MuJoCo count here).

With ``--pin`` process ``i`` is pinned to core ``i`` before JAX is imported (XLA then sizes
its thread pools to that one core). Reported per ``k``: the mean time per loop and per plant
and their ratios to ``k = 1``; the ideal speed-up of ``k`` workers on these plants is then
``k / ratio``.
"""

from __future__ import annotations

import argparse
import json
import multiprocessing as mp
import os
import pathlib
import platform
import sys
import time

_LOOP = 20_000_000


def _python_loop(i, pin, barrier, q):
  if pin:
    os.sched_setaffinity(0, {i % os.cpu_count()})
  barrier.wait()
  t0 = time.perf_counter()
  s = 0
  for j in range(_LOOP):
    s += j * j
  q.put(time.perf_counter() - t0)


def _plants(i, pin, plants, demos, barrier, q):
  if pin:
    os.sched_setaffinity(0, {i % os.cpu_count()})
  from jaxpick import experiments   # the environment is the parent's: WORKER_ENV
  job = experiments.HarvestJob(("min_max",), ("pick_one",), demos=demos)
  job.run(100_002 + i)            # the warm-up: imports, the library, tracing
  barrier.wait()
  rows = []
  for p in range(plants):
    t0, c0 = time.perf_counter(), time.process_time()
    job.run(p)
    rows.append((time.perf_counter() - t0, time.process_time() - c0))
  q.put(rows)


def _spawn(target, k, args):
  ctx = mp.get_context("spawn")
  barrier, q = ctx.Barrier(k), ctx.Queue()
  ps = [ctx.Process(target=target, args=(i, *args, barrier, q)) for i in range(k)]
  for p in ps:
    p.start()
  out = [q.get() for _ in ps]
  for p in ps:
    p.join()
  return out


def main(argv=None):
  ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
  ap.add_argument("--procs", type=int, nargs="+", default=[1, 2])
  ap.add_argument("--plants", type=int, default=16)
  ap.add_argument("--pin", action="store_true")
  ap.add_argument("--demos", default=None)
  ap.add_argument("--out", default=None)
  a = ap.parse_args(argv)
  # Environment of the workers, set before any child is spawned (children inherit it).
  from jaxpick import experiments
  os.environ.update(experiments.WORKER_ENV)
  os.environ["JAX_COMPILATION_CACHE_DIR"] = experiments.compilation_cache_dir()
  rec = {"machine": platform.node(), "cpus": os.cpu_count(), "python": sys.version.split()[0],
         "pin": a.pin, "plants": a.plants, "loop": _LOOP,
         "time": time.strftime("%Y-%m-%d %H:%M:%S"), "runs": []}
  for k in a.procs:
    loops = _spawn(_python_loop, k, (a.pin,))
    rows = [r for proc in _spawn(_plants, k, (a.pin, a.plants, a.demos)) for r in proc]
    wall = sum(w for w, _ in rows) / len(rows)
    cpu = sum(c for _, c in rows) / sum(w for w, _ in rows)
    row = {"procs": k, "loop_seconds": sum(loops) / k, "plant_seconds": wall,
           "cpu_per_wall": cpu}
    rec["runs"].append(row)
    base = rec["runs"][0]
    for r in rec["runs"]:
      r["loop_ratio"] = r["loop_seconds"] / base["loop_seconds"]
      r["plant_ratio"] = r["plant_seconds"] / base["plant_seconds"]
      r["ideal_speedup"] = r["procs"] / r["plant_ratio"]
    print(json.dumps(row), flush=True)
    if a.out:
      pathlib.Path(a.out).parent.mkdir(parents=True, exist_ok=True)
      pathlib.Path(a.out).write_text(json.dumps(rec, indent=1) + "\n")
  print(json.dumps(rec, indent=1))
  return 0


if __name__ == "__main__":
  sys.exit(main())
