"""Physical plants: berries on compliant peduncles, leaves on compliant petioles, contacts on.

A :class:`PhysPlant` is a truss (static capsules) with berries hanging from it. Each berry is a
body whose frame sits at its peduncle's attachment on the truss, with two hinges (world x and
y axes) that carry a torsional spring and a damper, a thin capsule (the peduncle) and a sphere
(the berry). Leaves are bodies of the same kind (a capsule on two sprung hinges). Primitive
geoms only, so that MJX runs the same model as MuJoCo C.

Contacts: the distal arm capsules (``link5`` outwards, the hand and the welded-open fingers,
``contype=1 conaffinity=0``, see :func:`jaxpick.sim.arm_xml`) touch every plant geom
(``contype=0 conaffinity=1``); plant-plant contacts are filtered out by the same bits. Contacts
are frictionless (``condim=1``). The plant bodies are gravity-compensated, so a spring's rest
angle is the body's rest pose.

Each berry carries a ``touch`` sensor (a site 3 mm larger than the berry): the normal contact
force on it at every physics step, recorded along every executed reach.

Plasticity (so that pushed berries stay moved): each hinge is elastic up to
``PlantParams.yield_angle`` away from its rest angle; beyond that it yields, and after the
reach its rest angle (``qpos_spring``) has moved by the excess: ``r' = r + max(q_max - r -
y, 0) + min(q_min - r + y, 0)`` over the reach's physics steps. A small-strain elasto-plastic
rule (perfectly plastic beyond yield), an assumption, not a measured peduncle law.

Removed berries (picked or lost) are moved 20 m below their body (``geom_pos``), a model field
that both backends take at run time, so the model is compiled once per plant.

Execution backends: :func:`execute` with MuJoCo C (``mujoco.rollout``, all threads, float64)
or MJX (one jitted, vmapped ``lax.scan``; fusion pass off on CPU). Both return a
:class:`ExecTrace`; :func:`reach_outcome` turns a trace into what happened to the plant.
"""

from __future__ import annotations

import dataclasses
import functools
import time

import jax
import jax.numpy as jnp
import numpy as np

from jaxpick.sim import _collision, _kinematics as K, _model, _rollout, _scene

RIPE_RADIUS = _scene.BERRY_RADIUS   # 1.5 cm
UNRIPE_RADIUS = 0.010               # real unripe boxes are 0.65 of the ripe ones (median)
STEM_RADIUS = 0.002
LEAF_RADIUS = _scene.LEAF_RADIUS
TRUSS_RADIUS = 0.008
REMOVED_OFFSET = np.array([0.0, 0.0, -20.0])
_CONTACT = 'contype="0" conaffinity="1" condim="1"'


@dataclasses.dataclass(frozen=True)
class PlantParams:
  """Mechanical parameters of a plant (assumptions, stated in ``docs/pipeline.md``).

  Attributes:
    berry_density: kg/m^3 of the berry spheres (a 1.5 cm-radius ripe berry: 14 g).
    stiffness: N m/rad of each peduncle hinge. With a 10 cm peduncle a 1 cm sideways push at
      the berry needs about 0.02 N over its (gravity-compensated) rest.
    damping: N m s/rad of each peduncle hinge.
    bend_range: rad, how far a peduncle hinge can bend (the joint limit; beyond it the rest of
      the cluster holds the stem, and the arm presses the berry instead of moving it).
    leaf_stiffness, leaf_damping: the same for the leaves' petioles.
    yield_angle: rad, elastic limit of every hinge (plasticity, module docstring).
  """
  berry_density: float = 1000.0
  stiffness: float = 0.02
  damping: float = 0.002
  bend_range: float = 0.3
  leaf_stiffness: float = 0.05
  leaf_damping: float = 0.005
  yield_angle: float = 0.1


@dataclasses.dataclass(frozen=True)
class PickModel:
  """What counts as picked, damaged and lost.

  Attributes:
    bruise_force: N; a berry whose touch force exceeds it at any physics step is damaged.
      ASSUMPTION (no measured bruise force was verified for this project): 2 N, of the order
      of the grip forces reported as safe for strawberries; a parameter, varied in the report.
    detach_force: N; a berry pressed harder than this is pushed off its peduncle (lost).
      ASSUMPTION: 6 N (of the order of the detachment forces reported for strawberries; a
      parameter).
    grasp_tol: m; the tcp must end within this distance of the target berry's centre.
  """
  bruise_force: float = 1.5
  detach_force: float = 4.0
  grasp_tol: float = 0.015


@dataclasses.dataclass(frozen=True, eq=False)
class PhysPlant:
  """A physical plant in the robot base frame (m).

  Attributes:
    pivots: (n, 3) peduncle attachments on the truss; centres: (n, 3) berry centres at rest.
    radii: (n,) berry radii; ripe: (n,) bool.
    leaf_pivots, leaf_tips: (k, 3) each leaf's capsule (hinged at its pivot).
    truss: (s, 2, 3) static capsules (the bar the peduncles hang from, a pole).
    params: mechanics.
    name: a label (e.g. the generator seed).
  """
  pivots: np.ndarray
  centres: np.ndarray
  radii: np.ndarray
  ripe: np.ndarray
  leaf_pivots: np.ndarray
  leaf_tips: np.ndarray
  truss: np.ndarray
  params: PlantParams = PlantParams()
  name: str = ""

  def __post_init__(self):
    n = len(self.centres)
    for f, shape in (("pivots", (n, 3)), ("centres", (n, 3)), ("radii", (n,)),
                     ("leaf_pivots", (-1, 3)), ("leaf_tips", (-1, 3)), ("truss", (-1, 2, 3))):
      a = np.asarray(getattr(self, f), np.float64)
      if a.size == 0:
        a = a.reshape((0,) + shape[1:])
      if a.ndim != len(shape) or any(s not in (-1, t) for s, t in zip(shape, a.shape)) or \
          not np.all(np.isfinite(a)):
        raise ValueError(f"PhysPlant {self.name!r}.{f}: expected finite shape {shape}, got "
                         f"{a.shape}")
      object.__setattr__(self, f, a)
    object.__setattr__(self, "ripe", np.asarray(self.ripe, bool).reshape(n))
    if len(self.leaf_pivots) != len(self.leaf_tips):
      raise ValueError(f"PhysPlant {self.name!r}: {len(self.leaf_pivots)} leaf pivots for "
                       f"{len(self.leaf_tips)} tips")
    if np.any(self.radii <= 0):
      raise ValueError(f"PhysPlant {self.name!r}: berry radii must be > 0")

  @property
  def n_berries(self) -> int:
    return len(self.centres)

  @property
  def n_leaves(self) -> int:
    return len(self.leaf_pivots)


