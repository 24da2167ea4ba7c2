"""Plant runs on Dask distributed: one task per (job, plant seed), results written once.

:func:`run_plants` harvests (or labels) many plants on a Dask cluster:

- **The cluster.** By default an embedded ``distributed.LocalCluster`` that the call starts
  and stops: one worker process per core, one thread each, bound to 127.0.0.1, no
  dashboard; each worker's XLA runs single-threaded (:data:`WORKER_ENV`) and each worker
  process is pinned to a core of its own (:mod:`jaxpick._affinity`, ``JAXPICK_PIN=0``: not).
  ``workers=0`` runs every task in this process (a one-process cluster, threads only): the
  reference that a multi-worker run must reproduce. ``address="HOST:PORT"`` joins a running
  cluster (``dask scheduler`` and ``dask worker`` processes on one or many machines, or
  dask-jobqueue on Slurm; ``docs/experiments.md``).
- **Exactly once.** Each plant is a task keyed by the job and the plant seed. Only this
  driver writes the output: it appends each plant's line when the task's result arrives
  (flushed, fsynced; :func:`jaxpick.data.append_json_line`). A rerun reads the file, skips
  every plant it holds (a torn last line, from a driver killed mid-write, is cut off) and
  submits the rest, so nothing finished is redone and nothing is duplicated. The job's
  description sits beside the file (``<file>.meta.json``); a rerun with another job into
  the same file is refused.
- **Failures.** A worker that dies has its tasks rescheduled on the others by the scheduler
  (a nanny starts a new worker); a task that raises is retried ``retries`` times. A plant
  that still fails is reported, after every other plant is written, by :class:`PlantRunError`.
- **Progress.** One bar across all workers, with rate and ETA (:mod:`jaxpick._progress`:
  tqdm on a terminal, plain lines when piped).
- **Stopping early.** ``deadline``: no new plant is submitted after it (those running
  finish and are written); ``max_plants``: at most this many new plants.

At most about two tasks per worker thread are in flight, so a deadline stops within one
plant per worker and the plants finished are, up to those, the first of the list.
"""

from __future__ import annotations

import contextlib
import dataclasses
import hashlib
import json
import logging
import os
import pathlib
import time
from collections.abc import Sequence

from jaxpick import _progress
from jaxpick.data import append_json_line, done_records

log = logging.getLogger("jaxpick")

WORKER_ENV = {"XLA_FLAGS": "--xla_cpu_multi_thread_eigen=false intra_op_parallelism_threads=1",
              "OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1",
              "JAX_PLATFORMS": "cpu", "JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS": "0",
              "JAXPICK_THREADS": "1"}
"""Environment of the embedded cluster's worker processes: one core each (JAX on the CPU,
XLA and BLAS single-threaded), so N workers use N cores and no more. They share JAX's
persistent compilation cache (:func:`compilation_cache_dir`), so a program compiled by one
worker is loaded, not compiled, by the others and by later runs."""


def compilation_cache_dir() -> str:
  """The workers' JAX compilation cache: ``$JAXPICK_JAX_CACHE``, else
  ``$XDG_CACHE_HOME/jaxpick/jax`` (``~/.cache/jaxpick/jax``)."""
  if os.environ.get("JAXPICK_JAX_CACHE"):
    return os.environ["JAXPICK_JAX_CACHE"]
  base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
  return os.path.join(base, "jaxpick", "jax")


class PlantRunError(RuntimeError):
  """Some plants failed after their retries; every other plant's line was written.

  Attributes:
    failed: ``{plant: error text}``.
    path: the output file.
  """

  def __init__(self, failed: dict, path):
    self.failed, self.path = dict(failed), pathlib.Path(path)
    first = next(iter(self.failed.items()))
    super().__init__(f"{path}: {len(failed)} plant(s) failed after retries (rerun to retry "
                     f"them; nothing else is redone), e.g. plant {first[0]}: {first[1]}")


@dataclasses.dataclass(frozen=True)
class RunSummary:
  """What :func:`run_plants` did.

  Attributes:
    path: the output file; done_before: plants it held already; written: plants this call
      wrote; skipped: plants not started (deadline, ``max_plants``); workers: worker threads
      of the cluster when the run started; seconds: wall time of the call; task_seconds: the
      sum over written plants of the task's own time on its worker.
  """
  path: pathlib.Path
  done_before: int
  written: int
  skipped: int
  workers: int
  seconds: float
  task_seconds: float


def job_key(job) -> str:
  """A short digest of ``job.describe()``: the task keys of two jobs never collide."""
  text = json.dumps(job.describe(), sort_keys=True, default=str)
  return hashlib.sha256(text.encode()).hexdigest()[:12]


