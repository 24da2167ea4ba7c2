"""Timing helpers shared by the benchmark scripts (run as ``python benchmarks/bench_*.py``)."""

import time


def best_of(fn, repeat: int, *, warmup: bool = False) -> float:
  """Best wall time in seconds of ``fn()`` over ``repeat`` runs (after one untimed call if
  ``warmup``). ``fn`` must block until its result is ready (``jax.block_until_ready``)."""
  if warmup:
    fn()
  ts = []
  for _ in range(repeat):
    t = time.perf_counter()
    fn()
    ts.append(time.perf_counter() - t)
  return min(ts)


def write_report(rep: dict, out) -> None:
  """Writes a benchmark's JSON report to ``out`` (parent folders created) and says so; nothing
  without ``out``."""
  import json
  import pathlib
  if not out:
    return
  pathlib.Path(out).parent.mkdir(parents=True, exist_ok=True)
  pathlib.Path(out).write_text(json.dumps(rep, indent=1))
  print(f"wrote {out}")
