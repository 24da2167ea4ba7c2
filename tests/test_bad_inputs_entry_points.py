"""The bad-input corpus, continued (issue 28): the entry points added after
``tests/test_bad_inputs.py`` was written.

Sections: ``jaxpick-plan``'s inputs (RealSense intrinsics, hand-eye files, 16-bit depth PNGs,
per-box depth lists, COCO detector results, the joint state, and the command itself),
hand-eye calibration poses, outcome label files, the run configs of ``jaxpick-harvest`` /
``-promp`` / ``-demos`` / ``-train`` (``--config``, ``--set``), the d-PMP data set npz and
sequential checkpoints. As there, each case states a phrase its one-line message must hold
and the message names the file (or the option) and the item; no case may end in a raw
NumPy, JAX, MuJoCo or Orbax exception.
"""

from __future__ import annotations

import json
import math
import pathlib
import shutil

import numpy as np
import pytest

from jaxpick import calib, robot
from jaxpick.data import DatasetError
from test_bad_inputs import _cli, _copy, _one_line, _train_scenes


def _write(tmp_path, obj, name="f.json"):
  p = tmp_path / name
  if isinstance(obj, bytes):
    p.write_bytes(obj)
  else:
    p.write_text(obj if isinstance(obj, str) else json.dumps(obj))
  return p


class New:
  """An edit's result that replaces the whole document (``lambda d: New([d])``)."""

  def __init__(self, value):
    self.value = value


def _edit(base, edit):
  d = json.loads(json.dumps(base))
  out = edit(d)
  return out.value if isinstance(out, New) else d


# ------------------------------------------------------------------------------ intrinsics

INTR = {"width": 640, "height": 480, "fx": 600.0, "fy": 601.0, "ppx": 321.0, "ppy": 238.5,
        "model": "inverse_brown_conrady", "coeffs": [0.1, -0.05, 0.001, -0.002, 0.01]}

INTRINSICS_CASES = {
    "zero focal length": (lambda d: d.update(fx=0), "fx must be positive"),
    "negative fy": (lambda d: d.update(fy=-601.0), "fy must be positive"),
    "fx NaN": (lambda d: New('{"width": 640, "height": 480, "fx": NaN, "fy": 601, '
                   '"ppx": 321, "ppy": 238}'), "fx must be a finite number"),
    "fy Infinity": (lambda d: New('{"width": 640, "height": 480, "fx": 600, '
                        '"fy": Infinity, "ppx": 321, "ppy": 238}'), "fy must be a finite number"),
    "fx a string": (lambda d: d.update(fx="600"), "fx must be a finite number"),
    "fx a bool": (lambda d: d.update(fx=True), "fx must be a finite number"),
    "no width": (lambda d: d.pop("width"), "missing key 'width'"),
    "height zero": (lambda d: d.update(height=0), "height must be positive"),
    "principal point outside": (lambda d: d.update(ppy=-3.0), "principal point"),
    "coeffs with NaN": (lambda d: d.update(coeffs=[0.1, None, 0, 0, 0]), "coeffs must be"),
    "coeffs a dict": (lambda d: d.update(coeffs={"k1": 0.1}), "coeffs must be"),
    "depth scale zero": (lambda d: d.update(depth_scale=0), "depth_scale must be positive"),
    "depth scale in mm per unit": (lambda d: d.update(depth_scale=1.0),
                                   "depth_scale must be metres per depth unit"),
    "a list": (lambda d: New([d]), "expected a JSON object"),
    "fisheye model": (lambda d: d.update(model="ftheta"), "cannot be deprojected"),
}


@pytest.mark.parametrize("case", sorted(INTRINSICS_CASES))
def test_intrinsics(tmp_path, case):
  edit, needle = INTRINSICS_CASES[case]
  p = _write(tmp_path, _edit(INTR, edit), "intrinsics.json")
  with pytest.raises(DatasetError) as e:
    robot.load_intrinsics(p)
  _one_line(e, str(p), needle)


@pytest.mark.parametrize("raw", [b"", b'{"width": 640, "fx"', b"\xff\xfe\x00\x01"],
                         ids=["empty", "truncated", "binary"])
def test_intrinsics_unreadable(tmp_path, raw):
  p = _write(tmp_path, raw, "intrinsics.json")
  with pytest.raises(DatasetError) as e:
    robot.load_intrinsics(p)
  _one_line(e, str(p), "malformed JSON in the camera intrinsics file")


# ------------------------------------------------------------------------------- hand-eye

def _hand_eye():
  t = calib.make_transform(calib.so3_exp([0.1, -0.2, 0.3]), [0.05, 0.01, 0.04])
  return {"parent_frame": "panda_hand", "hand_T_cam": t.tolist()}


def _row(i, j, v):
  def edit(d):
    d["hand_T_cam"][i][j] = v
  return edit