def _check_meta(path: pathlib.Path, job, plan=None, digest: str | None = None) -> None:
  """Writes ``<path>.meta.json`` (the job's description and key, and ``plan``'s digest) or
  checks that the one there is this job's and ``plan``'s."""
  meta = path.with_name(path.name + ".meta.json")
  want = json.loads(json.dumps(job.describe(), default=str))
  if meta.exists():
    doc = json.loads(meta.read_text())
    have = doc.get("describe", {})
    if have != want:
      diff = sorted(k for k in set(have) | set(want) if have.get(k) != want.get(k))
      raise ValueError(f"{path}: written by another job (differs in {diff}); give another "
                       f"output folder, or remove {path} and {meta.name}")
  elif path.exists() and path.stat().st_size:
    raise ValueError(f"{path}: holds lines but no {meta.name}, so its job is unknown; give "
                     "another output folder")
  else:
    doc = {"describe": want, "key": job_key(job)}
  if plan is not None:
    if doc.setdefault("plans", {}).get(str(plan)) not in (None, digest):
      raise ValueError(f"{path}: was run under another version of the plan {plan}")
    doc["plans"][str(plan)] = digest
  if plan is not None or not meta.exists():
    meta.write_text(json.dumps(doc, indent=1, default=str))


def _task(job, plant: int) -> tuple[dict, float]:
  """What a worker runs: the job on one plant, and the seconds it took."""
  t0 = time.perf_counter()
  rec = job.run(int(plant))
  return rec, time.perf_counter() - t0


@contextlib.contextmanager
def cluster_client(workers: int | None = None, address: str | None = None):
  """A ``distributed.Client``: of the running cluster at ``address``, else of an embedded
  local cluster with ``workers`` single-threaded worker processes (default: one per core;
  0: tasks run in this process). The embedded cluster is stopped on exit."""
  import distributed
  with _quiet_dask():
    if address is not None:
      addr = address if "://" in address else f"tcp://{address}"
      with distributed.Client(addr, timeout=30) as client:
        yield client
      return
    yield from _local_client(workers)


@contextlib.contextmanager
def _quiet_dask():
  """Dask's own INFO lines (scheduler and nanny start-up, the comms closed at shutdown) stay
  out of the user's log; its warnings and errors are kept, except during the embedded
  cluster's shutdown, whose closed-connection tracebacks are expected."""
  names = ("distributed", "tornado")
  old = {n: logging.getLogger(n).level for n in names}
  for n in names:
    logging.getLogger(n).setLevel(logging.WARNING)
  try:
    yield
  finally:
    for n, lvl in old.items():
      logging.getLogger(n).setLevel(lvl)


def _local_client(workers):
  """The embedded cluster of :func:`cluster_client` (a generator: yields its client)."""
  import distributed
  n = (os.cpu_count() or 1) if workers is None else int(workers)
  if n < 0:
    raise ValueError(f"workers must be >= 0, got {workers}")
  started_before = _children()
  kw = dict(dashboard_address="127.0.0.1:0", silence_logs=logging.ERROR)
  if n == 0:   # in-process transport: no socket is opened
    cluster = distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=False, **kw)
  else:        # worker processes on the loopback address only
    cluster = distributed.LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                                       host="127.0.0.1", scheduler_port=0,
                                       env={**WORKER_ENV,
                                            "JAX_COMPILATION_CACHE_DIR": compilation_cache_dir()},
                                       preload=["jaxpick._affinity"], **kw)
  try:
    with distributed.Client(cluster) as client:
      yield client
  finally:
    _close(cluster, started_before)


def _children() -> set:
  import psutil
  return {c.pid for c in psutil.Process().children(recursive=True)}


def _close(cluster, started_before: set) -> None:
  """Stops an embedded cluster. On a loaded machine a worker can take longer to exit than
  Dask waits for; then its processes (those started since ``started_before``) are killed, so
  no worker outlives the run."""
  quiet = {n: logging.getLogger(n).level for n in ("distributed", "tornado")}
  for n in quiet:   # connections closing under a worker's feet are expected here
    logging.getLogger(n).setLevel(logging.CRITICAL)
  try:
    cluster.close(timeout=120)
  except Exception as e:  # noqa: BLE001 - a slow shutdown must not lose a finished run
    log.warning("stopping the local Dask cluster: %s: %s; killing its worker processes",
                type(e).__name__, e)
    _kill_workers(started_before)
  finally:
    for n, lvl in quiet.items():
      logging.getLogger(n).setLevel(lvl)


def _kill_workers(started_before: set) -> None:
  import psutil
  for pid in _children() - started_before:
    try:
      proc = psutil.Process(pid)
      if any("spawn_main" in part for part in proc.cmdline()):   # a worker, not the tracker
        proc.kill()
    except psutil.Error:
      pass


def _threads(client) -> int:
  """Worker threads of the cluster (every worker, as ``Client.nthreads`` lists them)."""
  return sum(client.nthreads().values())


