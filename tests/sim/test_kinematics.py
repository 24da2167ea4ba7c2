"""Forward kinematics, task space and IK against MuJoCo C."""

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
import pytest

from jaxpick import sim
from jaxpick.sim import _demos, _kinematics as K


@pytest.fixture(scope="module")
def cmodel(menagerie):
  return mujoco.MjModel.from_xml_path(str(sim.model_path()))


def _c_fk(m, qs):
  d = mujoco.MjData(m)
  pos, quat = [], []
  for q in qs:
    d.qpos[:] = q
    mujoco.mj_kinematics(m, d)
    pos.append(d.site(sim.EE_NAME).xpos.copy())
    qq = np.zeros(4)
    mujoco.mju_mat2Quat(qq, d.site(sim.EE_NAME).xmat)
    quat.append(qq * np.sign(qq[0]))
  return np.array(pos), np.array(quat)


def test_fk_matches_mujoco(cmodel, maybe_jit):
  lo, hi = sim.joint_limits()
  qs = np.random.default_rng(0).uniform(lo, hi, (64, 7))
  ref_p, ref_q = _c_fk(cmodel, qs)
  p = maybe_jit(sim.forward_kinematics)(jnp.asarray(qs, jnp.float32))
  np.testing.assert_allclose(p, ref_p, atol=1e-5)
  x = maybe_jit(sim.task_space)(jnp.asarray(qs.reshape(8, 8, 7), jnp.float32))
  assert x.shape == (8, 8, 7)
  np.testing.assert_allclose(x.reshape(64, 7)[:, :3], ref_p, atol=1e-5)
  hemi = np.sign(ref_q @ K.home_quat())[:, None]  # task_space picks the home hemisphere
  np.testing.assert_allclose(x.reshape(64, 7)[:, 3:], ref_q * hemi, atol=1e-5)


def test_home_pose_in_front():
  p = np.asarray(sim.forward_kinematics(jnp.asarray(sim.HOME_Q, jnp.float32)))
  assert p.shape == (3,)
  assert 0.2 < p[0] < 0.4 and abs(p[1]) < 0.05 and 0.5 < p[2] < 0.7


def test_fk_rejects_bad_shape():
  with pytest.raises(ValueError, match="last axis of 7"):
    sim.forward_kinematics(jnp.zeros((3, 6)))


def test_mat_to_quat_round_trip():
  rng = np.random.default_rng(1)
  q = rng.normal(size=(200, 4))
  q /= np.linalg.norm(q, axis=1, keepdims=True)
  q *= np.sign(q[:, :1])
  mats = np.stack([K._model._quat_to_mat(x) for x in q])
  np.testing.assert_allclose(K.mat_to_quat(jnp.asarray(mats, jnp.float32)), q, atol=2e-6)


def test_ik_reaches_reachable_goals():
  """Goals made by FK of random postures near the reach posture are solved to < 1 mm."""
  rng = np.random.default_rng(2)
  q_true = sim.HOME_Q * 0 + np.array([0.1, 0.6, 0.3, -1.8, -0.05, 3.0, 0.65])
  q_true = q_true + rng.normal(0, 0.15, (8, 7))
  p, r = sim.ee_pose(jnp.asarray(q_true, jnp.float32))
  rest = jnp.asarray([0.1, 0.6, 0.3, -1.2, -0.05, 3.1, 0.65], jnp.float32)
  solve = jax.jit(jax.vmap(lambda g, z: K.ik_one(g, z, K.ik_one(g, z, rest, rest, n_iter=150,
                                                                     damping=0.03, rot_weight=1.0),
                                                 rest, n_iter=60, damping=0.01, rot_weight=1.0,
                                                 null_gain=0.0)))
  q = solve(p, r[:, :, 2])
  p2, r2 = sim.ee_pose(q)
  assert float(jnp.max(jnp.linalg.norm(p2 - p, axis=-1))) < 1e-3
  assert float(jnp.max(jnp.linalg.norm(r2[:, :, 2] - r[:, :, 2], axis=-1))) < 1e-2
  lo, hi = sim.joint_limits()
  assert np.all((np.asarray(q) >= lo) & (np.asarray(q) <= hi))


def test_goal_configuration_moves_the_tcp_onto_the_target_keeping_the_approach_axis():
  rng = np.random.default_rng(3)
  q_near = np.asarray(_demos.REACH_POSTURE) + rng.normal(0, 0.1, (2, 3, 7))
  p, r = sim.ee_pose(jnp.asarray(q_near, jnp.float32))
  targets = np.asarray(p) + rng.uniform(-0.04, 0.04, (2, 3, 3))  # a few cm away
  q, resid = sim.goal_configuration(targets, q_near)
  assert q.shape == (2, 3, 7) and resid.shape == (2, 3)
  p2, r2 = sim.ee_pose(q)
  np.testing.assert_allclose(np.asarray(resid), np.linalg.norm(np.asarray(p2) - targets, axis=-1),
                             atol=1e-6)
  assert float(np.max(resid)) < 1e-3
  assert float(jnp.max(jnp.linalg.norm(r2[..., 2] - r[..., 2], axis=-1))) < 2e-2
  lo, hi = sim.joint_limits()
  assert np.all((np.asarray(q) >= lo) & (np.asarray(q) <= hi))
  with pytest.raises(ValueError, match="goal_configuration"):
    sim.goal_configuration(targets[..., :2], q_near)


def test_goal_configuration_with_a_given_approach_axis():
  q_near = np.asarray(_demos.REACH_POSTURE)[None].repeat(4, 0)
  berries = np.array([[0.75, 0.0, 0.5], [0.78, 0.15, 0.55], [0.8, -0.1, 0.45], [0.76, 0.1, 0.42]])
  a = np.stack([np.asarray(_demos.approach_direction(jnp.asarray(b, jnp.float32),
                                                     jnp.zeros(2))) for b in berries])
  goals = berries - 0.07 * a
  q, resid, ang = sim.goal_configuration(goals, q_near, a, return_angle=True)
  assert float(np.max(resid)) < 1e-3 and float(np.max(ang)) < 2e-2
  _, r = sim.ee_pose(q)
  np.testing.assert_allclose(np.asarray(r)[:, :, 2], a, atol=2e-2)