HAND_EYE_CASES = {
    "a reflection": (lambda d: d.update(hand_T_cam=np.diag([1.0, 1, -1, 1]).tolist()),
                     "not a rotation matrix"),
    "a scaled rotation": (_row(0, 0, 1.5), "not a rotation matrix"),
    "NaN entry": (lambda d: New('{"hand_T_cam": [[NaN, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], '
                                '[0, 0, 0, 1]]}'), "hand_T_cam must be a finite (4, 4) array"),
    "3 x 4": (lambda d: d["hand_T_cam"].pop(), "got shape (3, 4)"),
    "ragged rows": (lambda d: d["hand_T_cam"][1].pop(), "hand_T_cam must be a (4, 4) array"),
    "strings": (_row(0, 3, "0.05"), "hand_T_cam must be a (4, 4) array"),
    "translation in millimetres": (_row(0, 3, 50.0), "must be in metres"),
    "last row": (_row(3, 0, 0.2), "last row must be [0, 0, 0, 1]"),
    "Euler angles in degrees for a rotation": (
        lambda d: New({"rotation": [90, 0, 45], "translation": [0.05, 0, 0.04]}),
        "rotation must be a finite (3, 3) array"),
    "quaternion of three": (lambda d: New({"quaternion": [1, 0, 0], "translation": [0, 0, 0.04]}),
                            "quaternion [w, x, y, z] must be a finite (4,) array"),
    "zero quaternion": (lambda d: New({"quaternion": [0, 0, 0, 0], "translation": [0, 0, 0.04]}),
                        "quaternion is zero"),
    "quaternion not of unit norm": (
        lambda d: New({"quaternion": [2, 0, 0, 0], "translation": [0, 0, 0.04]}),
        "not a unit quaternion"),
    "rotation without translation": (lambda d: New({"rotation": np.eye(3).tolist()}),
                                     "expected 'hand_T_cam'"),
    "unknown frame": (lambda d: d.update(parent_frame="panda_EE"), "unknown parent_frame"),
    "frame a list": (lambda d: d.update(parent_frame=["panda_hand"]), "unknown parent_frame"),
    "a list": (lambda d: New([d]), "expected a JSON object"),
}


@pytest.mark.parametrize("case", sorted(HAND_EYE_CASES))
def test_hand_eye_file(tmp_path, case):
  edit, needle = HAND_EYE_CASES[case]
  p = _write(tmp_path, _edit(_hand_eye(), edit), "hand_eye.json")
  with pytest.raises(DatasetError) as e:
    robot.load_hand_eye(p)
  _one_line(e, str(p), needle)


# ---------------------------------------------------------------------------------- depth

def _png(path, a, mode=None):
  from PIL import Image
  (Image.fromarray(a, mode) if mode else Image.fromarray(a)).save(path)
  return path


def _depth_ok(shape=(480, 640)):
  return np.full(shape, 600, np.uint16)


DEPTH_CASES = {
    "8-bit grey": (lambda p: _png(p, np.full((480, 640), 60, np.uint8)), "16-bit"),
    "RGB": (lambda p: _png(p, np.zeros((480, 640, 3), np.uint8)), "16-bit"),
    "metres in the PNG": (lambda p: _png(p, np.where(np.arange(640) % 2, 1, 0).astype(
        np.uint16)[None].repeat(480, 0)), "depth in metres"),
    "no depth at all": (lambda p: _png(p, np.zeros((480, 640), np.uint16)), "holds no depth"),
    "not aligned to colour": (lambda p: _png(p, _depth_ok((240, 320))),
                              "align the depth to the colour image"),
    "truncated": (lambda p: p.write_bytes(_png(p, _depth_ok()).read_bytes()[:200]),
                  "not a readable image"),
    "not an image": (lambda p: p.write_text("depth: 0.6 m"), "not a readable image"),
}


@pytest.mark.parametrize("case", sorted(DEPTH_CASES))
def test_depth_png(tmp_path, case):
  make, needle = DEPTH_CASES[case]
  p = tmp_path / "depth.png"
  make(p)
  intr = robot.Intrinsics(width=640, height=480, fx=600, fy=600, ppx=320, ppy=240)
  with pytest.raises(DatasetError) as e:
    robot.load_depth_png(p, intr)
  _one_line(e, str(p), needle)


DEPTH_LIST_CASES = {
    "negative": ([0.5, -0.4], "depth 1 must be a positive number of metres"),
    "zero": ([0.0, 0.4], "depth 0 must be a positive number of metres"),
    "millimetres": ([450, 520], "depth 0 is 450 m"),
    "a string": ([0.5, "0.4"], "depth 1 must be"),
    "one too few": ([0.5], "expected 2 depths"),
    "an object without depths": ({"z": [0.5, 0.4]}, "expected a list of depths"),
}


@pytest.mark.parametrize("case", sorted(DEPTH_LIST_CASES))
def test_depth_list(tmp_path, case):
  obj, needle = DEPTH_LIST_CASES[case]
  p = _write(tmp_path, obj, "depths.json")
  with pytest.raises(DatasetError) as e:
    robot.load_depth_list(p, 2)
  _one_line(e, str(p), needle)