def run_plants(job, plants: Sequence[int], path, *, workers: int | None = None,
               address: str | None = None, client=None, retries: int = 2,
               deadline: float | None = None, max_plants: int | None = None,
               progress: bool = True, desc: str | None = None, plan=None) -> RunSummary:
  """Runs ``job`` on every plant of ``plants`` not yet in ``path`` (see the module docstring).

  Args:
    job: a plant job (:class:`jaxpick.experiments.HarvestJob`, :class:`LabelJob`, or any
      picklable object with ``run(plant) -> dict`` and ``describe() -> dict``).
    plants: plant seeds, in the order to submit them.
    path: the JSON-lines output file (its folder is created).
    workers, address: the cluster (:func:`cluster_client`); client: an open
      ``distributed.Client`` to use instead (not closed here).
    retries: times a task that raised is tried again.
    deadline: ``time.time()`` after which no new plant is submitted.
    max_plants: submit at most this many new plants.
    progress: draw the bar; desc: its label (default: the file's name).
    plan: a pre-registered plan file (:func:`jaxpick.experiments.write_plan`): the run starts
      only if its hash holds and it is older than the output; its digest is kept in the
      output's ``.meta.json``.

  Returns:
    A :class:`RunSummary`.

  Raises:
    ValueError: ``path`` was written by another job; a plant the job refuses; a plan that
      was edited or that came after the run had started.
    PlantRunError: plants that failed after their retries (the others are written).
  """
  t_start = time.perf_counter()
  path = pathlib.Path(path)
  path.parent.mkdir(parents=True, exist_ok=True)
  plants = [int(p) for p in plants]
  if len(set(plants)) != len(plants):
    raise ValueError(f"{path}: a plant seed is given twice")
  if hasattr(job, "check_plants"):
    job.check_plants(plants)
  digest = None
  if plan is not None:
    from jaxpick.experiments._protocol import check_plan
    digest = check_plan(plan, outputs=[path])["sha256"]
  _check_meta(path, job, plan, digest)
  done = done_records(path)
  left = [p for p in plants if p not in done]
  todo = left if max_plants is None else left[:max(int(max_plants), 0)]
  n_skip = len(left) - len(todo)
  if not todo:
    return RunSummary(path, len(done), 0, n_skip, 0, time.perf_counter() - t_start, 0.0)
  ctx = contextlib.nullcontext(client) if client is not None else cluster_client(workers,
                                                                                 address)
  written, failed, task_s = 0, {}, 0.0
  with ctx as cl:
    import distributed
    n_threads = max(_threads(cl), 1)
    window = max(2 * n_threads, 2)
    key = job_key(job)
    bar = _progress.progress(total=len(todo), desc=desc or path.name, unit="plant",
                             enabled=progress)
    queue = list(todo)
    pending = distributed.as_completed()
    futures = {}

    def submit():
      while queue and len(futures) < window:
        if deadline is not None and time.time() > deadline:
          return
        p = queue.pop(0)
        f = cl.submit(_task, job, p, key=f"{job.tag}-{key}-plant-{p}", retries=retries,
                      pure=False)
        futures[f.key] = p
        pending.add(f)

    submit()
    try:
      for f in pending:
        p = futures.pop(f.key)
        try:
          rec, sec = f.result()
        except Exception as e:  # noqa: BLE001 - a plant's failure is reported, not fatal
          failed[p] = f"{type(e).__name__}: {e}"
          log.warning("%s: plant %d failed: %s", path, p, failed[p])
        else:
          if int(rec.get("plant", -1)) != p:
            raise RuntimeError(f"{path}: the task of plant {p} returned plant "
                               f"{rec.get('plant')!r}")
          append_json_line(path, rec)
          written += 1
          task_s += sec
        f.release()
        bar.update(1)   # the bar shows the rate and the ETA
        submit()
    finally:
      for f in list(pending.futures):
        f.cancel()
      bar.close()
  n_skip += len(queue)
  summary = RunSummary(path, len(done), written, n_skip, n_threads,
                       time.perf_counter() - t_start, task_s)
  if failed:
    raise PlantRunError(failed, path)
  return summary


def _lines(sources):
  """The records of the JSON-lines files ``sources`` (files, or folders: their ``*.jsonl``;
  a path that does not exist holds none), in order; a torn last line is dropped."""
  from jaxpick.data import read_json_lines
  for src in sources:
    src = pathlib.Path(src)
    files = sorted(src.glob("*.jsonl")) if src.is_dir() else [src] if src.exists() else []
    for f in files:
      for _, _, r in read_json_lines(f)[0]:
        yield r


def read_plants(*sources) -> list[dict]:
  """Every plant line of ``sources`` (:func:`_lines`), sorted by plant; a plant seen twice
  keeps its first line."""
  seen: dict = {}
  for r in _lines(sources):
    seen.setdefault(int(r["plant"]), r)
  return [seen[k] for k in sorted(seen)]


def per_plant_runs(*sources) -> dict:
  """``{run: {plant: metrics}}`` of the plant lines of ``sources`` (files or folders); a run
  seen twice for a plant keeps the first."""
  per: dict = {}
  for r in _lines(sources):
    for run, m in r.get("runs", {}).items():
      per.setdefault(run, {}).setdefault(int(r["plant"]), m)
  return per
