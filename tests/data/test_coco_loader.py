"""COCO loader / writer: validation, shuffling, round trip, the real files."""

import copy
import json
import warnings

import numpy as np
import pytest

from jaxpick._paths import data_path
from jaxpick.data import (
    DatasetError, DatasetWarning, Scene, load_coco, load_unripe, same_berry, save_coco,
    scene_permutation)


def _coco():
  return {
      "categories": [{"supercategory": n, "name": n, "id": i}
                     for i, n in enumerate(["occluded", "occluding", "occluded/occluding",
                                            "neither"])],
      "images": [{"file_name": "a.png", "height": 720, "width": 1280, "id": 0},
                 {"file_name": "b.png", "height": 720, "width": 1280, "id": 1}],
      "annotations": [
          {"id": 0, "bbox": [100.0, 100.0, 50.0, 60.0], "image_id": 0, "category_id": 3,
           "iscrowd": 0, "area": 3000.0, "caption": 1},
          {"id": 1, "bbox": [300.0, 120.0, 40.0, 40.0], "image_id": 0, "category_id": 0,
           "iscrowd": 0, "area": 1600.0, "caption": 2},
          {"id": 2, "bbox": [600.0, 400.0, 80.0, 70.0], "image_id": 1, "category_id": 1,
           "iscrowd": 0, "area": 5600.0, "caption": 2},
          {"id": 3, "bbox": [700.0, 420.0, 60.0, 70.0], "image_id": 1, "category_id": 2,
           "iscrowd": 0, "area": 4200.0, "caption": 1},
          {"id": 4, "bbox": [900.0, 300.0, 60.0, 70.0], "image_id": 1, "category_id": 3,
           "iscrowd": 0, "area": 4200.0, "caption": 3},
      ]}


def _unripe():
  return [{"file_name": "a.png", "bboxes": [[102.0, 101.0, 151.0, 161.0],  # = ripe id 0
                                             [500.0, 500.0, 540.0, 550.0]]},
          {"file_name": "b.png", "bboxes": []}]


def _write(tmp_path, obj, name="instances.json"):
  p = tmp_path / name
  p.write_text(obj if isinstance(obj, str) else json.dumps(obj))
  return p


def test_loads_scenes_and_merges_unripe(tmp_path):
  scenes = load_coco(_write(tmp_path, _coco()), _write(tmp_path, _unripe(), "unripe.json"),
                     shuffle_seed=None)
  a, b = scenes
  assert (a.file_name, a.width, a.height, a.n, a.n_ripe) == ("a.png", 1280, 720, 3, 2)
  np.testing.assert_array_equal(a.boxes[2], [500, 500, 40, 50])  # xyxy -> xywh, dup dropped
  np.testing.assert_array_equal(a.occlusion, [3, 0, -1])
  np.testing.assert_array_equal(a.order, [1, 2, 0])
  np.testing.assert_array_equal(a.ann_ids, [0, 1, -1])
  assert b.n == 3 and b.has_order and a.has_order


def test_shuffle_depends_on_name_and_seed_only(tmp_path):
  p = _write(tmp_path, _coco())
  plain = load_coco(p, shuffle_seed=None)
  shuf = load_coco(p)
  for s0, s1 in zip(plain, shuf):
    perm = scene_permutation(s0.file_name, s0.n, 0)
    assert s1 == s0.permute(perm)
  # Reversing the image list changes no scene.
  d = _coco()
  d["images"] = d["images"][::-1]
  rev = load_coco(_write(tmp_path, d, "rev.json"))
  assert {s.file_name: s for s in rev} == {s.file_name: s for s in shuf}
  assert not np.array_equal(scene_permutation("x.png", 12, 0), scene_permutation("x.png", 12, 1))


def test_round_trip_coco_scene_coco(tmp_path):
  src = data_path("strawberry_scheduling", "instances_val.json", required=False)
  if src is None:
    pytest.skip("real data absent (../shared/data/strawberry_scheduling): round trip on the "
                "bundled val file not run")
  orig = json.loads(src.read_text())
  scenes = load_coco(src, shuffle_seed=None)
  out = tmp_path / "out.json"
  save_coco(scenes, out)
  back = json.loads(out.read_text())
  assert back["images"] == orig["images"]
  assert back["categories"] == orig["categories"]
  assert back["annotations"] == orig["annotations"]