def test_depth_list_nan(tmp_path):
  p = _write(tmp_path, "[0.5, NaN]", "depths.json")
  with pytest.raises(DatasetError) as e:
    robot.load_depth_list(p, 2)
  _one_line(e, str(p), "depth 1 must be")


# ---------------------------------------------------------------------- detector results

def _dets():
  return [{"image_id": 3, "category_id": 3, "bbox": [100, 100, 40, 40], "score": 0.9},
          {"image_id": 3, "category_id": 0, "bbox": [300, 120, 42, 40], "score": 0.8}]


def _det(i, **kw):
  def edit(d):
    d[i].update(kw)
  return edit


COCO_RESULT_CASES = {
    "no detections": (lambda d: New([]), "no detections"),
    "bbox NaN": (lambda d: New('[{"image_id": 3, "category_id": 3, "bbox": [1, 2, NaN, 4], '
                     '"score": 0.9}]'), "bbox[2] must be a finite number"),
    "bbox of five": (_det(0, bbox=[1, 2, 3, 4, 5]), "bbox must be [x, y, w, h]"),
    "negative box width": (_det(1, bbox=[300, 120, -42, 40]), "must be positive"),
    "bbox outside the image": (_det(0, bbox=[5000, 100, 40, 40]), "outside the 640 x 480"),
    "score above 1": (_det(0, score=1.5), "score must be a number in [0, 1]"),
    "score NaN": (lambda d: New('[{"image_id": 3, "category_id": 3, "bbox": [1, 2, 3, 4], '
                      '"score": NaN}]'), "score must be a number in [0, 1]"),
    "category id a string": (_det(0, category_id="3"), "category_id must be an integer"),
    "category not in the map": (_det(0, category_id=9), "category_id 9 is not in the category"),
    "image id a float": (_det(0, image_id=3.5), "image_id must be an integer or a string"),
    "no score": (lambda d: d[0].pop("score"), "detection 0: missing key 'score'"),
    "detection a list": (lambda d: New([d[0], [1, 2]]), "detection 1: expected a JSON object"),
    "a number": (lambda d: New(7), "expected a JSON list of detections"),
    "categories without names": (lambda d: New({"annotations": d, "categories": [{"id": 3}]}),
                                 "categories[0] needs 'id' and 'name'"),
    "two images, no id": (_det(1, image_id=4), "detections of 2 images"),
}


@pytest.mark.parametrize("case", sorted(COCO_RESULT_CASES))
def test_coco_results(tmp_path, case):
  edit, needle = COCO_RESULT_CASES[case]
  p = _write(tmp_path, _edit(_dets(), edit), "det.json")
  with pytest.raises(DatasetError) as e:
    robot.load_coco_results(p, width=640, height=480)
  _one_line(e, str(p), needle)


# ------------------------------------------------------------------------------ joint state

@pytest.mark.parametrize("text,needle", [
    ("0,-45,0,-135,0,90,45", "panda_joint2 = -45.0000 rad is outside its limits"),
    ("nan,0,0,-2,0,2,0.8", "panda_joint1 is not finite"),
    ("0,0,0,-2,0,2", "expected 7 joint angles"),
    ("0,zero,0,-2,0,2,0.8", "joint angles must be 7 numbers"),
], ids=["degrees", "NaN", "six", "a word"])
def test_joint_state(text, needle):
  from jaxpick.cli.plan import parse_joints
  from jaxpick.robot import check_joint_state
  with pytest.raises(ValueError) as e:
    check_joint_state(parse_joints(text))
  _one_line(e, needle)


# --------------------------------------------------------------------- the plan command

def _frame(tmp_path):
  """Valid plan inputs (no demonstrations: every case fails before they are read)."""
  files = {"camera": _write(tmp_path, INTR, "intrinsics.json"),
           "hand-eye": _write(tmp_path, _hand_eye(), "hand_eye.json"),
           "detections": _write(tmp_path, _dets(), "det.json"),
           "depth": robot.save_depth_png(tmp_path / "depth.png", np.full((480, 640), 0.6))}
  return files


PLAN_CASES = {
    "zero focal length": ("camera", lambda p: p.write_text(json.dumps({**INTR, "fx": 0})),
                          "fx must be positive"),
    "hand-eye not a rotation": (
        "hand-eye", lambda p: p.write_text(json.dumps(
            {"hand_T_cam": np.diag([1.0, 1, -1, 1]).tolist()})), "not a rotation matrix"),
    "hand-eye in millimetres": (
        "hand-eye", lambda p: p.write_text(json.dumps(
            {"hand_T_cam": calib.make_transform(np.eye(3), [50, 10, 40]).tolist()})),
        "must be in metres"),
    "no detections": ("detections", lambda p: p.write_text("[]"), "no detections"),
    "torn detections": ("detections", lambda p: p.write_text(p.read_text()[:40]),
                        "malformed JSON"),
    "depth in metres": ("depth", lambda p: _png(p, np.ones((480, 640), np.uint16)),
                        "depth in metres"),
    "depth 8-bit": ("depth", lambda p: _png(p, np.ones((480, 640), np.uint8)), "16-bit"),
}


