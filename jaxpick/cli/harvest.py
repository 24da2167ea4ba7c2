"""Harvests the simulated plants: schedule -> target -> ProMP -> validated reach, per pick.

Usage (``jaxpick-harvest`` or ``python scripts/harvest.py``):
  jaxpick-harvest [--out runs/harvest] [--clusters 0 1 2 3 4]
      [--schedulers min_max easiness] [--gat runs/gat] [--modes pick_one pick_all]
      [--demos runs/demos/demos.npz] [--samples 16] [--pixel-noise 2] [--depth-noise 0.005]
      [--view look_at|home] [--backend auto|mjx|mujoco] [--dense]
  jaxpick-harvest --benchmark [--out runs/benchmark] [--plants 100] [--workers N | --address
      HOST:PORT] [--report-only] [--gat runs/gat] [--schedulers NAME ...] [--bruise-force 1.5]
      [--dense] [--no-oracle] [--retries 0] [--physics cluster|reach] [--plan FILE]
  jaxpick-harvest --benchmark --outcome runs/outcome [--schedulers min_max] [--no-oracle]
      [--out runs/benchmark_outcome] [--pair runs/benchmark] [--report-only]

``--schedulers`` takes scheduler names of ``jaxpick.experiments`` (``[label=]name[:arg]``):
{schedulers}

``--benchmark``: the physical harvest benchmark: the schedulers (default random, min-max,
easiness, and ``gat:DIR`` when ``--gat`` is given or ``runs/gat`` exists) in both modes plus the
hindsight oracle, on the benchmark plants (seeds 0..plants-1). Each plant is a task of a Dask
cluster (``jaxpick.experiments.run_plants``): by default one started here with a worker per
core; ``--address`` joins a running one (``docs/experiments.md``). Writes ``<out>/plants.jsonl``
(one line per plant; a rerun resumes), ``report.json``, ``table.md``, plots.
``--physics cluster`` (the default) runs the cluster mechanics (``jaxpick.sim.ClusterSim``:
plant parts touch with friction, berries hang under gravity, grasp, detach, pull, return leg;
plants from ``jaxpick.sim.CLUSTER_PLANTS``); ``--physics reach`` the physics of the results
before issue 24.

``--outcome DIR``: the outcome-trained scheduler (``jaxpick-outcomes train``, ``docs/outcomes.md``)
on the same plants and keys, Pick-One, beside the schedulers named by ``--schedulers`` (none by
default) and the oracle; writes ``<out>/runs.jsonl`` and ``outcome_report.json`` /
``outcome_table.md`` (``jaxpick.reports.outcomes``), pairing with the runs in ``--pair`` folders.

Otherwise writes ``<out>/report.json`` and one picture per scheduler and mode (the first cluster);
prints a table. Both write the resolved run config ``<out>/config.json`` (defaults:
``configs/harvest.json``; ``--config FILE``, ``--set KEY=VALUE``). The work is done by
:func:`jaxpick.reports.harvest.harvest_report`.
"""

import pathlib

from jaxpick.experiments import scheduler_help
from jaxpick.cli._common import (command, make_parser, nonnegative_float, nonnegative_int,
                                 positive_int, runner_options)
from jaxpick.cli._runconfig import config_parser, resolve, write_resolved

CONFIG = "harvest.json"   # the run config: every option's default (configs/harvest.json)
# jaxpick.reports.harvest.HEURISTICS, named here so that --help needs no JAX import
# (tests/test_cli_help.py checks that the two agree).
HEURISTICS = ("min_max", "easiness")


