"""Issue 14: one pick from a scene (schedule -> condition -> validate), timed per stage."""

import jax
import numpy as np
import pytest

from jaxpick import pipeline, schedule, sim, train
from jaxpick.graphs import Budget, pad_batch, scenes_to_graphs

from tests.pipeline.conftest import N_BERRIES


@pytest.fixture(scope="module")
def observed():
  plant = sim.make_cluster(0, N_BERRIES)
  q_view = pipeline.view_configuration(plant.berries)
  obs = pipeline.observe(plant, q_view=q_view)
  assert obs.scene.ripe.sum() >= 2
  return plant, obs, plant.berries[obs.berry_index]


def test_plan_first_pick_is_schedule_then_plan_reach(library, observed):
  plant, obs, berries = observed
  ranker = pipeline.heuristic_scheduler("min_max")
  key = jax.random.key(3)
  p = pipeline.plan_first_pick(obs.scene, berries, library, ranker, q_start=obs.q_view, key=key,
                               num_samples=6, num_steps=90, plant=plant, backend="mujoco")
  order = np.asarray(schedule.min_max_order(obs.scene))
  np.testing.assert_array_equal(p.order, order)
  assert p.target == order[0]
  ref = pipeline.plan_reach(library, berries[order[0]], q_start=obs.q_view, key=key, plant=plant,
                            num_samples=6, num_steps=90, backend="mujoco")
  np.testing.assert_array_equal(p.plan.trajectories, ref.trajectories)
  assert p.plan.sample_index == ref.sample_index and p.plan.success == ref.success
  t = p.timings
  assert {"schedule_s", "condition_s", "validate_s", "total_s"} <= set(t)
  assert all(v >= 0 for v in t.values())
  assert t["total_s"] >= t["schedule_s"] + t["condition_s"] + t["validate_s"] - 1e-6
  # Kinematic validation: the same samples, no dynamics (torque reported as 0).
  k = pipeline.plan_first_pick(obs.scene, berries, library, ranker, q_start=obs.q_view, key=key,
                               num_samples=6, num_steps=90, plant=plant, validation="kinematic")
  np.testing.assert_array_equal(k.plan.trajectories, ref.trajectories)
  assert np.all(k.plan.result["peak_torque_ratio"] == 0)
  assert np.all(p.plan.result["peak_torque_ratio"] > 0)


def test_plan_first_pick_errors(library, observed):
  plant, obs, berries = observed
  ranker = pipeline.heuristic_scheduler("min_max")
  with pytest.raises(ValueError, match="berries must be"):
    pipeline.plan_first_pick(obs.scene, berries[:-1], library, ranker, q_start=obs.q_view,
                             key=jax.random.key(0))
  with pytest.raises(ValueError, match="validation must be"):
    pipeline.plan_first_pick(obs.scene, berries, library, ranker, q_start=obs.q_view,
                             key=jax.random.key(0), validation="none", num_samples=6,
                             num_steps=90, plant=plant)


@pytest.mark.slow
def test_gat_ranker_matches_batched_prediction(observed):
  _, obs, _ = observed
  config = train.load_config("tiny.json")
  scene = obs.scene
  graphs = scenes_to_graphs([scene], config.graph_config(), seed=None)
  params = train.init_state(config.model(), train.create_optimizer(),
                            pad_batch(graphs, Budget(33, 32 * 32, 2)), key=jax.random.key(0)).params
  rank = pipeline.make_gat_ranker(params, config, max_nodes=32)
  timing = {}
  order = rank(scene, timing)
  ripe = np.flatnonzero(scene.ripe)
  assert sorted(order.tolist()) == ripe.tolist()
  assert timing["gat_s"] > 0 and timing["graph_s"] > 0
  # The same scores through the training library's own (differently padded) prediction.
  s = train.predict(params, graphs, Budget(64, 64 * 64, 3), model=config.model(),
                    loss_config=config.loss_config())[0][0]
  np.testing.assert_array_equal(order, ripe[np.argsort(-s[ripe], kind="stable")])
  with pytest.raises(ValueError, match="max_nodes"):
    pipeline.make_gat_ranker(params, config, max_nodes=1)(scene)


def _random_scene(seed, n_ripe=5, n_unripe=3):
  from jaxpick.data import Scene
  rng = np.random.default_rng(seed)
  m = n_ripe + n_unripe
  ripe = np.r_[np.ones(n_ripe, bool), np.zeros(n_unripe, bool)]
  order = np.zeros(m, int)
  order[:n_ripe] = rng.permutation(n_ripe) + 1
  return Scene(file_name=f"r{seed}.png", width=1280, height=720,
               boxes=np.c_[rng.uniform(0, 1100, (m, 2)), rng.uniform(40, 120, (m, 2))],
               ripe=ripe, occlusion=np.where(ripe, rng.integers(0, 4, m), -1), order=order)


@pytest.mark.slow
def test_sequential_first_pick_is_greedy_decodings_first_pick():
  from jaxpick.graphs import teacher_forcing_graphs
  c = train.load_config("tiny_sequential.json", ["epochs=1"])
  scenes = [_random_scene(k) for k in range(6)]
  graphs, _ = teacher_forcing_graphs(scenes, c.step_config())

  def tx_fn(total_steps):
    return train.create_optimizer(learning_rate=1e-2, total_steps=total_steps)

  params, _ = train.train_members(c.step_model(), tx_fn, graphs, seeds=[0, 1], epochs=1,
                                  batch_size=8)
  rank = pipeline.make_sequential_ranker(params, c, max_nodes=16)
  test = [_random_scene(100 + k, n_ripe=2 + k % 5) for k in range(8)]
  decoded = train.decode(params, test, model=c.step_model(), config=c.step_config())
  for s, r in zip(test, decoded):
    order = rank(s)
    assert sorted(order.tolist()) == np.flatnonzero(s.ripe).tolist()
    assert r[order[0]] == 1, (s.file_name, order, r)
  with pytest.raises(ValueError, match="not a sequential"):
    pipeline.make_sequential_ranker(params, train.load_config("tiny.json"))
