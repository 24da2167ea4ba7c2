"""The benchmark on the cluster physics (issue 24): a whole pick with the arm (grasp, detach,
return leg), identical outcomes for one seed, and the timestep check on a fixed scenario."""

import dataclasses

import jax
import numpy as np
import pytest

from jaxpick import pipeline, sim

CFG = pipeline.BenchmarkConfig(num_samples=4, num_steps=90, approach_steps=20, hold_steps=3,
                               physics="cluster")
TRUSS = np.array([[[0.90, -0.3, 0.62], [0.90, 0.3, 0.62]]])
# A target where plant 3's first berry hangs, and one unripe neighbour beside it.
CENTRES = np.array([[0.7882, 0.064, 0.5365], [0.7882, 0.095, 0.53]])
PIVOTS = np.array([[0.8671, 0.0583, 0.6143], [0.8671, 0.095, 0.6143]])


def _two_berry_plant():
  return sim.PhysPlant(pivots=PIVOTS, centres=CENTRES, radii=np.array([0.015, 0.011]),
                       ripe=np.array([True, False]), leaf_pivots=np.zeros((0, 3)),
                       leaf_tips=np.zeros((0, 3)), truss=TRUSS, name="two")


def _plan(library, cs, state, berry=0, key=0):
  scene = sim.cluster_scene(cs, state)
  q_view = pipeline.view_configuration(scene.berries[state.present & cs.plant.ripe])
  full, _ = pipeline.plan_pick(library, scene.berries[berry], q_view, scene, state.present,
                               berry, key=jax.random.key(key), cfg=CFG)
  assert len(full), "no feasible reach for the test target"
  return full[0]


@pytest.fixture(scope="module")
def two(library):
  cs = sim.make_cluster_sim(_two_berry_plant())
  st = sim.initial_cluster_state(cs)
  return cs, st, _plan(library, cs, st)


def test_a_pick_grasps_detaches_and_returns_to_the_view_pose(two):
  """The target is grasped by both fingers, its calyx joint breaks in the pull, it stays in
  the hand on the return leg, and the arm ends at the view pose the reach started from."""
  cs, st, traj = two
  out, new = sim.execute_pick(cs, st, traj, 0, n_reach=CFG.num_steps)
  assert out.grasped and out.detached and not out.slipped
  assert out.returned and out.return_error <= cs.params.return_tol
  assert out.picked and new.picked[0] and not new.present[0] and not new.lost[0]
  assert out.tcp_error < 0.01
  # The grip loads the target (both pads) but stays under the bruise threshold.
  assert 0.5 * cs.params.grip_force < out.phase_force["grasp"][0] < cs.params.bruise_force
  assert not out.target_damaged
  assert new.present[1] and not new.lost[1] and new.attached[1]
  assert out.max_penetration < 0.01


def test_the_return_leg_is_the_reach_reversed_back_to_the_view_pose(two):
  """The return leg's references are the reach sample time-reversed, then a hold at the view
  pose; the fingers are open until the close and closed from then on. (That the arm gets
  there is checked in the executed pick above: ``returned``, ``return_error``.)"""
  cs, _, traj = two
  ref, grip, phase = sim.pick_controls(cs, traj, CFG.num_steps)
  np.testing.assert_array_equal(ref[phase == 3], traj[:CFG.num_steps][::-1])
  np.testing.assert_array_equal(ref[phase == 4], np.repeat(traj[:1], cs.params.settle_steps, 0))
  np.testing.assert_array_equal(ref[:len(traj)], traj)
  assert (grip[phase >= 1] < 0).all() and (grip[phase == 0] > 0).all()
  assert len(ref) == CFG.executed_steps


@pytest.mark.slow
def test_the_return_leg_passes_the_arm_validation(two):
  """The return path passes :func:`jaxpick.sim.validate` (limits, speed, torque, tracking,
  self and floor), as the reach it reverses did."""
  cs, _, traj = two
  ref, _, phase = sim.pick_controls(cs, traj, CFG.num_steps)
  ret = ref[phase == 3]
  goal = np.asarray(sim.forward_kinematics(traj[0].astype(np.float32)), np.float64)
  res = sim.validate(ret[None].astype(np.float32), goal[None].astype(np.float32),
                     backend="mujoco")
  assert bool(np.asarray(res.success)[0]), res


