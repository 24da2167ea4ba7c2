"""Batched validation of joint trajectories: rollouts, metrics, a kinematic check, selection.

:func:`validate` rolls N trajectories out (MJX or MuJoCo C, :mod:`jaxpick.sim._rollout`) and
computes per-trajectory metrics with one jitted, vmapped function shared by both backends.
The batch axis is sharded over all visible devices (``jax.sharding.Mesh`` with one axis
``"batch"``, ``NamedSharding``; N is padded to a multiple of the device count with copies of
the last trajectory and the padding is dropped from the result), so one code path runs on one
CPU, one GPU or several.
"""

from __future__ import annotations

import dataclasses
import functools

import flax.struct
import jax
import jax.numpy as jnp
import numpy as np
from jax.sharding import Mesh, NamedSharding, PartitionSpec

from jaxpick.sim import _collision, _kinematics as K, _model, _rollout, _scene


@dataclasses.dataclass(frozen=True)
class Thresholds:
  """What a valid trajectory must satisfy (all inclusive).

  Attributes:
    reach_tol: final tcp distance to the target, m (also defines ``time_to_reach``).
    clearance: smallest allowed surface distance to the plant, the floor and the arm itself, m
      (the capsules already contain the link meshes, so 0 is conservative).
    joint_limit_tol: allowed excursion beyond a joint limit, rad.
    tracking_tol: largest allowed |q - q_ref| over the rollout, rad.
    velocity_ratio, acceleration_ratio, torque_ratio: peak |qdot|, |qddot| and actuator torque
      as fractions of the Panda's datasheet limits (``_model.VELOCITY_LIMITS`` etc.).
  """
  reach_tol: float = 0.02
  clearance: float = 0.0
  joint_limit_tol: float = 1e-3
  tracking_tol: float = 0.05
  velocity_ratio: float = 1.0
  acceleration_ratio: float = 1.0
  torque_ratio: float = 1.0


@flax.struct.dataclass
class ValidationResult:
  """Per-trajectory results (leading axis N) of :func:`validate` / :func:`kinematic_check`.

  Attributes:
    final_distance: (N,) tcp distance to the target at the last step, m.
    time_to_reach: (N,) first time the distance is within ``reach_tol``, s (inf: never).
    joint_limit_violation: (N,) worst excursion beyond a joint limit of the simulated or the
      commanded angles, rad (0: none; the simulators clamp targets to the limits).
    min_clearance_plant, min_clearance_floor, min_clearance_self: (N,) smallest surface distance
      over the rollout, m (negative: penetration; inf when there is no plant).
    collision: (N,) any clearance below ``Thresholds.clearance``.
    peak_velocity, peak_acceleration: (N, 7) rad/s, rad/s^2 (finite differences at 30 Hz).
    peak_torque_ratio: (N,) largest |actuator torque| / limit (0 for the kinematic check).
    tracking_error: (N,) largest |q - q_ref|, rad (0 for the kinematic check).
    success: (N,) all thresholds met.
    final_q: (N, 7) simulated joint angles at the last step.
  """
  final_distance: jax.Array
  time_to_reach: jax.Array
  joint_limit_violation: jax.Array
  min_clearance_plant: jax.Array
  min_clearance_floor: jax.Array
  min_clearance_self: jax.Array
  collision: jax.Array
  peak_velocity: jax.Array
  peak_acceleration: jax.Array
  peak_torque_ratio: jax.Array
  tracking_error: jax.Array
  success: jax.Array
  final_q: jax.Array

  def as_numpy(self) -> dict[str, np.ndarray]:
    return {f.name: np.asarray(getattr(self, f.name)) for f in dataclasses.fields(self)}