def _f(v) -> str:
  return " ".join(f"{float(x):.7g}" for x in np.ravel(v))


def plant_xml(plant: PhysPlant) -> tuple[str, str]:
  """``(worldbody, sensors)``: the plant's MJCF bodies and its ``<sensor>`` block."""
  p = plant.params
  body, sens = [], []
  hinge = ('<joint name="{n}_{a}" type="hinge" axis="{ax}" stiffness="{k:g}" damping="{c:g}" '
           'range="-{r:g} {r:g}" limited="true" armature="1e-6"/>')
  for i in range(plant.n_berries):
    piv, c, r = plant.pivots[i], plant.centres[i], plant.radii[i]
    rel = c - piv
    top = rel - r * rel / max(np.linalg.norm(rel), 1e-9)
    mass = p.berry_density * 4.0 / 3.0 * np.pi * r ** 3
    rgba = "0.85 0.1 0.1 1" if plant.ripe[i] else "0.55 0.8 0.3 1"
    body.append(
        f'<body name="pbody_{i}" pos="{_f(piv)}" gravcomp="1">'
        + hinge.format(n=f"ped_{i}", a="x", ax="1 0 0", k=p.stiffness, c=p.damping,
                       r=p.bend_range)
        + hinge.format(n=f"ped_{i}", a="y", ax="0 1 0", k=p.stiffness, c=p.damping,
                       r=p.bend_range)
        + f'<geom name="pstem_{i}" type="capsule" fromto="0 0 0 {_f(top)}" '
        f'size="{STEM_RADIUS:g}" mass="0.0005" {_CONTACT} rgba="0.2 0.6 0.2 1"/>'
        f'<geom name="pberry_{i}" type="sphere" pos="{_f(rel)}" size="{r:g}" '
        f'mass="{mass:.6g}" {_CONTACT} rgba="{rgba}"/>'
        f'<site name="ptouch_{i}" type="sphere" pos="{_f(rel)}" size="{r + 0.003:g}" '
        'rgba="0 0 0 0"/></body>')
    sens.append(f'<touch name="pforce_{i}" site="ptouch_{i}"/>')
  for i in range(plant.n_leaves):
    piv, tip = plant.leaf_pivots[i], plant.leaf_tips[i]
    body.append(
        f'<body name="pleafbody_{i}" pos="{_f(piv)}" gravcomp="1">'
        + hinge.format(n=f"pet_{i}", a="x", ax="1 0 0", k=p.leaf_stiffness, c=p.leaf_damping,
                       r=1.0)
        + hinge.format(n=f"pet_{i}", a="y", ax="0 1 0", k=p.leaf_stiffness, c=p.leaf_damping,
                       r=1.0)
        + f'<geom name="pleaf_{i}" type="capsule" fromto="0 0 0 {_f(tip - piv)}" '
        f'size="{LEAF_RADIUS:g}" mass="0.002" {_CONTACT} rgba="0.1 0.5 0.1 1"/></body>')
  for i, s in enumerate(plant.truss):
    body.append(f'<geom name="ptruss_{i}" type="capsule" fromto="{_f(s)}" '
                f'size="{TRUSS_RADIUS:g}" {_CONTACT} rgba="0.5 0.4 0.3 1"/>')
  return "\n    ".join(body), "<sensor>" + "".join(sens) + "</sensor>"


@dataclasses.dataclass(frozen=True, eq=False)
class PlantSim:
  """A compiled physical plant with the arm: the ``mujoco.MjModel`` and its index arrays.

  Attributes:
    plant: the plant; model: the compiled model (arm qpos first, then the plant hinges).
    plant_qadr: (npq,) qpos addresses of the plant hinges (berries first, 2 per berry).
    berry_geom, stem_geom: (n,) geom ids; leaf_geom: (k,); sensor_adr: (n,) touch sensors;
    touch_site: (n,) their sites.
    tcp_site: the ``tcp`` site id.
    substeps: physics steps per 30 Hz control step.
  """
  plant: PhysPlant
  model: object
  plant_qadr: np.ndarray
  berry_geom: np.ndarray
  stem_geom: np.ndarray
  leaf_geom: np.ndarray
  sensor_adr: np.ndarray
  touch_site: np.ndarray
  tcp_site: int
  substeps: int
  xml: str

  @property
  def n_plant_q(self) -> int:
    return len(self.plant_qadr)


