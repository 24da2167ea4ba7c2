"""Synthetic human-like reach-to-pick demonstrations, their ``.npz`` format and its loader.

Each demonstration goes from (near) the home pose to a pre-grasp pose in front of one berry:

1. the goal: damped least-squares IK (vmapped, :func:`jaxpick.sim._kinematics.ik_one`) for the
   tcp at ``berry - standoff * a`` with its approach axis along ``a`` (:func:`approach_direction`:
   horizontal from the base, tilted 18-28 degrees down, heading jittered by up to 6 degrees);
   standoff 6-8 cm;
2. the path in joint space through a random via-point:
   ``q(s) = (1 - s) q0 + s qg + 4 s (1 - s) delta`` (delta ~ N(0, 0.12 rad) per joint, shrunk
   where the path would leave the joint limits);
3. minimum-jerk timing ``s(tau) = 10 tau^3 - 15 tau^4 + 6 tau^5`` over a duration of 150-300
   steps at 30 Hz (zero velocity and acceleration at both ends).

File format (``np.savez``), M demonstrations, ``T_max`` the longest:

=============  ===================  ====================================================
key            shape, dtype         meaning
=============  ===================  ====================================================
``q``          (M, T_max, 7) f32    joint angles (rad), padded with the last value
``x``          (M, T_max, 7) f32    tcp position (m) and quaternion (w, x, y, z), padded;
                                    sign: the hemisphere of the home-pose quaternion
                                    (continuous, see ``task_space``)
``length``     (M,) int32           valid steps of each demonstration
``target_id``  (M,) int32           berry index within its cluster
``target_pos`` (M, 3) f32           berry centre, robot base frame (m)
``cluster_id`` (M,) int32           cluster configuration (0..4, :func:`make_cluster`)
``dt``         () f32               1/30 s
``goal_pos``   (M, 3) f32           the pre-grasp tcp goal (where the trajectory ends)
``ik_residual`` (M,) f32            IK error of the goal (m; optional)
=============  ===================  ====================================================

References:
  Flash & Hogan (1985), "The coordination of arm movements", J. Neurosci. 5(7), eq. 3.
"""

from __future__ import annotations

import os
import pathlib

import jax
import jax.numpy as jnp
import numpy as np

from jaxpick.data import DatasetError, read_npz
from jaxpick.sim import _kinematics as K
from jaxpick.sim import _model, _scene

REACH_POSTURE = np.array([0.1, 0.6, 0.3, -1.2, -0.05, 3.1, 0.65])
"""Typical end posture of the real demonstrations (``../shared/data/README.md``)."""
DEMO_KEYS = ("q", "x", "length", "target_id", "target_pos", "cluster_id", "dt")


def min_jerk(tau: jax.Array) -> jax.Array:
  """Minimum-jerk phase ``10 tau^3 - 15 tau^4 + 6 tau^5`` for tau in [0, 1]."""
  return tau ** 3 * (10.0 - 15.0 * tau + 6.0 * tau ** 2)


def approach_direction(berry: jax.Array, jitter: jax.Array) -> jax.Array:
  """Approach axis (3,) for a berry: horizontal from the base, tilted down.

  The tilt is ``0.40 + 0.08 * jitter[0]`` rad below the horizontal and the heading turns by
  ``0.10 * jitter[1]`` rad (jitter in [-1, 1]). The real demonstrations end with the approach
  axis about 14 degrees down; jaxpick's clusters are a little closer, where the wrist (joint 6)
  needs a steeper approach to stay inside its limit.
  """
  dt = berry.dtype
  tilt = 0.40 + 0.08 * jitter[0]
  yaw = jnp.arctan2(berry[1], berry[0]) + 0.10 * jitter[1]
  return jnp.stack([jnp.cos(tilt) * jnp.cos(yaw), jnp.cos(tilt) * jnp.sin(yaw),
                    -jnp.sin(tilt)]).astype(dt)


