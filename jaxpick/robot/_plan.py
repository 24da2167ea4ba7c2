"""From one camera frame (detections, depth, calibration, joint state) to a validated Franka
trajectory.

:func:`plan_pick` back-projects every detection with a depth to the robot base frame,
schedules the ripe berries, and for the first scheduled berry with a usable depth plans a
reach with the pipeline's ProMP library (:func:`jaxpick.pipeline.plan_reach`: goal-
conditioned samples). Every candidate (the conditioned mean and the samples) is then

1. started exactly at the measured joint state (an offset that fades out with minimum-jerk
   timing; the pipeline clips the start 2 mrad inside the joint limits, and the Panda's home
   pose lies 1.8 mrad from joint 4's limit),
2. validated as written, at 30 Hz, by :func:`jaxpick.sim.validate` (MuJoCo rollout of the
   arm's position servos: joint limits, peak velocity, acceleration and servo torque, tracking
   error, final distance, self, floor and optional plant collisions), and
3. for the controller, interpolated to 1 kHz by a quintic spline that starts and ends at rest
   (zero velocity and acceleration, as libfranka's motion generators require) and checked
   against the Franka's joint position, velocity, acceleration and jerk limits, and against
   its torque and torque-rate limits with the **joint torque estimated by inverse dynamics**
   of the arm model (``mujoco.mj_inverse`` on the menagerie Panda's inertias with armature and
   joint damping, plus gravity: ``tau = M(q) qdd + c(q, qd) + g(q) + D qd``; friction and the
   gripper's payload are not modelled).

The valid candidate closest to the goal is chosen; the others are returned with the reason
each was rejected. When no candidate of the tried berries passes, :class:`PlanRefused` is
raised: nothing that failed validation is returned as a plan.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

import jax
import jax.numpy as jnp
import numpy as np

from jaxpick import pipeline, sim
from jaxpick.data import Scene
from jaxpick.robot._camera import BoxDepth, Intrinsics, deproject
from jaxpick.robot._detections import Detections, fill_occlusion

CONTROLLER_RATE = 1000.0  # Hz, libfranka's control loop
# Franka Emika Panda limits (libfranka "Robot and interface specifications").
JERK_LIMITS = np.array([7500.0, 3750.0, 5000.0, 6250.0, 7500.0, 10000.0, 10000.0])  # rad/s^3
TORQUE_RATE_LIMIT = 1000.0  # Nm/s
MAX_INTERPOLATION_DEVIATION = 2e-3  # rad: 1 kHz spline vs the validated 30 Hz path
_camera_pose = jax.jit(sim.camera_pose, static_argnums=1)
_fk = jax.jit(sim.forward_kinematics)


class PlanRefused(RuntimeError):
  """No trajectory passed validation. ``reason`` is one line; ``plan`` the partial record
  (schedule, targets, rejected candidates), with no trajectory."""

  def __init__(self, reason: str, plan: "PickPlan"):
    super().__init__(reason)
    self.reason = reason
    self.plan = plan


@dataclasses.dataclass(frozen=True)
class Target:
  """One detection mapped to the base frame.

  Attributes:
    detection: index into the detections; ripe: its class.
    pixel: (u, v) box centre; depth: the measured surface depth, m (NaN when unusable);
    radius: the berry radius added to reach its centre, m.
    camera_point, base_point: the berry centre in the camera and base frames, m (NaN when
      the depth is unusable).
    depth_record: the depth statistic (pixels, holes) or None for a depth list.
  """
  detection: int
  ripe: bool
  pixel: tuple
  depth: float
  radius: float
  camera_point: tuple
  base_point: tuple
  depth_record: BoxDepth | None


@dataclasses.dataclass(frozen=True)
class Rejection:
  """A berry or a candidate trajectory that was not chosen, and why."""
  detection: int
  candidate: int  # -1: the berry itself (e.g. no depth); 0: the conditioned mean; 1..: samples
  reasons: tuple


@dataclasses.dataclass(frozen=True)
class ControllerCheck:
  """The 1 kHz trajectory against the Franka's limits (peaks as fractions of the limits)."""
  ok: bool
  velocity: float
  acceleration: float
  jerk: float
  torque: float
  torque_rate: float
  joint_limit_excess: float  # rad beyond a limit (0: none)
  interpolation_deviation: float  # rad, spline vs the 30 Hz path (linear between samples)
  peak_torque_nm: tuple
  reasons: tuple


