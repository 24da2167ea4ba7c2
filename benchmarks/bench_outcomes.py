"""Outcome-label throughput: MJX on the accelerator against MuJoCo C on the host's cores.

One labelling step of ``jaxpick.pipeline.label_plant`` is: plan every (candidate, sample)
reach, execute them all in one batch from the current plant state, and turn each executed
row into a label with ``jaxpick.sim.reach_outcome``. This script times the execute + label
part at a GPU size, in one process, on the same trajectories and plant state:

- MJX: ``jaxpick.sim.make_mjx_executor`` (one jitted ``vmap(scan(scan(mjx.step)))``, float32);
- MuJoCo C: ``jaxpick.sim.execute(backend="mujoco")``, ``mujoco.rollout`` on every host thread.

The batch is ``C`` candidate berries x ``S`` samples (``benchmarks/bench_oracle.py``'s
``candidate_batch``: the S best-clearance feasible goal-conditioned samples per berry).
Reported: labels/s (one label = one executed roll-out turned into an outcome), physics
steps/s, compile time apart, and the agreement of the two backends' labels.

  python benchmarks/bench_outcomes.py --out runs/bench_outcomes_gpu.json        # GPU
  .venv/bin/python benchmarks/bench_outcomes.py --quick --out runs/bench_outcomes_cpu.json
"""

from __future__ import annotations

import argparse
import os
import platform
import time

import jax
import numpy as np

from _timing import write_report

from bench_oracle import candidate_batch
from jaxpick import pipeline, sim


def _labels(ps, st, trace, owner, pick):
  out = []
  for r, b in enumerate(owner):
    o, _ = sim.reach_outcome(ps, st, trace, r, int(b), pick)
    out.append((o.picked and not o.target_damaged, len(o.newly_damaged), len(o.newly_lost)))
  return np.array(out, np.float64)


def main(argv=None):
  ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
  ap.add_argument("--candidates", type=int, default=20)
  ap.add_argument("--samples", type=int, default=64)
  ap.add_argument("--plant", type=int, default=10_005, help="make_plant seed (a training seed)")
  ap.add_argument("--reps", type=int, default=2)
  ap.add_argument("--demos", default=None)
  ap.add_argument("--quick", action="store_true", help="CPU size: 2 x 2")
  ap.add_argument("--out", default=None)
  a = ap.parse_args(argv)
  if a.quick:
    a.candidates, a.samples, a.reps = 2, 2, 1
  from jaxpick.sim import load_or_make_demos
  t0 = time.perf_counter()
  demos, where = load_or_make_demos(a.demos)
  library = pipeline.fit_library(demos)
  ps = sim.make_plant_sim(sim.make_plant(a.plant))
  bc = pipeline.BenchmarkConfig()
  traj, owner, _ = candidate_batch(ps, library, a.candidates, a.samples, bc.num_steps, 0)
  n, t, _ = traj.shape
  steps = n * (t - 1) * ps.substeps
  st = sim.initial_state(ps)
  rep = {"device": str(jax.devices()[0]), "backend": jax.default_backend(),
         "host": platform.node(), "cpu_threads": len(os.sched_getaffinity(0)),
         "labels": n, "candidates": a.candidates, "samples": a.samples, "steps": t,
         "substeps": ps.substeps, "physics_steps": steps, "plant_seed": a.plant,
         "nq": int(ps.model.nq), "demos": where, "setup_s": time.perf_counter() - t0}
  print(f"batch {n} roll-outs x {t} steps ({steps:.3g} physics steps), plant {a.plant}, "
        f"setup {rep['setup_s']:.1f} s", flush=True)
  res = {}
  for name in ("mjx", "mujoco"):
    fn = sim.make_mjx_executor(ps) if name == "mjx" else None
    if fn is not None:
      t1 = time.perf_counter()
      sim.execute(ps, st, traj, backend="mjx", mjx_fn=fn)
      rep["mjx_first_call_s"] = time.perf_counter() - t1
    ex, lab = [], []
    for _ in range(a.reps):
      t1 = time.perf_counter()
      trace = sim.execute(ps, st, traj, backend=name, mjx_fn=fn)
      t2 = time.perf_counter()
      labels = _labels(ps, st, trace, owner, bc.pick)
      ex.append(t2 - t1)
      lab.append(time.perf_counter() - t2)
    res[name] = labels
    e, l_ = min(ex), min(lab)
    rep[f"{name}_execute_s"] = e
    rep[f"{name}_label_s"] = l_
    rep[f"{name}_labels_per_s"] = n / (e + l_)
    rep[f"{name}_physics_steps_per_s"] = steps / e
    print(f"{name}: execute {e:.3f} s ({steps / e:.3g} physics steps/s), label {l_:.3f} s, "
          f"{n / (e + l_):.1f} labels/s", flush=True)
  rep["mjx_over_c_labels_per_s"] = rep["mjx_labels_per_s"] / rep["mujoco_labels_per_s"]
  rep["clean_label_agreement"] = float(np.mean(res["mjx"][:, 0] == res["mujoco"][:, 0]))
  rep["harm_label_agreement"] = float(np.mean((res["mjx"][:, 1:] == res["mujoco"][:, 1:]).all(1)))
  print(f"MJX / C labels/s {rep['mjx_over_c_labels_per_s']:.2f}; clean-label agreement "
        f"{rep['clean_label_agreement']:.3f}, harm {rep['harm_label_agreement']:.3f}", flush=True)
  write_report(rep, a.out)
  return rep


if __name__ == "__main__":
  main()