def make_plant_sim(plant: PhysPlant, substeps: int = _model.DEFAULT_SUBSTEPS) -> PlantSim:
  """Compiles ``plant`` with the contact-enabled arm (``arm_xml(contacts=True)``)."""
  import mujoco
  wb, sensors = plant_xml(plant)
  xml = _model.arm_xml(substeps=substeps, scene_xml=wb, contacts=True)
  xml = xml.replace("</mujoco>", sensors + "\n</mujoco>", 1)
  m = mujoco.MjModel.from_xml_string(xml)
  gid = lambda name: mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, name)  # noqa: E731
  n, k = plant.n_berries, plant.n_leaves
  jnames = ([f"ped_{i}_{a}" for i in range(n) for a in "xy"]
            + [f"pet_{i}_{a}" for i in range(k) for a in "xy"])
  qadr = np.array([m.jnt_qposadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, j)]
                   for j in jnames], np.int64)
  sadr = np.array([m.sensor_adr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SENSOR,
                                                  f"pforce_{i}")] for i in range(n)], np.int64)
  return PlantSim(plant=plant, model=m, plant_qadr=qadr,
                  berry_geom=np.array([gid(f"pberry_{i}") for i in range(n)], np.int64),
                  stem_geom=np.array([gid(f"pstem_{i}") for i in range(n)], np.int64),
                  leaf_geom=np.array([gid(f"pleaf_{i}") for i in range(k)], np.int64),
                  sensor_adr=sadr,
                  touch_site=np.array([mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE,
                                                         f"ptouch_{i}") for i in range(n)],
                                      np.int64),
                  tcp_site=mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, _model.EE_NAME),
                  substeps=substeps, xml=xml)


@dataclasses.dataclass(frozen=True, eq=False)
class PlantState:
  """The plant between reaches (NumPy; a new record after every reach).

  Attributes:
    rest: (npq,) rest angle of every plant hinge (``qpos_spring``), rad.
    present: (n,) still on the plant; picked: (n,) harvested; lost: (n,) pushed off.
    damaged: (n,) bruised (on the plant or picked).
  """
  rest: np.ndarray
  present: np.ndarray
  picked: np.ndarray
  lost: np.ndarray
  damaged: np.ndarray

  def replace(self, **kw) -> "PlantState":
    return dataclasses.replace(self, **kw)


def initial_state(sim: PlantSim) -> PlantState:
  n = sim.plant.n_berries
  z = np.zeros(n, bool)
  return PlantState(rest=np.zeros(sim.n_plant_q), present=np.ones(n, bool), picked=z.copy(),
                    lost=z.copy(), damaged=z.copy())


def _model_fields(sim: PlantSim, state: PlantState):
  """``(qpos_spring, geom_pos, site_pos)`` of the model in ``state`` (removed berries and their
  touch sites moved away)."""
  m = sim.model
  qs = m.qpos0.copy()
  qs[sim.plant_qadr] = state.rest
  gp, sp = _base_pos(sim)
  gp, sp = gp.copy(), sp.copy()
  gone = ~state.present
  gp[sim.berry_geom[gone]] += REMOVED_OFFSET
  sp[sim.touch_site[gone]] += REMOVED_OFFSET
  return qs, gp, sp


def _base_pos(sim: PlantSim):
  base = getattr(sim, "_pos0", None)
  if base is None:
    base = (sim.model.geom_pos.copy(), sim.model.site_pos.copy())
    object.__setattr__(sim, "_pos0", base)
  return base


def _apply(sim: PlantSim, state: PlantState) -> None:
  """Writes ``state`` into the MuJoCo C model (qpos_spring, removed berries)."""
  qs, gp, sp = _model_fields(sim, state)
  sim.model.qpos_spring[:] = qs
  sim.model.geom_pos[:] = gp
  sim.model.site_pos[:] = sp


def rest_geometry(sim: PlantSim, state: PlantState, q_arm=None) -> dict[str, np.ndarray]:
  """World positions at rest in ``state``: ``centres`` (n, 3), ``stems`` (n, 2, 3) (pivot ->
  berry top), ``leaves`` (k, 2, 3), from ``mj_kinematics``."""
  import mujoco
  m = sim.model
  _apply(sim, state)
  d = mujoco.MjData(m)
  d.qpos[:7] = _model.HOME_Q if q_arm is None else q_arm
  d.qpos[sim.plant_qadr] = state.rest
  mujoco.mj_kinematics(m, d)
  centres = d.geom_xpos[sim.berry_geom].copy()
  centres[~state.present] = sim.plant.centres[~state.present]   # not there: report the original
  stems = np.stack([_seg(m, d, g) for g in sim.stem_geom]) if len(sim.stem_geom) else \
      np.zeros((0, 2, 3))
  leaves = np.stack([_seg(m, d, g) for g in sim.leaf_geom]) if len(sim.leaf_geom) else \
      np.zeros((0, 2, 3))
  return {"centres": centres, "stems": stems, "leaves": leaves}


def _seg(m, d, g) -> np.ndarray:
  c, r = d.geom_xpos[g], d.geom_xmat[g].reshape(3, 3)
  h = m.geom_size[g, 1] * r[:, 2]
  return np.stack([c - h, c + h])


def plant_scene(sim: PlantSim, state: PlantState) -> _scene.PlantScene:
  """The plant at rest in ``state`` as a :class:`jaxpick.sim.PlantScene` (what the camera
  and the planner see; one berry radius, the ripe one)."""
  g = rest_geometry(sim, state)
  return _scene.PlantScene(berries=g["centres"], stems=g["stems"], leaves=g["leaves"],
                           support=sim.plant.truss, support_radius=TRUSS_RADIUS)


@dataclasses.dataclass(frozen=True, eq=False)
class ExecTrace:
  """Executed reaches (leading axis N), from either backend.

  Attributes:
    q_arm: (N, T, 7) arm angles at the control instants.
    force: (N, T, n) largest touch force on each berry over each control step's substeps, N.
    plant_q_max, plant_q_min: (N, npq) extreme plant hinge angles over all physics steps.
    q_final: (N, nq) the full configuration at the end.
    tcp_final: (N, 3); centres_final: (N, n, 3) berry centres at the end.
  """
  q_arm: np.ndarray
  force: np.ndarray
  plant_q_max: np.ndarray
  plant_q_min: np.ndarray
  q_final: np.ndarray
  tcp_final: np.ndarray
  centres_final: np.ndarray


def _initial_qpos(sim: PlantSim, state: PlantState, q0: np.ndarray) -> np.ndarray:
  """(N, nq) start configurations: arm at ``q0`` (N, 7), plant at rest."""
  qpos = np.repeat(sim.model.qpos0[None].copy(), len(q0), 0)
  qpos[:, :7] = q0
  qpos[:, sim.plant_qadr] = state.rest
  return qpos


