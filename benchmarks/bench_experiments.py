"""Plant runs on Dask: plants per second against the number of workers, and the engine's own
overhead per task (issue 23, ``docs/benchmarks.md``).

  python benchmarks/bench_experiments.py [--workers 1 2] [--plants-per-worker 4]
      [--schedulers min_max] [--out benchmarks/results/experiments_<machine>.json]

For each worker count ``w`` an embedded cluster of ``w`` single-threaded worker processes
(:func:`jaxpick.experiments.cluster_client`) harvests ``plants_per_worker * w`` benchmark
plants (fresh seeds per configuration), or with ``--plants N`` the same plants 0..N-1 for
every ``w`` (Pick-One, the named schedulers), into a fresh file. A first run (one worker,
two plants) fills JAX's persistent compilation cache, as a user's first run does, so that
every configuration loads the same compiled programs.

Three phases are timed apart for each ``w``:
- the cluster's start-up;
- the warm-up: every worker harvests one plant outside the measured set (plant
  ``100_002 + i``, pinned to worker ``i``), its first in that process. That plant pays for
  importing jaxpick, fitting the library, and tracing and lowering the planner's programs
  (JAX caches compiled programs on disk, not traces);
- the run of the measured plants.

Reported per ``w``: the three times; plants per second of the run (warm workers: what a long
run or a long-lived cluster sees), its speed-up over ``w = 1`` and the parallel efficiency
(speed-up / w); the end-to-end rate (plants over start + warm-up + run: what one command of
that many plants sees) and its speed-up.

The engine's overhead: 400 empty tasks (a job whose ``run`` returns at once) through the same
runner (one line written per task, the progress bar off) on ``max(workers)`` workers, per
task.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import pathlib
import platform
import sys
import tempfile
import time


@dataclasses.dataclass(frozen=True)
class EmptyJob:
  """A plant job that does nothing: the runner's and Dask's cost alone."""
  tag = "empty"

  def describe(self):
    return {"job": "empty"}

  def run(self, plant):
    return {"plant": int(plant)}


def _ratios(rec):
  """Speed-ups over the one-worker run (steady and end-to-end), once it is in ``rec``."""
  base = next((r for r in rec["runs"] if r["workers"] == 1), None)
  for r in rec["runs"]:
    if base is not None:
      r["speedup_vs_1"] = r["plants_per_second"] / base["plants_per_second"]
      r["efficiency"] = r["speedup_vs_1"] / r["workers"]
      r["end_to_end_speedup_vs_1"] = (r["end_to_end_plants_per_second"]
                                      / base["end_to_end_plants_per_second"])


def main(argv=None):
  ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
  ap.add_argument("--workers", type=int, nargs="+", default=[1, 2])
  ap.add_argument("--plants-per-worker", type=int, default=4)
  ap.add_argument("--plants", type=int, default=None,
                  help="harvest the same plants 0..N-1 with every worker count (instead of "
                       "plants-per-worker x w fresh seeds): equal work, comparable rates")
  ap.add_argument("--schedulers", nargs="+", default=["min_max"])
  ap.add_argument("--demos", default=None)
  ap.add_argument("--empty-tasks", type=int, default=400)
  ap.add_argument("--out", default=None)
  a = ap.parse_args(argv)
  from jaxpick import experiments
  job = experiments.HarvestJob(tuple(a.schedulers), ("pick_one",),
                               demos=experiments.resolve_demos(a.demos))
  tmp = pathlib.Path(tempfile.mkdtemp(prefix="bench_experiments_"))
  rec = {"machine": platform.node(), "cpus": os.cpu_count(), "python": sys.version.split()[0],
         "schedulers": a.schedulers, "plants_per_worker": a.plants_per_worker,
         "same_plants": a.plants,
         "time": time.strftime("%Y-%m-%d %H:%M:%S"), "runs": []}
  t0 = time.perf_counter()
  experiments.run_plants(job, [100_000, 100_001], tmp / "warm.jsonl", workers=1,
                         progress=False)
  rec["warmup_seconds"] = round(time.perf_counter() - t0, 2)
  print(f"warm-up (1 worker, 2 plants, fills the compilation cache): "
        f"{rec['warmup_seconds']} s", flush=True)
  first = 0
  for w in a.workers:
    if a.plants is not None:
      plants = range(a.plants)
    else:
      n = a.plants_per_worker * w
      plants = range(first, first + n)
      first += n
    t0 = time.perf_counter()
    with experiments.cluster_client(w) as client:
      client.wait_for_workers(w, timeout=600)
      start = time.perf_counter() - t0
      t0 = time.perf_counter()
      addrs = sorted(client.scheduler_info()["workers"])
      client.gather([client.submit(job.run, 100_002 + i, workers=[a], pure=False,
                                   allow_other_workers=False) for i, a in enumerate(addrs)])
      warm = time.perf_counter() - t0
      s = experiments.run_plants(job, plants, tmp / f"w{w}.jsonl", client=client,
                                 progress=False)
    row = {"workers": w, "plants": s.written, "start_seconds": round(start, 2),
           "warm_seconds": round(warm, 2), "run_seconds": round(s.seconds, 2),
           "plants_per_second": s.written / s.seconds,
           "end_to_end_plants_per_second": s.written / (start + warm + s.seconds),
           "task_seconds_mean": s.task_seconds / max(s.written, 1)}
    rec["runs"].append(row)
    print(json.dumps(row), flush=True)
    _ratios(rec)
    if a.out:   # after every worker count: a call cut short keeps what it measured
      pathlib.Path(a.out).parent.mkdir(parents=True, exist_ok=True)
      pathlib.Path(a.out).write_text(json.dumps(rec, indent=1) + "\n")
  w = max(a.workers)
  with experiments.cluster_client(w) as client:
    client.wait_for_workers(w, timeout=600)
    s = experiments.run_plants(EmptyJob(), range(a.empty_tasks), tmp / "empty.jsonl",
                               client=client, progress=False)
  rec["engine_overhead"] = {"workers": w, "tasks": s.written, "seconds": round(s.seconds, 3),
                            "ms_per_task": 1000 * s.seconds / s.written,
                            "ms_per_task_per_worker": 1000 * s.seconds * w / s.written}
  print(json.dumps(rec["engine_overhead"]), flush=True)
  text = json.dumps(rec, indent=1)
  if a.out:
    pathlib.Path(a.out).parent.mkdir(parents=True, exist_ok=True)
    pathlib.Path(a.out).write_text(text + "\n")
  print(text)
  return 0


if __name__ == "__main__":
  sys.exit(main())