def _metrics_one(q, qd, q_ref, target, env_keep, *, geom, thr: Thresholds, dynamics: bool,
                 m_consts):
  """Metrics of one rollout: q, qd, q_ref (T, 7), target (3,); env_keep (ne,) plant parts."""
  dt_ = q.dtype
  dt = _model.CONTROL_DT
  p = jax.vmap(lambda x: K._ee_pose_one(x)[0])(q)
  dist = jnp.linalg.norm(p - target[None], axis=-1)
  reached = dist <= thr.reach_tol
  ttr = jnp.where(jnp.any(reached), jnp.argmax(reached).astype(dt_) * dt, jnp.inf)
  lo, hi = (jnp.asarray(x, dt_) for x in _model.joint_limits())
  qq = jnp.concatenate([q, q_ref], 0)  # simulated and commanded angles
  jl = jnp.max(jnp.maximum(jnp.maximum(lo[None] - qq, qq - hi[None]), 0.0))
  inf = jnp.asarray(jnp.inf, dt_)

  keep_pair = env_keep[geom.plant_pairs[:, 1]] if len(geom.plant_pairs) else None

  def step_min(x):
    c = _collision.clearances(x, geom)
    plant = jnp.where(keep_pair, c["plant"], inf) if keep_pair is not None else c["plant"]
    return jnp.stack([jnp.min(plant) if plant.shape[-1] else inf,
                      jnp.min(c["floor"]), jnp.min(c["self"])])

  # lax.map (a scan over time): memory O(N x pairs) instead of O(N x T x pairs) on device.
  c_plant, c_floor, c_self = jnp.min(jax.lax.map(step_min, q), axis=0)
  collision = jnp.minimum(jnp.minimum(c_plant, c_floor), c_self) < thr.clearance
  vel = jnp.max(jnp.abs(qd), axis=0)
  acc = jnp.max(jnp.abs(jnp.diff(qd, axis=0)), axis=0) / dt
  vmax, amax, tmax, ff, kp, kv, ulo, uhi = (jnp.asarray(c, dt_) for c in m_consts)
  if dynamics:
    u = jnp.clip(q_ref[1:] + ff[None] * (q_ref[1:] - q_ref[:-1]) / dt, ulo[None], uhi[None])
    tau = kp[None] * (u - q[1:]) - kv[None] * qd[1:]
    torque = jnp.max(jnp.abs(tau) / tmax[None])
    track = jnp.max(jnp.abs(q - q_ref))
  else:
    torque = jnp.zeros((), dt_)
    track = jnp.zeros((), dt_)
  success = ((dist[-1] <= thr.reach_tol) & ~collision & (jl <= thr.joint_limit_tol)
             & (jnp.max(vel / vmax) <= thr.velocity_ratio)
             & (jnp.max(acc / amax) <= thr.acceleration_ratio)
             & (torque <= thr.torque_ratio) & (track <= thr.tracking_tol))
  return ValidationResult(
      final_distance=dist[-1], time_to_reach=ttr, joint_limit_violation=jl,
      min_clearance_plant=c_plant, min_clearance_floor=c_floor, min_clearance_self=c_self,
      collision=collision, peak_velocity=vel, peak_acceleration=acc, peak_torque_ratio=torque,
      tracking_error=track, success=success, final_q=q[-1])


def _model_consts(m):
  ff = _rollout.feedforward_gain(m)
  return (_model.VELOCITY_LIMITS, _model.ACCELERATION_LIMITS, _model.TORQUE_LIMITS, ff,
          m.actuator_gainprm[:7, 0].copy(), -m.actuator_biasprm[:7, 2].copy(),
          m.actuator_ctrlrange[:7, 0].copy(), m.actuator_ctrlrange[:7, 1].copy())


def batch_mesh() -> Mesh:
  """A 1-D mesh ``("batch",)`` over all visible devices."""
  return Mesh(np.array(jax.devices()), ("batch",))


