"""Finding the menagerie Panda and deriving jaxpick's MJX-friendly arm model from it.

The derived model (built at run time from the menagerie's ``panda.xml``, never copied into
the project) keeps the arm's kinematics, inertias, joint damping/armature and position
actuators, and changes what MJX handles badly:

- all meshes are dropped; each link's collision mesh is replaced by one capsule fitted to the
  mesh's vertices (principal axis, radius = largest distance of a vertex from the axis, so the
  capsule contains the mesh);
- the two fingers are welded open (``0.04`` m) and become capsules of the hand body; the
  finger joints, the tendon, the equality and the gripper actuator are removed (nq = nv = nu = 7);
- actuator force limits are switched off (``forcelimited="false"``): MJX and MuJoCo C disagree
  by up to 0.04 rad when they bind (``NOTES.md``); jaxpick instead reports the peak required
  torque as a fraction of the Panda's limits (87 Nm joints 1-4, 12 Nm joints 5-7) and a
  trajectory that needs more fails validation;
- contacts and constraints are disabled in the physics (``disableflags="contact constraint"``):
  the validator only needs to *detect* collisions, which it does from the primitive geoms
  (see :mod:`jaxpick.sim._collision`); joint limits are checked, not enforced;
- gravity compensation on every body (``gravcomp="1"``), as the Panda's controller does;
- a ``tcp`` site (the tool centre point between the fingertips, 0.1034 m along the hand's z) and
  an ``eye_in_hand`` camera are added to the hand.
"""

from __future__ import annotations

import functools
import hashlib
import os
import pathlib
import tempfile
import xml.etree.ElementTree as ET

import numpy as np

from jaxpick import _paths

ENV_VAR = "JAXPICK_MENAGERIE"
EE_NAME = "tcp"
"""Name of the site whose position :func:`forward_kinematics` returns (MJCF ``site``, in
``hand``)."""
TCP_OFFSET = 0.1034
HOME_Q = np.array([-0.09, -1.60, 0.02, -3.07, -0.04, 2.90, 0.87])
"""The research group's home pose (start of the real joint-space demonstrations), rad."""
JOINT_NAMES = tuple(f"joint{i}" for i in range(1, 8))
CONTACT_BODIES = ("link5", "link6", "link7", "hand")
"""Arm bodies whose capsules touch the plant when contacts are on (``arm_xml(contacts=True)``)."""
ARM_BODIES = ("link0", "link1", "link2", "link3", "link4", "link5", "link6", "link7", "hand")
# Franka Emika Panda datasheet limits.
TORQUE_LIMITS = np.array([87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0])
VELOCITY_LIMITS = np.array([2.175, 2.175, 2.175, 2.175, 2.61, 2.61, 2.61])
ACCELERATION_LIMITS = np.array([15.0, 7.5, 10.0, 12.5, 15.0, 20.0, 20.0])
CONTROL_DT = 1.0 / 30.0
DEFAULT_SUBSTEPS = 8
"""Physics steps per 30 Hz control step: timestep = 1/240 s."""


class ModelNotFoundError(FileNotFoundError):
  """The menagerie Panda could not be found; the message lists every place searched."""


def _downloader_cache() -> list[pathlib.Path]:
  """Where the ``mujoco-menagerie`` downloader keeps its files, if it is installed."""
  out = []
  if os.environ.get("MENAGERIE_ROOT"):
    out.append(pathlib.Path(os.environ["MENAGERIE_ROOT"]).expanduser())
  try:  # pragma: no cover - the downloader is not installed in CI
    import mujoco_menagerie  # type: ignore
    root = getattr(mujoco_menagerie, "MENAGERIE_ROOT", None) or getattr(
        mujoco_menagerie, "CACHE_DIR", None)
    if root:
      out.append(pathlib.Path(root))
  except ImportError:
    pass
  out.append(pathlib.Path("~/.cache/mujoco_menagerie").expanduser())
  return out