@dataclasses.dataclass(frozen=True, eq=False)
class PickPlan:
  """The outcome of :func:`plan_pick`.

  Attributes:
    scene: the detections as a :class:`jaxpick.data.Scene` (what the scheduler saw).
    order: the schedule, detection indices of ripe berries, first first.
    targets: one :class:`Target` per detection.
    chosen: detection index of the planned berry (-1 when refused).
    goal: (3,) pre-grasp tcp goal; approach: (3,) approach axis (NaN when refused).
    q_start: (7,) the measured joint state.
    trajectory: (T, 7) the chosen trajectory at 30 Hz (None when refused).
    times: (T,) its time stamps, s.
    trajectory_1khz, velocity_1khz, times_1khz: the controller's interpolation (None when
      refused).
    candidate: which candidate was chosen (0 the conditioned mean, 1.. samples).
    validation: the chosen trajectory's validation record (scalars and per-joint peaks).
    controller: its :class:`ControllerCheck`.
    rejected: the :class:`Rejection` list.
    num_candidates: candidates validated per berry tried.
    base_T_cam: (4, 4) the camera pose the image was taken from.
    return_plan: the return leg from the pick back to ``q_start`` (the view pose the image
      was taken from; thesis 5.3), a :class:`jaxpick.pipeline.ReturnPlan` validated in
      simulation (None when refused or not asked for).
    return_controller: the controller check of the chosen return trajectory.
    return_times, return_trajectory_1khz, return_velocity_1khz, return_times_1khz: its time
      stamps and 1 kHz interpolation (None when there is no valid return).
  """
  scene: Scene
  order: np.ndarray
  targets: list
  chosen: int
  goal: np.ndarray
  approach: np.ndarray
  q_start: np.ndarray
  trajectory: np.ndarray | None
  times: np.ndarray | None
  trajectory_1khz: np.ndarray | None
  velocity_1khz: np.ndarray | None
  times_1khz: np.ndarray | None
  candidate: int
  validation: dict | None
  controller: ControllerCheck | None
  rejected: list
  num_candidates: int
  base_T_cam: np.ndarray
  return_plan: object | None = None
  return_controller: ControllerCheck | None = None
  return_times: np.ndarray | None = None
  return_trajectory_1khz: np.ndarray | None = None
  return_velocity_1khz: np.ndarray | None = None
  return_times_1khz: np.ndarray | None = None


def check_joint_state(q) -> np.ndarray:
  """(7,) float64 joint angles inside the Panda's limits, or ValueError naming the joint."""
  q = np.asarray(q, np.float64).reshape(-1)
  if q.shape != (7,):
    raise ValueError(f"joint state: expected 7 joint angles (panda_joint1..7, rad), got "
                     f"{q.size}")
  lo, hi = sim.joint_limits()
  for i in range(7):
    if not np.isfinite(q[i]):
      raise ValueError(f"joint state: panda_joint{i + 1} is not finite")
    if q[i] < lo[i] - 1e-3 or q[i] > hi[i] + 1e-3:
      raise ValueError(f"joint state: panda_joint{i + 1} = {q[i]:.4f} rad is outside its "
                       f"limits [{lo[i]:.4f}, {hi[i]:.4f}] (degrees given instead of radians?)")
  return q


def berry_radius_from_box(box, surface_depth: float, intr: Intrinsics) -> float:
  """The radius of a round berry from its box and its front-surface depth, m.

  A sphere of radius r whose centre is at distance z_c appears with half-angle a,
  ``sin a = r / z_c``; with ``z_c = z_s + r`` (``z_s`` the surface depth),
  ``r = z_s sin a / (1 - sin a)``, ``tan a`` = half the smaller box side over the focal length.
  """
  half = 0.5 * min(float(box[2]), float(box[3]))
  s = np.sin(np.arctan(half / (0.5 * (intr.fx + intr.fy))))
  return float(surface_depth * s / (1.0 - s))


def make_targets(det: Detections, surface_depths, intr: Intrinsics, base_T_cam, *,
                 berry_radius: float | None = None, records=None) -> list[Target]:
  """Back-projects each detection's box centre (undistorted) to its berry centre, base frame."""
  out = []
  t = np.asarray(base_T_cam, np.float64)
  for i in range(det.n):
    b = det.boxes[i]
    uv = (b[0] + b[2] / 2, b[1] + b[3] / 2)
    z = float(surface_depths[i])
    if np.isfinite(z):
      r = berry_radius_from_box(b, z, intr) if berry_radius is None else float(berry_radius)
      # The box centre's ray, to the berry centre: surface depth plus the radius.
      pc = deproject(intr, np.asarray(uv), z + r)
      pb = t[:3, :3] @ pc + t[:3, 3]
    else:
      r, pc, pb = float("nan"), np.full(3, np.nan), np.full(3, np.nan)
    out.append(Target(detection=i, ripe=bool(det.ripe[i]), pixel=tuple(float(v) for v in uv),
                      depth=z, radius=r, camera_point=tuple(pc.tolist()),
                      base_point=tuple(pb.tolist()),
                      depth_record=None if records is None else records[i]))
  return out


