"""Cluster mechanics: berries that touch, hang under gravity, detach, and are picked by a gripper.

The second physics of the harvest benchmark (``physics="cluster"``; the first, a reach into a
gravity-compensated plant whose parts do not touch each other, is :mod:`jaxpick.sim._physics`,
``physics="reach"``). Built from the same :class:`jaxpick.sim.PhysPlant`:

- **Peduncles** are chains of :attr:`ClusterParams.segments` capsules from the pivot on the
  truss to the top of the berry; each link turns on two sprung, damped hinges (axes x and y of
  its parent), elastic up to :attr:`ClusterParams.yield_angle` from its rest angle and plastic
  beyond it (the rule of :mod:`jaxpick.sim._physics`). Rest angles are set so that the
  generated pose is the static pose under gravity (three settle-and-correct passes).
- **Berries** are free bodies (gravity on, mass from :attr:`ClusterParams.berry_density`),
  held at the peduncle's tip by a ``connect`` equality (the calyx joint). Its constraint force
  is read at every physics step; above :attr:`ClusterParams.detach_force` the equality is
  switched off: the berry is detached. A detached berry that the gripper does not hold falls
  and is lost.
- **Contacts** between berries, berries and leaves, berries and peduncles, berries and the
  truss, and the arm with all of these, with friction (``condim=3``, coefficient
  :attr:`ClusterParams.friction`). Peduncles do not touch peduncles, leaves or the truss
  (contype/conaffinity bits below), which keeps the pivots from sticking to the bar.
- **Leaves** (gravity-compensated) turn on three sprung petiole hinges and shift on three
  sprung slides (their attachment is not a fixed point in space), so a leaf in the way gives
  way to the hand.
- **The gripper**: the two fingers of the Panda hand slide (0-4 cm each, as the real hand),
  driven by force actuators (:attr:`ClusterParams.grip_force` per finger when closing). When
  both finger capsules touch the target the grasp is made: a ``connect`` equality holds the
  berry's centre in the hand (the friction grip, modelled as a constraint), and it slips
  (switched off) when its force exceeds ``2 * grip_friction * grip_force``.

One pick (:func:`execute_pick`), executed in MuJoCo C (``mj_step``, float64): the reach (the
validated ProMP sample) -> the straight approach -> a hold -> close the fingers -> pull (the
approach retraced back to the pre-grasp pose) -> the return leg (the reach sample time-reversed,
back to the view pose it started from; a joint-space path of the validated sample) -> a short
settle at the view pose. The berry is picked when the grasp held, the calyx joint broke, the
berry is in the hand at the end and the arm is back at the view pose
(:attr:`ClusterParams.return_tol`).

Contact bits (``contype`` / ``conaffinity``; two geoms touch when ``ct1 & ca2 or ct2 & ca1``):
arm and fingers 1/0, berries 2/7, peduncles 4/1, leaves and truss 4/3. So the arm touches
everything of the plant, berries touch berries, peduncles, leaves and the truss, and no
peduncle, leaf or truss capsule touches another of those.
"""

from __future__ import annotations

import dataclasses
import xml.etree.ElementTree as ET

import numpy as np

from jaxpick.sim import _model, _physics, _scene


@dataclasses.dataclass(frozen=True)
class ClusterParams:
  """Every mechanical constant of the cluster physics, with its source.

  None of these has been measured for this project; each is marked "assumed" and its value
  is a choice of the right order, stated so that the benchmark can be rerun with others.

  Attributes:
    berry_density: kg/m^3. Assumed: water (a 1.5 cm-radius ripe berry weighs 14 g).
    friction: sliding friction coefficient of every plant contact (berry-berry, berry-leaf,
      berry-peduncle, berry-truss, arm-plant). Assumed: 0.5.
    segments: capsules per peduncle (each on two hinges). Assumed: 2.
    stiffness: N m/rad of each peduncle hinge. Assumed: 0.05 (a 14 g berry on a 10 cm
      peduncle held sideways sags about 0.2 rad before the rest angles are corrected).
    damping: N m s/rad of each peduncle hinge. Assumed: 0.002.
    armature: kg m^2 added to each plant hinge, for a stable explicit spring at the 1/240 s
      step (a numerical choice; about a fifth of a ripe berry's inertia about its pivot).
    bend_range: rad, joint limit of each peduncle hinge. Assumed: 0.8.
    yield_angle: rad, elastic limit of each hinge (plasticity). Assumed: 0.15.
    leaf_stiffness, leaf_damping: the leaves' petiole hinges (three per leaf, axes x, y, z, so
      that a leaf gives way in every direction; leaves are gravity-compensated). Assumed:
      0.05, 0.005.
    leaf_range: rad, how far a petiole hinge bends. Assumed: 1.5 (a leaf gives way to the hand).
    leaf_shift_stiffness, leaf_shift_damping, leaf_shift_range: the leaf's attachment is not a
      fixed point in space (its petiole bends too): three sprung slides per leaf, N/m, N s/m,
      m; elastic (no yield). Assumed: 5.0 (a 10 cm push takes 0.5 N), 0.5, 0.3.
    leaf_friction: friction coefficient of the leaves' contacts. Assumed: 0.3.
    detach_force: N, calyx joint strength: the ``connect`` force above which the berry comes
      off its peduncle. Assumed: 2.0.
    grip_force: N per finger when closing. Assumed: 1.0.
    grip_friction: friction coefficient of the finger pads on a berry; the grasp slips when
      its force exceeds ``2 * grip_friction * grip_force``. Assumed: 1.2 (2.4 N of hold).
    bruise_force: N; a berry whose summed normal contact force (its touch sensor) exceeds it
      at any physics step is damaged. The grip itself loads the target with ``2 *
      grip_force`` (2 N), below it. Assumed: 3.0.
    close_steps, pull_steps: 30 Hz control steps of closing the fingers and of the pull.
    settle_steps: control steps of the plant settling at the view pose after each pick.
    return_tol: rad; the return leg counts as executed when every arm joint ends within it of
      the view pose.
    stem_mass: kg per peduncle segment. Assumed: 0.0005.
  """
  berry_density: float = 1000.0
  friction: float = 0.5
  segments: int = 2
  stiffness: float = 0.05
  damping: float = 0.002
  armature: float = 2e-5
  bend_range: float = 0.8
  yield_angle: float = 0.15
  leaf_stiffness: float = 0.05
  leaf_damping: float = 0.005
  leaf_range: float = 1.5
  leaf_shift_stiffness: float = 5.0
  leaf_shift_damping: float = 0.5
  leaf_shift_range: float = 0.3
  leaf_friction: float = 0.3
  detach_force: float = 2.0
  grip_force: float = 1.0
  grip_friction: float = 1.2
  bruise_force: float = 3.0
  close_steps: int = 12
  pull_steps: int = 20
  settle_steps: int = 15
  return_tol: float = 0.02
  stem_mass: float = 0.0005

  def __post_init__(self):
    for f in dataclasses.fields(self):
      v = getattr(self, f.name)
      if not np.isfinite(v) or v < 0:
        raise ValueError(f"ClusterParams.{f.name} must be finite and >= 0, got {v!r}")
    if self.segments < 1 or self.close_steps < 1 or self.pull_steps < 1:
      raise ValueError("ClusterParams: segments, close_steps and pull_steps must be >= 1")

  @property
  def hold_capacity(self) -> float:
    """N: the largest force the grasp holds before it slips."""
    return 2.0 * self.grip_friction * self.grip_force


