"""The harvest pipeline: observation, reach planning, Pick-One / Pick-All."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxpick import pipeline, sim
from jaxpick.data.scene import NEITHER, OCCLUDED, OCCLUDING
from jaxpick.pipeline import _harvest

N_BERRIES = 4


def _two_on_a_ray(gap=0.06):
  """Two berries on one line of sight from the home camera, the second behind the first."""
  cam = np.asarray(sim.camera_pose(jnp.asarray(sim.HOME_Q, jnp.float32)), np.float64)
  front = cam[:3, 3] + 0.5 * cam[:3, 2]
  back = front + gap * cam[:3, 2]
  side = front + 0.2 * cam[:3, 0]
  berries = np.stack([front, back, side])
  stems = np.stack([[b + [0, 0, 0.1], b] for b in berries])
  return sim.PlantScene(berries=berries, stems=stems, leaves=np.zeros((0, 2, 3)),
                        support=np.zeros((0, 2, 3)))


def test_observe_boxes_depths_and_occlusion_labels():
  plant = _two_on_a_ray()
  obs = pipeline.observe(plant, q_view=sim.HOME_Q)
  assert obs.scene.n == 3 and list(obs.berry_index) == [0, 1, 2] and obs.hidden.size == 0
  uv, z = sim.project(jnp.asarray(plant.berries, jnp.float32), jnp.asarray(obs.cam_pose))
  centres = obs.scene.boxes[:, :2] + obs.scene.boxes[:, 2:] / 2
  np.testing.assert_allclose(centres, np.asarray(uv), atol=1e-3)
  np.testing.assert_allclose(obs.depth, np.asarray(z), atol=1e-6)
  np.testing.assert_allclose(obs.scene.boxes[:, 2], 2 * 912.0 * plant.berry_radius / obs.depth,
                             rtol=1e-6)
  assert list(obs.scene.occlusion) == [OCCLUDING, OCCLUDED, NEITHER]
  # Once the front berry is picked, the one behind it is free.
  later = pipeline.observe(plant, present=np.array([False, True, True]), q_view=sim.HOME_Q)
  assert list(later.berry_index) == [1, 2] and list(later.scene.occlusion) == [NEITHER, NEITHER]
  # The detections map back to the berry centres (the pipeline's target step).
  key = jax.random.key(0)
  for det in range(3):
    t = _harvest._targets(obs, plant, sim.CameraParams(), det, key, 0.0, 0.0)
    np.testing.assert_allclose(t, plant.berries[det], atol=1e-5)
  noisy = _harvest._targets(obs, plant, sim.CameraParams(), 0, key, 4.0, 0.01)
  assert 1e-4 < np.linalg.norm(noisy - plant.berries[0]) < 0.06


def test_observe_rejects_bad_masks_and_hides_berries_out_of_view():
  plant = _two_on_a_ray()
  with pytest.raises(ValueError, match="present"):
    pipeline.observe(plant, present=np.ones(2, bool), q_view=sim.HOME_Q)
  cam = np.asarray(sim.camera_pose(jnp.asarray(sim.HOME_Q, jnp.float32)), np.float64)
  behind = cam[:3, 3] - 0.3 * cam[:3, 2]
  p2 = sim.PlantScene(berries=np.concatenate([plant.berries, behind[None]]),
                      stems=np.concatenate([plant.stems, [[behind + [0, 0, 0.1], behind]]]),
                      leaves=plant.leaves, support=plant.support)
  obs = pipeline.observe(p2, q_view=sim.HOME_Q, ripe=np.array([True, False, True, True]))
  assert list(obs.hidden) == [3] and obs.scene.n == 3
  assert list(obs.scene.ripe) == [True, False, True]


def test_view_configuration_looks_at_the_point_and_keeps_the_tcp():
  plant = sim.make_cluster(1)  # partly outside the home image (3 of its 20 berries)
  assert pipeline.observe(plant, q_view=sim.HOME_Q).hidden.size > 0
  q = pipeline.view_configuration(plant.berries)
  tcp = np.asarray(sim.forward_kinematics(jnp.asarray(q, jnp.float32)))
  home = np.asarray(sim.forward_kinematics(jnp.asarray(sim.HOME_Q, jnp.float32)))
  np.testing.assert_allclose(tcp, home, atol=1e-3)
  obs = pipeline.observe(plant, q_view=q)
  assert obs.hidden.size == 0 and obs.scene.n == plant.n_berries
  lo, hi = sim.joint_limits()
  assert np.all((q >= lo) & (q <= hi))


def test_library_fits_one_promp_per_target(demos, library):
  assert len(library) == 5 * N_BERRIES
  assert library.mean.shape == (20, 56) and library.cov.shape == (20, 56, 56)
  for g, (c, t) in enumerate(library.keys):
    rows = (demos["cluster_id"] == c) & (demos["target_id"] == t)
    np.testing.assert_allclose(library.goals[g], demos["goal_pos"][rows].mean(0), atol=1e-6)
  # The mean trajectory's ends are near the demonstrations' start and goal configurations.
  g = 0
  rows = np.flatnonzero((demos["cluster_id"] == library.keys[g][0])
                        & (demos["target_id"] == library.keys[g][1]))
  q_end = demos["q"][rows, demos["length"][rows] - 1].mean(0)
  np.testing.assert_allclose(library.q_end[g], q_end, atol=0.02)
  np.testing.assert_allclose(library.q_start[g], sim.HOME_Q, atol=0.03)
  assert np.all(np.linalg.eigvalsh(library.cov) > -1e-9 * np.abs(library.cov).max())
  with pytest.raises(ValueError, match="min_demos"):
    pipeline.fit_library(demos, min_demos=5)


def test_plan_reach_starts_at_the_robot_and_ends_at_the_goal(library):
  plant = sim.make_cluster(0, N_BERRIES)
  q_view = pipeline.view_configuration(plant.berries)
  plan = pipeline.plan_reach(library, plant.berries[2], q_start=q_view, key=jax.random.key(1),
                             plant=plant, num_samples=6, num_steps=90, backend="mujoco")
  assert plan.result["success"].shape == (7,)  # the conditioned mean + 6 samples
  assert plan.success and plan.num_valid >= 1 and 0 <= plan.sample_index < 6
  np.testing.assert_allclose(plan.trajectory[0], q_view, atol=1e-4)
  end = np.asarray(sim.forward_kinematics(jnp.asarray(plan.trajectory[-1])))
  assert np.linalg.norm(end - plan.goal) < 5e-3 and plan.ik_residual < 1e-3
  goal, a = pipeline.pregrasp_goal(plant.berries[2])
  np.testing.assert_allclose(np.linalg.norm(plant.berries[2] - goal), pipeline.DEFAULT_STANDOFF)
  assert abs(np.linalg.norm(a) - 1) < 1e-9 and a[2] < 0  # tilted down
  # The chosen sample is the valid one closest to the goal.
  valid = np.flatnonzero(plan.result["success"][1:])
  assert plan.sample_index == valid[np.argmin(plan.result["final_distance"][1:][valid])]


@pytest.mark.parametrize("mode", pipeline.MODES)
def test_harvest_picks_every_ripe_berry_once(library, mode):
  plant = sim.make_cluster(0, N_BERRIES)
  ripe = np.array([True, True, False, True])
  seen = []
  res = pipeline.harvest(plant, library, pipeline.heuristic_scheduler("min_max"),
                         key=jax.random.key(2), mode=mode, ripe=ripe, num_samples=4,
                         num_steps=90, backend="mujoco", progress=seen.append)
  assert seen == res.picks
  assert sorted(res.order) == [0, 1, 3]  # every ripe berry, once; the unripe one stays
  assert res.remaining.size == 0 and res.trajectories.shape == (3, 90, 7)
  assert all(p.picked and p.target_error < 1e-4 and p.true_goal_distance < 5e-3
             for p in res.picks)
  s = res.summary()
  assert s["picked"] == 3 and s["mode"] == mode and s["attempts"] == 3
  # the return leg to the view pose is planned and validated after every pick
  assert s["returns_planned"] == 3 and s["returns_valid"] == 3
  assert all(p.return_final_distance < 5e-3 for p in res.picks)


def test_pick_all_follows_the_first_schedule(library):
  plant = sim.make_cluster(0, N_BERRIES)
  calls = []

  def reverse(scene):
    calls.append(scene.n)
    return np.flatnonzero(scene.ripe)[::-1]

  res = pipeline.harvest(plant, library, reverse, key=jax.random.key(3), mode="pick_all",
                         num_samples=4, num_steps=90, backend="mujoco")
  assert calls == [N_BERRIES]  # scheduled once
  first = res.first_observation
  assert res.order == [int(first.berry_index[i]) for i in range(N_BERRIES)][::-1]
  one = pipeline.harvest(plant, library, reverse, key=jax.random.key(3), mode="pick_one",
                         num_samples=4, num_steps=90, backend="mujoco")
  assert calls[1:] == [4, 3, 2, 1]  # re-scheduled after every pick, on what is left


def test_harvest_rejects_bad_schedulers_and_modes(library):
  plant = sim.make_cluster(0, N_BERRIES)
  with pytest.raises(ValueError, match="mode"):
    pipeline.harvest(plant, library, lambda s: np.arange(s.n), key=jax.random.key(0),
                     mode="pick_some")
  with pytest.raises(ValueError, match="not all indices of ripe"):
    pipeline.harvest(plant, library, lambda s: np.array([7]), key=jax.random.key(0),
                     num_samples=2, num_steps=60, backend="mujoco")
  with pytest.raises(ValueError, match="unknown heuristic"):
    pipeline.heuristic_scheduler("nearest")


def test_harvest_report_writes_json_and_pictures(tmp_path, library):
  import json

  from jaxpick.reports import harvest as report
  rep = report.harvest_report(tmp_path, library=library, clusters=(0,), schedulers=("min_max",),
                              modes=("pick_all",), num_samples=2, backend="mujoco",
                              verbose=False)
  on_disk = json.loads((tmp_path / "report.json").read_text())
  assert on_disk["table"] == rep["table"]
  row = rep["table"]["min_max/pick_all"]
  assert row["ripe"] == 20 and row["attempts"] == 20
  picks = rep["runs"]["min_max/pick_all"]["0"]["picks"]
  assert len(picks) == 20 and {p["berry"] for p in picks} == set(range(20))
  assert row["picked"] == sum(bool(p["picked"]) for p in picks)   # the table counts the picks
  assert (tmp_path / "harvest_min_max_pick_all.png").stat().st_size > 10_000
  text = report.format_harvest_report(rep)
  assert "min_max/pick_all" in text and f"{row['picked']}/20" in text


def test_library_from_distributions_matches_the_fitted_library(library):
  lib2 = pipeline.library_from_distributions(library.goals, library.mean, library.cov)
  np.testing.assert_allclose(lib2.q_end, library.q_end, atol=1e-9)
  np.testing.assert_allclose(lib2.q_start, library.q_start, atol=1e-9)
  assert lib2.nearest(library.goals[3]) == 3
  with pytest.raises(ValueError, match="library_from_distributions"):
    pipeline.library_from_distributions(library.goals[:2], library.mean, library.cov)