def detected_obstacles(targets: list[Target], exclude: int) -> sim.PlantScene | None:
  """The other detected berries as spheres for the collision test (None if there are none).

  Only what the camera measured: berry centres with a usable depth, radius the median of
  their estimated radii. Stems, leaves and supports are not observed and are not included (a
  1 mm stem stub inside each berry keeps the scene format).
  """
  pts = [t for t in targets if t.detection != exclude and np.isfinite(t.depth)]
  if not pts:
    return None
  b = np.array([t.base_point for t in pts])
  r = float(np.median([t.radius for t in pts]))
  return sim.PlantScene(berries=b, stems=np.stack([b, b + [0.0, 0.0, 1e-3]], 1),
                        leaves=np.zeros((0, 2, 3)), support=np.zeros((0, 2, 3)), berry_radius=r)


def validation_reasons(row: dict, thr: sim.Thresholds) -> list[str]:
  """Why one validated trajectory failed (empty when it passed)."""
  out = []
  fd = float(row["final_distance"])
  if fd > thr.reach_tol:
    out.append(f"ends {fd * 1e3:.1f} mm from the goal (> {thr.reach_tol * 1e3:.0f} mm)")
  for key, what in (("min_clearance_floor", "floor"), ("min_clearance_self", "self"),
                    ("min_clearance_plant", "plant")):
    c = float(row[key])
    if c < thr.clearance:
      out.append(f"{what} collision (clearance {c * 1e3:.1f} mm)")
  jl = float(row["joint_limit_violation"])
  if jl > thr.joint_limit_tol:
    out.append(f"joint limit exceeded by {jl * 1e3:.1f} mrad")
  for key, lim, ratio, what in (
      ("peak_velocity", sim.VELOCITY_LIMITS, thr.velocity_ratio, "velocity"),
      ("peak_acceleration", sim.ACCELERATION_LIMITS, thr.acceleration_ratio, "acceleration")):
    r = np.asarray(row[key], np.float64) / lim
    if r.max() > ratio:
      j = int(np.argmax(r))
      out.append(f"{what} {r[j]:.2f} x the limit on panda_joint{j + 1}")
  tq = float(row["peak_torque_ratio"])
  if tq > thr.torque_ratio:
    out.append(f"servo torque {tq:.2f} x the limit")
  te = float(row["tracking_error"])
  if te > thr.tracking_tol:
    out.append(f"tracking error {te * 1e3:.1f} mrad (> {thr.tracking_tol * 1e3:.0f})")
  if not out and not bool(row["success"]):
    out.append("failed validation")
  return out


def interpolate(traj, dt: float = sim.CONTROL_DT, rate: float = CONTROLLER_RATE):
  """A quintic spline through the 30 Hz samples, at rest at both ends, sampled at ``rate``.

  Returns:
    ``(times, q, qd, qdd, qddd)``: (M,) and (M, 7) arrays on a uniform grid of ``1 / rate``
    from 0 to the first tick at or after the last sample (the last pose held at rest).
  """
  from scipy.interpolate import make_interp_spline
  traj = np.asarray(traj, np.float64)
  t = np.arange(len(traj)) * dt
  rest = [(1, np.zeros(7)), (2, np.zeros(7))]
  spl = make_interp_spline(t, traj, k=5, bc_type=(rest, rest))
  # A uniform grid to the first tick at or after the last sample; the spline is at rest
  # there, so the final pose is held for the fraction of a tick beyond it.
  m = int(np.ceil(t[-1] * rate - 1e-9))
  tt = np.arange(m + 1) / rate
  te = np.minimum(tt, t[-1])
  held = tt > t[-1]
  qd, qdd, qddd = (np.where(held[:, None], 0.0, spl(te, k)) for k in (1, 2, 3))
  return tt, spl(te), qd, qdd, qddd


