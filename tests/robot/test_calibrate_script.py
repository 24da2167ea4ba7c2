"""jaxpick-calibrate (scripts/calibrate_hand_eye.py) on a recorded-style pose file (joint angles,
O_T_EE, rvec)."""

import json

import jax.numpy as jnp
import numpy as np
import pytest

from jaxpick import calib, robot, sim
from jaxpick.data import DatasetError

from tests.helpers import load_script


def _script():
  return load_script("scripts/calibrate_hand_eye.py")


def test_calibration_script_recovers_the_camera_mount(tmp_path, capsys):
  try:
    sim.menagerie_path()
  except sim.ModelNotFoundError as e:
    pytest.skip(f"menagerie Panda not available: {e}")
  rng = np.random.default_rng(0)
  x = calib.make_transform(calib.so3_exp([0.02, -0.03, 0.05]), [0.05, 0.002, 0.04])
  y = calib.make_transform(calib.so3_exp([0.0, 1.6, 0.0]), [0.75, 0.0, 0.45])  # a board
  q = sim.HOME_Q + rng.uniform(-0.35, 0.35, (20, 7))
  lo, hi = sim.joint_limits()
  q = np.clip(q, lo + 0.01, hi - 0.01)
  h = np.asarray(sim.camera_pose(jnp.asarray(q, jnp.float32),
                                 sim.CameraParams(hand_T_cam=np.eye(4))), np.float64)
  poses = []
  for i in range(20):
    c = calib.invert_transform(x) @ calib.invert_transform(h[i]) @ y
    c = calib.make_transform(calib.so3_exp(rng.normal(0, 3e-4, 3)), rng.normal(0, 3e-4, 3)) @ c
    board = ({"cam_T_marker": c.tolist()} if i % 2 else
             {"rvec": calib.so3_log(c[:3, :3]).tolist(), "tvec": c[:3, 3].tolist()})
    if i % 3 == 0:  # franka_ros O_T_EE (column-major, panda_hand_tcp frame)
      ee = h[i] @ np.linalg.inv(robot.parent_T_hand("panda_hand_tcp"))
      robot_pose = {"O_T_EE": ee.T.reshape(-1).tolist()}
    else:
      robot_pose = {"q": q[i].tolist()}
    poses.append({**robot_pose, **board})
  f = tmp_path / "poses.json"
  f.write_text(json.dumps({"poses": poses}))
  hh, _ = robot.load_pose_pairs(f)
  np.testing.assert_allclose(hh, h, atol=2e-6)  # float32 forward kinematics
  out = tmp_path / "hand_eye.json"
  assert _script().main(["--poses", str(f), "--out", str(out)]) == 0
  assert "pose_residuals" in capsys.readouterr().out
  dt, dr = calib.transform_error(robot.load_hand_eye(out), x)
  assert dt < 1e-3 and dr < 1e-3, (dt, dr)
  saved = json.loads(out.read_text())
  assert saved["residuals"]["poses"] == 20 and saved["parent_frame"] == "panda_hand"
  bad = tmp_path / "bad.json"
  bad.write_text(json.dumps([{"q": [0.0] * 6, "rvec": [0, 0, 0], "tvec": [0, 0, 1]}]))
  with pytest.raises(DatasetError, match="bad.json: pose 0: q must be a finite"):
    robot.load_pose_pairs(bad)
  assert _script().main(["--poses", str(bad), "--out", str(out)]) == 1
  err = capsys.readouterr().err
  assert err.startswith("jaxpick-calibrate: error: ") and "pose 0" in err
  assert err.count("\n") == 1
  from jaxpick.cli import calibrate
  assert calibrate.main(["--poses", str(f), "--out", str(tmp_path / "h2.json"),
                         "--no-refine"]) == 0   # the console command jaxpick-calibrate