SETTLE_PASSES = 5
SETTLE_TIME = 0.8
"""Settle-and-correct passes and their length (s) that set the rest angles under gravity."""


def _f(v) -> str:
  return " ".join(f"{float(x):.7g}" for x in np.ravel(v))


def _gripper_arm_xml(substeps: int, friction: float) -> str:
  """The contact arm (:func:`jaxpick.sim.arm_xml` with ``contacts=True``) with sliding fingers
  and two finger force actuators (``ctrl[7:9]``, N, + opens)."""
  root = ET.fromstring(_model.arm_xml(substeps=substeps, contacts=True))
  hand = next(b for b in root.iter("body") if b.attrib.get("name") == "hand")
  for g in list(hand.findall("geom")):
    if "finger" in g.attrib.get("name", ""):
      hand.remove(g)
  for g in root.iter("geom"):
    if g.attrib.get("contype") == "1":
      g.attrib["condim"] = "3"
      g.attrib["friction"] = f"{friction:g} 0.005 0.0001"
  for side, sign in (("left", 1.0), ("right", -1.0)):
    b = ET.SubElement(hand, "body", {"name": f"{side}_finger", "pos": "0 0 0",
                                     "gravcomp": "1"})
    ET.SubElement(b, "joint", {"name": f"finger_{side}", "type": "slide",
                               "axis": f"0 {sign:g} 0", "range": "0 0.04", "limited": "true",
                               "damping": "2", "armature": "0.01"})
    # The pad: 0.8 cm inside the finger's opening (as the welded-open pads of arm_xml).
    ET.SubElement(b, "geom", {"name": f"{side}_finger_c0", "type": "capsule",
                              "fromto": f"0 {-sign * 0.008:g} 0.065 0 {-sign * 0.008:g} 0.1",
                              "size": "0.011", "mass": "0.015", "contype": "1",
                              "conaffinity": "0", "condim": "3",
                              "friction": f"{friction:g} 0.005 0.0001", "group": "3",
                              "rgba": "0.3 0.3 0.3 1"})
  act = root.find("actuator")
  for side in ("left", "right"):
    ET.SubElement(act, "motor", {"name": f"grip_{side}", "joint": f"finger_{side}",
                                 "ctrlrange": "-10 10", "ctrllimited": "true"})
  return ET.tostring(root, encoding="unicode")