@functools.lru_cache(maxsize=32)
def _compiled(kind: str, scene_xml: str, substeps: int, thr: Thresholds, n_dev: int):
  """The jitted, batch-sharded validation function for one configuration (cached)."""
  del n_dev  # part of the cache key: the mesh is rebuilt when the device count changes
  m = _model.load_model(scene_xml, substeps)
  geom = _collision.geometry_for(scene_xml)
  consts = _model_consts(m)
  metrics = jax.vmap(functools.partial(_metrics_one, geom=geom, thr=thr,
                                       dynamics=kind != "kinematic", m_consts=consts),
                     in_axes=(0, 0, 0, 0, None))
  # The last argument, env_keep (ne,) bool, is replicated: which plant parts are still there
  # (a traced mask, so removing picked berries does not recompile).
  if kind == "mjx":
    roll = _rollout.make_mjx_rollout(scene_xml, substeps)

    def fn(traj, targets, env_keep):
      q, qd = roll(traj)
      return metrics(q, qd, traj, targets, env_keep)
    n_batch = 2
  elif kind == "mujoco":
    def fn(q, qd, traj, targets, env_keep):
      return metrics(q, qd, traj, targets, env_keep)
    n_batch = 4
  else:
    def fn(traj, targets, env_keep):
      qd = jnp.concatenate([jnp.zeros_like(traj[:, :1]), jnp.diff(traj, axis=1)],
                           1) / _model.CONTROL_DT
      return metrics(traj, qd, traj, targets, env_keep)
    n_batch = 2
  sh = NamedSharding(batch_mesh(), PartitionSpec("batch"))
  rep = NamedSharding(batch_mesh(), PartitionSpec())
  # Only MJX code needs the fusion pass off on CPU; the metrics alone run faster with it on.
  jit = K.cpu_safe_jit if kind == "mjx" else jax.jit
  return jit(fn, in_shardings=(sh,) * n_batch + (rep,), out_shardings=sh)


def _check_inputs(trajectories, targets):
  arrays = []
  for name, a in (("trajectories", trajectories), ("targets", targets)):
    try:
      a = np.asarray(a)
    except (TypeError, ValueError) as e:
      raise ValueError(f"jaxpick.sim.validate: {name} must be an array of numbers "
                       f"({e})") from None
    if a.dtype.kind not in "iuf":
      raise ValueError(f"jaxpick.sim.validate: {name} must be numbers, got dtype {a.dtype}")
    arrays.append(a)
  traj, tg = arrays
  if traj.ndim == 3 and traj.shape[0] == 0:
    raise ValueError("jaxpick.sim.validate: an empty batch (0 trajectories) to validate")
  if traj.ndim != 3 or traj.shape[2] != 7 or traj.shape[1] < 2:
    raise ValueError(f"jaxpick.sim.validate: trajectories must be (N, T >= 2, 7), got "
                     f"{traj.shape}")
  if tg.shape != (traj.shape[0], 3):
    raise ValueError(f"jaxpick.sim.validate: targets must be (N, 3) = ({traj.shape[0]}, 3), got "
                     f"{tg.shape}")
  for name, a in (("trajectories", traj), ("targets", tg)):
    bad = np.flatnonzero(~np.all(np.isfinite(a.reshape(len(a), -1)), axis=1))
    if bad.size:
      raise ValueError(f"jaxpick.sim.validate: {name}[{bad[0]}] is not finite")
  return traj.astype(np.float32), tg.astype(np.float32)


def _pad(a: np.ndarray, n_dev: int) -> np.ndarray:
  pad = (-len(a)) % n_dev
  if pad == 0:
    return a
  return np.concatenate([a, np.repeat(a[-1:], pad, 0)], 0)


def _run_sharded(fn, *arrays, env_keep):
  n = len(arrays[0])
  n_dev = len(jax.devices())
  sh = NamedSharding(batch_mesh(), PartitionSpec("batch"))
  args = [jax.device_put(_pad(a, n_dev), sh) for a in arrays]
  keep = jax.device_put(env_keep, NamedSharding(batch_mesh(), PartitionSpec()))
  out = fn(*args, keep)
  return jax.tree.map(lambda x: x[:n], out)