def test_round_trip_scene_coco_scene_with_unripe(tmp_path):
  rng = np.random.default_rng(0)
  boxes = np.c_[rng.uniform(0, 600, (6, 2)), rng.uniform(20, 100, (6, 2))]
  ripe = np.array([1, 0, 1, 1, 0, 1], bool)
  s = Scene("z.png", 1280, 720, boxes, ripe, np.where(ripe, [0, -1, 1, 2, -1, 3], -1),
            np.where(ripe, [3, 0, 1, 4, 0, 2], 0), image_id=7, ann_ids=[5, -1, 9, 2, -1, 11])
  save_coco([s], tmp_path / "i.json", unripe_path=tmp_path / "u.json")
  (t,) = load_coco(tmp_path / "i.json", tmp_path / "u.json", shuffle_seed=None, min_ripe=0,
                   match_iou=None, match_centre_px=None)
  canon = s.permute(np.r_[np.flatnonzero(ripe), np.flatnonzero(~ripe)])
  np.testing.assert_allclose(t.boxes, canon.boxes, atol=1e-9)
  for f in ("ripe", "occlusion", "order", "ann_ids"):
    np.testing.assert_array_equal(getattr(t, f), getattr(canon, f))
  assert (t.file_name, t.width, t.height, t.image_id) == ("z.png", 1280, 720, 7)


def _mut(fn):
  d = _coco()
  fn(d)
  return d


