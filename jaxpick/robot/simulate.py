"""A recorded-style camera frame of a simulated plant, written as a real harvester would.

:func:`write_simulated_frame` renders the eye-in-hand camera's colour image and depth with
MuJoCo's offscreen renderer (``MUJOCO_GL=egl`` works without a display) and writes what a
RealSense + detector pipeline leaves on disk: ``color.png``, ``depth.png`` (16-bit, mm, 0
where nothing is within range, as the camera reports holes), ``intrinsics.json`` (RealSense
layout), ``hand_eye.json``, ``detections.json`` (COCO results: the projected berries as boxes,
with a duplicate detection and a low-score false positive so that NMS and the threshold have
work) and ``joints.json``. The ground truth goes to ``truth.json``.

Used by the tests of ``jaxpick-plan`` and by ``docs/robot.md``; imported on its own.
"""

from __future__ import annotations

import json
import math
import os
import pathlib

import numpy as np

from jaxpick import pipeline, sim
from jaxpick.robot._camera import Intrinsics, save_depth_png, save_hand_eye, save_intrinsics

UNRIPE_CATEGORY = 4
CATEGORIES = "0=ripe:occluded,1=ripe:occluding,2=ripe:occluded/occluding,3=ripe:neither,4=unripe"
MAX_RANGE = 3.0  # m: farther rendered depths are written as holes (0)


class RenderingUnavailable(RuntimeError):
  """MuJoCo could not create an offscreen OpenGL context."""


_RENDER_SCRIPT = r"""
import sys, numpy as np, mujoco
xml, npz, width, height = sys.argv[1], sys.argv[2], int(sys.argv[3]), int(sys.argv[4])
m = mujoco.MjModel.from_xml_path(xml)
m.vis.global_.offwidth = max(m.vis.global_.offwidth, width)
m.vis.global_.offheight = max(m.vis.global_.offheight, height)
d = mujoco.MjData(m)
d.qpos[:7] = np.load(npz)["q"]
mujoco.mj_forward(m, d)
r = mujoco.Renderer(m, height, width)
r.update_scene(d, camera="eye_in_hand")
rgb = r.render().copy()
r.enable_depth_rendering()
r.update_scene(d, camera="eye_in_hand")
depth = r.render().copy()
r.close()
np.savez(npz, q=np.load(npz)["q"], rgb=rgb, depth=depth)
"""


def render(plant: sim.PlantScene, q, *, width: int, height: int):
  """Colour (H, W, 3) uint8 and z-depth (H, W) float32 m from the ``eye_in_hand`` camera.

  MuJoCo picks its OpenGL backend when it is first imported, so the rendering runs in a
  fresh interpreter with ``MUJOCO_GL`` (default ``egl``: offscreen, no display needed).

  Raises:
    RenderingUnavailable: no OpenGL context could be made (the message has MuJoCo's error).
  """
  import subprocess
  import sys
  import tempfile
  xml = sim.arm_xml(scene_xml=sim.scene_xml(plant))
  env = dict(os.environ)
  env.setdefault("MUJOCO_GL", "egl")
  if env["MUJOCO_GL"] == "egl":
    env.setdefault("PYOPENGL_PLATFORM", "egl")
  with tempfile.TemporaryDirectory() as tmp:
    xml_path, npz = os.path.join(tmp, "scene.xml"), os.path.join(tmp, "frame.npz")
    with open(xml_path, "w") as f:
      f.write(xml)
    np.savez(npz, q=np.asarray(q, np.float64))
    proc = subprocess.run([sys.executable, "-c", _RENDER_SCRIPT, xml_path, npz, str(width),
                           str(height)], env=env, capture_output=True, text=True, timeout=300)
    if proc.returncode != 0:
      lines = [ln for ln in proc.stderr.strip().splitlines() if ln.strip()]
      last = next((ln for ln in reversed(lines) if "Error" in ln), lines[-1] if lines else
                  "(no message)").strip()
      raise RenderingUnavailable(f"MuJoCo offscreen rendering failed with "
                                 f"MUJOCO_GL={env['MUJOCO_GL']}: {last}")
    with np.load(npz) as z:
      return z["rgb"], z["depth"]