def _finish(sim: PlantSim, q_final: np.ndarray, **kw) -> ExecTrace:
  import mujoco
  m = sim.model
  d = mujoco.MjData(m)
  tcp, cen = [], []
  for q in q_final:
    d.qpos[:] = q
    mujoco.mj_kinematics(m, d)
    tcp.append(d.site_xpos[sim.tcp_site].copy())
    cen.append(d.geom_xpos[sim.berry_geom].copy())
  n = len(q_final)
  return ExecTrace(q_final=q_final, tcp_final=np.array(tcp).reshape(n, 3),
                   centres_final=np.array(cen).reshape(n, sim.plant.n_berries, 3), **kw)


MJX_MIN_BATCH = 4096
"""Smallest batch for which ``backend="auto"`` considers an accelerator backend (MJX-JAX or MuJoCo
Warp) at all; below it MuJoCo C runs. **A threshold set by judgement, not a measured crossover.**
What was measured (``docs/benchmarks.md``, "Contact-rich rollouts on the GPU"): on one H200 at
N = 1,280 tuned MJX-JAX ran the whole contact-rich rollout at 1.08x the ``mujoco.rollout`` call on
16 host threads, against a C call timed once, cold, with its 2 GB of outputs allocated inside the
call; the "1.3x at N = 8,192" that this threshold was first set from was never a rollout (8,192 over
one isolated ``mjx.step`` of the profile, against C at N = 1,280). MJX-JAX also compiles for 25-30 s
per new batch shape. So the GPU backends are not chosen for the small batches where their lead, if
any, would not pay for the compilation."""

MEASURED_CONTACT_RATES: dict[str, dict[int, float]] = {
    "mujoco": {1280: 4.25e5},
    "mjx": {1280: 4.60e5},
}
"""Physics substeps per second of the contact-rich reach batch (``docs/benchmarks.md``,
"Contact-rich rollouts on the GPU"), by backend and batch size N, on one lent NVIDIA H200 / H100
with ``mujoco.rollout`` on its 16 host threads: MuJoCo C ``"mujoco"`` (the ``rollout`` call as
:func:`execute` makes it), tuned MJX-JAX ``"mjx"`` (:data:`TUNED_MJX`) and MuJoCo Warp ``"warp"``.
:func:`explain_backend` picks from these."""


@dataclasses.dataclass(frozen=True)
class BackendChoice:
  """What ``backend="auto"`` resolved to, and why.

  Attributes:
    backend: ``"mujoco"``, ``"mjx"`` or ``"warp"``.
    reason: one line: the rule that decided, with the measured rates it compared.
    rates: estimated physics substeps/s of each backend considered at this batch size.
  """
  backend: str
  reason: str
  rates: dict


def _rate_at(table: dict[int, float], n: int) -> float:
  """A backend's rate at batch size ``n`` from its measured sizes: linear in log N between
  them, the nearest measured value beyond them."""
  ns = sorted(table)
  if n <= ns[0]:
    return table[ns[0]]
  if n >= ns[-1]:
    return table[ns[-1]]
  lo = max(k for k in ns if k <= n)
  hi = min(k for k in ns if k >= n)
  if lo == hi:
    return table[lo]
  w = (np.log(n) - np.log(lo)) / (np.log(hi) - np.log(lo))
  return float((1 - w) * table[lo] + w * table[hi])


def explain_backend(n_trajectories: int, platform: str | None = None, *,
                    available: tuple[str, ...] | None = None,
                    rates: dict[str, dict[int, float]] | None = None) -> BackendChoice:
  """The backend ``backend="auto"`` runs for a batch of contact-rich reaches, and why.

  - On CPU: MuJoCo C (faster there at every batch size; MJX-JAX and Warp's CPU device are
    far slower).
  - On an accelerator, below :data:`MJX_MIN_BATCH` trajectories: MuJoCo C.
  - Otherwise the backend with the highest measured rate at this batch size
    (:data:`MEASURED_CONTACT_RATES`, between measured sizes interpolated in log N, beyond
    them held), among those ``available`` (default: MuJoCo C and MJX-JAX, and MuJoCo Warp
    where warp imports).

  Args:
    n_trajectories: the batch size N.
    platform: JAX's platform name (default: JAX's default backend).
    available: the backends that may be chosen.
    rates: a table like :data:`MEASURED_CONTACT_RATES` (the default).

  Raises:
    ValueError: a negative batch size.
  """
  if n_trajectories < 0:
    raise ValueError(f"jaxpick.sim.choose_backend: n_trajectories must be >= 0, got "
                     f"{n_trajectories}")
  platform = jax.default_backend() if platform is None else platform
  if platform == "cpu":
    return BackendChoice("mujoco", "on CPU MuJoCo C is the fastest backend", {})
  if n_trajectories < MJX_MIN_BATCH:
    return BackendChoice("mujoco", f"{n_trajectories} trajectories < MJX_MIN_BATCH = "
                         f"{MJX_MIN_BATCH}: MuJoCo C", {})
  rates = MEASURED_CONTACT_RATES if rates is None else rates
  if available is None:
    from jaxpick.sim import _warp
    available = ("mujoco", "mjx") + (("warp",) if _warp.warp_available() else ())
  est = {b: _rate_at(rates[b], n_trajectories) for b in available if rates.get(b)}
  if not est:
    return BackendChoice("mujoco", "no measured rate for any available backend: MuJoCo C",
                         {})
  best = max(est, key=est.get)
  listed = ", ".join(f"{b} {r:.3g}" for b, r in sorted(est.items(), key=lambda x: -x[1]))
  return BackendChoice(best, f"fastest measured at N = {n_trajectories} (physics steps/s: "
                       f"{listed})", est)


