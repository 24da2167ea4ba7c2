"""Outcome labels and the scheduler trained on them (``docs/outcomes.md``).

Usage (``jaxpick-outcomes`` or ``python scripts/outcomes.py``):
  jaxpick-outcomes generate [--out runs/outcomes] [--plants 200] [--start 10000]
      [--workers N | --address HOST:PORT] [--samples 4] [--explore 0.3]
      [--backend mujoco|mjx] [--physics reach|cluster] [--demos NPZ] [--time-limit S]
      [--seed 0]
  jaxpick-outcomes train [--config configs/outcome.json] [--set key=value ...]
      [--data runs/outcomes] [--workdir runs/outcome]
  jaxpick-outcomes human --workdir runs/outcome     (agreement with the human orders, val split)

``generate`` labels generated plants (seeds ``start .. start+plants-1``; never the benchmark's
0..99) into ``<out>/outcomes.jsonl``, one line per finished plant, each plant a task of a Dask
cluster (``jaxpick.experiments.run_plants``: one started here with a worker per core, or
``--address`` of a running one); run it again to resume. ``--physics cluster`` labels plants of
the cluster physics (``jaxpick.sim.CLUSTER_PLANTS``; each roll-out the whole pick of
``jaxpick.sim.execute_pick``, MuJoCo C only). ``train`` fits the outcome scorer
(``jaxpick.train.train_outcome_run``) and writes its Orbax checkpoint, ``config.json`` and
``report.json`` into the workdir. The benchmark of
the trained scorer: ``jaxpick-harvest --benchmark --outcome WORKDIR``.
"""

from __future__ import annotations

import json
import pathlib
import time

from jaxpick.cli._common import (command, fraction, make_parser, nonnegative_int,
                                 positive_float, positive_int, runner_options)


def parser():
  ap = make_parser("jaxpick-outcomes", __doc__)
  sub = ap.add_subparsers(dest="cmd", required=True, help="generate, train or human")
  fmt = {"formatter_class": ap.formatter_class}
  g = sub.add_parser("generate", help="label generated plants", **fmt)
  g.add_argument("--out", default="runs/outcomes", help="output folder")
  g.add_argument("--plants", type=positive_int, default=200, help="plants to label")
  g.add_argument("--start", type=nonnegative_int, default=10_000,
                 help="first plant seed (>= 100: seeds 0..99 are the benchmark's)")
  g.add_argument("--workers", type=nonnegative_int, default=None,
                 help="worker processes of the embedded Dask cluster (default: one per core; "
                      "0: this process)")
  g.add_argument("--address", default=None, metavar="HOST:PORT",
                 help="join the running Dask cluster at this scheduler address")
  g.add_argument("--samples", type=positive_int, default=4, help="roll-outs per candidate")
  g.add_argument("--explore", type=fraction, default=0.3,
                 help="probability of advancing the plant by a random candidate")
  g.add_argument("--backend", default="mujoco", choices=["mujoco", "mjx"])
  g.add_argument("--physics", default="reach", choices=["reach", "cluster"],
                 help="the physics of the roll-outs (cluster: jaxpick.sim.ClusterSim, its "
                      "plants and whole picks; MuJoCo C)")
  g.add_argument("--demos", default=None, help="demonstration .npz (default: generated)")
  g.add_argument("--time-limit", type=positive_float, default=None,
                 help="start no new plant after this many seconds")
  g.add_argument("--seed", type=nonnegative_int, default=0, help="root seed")
  t = sub.add_parser("train", help="train the outcome scorer", **fmt)
  t.add_argument("--config", default=None, help="config JSON (default configs/outcome.json)")
  t.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                 help="override a config field (repeatable)")
  t.add_argument("--data", default="runs/outcomes", help="outcome label folder")
  t.add_argument("--workdir", default="runs/outcome", help="output folder")
  h = sub.add_parser("human", help="agreement with the human orders on the real val split",
                     **fmt)
  h.add_argument("--workdir", default="runs/outcome", help="a trained outcome run")
  for p in (g, t, h):
    p.add_argument("--debug", action="store_true", help="show tracebacks")
  return ap


def run(argv=None):
  ap = parser()
  a = ap.parse_args(argv)
  if a.cmd == "generate":
    return _generate(a, ap)
  if a.cmd == "train":
    from jaxpick.train import load_outcome_config, train_outcome_run
    cfg = load_outcome_config(a.config, a.set)
    rep = train_outcome_run(cfg, a.data, a.workdir, progress=True)
    if "validation" in rep:
      from jaxpick.reports.outcomes import plot_label_values
      print("plot:", plot_label_values(rep["validation"],
                                       pathlib.Path(a.workdir) / "validation_values.png"))
    print(json.dumps({k: v for k, v in rep.items() if k not in ("loss_curve",)}, indent=1))
    return rep
  from jaxpick.train import outcome_human_agreement
  rep = outcome_human_agreement(a.workdir)
  (pathlib.Path(a.workdir) / "human.json").write_text(json.dumps(rep, indent=1))
  print(json.dumps(rep, indent=1))
  return rep


def _generate(a, ap):
  from jaxpick import experiments, pipeline
  if a.start < 100:
    ap.error(f"--start {a.start}: seeds 0..99 are the benchmark's held-out plants")
  kw = runner_options(a, ap)
  try:
    demos = experiments.resolve_demos(a.demos)
  except ValueError as e:
    ap.error(f"--demos: {e}")
  try:
    cfg = pipeline.OutcomeConfig(num_samples=a.samples, explore=a.explore, backend=a.backend,
                                 bench=pipeline.BenchmarkConfig(physics=a.physics))
  except ValueError as e:
    ap.error(str(e))
  job = experiments.LabelJob(cfg, seed=a.seed, demos=demos)
  deadline = None if a.time_limit is None else time.time() + a.time_limit
  path = pathlib.Path(a.out) / "outcomes.jsonl"
  s = experiments.run_plants(job, range(a.start, a.start + a.plants), path, deadline=deadline,
                             desc="outcome labels", **kw)
  print(f"labels: {path}: {s.written} plants written ({s.done_before} there before, "
        f"{s.skipped} not started) on {s.workers} worker(s) in {s.seconds:.1f} s "
        f"(demos: {demos or 'generated'})")
  return path


main = command(run, "jaxpick-outcomes")


if __name__ == "__main__":
  import sys
  sys.exit(main())
