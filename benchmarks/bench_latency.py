"""Run-time latency of one pick on CPU: Scene -> schedule (GAT) -> condition -> validate.

``jaxpick.pipeline.plan_first_pick`` on the observed scenes of generated physical plants
(``jaxpick.sim.make_plant``, seen by ``jaxpick.pipeline.observe`` from the view pose): the GAT
(default config, ``--gat`` checkpoint or fresh parameters: the latency does not depend on the
weights) orders the ripe detections, the first one's reach is conditioned and ``--samples``
samples plus the conditioned mean are validated in physics (MuJoCo C, T = ``--steps`` control
steps x 8 substeps). Every jitted piece compiles on the first call (timed apart); the figures
are the median and the 90th percentile over ``--calls`` later calls, per stage. Run it on one
core for the robot's case:

  taskset -c 0 env JAX_PLATFORMS=cpu XLA_FLAGS="--xla_cpu_multi_thread_eigen=false \
      intra_op_parallelism_threads=1" python benchmarks/bench_latency.py --out runs/latency.json
"""

from __future__ import annotations

import argparse
import json
import os
import pathlib
import platform
import time

import jax
import numpy as np

from jaxpick import pipeline, sim


LIBRARY_FIELDS = ("goals", "berries", "mean", "cov", "q_end", "q_start", "num_demos", "keys")