def _demo_one(key, berry, t_max: int, t_min: int, t_hi: int):
  """One demonstration: (q (t_max, 7), length, goal (3,), ik residual)."""
  k_tilt, k_off, k_init, k_via, k_len, k_home = jax.random.split(key, 6)
  dt = berry.dtype
  a = approach_direction(berry, jax.random.uniform(k_tilt, (2,), dt, -1.0, 1.0))
  standoff = jax.random.uniform(k_off, (), dt, 0.06, 0.08)
  goal = berry - standoff * a
  lo, hi = (jnp.asarray(x, dt) for x in _model.joint_limits())
  rest = jnp.asarray(REACH_POSTURE, dt)
  q_init = jnp.clip(rest + 0.05 * jax.random.normal(k_init, (7,), dt), lo, hi)
  qg = K.ik_one(goal, a, q_init, rest, n_iter=150, damping=0.03, rot_weight=1.0)
  qg = K.ik_one(goal, a, qg, rest, n_iter=60, damping=0.01, rot_weight=1.0, null_gain=0.0)
  p, r = K._ee_pose_one(qg)
  resid = jnp.maximum(jnp.linalg.norm(p - goal), 0.1 * jnp.linalg.norm(r[:, 2] - a))
  q0 = jnp.clip(jnp.asarray(_model.HOME_Q, dt) + 0.01 * jax.random.normal(k_home, (7,), dt),
                lo + 1e-3, hi - 1e-3)
  delta = 0.12 * jax.random.normal(k_via, (7,), dt)
  s_grid = jnp.linspace(0.0, 1.0, 65, dtype=dt)[:, None]
  path = (1 - s_grid) * q0[None] + s_grid * qg[None] + 4 * s_grid * (1 - s_grid) * delta[None]
  inside = jnp.all((path > lo[None] + 1e-3) & (path < hi[None] - 1e-3), axis=0)
  delta = jnp.where(inside, delta, 0.0)
  length = jax.random.randint(k_len, (), t_min, t_hi + 1)
  t = jnp.arange(t_max)
  tau = jnp.clip(t.astype(dt) / (length - 1).astype(dt), 0.0, 1.0)[:, None]
  s = min_jerk(tau)
  q = (1 - s) * q0[None] + s * qg[None] + 4 * s * (1 - s) * delta[None]
  pad = jnp.broadcast_to((t >= length - 1)[:, None], q.shape)
  q = jnp.where(pad, jnp.broadcast_to(qg, q.shape), q)  # exact padding with the last value
  return q, length, goal, resid


def make_demos(*, key: jax.Array, n_per_target: int = 10, n_berries: int = 20,
               t_min: int = 150, t_max: int = 300) -> dict[str, np.ndarray]:
  """Builds the demonstration set: 5 clusters x ``n_berries`` x ``n_per_target``.

  Args:
    key: PRNG key.
    n_per_target: demonstrations per berry.
    n_berries: berries per cluster.
    t_min, t_max: range of durations in steps at 30 Hz (inclusive).

  Returns:
    A dict in the file format of this module (NumPy arrays), plus ``ik_residual`` (M,) f32
    (m: the larger of the position error and 0.1 x the approach-axis error of the goal).
  """
  berries, tid, cid = [], [], []
  for c in range(_scene.N_CLUSTERS):
    sc = _scene.make_cluster(c, n_berries)
    for b in range(n_berries):
      for _ in range(n_per_target):
        berries.append(sc.berries[b])
        tid.append(b)
        cid.append(c)
  berries = jnp.asarray(np.array(berries), jnp.float32)
  keys = jax.random.split(key, len(berries))
  fn = K.cpu_safe_jit(jax.vmap(lambda k, b: _demo_one(k, b, t_max, t_min, t_max)))
  q, length, goal, resid = fn(keys, berries)
  x = np.array(K.cpu_safe_jit(K.task_space)(q), np.float32)
  q, length = np.asarray(q, np.float32), np.asarray(length)
  for i, n in enumerate(length):  # pad x exactly with its last value, too
    x[i, n:] = x[i, n - 1]
  return {"q": np.asarray(q, np.float32), "x": np.asarray(x, np.float32),
          "length": np.asarray(length, np.int32), "target_id": np.asarray(tid, np.int32),
          "target_pos": np.asarray(berries, np.float32), "cluster_id": np.asarray(cid, np.int32),
          "dt": np.float32(_model.CONTROL_DT), "goal_pos": np.asarray(goal, np.float32),
          "ik_residual": np.asarray(resid, np.float32)}


def save_demos(path: str | os.PathLike, demos: dict[str, np.ndarray]) -> pathlib.Path:
  """Writes demonstrations (checked with :func:`check_demos`) to ``path`` (``.npz``)."""
  check_demos(demos, str(path))
  path = pathlib.Path(path)
  path.parent.mkdir(parents=True, exist_ok=True)
  np.savez(path, **{k: np.asarray(v) for k, v in demos.items()})
  return path


