"""Forward kinematics of the derived Panda in pure JAX, its Jacobian and damped least-squares IK.

The chain is read once from the compiled ``mujoco.MjModel`` (body offsets, joint axes and
anchors, site offsets) into NumPy constants, so :func:`forward_kinematics` is exactly MuJoCo's
``mj_kinematics`` for the arm (checked against MuJoCo C to 1e-5 m in float32).

Rotations are 3 x 3 matrices (matrix products fuse well; long chains of quaternion products
trigger the XLA:CPU fusion slowdown of ``NOTES.md``).
"""

from __future__ import annotations

import dataclasses
import functools

import jax
import jax.numpy as jnp
import numpy as np

from jaxpick.sim import _model


@dataclasses.dataclass(frozen=True, eq=False)
class Chain:
  """The arm's kinematic tree as NumPy arrays (body order as in MuJoCo, world excluded).

  Attributes:
    parent: (nb,) index of the parent body in this list, -1 for a child of the world.
    pos, rot: (nb, 3), (nb, 3, 3) body frame in its parent's frame at q = 0.
    qadr: (nb,) index into q of the body's hinge, -1 if the body is welded.
    axis, anchor: (nb, 3) joint axis and anchor in the body frame.
    names: body names.
    site_body, site_pos: body index and local position of the EE site.
  """
  parent: np.ndarray
  pos: np.ndarray
  rot: np.ndarray
  qadr: np.ndarray
  axis: np.ndarray
  anchor: np.ndarray
  names: tuple[str, ...]
  site_body: int
  site_pos: np.ndarray
  site_rot: np.ndarray


def chain_from_model(m) -> Chain:
  """Reads the kinematic tree of a ``mujoco.MjModel`` with hinge joints only."""
  import mujoco
  nb = m.nbody - 1
  parent = m.body_parentid[1:] - 1
  rot = np.stack([_model._quat_to_mat(m.body_quat[b]) for b in range(1, m.nbody)])
  qadr = np.full(nb, -1)
  axis = np.zeros((nb, 3))
  anchor = np.zeros((nb, 3))
  for j in range(m.njnt):
    if m.jnt_type[j] != mujoco.mjtJoint.mjJNT_HINGE:
      raise ValueError(f"jaxpick.sim: joint {j} of the model is not a hinge")
    b = m.jnt_bodyid[j] - 1
    qadr[b] = m.jnt_qposadr[j]
    axis[b] = m.jnt_axis[j]
    anchor[b] = m.jnt_pos[j]
  sid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, _model.EE_NAME)
  names = tuple(mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, b) for b in range(1, m.nbody))
  return Chain(parent=parent, pos=m.body_pos[1:].copy(), rot=rot, qadr=qadr, axis=axis,
               anchor=anchor, names=names, site_body=int(m.site_bodyid[sid]) - 1,
               site_pos=m.site_pos[sid].copy(), site_rot=_model._quat_to_mat(m.site_quat[sid]))


@functools.lru_cache(maxsize=1)
def arm_chain() -> Chain:
  """The chain of the derived Panda (cached)."""
  return chain_from_model(_model.load_model())


def _axis_angle(axis, angle):
  """Rodrigues: rotation matrix (3, 3) about a unit ``axis`` (3,) by ``angle`` ()."""
  k = jnp.asarray(axis, angle.dtype)
  kx = jnp.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]], angle.dtype)
  eye = jnp.eye(3, dtype=angle.dtype)
  return eye + jnp.sin(angle) * kx + (1.0 - jnp.cos(angle)) * (kx @ kx)


def body_poses(q: jax.Array, chain: Chain | None = None) -> tuple[jax.Array, jax.Array]:
  """World positions and rotations of every arm body for one configuration.

  Args:
    q: (7,) joint angles, rad.
    chain: kinematic tree (default: the derived Panda).

  Returns:
    ``(xpos, xmat)``: (nb, 3) and (nb, 3, 3), as MuJoCo's ``data.xpos`` / ``data.xmat``
    (bodies after the world, in model order).
  """
  chain = arm_chain() if chain is None else chain
  dt = q.dtype
  xpos, xmat = [], []
  for b in range(len(chain.names)):
    p_loc = jnp.asarray(chain.pos[b], dt)
    r_loc = jnp.asarray(chain.rot[b], dt)
    if chain.qadr[b] >= 0:
      rj = _axis_angle(chain.axis[b], q[chain.qadr[b]])
      a = jnp.asarray(chain.anchor[b], dt)
      # Rotation about the anchor a (in the body frame): x -> a + Rj (x - a).
      p_loc = p_loc + r_loc @ (a - rj @ a)
      r_loc = r_loc @ rj
    pb = chain.parent[b]
    if pb < 0:
      xpos.append(p_loc)
      xmat.append(r_loc)
    else:
      xpos.append(xpos[pb] + xmat[pb] @ p_loc)
      xmat.append(xmat[pb] @ r_loc)
  return jnp.stack(xpos), jnp.stack(xmat)


