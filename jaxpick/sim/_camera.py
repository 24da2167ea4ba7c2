"""The eye-in-hand camera: intrinsics, its pose from the joint angles, boxes to 3-D targets.

Frames: the camera frame is OpenCV's (x right, y down, z along the optical axis). The
hand-eye transform ``hand_T_cam`` (the source obtained it by hand-eye calibration) maps camera
coordinates to the Panda's ``hand`` body frame. The default (:data:`DEFAULT_HAND_T_CAM`)
mounts the camera 5 cm off the hand axis, looking along the hand's z (the approach
direction), with its image x along the hand's y (the fingers' opening direction) and its
image y along the hand's -x, so that the image is upright at the source's home pose; the
derived MJCF carries the same camera as ``eye_in_hand`` (MuJoCo cameras look along their -z
with y up, i.e. the OpenCV frame turned by 180 degrees about x).
"""

from __future__ import annotations

import dataclasses
import math

import jax
import jax.numpy as jnp
import numpy as np

from jaxpick.sim import _kinematics as K

DEFAULT_HAND_T_CAM = np.array([[0.0, -1.0, 0.0, 0.05], [1.0, 0.0, 0.0, 0.0],
                               [0.0, 0.0, 1.0, 0.04], [0.0, 0.0, 0.0, 1.0]])
"""The default camera mount, ``hand_T_cam``: 5 cm along the hand's x and 4 cm along its z,
optical axis the hand's z, image x the hand's y, image y the hand's -x. At the source's home
pose (:data:`jaxpick.sim.HOME_Q`, where its photographs were taken) the image is upright:
the world's down is within 1.4 degrees of the image's down, as in the source's 1280 x 720
photographs of hanging clusters (assumed: the real hand-eye transform is not published; of
the 3,233 real ripe-berry boxes, 62 % are taller than wide, as hanging berries seen upright
are). Until 2026-12-25 the image axes were the hand's x and y, which turned the image by
about 90 degrees at the home pose (image x ran up the plant; ``docs/pipeline.md``, "The
camera's roll")."""


@dataclasses.dataclass(frozen=True, eq=False)
class CameraParams:
  """Pinhole intrinsics (pixels) and the hand-eye transform.

  Defaults: a 1280 x 720 colour stream with fx = fy = 912 px (a RealSense D435-class camera,
  the source's images are 1280 x 720).

  Attributes:
    width, height: image size.
    fx, fy, cx, cy: focal lengths and principal point.
    hand_T_cam: (4, 4) camera pose in the ``hand`` body frame.
  """
  width: int = 1280
  height: int = 720
  fx: float = 912.0
  fy: float = 912.0
  cx: float = 640.0
  cy: float = 360.0
  hand_T_cam: np.ndarray = dataclasses.field(default_factory=lambda: DEFAULT_HAND_T_CAM.copy())

  def __post_init__(self):
    t = np.asarray(self.hand_T_cam, np.float64)
    if t.shape != (4, 4) or not np.allclose(t[3], [0, 0, 0, 1]):
      raise ValueError(f"CameraParams.hand_T_cam must be a (4, 4) rigid transform, got {t}")
    if not np.allclose(t[:3, :3] @ t[:3, :3].T, np.eye(3), atol=1e-6):
      raise ValueError("CameraParams.hand_T_cam: the rotation block is not orthonormal")
    object.__setattr__(self, "hand_T_cam", t)

  @property
  def fovy(self) -> float:
    """Vertical field of view, degrees (MuJoCo's ``camera/@fovy``)."""
    return math.degrees(2.0 * math.atan(0.5 * self.height / self.fy))

  @property
  def matrix(self) -> np.ndarray:
    """(3, 3) intrinsic matrix K."""
    return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])


def camera_pose(q: jax.Array, params: CameraParams = CameraParams()) -> jax.Array:
  """``base_T_cam`` (..., 4, 4) of the eye-in-hand camera for joint angles q (..., 7)."""
  chain = K.arm_chain()
  hand = chain.names.index("hand")

  def one(x):
    xpos, xmat = K.body_poses(x, chain)
    t = jnp.eye(4, dtype=x.dtype).at[:3, :3].set(xmat[hand]).at[:3, 3].set(xpos[hand])
    return t @ jnp.asarray(params.hand_T_cam, x.dtype)

  return K._batched(one, q)


def box_to_target(box, depth, cam_pose, params: CameraParams = CameraParams(), *,
                  radius: float = 0.0) -> jax.Array:
  """Maps a detected box and a depth to a target point in the robot base frame.

  The box centre (u, v) is back-projected along its ray to the depth, ``p_cam = (depth +
  radius) K^{-1} [u, v, 1]^T``, and moved to the base frame, ``p = base_T_cam p_cam``.

  Args:
    box: (..., 4) COCO ``[x, y, w, h]`` in pixels (x, y the top-left corner, y down).
    depth: (...,) depth of the box centre along the optical axis, m (e.g. the median of the
      depth image inside the box).
    cam_pose: (4, 4) or (..., 4, 4) ``base_T_cam`` (:func:`camera_pose` at the image's joint
      angles; the source's images are all taken from the home pose).
    params: intrinsics.
    radius: added to the depth (a depth camera sees the berry's surface; pass the berry radius
      to aim at its centre).

  Returns:
    (..., 3) points in the base frame, m.
  """
  box = jnp.asarray(box)
  dt = box.dtype if jnp.issubdtype(box.dtype, jnp.floating) else jnp.float32
  box = box.astype(dt)
  depth = jnp.asarray(depth, dt) + jnp.asarray(radius, dt)
  u = box[..., 0] + 0.5 * box[..., 2]
  v = box[..., 1] + 0.5 * box[..., 3]
  p_cam = jnp.stack([(u - params.cx) / params.fx * depth, (v - params.cy) / params.fy * depth,
                     depth], -1)
  t = jnp.asarray(cam_pose, dt)
  out = jnp.einsum("...ij,...j->...i", t[..., :3, :3], p_cam)
  return out + jnp.broadcast_to(t[..., :3, 3], out.shape)


def project(points, cam_pose, params: CameraParams = CameraParams()) -> tuple[jax.Array, jax.Array]:
  """Pixel coordinates (..., 2) and depth (...,) of base-frame points (the inverse map)."""
  p = jnp.asarray(points)
  t = jnp.asarray(cam_pose, p.dtype)
  rel = p - jnp.broadcast_to(t[..., :3, 3], p.shape)
  pc = jnp.einsum("...ji,...j->...i", t[..., :3, :3], rel)
  z = pc[..., 2]
  uv = jnp.stack([params.fx * pc[..., 0] / z + params.cx, params.fy * pc[..., 1] / z + params.cy],
                 -1)
  return uv, z