def joint_torques(q, qd, qdd) -> np.ndarray:
  """Joint torques (M, 7), Nm, by inverse dynamics of the arm model, gravity included."""
  import mujoco
  m = sim.load_model()
  d = mujoco.MjData(m)
  out = np.empty((len(q), 7))
  for k in range(len(q)):
    d.qpos[:7], d.qvel[:7], d.qacc[:7] = q[k], qd[k], qdd[k]
    mujoco.mj_inverse(m, d)
    # The model compensates gravity as a passive force; the real motors supply it.
    out[k] = d.qfrc_inverse[:7] + d.qfrc_gravcomp[:7]
  return out


def controller_check(traj, *, dt: float = sim.CONTROL_DT,
                     rate: float = CONTROLLER_RATE) -> tuple[ControllerCheck, tuple]:
  """Interpolates to ``rate`` and checks the Franka's limits; returns the check and
  ``(times, q, qd)`` of the interpolation."""
  tt, q, qd, qdd, qddd = interpolate(traj, dt, rate)
  lo, hi = sim.joint_limits()
  excess = float(np.max(np.maximum(np.maximum(lo - q, q - hi), 0.0)))
  tau = joint_torques(q, qd, qdd)
  ratios = {
      "velocity": np.abs(qd).max(0) / sim.VELOCITY_LIMITS,
      "acceleration": np.abs(qdd).max(0) / sim.ACCELERATION_LIMITS,
      "jerk": np.abs(qddd).max(0) / JERK_LIMITS,
      "torque": np.abs(tau).max(0) / sim.TORQUE_LIMITS,
      "torque_rate": np.abs(np.diff(tau, axis=0)).max(0) * rate / TORQUE_RATE_LIMIT,
  }
  t30 = np.arange(len(traj)) * dt
  lin = np.stack([np.interp(tt, t30, np.asarray(traj, np.float64)[:, j]) for j in range(7)], 1)
  dev = float(np.abs(q - lin).max())
  reasons = []
  if excess > 1e-3:
    reasons.append(f"1 kHz trajectory exceeds a joint limit by {excess * 1e3:.1f} mrad")
  for name, r in ratios.items():
    if r.max() > 1.0:
      j = int(np.argmax(r))
      reasons.append(f"1 kHz {name.replace('_', ' ')} {r[j]:.2f} x the Franka limit on "
                     f"panda_joint{j + 1}")
  if dev > MAX_INTERPOLATION_DEVIATION:
    reasons.append(f"1 kHz spline deviates {dev * 1e3:.1f} mrad from the validated path")
  chk = ControllerCheck(ok=not reasons, **{k: float(v.max()) for k, v in ratios.items()},
                        joint_limit_excess=excess, interpolation_deviation=dev,
                        peak_torque_nm=tuple(np.abs(tau).max(0).round(3).tolist()),
                        reasons=tuple(reasons))
  return chk, (tt, q, qd)


_KINDS = ("out of reach", "floor collision", "self collision", "plant collision", "1 kHz",
          "joint limit", "velocity", "acceleration", "torque", "tracking", "from the goal",
          "not finite")


def _kind(reason: str) -> str:
  """A short class of a rejection reason, for the one-line refusal."""
  for k in _KINDS:
    if k in reason:
      return "far from the goal" if k == "from the goal" else (
          "1 kHz controller limit" if k == "1 kHz" else k)
  return "other"


def _row(res: dict, i: int) -> dict:
  return {k: np.asarray(v[i]) for k, v in res.items()}


def _scalar_record(row: dict) -> dict:
  out = {}
  for k, v in row.items():
    v = np.asarray(v)
    out[k] = v.tolist() if v.ndim else (bool(v) if v.dtype == bool else float(v))
  return out


def _plan_return(library, g, q_pick, q_view, plant, avoid_detected, *, key, num_samples,
                 num_steps, thresholds, backend) -> dict:
  """The return leg of a chosen reach: validated candidates, the first to pass the
  controller check (candidates nearest the view pose first)."""
  # The picked berry is gone: with the detected berries as obstacles, the plant passed in is
  # already the one without it (detected_obstacles(targets, i)).
  ret = pipeline.plan_return(library, g, q_pick, q_view, key=key, plant=plant,
                             num_samples=num_samples, num_steps=num_steps,
                             thresholds=thresholds, backend=backend)
  res = ret.result
  ok = np.asarray(res["success"], bool)
  order = [int(c) for c in np.argsort(res["final_distance"]) if ok[c]]
  for c in order:
    chk, (tt, q1k, qd1k) = controller_check(ret.trajectories[c])
    if chk.ok:
      chosen = dataclasses.replace(ret, trajectory=ret.trajectories[c], sample_index=c - 1,
                                   success=True)
      return dict(return_plan=chosen, return_controller=chk,
                  return_times=np.arange(num_steps) * sim.CONTROL_DT,
                  return_trajectory_1khz=q1k, return_velocity_1khz=qd1k, return_times_1khz=tt)
  return dict(return_plan=dataclasses.replace(ret, success=False))


