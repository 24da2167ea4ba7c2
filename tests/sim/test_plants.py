"""The plant generator: seeded, well-formed, with the real annotations' statistics."""

import numpy as np
import pytest

from jaxpick import pipeline, sim


def _capped_mean(hist, cap):
  h = np.asarray(hist, np.float64)
  h = np.concatenate([h[:cap], [h[cap:].sum()]])
  return float(np.arange(len(h)) @ h / h.sum()), h / h.sum()


def test_same_seed_same_plant_other_seed_other_plant():
  a, b, c = sim.make_plant(7), sim.make_plant(7), sim.make_plant(8)
  for f in ("pivots", "centres", "radii", "ripe", "leaf_pivots", "leaf_tips", "truss"):
    np.testing.assert_array_equal(getattr(a, f), getattr(b, f))
  assert a.centres.shape != c.centres.shape or not np.allclose(a.centres, c.centres)
  with pytest.raises(ValueError, match="seed"):
    sim.make_plant(-1)


def test_plants_are_well_formed():
  for seed in range(40):
    p = sim.make_plant(seed)
    assert p.ripe.sum() >= 2
    d = np.linalg.norm(p.centres[:, None] - p.centres[None], axis=-1)
    gap = d - p.radii[:, None] - p.radii[None]
    np.fill_diagonal(gap, np.inf)
    assert gap.min() >= 0.002 - 1e-12                       # no two berries overlap
    assert np.all(p.pivots[:, 2] > p.centres[:, 2] + p.radii)  # hanging under the truss
    np.testing.assert_array_equal(p.radii, np.where(p.ripe, 0.015, 0.010))


def test_counts_follow_the_real_histograms():
  """Over 600 plants the ripe and unripe counts have the (capped) real distributions: means
  within 4 standard errors, and each count's frequency within 4 binomial standard errors."""
  cfg = sim.PlantConfig()
  plants = [sim.make_plant(s, cfg) for s in range(600)]
  for counts, hist, cap in (
      (np.array([p.ripe.sum() for p in plants]), sim.REAL_RIPE_HIST, cfg.max_ripe),
      (np.array([(~p.ripe).sum() for p in plants]), sim.REAL_UNRIPE_HIST, cfg.max_unripe)):
    mean, prob = _capped_mean(hist, cap)
    sd = np.sqrt(prob @ (np.arange(len(prob)) - mean) ** 2)
    assert abs(counts.mean() - mean) < 4 * sd / np.sqrt(len(counts))
    freq = np.bincount(counts, minlength=len(prob))[:len(prob)] / len(counts)
    se = np.sqrt(prob * (1 - prob) / len(counts))
    assert np.all(np.abs(freq - prob) <= 4 * se + 1e-9), (freq, prob)


def test_the_constants_are_the_real_annotations():
  from jaxpick.data import load_real, real_data_paths
  if real_data_paths("train", required=False) is None:
    pytest.skip("real scheduling data not found (../shared/data/strawberry_scheduling)")
  scenes = load_real("train") + load_real("val")
  nr = np.bincount([s.n_ripe for s in scenes])
  nu = np.bincount([s.n - s.n_ripe for s in scenes])
  assert tuple(nr.tolist()) == sim.REAL_RIPE_HIST
  assert tuple(nu.tolist()) == sim.REAL_UNRIPE_HIST
  st = sim.scene_statistics(scenes)
  occ = np.array(sim.REAL_OCCLUSION_COUNTS) / sum(sim.REAL_OCCLUSION_COUNTS)
  np.testing.assert_allclose(st["occlusion_fraction"], occ, atol=1e-12)
  np.testing.assert_allclose(st["spacing_quartiles"], sim.REAL_SPACING_QUARTILES, atol=0.006)


def test_observed_plants_look_like_the_real_scenes(menagerie):
  """What the camera sees of 40 generated plants: every ripe berry in the image and at most 1 %
  of all berries outside it (the camera sits 5 cm above the hand's axis, so the plant sits
  below the image centre; measured: 2 unripe berries of 585 outside), nearest-neighbour
  spacing (median within 0.2 ripe-box sizes of the real 1.05) and the occlusion mix of the ripe
  berries (each class within 0.15 of the real fraction; measured: 0.32 / 0.01 / 0.03 / 0.65
  against 0.28 / 0.07 / 0.03 / 0.63, spacing quartiles 0.79 / 1.09 / 1.51 against
  0.74 / 1.05 / 1.63)."""
  del menagerie
  scenes, hidden, berries = [], 0, 0
  for seed in range(40):
    p = sim.make_plant(seed)
    ps = sim.make_plant_sim(p)
    scene = sim.plant_scene(ps, sim.initial_state(ps))
    q = pipeline.view_configuration(scene.berries[p.ripe])
    obs = pipeline.observe(scene, ripe=p.ripe, q_view=q)
    assert not p.ripe[obs.hidden].any(), (seed, obs.hidden)
    hidden, berries = hidden + obs.hidden.size, berries + p.n_berries
    assert obs.scene.depth is not None and np.all(obs.scene.depth > 0.2)
    scenes.append(obs.scene)
  assert hidden <= 0.01 * berries, (hidden, berries)
  st = sim.scene_statistics(scenes)
  assert abs(st["spacing_quartiles"][1] - sim.REAL_SPACING_QUARTILES[1]) < 0.2
  real = np.array(sim.REAL_OCCLUSION_COUNTS) / sum(sim.REAL_OCCLUSION_COUNTS)
  assert np.all(np.abs(np.array(st["occlusion_fraction"]) - real) < 0.15), st