def cluster_xml(plant: _physics.PhysPlant, params: ClusterParams = ClusterParams(),
                substeps: int = _model.DEFAULT_SUBSTEPS) -> str:
  """The MJCF of ``plant`` with cluster mechanics and the gripper arm (module docstring)."""
  p = params
  fr = f'friction="{p.friction:g} 0.005 0.0001"'
  hinge = ('<joint name="{n}" type="hinge" axis="{ax}" stiffness="{k:g}" damping="{c:g}" '
           'range="-{r:g} {r:g}" limited="true" armature="{a:g}"/>')
  body, eq, excl, sens = [], [], [], []
  for i in range(plant.n_berries):
    piv, c, r = plant.pivots[i], plant.centres[i], plant.radii[i]
    top = c + np.array([0.0, 0.0, r]) - piv   # the calyx: the berry hangs from its top
    seg = top / p.segments
    chain = ""
    for j in range(p.segments):
      pos = piv if j == 0 else seg
      chain += (f'<body name="ped_{i}_{j}" pos="{_f(pos)}">'
                + hinge.format(n=f"ped_{i}_{j}_x", ax="1 0 0", k=p.stiffness, c=p.damping,
                               r=p.bend_range, a=p.armature)
                + hinge.format(n=f"ped_{i}_{j}_y", ax="0 1 0", k=p.stiffness, c=p.damping,
                               r=p.bend_range, a=p.armature)
                + f'<geom name="pstem_{i}_{j}" type="capsule" fromto="0 0 0 {_f(seg)}" '
                f'size="{_physics.STEM_RADIUS:g}" mass="{p.stem_mass:g}" contype="4" '
                f'conaffinity="1" condim="3" {fr} rgba="0.2 0.6 0.2 1"/>')
    chain += "</body>" * p.segments
    body.append(chain)
    mass = p.berry_density * 4.0 / 3.0 * np.pi * r ** 3
    rgba = "0.85 0.1 0.1 1" if plant.ripe[i] else "0.55 0.8 0.3 1"
    body.append(
        f'<body name="berry_{i}" pos="{_f(c)}"><freejoint name="berry_{i}_free"/>'
        f'<geom name="pberry_{i}" type="sphere" size="{r:g}" mass="{mass:.6g}" contype="2" '
        f'conaffinity="7" condim="3" {fr} rgba="{rgba}"/>'
        f'<site name="ptouch_{i}" type="sphere" size="{r + 0.003:g}" rgba="0 0 0 0"/></body>')
    last = f"ped_{i}_{p.segments - 1}"
    # The calyx joint: the berry's top stays on the peduncle's tip (anchor in the berry frame).
    eq.append(f'<connect name="calyx_{i}" body1="berry_{i}" body2="{last}" '
              f'anchor="0 0 {r:g}"/>')
    eq.append(f'<connect name="grip_{i}" body1="berry_{i}" body2="hand" anchor="0 0 0" '
              'active="false"/>')
    excl.append(f'<exclude body1="berry_{i}" body2="{last}"/>')
    sens.append(f'<touch name="pforce_{i}" site="ptouch_{i}"/>')
  for i in range(plant.n_leaves):
    piv, tip = plant.leaf_pivots[i], plant.leaf_tips[i]
    body.append(
        f'<body name="pleafbody_{i}" pos="{_f(piv)}" gravcomp="1">'
        + "".join(f'<joint name="pet_{i}_t{a}" type="slide" axis="{ax}" '
                  f'stiffness="{p.leaf_shift_stiffness:g}" damping="{p.leaf_shift_damping:g}" '
                  f'range="-{p.leaf_shift_range:g} {p.leaf_shift_range:g}" limited="true" '
                  f'armature="1e-4"/>'
                  for a, ax in (("x", "1 0 0"), ("y", "0 1 0"), ("z", "0 0 1")))
        + hinge.format(n=f"pet_{i}_x", ax="1 0 0", k=p.leaf_stiffness, c=p.leaf_damping,
                       r=p.leaf_range, a=p.armature)
        + hinge.format(n=f"pet_{i}_y", ax="0 1 0", k=p.leaf_stiffness, c=p.leaf_damping,
                       r=p.leaf_range, a=p.armature)
        + hinge.format(n=f"pet_{i}_z", ax="0 0 1", k=p.leaf_stiffness, c=p.leaf_damping,
                       r=p.leaf_range, a=p.armature)
        + f'<geom name="pleaf_{i}" type="capsule" fromto="0 0 0 {_f(tip - piv)}" '
        f'size="{_physics.LEAF_RADIUS:g}" mass="0.002" contype="4" conaffinity="3" '
        f'condim="3" friction="{p.leaf_friction:g} 0.005 0.0001" priority="1" '
        'rgba="0.1 0.5 0.1 1"/></body>')
  for i, s in enumerate(plant.truss):
    body.append(f'<geom name="ptruss_{i}" type="capsule" fromto="{_f(s)}" '
                f'size="{_physics.TRUSS_RADIUS:g}" contype="4" conaffinity="3" condim="3" '
                f'{fr} rgba="0.5 0.4 0.3 1"/>')
  xml = _gripper_arm_xml(substeps, p.friction)
  xml = xml.replace("</worldbody>", "\n    ".join(body) + "\n  </worldbody>", 1)
  extra = (f"<equality>{''.join(eq)}</equality><contact>{''.join(excl)}</contact>"
           f"<sensor>{''.join(sens)}</sensor>")
  return xml.replace("</mujoco>", extra + "\n</mujoco>", 1)


@dataclasses.dataclass(frozen=True, eq=False)
class ClusterSim:
  """A compiled cluster plant with the gripper arm.

  Attributes:
    plant, params, model (``mujoco.MjModel``), substeps, xml.
    hinge_qadr: (npq,) qpos addresses of the plant hinges (peduncles, then leaves).
    berry_qadr: (n,) qpos address of each berry's free joint (position, then quaternion).
    plant_qpos: qpos addresses of every plant joint (hinges and free joints).
    berry_body, berry_geom, sensor_adr, calyx_eq, grip_eq: (n,) ids.
    finger_geom: (2,) geom ids of the finger pads; finger_qadr: (2,).
    tip_body: (n,) the last peduncle body of each berry; pivots: (n, 3).
    leaf_geom: (k,); tcp_site, hand_body: ids.
  """
  plant: _physics.PhysPlant
  params: ClusterParams
  model: object
  substeps: int
  xml: str
  hinge_qadr: np.ndarray
  berry_qadr: np.ndarray
  plant_qpos: np.ndarray
  plant_dof: np.ndarray
  berry_body: np.ndarray
  berry_geom: np.ndarray
  sensor_adr: np.ndarray
  calyx_eq: np.ndarray
  grip_eq: np.ndarray
  finger_geom: np.ndarray
  finger_qadr: np.ndarray
  tip_body: np.ndarray
  leaf_geom: np.ndarray
  tcp_site: int
  hand_body: int
  rest0: np.ndarray
  qpos0: np.ndarray

  @property
  def n_berries(self) -> int:
    return self.plant.n_berries


