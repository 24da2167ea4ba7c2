"""The README main job (``make demo``): every pillar of jaxpick in a few minutes.

Runs, on the bundled real data in ``../shared/data`` (or ``$JAXPICK_DATA``):

1. the heuristic report on the real validation split (``runs/heuristics``; random
   tie-breaks averaged over 20 shufflings, 100 with ``--full`` as in ``jaxpick-heuristics``);
2. the default scheduler (the sequential GAT), trained on the real training split and
   reported on the validation split, all scenes and the clean ones (no near-duplicate in
   train), beside the rules and heuristics, with its plots (``runs/gat``; 2 members here,
   5 with ``--full`` as in ``jaxpick-train``);
3. the simulated demonstration set (``runs/demos/demos.npz``, written once) and the ProMP
   report on the real lab distributions and on those demonstrations, with sampled
   trajectories validated in simulation (``runs/promp``; 16 samples per target; ``--full``:
   64, and also pseudo-demonstrations drawn from the lab files, validated);
4. the harvest pipeline on a simulated plant (``runs/harvest``): detections -> schedule
   (min-max and the GAT just trained) -> target -> goal-conditioned ProMP samples validated
   with the plant -> pick, in Pick-One and Pick-All mode; then the physical harvest benchmark
   on 2 generated plants that move, bruise and lose berries (``runs/harvest_benchmark``:
   random, min-max and the GAT, Pick-One).

``--full`` is the longer main job of earlier versions (100 shufflings, 5 GAT members, 64 ProMP
samples per target and the lab pseudo-demonstrations, all five simulated plants, a 6-plant benchmark
with both modes and the oracle: 644 s on 2 shared cores, 2026-12-16). The full studies have their
own commands: ``jaxpick-train --cv 10``, ``jaxpick-harvest --benchmark`` (100 plants),
``jaxpick-promp``, ``jaxpick-outcomes``.

Where the real data is absent it says so and uses synthetic scenes for steps 1-2 (and skips
the real ProMP files). Every step writes JSON and PNG files and prints its time; a summary is
printed at the end (and written to ``runs/main_job.json``).

  python scripts/main_job.py [--out runs] [--skip heuristics,gat,promp,harvest] [--full]
"""

from __future__ import annotations

import json
import os
import pathlib
import time

from jaxpick.cli._common import command, make_parser, positive_int

STEPS = ("heuristics", "gat", "promp", "harvest")


class Size:
  """How much the main job does in each step: the quick default or ``--full``."""

  def __init__(self, full: bool, gat_models: int | None = None):
    self.full = full
    self.gat_models = gat_models or (5 if full else 2)
    self.shuffles = 100 if full else 20
    self.promp_samples = 64 if full else 16
    self.promp_lab_pseudo = full   # pseudo-demos from the lab files, validated (about 4 min)
    self.clusters = (0, 1, 2, 3, 4) if full else (0,)
    self.bench_plants = 6 if full else 2
    self.bench_schedulers = ("random", "min_max")   # + the GAT of step 2 (benchmark_job)
    self.bench_modes = ("pick_one", "pick_all") if full else ("pick_one",)
    self.bench_oracle = full


def _banner(text: str) -> None:
  print(f"\n{'=' * 78}\n{text}\n{'=' * 78}", flush=True)


def _took(step: str, t0: float, summary: dict, c0: float) -> None:
  """Prints and records how long a step took: wall clock, and the CPU time of this process
  (all its threads), which a machine loaded by other work inflates less."""
  s, c = round(time.perf_counter() - t0, 1), round(time.process_time() - c0, 1)
  summary.setdefault("step_seconds", {})[step] = s
  summary.setdefault("step_cpu_seconds", {})[step] = c
  print(f"\n[{step}: {s:.1f} s wall, {c:.1f} s CPU]", flush=True)


def run_heuristics(out: pathlib.Path, n_shuffles: int = 100) -> dict:
  from jaxpick.reports.schedule import default_report
  return default_report(out / "heuristics", n_shuffles=n_shuffles)