@pytest.mark.parametrize("case", sorted(PLAN_CASES))
def test_plan_command(tmp_path, monkeypatch, capsys, case):
  """``jaxpick-plan`` refuses with a non-zero status and one line naming the file and the
  item (the status itself belongs to the command wrapper)."""
  which, spoil, needle = PLAN_CASES[case]
  files = _frame(tmp_path)
  spoil(files[which])
  monkeypatch.chdir(tmp_path)
  argv = [a for k, v in files.items() for a in (f"--{k}", str(v))]
  argv += ["--joints", "0,-0.7,0,-2.3,0,1.6,0.8", "--demos", str(tmp_path / "none.npz"),
           "--out", str(tmp_path / "out")]
  rc, err = _cli(capsys, "plan", argv)
  assert rc not in (0, None), err
  assert len(err) == 1, err
  assert err[0].startswith("jaxpick-plan: ") and str(files[which]) in err[0], err
  assert needle in err[0], err
  assert not (tmp_path / "out").exists()


# ---------------------------------------------------------------------- calibration poses

def _pose_pairs(n=6, seed=0, axes=None):
  """n consistent pose pairs: the hand rotated about several axes (``axes``: one axis)."""
  rng = np.random.default_rng(seed)
  x = calib.make_transform(calib.so3_exp([0.05, -0.1, 0.2]), [0.05, -0.01, 0.04])
  y = calib.make_transform(calib.so3_exp([0.0, 0.0, 0.3]), [0.6, 0.0, 0.1])
  out = []
  for i in range(n):
    w = (rng.uniform(-0.4, 0.4, 3) if axes is None else np.asarray(axes) * (0.2 + 0.15 * i))
    h = calib.make_transform(calib.so3_exp(w), [0.3, 0.0, 0.5] + rng.uniform(-0.1, 0.1, 3))
    c = calib.invert_transform(x) @ calib.invert_transform(h) @ y
    out.append({"base_T_hand": h.tolist(), "cam_T_marker": c.tolist()})
  return out


def _pose(i, key, value):
  def edit(d):
    d[i][key] = value
  return edit


def _same_poses(d):
  return New([d[0]] * 4)


POSE_CASES = {
    "no poses": (lambda d: New([]), "expected a non-empty list of poses"),
    "empty poses object": (lambda d: New({"poses": []}), "expected a non-empty list of poses"),
    "two poses": (lambda d: New(d[:2]), "need at least 3 pose pairs, got 2"),
    "all rotations about one axis": (lambda d: New(_pose_pairs(axes=[0, 0, 1])),
                                     "rotations are all about one axis"),
    "the same pose four times": (_same_poses, "the hand does not rotate between poses"),
    "translations only": (lambda d: New(_pose_pairs(axes=[0, 0, 0])),
                          "the hand does not rotate between poses"),
    "board pose not a rotation": (
        lambda d: d[2].update(cam_T_marker=np.diag([1.0, 1, -1, 1]).tolist()),
        "board pose[2]: the rotation block is not a rotation"),
    "robot pose NaN": (lambda d: d[1]["base_T_hand"][0].__setitem__(0, float("nan")),
                       "pose 1: base_T_hand must be a finite (4, 4) array"),
    "board 500 mm away in millimetres": (
        lambda d: d[0].update(cam_T_marker=calib.make_transform(np.eye(3),
                                                                [0, 0, 500.0]).tolist()),
        "pose 0: the board is 500 m from the camera"),
    "robot pose in millimetres": (
        lambda d: d[3].update(base_T_hand=calib.make_transform(np.eye(3),
                                                               [300.0, 0, 500]).tolist()),
        "pose 3: the hand is 583 m from the base"),
    "rvec in degrees": (lambda d: d[0].update(cam_T_marker=None, rvec=[0, 180.0, 0],
                                              tvec=[0, 0, 0.5]),
                        "pose 0: rvec has norm 180 rad"),
    "joint angles in degrees": (lambda d: d[1].update(base_T_hand=None,
                                                      q=[0, -45, 0, -135, 0, 90, 45]),
                                "pose 1: q: panda_joint2 = -45.0000 rad is outside"),
    "six joint angles": (lambda d: d[1].update(base_T_hand=None, q=[0] * 6),
                         "pose 1: q must be a finite (7,) array"),
    "O_T_EE of twelve": (lambda d: d[0].update(base_T_hand=None, O_T_EE=[0.0] * 12),
                         "pose 0: O_T_EE must be a finite (16,) array"),
    "no board": (lambda d: d[0].pop("cam_T_marker"), "pose 0: needs the board pose"),
    "no robot": (lambda d: d[4].pop("base_T_hand"), "pose 4: needs the robot pose"),
    "pose a number": (lambda d: New(d[:3] + [5]), "pose 3: expected a JSON object"),
}