def _ee_pose_one(q, chain=None):
  chain = arm_chain() if chain is None else chain
  xpos, xmat = body_poses(q, chain)
  b = chain.site_body
  p = xpos[b] + xmat[b] @ jnp.asarray(chain.site_pos, q.dtype)
  r = xmat[b] @ jnp.asarray(chain.site_rot, q.dtype)
  return p, r


def _concrete_joint_angles(q, where: str = "jaxpick.sim"):
  """Checks joint angles given as concrete values (not traced): numeric, finite, (..., 7).

  Traced values (inside ``jit``/``vmap``) pass through unchecked: a check there would be a
  data-dependent branch. Raises ``ValueError`` naming the first bad row.
  """
  if isinstance(q, jax.core.Tracer):
    return q
  try:
    a = np.asarray(q)
  except (TypeError, ValueError) as e:
    raise ValueError(f"{where}: joint angles must be an array of numbers ({e})") from None
  if a.dtype.kind not in "iuf":
    raise ValueError(f"{where}: joint angles must be numbers, got dtype {a.dtype}")
  if a.shape[-1:] != (7,):
    raise ValueError(f"{where}: joint angles must have a last axis of 7, got shape {a.shape}")
  if a.size == 0:
    raise ValueError(f"{where}: no joint angles given (shape {a.shape})")
  flat = a.reshape(-1, 7)
  bad = np.flatnonzero(~np.isfinite(flat).all(1))
  if bad.size:
    raise ValueError(f"{where}: joint angles are not finite in row {bad[0]} of {len(flat)} "
                     f"({flat[bad[0]].tolist()})")
  return q


def _batched(fn, q):
  q = jnp.asarray(_concrete_joint_angles(q))
  if q.shape[-1:] != (7,):
    raise ValueError(f"jaxpick.sim: joint angles must have a last axis of 7, got shape {q.shape}")
  if not jnp.issubdtype(q.dtype, jnp.floating):
    q = q.astype(jnp.float32)
  flat = q.reshape(-1, 7)
  out = jax.vmap(fn)(flat)
  return jax.tree.map(lambda o: o.reshape(q.shape[:-1] + o.shape[1:]), out)


def forward_kinematics(q: jax.Array) -> jax.Array:
  """End-effector position of the Panda: the ``tcp`` site (:data:`EE_NAME`), base frame.

  The ``tcp`` site sits on the ``hand`` body, 0.1034 m along its z axis (between the
  fingertips). Equal to MuJoCo's ``data.site("tcp").xpos`` after ``mj_kinematics`` on the file
  :func:`model_path` (the robot base ``link0`` is the world origin).

  Args:
    q: (..., 7) joint angles, rad.

  Returns:
    (..., 3) positions, m.

  Example:
    >>> p = forward_kinematics(jnp.asarray(HOME_Q, jnp.float32))  # about [0.276, -0.019, 0.584]
  """
  return _batched(lambda x: _ee_pose_one(x)[0], q)


def ee_pose(q: jax.Array) -> tuple[jax.Array, jax.Array]:
  """Position (..., 3) and rotation matrix (..., 3, 3) of the ``tcp`` site."""
  return _batched(_ee_pose_one, q)


