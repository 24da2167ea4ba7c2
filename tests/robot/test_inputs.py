"""Readers of a real camera's files and a detector's output: checks, errors, references."""

import json

import numpy as np
import pytest
from hypothesis import given, strategies as st

from jaxpick import calib, robot
from jaxpick.data import DatasetError

INTR = {"width": 640, "height": 480, "fx": 600.0, "fy": 601.0, "ppx": 321.0, "ppy": 238.5,
        "model": "Inverse Brown Conrady", "coeffs": [0.1, -0.05, 0.001, -0.002, 0.01]}


def _write(tmp_path, name, obj):
  p = tmp_path / name
  p.write_text(json.dumps(obj))
  return p


def test_intrinsics_layouts_and_errors(tmp_path):
  intr = robot.load_intrinsics(_write(tmp_path, "a.json", INTR))
  assert intr.model == "inverse_brown_conrady" and intr.depth_scale == 0.001
  nested = robot.load_intrinsics(_write(tmp_path, "b.json", {
      "color": {**{k: v for k, v in INTR.items() if k not in ("model", "coeffs")},
                "distortion_model": "RS2_DISTORTION_BROWN_CONRADY", "coefficients": [0] * 5},
      "depth_scale": 0.00025}))
  assert nested.model == "brown_conrady" and nested.depth_scale == 0.00025
  cases = [({**INTR, "fx": -1}, "fx must be positive"),
           ({k: v for k, v in INTR.items() if k != "ppy"}, "missing key 'ppy'"),
           ({**INTR, "ppx": 700.0}, "principal point"),
           ({**INTR, "model": "kannala_brandt4"}, "cannot be deprojected"),
           ({**INTR, "model": "pinhole-ish"}, "unknown distortion model"),
           ({**INTR, "coeffs": [0.1, 0.2]}, "coeffs must be a list of 5"),
           ({**INTR, "width": 640.5}, "whole pixels")]
  for i, (bad, msg) in enumerate(cases):
    p = _write(tmp_path, f"bad{i}.json", bad)
    with pytest.raises(DatasetError, match=msg) as e:
      robot.load_intrinsics(p)
    assert str(p) in str(e.value)
  with pytest.raises(DatasetError, match="not found"):
    robot.load_intrinsics(tmp_path / "missing.json")


@pytest.mark.parametrize("model", ["none", "brown_conrady", "inverse_brown_conrady"])
def test_deproject_inverts_project(model):
  intr = robot.Intrinsics(**{**INTR, "model": model, "coeffs": tuple(INTR["coeffs"])})
  rng = np.random.default_rng(0)
  p = np.stack([rng.uniform(-0.3, 0.3, 50), rng.uniform(-0.2, 0.2, 50),
                rng.uniform(0.3, 1.5, 50)], 1)
  uv = robot.project(intr, p)
  np.testing.assert_allclose(robot.deproject(intr, uv, p[:, 2]), p, atol=1e-7)


def test_brown_conrady_undistortion_matches_opencv():
  cv2 = pytest.importorskip("cv2", reason="opencv-python-headless is not installed: the "
                            "undistortion comparison with cv2.undistortPoints is skipped")
  intr = robot.Intrinsics(**{**INTR, "model": "brown_conrady",
                             "coeffs": tuple(INTR["coeffs"])})
  k = np.array([[intr.fx, 0, intr.ppx], [0, intr.fy, intr.ppy], [0, 0, 1]])
  uv = np.random.default_rng(1).uniform([0, 0], [640, 480], (40, 2))
  ref = cv2.undistortPoints(uv[:, None], k, np.array(intr.coeffs),
                            criteria=(cv2.TERM_CRITERIA_COUNT, 20, 0))[:, 0]
  np.testing.assert_allclose(robot.undistort_normalised(intr, uv), ref, atol=1e-9)