def _panda_dir(p: pathlib.Path) -> pathlib.Path | None:
  for cand in (p, p / "franka_emika_panda"):
    if (cand / "panda.xml").is_file():
      return cand
  return None


def menagerie_path(path: str | os.PathLike | None = None) -> pathlib.Path:
  """Returns the folder holding the menagerie's ``franka_emika_panda/panda.xml``.

  Search order: ``path`` (if given: the panda folder or a menagerie root), ``$JAXPICK_MENAGERIE``,
  ``<data root>/mujoco_menagerie`` (``../shared/data``, see :func:`jaxpick.data_root`), then the
  ``mujoco-menagerie`` downloader's cache (``$MENAGERIE_ROOT``, ``~/.cache/mujoco_menagerie``).

  Raises:
    ModelNotFoundError: listing every place searched.
  """
  cands: list[pathlib.Path] = []
  if path is not None:
    cands.append(pathlib.Path(path).expanduser())
  if os.environ.get(ENV_VAR):
    cands.append(pathlib.Path(os.environ[ENV_VAR]).expanduser())
  root = _paths.data_root(required=False)
  if root is not None:
    cands.append(root / "mujoco_menagerie")
  cands.extend(_downloader_cache())
  for c in cands:
    d = _panda_dir(c)
    if d is not None:
      return d
    if path is not None and c == cands[0]:
      raise ModelNotFoundError(f"jaxpick.sim: no panda.xml in the explicit path {c} "
                               f"(nor in {c / 'franka_emika_panda'}).")
  raise ModelNotFoundError(
      "jaxpick.sim could not find the MuJoCo Menagerie Franka Emika Panda (panda.xml). Looked in: "
      + ", ".join(str(c) for c in cands)
      + f". Pass a path, or set ${ENV_VAR} to the menagerie folder.")


def _quat_to_mat(q):
  w, x, y, z = q / np.linalg.norm(q)
  return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                   [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                   [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])


def fit_capsule(points: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
  """Smallest-axis capsule along the principal axis that contains ``points``.

  Args:
    points: (n, 3) vertices.

  Returns:
    ``(p0, p1, radius)``: segment end points (3,) and radius; every point lies within
    ``radius`` of the segment.
  """
  c = points.mean(0)
  _, _, vt = np.linalg.svd(points - c, full_matrices=False)
  axis = vt[0]
  s = (points - c) @ axis
  perp = np.linalg.norm((points - c) - s[:, None] * axis, axis=1)
  r = float(perp.max())
  # Shorten the segment where the hemispherical caps still cover the end vertices.
  lo, hi = float(s.min()), float(s.max())
  for _ in range(2):
    lo_new = min(float(np.min(s + np.sqrt(np.maximum(r * r - perp ** 2, 0.0)))), hi)
    hi_new = max(float(np.max(s - np.sqrt(np.maximum(r * r - perp ** 2, 0.0)))), lo_new)
    lo, hi = lo_new, hi_new
  return c + lo * axis, c + hi * axis, r


@functools.lru_cache(maxsize=4)
def _fitted_capsules(panda_xml: str) -> dict[str, list[tuple[np.ndarray, np.ndarray, float]]]:
  """Fits one capsule per collision mesh of each arm body, in that body's frame."""
  import mujoco
  m = mujoco.MjModel.from_xml_path(panda_xml)
  out: dict[str, list] = {}
  for g in range(m.ngeom):
    if m.geom_type[g] != mujoco.mjtGeom.mjGEOM_MESH or m.geom_group[g] != 3:
      continue
    body = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, m.geom_bodyid[g])
    if body not in ARM_BODIES:
      continue
    mid = m.geom_dataid[g]
    v = m.mesh_vert[m.mesh_vertadr[mid]:m.mesh_vertadr[mid] + m.mesh_vertnum[mid]].astype(float)
    v_body = v @ _quat_to_mat(m.geom_quat[g]).T + m.geom_pos[g]
    out.setdefault(body, []).append(v_body)
  caps = {}
  for body, vs in out.items():
    caps[body] = [fit_capsule(np.concatenate(vs, 0))]
  return caps