@dataclasses.dataclass(frozen=True, eq=False)
class ClusterState:
  """The cluster between picks (NumPy; a new record after every pick).

  Attributes:
    rest: (npq,) rest angles of the plant hinges (``qpos_spring``), rad.
    qpos: (nq,) the whole configuration at rest (the plant's part is what carries over).
    attached: (n,) the calyx joint holds.
    present: (n,) on the plant; picked, lost, damaged: (n,) as :class:`jaxpick.sim.PlantState`.
  """
  rest: np.ndarray
  qpos: np.ndarray
  attached: np.ndarray
  present: np.ndarray
  picked: np.ndarray
  lost: np.ndarray
  damaged: np.ndarray

  def replace(self, **kw) -> "ClusterState":
    return dataclasses.replace(self, **kw)


def _ids(m, kind, names):
  import mujoco
  return np.array([mujoco.mj_name2id(m, kind, n) for n in names], np.int64)


def make_cluster_sim(plant: _physics.PhysPlant, params: ClusterParams = ClusterParams(),
                     substeps: int = _model.DEFAULT_SUBSTEPS) -> ClusterSim:
  """Compiles ``plant`` with cluster mechanics (:func:`cluster_xml`), and sets the rest angles
  so that the generated pose is the static pose under gravity."""
  import mujoco
  xml = cluster_xml(plant, params, substeps)
  m = mujoco.MjModel.from_xml_string(xml)
  O = mujoco.mjtObj
  n, k, s = plant.n_berries, plant.n_leaves, params.segments
  hj = ([f"ped_{i}_{j}_{a}" for i in range(n) for j in range(s) for a in "xy"]
        + [f"pet_{i}_{a}" for i in range(k) for a in "xyz"])
  hjid = _ids(m, O.mjOBJ_JOINT, hj)
  fj = _ids(m, O.mjOBJ_JOINT, [f"berry_{i}_free" for i in range(n)])
  finger_j = _ids(m, O.mjOBJ_JOINT, ["finger_left", "finger_right"])
  sj = _ids(m, O.mjOBJ_JOINT, [f"pet_{i}_t{a}" for i in range(k) for a in "xyz"])
  plant_j = np.concatenate([hjid, fj, sj]).astype(np.int64)
  pq = np.sort(np.concatenate([np.arange(m.jnt_qposadr[j], m.jnt_qposadr[j] +
                                         (7 if m.jnt_type[j] == 0 else 1)) for j in plant_j])
               if len(plant_j) else np.zeros(0, np.int64))
  pd = np.sort(np.concatenate([np.arange(m.jnt_dofadr[j], m.jnt_dofadr[j] +
                                         (6 if m.jnt_type[j] == 0 else 1)) for j in plant_j])
               if len(plant_j) else np.zeros(0, np.int64))
  csim = ClusterSim(
      plant=plant, params=params, model=m, substeps=substeps, xml=xml,
      hinge_qadr=m.jnt_qposadr[hjid].astype(np.int64), berry_qadr=m.jnt_qposadr[fj].astype(
          np.int64), plant_qpos=pq.astype(np.int64), plant_dof=pd.astype(np.int64),
      berry_body=_ids(m, O.mjOBJ_BODY, [f"berry_{i}" for i in range(n)]),
      berry_geom=_ids(m, O.mjOBJ_GEOM, [f"pberry_{i}" for i in range(n)]),
      sensor_adr=m.sensor_adr[_ids(m, O.mjOBJ_SENSOR, [f"pforce_{i}" for i in range(n)])]
      .astype(np.int64),
      calyx_eq=_ids(m, O.mjOBJ_EQUALITY, [f"calyx_{i}" for i in range(n)]),
      grip_eq=_ids(m, O.mjOBJ_EQUALITY, [f"grip_{i}" for i in range(n)]),
      finger_geom=_ids(m, O.mjOBJ_GEOM, ["left_finger_c0", "right_finger_c0"]),
      finger_qadr=m.jnt_qposadr[finger_j].astype(np.int64),
      tip_body=_ids(m, O.mjOBJ_BODY, [f"ped_{i}_{s - 1}" for i in range(n)]),
      leaf_geom=_ids(m, O.mjOBJ_GEOM, [f"pleaf_{i}" for i in range(k)]),
      tcp_site=int(mujoco.mj_name2id(m, O.mjOBJ_SITE, _model.EE_NAME)),
      hand_body=int(mujoco.mj_name2id(m, O.mjOBJ_BODY, "hand")),
      rest0=np.zeros(len(hj)), qpos0=m.qpos0.copy())
  # Rest angles: the generated pose is the static pose under gravity (settle, correct, repeat).
  # Overdamped while settling (x20 damping on the plant's joints), then the model's own.
  q0 = m.qpos0[csim.hinge_qadr].copy()
  rest = q0.copy()
  damping = m.dof_damping.copy()
  m.dof_damping[csim.plant_dof] *= 20.0
  m.dof_damping[csim.plant_dof] += 1e-3
  for _ in range(SETTLE_PASSES):
    d = _settled(csim, rest, steps=int(SETTLE_TIME / m.opt.timestep))
    rest = np.clip(rest - (d.qpos[csim.hinge_qadr] - q0), -params.bend_range, params.bend_range)
  d = _settled(csim, rest, steps=int(SETTLE_TIME / m.opt.timestep))
  m.dof_damping[:] = damping
  object.__setattr__(csim, "rest0", rest)
  object.__setattr__(csim, "qpos0", d.qpos.copy())
  return csim


