"""Offscreen renders of the eye-in-hand camera: RGB and depth images of a simulated plant.

MuJoCo renders the derived arm with the plant (:func:`jaxpick.sim.scene_xml`) from its
``eye_in_hand`` camera, which is the camera of :class:`jaxpick.sim.CameraParams` (same
hand-eye transform; MuJoCo's camera looks along its -z with y up, OpenCV's along +z with y
down). MuJoCo cameras have square pixels and the principal point at the image centre, so the
intrinsics must have ``fx == fy`` and ``(cx, cy)`` at the centre; :data:`RENDER_CAMERA` is the
pipeline's 1280 x 720 camera scaled to 256 x 144 (same field of view).

Offscreen rendering needs an OpenGL context without a display: ``MUJOCO_GL=egl`` (Mesa's EGL,
Debian ``libegl1``; works on the CPU machines and on GPUs) or ``MUJOCO_GL=osmesa`` (Debian
``libosmesa6``). Set it before ``mujoco`` is first imported. :class:`RenderError` says so when
no context can be made.
"""

from __future__ import annotations

import copy
import dataclasses
import math
import os

import numpy as np

from jaxpick.sim import _model, _scene
from jaxpick.sim._camera import CameraParams

RENDER_CAMERA = CameraParams(width=256, height=144, fx=182.4, fy=182.4, cx=128.0, cy=72.0)
"""The pipeline's camera (:class:`CameraParams` defaults) scaled by 1/5: 256 x 144 pixels."""
MAX_DEPTH = 3.0
"""Depth (m) written where nothing is in front of the camera (the sky) and the clip of it."""


class RenderError(OSError):
  """MuJoCo could not make an offscreen OpenGL context; the message says how to get one.
  (An ``OSError``: what is missing is part of the system, and the jaxpick commands report it
  in one line.)"""


def scaled_camera(width: int, height: int, base: CameraParams = CameraParams()) -> CameraParams:
  """``base`` resized to ``width`` x ``height`` with the same field of view (square pixels).

  Raises:
    ValueError: a size whose aspect ratio differs from ``base``'s.
  """
  if width < 8 or height < 8 or abs(width / height - base.width / base.height) > 1e-6:
    raise ValueError(f"scaled_camera: {width} x {height} must keep the aspect ratio of "
                     f"{base.width} x {base.height}")
  s = width / base.width
  return dataclasses.replace(base, width=width, height=height, fx=base.fx * s, fy=base.fy * s,
                             cx=base.cx * s, cy=base.cy * s)


def _check_camera(camera: CameraParams) -> None:
  if (not math.isclose(camera.fx, camera.fy, rel_tol=1e-6)
      or not math.isclose(camera.cx, camera.width / 2, abs_tol=0.5)
      or not math.isclose(camera.cy, camera.height / 2, abs_tol=0.5)):
    raise ValueError(f"render_views: MuJoCo renders square pixels with a centred principal "
                     f"point; got fx={camera.fx}, fy={camera.fy}, cx={camera.cx}, "
                     f"cy={camera.cy} for {camera.width} x {camera.height}")
  if not np.allclose(camera.hand_T_cam, CameraParams().hand_T_cam):
    raise ValueError("render_views: the MJCF's eye_in_hand camera has the default hand-eye "
                     "transform; render with CameraParams().hand_T_cam")


def _renderer(model, height, width):
  import mujoco
  try:
    return mujoco.Renderer(model, height, width)
  except Exception as e:  # mujoco raises a bare Exception / RuntimeError / FatalError
    gl = os.environ.get("MUJOCO_GL", "<unset>")
    raise RenderError(
        f"jaxpick.sim.render_views: MuJoCo could not make an offscreen OpenGL context "
        f"(MUJOCO_GL={gl}: {type(e).__name__}: {e}). Set MUJOCO_GL=egl before starting Python "
        "(needs Mesa's EGL, Debian libegl1) or MUJOCO_GL=osmesa (Debian libosmesa6)") from e


def render_views(plant: _scene.PlantScene | None, q_views,
                 camera: CameraParams = RENDER_CAMERA) -> tuple[np.ndarray, np.ndarray]:
  """RGB and depth images of the eye-in-hand camera at each joint configuration.

  Args:
    plant: the plant in front of the robot (None: the arm and the floor only).
    q_views: (V, 7) or (7,) joint angles of the views (e.g.
      :func:`jaxpick.pipeline.view_configuration`).
    camera: intrinsics (square pixels, centred principal point, the default hand-eye
      transform); the image size is ``camera.width`` x ``camera.height``.

  Returns:
    ``rgb`` (V, H, W, 3) uint8 and ``depth`` (V, H, W) float32, the distance along the
    optical axis in metres (clipped to :data:`MAX_DEPTH`, which also marks "nothing there").

  Raises:
    RenderError: no offscreen OpenGL context (see the module docstring).
    ValueError: bad joint angles or intrinsics MuJoCo cannot render.
  """
  import mujoco
  _check_camera(camera)
  q = np.asarray(q_views, np.float64)
  single = q.ndim == 1
  q = q.reshape(-1, 7) if q.size and q.shape[-1] == 7 else q
  if q.ndim != 2 or q.shape[1] != 7 or not np.all(np.isfinite(q)):
    raise ValueError(f"render_views: q_views must be finite (V, 7) joint angles, got shape "
                     f"{np.shape(q_views)}")
  model = copy.copy(_model.load_model(_scene.scene_xml(plant)))
  model.cam_fovy[model.camera("eye_in_hand").id] = camera.fovy
  model.vis.map.zfar = 10.0  # metres x extent: far enough for the sky, fine depth resolution
  data = mujoco.MjData(model)
  rgb = np.zeros((len(q), camera.height, camera.width, 3), np.uint8)
  depth = np.zeros((len(q), camera.height, camera.width), np.float32)
  r = _renderer(model, camera.height, camera.width)
  try:
    for i, qi in enumerate(q):
      data.qpos[:7] = qi
      mujoco.mj_forward(model, data)
      r.disable_depth_rendering()
      r.update_scene(data, camera="eye_in_hand")
      rgb[i] = r.render()
      r.enable_depth_rendering()
      r.update_scene(data, camera="eye_in_hand")
      depth[i] = np.minimum(r.render(), MAX_DEPTH)
  finally:
    r.close()
  return (rgb[0], depth[0]) if single else (rgb, depth)