def test_hand_eye_files_and_frames(tmp_path, menagerie):
  import mujoco

  from jaxpick import sim
  t = calib.make_transform(calib.so3_exp([0.1, -0.2, 0.3]), [0.05, 0.01, 0.04])
  p = robot.save_hand_eye(tmp_path / "he.json", t)
  np.testing.assert_allclose(robot.load_hand_eye(p), t, atol=1e-12)
  # A transform given in the flange frame (panda_link8) names the same camera pose in the
  # base frame as its conversion to jaxpick's hand frame: check with MuJoCo's link7 pose.
  m = sim.load_model()
  d = mujoco.MjData(m)
  d.qpos[:7] = sim.HOME_Q
  mujoco.mj_kinematics(m, d)

  def pose(body):
    return calib.make_transform(d.body(body).xmat.reshape(3, 3), d.body(body).xpos)
  base_link8 = pose("link7") @ calib.make_transform(np.eye(3), [0, 0, 0.107])
  q = _write(tmp_path, "flange.json", {"parent_frame": "panda_link8", "hand_T_cam": t.tolist()})
  np.testing.assert_allclose(pose("hand") @ robot.load_hand_eye(q), base_link8 @ t, atol=1e-9)
  quat = _write(tmp_path, "q.json", {"translation": [0.05, 0, 0.04],
                                     "quaternion": [1, 0, 0, 0]})
  np.testing.assert_allclose(robot.load_hand_eye(quat)[:3, 3], [0.05, 0, 0.04])
  for i, (bad, msg) in enumerate([
      ({"hand_T_cam": (2 * np.eye(4)).tolist()}, "last row"),
      ({"hand_T_cam": np.diag([1.0, 1.0, 2.0, 1.0]).tolist()}, "not a rotation"),
      ({"hand_T_cam": t.tolist(), "parent_frame": "panda_EE"}, "unknown parent_frame"),
      ({"hand_T_cam": calib.make_transform(np.eye(3), [50.0, 0, 40.0]).tolist()},
       "must be in metres"),
      ({"hand_T_cam": [[1, 0], [0, 1]]}, r"\(4, 4\)"),
      ({"rotation": np.eye(3).tolist()}, "expected 'hand_T_cam'")]):
    with pytest.raises(DatasetError, match=msg):
      robot.load_hand_eye(_write(tmp_path, f"bad{i}.json", bad))


@pytest.fixture
def menagerie():
  from jaxpick import sim
  try:
    sim.menagerie_path()
  except sim.ModelNotFoundError as e:
    pytest.skip(f"menagerie Panda not available: {e}")


def test_depth_png_round_trip_and_box_medians(tmp_path):
  depth = np.full((48, 64), 0.8)
  depth[10:30, 10:30] = 0.5           # a berry
  depth[16:18, 10:30] = 0.0           # holes (2 rows)
  depth[40:48, 40:64] = 5.0           # beyond the valid range
  p = robot.save_depth_png(tmp_path / "d.png", depth)
  raw = robot.load_depth_png(p)
  assert raw.dtype == np.uint16 and raw[20, 20] == 500 and raw[16, 15] == 0
  rec = robot.box_depths(raw, [[10, 10, 20, 20], [40, 40, 24, 8], [60, 0, 4, 4]])
  assert rec[0].ok and rec[0].depth == pytest.approx(0.5)
  assert rec[0].pixels == 100 and rec[0].zeros == 20 and rec[0].valid == 80  # central 10x10
  assert not rec[1].ok and rec[1].out_of_range == rec[1].pixels and np.isnan(rec[1].depth)
  assert rec[2].valid == 4 and not rec[2].ok  # fewer than min_valid = 5 pixels
  assert robot.box_depths(raw, [[60, 0, 4, 4]], min_valid=4)[0].depth == pytest.approx(0.8)
  intr = robot.Intrinsics(width=32, height=48, fx=50, fy=50, ppx=16, ppy=24)
  with pytest.raises(DatasetError, match="align the depth to the colour image"):
    robot.load_depth_png(p, intr)
  from PIL import Image
  Image.fromarray(np.zeros((4, 4, 3), np.uint8)).save(tmp_path / "rgb.png")
  with pytest.raises(DatasetError, match="16-bit single-channel"):
    robot.load_depth_png(tmp_path / "rgb.png")
  lst = _write(tmp_path, "l.json", [0.5, None, 0.7])
  np.testing.assert_equal(robot.load_depth_list(lst, 3), [0.5, np.nan, 0.7])
  with pytest.raises(DatasetError, match="expected 2 depths"):
    robot.load_depth_list(lst, 2)
  with pytest.raises(DatasetError, match="depth 1 must be a positive"):
    robot.load_depth_list(_write(tmp_path, "m.json", [0.5, -1]), 2)


def _det(image_id, cat, box, score):
  return {"image_id": image_id, "category_id": cat, "bbox": box, "score": score}