def _new_data(csim: ClusterSim, state_qpos=None, rest=None, attached=None, gone=None,
              q_arm=None):
  """An ``MjData`` at rest: arm at ``q_arm`` (home), fingers open, plant as given; the model's
  ``qpos_spring`` of the plant hinges and the removed berries written into the model (the
  model's fields follow the state at every call: one ``ClusterSim`` per thread)."""
  import mujoco
  m = csim.model
  n = csim.n_berries
  if rest is not None:
    m.qpos_spring[csim.hinge_qadr] = rest
  gone = np.zeros(n, bool) if gone is None else gone
  m.geom_contype[csim.berry_geom] = np.where(gone, 0, 2)
  m.geom_conaffinity[csim.berry_geom] = np.where(gone, 0, 7)
  m.body_gravcomp[csim.berry_body] = np.where(gone, 1.0, 0.0)
  d = mujoco.MjData(m)
  if state_qpos is not None:
    d.qpos[:] = state_qpos
  for i in np.flatnonzero(gone):   # removed berries: far below, out of every contact and sensor
    a = csim.berry_qadr[i]
    d.qpos[a:a + 7] = [0.0, 0.0, -20.0 - 0.1 * i, 1.0, 0.0, 0.0, 0.0]
  d.qpos[:7] = _model.HOME_Q if q_arm is None else q_arm
  d.qpos[csim.finger_qadr] = 0.04
  d.ctrl[:7] = d.qpos[:7]
  d.ctrl[7:9] = csim.params.grip_force
  att = np.ones(n, bool) if attached is None else attached
  d.eq_active[csim.calyx_eq] = att.astype(np.uint8)
  d.eq_active[csim.grip_eq] = 0
  mujoco.mj_forward(m, d)
  return d


def _settled(csim: ClusterSim, rest, steps: int, state: ClusterState | None = None):
  import mujoco
  if state is None:
    d = _new_data(csim, rest=rest)
  else:
    d = _new_data(csim, state.qpos, rest, state.attached, ~state.present)
  if steps > 0:
    mujoco.mj_step(csim.model, d, nstep=steps)   # the same steps as a Python loop, in C
  return d


def initial_cluster_state(csim: ClusterSim) -> ClusterState:
  """The plant settled under gravity at its corrected rest angles (``csim.qpos0``), every
  berry attached."""
  n = csim.n_berries
  z = np.zeros(n, bool)
  return ClusterState(rest=csim.rest0.copy(), qpos=csim.qpos0.copy(), attached=np.ones(n, bool),
                      present=np.ones(n, bool), picked=z.copy(), lost=z.copy(),
                      damaged=z.copy())


def berry_centres(csim: ClusterSim, state: ClusterState) -> np.ndarray:
  """(n, 3) berry centres in ``state`` (a removed berry: where it was generated)."""
  c = np.stack([state.qpos[a:a + 3] for a in csim.berry_qadr]) if csim.n_berries else \
      np.zeros((0, 3))
  return np.where(state.present[:, None], c, csim.plant.centres)


def cluster_scene(csim: ClusterSim, state: ClusterState) -> _scene.PlantScene:
  """The plant at rest in ``state`` as a :class:`jaxpick.sim.PlantScene` (the camera's and the
  planner's view): berry centres and radii, peduncles as pivot -> tip segments, leaves, truss."""
  import mujoco
  m = csim.model
  d = _new_data(csim, state.qpos, state.rest, state.attached, ~state.present)
  mujoco.mj_kinematics(m, d)
  cen = berry_centres(csim, state)
  tips = np.array([_tip(m, d, csim, i) for i in range(csim.n_berries)]).reshape(-1, 3)
  stems = np.stack([csim.plant.pivots, tips], 1) if csim.n_berries else np.zeros((0, 2, 3))
  leaves = np.stack([_physics._seg(m, d, g) for g in csim.leaf_geom]) if len(csim.leaf_geom) \
      else np.zeros((0, 2, 3))
  return _scene.PlantScene(berries=cen, stems=stems, leaves=leaves, support=csim.plant.truss,
                           support_radius=_physics.TRUSS_RADIUS, radii=csim.plant.radii)


def _tip(m, d, csim, i):
  b = csim.tip_body[i]
  g = m.body_geomadr[b]
  return _physics._seg(m, d, g)[1]


def _plastic_rest(csim: ClusterSim, rest, qmax, qmin) -> np.ndarray:
  """Rest angles after a motion whose hinge extremes were ``qmax`` / ``qmin``: each moves by
  its excess beyond ``yield_angle`` (perfectly plastic beyond yield, an assumption)."""
  p = csim.params
  y = p.yield_angle
  rest = rest + np.maximum(qmax - rest - y, 0.0) + np.minimum(qmin - rest + y, 0.0)
  nb = 2 * p.segments * csim.n_berries
  rest[:nb] = np.clip(rest[:nb], -p.bend_range, p.bend_range)
  rest[nb:] = np.clip(rest[nb:], -p.leaf_range, p.leaf_range)
  return rest