def choose_backend(backend: str, n_trajectories: int, platform: str | None = None) -> str:
  """Resolves an execution backend: ``"mjx"``, ``"mujoco"`` and ``"warp"`` stay as they are;
  ``"auto"`` is :func:`explain_backend`'s choice (the fastest measured backend for the batch
  size on an accelerator, MuJoCo C on CPU and for small batches).

  Raises:
    ValueError: an unknown backend, or a negative batch size.
  """
  if n_trajectories < 0:
    raise ValueError(f"jaxpick.sim.choose_backend: n_trajectories must be >= 0, got "
                     f"{n_trajectories}")
  if backend in ("mjx", "mujoco", "warp"):
    return backend
  if backend != "auto":
    raise ValueError(f"jaxpick.sim.execute: backend must be 'auto', 'mujoco', 'mjx' or 'warp', "
                     f"got {backend!r}")
  return explain_backend(n_trajectories, platform).backend


def _cached_executor(sim: PlantSim, backend: str = "mjx"):
  """One :func:`make_mjx_executor` (or :func:`jaxpick.sim.make_warp_executor`) per plant,
  kept on the ``PlantSim``, so repeated ``execute`` calls compile once per batch shape."""
  attr = f"_{backend}_fn"
  fn = getattr(sim, attr, None)
  if fn is None:
    if backend == "warp":
      from jaxpick.sim import _warp
      fn = _warp.make_warp_executor(sim)
    else:
      fn = make_mjx_executor(sim)
    object.__setattr__(sim, attr, fn)
  return fn


def rollout_inputs(sim: PlantSim, state: PlantState, trajectories):
  """What :func:`execute` hands ``mujoco.rollout``: writes ``state`` into ``sim.model`` and
  returns ``(initial_state (N, nstate), control (N, (T - 1) * substeps, nu))``, the full
  physics state (``mjSTATE_FULLPHYSICS``) at rest at ``trajectories[:, 0]`` and the servo
  targets. For benchmarks that time the ``rollout`` call themselves."""
  import mujoco
  traj = np.asarray(trajectories, np.float64)
  m = sim.model
  _apply(sim, state)
  spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
  d0 = mujoco.MjData(m)
  qpos0 = _initial_qpos(sim, state, traj[:, 0])
  state0 = np.empty((len(traj), mujoco.mj_stateSize(m, spec)))
  for i in range(len(traj)):
    mujoco.mj_resetData(m, d0)
    d0.qpos[:] = qpos0[i]
    d0.ctrl[:] = traj[i, 0]
    mujoco.mj_getState(m, d0, state0[i], spec)
  return state0, _rollout.control_targets(traj, sim.substeps, _rollout.feedforward_gain(m))


def executor_args(sim: PlantSim, state: PlantState):
  """``(qpos_spring (nq,), geom_pos (ngeom, 3), site_pos (nsite, 3), rest (npq,))``: the plant
  state arguments that :func:`make_mjx_executor`'s and
  :func:`jaxpick.sim.make_warp_executor`'s functions take after the trajectories."""
  qs, gp, sp = _model_fields(sim, state)
  return qs, gp, sp, state.rest


def trace_from_executor(sim: PlantSim, outputs) -> ExecTrace:
  """The :class:`ExecTrace` of an MJX or Warp executor's ``(q_arm, force, plant_q_max,
  plant_q_min, q_final)`` (final tcp and berry positions by MuJoCo C kinematics)."""
  q, f, qmax, qmin, qfin = (np.asarray(x, np.float64) for x in outputs)
  return _finish(sim, qfin, q_arm=q, force=f, plant_q_max=qmax, plant_q_min=qmin)


def execute(sim: PlantSim, state: PlantState, trajectories, *, backend: str = "mujoco",
            nthread: int | None = None, mjx_fn=None, timing: dict | None = None) -> ExecTrace:
  """Executes N joint trajectories against the plant in ``state`` (contacts on).

  Each starts at rest at ``trajectories[i, 0]`` with the plant at rest; the servo targets are
  those of :func:`jaxpick.sim.validate` (first-order hold, velocity feedforward).

  Args:
    sim: the compiled plant (:func:`make_plant_sim`).
    state: the plant's state (rest angles, removed berries).
    trajectories: (N, T, 7) joint references at 30 Hz.
    backend: ``"mujoco"`` (C ``mujoco.rollout``, float64, all threads), ``"mjx"``,
      ``"warp"`` (MuJoCo Warp, :func:`jaxpick.sim.make_warp_executor`; needs warp-lang), or
      ``"auto"`` (:func:`explain_backend`: on an accelerator, for batches of at least
      :data:`MJX_MIN_BATCH` trajectories, the fastest measured backend; else MuJoCo C).
    nthread: threads of the C backend.
    mjx_fn: a compiled executor from :func:`make_mjx_executor` (or, for ``"warp"``,
      :func:`jaxpick.sim.make_warp_executor`; built when None).
    timing: a dict that receives ``"sim_s"``, the wall time of the simulator call alone
      (``mujoco.rollout``'s ``rollout`` call, or the MJX executor until its results are
      ready), without the Python setup around it; with ``backend="auto"`` also ``"backend"``
      and ``"backend_reason"`` (:func:`explain_backend`: which backend ran, and why).

  Returns:
    An :class:`ExecTrace`.
  """
  traj = np.asarray(trajectories, np.float64)
  if traj.ndim != 3 or traj.shape[2] != 7 or traj.shape[1] < 2 or not np.isfinite(traj).all():
    raise ValueError(f"jaxpick.sim.execute: trajectories must be finite (N, T >= 2, 7), got "
                     f"{traj.shape}")
  if backend == "auto":
    choice = explain_backend(len(traj))
    if timing is not None:
      timing.update(backend=choice.backend, backend_reason=choice.reason)
    backend = choice.backend
  else:
    backend = choose_backend(backend, len(traj))
  given = getattr(mjx_fn, "jaxpick_backend", "mjx") if mjx_fn is not None else None
  if backend == "warp":
    fn = mjx_fn if given == "warp" else _cached_executor(sim, "warp")
    qs, gp, sp = _model_fields(sim, state)
    tm = {}
    out = fn(traj, qs, gp, sp, state.rest, timing=tm)
    if timing is not None:
      timing.update(tm)
    return trace_from_executor(sim, out)
  if backend == "mjx":
    fn = mjx_fn if given == "mjx" else _cached_executor(sim)
    qs, gp, sp = _model_fields(sim, state)
    args = jax.block_until_ready(tuple(jnp.asarray(x, jnp.float32)
                                       for x in (traj, qs, gp, sp, state.rest)))
    t0 = time.perf_counter()
    out = jax.block_until_ready(fn(*args))
    if timing is not None:
      timing["sim_s"] = time.perf_counter() - t0
    return trace_from_executor(sim, out)
  import mujoco
  from mujoco import rollout as mj_rollout
  m = sim.model
  n, t, _ = traj.shape
  s = sim.substeps
  nthread = nthread or _rollout._nthread()
  state0, ctrl = rollout_inputs(sim, state, traj)
  datas = [mujoco.MjData(m) for _ in range(min(nthread, n))]
  with mj_rollout.Rollout(nthread=len(datas)) as ro:
    t0 = time.perf_counter()
    st, sd = ro.rollout(m, datas, state0, ctrl)
    if timing is not None:
      timing["sim_s"] = time.perf_counter() - t0
  qpos = st[..., 1:1 + m.nq]                                  # (N, (T-1) s, nq)
  pq = qpos[..., sim.plant_qadr]
  q_arm = np.concatenate([traj[:, :1], qpos[:, s - 1::s, :7]], 1)
  f = sd[..., sim.sensor_adr].reshape(n, t - 1, s, -1).max(2)
  f = np.concatenate([np.zeros((n, 1, f.shape[-1])), f], 1)
  qmax = np.maximum(pq.max(1), state.rest[None])
  qmin = np.minimum(pq.min(1), state.rest[None])
  return _finish(sim, qpos[:, -1], q_arm=q_arm, force=f, plant_q_max=qmax, plant_q_min=qmin)