def _env_keep(xml: str, scene, removed) -> np.ndarray:
  """(ne,) bool: the plant parts of ``xml`` still present once berries ``removed`` are picked."""
  names = _collision.geometry_for(xml).env_names
  keep = np.ones(len(names), bool)
  if removed is None:
    return keep
  removed = np.asarray(removed)
  nb = 0 if scene is None else scene.n_berries
  if removed.dtype == bool:
    if removed.shape != (nb,):
      raise ValueError(f"jaxpick.sim: removed must be ({nb},) bool, one per berry, or indices; "
                       f"got shape {removed.shape}")
    removed = np.flatnonzero(removed)
  removed = removed.astype(np.int64).reshape(-1)
  if removed.size and (removed.min() < 0 or removed.max() >= nb):
    raise ValueError(f"jaxpick.sim: removed berry indices must be in [0, {nb}), got "
                     f"{removed.tolist()}")
  gone = {f"{k}_{i}" for i in removed.tolist() for k in ("berry", "stem")}
  return np.array([nm not in gone for nm in names], bool)


def resolve_backend(backend: str) -> str:
  """``"auto"`` is MJX when JAX's default backend is an accelerator, MuJoCo C on CPU."""
  if backend == "auto":
    return "mujoco" if jax.default_backend() == "cpu" else "mjx"
  if backend not in ("mjx", "mujoco"):
    raise ValueError(f"jaxpick.sim.validate: backend must be 'auto', 'mjx' or 'mujoco', got "
                     f"{backend!r}")
  return backend


def validate(trajectories, targets, *, scene: _scene.PlantScene | None = None,
             backend: str = "auto", thresholds: Thresholds = Thresholds(),
             substeps: int = _model.DEFAULT_SUBSTEPS, nthread: int | None = None,
             removed=None) -> ValidationResult:
  """Simulates N joint trajectories tracked by the Panda's position actuators and scores them.

  Each trajectory starts at rest at ``trajectories[i, 0]``; the actuator targets follow the
  trajectory with first-order hold and velocity feedforward (:mod:`jaxpick.sim._rollout`) at
  30 Hz with ``substeps`` physics steps per control step (timestep 1/240 s by default).
  Collisions are tested at every control step from the capsules of the arm and the plant
  (:mod:`jaxpick.sim._collision`). Both backends agree to about 1e-6 rad in joint angles on
  the same trajectories (MJX float32, MuJoCo C float64).

  Args:
    trajectories: (N, T, 7) joint-angle references at 30 Hz, rad (pad shorter ones with their
      last value).
    targets: (N, 3) tcp goal of each trajectory, base frame, m.
    scene: the plant (None: the arm, the floor and its own links only).
    backend: ``"mjx"``, ``"mujoco"`` (C ``mujoco.rollout``, all threads) or ``"auto"`` (MJX when
      JAX's default backend is an accelerator, else MuJoCo C).
    thresholds: what counts as valid.
    substeps: physics steps per control step.
    nthread: threads for the MuJoCo C backend.
    removed: berries of ``scene`` already picked (indices or an (n_berries,) bool mask): they
      and their stems are left out of the collision test. A mask rather than a new scene, so
      the validator is not compiled again after each pick.

  Returns:
    A :class:`ValidationResult` of (N,)-leading arrays.

  Raises:
    ValueError: bad shapes, non-finite values or an unknown backend.

  Example:
    >>> res = validate(q, goals, scene=make_cluster(0))   # q (N, T, 7), goals (N, 3)
    >>> res.success.mean()
  """
  traj, tg = _check_inputs(trajectories, targets)
  kind = resolve_backend(backend)
  xml = _scene.scene_xml(scene)
  keep = _env_keep(xml, scene, removed)
  fn = _compiled(kind, xml, substeps, thresholds, len(jax.devices()))
  if kind == "mjx":
    return _run_sharded(fn, traj, tg, env_keep=keep)
  q, qd = _rollout.rollout_mujoco(traj, xml, substeps, nthread=nthread)
  return _run_sharded(fn, q.astype(np.float32), qd.astype(np.float32), traj, tg, env_keep=keep)