def _equality_forces(csim: ClusterSim, d) -> np.ndarray | None:
  """(neq,) force of each active ``connect`` equality at this step, N (None: none active).
  Equality rows come first in MuJoCo's constraint order, 3 per connect."""
  ne = d.ne
  if not ne:
    return None
  f = np.zeros(csim.model.neq)
  x = d.efc_force[:ne].reshape(-1, 3)
  f[d.efc_id[:ne:3]] = np.sqrt(np.add.reduce(x * x, axis=1))   # np.linalg.norm(x, axis=1)
  return f


def _break_calyces(csim: ClusterSim, d, attached, broke):
  """Switches off every calyx joint whose force exceeds ``detach_force`` (updates ``attached``
  and ``broke`` in place); returns the equality forces."""
  f = _equality_forces(csim, d)
  if f is None:
    return None
  over = (f[csim.calyx_eq] > csim.params.detach_force) & attached
  if not over.any():
    return f
  for e in np.flatnonzero(over):
    d.eq_active[csim.calyx_eq[e]] = 0
    attached[e] = False
    broke[e] = True
  return f


@dataclasses.dataclass(frozen=True)
class ForceResult:
  """What a force applied to one berry did (:func:`apply_berry_force`).

  Attributes:
    state: the cluster afterwards (settled; a berry whose calyx broke is lost and removed).
    detached: (n,) the calyx joint broke.
    peak_calyx_force: (n,) largest calyx joint force over the run, N.
    displacement: (n,) how far each berry's rest centre moved (before -> settled afterwards,
      with the plastic rest angles), m.
    peak_displacement: (n,) largest distance of each berry's centre from where it was, m.
    max_penetration: m, deepest contact between plant geoms over the run.
    energy: (steps,) potential + kinetic energy after the force is released (MuJoCo's
      ``energy``), J.
  """
  state: ClusterState
  detached: np.ndarray
  peak_calyx_force: np.ndarray
  displacement: np.ndarray
  peak_displacement: np.ndarray
  max_penetration: float
  energy: np.ndarray


def apply_berry_force(csim: ClusterSim, state: ClusterState, berry: int, force, *,
                      ramp: float = 0.5, hold: float = 0.3, release: float = 0.5) -> ForceResult:
  """A test rig without the arm: a force on one berry's centre, ramped up linearly over
  ``ramp`` s, held ``hold`` s, then released for ``release`` s of free motion.

  The calyx joints break and the hinges yield as in :func:`execute_pick`; the result's state
  is the plant settled afterwards (:data:`SETTLE_TIME`). Used by the tests of pushing,
  dragging, the detach threshold and energy (``tests/sim/test_cluster.py``).

  Args:
    force: (3,) world-frame force at the end of the ramp, N.
  """
  import mujoco
  m = csim.model
  n = csim.n_berries
  if not 0 <= berry < n:
    raise ValueError(f"apply_berry_force: berry {berry} is not a berry of this plant (n = {n})")
  force = np.asarray(force, np.float64).reshape(3)
  d = _new_data(csim, state.qpos, state.rest, state.attached, ~state.present)
  attached, broke = state.attached.copy(), np.zeros(n, bool)
  peak = np.zeros(n)
  dt = m.opt.timestep
  n_ramp, n_hold, n_rel = (int(round(t / dt)) for t in (ramp, hold, release))
  plant_geoms = set(int(g) for g in csim.berry_geom)
  pen = 0.0
  start = berry_centres(csim, state)
  far = np.zeros(n)
  qmax, qmin = state.rest.copy(), state.rest.copy()
  hq = csim.hinge_qadr
  old_flags = m.opt.enableflags
  m.opt.enableflags |= mujoco.mjtEnableBit.mjENBL_ENERGY
  energy = []
  try:
    for k in range(n_ramp + n_hold + n_rel):
      d.xfrc_applied[:] = 0.0
      if k < n_ramp + n_hold:
        d.xfrc_applied[csim.berry_body[berry], :3] = force * min((k + 1) / max(n_ramp, 1), 1.0)
      mujoco.mj_step(m, d)
      f = _break_calyces(csim, d, attached, broke)
      if f is not None:
        np.maximum(peak, np.where(attached | broke, f[csim.calyx_eq], 0.0), out=peak)
      for c in d.contact[:d.ncon]:
        if c.geom1 in plant_geoms or c.geom2 in plant_geoms:
          pen = max(pen, -float(c.dist))
      np.maximum(qmax, d.qpos[hq], out=qmax)
      np.minimum(qmin, d.qpos[hq], out=qmin)
      now = np.stack([d.qpos[a:a + 3] for a in csim.berry_qadr])
      np.maximum(far, np.where(state.present, np.linalg.norm(now - start, axis=1), 0.0), out=far)
      if k >= n_ramp + n_hold:
        energy.append(float(d.energy[0] + d.energy[1]))
  finally:
    m.opt.enableflags = old_flags
  present = state.present & ~broke
  new = state.replace(qpos=d.qpos.copy(), rest=_plastic_rest(csim, state.rest, qmax, qmin),
                      attached=attached & present, present=present, lost=state.lost | broke)
  dset = _settled(csim, new.rest, steps=int(SETTLE_TIME / dt), state=new)
  new = new.replace(qpos=dset.qpos.copy())
  after = berry_centres(csim, new.replace(present=state.present))
  return ForceResult(state=new, detached=broke, peak_calyx_force=peak,
                     displacement=np.where(present, np.linalg.norm(after - start, axis=1), 0.0),
                     peak_displacement=far, max_penetration=pen, energy=np.array(energy))


