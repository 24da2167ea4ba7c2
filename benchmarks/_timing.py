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