def plan_pick(det: Detections, surface_depths, intr: Intrinsics, hand_T_cam, q_current,
              library: pipeline.ProMPLibrary, scheduler: Callable[[Scene], np.ndarray], *,
              key: jax.Array, depth_records=None, berry_radius: float | None = None,
              plant: sim.PlantScene | None = None, avoid_detected: bool = False,
              num_samples: int = 16,
              num_steps: int = pipeline.DEFAULT_STEPS, max_targets: int = 1,
              standoff: float = pipeline.DEFAULT_STANDOFF,
              thresholds: sim.Thresholds = sim.Thresholds(),
              backend: str = "auto", return_leg: bool = True) -> PickPlan:
  """Plans a validated reach to the first scheduled berry of one camera frame, and the
  return from it to the view pose.

  Args:
    det: the detections (:func:`load_coco_results` / :func:`load_via_detections`).
    surface_depths: (n,) depth of each detection's visible surface, m (NaN: unusable), e.g.
      the medians of :func:`box_depths`.
    intr: the colour camera's intrinsics (the depth is aligned to it).
    hand_T_cam: (4, 4) the hand-eye transform (:func:`load_hand_eye`).
    q_current: (7,) the arm's joint angles when the image was taken, rad, franka_ros order.
    library: the ProMP library (:func:`jaxpick.pipeline.fit_library`).
    scheduler: ``Scene -> order`` (:func:`jaxpick.pipeline.heuristic_scheduler`,
      :func:`jaxpick.pipeline.gat_scheduler`).
    key: PRNG key of the samples (folded with the schedule position).
    depth_records: optional (n,) :class:`BoxDepth` (reported with each target).
    berry_radius: added to the surface depth to aim at the centre, m (None: from each box,
      :func:`berry_radius_from_box`).
    plant: optional obstacles for the collision test (the plant is unknown by default:
      the arm, the floor and itself are checked).
    avoid_detected: add the other detected berries as obstacles
      (:func:`detected_obstacles`; replaces ``plant``).
    num_samples, num_steps, standoff: as :func:`jaxpick.pipeline.plan_reach`.
    max_targets: berries of the schedule tried before refusing (berries without a usable
      depth are passed over and do not count).
    thresholds, backend: as :func:`jaxpick.sim.validate`.
    return_leg: also plan the return from the pick back to ``q_current``
      (:func:`jaxpick.pipeline.plan_return` with the picked berry left out of the obstacles,
      then the controller check). A return without a valid candidate is reported in
      ``return_plan`` (``success`` False) and does not refuse the reach.

  Returns:
    A :class:`PickPlan` whose trajectory passed every check.

  Raises:
    PlanRefused: no candidate passed (its ``plan`` holds the schedule and the rejections).
    ValueError: a bad joint state, depths of the wrong length, a scheduler returning
      indices that are not ripe detections.
  """
  q0 = check_joint_state(q_current)
  z = np.asarray(surface_depths, np.float64).reshape(-1)
  if z.shape != (det.n,):
    raise ValueError(f"plan_pick: {z.size} depths for {det.n} detections")
  det = fill_occlusion(det, z)
  scene = det.to_scene(intr.width, intr.height)
  params = intr.camera_params(hand_T_cam)
  cam = np.asarray(_camera_pose(jnp.asarray(q0, jnp.float32), params), np.float64)
  targets = make_targets(det, z, intr, cam, berry_radius=berry_radius, records=depth_records)
  order = np.asarray(scheduler(scene), np.int64).reshape(-1)
  ripe_idx = set(np.flatnonzero(scene.ripe).tolist())
  if not set(order.tolist()) <= ripe_idx:
    raise ValueError(f"plan_pick: the scheduler returned {order.tolist()}, not all indices of "
                     f"ripe detections {sorted(ripe_idx)}")
  rejected: list[Rejection] = []
  fade = 1.0 - np.asarray(sim.min_jerk(jnp.linspace(0.0, 1.0, num_steps)), np.float64)
  nan3 = np.full(3, np.nan)

  def partial(**kw):
    base = dict(scene=scene, order=order, targets=targets, chosen=-1, goal=nan3,
                approach=nan3, q_start=q0, trajectory=None, times=None, trajectory_1khz=None,
                velocity_1khz=None, times_1khz=None, candidate=-1, validation=None,
                controller=None, rejected=rejected, num_candidates=num_samples + 1,
                base_T_cam=cam)
    base.update(kw)
    return PickPlan(**base)

  tried = 0
  for rank, i in enumerate(order.tolist()):
    if tried >= max_targets:
      break
    tg = targets[i]
    if not np.isfinite(tg.depth):
      rec = tg.depth_record
      why = ("no usable depth" if rec is None else
             f"no usable depth: {rec.valid} valid of {rec.pixels} pixels in the box centre "
             f"({rec.zeros} holes, {rec.out_of_range} out of range)")
      rejected.append(Rejection(i, -1, (why,)))
      continue
    tried += 1
    if avoid_detected:
      plant = detected_obstacles(targets, i)
    plan = pipeline.plan_reach(library, np.asarray(tg.base_point), q_start=q0,
                               key=jax.random.fold_in(key, rank), plant=plant,
                               num_samples=num_samples, num_steps=num_steps, standoff=standoff,
                               thresholds=thresholds, backend=backend)
    cands = np.asarray(plan.trajectories, np.float64)
    if plan.ik_residual > 5e-3:
      for c in range(len(cands)):
        rejected.append(Rejection(i, c, (f"goal out of reach: IK residual "
                                         f"{plan.ik_residual * 1e3:.1f} mm",)))
      continue
    # Start exactly at the measured state (the pipeline clips it inside the limits).
    cands = cands + fade[None, :, None] * (q0[None, None] - cands[:, :1])
    finite = np.isfinite(cands).all(axis=(1, 2))
    safe = np.where(finite[:, None, None], cands, q0[None, None])
    res = sim.validate(safe.astype(np.float32), np.repeat(plan.goal[None], len(cands), 0),
                       scene=plant, thresholds=thresholds, backend=backend).as_numpy()
    ok = res["success"] & finite
    by_distance = [int(c) for c in np.argsort(res["final_distance"]) if ok[c]]
    reasons = {c: validation_reasons(_row(res, c), thresholds) or ["not finite"]
               for c in range(len(cands)) if not ok[c]}
    chosen = None
    for c in by_distance:
      chk, (tt, q1k, qd1k) = controller_check(cands[c])
      if chk.ok:
        chosen = (c, chk, tt, q1k, qd1k)
        break
      reasons[c] = list(chk.reasons)
    for c in range(len(cands)):
      if chosen is not None and c == chosen[0]:
        continue
      if c in reasons:
        rejected.append(Rejection(i, c, tuple(reasons[c])))
      elif chosen is not None:
        d0 = res["final_distance"][chosen[0]] * 1e3
        rejected.append(Rejection(i, c, (
            f"valid, not chosen: ends {res['final_distance'][c] * 1e3:.1f} mm from the goal, "
            f"the chosen one {d0:.1f} mm",)))
    if chosen is not None:
      c, chk, tt, q1k, qd1k = chosen
      extra = {}
      if return_leg:
        extra = _plan_return(library, plan.library_index, cands[c][-1], q0, plant, avoid_detected,
                             key=jax.random.fold_in(jax.random.fold_in(key, rank), 1),
                             num_samples=num_samples, num_steps=num_steps,
                             thresholds=thresholds, backend=backend)
      return partial(chosen=i, goal=plan.goal, approach=plan.approach,
                     trajectory=cands[c], times=np.arange(num_steps) * sim.CONTROL_DT,
                     trajectory_1khz=q1k, velocity_1khz=qd1k, times_1khz=tt, candidate=c,
                     validation=_scalar_record(_row(res, c)), controller=chk, **extra)
  if not order.size:
    reason = "no ripe berry detected"
  elif tried == 0:
    reason = f"none of the {order.size} scheduled ripe berries has a usable depth"
  else:
    counts: dict[str, int] = {}
    for r in rejected:
      if r.candidate >= 0:
        counts[_kind(r.reasons[0])] = counts.get(_kind(r.reasons[0]), 0) + 1
    top = ", ".join(f"{v} {k}" for k, v in sorted(counts.items(), key=lambda kv: -kv[1])[:3])
    reason = (f"no valid trajectory: all {tried * (num_samples + 1)} candidates for "
              f"{tried} berr{'y' if tried == 1 else 'ies'} failed validation ({top})")
  raise PlanRefused(reason, partial())