def _fmt(v) -> str:
  return " ".join(f"{float(x):.6g}" for x in np.ravel(v))


def arm_xml(menagerie: str | os.PathLike | None = None, *, substeps: int = DEFAULT_SUBSTEPS,
            scene_xml: str = "", camera_fovy: float = 43.082, contacts: bool = False) -> str:
  """The derived MJCF text: the arm (see module docstring) plus optional scene worldbody XML.

  Args:
    menagerie: passed to :func:`menagerie_path`.
    substeps: physics steps per 30 Hz control step (timestep = 1 / (30 * substeps) s).
    scene_xml: extra ``<worldbody>`` children (the plant), e.g. from
      :func:`jaxpick.sim.scene_xml`.
    camera_fovy: vertical field of view of the ``eye_in_hand`` camera, degrees (default:
      ``CameraParams().fovy``, 720 px at fy = 912 px).
    contacts: keep contacts and constraints on in the physics (the physical plants of
      :mod:`jaxpick.sim._physics`): the distal capsules (``link5`` outwards, hand, fingers)
      get ``contype="1" conaffinity="0"``, so they touch geoms with ``conaffinity="1"`` (the
      plant) and not each other; the arm's joint limits are then enforced. Contacts are
      frictionless (``condim="1"``).

  Returns:
    A self-contained MJCF string (no mesh files).
  """
  src = menagerie_path(menagerie) / "panda.xml"
  caps = _fitted_capsules(str(src))
  root = ET.parse(src).getroot()
  root.attrib["model"] = "jaxpick_panda"
  comp = root.find("compiler")
  comp.attrib.pop("meshdir", None)
  opt = root.find("option")
  opt.attrib.update({"timestep": f"{CONTROL_DT / substeps:.10g}", "integrator": "implicitfast"})
  if not contacts:
    ET.SubElement(opt, "flag", {"contact": "disable", "constraint": "disable"})
  touch = {"contype": "1", "conaffinity": "0", "condim": "1"} if contacts else {}
  root.remove(root.find("asset"))
  for tag in ("tendon", "equality", "keyframe"):
    el = root.find(tag)
    if el is not None:
      root.remove(el)
  # Defaults: drop mesh / box geoms classes' types that reference meshes; keep joint & actuator.
  wb = root.find("worldbody")
  parent = {c: p for p in root.iter() for c in p}
  for body in list(wb.iter("body")):
    name = body.attrib.get("name")
    body.attrib["gravcomp"] = "1"
    for g in list(body.findall("geom")):
      body.remove(g)
    if name in ("left_finger", "right_finger"):
      continue
    for i, (p0, p1, r) in enumerate(caps.get(name, [])):
      ET.SubElement(body, "geom", {
          "name": f"{name}_c{i}", "type": "capsule", "fromto": _fmt(np.r_[p0, p1]),
          "size": f"{r:.6g}", "contype": "0", "conaffinity": "0", "group": "3",
          "rgba": "0.9 0.9 0.9 1", "mass": "0",
          **(touch if name in CONTACT_BODIES else {})})
  hand = next(b for b in wb.iter("body") if b.attrib.get("name") == "hand")
  for fname in ("left_finger", "right_finger"):
    f = next(b for b in hand.findall("body") if b.attrib.get("name") == fname)
    hand.remove(f)
  # Fingers welded open: pads 0.04 m either side of the hand's y axis, from z 0.0584 to 0.11.
  for side, y in (("left", 0.04 - 0.008), ("right", -0.04 + 0.008)):
    ET.SubElement(hand, "geom", {
        "name": f"{side}_finger_c0", "type": "capsule", "fromto": _fmt([0, y, 0.065, 0, y, 0.1]),
        "size": "0.011", "contype": "0", "conaffinity": "0", "group": "3",
        "rgba": "0.3 0.3 0.3 1", "mass": "0", **touch})
  ET.SubElement(hand, "site", {"name": EE_NAME, "pos": f"0 0 {TCP_OFFSET}", "size": "0.005"})
  # Eye-in-hand camera on the hand, looking along the hand's z (MuJoCo cameras look along -z).
  # Its pose is the default hand_T_cam (jaxpick.sim.CameraParams): MuJoCo's camera frame is
  # the OpenCV frame turned by 180 degrees about x.
  import mujoco
  from jaxpick.sim._camera import DEFAULT_HAND_T_CAM
  cam_quat = np.zeros(4)
  mujoco.mju_mat2Quat(cam_quat, (DEFAULT_HAND_T_CAM[:3, :3] @ np.diag([1.0, -1.0, -1.0])).ravel())
  ET.SubElement(hand, "camera", {"name": "eye_in_hand", "pos": _fmt(DEFAULT_HAND_T_CAM[:3, 3]),
                                 "quat": _fmt(cam_quat), "fovy": f"{camera_fovy:g}"})
  # Actuators: the seven arm joints, force limits off (see module docstring).
  act = root.find("actuator")
  for a in list(act):
    if a.attrib.get("name") == "actuator8":
      act.remove(a)
    else:
      a.attrib["forcelimited"] = "false"
      a.attrib.pop("forcerange", None)
  for d in root.find("default").iter("general"):
    d.attrib.pop("forcerange", None)
  for d in list(root.find("default").iter("default")):
    if d.attrib.get("class") in ("visual", "collision"):
      parent[d].remove(d)
  for d in root.find("default").iter("material"):
    pass
  for d in list(root.find("default").iter("default")):
    for m in list(d.findall("material")):
      d.remove(m)
  # Floor and the plant.
  ET.SubElement(wb, "geom", {"name": "floor", "type": "plane", "size": "2 2 0.05",
                             "contype": "0", "conaffinity": "0", "rgba": "0.3 0.35 0.3 1"})
  xml = ET.tostring(root, encoding="unicode")
  if scene_xml:
    xml = xml.replace("</worldbody>", scene_xml + "\n  </worldbody>", 1)
  return xml