def mat_to_quat(r: jax.Array) -> jax.Array:
  """Rotation matrices (..., 3, 3) to unit quaternions (..., 4), (w, x, y, z), w >= 0.

  Uses the branch of the largest diagonal term (Shepperd's method) for stability.
  """
  m00, m11, m22 = r[..., 0, 0], r[..., 1, 1], r[..., 2, 2]
  tr = m00 + m11 + m22
  cands = jnp.stack([
      jnp.stack([1 + tr, r[..., 2, 1] - r[..., 1, 2], r[..., 0, 2] - r[..., 2, 0],
                 r[..., 1, 0] - r[..., 0, 1]], -1),
      jnp.stack([r[..., 2, 1] - r[..., 1, 2], 1 + m00 - m11 - m22, r[..., 0, 1] + r[..., 1, 0],
                 r[..., 0, 2] + r[..., 2, 0]], -1),
      jnp.stack([r[..., 0, 2] - r[..., 2, 0], r[..., 0, 1] + r[..., 1, 0], 1 - m00 + m11 - m22,
                 r[..., 1, 2] + r[..., 2, 1]], -1),
      jnp.stack([r[..., 1, 0] - r[..., 0, 1], r[..., 0, 2] + r[..., 2, 0],
                 r[..., 1, 2] + r[..., 2, 1], 1 - m00 - m11 + m22], -1)], -2)
  which = jnp.argmax(jnp.stack([tr, m00, m11, m22], -1), -1)
  qv = jnp.take_along_axis(cands, which[..., None, None], axis=-2)[..., 0, :]
  qv = qv / jnp.linalg.norm(qv, axis=-1, keepdims=True)
  return jnp.where(qv[..., :1] < 0, -qv, qv)


@functools.lru_cache(maxsize=1)
def home_quat() -> np.ndarray:
  """The ``tcp`` orientation quaternion (w, x, y, z) at the home pose (float64)."""
  import mujoco
  m = _model.load_model()
  d = mujoco.MjData(m)
  d.qpos[:] = _model.HOME_Q
  mujoco.mj_kinematics(m, d)
  out = np.zeros(4)
  mujoco.mju_mat2Quat(out, d.site(_model.EE_NAME).xmat)
  return out


def task_space(q: jax.Array, reference: jax.Array | None = None) -> jax.Array:
  """Task-space pose (..., 7): ``tcp`` position and orientation quaternion (w, x, y, z).

  q and -q are the same rotation; the sign is chosen so that each quaternion lies in the
  hemisphere of ``reference`` (default: the tcp quaternion at the home pose, :func:`home_quat`,
  whose w is only 0.03), i.e. ``dot(quat, reference) >= 0``. Reaching motions stay well within
  90 degrees of the home orientation, so trajectories are continuous and all demonstrations
  share one sign convention (a ``w >= 0`` rule would flip signs where w crosses 0).
  """
  p, r = ee_pose(q)
  quat = mat_to_quat(r)
  ref = jnp.asarray(home_quat() if reference is None else reference, quat.dtype)
  ref = jnp.broadcast_to(ref, quat.shape)
  sign = jnp.where(jnp.sum(quat * ref, -1, keepdims=True) < 0, -1.0, 1.0).astype(quat.dtype)
  return jnp.concatenate([p, quat * sign], -1)


def _rot_error(r, r_goal):
  """Axis-angle-ish orientation error (3,) taking ``r`` to ``r_goal`` (small-angle log map)."""
  e = r_goal @ r.T
  return 0.5 * jnp.array([e[2, 1] - e[1, 2], e[0, 2] - e[2, 0], e[1, 0] - e[0, 1]], r.dtype)


def ik_one(p_goal: jax.Array, z_goal: jax.Array, q_init: jax.Array, q_rest: jax.Array, *,
           n_iter: int = 100, damping: float = 0.05, rot_weight: float = 0.3,
           null_gain: float = 0.1) -> jax.Array:
  """Damped least-squares IK for one goal: position and approach axis of the ``tcp``.

  Solves for q with the tcp at ``p_goal`` and its z axis (the approach direction) along
  ``z_goal`` (5 constraints; the roll about the approach axis is left free), by iterating

  .. math:: \\Delta q = J^T (J J^T + \\lambda^2 I)^{-1} e + (I - J^+ J) k (q_{rest} - q)

  and clipping to the joint limits.

  Args:
    p_goal: (3,) goal position, base frame.
    z_goal: (3,) unit approach direction.
    q_init: (7,) start of the iteration.
    q_rest: (7,) posture the null-space term pulls towards.
    n_iter: iterations (fixed, for static shapes).
    damping: lambda.
    rot_weight: weight (m per rad) of the approach-axis error.
    null_gain: k.

  Returns:
    (7,) joint angles.

  References:
    Wampler (1986), Buss (2004) "Introduction to inverse kinematics with Jacobian transpose,
    pseudoinverse and damped least squares methods", eq. 11.
  """
  lo, hi = (jnp.asarray(x, q_init.dtype) for x in _model.joint_limits())

  def residual(q):
    p, r = _ee_pose_one(q)
    z = r[:, 2]
    return jnp.concatenate([p_goal - p, rot_weight * jnp.cross(z, z_goal)])

  def body(q, _):
    e = residual(q)
    jac = -jax.jacfwd(residual)(q)
    jjt = jac @ jac.T + damping ** 2 * jnp.eye(6, dtype=q.dtype)
    dq = jac.T @ jnp.linalg.solve(jjt, e)
    jpinv = jac.T @ jnp.linalg.solve(jjt, jnp.eye(6, dtype=q.dtype))
    null = (jnp.eye(7, dtype=q.dtype) - jpinv @ jac) @ (null_gain * (q_rest - q))
    q = jnp.clip(q + dq + null, lo + 1e-3, hi - 1e-3)
    return q, None

  q, _ = jax.lax.scan(body, q_init, None, length=n_iter)
  return q