def _drop_nulls(d):
  if isinstance(d, list):
    for p in d:
      if isinstance(p, dict):
        for k in [k for k, v in p.items() if v is None]:
          p.pop(k)
  return d


@pytest.mark.parametrize("case", sorted(POSE_CASES))
def test_calibration_poses(tmp_path, case):
  edit, needle = POSE_CASES[case]
  p = _write(tmp_path, _drop_nulls(_edit(_pose_pairs(), edit)), "poses.json")
  with pytest.raises(DatasetError) as e:
    robot.load_pose_pairs(p)
  _one_line(e, str(p), needle)


def test_calibration_poses_valid_and_truncated(tmp_path):
  good = _write(tmp_path, _pose_pairs(), "poses.json")
  h, c = robot.load_pose_pairs(good)
  assert h.shape == c.shape == (6, 4, 4)
  torn = _write(tmp_path, good.read_text()[:300], "torn.json")
  with pytest.raises(DatasetError) as e:
    robot.load_pose_pairs(torn)
  _one_line(e, str(torn), "malformed JSON in the calibration poses file")


@pytest.mark.parametrize("kw,needle", [
    ({"sigma_rot": 0.0}, "sigma_trans and sigma_rot must be positive"),
    ({"sigma_trans": math.nan}, "sigma_trans and sigma_rot must be positive"),
], ids=["zero sigma", "NaN sigma"])
def test_calibration_options(tmp_path, kw, needle):
  h, c = robot.load_pose_pairs(_write(tmp_path, _pose_pairs(), "poses.json"))
  with pytest.raises(ValueError) as e:
    calib.calibrate_hand_eye(h, c, **kw)
  _one_line(e, needle)


# --------------------------------------------------------------------------- outcome labels

def _record(plant=12000):
  scene = {"width": 1280, "height": 720,
           "boxes": [[492.3, 259.2, 47.5, 47.5], [438.0, 322.3, 46.0, 46.0],
                     [611.8, 369.5, 44.9, 44.9]],
           "ripe": [1, 0, 1], "occlusion": [0, -1, 3], "depth": [0.575, 0.595, 0.61]}
  cand = {"det": 0, "berry": 0, "clean": 1.0, "picked": 1.0, "ripe_harmed": 0.0,
          "disturbance": 0.01, "feasible": 1.0}
  return {"version": 1, "plant": plant, "steps": [
      {"t": 0, "scene": scene, "berry_index": [0, 1, 2],
       "candidates": [cand, {**cand, "det": 2, "clean": 0.0}], "chosen": 0}]}


def _step(d):
  return d["steps"][0]


def _cand(d, i=0):
  return d["steps"][0]["candidates"][i]


OUTCOME_CASES = {
    "record a list": (lambda d: New([d]), "expected a JSON object"),
    "no version": (lambda d: d.pop("version"), "record version None, expected 1"),
    "version 2": (lambda d: d.update(version=2), "record version 2, expected 1"),
    "no plant": (lambda d: d.pop("plant"), "missing key 'plant'"),
    "plant a word": (lambda d: d.update(plant="twelve"), "plant must be an integer"),
    "plant fractional": (lambda d: d.update(plant=12.5), "plant must be an integer"),
    "no steps": (lambda d: d.pop("steps"), "missing key 'steps'"),
    "steps an object": (lambda d: d.update(steps={}), "steps must be a list"),
    "step without a scene": (lambda d: _step(d).pop("scene"), "step 0: missing key 'scene'"),
    "boxes of three numbers": (lambda d: _step(d)["scene"].update(boxes=[[1, 2, 3]] * 3),
                               "step 0: scene: boxes must have shape (n, 4)"),
    "ripe too short": (lambda d: _step(d)["scene"].update(ripe=[1, 0]), "one value per box"),
    "depth negative": (lambda d: _step(d)["scene"]["depth"].__setitem__(1, -0.6),
                       "step 0: scene: depth must be positive metres"),
    "depth in millimetres": (lambda d: _step(d)["scene"].update(depth=[575, 595, 610]),
                             "step 0: scene: depth must be positive metres"),
    "candidate of a missing berry": (lambda d: _cand(d).update(det=7),
                                     "candidate 0: det 7 is not a berry of the scene"),
    "candidate an unripe berry": (lambda d: _cand(d).update(det=1),
                                  "candidate 0: det 1 is not a ripe berry"),
    "clean a word": (lambda d: _cand(d).update(clean="yes"), "candidate 0: clean must be a "
                                                             "number"),
    "clean above one": (lambda d: _cand(d, 1).update(clean=2.0),
                        "candidate 1: clean must be in [0, 1]"),
    "no ripe_harmed": (lambda d: _cand(d).pop("ripe_harmed"),
                       "candidate 0: missing key 'ripe_harmed'"),
    "negative disturbance": (lambda d: _cand(d).update(disturbance=-1.0),
                             "candidate 0: disturbance must be >= 0"),
    "candidate twice": (lambda d: _step(d)["candidates"].append(_cand(d)),
                        "candidate 2: det 0 is listed twice"),
}