def _parser():
  ap = make_parser("jaxpick-harvest", __doc__.replace("{schedulers}", scheduler_help()))
  ap.add_argument("--out", help="output folder")
  ap.add_argument("--clusters", type=nonnegative_int, nargs="+",
                  help="simulated plants (make_cluster indices) to harvest")
  ap.add_argument("--schedulers", nargs="+",
                  help=f"scheduler names (see above; the simulated plants: default {HEURISTICS})")
  ap.add_argument("--gat", help="a trained GAT work dir (adds the 'gat' scheduler)")
  ap.add_argument("--modes", nargs="+",
                  choices=["pick_one", "pick_all"], help="harvest modes")
  ap.add_argument("--demos", help="demonstration .npz (default: "
                  "runs/demos/demos.npz if it exists, else generated)")
  ap.add_argument("--samples", type=positive_int, help="trajectories validated per reach")
  ap.add_argument("--pixel-noise", type=nonnegative_float, help="detector noise, px")
  ap.add_argument("--depth-noise", type=nonnegative_float, help="depth noise, m")
  ap.add_argument("--view", choices=["look_at", "home"],
                  help="camera pose of the observation")
  ap.add_argument("--backend", choices=["auto", "mjx", "mujoco"],
                  help="simulation backend of the validation (auto: MJX on an accelerator)")
  ap.add_argument("--seed", type=nonnegative_int, help="root seed")
  ap.add_argument("--dense", action="store_true",
                  help="denser, deeper plants whose berries hide each other (report.DENSE)")
  ap.add_argument("--benchmark", action="store_true", help="the physical harvest benchmark")
  ap.add_argument("--plants", type=positive_int,
                  help="benchmark plants (seeds 0..N-1; default 100)")
  ap.add_argument("--workers", type=nonnegative_int,
                  help="benchmark: worker processes of the embedded Dask cluster (default: one "
                       "per core; 0: run in this process)")
  ap.add_argument("--address", metavar="HOST:PORT",
                  help="benchmark: join the running Dask cluster at this scheduler address")
  ap.add_argument("--plan", metavar="FILE",
                  help="benchmark: the pre-registered plan of this run "
                       "(jaxpick.experiments.write_plan); refused if edited or written late")
  ap.add_argument("--report-only", action="store_true",
                  help="benchmark: only summarise the plants already in --out")
  ap.add_argument("--bruise-force", type=nonnegative_float,
                  help="benchmark: contact force (N) above which a berry is damaged "
                       "(default: jaxpick.sim.PickModel's)")
  ap.add_argument("--no-oracle", action="store_true", help="benchmark: leave the oracle out")
  ap.add_argument("--retries", type=nonnegative_int,
                  help="benchmark: times a scheduler's harvest may try a missed berry again "
                       "(default 0, the benchmark's protocol)")
  ap.add_argument("--outcome",
                  help="benchmark: a trained outcome-scorer work dir (jaxpick-outcomes train)")
  ap.add_argument("--no-outcome-run", action="store_true",
                  help="benchmark --outcome: only the --schedulers runs (e.g. more baselines)")
  ap.add_argument("--pair", nargs="*",
                  help="benchmark --outcome: folders with runs of the same plants to compare with")
  ap.add_argument("--physics", choices=["cluster", "reach"],
                  help="benchmark: the physics (default: cluster, the cluster mechanics of "
                       "jaxpick.sim.ClusterSim; reach: the reach-only physics of every figure "
                       "before issue 24; --outcome always runs reach, its scorer's physics)")
  ap.add_argument("--plant-set", action="append", metavar="FIELD=VALUE",
                  help="benchmark: override a jaxpick.sim.PlantConfig field (repeatable)")
  return ap


def parser():
  return config_parser(_parser, CONFIG)


def run(argv=None) -> dict:
  a, ap, record = resolve(_parser, CONFIG, argv)
  if a.benchmark and a.outcome is not None:
    return _outcome_benchmark(a, ap, record)
  if a.benchmark:
    return _benchmark(a, ap, record)
  from jaxpick.sim import N_CLUSTERS
  off = [c for c in a.clusters if not 0 <= c < N_CLUSTERS]
  if off:
    ap.error(f"--clusters: {off} out of range; the simulated plants are 0..{N_CLUSTERS - 1}")
  _check_schedulers(ap, a.schedulers, kinematic=True)
  if a.gat is not None and not pathlib.Path(a.gat).is_dir():
    ap.error(f"--gat: {a.gat} is not a folder (a jaxpick-train work dir)")
  if a.demos is not None and not pathlib.Path(a.demos).is_file():
    ap.error(f"--demos: {a.demos} is not a file (a jaxpick-demos .npz)")
  from jaxpick.reports.harvest import DENSE, format_harvest_report, harvest_report
  write_resolved(record, a.out)
  rep = harvest_report(a.out, demos=a.demos, clusters=a.clusters, schedulers=a.schedulers,
                       gat_checkpoint=a.gat, modes=a.modes, seed=a.seed, num_samples=a.samples,
                       pixel_noise=a.pixel_noise, depth_noise=a.depth_noise,
                       backend=a.backend, view=a.view, plant_kwargs=DENSE if a.dense else None)
  print(format_harvest_report(rep))
  print(f"report: {a.out}/report.json")
  return rep


def _plant_config(a, ap, base):
  import dataclasses
  over = {}
  fields = {f.name: f for f in dataclasses.fields(base)}
  for item in a.plant_set:
    k, _, v = item.partition("=")
    if k not in fields or k in ("params", "peduncle"):
      ap.error(f"--plant-set: unknown or non-scalar PlantConfig field {k!r}")
    try:
      if isinstance(getattr(base, k), bool):
        if v.lower() not in ("true", "false"):
          raise ValueError(v)
        over[k] = v.lower() == "true"
      else:
        over[k] = type(getattr(base, k))(v)
    except ValueError:
      ap.error(f"--plant-set: {k}={v!r}: expected a {type(getattr(base, k)).__name__}")
  return dataclasses.replace(base, **over)


def _check_schedulers(ap, specs, *, kinematic: bool = False):
  """The parsed ``--schedulers``, or a usage error naming the bad one."""
  from jaxpick.experiments import ORACLE_RUNS, parse_schedulers
  try:
    parsed = parse_schedulers(specs)
  except ValueError as e:
    ap.error(f"--schedulers: {e}")
  if kinematic:
    off = [str(s) for s in parsed if s.name in (*ORACLE_RUNS, "expected_oracle")]
    if off:
      ap.error(f"--schedulers: {off} need the physical plant; use them with --benchmark")
  return parsed