def test_one_pick_twice_gives_identical_outcomes(two):
  """The same state, trajectory and target: bit-identical outcomes and states."""
  cs, st, traj = two
  (a, sa), (b, sb) = (sim.execute_pick(cs, st, traj, 0, n_reach=CFG.num_steps)
                      for _ in range(2))
  np.testing.assert_array_equal(sa.qpos, sb.qpos)
  np.testing.assert_array_equal(sa.rest, sb.rest)
  assert (a.picked, a.tcp_error, a.return_error, a.max_penetration) == \
      (b.picked, b.tcp_error, b.return_error, b.max_penetration)
  for k in a.phase_force:
    np.testing.assert_array_equal(a.phase_force[k], b.phase_force[k])


@pytest.mark.slow
def test_one_seed_gives_identical_outcomes_twice(library):
  """Two harvests of one plant with one key: the same attempts, outcomes and final state."""
  seed = next(s for s in range(40) if sim.make_plant(s, sim.CLUSTER_PLANTS).ripe.sum() == 2
              and sim.make_plant(s, sim.CLUSTER_PLANTS).n_berries <= 5)
  cs = pipeline.benchmark_sim(seed, CFG)
  mm = pipeline.heuristic_scheduler("min_max")
  a, b = (pipeline.harvest_physical(cs, library, mm, key=jax.random.key(3), cfg=CFG)
          for _ in range(2))
  assert [(x.berry, None if x.outcome is None else
           (x.outcome.picked, x.outcome.grasped, x.outcome.detached, x.outcome.newly_lost,
            x.outcome.newly_damaged, x.outcome.tcp_error)) for x in a.attempts] == \
      [(x.berry, None if x.outcome is None else
        (x.outcome.picked, x.outcome.grasped, x.outcome.detached, x.outcome.newly_lost,
         x.outcome.newly_damaged, x.outcome.tcp_error)) for x in b.attempts]
  np.testing.assert_array_equal(a.state.qpos, b.state.qpos)
  np.testing.assert_array_equal(a.state.rest, b.state.rest)
  assert {k: v for k, v in a.metrics.items() if k != "wall_seconds"} == \
      {k: v for k, v in b.metrics.items() if k != "wall_seconds"}
  assert a.metrics["sim_seconds"] == pytest.approx(
      sum(x.outcome is not None for x in a.attempts) * (CFG.executed_steps - 1) / 30)


def test_physics_and_plant_must_match(library):
  cs = sim.make_cluster_sim(_two_berry_plant())
  with pytest.raises(ValueError, match="physics"):
    pipeline.harvest_physical(cs, library, pipeline.heuristic_scheduler("min_max"),
                              key=jax.random.key(0), cfg=dataclasses.replace(CFG,
                                                                             physics="reach"))
  with pytest.raises(ValueError, match="physics must be one of"):
    pipeline.BenchmarkConfig(physics="soft")


def test_halving_the_timestep_keeps_the_pick_outcome(two):
  """The fixed scenario at 1/240 s and 1/480 s per physics step: the same outcome (grasped,
  detached, picked, returned, nothing lost or damaged), the neighbour's displacement within
  2 mm and the grasp's peak force within 15 %."""
  cs, st, traj = two
  fine = sim.make_cluster_sim(_two_berry_plant(), substeps=2 * sim.DEFAULT_SUBSTEPS)
  outs = [sim.execute_pick(c, sim.initial_cluster_state(c), traj, 0, n_reach=CFG.num_steps)[0]
          for c in (cs, fine)]
  key = [(o.grasped, o.detached, o.picked, o.returned, o.slipped, o.target_damaged,
          o.newly_lost, o.newly_damaged) for o in outs]
  assert key[0] == key[1]
  assert abs(outs[0].displacement[1] - outs[1].displacement[1]) < 0.002
  g0, g1 = (o.phase_force["grasp"][0] for o in outs)
  assert g1 == pytest.approx(g0, rel=0.15)


