"""Eye-in-hand camera: pose against MuJoCo's camera, back-projection round trip."""

import jax.numpy as jnp
import mujoco
import numpy as np
import pytest

from jaxpick import sim


def test_camera_pose_matches_mujoco_camera(menagerie):
  m = sim.load_model()
  d = mujoco.MjData(m)
  d.qpos[:] = sim.HOME_Q
  mujoco.mj_kinematics(m, d)
  mujoco.mj_camlight(m, d)
  t = np.asarray(sim.camera_pose(jnp.asarray(sim.HOME_Q, jnp.float32)))
  cam = d.cam("eye_in_hand")
  np.testing.assert_allclose(t[:3, 3], cam.xpos, atol=1e-5)
  # OpenCV frame = MuJoCo camera frame turned by 180 degrees about its x axis.
  np.testing.assert_allclose(t[:3, :3], cam.xmat.reshape(3, 3) @ np.diag([1.0, -1.0, -1.0]),
                             atol=1e-5)
  np.testing.assert_allclose(m.cam_fovy[0], sim.CameraParams().fovy, atol=0.01)


def test_the_default_camera_sees_the_plant_upright_from_the_home_pose():
  """At the source's home pose (where its photographs were taken) the world's down is the
  image's down within 2 degrees, and the image x axis is horizontal: a berry below another
  has the larger image y, as in the source's photographs."""
  t = np.asarray(sim.camera_pose(jnp.asarray(sim.HOME_Q, jnp.float32)), np.float64)
  down = np.array([0.0, 0.0, -1.0])
  u, v = t[:3, 0] @ down, t[:3, 1] @ down
  assert abs(np.degrees(np.arctan2(u, v))) < 2.0
  params = sim.CameraParams()
  ahead = t[:3, 3] + 0.4 * t[:3, 2]
  pts = np.stack([ahead, ahead + [0.0, 0.0, -0.05]])
  cam = np.linalg.inv(t) @ np.c_[pts, np.ones(2)].T
  y_img = params.fy * cam[1] / cam[2] + params.cy
  assert y_img[1] > y_img[0] + 50


def test_box_to_target_round_trip():
  params = sim.CameraParams()
  pose = sim.camera_pose(jnp.asarray(sim.HOME_Q, jnp.float32), params)
  pts = jnp.asarray(sim.make_cluster(0).berries, jnp.float32)
  uv, z = sim.project(pts, pose, params)
  assert bool(jnp.all(z > 0))
  box = jnp.concatenate([uv - 10.0, jnp.full_like(uv, 20.0)], -1)  # 20 px boxes centred on uv
  back = sim.box_to_target(box, z, pose, params)
  np.testing.assert_allclose(back, pts, atol=1e-5)
  # The radius moves the point further along the viewing ray.
  far = sim.box_to_target(box, z, pose, params, radius=0.015)
  ray = pts - pose[:3, 3][None]
  assert bool(jnp.all(jnp.sum((far - back) * ray, -1) > 0))


def test_principal_point_maps_onto_optical_axis():
  params = sim.CameraParams()
  pose = np.eye(4, dtype=np.float32)
  box = jnp.asarray([params.cx - 5, params.cy - 5, 10, 10], jnp.float32)
  np.testing.assert_allclose(sim.box_to_target(box, 0.5, pose, params), [0, 0, 0.5], atol=1e-6)


def test_bad_hand_eye_transform():
  with pytest.raises(ValueError, match="rigid transform"):
    sim.CameraParams(hand_T_cam=np.zeros((4, 4)))
  with pytest.raises(ValueError, match="orthonormal"):
    sim.CameraParams(hand_T_cam=np.diag([2.0, 1.0, 1.0, 1.0]))