@pytest.mark.parametrize("case", sorted(OUTCOME_CASES))
def test_outcome_label_file(tmp_path, case):
  from jaxpick.data.outcomes import load_outcomes
  edit, needle = OUTCOME_CASES[case]
  good = json.dumps(_record(12000))
  bad = json.dumps(_edit(_record(12001), edit))
  p = _write(tmp_path, good + "\n" + bad + "\n" + good.replace("12000", "12002") + "\n",
             "outcomes_0of1.jsonl")
  with pytest.raises(DatasetError) as e:
    load_outcomes(tmp_path)
  _one_line(e, str(p), "line 2", needle)


def test_outcome_label_file_nan_clean(tmp_path):
  from jaxpick.data.outcomes import load_outcomes
  text = json.dumps(_record()).replace('"clean": 0.0', '"clean": NaN')
  p = _write(tmp_path, text + "\n", "outcomes_0of1.jsonl")
  with pytest.raises(DatasetError) as e:
    load_outcomes(tmp_path)
  _one_line(e, str(p), "line 1", "candidate 1: clean must be finite")


@pytest.mark.parametrize("files,needle", [
    ({}, "no outcomes*.jsonl"),
    ({"outcomes_0of1.jsonl": ""}, "hold no outcome records"),
    ({"outcomes_0of1.jsonl": '{"version": 1, "plant": 3, "ste\n' + json.dumps(_record())},
     "line 1 is not JSON"),
], ids=["no files", "empty file", "torn middle line"])
def test_outcome_label_folder(tmp_path, files, needle):
  from jaxpick.data.outcomes import load_outcomes
  for name, text in files.items():
    _write(tmp_path, text, name)
  with pytest.raises(DatasetError) as e:
    load_outcomes(tmp_path)
  _one_line(e, str(tmp_path), needle)


def test_valid_outcome_records_load_and_a_torn_tail_is_dropped(tmp_path):
  from jaxpick.data.outcomes import load_outcomes
  _write(tmp_path, json.dumps(_record(5)) + "\n" + json.dumps(_record(4)) + "\n"
         + '{"version": 1, "pla', "outcomes_0of1.jsonl")
  assert [r["plant"] for r in load_outcomes(tmp_path)] == [4, 5]


# ------------------------------------------------------------------------------ run configs

RUN_CONFIG_CASES = [
    ("harvest", ["--set", "samples=0"], "--set: samples=0: must be >= 1"),
    ("harvest", ["--set", "sampels=4"], "unknown config key 'sampels' (did you mean 'samples'?)"),
    ("harvest", ["--set", "samples"], "--set samples: expected KEY=VALUE"),
    ("harvest", ["--set", "samples=[1, 2]"], "samples=[1, 2]: must be a single value"),
    ("harvest", ["--set", "samples=null"], "samples=null: must not be null"),
    ("harvest", ["--set", "samples=true"], "samples=true: must be a number, not true or false"),
    ("harvest", ["--set", 'modes="pick_one"'], 'modes="pick_one": must be a non-empty list'),
    ("harvest", ["--set", "modes=[]"], "modes=[]: must be a non-empty list"),
    ("harvest", ["--set", 'modes=["pick_some"]'], "must be one of"),
    ("harvest", ["--set", "pixel_noise=NaN"], "pixel_noise=NaN: expected a finite number"),
    ("harvest", ["--set", "pixel_noise=-Infinity"], "expected a finite number"),
    ("harvest", ["--set", "pixel_noise=-1"], "pixel_noise=-1: must be >= 0.0"),
    ("promp", ["--set", "samples=-1"], "--set: samples=-1: must be >= 1"),
    ("promp", ["--set", "seed=1.5"], "seed=1.5: expected an integer"),
    ("promp", ["--set", "seed=1e400"], "seed=Infinity"),
    ("demos", ["--set", "per_target=0"], "per_target=0: must be >= 1"),
    ("demos", ["--set", "t_min=400"], "--t-min <= --t-max"),
    ("demos", ["--set", "colour=red"], "unknown config key 'colour'"),
    ("train", ["--set", "hidden=1e5"], "hidden=100000.0: must be an integer in [1, 4096]"),
    ("train", ["--set", "epochs=10000000"], "epochs=10000000: must be an integer in [1,"),
    ("train", ["--set", 'features=[1, 2]'], "features=[1, 2]"),
]


@pytest.mark.parametrize("module,argv,needle", RUN_CONFIG_CASES,
                         ids=[f"{m} {' '.join(a)}" for m, a, _ in RUN_CONFIG_CASES])