def test_the_benchmark_command_defaults_to_the_cluster_physics(monkeypatch, tmp_path):
  """``jaxpick-harvest --benchmark`` runs the cluster physics on ``CLUSTER_PLANTS``;
  ``--physics reach`` gives back today's physics and plants."""
  import pathlib

  import jaxpick.reports.benchmark as rb
  from jaxpick import experiments
  from jaxpick.cli import harvest
  seen = []

  def fake_run(job, plants, path, **kw):
    seen.append({"cfg": job.cfg, "plant_config": job.plant_config})
    return experiments.RunSummary(pathlib.Path(path), 0, 0, len(list(plants)), 1, 0.0, 0.0)
  monkeypatch.setattr(experiments, "run_plants", fake_run)
  monkeypatch.setattr(rb, "benchmark_report", lambda out: {"table": ""})
  harvest.run(["--benchmark", "--out", str(tmp_path / "a"), "--plants", "1"])
  harvest.run(["--benchmark", "--out", str(tmp_path / "b"), "--plants", "1", "--physics",
               "reach"])
  assert seen[0]["cfg"].physics == "cluster"
  assert seen[0]["plant_config"] == dataclasses.replace(sim.PlantConfig(), **{
      f: getattr(sim.CLUSTER_PLANTS, f) for f in ("unripe_sizes", "behind_rate",
                                                 "front_leaf_rate")})
  assert seen[1]["cfg"].physics == "reach" and seen[1]["plant_config"] == sim.PlantConfig()


def test_the_runs_of_one_plant_share_their_identical_picks_bit_for_bit(library):
  """harvest_plant's runs share the picks they plan and execute alike (PlantMemo): the plant
  line is the one of runs that compute everything themselves, bit for bit; a second harvest
  through one memo computes nothing new; a memo refuses another configuration."""
  plant = sim.PhysPlant(pivots=PIVOTS, centres=CENTRES, radii=np.array([0.015, 0.011]),
                        ripe=np.array([True, True]), leaf_pivots=np.zeros((0, 3)),
                        leaf_tips=np.zeros((0, 3)), truss=TRUSS, name="two ripe")
  cs = sim.make_cluster_sim(plant)
  mm = pipeline.heuristic_scheduler("min_max")

  def rev(scene):
    return np.asarray(mm(scene))[::-1]
  runs = {"mm/pick_one": (mm, "pick_one"), "mm2/pick_one": (mm, "pick_one"),
          "rev/pick_one": (rev, "pick_one"), "mm/pick_all": (mm, "pick_all"),
          "oracle": ("oracle", "pick_one")}
  key = jax.random.key(5)
  shared, alone = (pipeline.harvest_plant(cs, library, runs, key=key, cfg=CFG, share=s)
                   for s in (True, False))
  for line in (shared, alone):
    line.pop("seconds")
    for m in line["runs"].values():
      m.pop("wall_seconds")
  assert shared == alone
  assert [p[0] for p in shared["picks"]["mm/pick_one"]] != \
      [p[0] for p in shared["picks"]["rev/pick_one"]]   # the orders differ: not a trivial plant
  memo = pipeline.PlantMemo(cs, library, CFG)
  a = pipeline.harvest_physical(cs, library, mm, key=key, cfg=CFG, memo=memo)
  misses = memo.misses
  b = pipeline.harvest_physical(cs, library, mm, key=key, cfg=CFG, memo=memo)
  assert misses > 0 and memo.misses == misses and memo.hits == misses
  np.testing.assert_array_equal(a.state.qpos, b.state.qpos)
  assert a.state.qpos is not b.state.qpos   # copies: no run can change another's state
  with pytest.raises(ValueError, match="PlantMemo"):
    pipeline.harvest_physical(cs, library, mm, key=key, memo=memo,
                              cfg=dataclasses.replace(CFG, num_samples=3))