def check_demos(d: dict, where: str = "<demos>") -> None:
  """Checks the file format of this module.

  Raises:
    DatasetError: naming ``where`` and the offending key or demonstration.
  """
  missing = [k for k in DEMO_KEYS if k not in d]
  if missing:
    raise DatasetError(f"{where}: missing keys {missing} (expected {list(DEMO_KEYS)})")
  q, x = np.asarray(d["q"]), np.asarray(d["x"])
  if q.ndim != 3 or q.shape[2] != 7:
    raise DatasetError(f"{where}: 'q' must be (M, T_max, 7), got {q.shape}")
  m, t_max, _ = q.shape
  want = {"x": (m, t_max, 7), "length": (m,), "target_id": (m,), "target_pos": (m, 3),
          "cluster_id": (m,), "dt": ()}
  if "goal_pos" in d:
    want["goal_pos"] = (m, 3)
  for k, s in want.items():
    if np.shape(d[k]) != s:
      raise DatasetError(f"{where}: '{k}' must have shape {s}, got {np.shape(d[k])}")
  for k in ("q", "x", "target_pos"):
    if np.asarray(d[k]).dtype != np.float32:
      raise DatasetError(f"{where}: '{k}' must be float32, got {np.asarray(d[k]).dtype}")
  for k in ("length", "target_id", "cluster_id"):
    if np.asarray(d[k]).dtype != np.int32:
      raise DatasetError(f"{where}: '{k}' must be int32, got {np.asarray(d[k]).dtype}")
  if not np.isclose(float(d["dt"]), _model.CONTROL_DT):
    raise DatasetError(f"{where}: 'dt' must be 1/30, got {float(d['dt'])}")
  length = np.asarray(d["length"])
  bad = np.flatnonzero((length < 2) | (length > t_max))
  if bad.size:
    raise DatasetError(f"{where}: demonstration {bad[0]} has length {length[bad[0]]} "
                       f"outside [2, {t_max}]")
  for k in ("q", "x", "target_pos"):
    bad = np.flatnonzero(~np.all(np.isfinite(np.asarray(d[k]).reshape(m, -1)), axis=1))
    if bad.size:
      raise DatasetError(f"{where}: demonstration {bad[0]} has non-finite values in '{k}'")
  lo, hi = _model.joint_limits()
  viol = np.flatnonzero(np.any((q < lo - 1e-3) | (q > hi + 1e-3), axis=(1, 2)))
  if viol.size:
    raise DatasetError(f"{where}: demonstration {viol[0]} leaves the Panda's joint limits")
  qn = np.linalg.norm(x[..., 3:], axis=-1)
  bad = np.flatnonzero(np.any(np.abs(qn - 1) > 1e-3, axis=1))
  if bad.size:
    raise DatasetError(f"{where}: demonstration {bad[0]} has a non-unit quaternion in 'x'")
  jump = np.linalg.norm(np.diff(x[..., 3:], axis=1), axis=-1).max(1)
  bad = np.flatnonzero(jump > 0.5)
  if bad.size:
    raise DatasetError(f"{where}: demonstration {bad[0]} has a quaternion sign flip or jump "
                       f"({jump[bad[0]]:.2f}) in 'x'")
  idx = np.arange(t_max)[None, :, None] >= (length[:, None, None] - 1)
  last_q = q[np.arange(m), length - 1][:, None, :]
  bad = np.flatnonzero(np.any(idx & (q != last_q), axis=(1, 2)))
  if bad.size:
    raise DatasetError(f"{where}: demonstration {bad[0]} is not padded with its last value "
                       f"after step {length[bad[0]]}")


def load_demos(path: str | os.PathLike) -> dict[str, np.ndarray]:
  """Loads and checks a demonstration file written by ``scripts/make_demos.py``.

  Returns:
    A dict of NumPy arrays with the keys of the module's format table.

  Raises:
    DatasetError: file missing or unreadable, or the contents break the format.
  """
  path = pathlib.Path(path)
  d = read_npz(path, missing="no such demonstration file (write one with "
                              "scripts/make_demos.py --out runs/demos)")
  check_demos(d, str(path))
  return d


def load_or_make_demos(demos=None, *, key: jax.Array | None = None) -> tuple[dict, str]:
  """``(demos, where)``: the given ``.npz``, else ``runs/demos/demos.npz`` if it exists, else a
  fresh :func:`make_demos` set (not saved)."""
  if demos is None and pathlib.Path("runs/demos/demos.npz").is_file():
    demos = "runs/demos/demos.npz"
  if demos is not None:
    return load_demos(demos), str(demos)
  key = jax.random.key(0) if key is None else key
  return make_demos(key=key), "generated (jaxpick.sim.make_demos, key 0)"