def test_coco_results_threshold_nms_and_categories(tmp_path):
  dets = [_det(3, 1, [100, 100, 30, 30], 0.9), _det(3, 1, [102, 101, 30, 30], 0.7),
          _det(3, 2, [101, 99, 31, 30], 0.8),   # the same berry as another class
          _det(3, 1, [300, 100, 30, 30], 0.3),  # below the threshold
          _det(3, 5, [400, 100, 30, 30], 0.99),  # a class to ignore
          _det(3, 2, [200, 300, 25, 25], 0.6), _det(4, 1, [0, 0, 10, 10], 0.9)]
  p = _write(tmp_path, "r.json", dets)
  d = robot.load_coco_results(p, width=640, height=480, image_id=3,
                              categories="1=ripe:neither,2=unripe,5=ignore")
  assert d.counts == {"read": 6, "ignored": 1, "below_threshold": 1, "suppressed": 2,
                      "kept": 2}
  np.testing.assert_allclose(d.boxes, [[100, 100, 30, 30], [200, 300, 25, 25]])
  assert list(d.ripe) == [True, False] and list(d.occlusion) == [3, -1]
  with pytest.raises(DatasetError, match="detections of 2 images"):
    robot.load_coco_results(p, width=640, height=480, categories="1=ripe,2=unripe,5=ignore")
  with pytest.raises(DatasetError, match=r"r.json: detection 4 \(image_id 3\): category_id 5"):
    robot.load_coco_results(p, width=640, height=480, image_id=3)
  bad = [dict(dets[0], score="high")]
  with pytest.raises(DatasetError, match="detection 0.*score must be a number"):
    robot.load_coco_results(_write(tmp_path, "s.json", bad), width=640, height=480)
  bad = [{k: v for k, v in dets[0].items() if k != "bbox"}]
  with pytest.raises(DatasetError, match="detection 0: missing key 'bbox'"):
    robot.load_coco_results(_write(tmp_path, "t.json", bad), width=640, height=480)
  bad = [dict(dets[0], bbox=[900, 10, 20, 20])]
  with pytest.raises(DatasetError, match="outside the 640 x 480 image"):
    robot.load_coco_results(_write(tmp_path, "u.json", bad), width=640, height=480)
  with pytest.raises(DatasetError, match="unknown class 'rip'"):
    robot.parse_category_map("1=rip")
  # ripe:auto: occlusion from overlap and depth order.
  auto = [_det(1, 0, [100, 100, 40, 40], 0.9), _det(1, 0, [110, 105, 40, 40], 0.9)]
  a = robot.load_coco_results(_write(tmp_path, "v.json", auto), width=640, height=480,
                              categories="0=ripe:auto", nms_iou=0.9)
  filled = robot.fill_occlusion(a, np.array([0.5, 0.6]))
  assert list(filled.occlusion) == [1, 0]  # the nearer one occludes the one behind


def test_via_detections(tmp_path):
  from jaxpick.data import Scene, scenes_to_via
  s = Scene("a.png", 640, 480, [[10, 10, 30, 30], [100, 10, 30, 30], [11, 11, 30, 30]],
            [True, False, True], [3, -1, 0], [0, 0, 0])
  p = _write(tmp_path, "via.json", scenes_to_via([s]))
  d = robot.load_via_detections(p, width=640, height=480)
  assert d.n == 2 and d.counts["suppressed"] == 1 and list(d.ripe) == [True, False]
  assert list(d.occlusion) == [3, -1]
  with pytest.raises(DatasetError, match="no image 'b.png'"):
    robot.load_via_detections(p, width=640, height=480, image="b.png")


boxes_st = st.lists(st.tuples(st.floats(0, 100), st.floats(0, 100), st.floats(1, 40),
                              st.floats(1, 40), st.floats(0, 1)), min_size=0, max_size=12)


@given(boxes_st, st.floats(0.1, 0.9))
def test_nms_invariants(rows, thr):
  b = np.array([r[:4] for r in rows]).reshape(-1, 4)
  s = np.array([r[4] for r in rows])
  keep = robot.nms(b, s, thr)
  iou = robot.box_iou(b, b)
  # Kept boxes do not overlap each other beyond the threshold ...
  k = np.asarray(keep)
  assert np.all(iou[np.ix_(k, k)][~np.eye(len(k), dtype=bool)] <= thr)
  # ... and every dropped box overlaps a kept one that scores at least as high.
  for i in set(range(len(b))) - set(keep.tolist()):
    assert np.any((iou[i, k] > thr) & (s[k] >= s[i]))
  # Highest score first.
  assert np.all(np.diff(s[k]) <= 0)


def test_joint_state_checks():
  from jaxpick import sim
  assert robot.check_joint_state(sim.HOME_Q).shape == (7,)
  with pytest.raises(ValueError, match="expected 7 joint angles"):
    robot.check_joint_state(np.zeros(6))
  q = np.array(sim.HOME_Q, np.float64)
  q[1] = np.degrees(q[1])
  with pytest.raises(ValueError, match="panda_joint2 .* outside its limits.*degrees"):
    robot.check_joint_state(q)


def test_detected_obstacles_are_the_other_measured_berries():
  def tgt(i, z, p, r=0.015):
    return robot.Target(detection=i, ripe=True, pixel=(0.0, 0.0), depth=z, radius=r,
                        camera_point=(0.0, 0.0, 0.0), base_point=p, depth_record=None)
  ts = [tgt(0, 0.5, (0.8, 0.0, 0.5)), tgt(1, float("nan"), (np.nan,) * 3),
        tgt(2, 0.6, (0.8, 0.1, 0.5), 0.02), tgt(3, 0.55, (0.8, -0.1, 0.5), 0.01)]
  plant = robot.detected_obstacles(ts, exclude=0)
  np.testing.assert_allclose(plant.berries, [[0.8, 0.1, 0.5], [0.8, -0.1, 0.5]])
  assert plant.berry_radius == pytest.approx(0.015) and len(plant.leaves) == 0
  assert robot.detected_obstacles(ts[:2], exclude=0) is None