@jax.jit
def _goal_configuration(targets, q_near, approach, use_approach):
  def one(p, q0, a, use):
    z = jnp.where(use, a, _ee_pose_one(q0)[1][:, 2])
    q = ik_one(p, z, q0, q0, n_iter=100, damping=0.02, rot_weight=1.0, null_gain=0.0)
    p_q, r_q = _ee_pose_one(q)
    return q, jnp.linalg.norm(p_q - p), jnp.arccos(jnp.clip(r_q[:, 2] @ z, -1.0, 1.0))
  return jax.vmap(one, in_axes=(0, 0, 0, None))(targets, q_near, approach, use_approach)


def goal_configuration(targets: jax.Array, q_near: jax.Array, approach: jax.Array | None = None,
                       *, return_angle: bool = False):
  """Joint angles near ``q_near`` that put the ``tcp`` on ``targets`` (batched IK).

  For conditioning a ProMP on a target: ``q_near`` is typically the final configuration of the
  ProMP mean. The tcp's approach axis (its z) is ``approach`` when given, else the one of
  ``q_near``; the position is moved onto the target with :func:`ik_one` (100 damped
  least-squares iterations from ``q_near``, no null-space pull), and the result stays inside
  the joint limits.

  Args:
    targets: (..., 3) tcp goals, base frame, m.
    q_near: (..., 7) start configurations, rad.
    approach: optional (..., 3) unit approach directions.
    return_angle: also return the remaining approach-axis error, rad.

  Returns:
    ``(q (..., 7), residual (...,))`` and, with ``return_angle``, ``angle (...,)``: the
    configurations and their tcp distance to the target, m (check it: an unreachable target
    leaves a large residual).
  """
  targets = jnp.asarray(targets, jnp.float32)
  q_near = jnp.asarray(q_near, jnp.float32)
  if (targets.shape[-1:] != (3,) or q_near.shape[-1:] != (7,)
      or targets.shape[:-1] != q_near.shape[:-1]):
    raise ValueError(f"goal_configuration: need targets (..., 3) and q_near (..., 7) with the "
                     f"same leading shape, got {targets.shape} and {q_near.shape}")
  lead = targets.shape[:-1]
  use = approach is not None
  a = jnp.zeros_like(targets) if approach is None else jnp.asarray(approach, jnp.float32)
  if a.shape != targets.shape:
    raise ValueError(f"goal_configuration: approach must have the shape of targets "
                     f"{targets.shape}, got {a.shape}")
  a = a / jnp.maximum(jnp.linalg.norm(a, axis=-1, keepdims=True), 1e-12)
  q, res, ang = _goal_configuration(targets.reshape(-1, 3), q_near.reshape(-1, 7),
                                    a.reshape(-1, 3), use)
  out = (q.reshape(lead + (7,)), res.reshape(lead))
  return out + (ang.reshape(lead),) if return_angle else out


def cpu_safe_jit(fn, **kw):
  """``jax.jit`` that turns off the XLA:CPU fusion pass (NOTES.md) when the backend is CPU."""
  if jax.default_backend() == "cpu":
    kw = dict(kw, compiler_options={"xla_disable_hlo_passes": "fusion"})
  return jax.jit(fn, **kw)