@dataclasses.dataclass(frozen=True)
class PickOutcome(_physics.ReachOutcome):
  """What one executed pick (reach, grasp, pull, return) did to the cluster.

  Besides :class:`jaxpick.sim.ReachOutcome`'s fields:

  Attributes:
    grasped: both fingers touched the target and the grasp was made.
    detached: the target's calyx joint broke.
    slipped: the grasp slipped (its force exceeded :attr:`ClusterParams.hold_capacity`).
    returned: the arm ended within :attr:`ClusterParams.return_tol` of the view pose.
    return_error: rad, largest arm-joint error at the end of the return leg.
    phase_force: ``{phase: (n,) peak touch force}`` for ``reach``, ``grasp``, ``pull``,
      ``return`` (N).
    max_penetration: m, deepest contact over the pick; penetration_geoms: its two geoms.
    tcp_error (inherited): m, tcp to the target's centre at the end of the hold, executed.
  """
  grasped: bool = False
  detached: bool = False
  slipped: bool = False
  returned: bool = False
  return_error: float = float("nan")
  phase_force: dict = dataclasses.field(default_factory=dict)
  max_penetration: float = 0.0
  penetration_geoms: tuple = ()


def pick_controls(csim: ClusterSim, traj: np.ndarray, n_reach: int):
  """The arm references and finger commands of one pick, per 30 Hz control step.

  Args:
    traj: (T, 7) the reach (``n_reach`` steps, from the view pose), the approach and the hold,
      as :func:`jaxpick.pipeline.plan_pick` returns them.
    n_reach: control steps of the reach.

  Returns:
    ``(ref (T', 7), grip (T',) finger force command (+ open), phase (T',) 0 reach/approach/hold,
    1 close, 2 pull, 3 return, 4 settle)``.
  """
  p = csim.params
  traj = np.asarray(traj, np.float64)
  q_grasp = traj[-1]
  close = np.repeat(q_grasp[None], p.close_steps, 0)
  s = (np.arange(1, p.pull_steps + 1) / p.pull_steps)
  s = 10 * s ** 3 - 15 * s ** 4 + 6 * s ** 5
  pre = traj[n_reach - 1]
  pull = q_grasp[None] + s[:, None] * (pre - q_grasp)[None]
  ret = traj[:n_reach][::-1]
  settle = np.repeat(traj[:1], p.settle_steps, 0)
  ref = np.concatenate([traj, close, pull, ret, settle], 0)
  phase = np.concatenate([np.zeros(len(traj)), np.full(p.close_steps, 1),
                          np.full(p.pull_steps, 2), np.full(len(ret), 3),
                          np.full(p.settle_steps, 4)]).astype(np.int64)
  grip = np.where(phase == 0, p.grip_force, -p.grip_force)
  return ref, grip, phase