def test_run_config_set(tmp_path, monkeypatch, capsys, module, argv, needle):
  monkeypatch.chdir(tmp_path)
  rc, err = _cli(capsys, module, argv + ["--out" if module != "train" else "--workdir",
                                         str(tmp_path / "o")])
  assert rc not in (0, None), err
  assert len(err) == 1, err
  assert err[0].startswith(f"jaxpick-{module}: error: ") and needle in err[0], err


CONFIG_FILE_CASES = {
    "truncated": ('{"samples": 4, "mod', "cannot read config"),
    "empty": ("", "cannot read config"),
    "a list": ("[4]", "holds one JSON object, got list"),
    "unknown key": ('{"sampels": 4}', "unknown config key 'sampels'"),
    "wrong type": ('{"samples": "many"}', 'samples="many": expected an integer'),
    "NaN": ('{"pixel_noise": NaN}', "pixel_noise=NaN: expected a finite number"),
    "nested object": ('{"samples": {"n": 4}}', "must be a single value"),
}


@pytest.mark.parametrize("module", ["harvest", "promp"])
@pytest.mark.parametrize("case", sorted(CONFIG_FILE_CASES))
def test_run_config_file(tmp_path, monkeypatch, capsys, module, case):
  text, needle = CONFIG_FILE_CASES[case]
  if module == "promp" and "pixel_noise" in text:   # promp has no pixel noise: its samples
    text, needle = '{"samples": NaN}', "samples=NaN: expected an integer"
  p = _write(tmp_path, text, "run.json")
  monkeypatch.chdir(tmp_path)
  rc, err = _cli(capsys, module, ["--config", str(p), "--out", str(tmp_path / "o")])
  assert rc not in (0, None), err
  assert len(err) == 1, err
  assert str(p) in err[0] and needle in err[0], err


@pytest.mark.parametrize("text,needle", [
    ('{"learning_rate": NaN}', "learning_rate=NaN: must be a number"),
    ('{"epochs": null}', "epochs=null: must be an integer"),
    ('{"features": {"box": 1}}', "features="),
    ("", "cannot read config"),
], ids=["NaN", "null", "object", "empty"])
def test_train_config_file(tmp_path, monkeypatch, capsys, text, needle):
  p = _write(tmp_path, text, "train.json")
  monkeypatch.chdir(tmp_path)
  rc, err = _cli(capsys, "train", ["--config", str(p), "--workdir", str(tmp_path / "o")])
  assert rc == 1, err
  assert len(err) == 1 and str(p) in err[0] and needle in err[0], err


def test_a_config_folder_is_not_a_config_file(tmp_path, monkeypatch, capsys):
  monkeypatch.chdir(tmp_path)
  rc, err = _cli(capsys, "harvest", ["--config", str(tmp_path), "--out", str(tmp_path / "o")])
  assert rc not in (0, None) and len(err) == 1 and "config file not found" in err[0], err


# --------------------------------------------------------------------- d-PMP data set npz

def _dpmp():
  from tests.dpmp.test_image import _dataset
  return _dataset()


def _set(key, fn):
  def edit(d):
    d[key] = fn(np.array(d[key]))
  return edit


def _put(key, idx, value):
  def edit(d):
    a = np.array(d[key])
    a[idx] = value
    d[key] = a
  return edit


DPMP_CASES = {
    "no box": (lambda d: d.pop("box"), "missing keys ['box']"),
    "images as float": (_set("image", lambda a: a.astype(np.float32)), "'image' must be"),
    "depth NaN": (_put("depth", (1, 2, 3), np.nan), "'depth' item 1 is not finite"),
    "depth negative": (_put("depth", (0, 1, 1), -0.5), "'depth' item 0 is negative"),
    "zero focal length": (_put("intrinsics", (0, 0), 0.0), "'intrinsics' must be a camera"),
    "intrinsics NaN": (_put("intrinsics", (1, 2), np.nan), "'intrinsics' must be a camera"),
    "camera pose not a rotation": (_put("cam_pose", (1, 0, 0), 2.0),
                                   "'cam_pose'[1] is not a rigid transform"),
    "goal NaN": (_put("target_goal", (2, 1), np.nan), "'target_goal' item 2 is not finite"),
    "demo NaN": (_put("demo_q", (4, 3, 2), np.inf), "'demo_q' item 4 is not finite"),
    "demo length past the array": (_put("demo_length", 3, 99),
                                   "'demo_length'[3] = 99 is not in [2, 20]"),
    "covariance not PSD": (_put("promp_cov", (0, 0, 0), -5.0),
                           "'promp_cov'[0] is not positive semi-definite"),
    "target out of range": (_put("sample_target", 0, 99), "'sample_target'[0] = 99"),
    "box shape": (_set("box", lambda a: a[:, :3]), "'box' must be"),
    "format version a word": (lambda d: d.update(format_version=np.array("one")),
                              "format_version must be an integer"),
}


@pytest.mark.parametrize("case", sorted(DPMP_CASES))
def test_dpmp_dataset(tmp_path, case):
  from jaxpick.dpmp import image_dataset
  edit, needle = DPMP_CASES[case]
  d = _dpmp()
  edit(d)
  p = tmp_path / "views.npz"
  np.savez(p, **d)
  with pytest.raises(DatasetError) as e:
    image_dataset.load_dataset(p)
  _one_line(e, str(p), needle)