def model_path(menagerie: str | os.PathLike | None = None, *,
               substeps: int = DEFAULT_SUBSTEPS) -> pathlib.Path:
  """The MJCF file jaxpick simulates (the derived arm without a plant), written once to a cache.

  The file lives in ``$JAXPICK_CACHE`` or the system temp folder under ``jaxpick/``, named by
  the hash of its contents. Load it with ``mujoco.MjModel.from_xml_path`` to hold jaxpick
  against plain MuJoCo: :func:`forward_kinematics` returns ``data.site(EE_NAME).xpos``.
  """
  xml = arm_xml(menagerie, substeps=substeps)
  h = hashlib.sha1(xml.encode()).hexdigest()[:12]
  cache = pathlib.Path(os.environ.get("JAXPICK_CACHE", tempfile.gettempdir())) / "jaxpick"
  cache.mkdir(parents=True, exist_ok=True)
  p = cache / f"panda_{h}.xml"
  if not p.exists():
    tmp = p.with_suffix(f".{os.getpid()}.tmp")
    tmp.write_text(xml)
    os.replace(tmp, p)
  return p


@functools.lru_cache(maxsize=16)
def load_model(scene_xml: str = "", substeps: int = DEFAULT_SUBSTEPS):
  """Compiles the derived MJCF (with an optional plant) into a ``mujoco.MjModel`` (cached)."""
  import mujoco
  return mujoco.MjModel.from_xml_string(arm_xml(substeps=substeps, scene_xml=scene_xml))


def joint_limits() -> tuple[np.ndarray, np.ndarray]:
  """Lower and upper joint limits (7,) of the menagerie Panda, rad."""
  m = load_model()
  return m.jnt_range[:7, 0].copy(), m.jnt_range[:7, 1].copy()
