"""Physical plants: pushed berries stay moved, the bruise threshold, determinism, MJX vs C."""

import dataclasses

import jax
import numpy as np
import pytest

from jaxpick import sim

X_BERRY = 0.75


def _plant(bend_range=0.3):
  """Two ripe berries hanging 10 cm under a bar, 5 cm apart, in front of the robot."""
  return sim.PhysPlant(
      pivots=np.array([[X_BERRY, 0.0, 0.7], [X_BERRY, 0.05, 0.7]]),
      centres=np.array([[X_BERRY, 0.0, 0.6], [X_BERRY, 0.05, 0.6]]),
      radii=np.array([0.015, 0.015]), ripe=np.array([True, True]),
      leaf_pivots=np.zeros((0, 3)), leaf_tips=np.zeros((0, 3)),
      truss=np.array([[[X_BERRY + 0.02, -0.2, 0.72], [X_BERRY + 0.02, 0.2, 0.72]]]),
      params=sim.PlantParams(bend_range=bend_range))


def _line(q0, q1, n):
  s = np.asarray(sim.min_jerk(np.linspace(0.0, 1.0, n)), np.float64)
  return q0[None] + s[:, None] * (q1 - q0)[None]


def _ik(p, q_near):
  q, res = sim.goal_configuration(np.array([p]), np.asarray(q_near)[None],
                                  np.array([[1.0, 0.0, 0.0]]))
  assert float(res[0]) < 1e-3, (p, res)
  return np.asarray(q[0], np.float64)


def _push(depth, steps=120, y=0.0):
  """Home -> tcp 4 cm in front of berry 0 (offset ``y``) -> ``depth`` m along +x."""
  q_at = _ik([X_BERRY, 0.0, 0.6], sim.HOME_Q)   # IK straight from home to the front fails
  q_pre = _ik([X_BERRY - 0.04, y, 0.6], q_at)
  q_end = _ik([X_BERRY + depth, y, 0.6], q_at)
  return np.concatenate([_line(sim.HOME_Q, q_pre, steps), _line(q_pre, q_end, 40),
                         np.repeat(q_end[None], 10, 0)])


@pytest.fixture(scope="module")
def plant_sim(menagerie):
  del menagerie
  return sim.make_plant_sim(_plant())


def test_a_pushed_berry_moves_and_stays_moved(plant_sim):
  st = sim.initial_state(plant_sim)
  push = _push(0.04)
  tr = sim.execute(plant_sim, st, push[None])
  assert tr.force[0, :, 0].max() > 0.0          # the arm touched berry 0
  out, new = sim.reach_outcome(plant_sim, st, tr, 0, target=1)
  assert not out.picked                         # aimed at berry 1, the tcp is at berry 0
  assert out.displacement[0] > 0.01             # pushed more than 1 cm ...
  rest = sim.rest_geometry(plant_sim, new)["centres"]
  assert np.linalg.norm(rest[0] - plant_sim.plant.centres[0]) == pytest.approx(
      out.displacement[0])
  # ... and it stays there: a reach that does not touch the plant leaves it at the new rest.
  still = np.repeat(sim.HOME_Q[None], 40, 0)
  tr2 = sim.execute(plant_sim, new, still[None])
  assert tr2.force[0].max() == 0.0
  np.testing.assert_allclose(tr2.centres_final[0], rest, atol=1e-4)
  assert np.linalg.norm(tr2.centres_final[0, 0] - plant_sim.plant.centres[0]) > 0.01
  # Below the yield angle the peduncle is elastic: a berry touched lightly springs back.
  light = sim.execute(plant_sim, st, _push(0.02)[None])
  assert light.force[0, :, 0].max() > 0.0
  out_l, new_l = sim.reach_outcome(plant_sim, st, light, 0, target=1)
  assert out_l.displacement[0] < 1e-3
  np.testing.assert_allclose(new_l.rest[:2], 0.0, atol=1e-3)