@dataclasses.dataclass(frozen=True)
class MjxOptions:
  """MJX-only settings of the contact solver and collision (MuJoCo C keeps the model's own).

  MJX-JAX has static shapes: it runs the narrow phase on every candidate geom pair and the
  solver's ``while_loop`` on every constraint row at every step, and under ``vmap`` the loop
  runs until the slowest trajectory of the batch has converged. These settings bound that
  work. ``docs/benchmarks.md`` ("MJX-JAX tuned against MuJoCo C") measures each against MuJoCo C.

  Attributes:
    iterations: solver iterations (MuJoCo's ``opt.iterations``); None keeps the model's (100).
    ls_iterations: line-search iterations (``opt.ls_iterations``); None keeps the model's (50).
    solver: ``"newton"``, ``"cg"`` or None (the model's: Newton).
    max_geom_pairs: MJX's ``max_geom_pairs`` numeric: per geom-type group, only the k pairs
      with the smallest bounding-sphere gap go through the narrow phase (-1: all).
    max_contact_points: MJX's ``max_contact_points``: only the k deepest contacts enter the
      solver (-1: all).
    hand_only: only the hand and finger capsules touch the plant (``link5``-``link7`` do not).
    stems: the peduncle capsules take part in contacts.
  """
  iterations: int | None = None
  ls_iterations: int | None = None
  solver: str | None = None
  max_geom_pairs: int = -1
  max_contact_points: int = -1
  hand_only: bool = False
  stems: bool = True

  def __post_init__(self):
    if self.solver not in (None, "newton", "cg"):
      raise ValueError(f"MjxOptions.solver must be 'newton', 'cg' or None, got {self.solver!r}")
    for f in ("iterations", "ls_iterations"):
      v = getattr(self, f)
      if v is not None and v < 1:
        raise ValueError(f"MjxOptions.{f} must be >= 1 or None, got {v}")
    for f in ("max_geom_pairs", "max_contact_points"):
      if getattr(self, f) == 0 or getattr(self, f) < -1:
        raise ValueError(f"MjxOptions.{f} must be -1 (all) or >= 1, got {getattr(self, f)}")


REFERENCE_MJX = MjxOptions()
"""The model's own settings (Newton, 100 iterations, 50 line-search iterations, every pair)."""
TUNED_MJX = MjxOptions(iterations=4, ls_iterations=8, max_contact_points=16)
"""The default of :func:`make_mjx_executor`: the fastest setting of the issue-14 sweep that keeps
the outcome agreement with MuJoCo C (``docs/benchmarks.md``, "MJX-JAX tuned against MuJoCo C"): 4
Newton iterations, 8 line-search iterations, the 16 deepest of the 234 candidate contacts. On one
H200, 20 candidates x 64 samples x 200 steps of plant 5: 4.43 s against 11.12 s with the model's own
settings (2.5x), picked outcome agreement with C 0.988 (0.991 for the model's settings),
target-damage and neighbour-damage agreement 1.000 for both."""


def mjx_model_for(sim: PlantSim, options: MjxOptions = REFERENCE_MJX):
  """The ``mujoco.MjModel`` that MJX runs for ``sim`` under ``options`` (a new model; the C
  backend keeps ``sim.model``). Same bodies, geoms, sites and sensors, so every index of
  ``sim`` holds."""
  import mujoco
  xml = sim.xml
  numerics = [(k, getattr(options, k)) for k in ("max_geom_pairs", "max_contact_points")
              if getattr(options, k) > 0]
  if numerics:
    custom = "<custom>" + "".join(f'<numeric name="{k}" data="{v}"/>' for k, v in numerics) + \
        "</custom>"
    xml = xml.replace("</mujoco>", custom + "\n</mujoco>", 1)
  m = apply_solver_options(mujoco.MjModel.from_xml_string(xml), options)
  off = []
  if options.hand_only:
    for g in range(m.ngeom):
      body = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, m.geom_bodyid[g])
      if m.geom_contype[g] and body in ("link5", "link6", "link7"):
        off.append(g)
    m.geom_contype[off] = 0
  if not options.stems:
    m.geom_conaffinity[sim.stem_geom] = 0
  return m


