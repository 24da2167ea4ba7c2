"""The oracle's batch on a physical plant: MJX against MuJoCo C ``mujoco.rollout``, one process.

Before each pick the benchmark's oracle (``jaxpick.pipeline.harvest_physical(...,
"oracle")``) executes a reach to every remaining ripe berry from the current plant state. This
script times that batch at a GPU size: ``C`` candidate berries x ``S`` goal-conditioned ProMP
samples each (``jaxpick.pipeline.plan_pick``, reach + grasp approach + hold = ``T`` control
steps), contacts on, against one generated plant (``jaxpick.sim.make_plant``), as

- one MJX call: ``jaxpick.sim.make_mjx_executor`` (``jit(vmap(scan(scan(mjx.step))))``,
  float32, touch sensors and plant joint extremes reduced inside the scan), and
- MuJoCo C: ``jaxpick.sim.execute(backend="mujoco")``, ``mujoco.rollout`` over all CPU threads
  of this process (float64),

on the same trajectories and plant state. Reported: physics steps per second of each (compile
time apart), the MJX / C ratio, and their agreement (arm angles, berry positions, peak touch
forces, and the pick outcomes from ``jaxpick.sim.reach_outcome``).

  python benchmarks/bench_oracle.py --out runs/bench_oracle_gpu.json                  # GPU
  .venv/bin/python benchmarks/bench_oracle.py --quick --out runs/bench_oracle_cpu.json  # CPU
"""

from __future__ import annotations

import argparse
import os
import platform
import time


import jax
import numpy as np

from _timing import write_report

from jaxpick import pipeline, sim


def candidate_batch(plant_sim, library, n_cand: int, n_samp: int, num_steps: int, seed: int):
  """(C * S, T, 7) trajectories: for C berries of the plant (ripe first, cycling when the
  plant has fewer), the S best feasible goal-conditioned samples each (repeated if fewer)."""
  cfg = pipeline.BenchmarkConfig(num_samples=max(n_samp, 2), num_steps=num_steps)
  st = sim.initial_state(plant_sim)
  scene = sim.plant_scene(plant_sim, st)
  plant = plant_sim.plant
  berries = np.concatenate([np.flatnonzero(plant.ripe), np.flatnonzero(~plant.ripe)])
  q_view = pipeline.view_configuration(scene.berries[plant.ripe])
  rows, owner = [], []
  for c in range(n_cand):
    b = int(berries[c % len(berries)])
    full, _ = pipeline.plan_pick(library, scene.berries[b], q_view, scene, st.present, b,
                                 key=jax.random.key(seed + c), cfg=cfg, top=n_samp)
    if len(full) == 0:
      continue
    full = np.concatenate([full] * (n_samp // len(full) + 1))[:n_samp]
    rows.append(full)
    owner.extend([b] * n_samp)
  if not rows:
    raise SystemExit(f"bench_oracle: no feasible reach to any of {n_cand} candidates with "
                     f"{num_steps} reach steps (too fast for the velocity limits?)")
  return np.concatenate(rows), np.array(owner), cfg


def main(argv=None):
  ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
  ap.add_argument("--candidates", type=int, default=20)
  ap.add_argument("--samples", type=int, default=64)
  ap.add_argument("--reach-steps", type=int, default=165,
                  help="reach control steps (+ 30 approach + 5 hold = T; default T = 200)")
  ap.add_argument("--plant", type=int, default=5, help="make_plant seed")
  ap.add_argument("--reps", type=int, default=3)
  ap.add_argument("--quick", action="store_true", help="CPU size: 2 x 2 x 125 steps")
  ap.add_argument("--no-c", action="store_true", help="skip MuJoCo C")
  ap.add_argument("--out", default=None)
  a = ap.parse_args(argv)
  if a.quick:
    a.candidates, a.samples, a.reach_steps, a.reps = 2, 2, 90, 1
  from jaxpick.sim import load_or_make_demos
  t0 = time.perf_counter()
  demos, where = load_or_make_demos()
  library = pipeline.fit_library(demos)
  plant = sim.make_plant(a.plant)
  ps = sim.make_plant_sim(plant)
  traj, owner, cfg = candidate_batch(ps, library, a.candidates, a.samples, a.reach_steps, 0)
  n, t, _ = traj.shape
  steps = n * (t - 1) * ps.substeps
  st = sim.initial_state(ps)
  print(f"plant {a.plant}: {plant.n_berries} berries ({plant.ripe.sum()} ripe), "
        f"{plant.n_leaves} leaves, nq {ps.model.nq}; batch {n} = {n // a.samples} candidates x "
        f"{a.samples} samples x {t} steps ({steps:.3g} physics steps); setup "
        f"{time.perf_counter() - t0:.1f} s", flush=True)
  rep = {"device": str(jax.devices()[0]), "backend": jax.default_backend(),
         "host": platform.node(), "cpu_threads": len(os.sched_getaffinity(0)),
         "n_trajectories": n, "candidates": n // a.samples, "samples": a.samples, "steps": t,
         "substeps": ps.substeps, "physics_steps": steps, "plant_seed": a.plant,
         "nq": int(ps.model.nq), "demos": where}
  fn = sim.make_mjx_executor(ps)
  t1 = time.perf_counter()
  jx = sim.execute(ps, st, traj, backend="mjx", mjx_fn=fn)
  rep["mjx_first_call_s"] = time.perf_counter() - t1
  times = []
  for _ in range(a.reps):
    t1 = time.perf_counter()
    sim.execute(ps, st, traj, backend="mjx", mjx_fn=fn)
    times.append(time.perf_counter() - t1)
  rep["mjx_s"] = min(times)
  rep["mjx_steps_per_s"] = steps / rep["mjx_s"]
  print(f"MJX: first call {rep['mjx_first_call_s']:.1f} s, then {rep['mjx_s']:.3f} s = "
        f"{rep['mjx_steps_per_s']:.3g} steps/s", flush=True)
  if not a.no_c:
    times = []
    for _ in range(a.reps):
      t1 = time.perf_counter()
      cc = sim.execute(ps, st, traj, backend="mujoco")
      times.append(time.perf_counter() - t1)
    rep["c_s"] = min(times)
    rep["c_steps_per_s"] = steps / rep["c_s"]
    rep["mjx_over_c"] = rep["mjx_steps_per_s"] / rep["c_steps_per_s"]
    agree = [sim.reach_outcome(ps, st, jx, r, owner[r])[0].picked
             == sim.reach_outcome(ps, st, cc, r, owner[r])[0].picked for r in range(n)]
    rep.update(
        max_abs_q_arm=float(np.abs(jx.q_arm - cc.q_arm).max()),
        median_abs_q_arm_final=float(np.median(np.abs(jx.q_arm[:, -1] - cc.q_arm[:, -1]))),
        max_berry_final_m=float(np.abs(jx.centres_final - cc.centres_final).max()),
        peak_force_c_max=float(cc.force.max()), peak_force_mjx_max=float(jx.force.max()),
        picked_agreement=float(np.mean(agree)))
    print(f"MuJoCo C ({rep['cpu_threads']} threads): {rep['c_s']:.3f} s = "
          f"{rep['c_steps_per_s']:.3g} steps/s; MJX / C = {rep['mjx_over_c']:.2f}; "
          f"max |q_MJX - q_C| {rep['max_abs_q_arm']:.2e} rad, berries "
          f"{rep['max_berry_final_m']:.2e} m, picked outcome agreement "
          f"{rep['picked_agreement']:.3f}", flush=True)
  write_report(rep, a.out)
  return rep


if __name__ == "__main__":
  main()
