# Checks the per-step Python cut of sim.execute_pick (commit f495312) bit for bit against the
# code before it: git show b986815:jaxpick/sim/_cluster.py > /tmp/mech/old_cluster.py, then
# .venv/bin/python benchmarks/results/cpu_2026-12-21_cluster_pick/compare_old_new.py
import importlib.util, numpy as np
from jaxpick import sim
from jaxpick.sim import _cluster as new
spec = importlib.util.spec_from_file_location("old_cluster", "/tmp/mech/old_cluster.py")
import sys; old = importlib.util.module_from_spec(spec); sys.modules["old_cluster"] = old; spec.loader.exec_module(old)
n_ok = 0
for seed in (1, 2, 3, 11, 12):
  plant = sim.make_plant(seed, sim.CLUSTER_PLANTS)
  co, cn = old.make_cluster_sim(plant), new.make_cluster_sim(plant)
  assert np.array_equal(co.rest0, cn.rest0) and np.array_equal(co.qpos0, cn.qpos0), seed
  so, sn = old.initial_cluster_state(co), new.initial_cluster_state(cn)
  for b in range(min(plant.n_berries, 3)):
    for F in ([0, 0, -3.0], [0, 0.8, 0], [1.5, 0, 0.5]):
      ro = old.apply_berry_force(co, so, b, F); rn = new.apply_berry_force(cn, sn, b, F)
      for f in ("detached", "peak_calyx_force", "displacement", "peak_displacement", "energy"):
        assert np.array_equal(getattr(ro, f), getattr(rn, f)), (seed, b, f)
      assert ro.max_penetration == rn.max_penetration
      for f in ("qpos", "rest", "attached", "present", "lost"):
        assert np.array_equal(getattr(ro.state, f), getattr(rn.state, f)), (seed, b, f)
      n_ok += 1
print("identical:", n_ok, "forces on 5 plants; settled poses identical")
import jax
from jaxpick import pipeline
demos = sim.make_demos(key=jax.random.key(0), n_per_target=4, n_berries=4, t_min=60, t_max=90)
lib = pipeline.fit_library(demos)
cfg = pipeline.BenchmarkConfig(physics="cluster")
picks = flags = 0
for seed in range(10_000, 10_016):
  plant = sim.make_plant(seed, sim.CLUSTER_PLANTS)
  co, cn = old.make_cluster_sim(plant), new.make_cluster_sim(plant)
  so, sn = old.initial_cluster_state(co), new.initial_cluster_state(cn)
  for b in np.flatnonzero(plant.ripe):
    scene = new.cluster_scene(cn, sn)
    q_view = pipeline.view_configuration(scene.berries[sn.present & plant.ripe])
    for kk in range(3):
      full, _ = pipeline.plan_pick(lib, scene.berries[b] + 0.004 * kk, q_view, scene, sn.present, int(b),
                                   key=jax.random.key(seed * 10 + kk), cfg=cfg)
      if len(full): break
    if not len(full): continue
    oo, so2 = old.execute_pick(co, so, full[0], int(b), n_reach=cfg.num_steps)
    on, sn2 = new.execute_pick(cn, sn, full[0], int(b), n_reach=cfg.num_steps)
    import dataclasses as dc
    for fld in dc.fields(oo):
      x, y = getattr(oo, fld.name), getattr(on, fld.name)
      if isinstance(x, dict):
        assert x.keys() == y.keys() and all(np.array_equal(x[k], y[k]) for k in x), fld.name
      elif isinstance(x, np.ndarray):
        assert np.array_equal(x, y), fld.name
      else:
        assert x == y or (x != x and y != y), (fld.name, x, y)
    for f in ("qpos", "rest", "attached", "present", "picked", "lost", "damaged"):
      assert np.array_equal(getattr(so2, f), getattr(sn2, f)), (seed, b, f)
    picks += 1; flags += oo.grasped + oo.detached + oo.slipped + oo.picked
    so, sn = so2, sn2
print("execute_pick identical on", picks, "chained picks; grasped+detached+slipped+picked events:", flags)