def kinematic_check(trajectories, targets, *, scene: _scene.PlantScene | None = None,
                    thresholds: Thresholds = Thresholds(), removed=None) -> ValidationResult:
  """The cheap check: the same metrics on the reference trajectories themselves (no dynamics).

  Velocities and accelerations are finite differences of the references; torque and tracking
  are reported as 0 and do not enter ``success``. ``removed`` as in :func:`validate`.
  """
  traj, tg = _check_inputs(trajectories, targets)
  xml = _scene.scene_xml(scene)
  keep = _env_keep(xml, scene, removed)
  fn = _compiled("kinematic", xml, _model.DEFAULT_SUBSTEPS, thresholds, len(jax.devices()))
  return _run_sharded(fn, traj, tg, env_keep=keep)


def best_sample(cost, valid=None) -> np.ndarray:
  """Index of the lowest-cost valid sample along the last axis; -1 where none is valid.

  The one rule by which jaxpick picks "the best sample": the reach planner
  (:func:`jaxpick.pipeline.plan_reach`), :func:`select_best` and the ProMP report use it. Ties
  go to the first index (as ``np.argmin``).

  Args:
    cost: ``(..., S)`` lower is better (NaN counts as invalid).
    valid: ``(..., S)`` bool (default: every finite cost).

  Returns:
    ``(...)`` int index into the last axis.
  """
  cost = np.asarray(cost, np.float64)
  if valid is not None and np.shape(valid) != cost.shape:
    raise ValueError(f"best_sample: valid {np.shape(valid)} must match cost {cost.shape}")
  ok = np.isfinite(cost) if valid is None else np.asarray(valid, bool) & ~np.isnan(cost)
  if cost.shape[-1] == 0:
    return np.full(cost.shape[:-1], -1)
  c = np.where(ok, cost, np.inf)
  return np.where(ok.any(-1), np.argmin(c, axis=-1), -1)


def select_best(result: ValidationResult, groups, cost=None) -> np.ndarray:
  """Index of the best valid sample of each group (e.g. each target berry).

  Args:
    result: validation of N samples.
    groups: (N,) int group id of each sample, ids 0..G-1.
    cost: (N,) lower is better (default: ``final_distance``).

  Returns:
    (G,) int index into the N samples, -1 where a group has no valid sample
    (:func:`best_sample` within each group).
  """
  groups = np.asarray(groups)
  ok = np.asarray(result.success)
  if groups.shape != ok.shape:
    raise ValueError(f"select_best: groups {groups.shape} must match the results {ok.shape}")
  cost = np.asarray(result.final_distance if cost is None else cost, np.float64)
  n_groups = int(groups.max()) + 1 if groups.size else 0
  best = np.full(n_groups, -1)
  for g in range(n_groups):
    idx = np.flatnonzero(groups == g)
    j = int(best_sample(cost[idx], ok[idx]))
    best[g] = idx[j] if j >= 0 else -1
  return best


def group_success_rate(result: ValidationResult, groups) -> np.ndarray:
  """Fraction of valid samples in each group (e.g. the samples of one target's ProMP).

  Args:
    result: validation of N samples.
    groups: (N,) int group ids 0..G-1.

  Returns:
    (G,) float64 success rates (NaN for a group without samples).
  """
  groups = np.asarray(groups)
  ok = np.asarray(result.success)
  if groups.shape != ok.shape:
    raise ValueError(f"group_success_rate: groups {groups.shape} must match the results "
                     f"{ok.shape}")
  n_groups = int(groups.max()) + 1 if groups.size else 0
  count = np.bincount(groups, minlength=n_groups).astype(np.float64)
  hits = np.bincount(groups, weights=ok.astype(np.float64), minlength=n_groups)
  with np.errstate(invalid="ignore", divide="ignore"):
    return np.where(count > 0, hits / np.maximum(count, 1), np.nan)