def test_damage_threshold_triggers_on_a_planted_collision(plant_sim):
  st = sim.initial_state(plant_sim)
  tr = sim.execute(plant_sim, st, _push(0.12)[None])   # 12 cm through: pinned at bend_range
  peak = tr.force[0, :, 0].max()
  assert peak > 0.5
  hit, new = sim.reach_outcome(plant_sim, st, tr, 0, 1, sim.PickModel(bruise_force=0.5 * peak,
                                                                        detach_force=2 * peak))
  assert hit.newly_damaged == (0,) and new.damaged[0] and not new.lost[0]
  miss, new = sim.reach_outcome(plant_sim, st, tr, 0, 1, sim.PickModel(bruise_force=1.01 * peak,
                                                                         detach_force=2 * peak))
  assert miss.newly_damaged == () and not new.damaged.any()
  lost, new = sim.reach_outcome(plant_sim, st, tr, 0, 1, sim.PickModel(bruise_force=0.2 * peak,
                                                                         detach_force=0.5 * peak))
  assert lost.newly_lost == (0,) and new.lost[0] and not new.present[0]
  # A lost berry is out of the physics: the same push no longer touches it.
  tr2 = sim.execute(plant_sim, new, _push(0.12)[None])
  assert tr2.force[0, :, 0].max() == 0.0


def test_picking_needs_the_tcp_at_the_berry(plant_sim):
  st = sim.initial_state(plant_sim)
  q_at = _ik([X_BERRY, 0.05, 0.6], _ik([X_BERRY, 0.0, 0.6], sim.HOME_Q))
  reach = np.concatenate([_line(sim.HOME_Q, q_at, 150), np.repeat(q_at[None], 5, 0)])
  tr = sim.execute(plant_sim, st, reach[None])
  out, new = sim.reach_outcome(plant_sim, st, tr, 0, 1)
  assert out.picked and out.tcp_error < 0.015 and new.picked[1] and not new.present[1]
  out0, _ = sim.reach_outcome(plant_sim, st, tr, 0, 0)
  assert not out0.picked and out0.tcp_error > 0.04


def test_execution_is_deterministic(plant_sim):
  st = sim.initial_state(plant_sim)
  trajs = np.stack([_push(0.04), _push(0.08)])
  a = sim.execute(plant_sim, st, trajs)
  b = sim.execute(plant_sim, st, trajs[::-1])
  for f in dataclasses.fields(a):
    np.testing.assert_array_equal(getattr(a, f.name), getattr(b, f.name)[::-1])


def test_execute_rejects_bad_input(plant_sim):
  st = sim.initial_state(plant_sim)
  with pytest.raises(ValueError, match="trajectories"):
    sim.execute(plant_sim, st, np.zeros((2, 10, 6)))
  with pytest.raises(ValueError, match="backend"):
    sim.execute(plant_sim, st, np.zeros((1, 10, 7)), backend="pgs")
  with pytest.raises(ValueError, match="radii"):
    dataclasses.replace(_plant(), radii=np.array([0.015, 0.0]))


def test_plant_clearance_matches_the_validator(menagerie):
  """The traced-plant clearance equals sim.validate's plant clearance where both test the
  same arm capsules (validate tests link3 and link4 too: compare on a scene they cannot
  reach first)."""
  del menagerie
  scene = sim.make_cluster(0)
  q = np.stack([_line(sim.HOME_Q, sim.HOME_Q + d, 30) for d in
                (np.zeros(7), np.array([0.3, 0.4, 0.0, 0.5, 0.0, -0.3, 0.0]))])
  ours = sim.plant_clearance(q, scene)
  res = sim.kinematic_check(q, np.zeros((2, 3)), scene=scene).as_numpy()
  assert np.all(ours >= res["min_clearance_plant"] - 1e-5)
  np.testing.assert_allclose(ours, res["min_clearance_plant"], atol=1e-4)
  drop = sim.plant_clearance(q, scene, exclude=np.arange(scene.n_berries))
  assert np.all(drop >= ours - 1e-7)