BAD = {
    "missing images": (lambda d: d.pop("images"), "missing key 'images'"),
    "missing bbox": (lambda d: d["annotations"][1].pop("bbox"), "annotation id 1"),
    "unknown category id": (lambda d: d["annotations"][0].update(category_id=7),
                            "unknown category_id 7"),
    "unknown occlusion name": (lambda d: d["categories"][0].update(name="hidden"),
                               "unknown occlusion name 'hidden'"),
    "zero width image": (lambda d: d["images"][1].update(width=0), "image 'b.png'"),
    "nan box": (lambda d: d["annotations"][2].update(bbox=[1.0, float("nan"), 3.0, 4.0]),
                "annotation id 2"),
    "negative box": (lambda d: d["annotations"][2].update(bbox=[1.0, 1.0, -3.0, 4.0]),
                     "must be positive"),
    "string coordinate": (lambda d: d["annotations"][0].update(bbox=["1", 1, 3, 4]),
                          "must be a number"),
    "box far outside": (lambda d: d["annotations"][0].update(bbox=[1500.0, 10.0, 50.0, 50.0]),
                        "far outside"),
    "order not a permutation": (lambda d: d["annotations"][4].update(caption=5),
                                "not a permutation"),
    "repeated order": (lambda d: d["annotations"][4].update(caption=1), "not a permutation"),
    "non-numeric order": (lambda d: d["annotations"][4].update(caption="third"),
                          "must be an integer"),
    "partial order": (lambda d: d["annotations"][4].pop("caption"), "some berries"),
    "duplicate annotation id": (lambda d: d["annotations"][1].update(id=0),
                                "duplicate annotation id 0"),
    "duplicate image id": (lambda d: d["images"][1].update(id=0), "duplicate image id 0"),
    "missing image": (lambda d: d["annotations"][0].update(image_id=9),
                      "image_id 9 is not in 'images'"),
    "bool id": (lambda d: d["annotations"][0].update(id=True), "must be a number"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_input_raises_dataset_error_naming_file_and_item(tmp_path, case):
  fn, needle = BAD[case]
  p = _write(tmp_path, _mut(fn))
  with pytest.raises(DatasetError) as e:
    load_coco(p)
  msg = str(e.value)
  assert str(p) in msg and needle in msg, msg
  assert isinstance(e.value, ValueError)


def test_malformed_json_and_wrong_top_level(tmp_path):
  p = _write(tmp_path, '{"images": [')
  with pytest.raises(DatasetError, match="malformed JSON"):
    load_coco(p)
  with pytest.raises(DatasetError, match="expected a COCO object"):
    load_coco(_write(tmp_path, [1, 2], "list.json"))
  with pytest.raises(DatasetError, match="not found"):
    load_coco(tmp_path / "nope.json")


@pytest.mark.parametrize("bad, needle", [
    ([{"file_name": "a.png"}], "missing key 'bboxes'"),
    ([{"file_name": "a.png", "bboxes": [[10, 10, 5, 20]]}], "empty box"),
    ([{"file_name": "a.png", "bboxes": [[10, 10, "x", 20]]}], "must be a number"),
    ([{"file_name": "a.png", "bboxes": []}, {"file_name": "a.png", "bboxes": []}], "twice"),
    ([{"file_name": "a.png", "bboxes": [[2000, 10, 2050, 20]]}], "far outside"),
])
def test_bad_unripe_file(tmp_path, bad, needle):
  u = _write(tmp_path, bad, "unripe.json")
  with pytest.raises(DatasetError, match=needle) as e:
    load_coco(_write(tmp_path, _coco()), u)
  assert str(u) in str(e.value) and "a.png" in str(e.value)


def test_trivial_images_are_skipped_with_a_counted_warning(tmp_path):
  d = _coco()
  d["images"].append({"file_name": "c.png", "height": 720, "width": 1280, "id": 2})
  d["annotations"].append({"id": 9, "bbox": [1.0, 1.0, 5.0, 5.0], "image_id": 2,
                           "category_id": 3, "caption": 1})
  d["images"].append({"file_name": "d.png", "height": 720, "width": 1280, "id": 3})
  p = _write(tmp_path, d)
  with pytest.warns(DatasetWarning, match=r"skipped 2 of 4 images with fewer than 2 ripe"):
    scenes = load_coco(p)
  assert [s.file_name for s in scenes] == ["a.png", "b.png"]
  with warnings.catch_warnings():
    warnings.simplefilter("error")
    assert len(load_coco(p, min_ripe=0)) == 4


def test_images_missing_from_unripe_file_are_counted(tmp_path):
  with pytest.warns(DatasetWarning, match="skipped 1 of 2 images that have no entry"):
    scenes = load_coco(_write(tmp_path, _coco()),
                       _write(tmp_path, _unripe()[:1], "unripe.json"))
  assert scenes[1].n == 3


def test_same_berry_rule():
  ripe = np.array([[100.0, 100.0, 50.0, 50.0]])
  det = np.array([[103.0, 102.0, 50.0, 48.0],   # same berry (IoU ~0.86, centre 3 px)
                  [140.0, 100.0, 50.0, 50.0],   # neighbour: IoU 0.11, centre 40 px
                  [400.0, 400.0, 30.0, 30.0]])
  np.testing.assert_array_equal(same_berry(det, ripe), [True, False, False])
  np.testing.assert_array_equal(same_berry(det, ripe, iou=0.1, centre_px=None),
                                [True, True, False])
  assert same_berry(np.zeros((0, 4)), ripe).shape == (0,)


def test_real_files_give_documented_counts():
  root = data_path("strawberry_scheduling", required=False)
  if root is None:
    pytest.skip("real data absent (../shared/data/strawberry_scheduling): counts not checked")
  train = load_coco(root / "instances_train.json", root / "unripe.json")
  val = load_coco(root / "instances_val.json", root / "unripe.json")
  assert (len(train), len(val)) == (750, 120)
  assert sum(s.n_ripe for s in train) == 2792 and sum(s.n_ripe for s in val) == 441
  labels = np.concatenate([s.order[s.ripe] for s in train])
  counts = dict(zip(*np.unique(labels, return_counts=True)))
  assert counts == {1: 750, 2: 750, 3: 485, 4: 323, 5: 187, 6: 116, 7: 66, 8: 42, 9: 25,
                    10: 18, 11: 9, 12: 5, 13: 5, 14: 3, 15: 3, 16: 3, 17: 2}
  occ = np.concatenate([s.occlusion[s.ripe] for s in train])
  assert [int((occ == k).sum()) for k in (3, 0, 1, 2)] == [1763, 773, 183, 73]
  assert all(np.all(s.occlusion[~s.ripe] == -1) and np.all(s.order[~s.ripe] == 0)
             for s in train)
  # The leak is gone: the first-listed ripe berry is the human's first no more often than
  # chance (it was in 99% of the file's images).
  first_listed = np.mean([s.order[np.flatnonzero(s.ripe)[0]] == 1 for s in train])
  assert first_listed < 0.45
  assert len(load_unripe(root / "unripe.json")) == 1842