def run_gat(out: pathlib.Path, n_models: int, real: bool) -> dict:
  from jaxpick.train import CheckpointError, format_split, load_config, train_sequential_run
  # The default scheduler, trained on the training split only so that the validation split
  # is held out (jaxpick-train trains the same model on train + val).
  config = load_config("default.json", ["train_on_val=false"]).replace(members=n_models)
  kwargs = {}
  if not real:
    from jaxpick.data import synthetic
    print("jaxpick: real scheduling data not found: training the GAT on 600 synthetic scenes "
          "and reporting on 120 others (a demo of the tool, not a result).")
    kwargs = dict(train_scenes=synthetic.generate_scenes(600, seed=1),
                  val_scenes=synthetic.generate_scenes(120, seed=2))
  workdir = out / "gat"
  try:
    report = train_sequential_run(config, workdir, progress=True, **kwargs)
  except CheckpointError as e:
    # An earlier run of another config lives there: keep it, train into a fresh folder.
    workdir = out / f"gat_{time.strftime('%Y%m%d_%H%M%S')}"
    print(f"jaxpick: {e}\nkeeping that run and training into {workdir}")
    report = train_sequential_run(config, workdir, progress=True, **kwargs)
  from jaxpick.cli.train import sequential_run_plots
  sequential_run_plots(report, workdir)
  report["workdir"] = str(workdir)
  print(f"sequential GAT, {config.members} members, trained on {report['train_scenes']} scenes "
        f"in {report['train_seconds']:.0f} s; validation split:")
  print(format_split(report["val"]))
  print(f"plots: {workdir / 'plots'}/ ({', '.join(report['plots'])})")
  return report


def run_promp(out: pathlib.Path, num_samples: int = 64, lab_pseudo: bool = True) -> dict:
  import jax
  from jaxpick import sim
  from jaxpick.reports.promp import format_promp_report, promp_report
  demos_path = out / "demos" / "demos.npz"
  try:
    sim.model_path()
  except sim.ModelNotFoundError as e:
    print(f"jaxpick: {e}\nThe simulated demonstrations and the validation need the Panda model: "
          "they are skipped.")
    demos_path, validate = None, None
  else:
    validate = "auto"
    if not demos_path.exists():
      print(f"writing the simulated demonstration set to {demos_path} ...", flush=True)
      t0, c0 = time.perf_counter(), time.process_time()
      sim.save_demos(demos_path, sim.make_demos(key=jax.random.key(0)))
      print(f"[demonstrations: {time.perf_counter() - t0:.1f} s]", flush=True)
  from jaxpick._paths import data_path
  if demos_path is None and data_path("franka_rtp_promp", required=False) is None:
    print("jaxpick: neither the lab ProMP files nor the Panda model were found: "
          "the ProMP step has nothing to evaluate and is skipped.")
    return {}
  rep = promp_report(demos=demos_path, out_dir=out / "promp", validate_fn=validate,
                     num_samples=num_samples, lab_pseudo=lab_pseudo, progress=True)
  print(format_promp_report(rep))
  return rep


def run_harvest(out: pathlib.Path, gat_dir: pathlib.Path | None, size: Size | None = None
                ) -> dict:
  from jaxpick import sim
  from jaxpick.reports.harvest import format_harvest_report, harvest_report
  try:
    sim.model_path()
  except sim.ModelNotFoundError as e:
    print(f"jaxpick: {e}\nThe harvest simulation needs the Panda model: it is skipped.")
    return {}
  demos = out / "demos" / "demos.npz"
  if gat_dir is None:
    print("no trained GAT in this run (step 2 skipped): harvesting with min-max only")
  size = Size(False) if size is None else size
  rep = harvest_report(out / "harvest", demos=demos if demos.exists() else None,
                       clusters=size.clusters, schedulers=("min_max",), gat_checkpoint=gat_dir)
  print(format_harvest_report(rep))
  from jaxpick import experiments
  from jaxpick.reports.benchmark import benchmark_report
  print(f"\nphysical harvest benchmark, small version ({size.bench_plants} plants, "
        f"{', '.join(size.bench_modes)}{', oracle' if size.bench_oracle else ''}, on the Dask "
        "runner in this process; the full one: jaxpick-harvest --benchmark)", flush=True)
  bench = out / "harvest_benchmark"
  from jaxpick.pipeline import BenchmarkConfig
  job = experiments.benchmark_job(size.bench_schedulers, modes=size.bench_modes,
                                  oracle=size.bench_oracle, gat_checkpoint=gat_dir,
                                  demos=demos if demos.exists() else None,
                                  cfg=BenchmarkConfig(physics="reach"))   # small and fast
  # In this process (workers=0): the planner is compiled already, and two plants need no
  # worker processes; jaxpick-harvest --benchmark spreads plants over one worker per core.
  experiments.run_plants(job, range(size.bench_plants), bench / "plants.jsonl", workers=0,
                         desc="benchmark")
  brep = benchmark_report(bench)
  print(brep["table"])
  rep["benchmark"] = {"report": str(bench / "report.json"), "n_plants": brep["n_plants"],
                      **{run: round(r["yield"]["mean"], 2)
                         for run, r in brep["summary"].items()}}
  return rep


def parser():
  ap = make_parser("jaxpick-demo", __doc__)
  ap.add_argument("--out", default="runs", help="output folder")
  ap.add_argument("--skip", default="", help=f"comma-separated steps to skip, of {STEPS} "
                  "(default: none)")
  ap.add_argument("--gat-models", type=positive_int, default=None,
                  help="members of the GAT ensemble (default: 2; 5 with --full)")
  ap.add_argument("--full", action="store_true",
                  help="the longer main job (644 s on 2 shared cores; see above)")
  return ap


