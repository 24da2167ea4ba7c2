"""Seconds per cluster pick, where they go, and a digest of the outcomes (issue 24).

A fixed set of picks on cluster-physics plants (``BenchmarkConfig(physics="cluster")``, plants
``sim.CLUSTER_PLANTS`` seeds ``--seeds``, never the ladder's test plants 300,000..): for each
plant, every ripe berry in index order is planned (``pipeline.plan_pick``, the benchmark's
reach, key ``fold_in(key(0), seed * 100 + berry)``, the berry's true centre as target) and the
feasible ones are executed one after another (``sim.execute_pick``), each from the state the
previous one left. Reported:

- ``execute_s``: seconds per executed pick (the whole pick: reach, approach, hold, grasp,
  pull, return leg, settle, and the plant's settle afterwards), and the share of it in
  ``mj_step`` (cProfile of a second pass);
- ``plan_s``: seconds per ``plan_pick`` after the first call of each shape (the compile apart);
- ``digest``: SHA-256 of every outcome field and every new state's arrays, so that a change
  that must not change the physics (a speed-up) can be checked bit for bit: run it before and
  after and compare the digests.

  .venv/bin/python benchmarks/bench_cluster_pick.py [--seeds 1 2 3 4 5 6] [--out FILE]

The library is the small generated demonstration set of the tests (4 per target, 4 targets),
so absolute planning times are those of that library.
"""

from __future__ import annotations

import argparse
import cProfile
import hashlib
import pstats
import time

import jax
import numpy as np

from jaxpick import pipeline, sim

from _timing import write_report


def _picks(library, seeds, cfg):
  """``[(cs, state, traj, berry)]`` of the fixed picks, and the seconds of each plan."""
  jobs, plan_s = [], []
  for seed in seeds:
    cs = pipeline.benchmark_sim(seed, cfg)
    state = sim.initial_cluster_state(cs)
    scene = sim.cluster_scene(cs, state)
    q_view = pipeline.view_configuration(scene.berries[state.present & cs.plant.ripe])
    for b in np.flatnonzero(cs.plant.ripe):
      t = time.perf_counter()
      full, _ = pipeline.plan_pick(library, scene.berries[b], q_view, scene, state.present,
                                   int(b), key=jax.random.fold_in(jax.random.key(0),
                                                                  seed * 100 + int(b)), cfg=cfg)
      plan_s.append(time.perf_counter() - t)
      if len(full):
        jobs.append((cs, int(b), full[0]))
  return jobs, plan_s


def _execute(jobs, cfg):
  """Executes ``jobs`` in order (each plant's picks chained); returns seconds per pick and the
  digest of the outcomes and states."""
  h = hashlib.sha256()
  states, secs = {}, []
  for cs, b, traj in jobs:
    state = states.get(id(cs)) or sim.initial_cluster_state(cs)
    t = time.perf_counter()
    out, new = sim.execute_pick(cs, state, traj, b, n_reach=cfg.num_steps)
    secs.append(time.perf_counter() - t)
    states[id(cs)] = new
    for v in (out.picked, out.target_damaged, out.tcp_error, out.target_force,
              out.max_other_force, out.newly_damaged, out.newly_lost, out.grasped, out.detached,
              out.slipped, out.returned, out.return_error, out.max_penetration,
              out.penetration_geoms):
      h.update(repr(v).encode())
    for a in [out.displacement, *out.phase_force.values(), new.qpos, new.rest, new.attached,
              new.present, new.picked, new.lost, new.damaged]:
      h.update(np.ascontiguousarray(a).tobytes())
  return secs, h.hexdigest()


def main(argv=None):
  ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
  ap.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3, 4, 5, 6])
  ap.add_argument("--out", help="JSON report")
  a = ap.parse_args(argv)
  if any(300_000 <= s < 301_200 for s in a.seeds):
    ap.error("--seeds: 300,000..301,199 are the registered ladder's test plants")
  cfg = pipeline.BenchmarkConfig(physics="cluster")
  demos = sim.make_demos(key=jax.random.key(0), n_per_target=4, n_berries=4, t_min=60,
                         t_max=90)
  library = pipeline.fit_library(demos)
  _picks(library, a.seeds[:1], cfg)                         # compiles
  jobs, plan_s = _picks(library, a.seeds, cfg)
  secs, digest = _execute(jobs, cfg)
  prof = cProfile.Profile()
  prof.enable()
  secs2, digest2 = _execute(jobs, cfg)
  prof.disable()
  st = pstats.Stats(prof)
  step = sum(v[2] for k, v in st.stats.items() if k[2] == "mj_step"
             or "mj_step" in str(k[2]))
  total = sum(secs2)
  rep = {"seeds": a.seeds, "picks": len(jobs), "execute_s": {"mean": float(np.mean(secs)),
                                                             "median": float(np.median(secs)),
                                                             "total": float(np.sum(secs))},
         "profiled_s": total, "mj_step_share": step / total if total else float("nan"),
         "plan_s": {"mean": float(np.mean(plan_s)), "median": float(np.median(plan_s))},
         "digest": digest, "repeatable": digest == digest2}
  print(rep)
  write_report(rep, a.out)
  return rep


if __name__ == "__main__":
  main()