def test_plant_clearance_padding_never_changes_the_result(menagerie, monkeypatch):
  """The clearance of a small plant (padded to the 32-capsule bucket) and of a large one (64)
  is the one computed with the plant padded to the whole budget (96)."""
  del menagerie
  from jaxpick.sim import _physics
  q = np.stack([_line(sim.HOME_Q, sim.HOME_Q + d, 30) for d in
                (np.zeros(7), np.array([0.3, 0.4, 0.0, 0.5, 0.0, -0.3, 0.0]))])
  small = sim.make_cluster(0)
  small = dataclasses.replace(small, berries=small.berries[:6], stems=small.stems[:6],
                              leaves=small.leaves[:4])
  big = sim.make_cluster(0)
  sizes = [2 * sc.n_berries + len(sc.leaves) + len(sc.support) for sc in (small, big)]
  assert sizes[0] <= 32 < sizes[1] <= 64, sizes
  got = [sim.plant_clearance(q, sc, present=np.arange(sc.n_berries) % 3 > 0)
         for sc in (small, big)]
  monkeypatch.setattr(_physics, "ENV_BUCKETS", (_physics.ENV_BUDGET,))
  want = [sim.plant_clearance(q, sc, present=np.arange(sc.n_berries) % 3 > 0)
          for sc in (small, big)]
  for g, w in zip(got, want):
    np.testing.assert_allclose(g, w, rtol=0, atol=1e-7)
    assert np.all(np.isfinite(g))


@pytest.mark.slow
def test_mjx_executor_matches_mujoco_c(plant_sim):
  st = sim.initial_state(plant_sim)
  trajs = np.stack([_push(0.04, steps=60), _push(0.0, steps=60)])
  c = sim.execute(plant_sim, st, trajs)
  with jax.numpy_rank_promotion("allow"):
    j = sim.execute(plant_sim, st, trajs, backend="mjx")
  np.testing.assert_allclose(j.q_arm, c.q_arm, atol=5e-3)
  np.testing.assert_allclose(j.centres_final, c.centres_final, atol=5e-3)
  np.testing.assert_allclose(j.force.max(1), c.force.max(1), rtol=0.3, atol=0.05)


@pytest.mark.slow
def test_warp_executor_matches_mujoco_c(plant_sim):
  """MuJoCo Warp (issue 27) on Warp's CPU device against C, on a push that touches berry 0
  and one that stops short; and removed berries / moved rest angles reach its model. Skipped
  where warp-lang is not installed (it is optional). The first run compiles Warp's CPU
  kernels (minutes; cached on disk after)."""
  if not sim.warp_available():
    pytest.skip(f"MuJoCo Warp needs {sim.WARP_PIN}")
  st = sim.initial_state(plant_sim)
  trajs = np.stack([_push(0.04, steps=60), _push(0.0, steps=60)])
  fn = sim.make_warp_executor(plant_sim, sim.WarpOptions(iterations=4, ls_iterations=8),
                              device="cpu")
  tm = {}
  c = sim.execute(plant_sim, st, trajs)
  w = sim.execute(plant_sim, st, trajs, backend="warp", mjx_fn=fn, timing=tm)
  assert tm["sim_s"] > 0 and tm["peak_contacts"] >= 1       # the push touched the plant
  assert c.force[0, :, 0].max() > 0.0 and w.force[0, :, 0].max() > 0.0
  np.testing.assert_allclose(w.q_arm, c.q_arm, atol=5e-3)
  np.testing.assert_allclose(w.centres_final, c.centres_final, atol=5e-3)
  np.testing.assert_allclose(w.force.max(1), c.force.max(1), rtol=0.3, atol=0.05)
  np.testing.assert_allclose(w.plant_q_max, c.plant_q_max, atol=5e-3)
  # The plant's state is an argument: with berry 0 removed the push touches nothing.
  gone = st.replace(present=np.array([False, True]))
  c2 = sim.execute(plant_sim, gone, trajs[:1])
  w2 = sim.execute(plant_sim, gone, trajs[:1], backend="warp", mjx_fn=fn)
  assert c2.force[0, :, 0].max() == 0.0 and w2.force[0, :, 0].max() == 0.0
  np.testing.assert_allclose(w2.q_arm, c2.q_arm, atol=5e-3)
  with pytest.raises(ValueError, match="nconmax"):
    sim.WarpOptions(nconmax=0)