def run(argv=None) -> dict:
  ap = parser()
  args = ap.parse_args(argv)
  skip = {s for s in args.skip.split(",") if s}
  if skip - set(STEPS):
    ap.error(f"--skip: unknown step(s) {sorted(skip - set(STEPS))}; choose from {STEPS}")
  out = pathlib.Path(args.out)
  out.mkdir(parents=True, exist_ok=True)
  size = Size(args.full, args.gat_models)

  from jaxpick._paths import data_root
  root = data_root(required=False)
  real = root is not None and (root / "strawberry_scheduling" / "instances_val.json").exists()
  print("jaxpick main job; data: "
        f"{root if real else 'NOT FOUND: falling back to synthetic scenes'}")
  summary, t_start = {"mode": "full" if args.full else "quick"}, time.perf_counter()
  gat_dir = None

  if "heuristics" not in skip:
    _banner("1/4  Heuristic schedulers on the validation split")
    t0, c0 = time.perf_counter(), time.process_time()
    rep = run_heuristics(out, size.shuffles)
    summary["heuristics"] = {
        "split": rep.get("split"), "seconds": round(time.perf_counter() - t0, 1),
        **{m: {k: round(v[k], 3) for k in ("first_pick_accuracy", "diagonal_fraction",
                                           "kendall_tau")}
           for m, v in rep["methods"].items()}}
    _took("heuristics", t0, summary, c0)
  if "gat" not in skip:
    _banner("2/4  GAT scheduler: train on the training split, report on validation")
    t0, c0 = time.perf_counter(), time.process_time()
    rep = run_gat(out, size.gat_models, real)
    gat_dir = pathlib.Path(rep["workdir"])
    summary["gat"] = {"seconds": round(time.perf_counter() - t0, 1),
                      **{f"{part}_{name}": {k: round(v[k], 3) for k in
                                            ("first_pick", "first_pick_se", "diagonal",
                                             "kendall_tau")}
                         for part in ("all", "clean")
                         for name, v in rep["val"][part].items()
                         if name in ("gat", "class_rightmost", "min_max")}}
    _took("gat", t0, summary, c0)
  if "promp" not in skip:
    _banner("3/4  ProMPs: real lab distributions, simulated demonstrations, validation")
    t0, c0 = time.perf_counter(), time.process_time()
    rep = run_promp(out, size.promp_samples, size.promp_lab_pseudo)
    summary["promp"] = {"seconds": round(time.perf_counter() - t0, 1),
                        "report": str(out / "promp" / "report.json")}
    if "lab_joint_space" in rep:
      lab = rep["lab_joint_space"]
      summary["promp"]["lab_files_sound_corrupt"] = [lab["num_sound"], lab["num_corrupt"]]
    for part in ("lab_resampled", "sim_demos"):
      if "validation" in rep.get(part, {}):
        summary["promp"][f"{part}_validated_success_mean_trajectory"] = round(
            rep[part]["validation"]["success_rate_mean_trajectory"], 3)
        gc = rep[part]["validation"].get("goal_conditioned")
        if gc is not None:
          summary["promp"][f"{part}_validated_success_goal_conditioned_samples"] = round(
              gc["success_rate_samples"], 3)
    _took("promp", t0, summary, c0)
  if "harvest" not in skip:
    _banner("4/4  Harvest: simulated plants, schedule -> ProMP -> validated reach, per pick")
    t0, c0 = time.perf_counter(), time.process_time()
    rep = run_harvest(out, gat_dir, size)
    if rep:
      summary["harvest"] = {"seconds": round(time.perf_counter() - t0, 1),
                            "report": str(out / "harvest" / "report.json"),
                            **{run: f"{r['picked']}/{r['ripe']} picked"
                               for run, r in rep["table"].items()},
                            "benchmark_mean_yield": rep.get("benchmark")}
    _took("harvest", t0, summary, c0)

  summary["seconds"] = round(time.perf_counter() - t_start, 1)
  try:
    summary["load_average_1min_at_end"] = round(os.getloadavg()[0], 2)
  except OSError:   # pragma: no cover - no getloadavg
    pass
  (out / "main_job.json").write_text(json.dumps(summary, indent=2))
  _banner("Summary")
  print(json.dumps(summary, indent=2))
  times = ", ".join(f"{k} {v:.0f} s" for k, v in summary.get("step_seconds", {}).items())
  print(f"\nmain job ({summary['mode']}): {summary['seconds']:.0f} s ({times})")
  print(f"all outputs under {out}/ (summary: {out / 'main_job.json'})")
  return summary


main = command(run, "jaxpick-demo")


if __name__ == "__main__":   # python -m jaxpick.cli.<command>
  raise SystemExit(main())
