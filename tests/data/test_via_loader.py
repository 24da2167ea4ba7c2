"""VIA 2.x loader: reading, agreement with COCO, validation."""

import json

import numpy as np
import pytest

from jaxpick.data import DatasetError, DatasetWarning, load_via, scenes_to_via, synthetic


def _via():
  return {
      "1.png12345": {"filename": "1.png", "size": 12345, "file_attributes": {}, "regions": [
          {"shape_attributes": {"name": "rect", "x": 10, "y": 20, "width": 50, "height": 60},
           "region_attributes": {"scheduling": "2", "occlusion": "neither"}},
          {"shape_attributes": {"name": "rect", "x": 200, "y": 20, "width": 40, "height": 40},
           "region_attributes": {"scheduling": "1", "occlusion": {"occluded": True}}},
          {"shape_attributes": {"name": "polygon", "all_points_x": [400, 450, 430],
                                "all_points_y": [300, 310, 360]},
           "region_attributes": {"ripeness": "unripe"}},
      ]}}


def _write(tmp_path, obj):
  p = tmp_path / "via.json"
  p.write_text(json.dumps(obj))
  return p


def test_reads_export_and_project(tmp_path):
  (s,) = load_via(_write(tmp_path, _via()), shuffle_seed=None)
  assert (s.file_name, s.width, s.height) == ("1.png", 1280, 720)
  np.testing.assert_array_equal(s.boxes, [[10, 20, 50, 60], [200, 20, 40, 40], [400, 300, 50, 60]])
  np.testing.assert_array_equal(s.ripe, [True, True, False])
  np.testing.assert_array_equal(s.occlusion, [3, 0, -1])
  np.testing.assert_array_equal(s.order, [2, 1, 0])
  (t,) = load_via(_write(tmp_path, {"_via_settings": {}, "_via_img_metadata": _via()}),
                  shuffle_seed=None)
  assert s == t


def test_synthetic_scenes_round_trip_through_via(tmp_path):
  scenes = synthetic.generate_scenes(5, seed=2)
  back = load_via(_write(tmp_path, scenes_to_via(scenes)), shuffle_seed=None)
  for a, b in zip(scenes, back):
    for f in ("boxes", "ripe", "occlusion", "order"):
      np.testing.assert_array_equal(getattr(a, f), getattr(b, f))


@pytest.mark.parametrize("edit, needle", [
    (lambda d: d["1.png12345"]["regions"][0]["region_attributes"].update(occlusion="hidden"),
     "unknown occlusion name 'hidden'"),
    (lambda d: d["1.png12345"]["regions"][0]["region_attributes"].update(scheduling="x"),
     "must be an integer"),
    (lambda d: d["1.png12345"]["regions"][0]["region_attributes"].update(scheduling="1"),
     "not a permutation"),
    (lambda d: d["1.png12345"]["regions"][0]["shape_attributes"].update(width=-5),
     "must be positive"),
    (lambda d: d["1.png12345"]["regions"][0]["shape_attributes"].update(x=5000),
     "far outside"),
    (lambda d: d["1.png12345"]["regions"][0]["shape_attributes"].update(name="circle"),
     "unsupported region shape"),
    (lambda d: d["1.png12345"]["regions"][0]["region_attributes"].pop("occlusion"),
     "without an 'occlusion'"),
    (lambda d: d["1.png12345"]["regions"][0].pop("shape_attributes"),
     "missing key 'shape_attributes'"),
    (lambda d: d["1.png12345"]["file_attributes"].update(width="0", height="720"),
     "must be positive"),
])
def test_bad_via_input(tmp_path, edit, needle):
  d = _via()
  edit(d)
  p = _write(tmp_path, d)
  with pytest.raises(DatasetError, match=needle) as e:
    load_via(p)
  assert str(p) in str(e.value) and "1.png" in str(e.value)


def test_via_skips_trivial_images_with_a_count(tmp_path):
  d = _via()
  d["2.png1"] = {"filename": "2.png", "size": 1, "regions": [], "file_attributes": {}}
  with pytest.warns(DatasetWarning, match="skipped 1 of 2 images"):
    assert len(load_via(_write(tmp_path, d))) == 1
  with pytest.raises(DatasetError, match="malformed JSON"):
    (tmp_path / "bad.json").write_text("{")
    load_via(tmp_path / "bad.json")