def apply_solver_options(m, options):
  """Sets ``options``' ``iterations``, ``ls_iterations`` and ``solver`` (``"newton"`` or
  ``"cg"``; None keeps the model's) on the MuJoCo model ``m``, and returns it. Shared by the
  MJX and the Warp executors."""
  import mujoco
  if options.iterations is not None:
    m.opt.iterations = options.iterations
  if options.ls_iterations is not None:
    m.opt.ls_iterations = options.ls_iterations
  if options.solver is not None:
    m.opt.solver = {"newton": mujoco.mjtSolver.mjSOL_NEWTON,
                    "cg": mujoco.mjtSolver.mjSOL_CG}[options.solver]
  return m


def make_mjx_executor(sim: PlantSim, options: MjxOptions | None = None):
  """The batched MJX executor of a plant: ``(traj (N, T, 7), qpos_spring (nq,), geom_pos
  (ngeom, 3), site_pos (nsite, 3), rest (npq,)) -> (q_arm, force, plant_q_max, plant_q_min,
  q_final)``, one jit
  (fusion pass off on CPU, ``NOTES.md``); the plant's state is a traced argument, so it
  compiles once per plant and trajectory shape.

  Args:
    sim: the compiled plant.
    options: MJX solver / collision settings (:class:`MjxOptions`); None: :data:`TUNED_MJX`.
      :data:`REFERENCE_MJX` runs the model's own settings.
  """
  mjx = _rollout.import_mjx()
  options = TUNED_MJX if options is None else options
  with _rollout.mjx_numpy_config():
    mx0 = mjx.put_model(mjx_model_for(sim, options))
  ff_np = _rollout.feedforward_gain(sim.model)
  s = sim.substeps
  qadr = jnp.asarray(sim.plant_qadr)
  sadr = jnp.asarray(sim.sensor_adr)

  def one(traj, qpos_spring, geom_pos, site_pos, rest):
    with _rollout.mjx_numpy_config():
      mx = mx0.replace(qpos_spring=qpos_spring, geom_pos=geom_pos, site_pos=site_pos)
      d = mjx.make_data(mx)
      dt_ = d.qpos.dtype
      traj = traj.astype(dt_)
      ff = jnp.asarray(ff_np, dt_)
      qpos = d.qpos.at[:7].set(traj[0]).at[qadr].set(rest.astype(dt_))
      d = d.replace(qpos=qpos, qvel=jnp.zeros_like(d.qvel), ctrl=traj[0])
      out = jax.eval_shape(lambda x: mjx.step(mx, x), d)
      d = jax.tree.map(lambda x, o: x.astype(o.dtype), d, out)
      w = jnp.arange(1, s + 1, dtype=dt_) / s

      def control_step(carry, ab):
        d, qmax, qmin = carry
        a, b = ab
        vel = ff * (b - a) / _model.CONTROL_DT

        def physics_step(c, wj):
          d, qmax, qmin, fmax = c
          d = mjx.step(mx, d.replace(ctrl=a + wj * (b - a) + vel))
          pq = d.qpos[qadr]
          return (d, jnp.maximum(qmax, pq), jnp.minimum(qmin, pq),
                  jnp.maximum(fmax, d.sensordata[sadr])), None

        f0 = jnp.zeros(sadr.shape, dt_)
        (d, qmax, qmin, fmax), _ = jax.lax.scan(physics_step, (d, qmax, qmin, f0), w)
        return (d, qmax, qmin), (d.qpos[:7], fmax)

      r = rest.astype(dt_)
      (d, qmax, qmin), (q, f) = jax.lax.scan(control_step, (d, r, r), (traj[:-1], traj[1:]))
      q = jnp.concatenate([traj[:1], q], 0)
      f = jnp.concatenate([jnp.zeros_like(f[:1]), f], 0)
      return q, f, qmax, qmin, d.qpos

  return K.cpu_safe_jit(jax.vmap(one, in_axes=(0, None, None, None, None)))


@dataclasses.dataclass(frozen=True)
class ReachOutcome:
  """What one executed reach did to the plant.

  Attributes:
    target: the berry aimed at; picked: it was harvested (grasp reached, not pushed off).
    target_damaged: its peak force exceeded the bruise threshold.
    tcp_error: m, tcp to the target's centre at the end.
    target_force: N, peak touch force on the target; max_other_force: N, on any other berry.
    newly_damaged, newly_lost: berries (other than a picked target) damaged / lost by it.
    displacement: (n,) how far each berry's rest centre moved, m.
  """
  target: int
  picked: bool
  target_damaged: bool
  tcp_error: float
  target_force: float
  max_other_force: float
  newly_damaged: tuple
  newly_lost: tuple
  displacement: np.ndarray

  @property
  def disturbance(self) -> float:
    """The oracle's cost: damaged + lost neighbours first, then centimetres moved."""
    others = np.delete(self.displacement, self.target)
    return 10.0 * (len(self.newly_damaged) + len(self.newly_lost)) + 100.0 * float(others.sum())


