"""Synthetic scenes: determinism, format, label statistics, round trip through the files."""

import dataclasses

import numpy as np
import pytest

from jaxpick.data import Scene, draw_scene, load_coco, synthetic
from jaxpick.schedule import min_max_order


def test_deterministic_and_distinct():
  a, _ = synthetic.generate_scene(7, render=False)
  b, _ = synthetic.generate_scene(7, render=False)
  c, _ = synthetic.generate_scene(8, render=False)
  assert a == b and a != c
  assert synthetic.generate_scenes(3, seed=7)[0] == a
  assert synthetic.generate_scenes(2, seed=7, start=1)[1] == synthetic.generate_scenes(3, seed=7)[2]


def test_image_and_labels_are_well_formed(key):
  scene, image = synthetic.generate_scene(key)
  assert image.shape == (720, 1280, 3) and image.dtype == np.uint8
  assert image.std() > 5  # not blank
  assert isinstance(scene, Scene) and scene.has_order and scene.n_ripe >= 2
  b = scene.boxes
  assert np.all(b[:, 2:] > 0) and np.all(b[:, :2] >= 0)
  assert np.all(b[:, 0] + b[:, 2] <= 1280) and np.all(b[:, 1] + b[:, 3] <= 720)
  assert np.all(scene.occlusion[scene.ripe] >= 0) and np.all(scene.occlusion[~scene.ripe] == -1)
  assert sorted(scene.order[scene.ripe]) == list(range(1, scene.n_ripe + 1))
  # Ripe berries are red where they are drawn unoccluded.
  x, y, w, h = scene.boxes[np.flatnonzero(scene.ripe & (scene.occlusion == 3))[0]].astype(int)
  patch = image[y + h // 3: y + h // 2, x + w // 3: x + 2 * w // 3].reshape(-1, 3).astype(int)
  assert np.mean(patch[:, 0] > patch[:, 1] + 60) > 0.3


def test_rerender_from_name_matches_and_draw_scene(tmp_path):
  scene, image = synthetic.generate_scene(3)
  np.testing.assert_array_equal(synthetic.load_scene_image(scene), image)
  drawn = draw_scene(scene, image)
  assert drawn.shape == image.shape and np.any(drawn != image)
  real_like = dataclasses.replace(scene, file_name="551.png")
  with pytest.raises(FileNotFoundError, match="551.png"):
    synthetic.load_scene_image(real_like)


def test_label_statistics_are_close_to_the_real_train_split():
  scenes = synthetic.generate_scenes(600, seed=1)
  ripe = np.array([s.n_ripe for s in scenes])
  unripe = np.array([s.n - s.n_ripe for s in scenes])
  occ = np.concatenate([s.occlusion[s.ripe] for s in scenes])
  frac = {k: np.mean(occ == k) for k in range(4)}
  # Real train: 3.72 ripe and 6.32 unripe per image; neither 0.631, occluded 0.277,
  # occluding 0.066, occluded/occluding 0.026; 35% of images have 2 ripe berries.
  assert abs(ripe.mean() - 3.72) < 0.35 and abs(unripe.mean() - 6.32) < 0.8
  assert abs(np.mean(ripe == 2) - 0.353) < 0.06
  assert abs(frac[3] - 0.631) < 0.06 and abs(frac[0] - 0.277) < 0.06
  assert abs(frac[1] - 0.066) < 0.04 and abs(frac[2] - 0.026) < 0.03
  # The simulated annotator prefers unoccluded berries first, like the real ones (0.78).
  first_free = np.mean([s.occlusion[s.order == 1][0] == 3 for s in scenes])
  assert 0.7 < first_free < 0.92
  # The order is not given away by the listing: first-listed ripe berry ~ chance.
  first_listed = np.mean([s.order[np.flatnonzero(s.ripe)[0]] == 1 for s in scenes])
  assert first_listed < 0.45
  # min-max agrees with the simulated annotator above chance (as with real annotators).
  stats = synthetic.label_statistics(scenes)
  assert stats["ripe_per_image"] == pytest.approx(ripe.mean())
  assert stats["occlusion"]["neither"] == pytest.approx(frac[3])
  assert stats["first_pick"]["unoccluded"] == pytest.approx(first_free)
  assert stats["order_label_counts"][1] == pytest.approx(750)
  hit = np.mean([s.order[min_max_order(s)[0]] == 1 for s in scenes[:200]])
  chance = np.mean([1 / s.n_ripe for s in scenes[:200]])
  assert hit > chance + 0.05


def test_write_dataset_round_trips_through_coco(tmp_path):
  out = synthetic.write_dataset(tmp_path, 12, seed=4, val_fraction=0.25, images=False)
  assert (out["n_train"], out["n_val"]) == (9, 3)
  ref = {s.file_name: s for s in synthetic.generate_scenes(12, seed=4)}
  loaded = (load_coco(out["train"], out["unripe"], shuffle_seed=None)
            + load_coco(out["val"], out["unripe"], shuffle_seed=None))
  assert len(loaded) == 12
  for s in loaded:
    r = ref[s.file_name]
    canon = r.permute(np.r_[np.flatnonzero(r.ripe), np.flatnonzero(~r.ripe)])
    # the fake detector's duplicates of ripe berries are dropped by the same-berry rule
    assert s.n == r.n, s.file_name
    np.testing.assert_array_equal(s.ripe, canon.ripe)
    np.testing.assert_array_equal(s.order, canon.order)
    np.testing.assert_array_equal(s.occlusion, canon.occlusion)
    np.testing.assert_allclose(s.boxes[s.ripe], canon.boxes[canon.ripe])
    np.testing.assert_allclose(np.sort(s.boxes[~s.ripe], 0), np.sort(canon.boxes[~canon.ripe], 0),
                               atol=1e-6)


def test_write_dataset_with_images(tmp_path):
  out = synthetic.write_dataset(tmp_path, 2, seed=9, images=True)
  scenes = load_coco(out["train"], out["unripe"], image_dir=out["images"])
  for s in scenes:
    np.testing.assert_array_equal(synthetic.load_scene_image(s), synthetic.render_scene(s))