def intrinsics_for(width: int, height: int) -> Intrinsics:
  """The pinhole intrinsics of the model's ``eye_in_hand`` camera rendered at this size.

  MuJoCo's frustum is symmetric about the image centre: the principal point is at
  ``(width - 1) / 2, (height - 1) / 2`` in pixel-centre coordinates, square pixels.
  """
  f = 0.5 * height / math.tan(math.radians(sim.CameraParams().fovy) / 2)
  return Intrinsics(width=width, height=height, fx=f, fy=f, ppx=(width - 1) / 2,
                    ppy=(height - 1) / 2)


def write_simulated_frame(out, plant: sim.PlantScene | None = None, q_view=None, *,
                          width: int = 640, height: int = 360, unripe=(), image_id: int = 12,
                          seed: int = 0) -> dict:
  """Renders a plant from ``q_view`` and writes the files listed in the module docstring.

  Args:
    out: folder.
    plant: the plant (default ``sim.make_cluster(0)``).
    q_view: joint angles (default: :func:`jaxpick.pipeline.view_configuration` of the berries).
    width, height: image size.
    unripe: plant berry indices labelled unripe by the "detector".
    image_id: the COCO image id of the detections.
    seed: of the detection scores.

  Returns:
    The ground truth (also in ``truth.json``): detection -> plant berry, berry centres,
    ``q_view``, the category map to pass to ``jaxpick-plan --categories``.
  """
  out = pathlib.Path(out)
  out.mkdir(parents=True, exist_ok=True)
  plant = sim.make_cluster(0) if plant is None else plant
  q_view = pipeline.view_configuration(plant.berries) if q_view is None else np.asarray(q_view)
  intr = intrinsics_for(width, height)
  rgb, depth = render(plant, q_view, width=width, height=height)
  from PIL import Image
  Image.fromarray(rgb).save(out / "color.png")
  save_depth_png(out / "depth.png", np.where(depth <= MAX_RANGE, depth, 0.0))
  save_intrinsics(out / "intrinsics.json", intr)
  hand_T_cam = sim.CameraParams().hand_T_cam  # the model's camera mount
  save_hand_eye(out / "hand_eye.json", hand_T_cam)
  obs = pipeline.observe(plant, q_view=q_view, camera=intr.camera_params(hand_T_cam))
  rng = np.random.default_rng(seed)
  dets = []
  unripe = set(int(u) for u in unripe)
  for k in range(obs.scene.n):
    b = int(obs.berry_index[k])
    cat = UNRIPE_CATEGORY if b in unripe else int(obs.scene.occlusion[k])
    dets.append({"image_id": image_id, "category_id": cat,
                 "bbox": [round(float(v), 2) for v in obs.scene.boxes[k]],
                 "score": round(float(rng.uniform(0.8, 0.99)), 3)})
  if dets:  # a duplicate of the first berry (lower score) and a false positive (low score)
    x, y, w, h = dets[0]["bbox"]
    dets.append({**dets[0], "bbox": [x + 1.5, y - 1.0, w + 2, h], "score": 0.61})
    dets.append({"image_id": image_id, "category_id": 3, "bbox": [5.0, 5.0, 20.0, 20.0],
                 "score": 0.12})
  dets.append({"image_id": image_id + 1, "category_id": 3, "bbox": [50.0, 50.0, 20.0, 20.0],
               "score": 0.9})  # another image's detection, to be left out
  (out / "detections.json").write_text(json.dumps(dets))
  (out / "joints.json").write_text(json.dumps({"position": [float(v) for v in q_view]}))
  truth = {"berry_index": [int(i) for i in obs.berry_index],
           "berries": plant.berries[obs.berry_index].tolist(), "q_view": list(map(float, q_view)),
           "categories": CATEGORIES, "image_id": image_id,
           "unripe": sorted(unripe)}
  (out / "truth.json").write_text(json.dumps(truth))
  return truth