def _benchmark(a, ap, record):
  import dataclasses

  from jaxpick import experiments, sim
  from jaxpick.pipeline import BenchmarkConfig
  from jaxpick.reports.benchmark import benchmark_report
  from jaxpick.reports.harvest import HEURISTICS
  out = pathlib.Path(a.out if a.out != "runs/harvest" else "runs/benchmark")
  given = a.schedulers != list(HEURISTICS)
  schedulers = list(a.schedulers if given else experiments.BENCHMARK_SCHEDULERS)
  _check_schedulers(ap, schedulers)
  gat = a.gat
  if gat is None and not given and pathlib.Path("runs/gat").is_dir():
    gat = "runs/gat"
  if gat is not None and not pathlib.Path(gat).is_dir():
    ap.error(f"--gat: {gat} is not a folder (a jaxpick-train work dir)")
  physics = a.physics or "cluster"
  cfg = BenchmarkConfig(pixel_noise=a.pixel_noise, depth_noise=a.depth_noise,
                        retries=a.retries, physics=physics)
  if a.bruise_force is not None:
    cfg = dataclasses.replace(cfg, pick=dataclasses.replace(sim.PickModel(),
                                                            bruise_force=a.bruise_force),
                              cluster=dataclasses.replace(cfg.cluster,
                                                          bruise_force=a.bruise_force))
  base = experiments.DENSE_PLANTS if a.dense else sim.PlantConfig()
  if physics == "cluster":   # real unripe sizes and stacking (sim.CLUSTER_PLANTS)
    base = dataclasses.replace(base, **{f: getattr(sim.CLUSTER_PLANTS, f) for f in
                                        ("unripe_sizes", "behind_rate", "front_leaf_rate")})
  if not a.report_only:
    kw = runner_options(a, ap)
    try:
      job = experiments.benchmark_job(
          schedulers, modes=a.modes, oracle=not a.no_oracle, gat_checkpoint=gat, cfg=cfg,
          seed=a.seed, demos=a.demos, plant_config=_plant_config(a, ap, base))
    except ValueError as e:
      ap.error(str(e))
    write_resolved(record, out)
    try:
      s = experiments.run_plants(job, range(a.plants or experiments.DEFAULT_PLANTS),
                                 out / "plants.jsonl", desc="benchmark", plan=a.plan, **kw)
    except ValueError as e:   # another job's file, a late or edited plan
      ap.error(str(e))
    print(_summary_line(s), flush=True)
  rep = benchmark_report(out)
  print(rep["table"])
  print(f"report: {out}/report.json")
  return rep


def _summary_line(s) -> str:
  rate = f", {s.written / s.seconds:.3g} plants/s" if s.written else ""
  return (f"{s.path}: {s.written} plants written ({s.done_before} there before, {s.skipped} "
          f"not started) on {s.workers} worker(s) in {s.seconds:.1f} s{rate}")


def _outcome_benchmark(a, ap, record):
  if a.physics == "cluster":
    ap.error("--physics cluster: the --outcome benchmark runs the reach physics (its scorer "
             "was trained on reach-physics labels); leave --physics out or pass reach")
  from jaxpick import experiments, pipeline
  from jaxpick.reports.harvest import HEURISTICS
  from jaxpick.reports.outcomes import outcome_benchmark_report
  if not pathlib.Path(a.outcome).is_dir():
    ap.error(f"--outcome: {a.outcome} is not a folder (a jaxpick-outcomes train work dir)")
  out = pathlib.Path(a.out if a.out != "runs/harvest" else "runs/benchmark_outcome")
  names = [] if a.schedulers == list(HEURISTICS) else list(a.schedulers)
  specs = ([] if a.no_outcome_run else [f"outcome:{a.outcome}"]) + names
  if not a.no_oracle:
    specs.append("oracle")
  if not specs:
    ap.error("--no-outcome-run with --no-oracle and no --schedulers: nothing to harvest")
  _check_schedulers(ap, specs)
  if not a.report_only:
    kw = runner_options(a, ap)
    cfg = pipeline.BenchmarkConfig(pixel_noise=a.pixel_noise, depth_noise=a.depth_noise,
                                   retries=a.retries)
    try:
      job = experiments.HarvestJob(tuple(specs), ("pick_one",), cfg, seed=a.seed,
                                   demos=experiments.resolve_demos(a.demos))
    except ValueError as e:
      ap.error(str(e))
    write_resolved(record, out)
    s = experiments.run_plants(job, range(a.plants or 100), out / "runs.jsonl",
                               desc="outcome benchmark", **kw)
    print(_summary_line(s), flush=True)
  rep = outcome_benchmark_report([out, *a.pair], out)
  print(rep["table"])
  print(f"report: {out}/outcome_report.json")
  return rep


main = command(run, "jaxpick-harvest")


if __name__ == "__main__":   # python -m jaxpick.cli.<command>
  raise SystemExit(main())