def main(argv=None):
  ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
  ap.add_argument("--demos", help="demos .npz (jaxpick.sim.save_demos); default: generated")
  ap.add_argument("--library", help="a ProMP library .npz written by --save-library")
  ap.add_argument("--save-library", help="fit the library, write it here, exit")
  ap.add_argument("--gat", help="a trained single-pass GAT work dir (default: fresh parameters "
                               "of --config)")
  ap.add_argument("--config", default="pick.json",
                  help="single-pass GAT config for fresh parameters (configs/)")
  ap.add_argument("--scheduler-dir", help="also time jaxpick.pipeline.gat_scheduler of this "
                                          "trained run (e.g. the default sequential GAT; "
                                          "then also its first pick alone, "
                                          "pipeline.make_sequential_ranker)")
  ap.add_argument("--plants", type=int, default=8, help="plant seeds 0..P-1")
  ap.add_argument("--calls", type=int, default=3, help="timed calls per plant")
  ap.add_argument("--samples", type=int, default=16)
  ap.add_argument("--steps", type=int, nargs="*", default=[pipeline.DEFAULT_STEPS, 150])
  ap.add_argument("--validation", nargs="*", default=["physics", "kinematic"])
  ap.add_argument("--out", default="runs/latency.json")
  a = ap.parse_args(argv)
  from jaxpick import train
  t0 = time.perf_counter()
  if a.library:
    z = np.load(a.library)
    library = pipeline.ProMPLibrary(**{k: z[k] for k in LIBRARY_FIELDS if k != "keys"},
                                    keys=[tuple(k) for k in z["keys"].tolist()])
  else:
    demos = sim.load_demos(a.demos) if a.demos else sim.make_demos(key=jax.random.key(0))
    library = pipeline.fit_library(demos)
  if a.save_library:
    np.savez_compressed(a.save_library, **{k: np.asarray(getattr(library, k))
                                           for k in LIBRARY_FIELDS})
    print(f"wrote {a.save_library}")
    return
  if a.gat:
    config, params = train.restore_params(a.gat)
  else:
    config = train.load_config(a.config)
    if config.sequential:
      raise SystemExit(f"--config {a.config}: a sequential config; pass its trained run as "
                       "--scheduler-dir instead")
  obs = []
  for seed in range(a.plants):
    ps = sim.make_plant_sim(sim.make_plant(seed))
    scene = sim.plant_scene(ps, sim.initial_state(ps))
    o = pipeline.observe(scene, ripe=ps.plant.ripe,
                         q_view=pipeline.view_configuration(scene.berries[ps.plant.ripe]))
    if o.scene.ripe.any():
      obs.append((o, scene.berries[o.berry_index]))
  if not a.gat:
    from jaxpick.graphs import Budget, pad_batch, scenes_to_graphs
    ex = pad_batch(scenes_to_graphs([obs[0][0].scene], config.graph_config(), seed=None),
                   Budget(33, 32 * 32, 2))
    params = train.init_state(config.model(), train.create_optimizer(), ex,
                              key=jax.random.key(0)).params
  ranker = pipeline.make_gat_ranker(params, config, max_nodes=32)
  setup_s = time.perf_counter() - t0
  info = {"backend": jax.default_backend(), "device": str(jax.devices()[0]),
          "host": platform.node(),
          "cpu_affinity": sorted(os.sched_getaffinity(0)), "jax": jax.__version__,
          "xla_flags": os.environ.get("XLA_FLAGS", ""), "samples": a.samples,
          "plants": len(obs), "calls": a.calls, "setup_s": setup_s,
          "gat": a.gat or f"fresh parameters ({a.config})",
          "demos": a.library or a.demos or "generated (jaxpick.sim.make_demos, key 0)"}
  print(f"{info['backend']} {info['device']}, CPUs {info['cpu_affinity']}, XLA_FLAGS "
        f"{info['xla_flags']!r}; {len(obs)} plants; setup {setup_s:.1f} s", flush=True)
  rankers = [("gat", ranker)]
  if a.scheduler_dir:
    rankers.append(("scheduler_dir", pipeline.gat_scheduler(a.scheduler_dir, max_nodes=32)))
    if train.read_config(a.scheduler_dir).get("sequential"):
      sc, sp = train.restore_sequential(a.scheduler_dir)
      rankers.append(("scheduler_dir_first_pick",
                      pipeline.make_sequential_ranker(sp, sc, max_nodes=32)))
  rows = []
  for (rname, rk), steps, val in [(r, s_, v) for r in rankers for s_ in a.steps
                                  for v in a.validation]:
    ranker = rk
    q_start = np.asarray(obs[0][0].q_view)
    t1 = time.perf_counter()
    first = pipeline.plan_first_pick(obs[0][0].scene, obs[0][1], library, ranker,
                                     q_start=q_start, key=jax.random.key(0),
                                     num_samples=a.samples, num_steps=steps, backend="mujoco",
                                     validation=val)
    first_s = time.perf_counter() - t1
    per = []
    for i, (o, b) in enumerate(obs):
      for c in range(a.calls):
        p = pipeline.plan_first_pick(o.scene, b, library, ranker, q_start=np.asarray(o.q_view),
                                     key=jax.random.key(100 * i + c), num_samples=a.samples,
                                     num_steps=steps, backend="mujoco", validation=val)
        per.append(p.timings)
    keys = [k for k in ("graph_s", "gat_s", "schedule_s", "condition_s", "validate_s",
                        "total_s") if k in per[0]]
    row = {"ranker": rname, "steps": steps, "validation": val,
           "physics_steps_per_call": (a.samples + 1) * (steps - 1) * 8 if val == "physics" else 0,
           "first_call_s": first_s, "n_calls": len(per),
           "first_success": bool(first.plan.success)}
    for k in keys:
      v = np.array([t[k] for t in per]) * 1e3
      row[f"{k[:-2]}_ms_median"] = float(np.median(v))
      row[f"{k[:-2]}_ms_p90"] = float(np.percentile(v, 90))
    rows.append(row)
    print(json.dumps(row), flush=True)
  print("\n| scheduler | validation | T | total ms (median / p90) | GAT forward ms | schedule ms | "
        "condition ms | validate ms | first call s |")
  print("|---|---|---:|---:|---:|---:|---:|---:|---:|")
  for r in rows:
    print(f"| {r['ranker']} | {r['validation']} | {r['steps']} | {r['total_ms_median']:.1f} / "
          f"{r['total_ms_p90']:.1f} | {r.get('gat_ms_median', float('nan')):.2f} | "
          f"{r['schedule_ms_median']:.2f} | "
          f"{r['condition_ms_median']:.1f} | {r['validate_ms_median']:.1f} | "
          f"{r['first_call_s']:.1f} |")
  pathlib.Path(a.out).parent.mkdir(parents=True, exist_ok=True)
  pathlib.Path(a.out).write_text(json.dumps({"info": info, "rows": rows}, indent=1))
  print(f"wrote {a.out}")


if __name__ == "__main__":
  main()