def execute_pick(csim: ClusterSim, state: ClusterState, traj, target: int, *, n_reach: int,
                 plastic: bool = True) -> tuple[PickOutcome, ClusterState]:
  """Executes one pick of berry ``target`` in physics (module docstring) from ``state``.

  Args:
    csim: the compiled cluster.
    state: the cluster before the pick.
    traj: (T, 7) reach + approach + hold references at 30 Hz (the reach starts at the view
      pose, where the return leg ends).
    target: the berry aimed at.
    n_reach: control steps of the reach in ``traj``.
    plastic: move the hinges' rest angles by their plastic excess (False: elastic only).

  Returns:
    ``(outcome, new_state)``. Deterministic: the same inputs give the same outcome.
  """
  import mujoco
  m = csim.model
  p = csim.params
  n = csim.n_berries
  traj = np.asarray(traj, np.float64)
  if traj.ndim != 2 or traj.shape[1] != 7 or not 2 <= n_reach <= len(traj) or \
      not np.isfinite(traj).all():
    raise ValueError(f"execute_pick: traj must be finite (T, 7) with 2 <= n_reach <= T, got "
                     f"{traj.shape}, n_reach={n_reach}")
  if not 0 <= target < n:
    raise ValueError(f"execute_pick: target {target} is not a berry of this plant (n = {n})")
  ref, grip, phase = pick_controls(csim, traj, n_reach)
  d = _new_data(csim, state.qpos, state.rest, state.attached, ~state.present, q_arm=ref[0])
  ff = -m.actuator_biasprm[:7, 2] / m.actuator_gainprm[:7, 0]
  s = csim.substeps
  w = np.arange(1, s + 1) / s
  peak = np.zeros((4, n))
  # Per physics step this loop is Python around one mj_step; what it reads is taken from views
  # made once (the MjData arrays of fixed size), and the hinge extremes are kept over all of
  # qpos (the elementwise max/min of the hinges' entries is the same), so that the per-step
  # overhead stays small. Everything computed is what it was: the same floats, the same order.
  qpos, sensordata, ctrl, eq_active = d.qpos, d.sensordata, d.ctrl, d.eq_active
  sadr = csim.sensor_adr
  touch = (slice(int(sadr[0]), int(sadr[0]) + n) if n and
           np.array_equal(sadr, np.arange(sadr[0], sadr[0] + n)) else sadr)
  hq = csim.hinge_qadr
  qmax_all, qmin_all = np.full(m.nq, -np.inf), np.full(m.nq, np.inf)
  qmax_all[hq], qmin_all[hq] = state.rest, state.rest
  attached = state.attached.copy()
  present = state.present.copy()
  grasped = slipped = False
  broke = np.zeros(n, bool)
  g_eq = int(csim.grip_eq[target])
  fingers = np.array(sorted(int(g) for g in csim.finger_geom), np.int64)
  tgeom = int(csim.berry_geom[target])
  pen, pen_geoms = 0.0, (-1, -1)
  n_hold = len(traj) - 1          # the control step that ends the approach and the hold
  tcp_hold = centre_hold = np.full(3, np.nan)
  hold_capacity = p.hold_capacity
  for k in range(len(ref) - 1):
    a, b = ref[k], ref[k + 1]
    vel = ff * (b - a) / _model.CONTROL_DT
    ph = phase[k + 1]
    ctrl[7:9] = grip[k + 1]
    pk = peak[min(ph, 3)]   # the settle at the view pose counts as the return
    arm = [a + wj * (b - a) + vel for wj in w]
    for j in range(s):
      ctrl[:7] = arm[j]
      mujoco.mj_step(m, d)
      np.maximum(pk, sensordata[touch], out=pk)
      np.maximum(qmax_all, qpos, out=qmax_all)
      np.minimum(qmin_all, qpos, out=qmin_all)
      ncon = d.ncon
      if ncon:
        con = d.contact
        dist = con.dist
        i = int(dist.argmin())
        if -dist[i] > pen:
          pen = float(-dist[i])
          pen_geoms = (int(con.geom1[i]), int(con.geom2[i]))
      if k == n_hold - 1 and j == s - 1:
        tcp_hold = d.site_xpos[csim.tcp_site].copy()
        centre_hold = d.xpos[csim.berry_body[target]].copy()
      # Equality forces: the calyx joints break above detach_force, the grasp slips above its
      # hold capacity.
      f = _break_calyces(csim, d, attached, broke)
      if f is not None:
        if grasped and f[g_eq] > hold_capacity and eq_active[g_eq]:
          eq_active[g_eq] = 0
          slipped = True
      if ph == 1 and not grasped and present[target] and ncon:
        con = d.contact
        g1, g2 = con.geom1, con.geom2
        touching = set(g2[(g1 == tgeom) & np.isin(g2, fingers)].tolist()) | \
            set(g1[(g2 == tgeom) & np.isin(g1, fingers)].tolist())
        if len(touching) == 2:   # both pads on the target: the grasp is made, where it is
          mujoco.mj_kinematics(m, d)
          hp, hm = d.xpos[csim.hand_body], d.xmat[csim.hand_body].reshape(3, 3)
          bc = d.xpos[csim.berry_body[target]]
          m.eq_data[g_eq, 0:3] = 0.0
          m.eq_data[g_eq, 3:6] = hm.T @ (bc - hp)
          eq_active[g_eq] = 1
          grasped = True
  qmax, qmin = qmax_all[hq], qmin_all[hq]
  # The end: what is where.
  mujoco.mj_kinematics(m, d)
  held = bool(grasped and d.eq_active[g_eq] and not attached[target])
  ret_err = float(np.abs(d.qpos[:7] - ref[-1]).max())
  returned = ret_err <= p.return_tol
  picked = bool(held and returned and present[target])
  lost = present & ~attached & ~(np.arange(n) == target if picked else np.zeros(n, bool))
  all_peak = peak.max(0)
  dmg = present & (all_peak > p.bruise_force)
  new_present = present & ~lost
  picked_mask = state.picked.copy()
  if picked:
    new_present[target] = False
    picked_mask[target] = True
  rest = _plastic_rest(csim, state.rest, qmax, qmin) if plastic else state.rest.copy()
  # Let the plant come to rest with the arm gone (the next pick starts from a view pose), the
  # picked and the lost berries removed.
  qpos = d.qpos.copy()
  new = ClusterState(rest=rest, qpos=qpos, attached=attached & new_present,
                     present=new_present, picked=picked_mask, lost=state.lost | lost,
                     damaged=state.damaged | dmg)
  dset = _settled(csim, rest, steps=p.settle_steps * s, state=new)
  new = new.replace(qpos=dset.qpos.copy())
  before = berry_centres(csim, state)
  after = berry_centres(csim, new.replace(present=present))
  disp = np.where(present & new_present, np.linalg.norm(after - before, axis=1), 0.0)
  others = np.arange(n) != target
  err = float(np.linalg.norm(tcp_hold - centre_hold))
  phase_force = {nm: peak[i].copy() for i, nm in enumerate(("reach", "grasp", "pull",
                                                            "return"))}
  out = PickOutcome(
      target=int(target), picked=picked, target_damaged=bool(dmg[target]), tcp_error=err,
      target_force=float(all_peak[target]),
      max_other_force=float(all_peak[others & present].max(initial=0.0)),
      newly_damaged=tuple(int(i) for i in np.flatnonzero(dmg & others & ~state.damaged)),
      newly_lost=tuple(int(i) for i in np.flatnonzero(lost & others)), displacement=disp,
      grasped=grasped, detached=bool(broke[target]), slipped=slipped, returned=returned,
      return_error=ret_err, phase_force=phase_force, max_penetration=pen,
      penetration_geoms=tuple(mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, g) or "" for g in
                              pen_geoms if g >= 0))
  return out, new
