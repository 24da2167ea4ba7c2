"""How the cluster physics' pick outcomes depend on its assumed constants (issue 24).

  python benchmarks/cluster_sensitivity.py run [--plants 40] [--stage 20] [--workers 2]
      [--out runs/cluster_sensitivity] [--only NAME ...]
  python benchmarks/cluster_sensitivity.py report [--out runs/cluster_sensitivity]
      [--results DIR] [--png docs/img/cluster_sensitivity.png]

A one-at-a-time parameter study, not a tuning: min-max Pick-One on the cluster physics
(``BenchmarkConfig(physics="cluster")``, ``sim.CLUSTER_PLANTS``, the default generated
demonstrations) for each :data:`VARIANTS` entry, a copy of the default
:class:`jaxpick.sim.ClusterParams` with one constant changed. The defaults stay as they are,
whatever this finds; nothing here chooses a constant.

- **Plants**: seeds :data:`FIRST` .. ``FIRST + plants - 1`` (303,000..), disjoint from every
  seed used before: the benchmark's 0..99, the realism run's 0..299, the tests' 300..5,299,
  labels 10,000.., validation 20,000.., the registered ladder's 300,000..301,199 and the
  registered policy comparison's 302,000..302,999. :func:`check_plants` refuses
  300,000..302,999 (:data:`REGISTERED`).
- **Common random numbers**: every variant harvests the same plants with the same key,
  ``fold_in(key(0), p)`` (:class:`jaxpick.experiments.HarvestJob` seed 0), so the
  differences against the default are paired per plant.
- ``run`` writes one JSON-lines file per variant, ``<out>/<variant>/plants.jsonl``, through
  :func:`jaxpick.experiments.run_plants` (resumable: a rerun skips finished plants). With
  ``--stage K`` every variant gets the first K plants before any gets more, so a run cut short
  leaves a complete, smaller study.
- ``report`` reads them (:func:`jaxpick.reports.sensitivity.sensitivity_report`) and writes
  ``sensitivity.json``, ``sensitivity_table.md`` into ``--results`` (default ``--out``) and
  the plot to ``--png``. It harvests nothing.
"""

from __future__ import annotations

import argparse
import dataclasses
import pathlib
import sys
import time

FIRST = 303_000
"""The study's first plant seed."""
REGISTERED = range(300_000, 303_000)
"""The registered plans' plants (the ladder's 300,000..301,199, the policy comparison's
302,000..302,999): never harvested here."""
BASELINE = "default"
RUN = "min_max/pick_one"
STUDY = {
    "detach_force": (1.5, 2.5),
    "grip_friction": (1.0, 1.5),
    "friction": (0.3, 0.8),
    "stiffness": (0.025, 0.1),
    "berry_density": (900.0, 1100.0),
}
"""The constants varied, one at a time, and their values besides the default."""


def variants() -> dict:
  """``{name: (constant or None, value or None, ClusterParams)}``: the default first, then
  each :data:`STUDY` constant at each of its values (names ``"<constant>=<value>"``)."""
  from jaxpick import sim
  base = sim.ClusterParams()
  out = {BASELINE: (None, None, base)}
  for name, values in STUDY.items():
    for v in values:
      out[f"{name}={v:g}"] = (name, float(v), dataclasses.replace(base, **{name: v}))
  return out


def check_plants(plants) -> list[int]:
  """The plant seeds as ints.

  Raises:
    ValueError: a seed of the registered plans (:data:`REGISTERED`).
  """
  plants = [int(p) for p in plants]
  bad = [p for p in plants if p in REGISTERED]
  if bad:
    raise ValueError(f"cluster_sensitivity: plants {bad[:5]} belong to the registered plans "
                     "(300,000..302,999: benchmarks/plans/cluster_ladder.json, "
                     "cluster_policies.json); use seeds from 303,000")
  return plants


def job(params):
  """The harvest job of one variant: min-max Pick-One on the cluster physics."""
  from jaxpick import experiments, pipeline
  cfg = pipeline.BenchmarkConfig(physics="cluster", cluster=params)
  return experiments.HarvestJob(schedulers=("min_max",), modes=("pick_one",), cfg=cfg, seed=0)


def _run(args) -> int:
  from jaxpick import experiments
  plants = check_plants(range(FIRST, FIRST + args.plants))
  vs = variants()
  names = args.only or list(vs)
  unknown = sorted(set(names) - set(vs))
  if unknown:
    raise SystemExit(f"unknown variants {unknown}; known: {list(vs)}")
  stages = list(range(args.stage, args.plants, args.stage)) + [args.plants] if args.stage \
      else [args.plants]
  out = pathlib.Path(args.out)
  t0 = time.perf_counter()
  with experiments.cluster_client(args.workers) as client:
    for n in stages:
      for name in names:
        s = experiments.run_plants(job(vs[name][2]), plants[:n], out / name / "plants.jsonl",
                                   client=client, desc=f"{name} ({n})")
        print(f"{name}: {s.done_before + s.written} plants ({s.written} new, task "
              f"{s.task_seconds:.0f} s), {time.perf_counter() - t0:.0f} s", flush=True)
  return 0


def _report(args) -> int:
  from jaxpick.reports import sensitivity
  vs = variants()
  rep = sensitivity.sensitivity_report(
      args.out, {k: (c, v) for k, (c, v, _) in vs.items()}, baseline=BASELINE, run=RUN,
      results_dir=args.results or args.out, png=args.png,
      defaults={c: getattr(vs[BASELINE][2], c) for c in STUDY})
  print(sensitivity.format_table(rep))
  return 0


def main(argv=None) -> int:
  ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
  sub = ap.add_subparsers(dest="cmd", required=True)
  r = sub.add_parser("run", help="harvest every variant's plants (resumable)")
  r.add_argument("--plants", type=int, default=40)
  r.add_argument("--stage", type=int, default=0,
                 help="give every variant the first K plants before any gets more")
  r.add_argument("--workers", type=int, default=2)
  r.add_argument("--out", default="runs/cluster_sensitivity")
  r.add_argument("--only", nargs="*", help="variant names (default: all)")
  p = sub.add_parser("report", help="the table, the JSON and the plot")
  p.add_argument("--out", default="runs/cluster_sensitivity")
  p.add_argument("--results", default=None, help="where the JSON and table go (default --out)")
  p.add_argument("--png", default="docs/img/cluster_sensitivity.png")
  args = ap.parse_args(argv)
  return _run(args) if args.cmd == "run" else _report(args)


if __name__ == "__main__":
  sys.exit(main())