@pytest.mark.parametrize("how,needle", [
    ("truncated", "not a readable .npz file"), ("text", "not a readable .npz file"),
    ("pickled", "not a readable .npz file"),
], ids=["truncated", "text", "pickled objects"])
def test_dpmp_dataset_unreadable(tmp_path, how, needle):
  from jaxpick.dpmp import image_dataset
  p = tmp_path / "views.npz"
  if how == "truncated":
    image_dataset.save_dataset(p, _dpmp())
    p.write_bytes(p.read_bytes()[:1000])
  elif how == "text":
    p.write_text("images go here")
  else:
    np.savez(p, **{**_dpmp(), "box": np.array([{"x": 1}], dtype=object)})
  with pytest.raises(DatasetError) as e:
    image_dataset.load_dataset(p)
  _one_line(e, str(p), needle)


# ------------------------------------------------------------------ sequential checkpoints

@pytest.fixture(scope="module")
def seq_run(tmp_path_factory):
  from jaxpick.train import load_config, train_sequential_run
  scenes = _train_scenes(12)
  wd = tmp_path_factory.mktemp("seq") / "run"
  train_sequential_run(load_config("tiny_sequential.json", ["epochs=1"]), wd,
                       train_scenes=scenes, val_scenes=[])
  return wd


def _config_edit(key, value):
  def edit(wd):
    for p in (wd / "config.json", wd / "checkpoints" / "config.json"):
      d = json.loads(p.read_text())
      d[key] = value
      p.write_text(json.dumps(d))
  return edit


def _delete(pattern):
  def edit(wd):
    hits = list((wd / "checkpoints" / "best").glob(pattern))
    assert hits, pattern
    for h in hits:
      shutil.rmtree(h) if h.is_dir() else h.unlink()
  return edit


def _truncate(wd):
  files = [p for p in (wd / "checkpoints" / "best").rglob("*")
           if p.is_file() and "state" in p.parts and p.stat().st_size > 16]
  assert files
  for p in files:
    p.write_bytes(p.read_bytes()[: p.stat().st_size // 3])


SEQ_CASES = {
    "another model (hidden 8)": (_config_edit("hidden", 8),
                                 "does not match the model of the saved config"),
    "another model (three members)": (_config_edit("members", 3),
                                      "does not match the model of the saved config"),
    "a static run's config": (_config_edit("sequential", False),
                              "not a sequential scheduler run"),
    "an unknown key in its config": (_config_edit("outcome_head", True),
                                     "unknown config key 'outcome_head'"),
    "its config a list": (lambda wd: [p.write_text("[1]") for p in (
        wd / "config.json", wd / "checkpoints" / "config.json")], "holds one JSON object"),
    "the best checkpoint deleted": (_delete("*"), "no checkpoint to restore"),
    "its state deleted": (_delete("*/state"), "cannot restore the checkpoint"),
    "its record deleted": (_delete("*/meta"), "cannot restore the checkpoint"),
    "truncated files": (_truncate, "cannot restore the checkpoint"),
    "no config": (lambda wd: [p.unlink() for p in (wd / "config.json",
                                                   wd / "checkpoints" / "config.json")],
                  "no config.json found"),
}


@pytest.mark.xdist_group("seq_run")   # the module fixture, built once
@pytest.mark.parametrize("case", sorted(SEQ_CASES))
def test_sequential_checkpoint(seq_run, tmp_path, case):
  from jaxpick.train import CheckpointError, ConfigError, restore_sequential
  edit, needle = SEQ_CASES[case]
  wd = _copy(seq_run, tmp_path)
  edit(wd)
  with pytest.raises((CheckpointError, ConfigError)) as e:
    restore_sequential(wd)
  _one_line(e, str(wd), needle)


@pytest.mark.xdist_group("seq_run")   # the module fixture, built once
def test_sequential_checkpoint_through_evaluate(seq_run, tmp_path, monkeypatch, capsys):
  """A command that reads a run (``jaxpick-eval --checkpoint``) says it in one line."""
  from jaxpick.data import Scene, save_coco
  wd = _copy(seq_run, tmp_path)
  _config_edit("hidden", 8)(wd)
  data = tmp_path / "val.json"
  save_coco([Scene(file_name="a.png", width=1280, height=720,
                   boxes=[[10, 10, 50, 50], [200, 10, 40, 40]], ripe=[True, True],
                   occlusion=[0, 3], order=[1, 2])], data)
  monkeypatch.chdir(tmp_path)
  rc, err = _cli(capsys, "evaluate", ["--checkpoint", str(wd), "--data", str(data),
                                      "--out", str(tmp_path / "o")])
  assert rc == 1 and len(err) == 1, err
  assert str(wd) in err[0] and "does not match the model" in err[0], err