def reach_outcome(sim: PlantSim, state: PlantState, trace: ExecTrace, row: int, target: int,
                  pick: PickModel = PickModel()) -> tuple[ReachOutcome, PlantState]:
  """Applies row ``row`` of ``trace`` (a reach aimed at berry ``target``) to ``state``.

  - Peak touch force above ``pick.bruise_force``: damaged; above ``pick.detach_force``: lost
    (pushed off the peduncle, removed).
  - The target is picked when it is present and not lost and the tcp ends within
    ``pick.grasp_tol`` of its centre (then removed); a picked berry that was pressed above the
    bruise threshold counts as damaged.
  - Every hinge's rest angle moves by its plastic excess (module docstring).

  Returns:
    ``(outcome, new_state)``.
  """
  p = sim.plant.params
  present = state.present.copy()
  peak = trace.force[row].max(0)
  dmg = present & (peak > pick.bruise_force)
  lost = present & (peak > pick.detach_force)
  err = float(np.linalg.norm(trace.tcp_final[row] - trace.centres_final[row, target]))
  picked = bool(present[target] and not lost[target] and err <= pick.grasp_tol)
  y = p.yield_angle
  rest = (state.rest + np.maximum(trace.plant_q_max[row] - state.rest - y, 0.0)
          + np.minimum(trace.plant_q_min[row] - state.rest + y, 0.0))
  nb2 = 2 * sim.plant.n_berries
  rest[:nb2] = np.clip(rest[:nb2], -p.bend_range, p.bend_range)
  rest[nb2:] = np.clip(rest[nb2:], -1.0, 1.0)
  new_present = present & ~lost
  picked_mask = state.picked.copy()
  if picked:
    new_present[target] = False
    picked_mask[target] = True
  new = PlantState(rest=rest, present=new_present, picked=picked_mask, lost=state.lost | lost,
                   damaged=state.damaged | dmg)
  before = rest_geometry(sim, state)["centres"]
  after = rest_geometry(sim, new.replace(present=present))["centres"]
  disp = np.where(present, np.linalg.norm(after - before, axis=1), 0.0)
  others = np.arange(sim.plant.n_berries) != target
  out = ReachOutcome(
      target=int(target), picked=picked, target_damaged=bool(dmg[target]), tcp_error=err,
      target_force=float(peak[target]),
      max_other_force=float(peak[others & present].max(initial=0.0)),
      newly_damaged=tuple(int(i) for i in np.flatnonzero(dmg & others & ~state.damaged)),
      newly_lost=tuple(int(i) for i in np.flatnonzero(lost & others)), displacement=disp)
  return out, new


# --------------------------------------------------------------------------------------------
# Planner's clearance test against a plant given as traced arrays (no recompilation per plant).

ENV_BUDGET = 96
"""Plant capsules the clearance test takes (padded): berries + stems + leaves + truss."""
ENV_BUCKETS = (32, 64, ENV_BUDGET)
"""The padded sizes :func:`plant_clearance` compiles for: the smallest that holds the plant
(a benchmark plant has 15-26 capsules, so most take 32, a third of the work of 96)."""


@functools.lru_cache(maxsize=1)
def _arm_geometry():
  g = _collision.geometry_for("")
  idx = np.array([i for i, n in enumerate(g.arm_names)
                  if n.split("_c")[0] in _model.CONTACT_BODIES or "finger" in n], np.int64)
  return (g.arm_body[idx], g.arm_p0[idx], g.arm_p1[idx], g.arm_r[idx])


@jax.jit
def _clearance(q, e0, e1, er, keep):
  body, p0, p1, r = _arm_geometry()
  dt = q.dtype

  def one(x):
    xpos, xmat = K.body_poses(x)
    a0 = xpos[body] + jnp.einsum("nij,nj->ni", xmat[body], jnp.asarray(p0, dt))
    a1 = xpos[body] + jnp.einsum("nij,nj->ni", xmat[body], jnp.asarray(p1, dt))
    d = (_collision.segment_distance(a0[:, None], a1[:, None], e0[None], e1[None])
         - jnp.asarray(r, dt)[:, None] - er[None])
    return jnp.min(jnp.where(keep[None], d, jnp.inf))

  return jnp.min(jax.vmap(jax.vmap(one))(q), axis=1)


def plant_clearance(trajectories, scene: _scene.PlantScene, *, exclude=None,
                    present=None) -> np.ndarray:
  """Smallest surface distance (N,) of the contact capsules of the arm (``CONTACT_BODIES`` and
  the fingers) to the plant ``scene`` along each trajectory (N, T, 7), m.

  The plant is a traced argument padded to the smallest of :data:`ENV_BUCKETS` that holds
  it (at most :data:`ENV_BUDGET` capsules), so this compiles at most three times per
  trajectory shape, whatever the plant; the padding (far away, masked) never changes the
  result. ``exclude``: berry indices left out (with
  their stems; e.g. the target); ``present``: (n,) bool, berries still there.
  """
  n = scene.n_berries
  keep_b = np.ones(n, bool) if present is None else np.asarray(present, bool).copy()
  if exclude is not None:
    keep_b[np.asarray(exclude, np.int64)] = False
  segs = [np.stack([scene.berries, scene.berries], 1), scene.stems, scene.leaves, scene.support]
  rads = [np.full(n, scene.berry_radius), np.full(n, scene.stem_radius),
          np.full(len(scene.leaves), scene.leaf_radius),
          np.full(len(scene.support), scene.support_radius)]
  keep = np.concatenate([keep_b, keep_b, np.ones(len(scene.leaves) + len(scene.support), bool)])
  seg = np.concatenate(segs, 0)
  rad = np.concatenate(rads)
  if len(seg) > ENV_BUDGET:
    raise ValueError(f"plant_clearance: {len(seg)} plant capsules, more than ENV_BUDGET = "
                     f"{ENV_BUDGET}")
  pad = next(b for b in ENV_BUCKETS if b >= len(seg)) - len(seg)
  seg = np.concatenate([seg, np.full((pad, 2, 3), 100.0)], 0)
  rad = np.concatenate([rad, np.zeros(pad)])
  keep = np.concatenate([keep, np.zeros(pad, bool)])
  q = jnp.asarray(np.asarray(trajectories), jnp.float32)
  return np.asarray(_clearance(q, jnp.asarray(seg[:, 0], jnp.float32),
                               jnp.asarray(seg[:, 1], jnp.float32),
                               jnp.asarray(rad, jnp.float32), jnp.asarray(keep)), np.float64)
