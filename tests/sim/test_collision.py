"""Capsule clearances against MuJoCo's own geom distance, and the segment distance."""

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
import pytest
from hypothesis import given, strategies as st
from hypothesis.extra import numpy as hnp

from jaxpick import sim
from jaxpick.sim import _collision as C


@pytest.fixture(scope="module")
def scene_model(menagerie):
  sc = sim.make_cluster(1)
  xml = sim.scene_xml(sc)
  return sc, xml, sim.load_model(xml)



def _tol():
  """float32 on CPU: 2e-5 m. On a GPU, XLA's TF32 matmuls in the forward kinematics cost
  another ~1e-5 m (measured 2.3e-5 on an H100)."""
  return 2e-5 if jax.default_backend() == "cpu" else 1e-4

def _brute(p0, p1, q0, q1, n=401):
  s = np.linspace(0, 1, n)
  a = p0 + s[:, None] * (p1 - p0)
  b = q0 + s[:, None] * (q1 - q0)
  return np.min(np.linalg.norm(a[:, None] - b[None], axis=-1))


seg = hnp.arrays(np.float64, (4, 3), elements=st.floats(-1, 1))


@given(seg, st.booleans(), st.booleans())
def test_segment_distance_matches_dense_sampling(pts, degenerate_a, degenerate_b):
  p0, p1, q0, q1 = pts
  if degenerate_a:
    p1 = p0
  if degenerate_b:
    q1 = q0
  d = float(C.segment_distance(*(jnp.asarray(x, jnp.float32) for x in (p0, p1, q0, q1))))
  ref = _brute(p0, p1, q0, q1)
  # Dense sampling overestimates by at most half a sampling step of each segment.
  step = (np.linalg.norm(p1 - p0) + np.linalg.norm(q1 - q0)) / 400
  assert ref - step - 1e-5 <= d <= ref + 1e-5


def test_clearances_match_mj_geom_distance(scene_model):
  sc, xml, m = scene_model
  geom = C.geometry_for(xml)
  d = mujoco.MjData(m)
  rng = np.random.default_rng(0)
  lo, hi = sim.joint_limits()
  # Postures reaching into the plant, so that some pairs penetrate.
  qs = np.clip(np.array([0.1, 0.45, 0.1, -1.7, -0.05, 3.0, 0.65]) + rng.normal(0, 0.25, (12, 7)),
               lo, hi)
  fn = jax.jit(jax.vmap(lambda q: C.clearances(q, geom)))
  tol = _tol()
  out = jax.tree.map(np.asarray, fn(jnp.asarray(qs, jnp.float32)))
  gid = {n: mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, n)
         for n in geom.arm_names + geom.env_names}
  fromto = np.zeros(6)
  n_pen = 0
  for k, q in enumerate(qs):
    d.qpos[:] = q
    mujoco.mj_kinematics(m, d)
    for p, (i, j) in enumerate(geom.plant_pairs):
      ref = mujoco.mj_geomDistance(m, d, gid[geom.arm_names[i]], gid[geom.env_names[j]], 10.0,
                                   fromto)
      np.testing.assert_allclose(out["plant"][k, p], ref, atol=tol)
      n_pen += ref < 0
    for p, (i, j) in enumerate(geom.self_pairs):
      ref = mujoco.mj_geomDistance(m, d, gid[geom.arm_names[i]], gid[geom.arm_names[j]], 10.0,
                                   fromto)
      np.testing.assert_allclose(out["self"][k, p], ref, atol=tol)
  assert n_pen > 0  # the test visits penetrating pairs, not only far ones


def test_floor_clearance(scene_model):
  _, xml, m = scene_model
  geom = C.geometry_for(xml)
  q = jnp.asarray(sim.HOME_Q, jnp.float32)
  c = C.clearances(q, geom)
  d = mujoco.MjData(m)
  d.qpos[:] = sim.HOME_Q
  mujoco.mj_kinematics(m, d)
  floor = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "floor")
  ref = [mujoco.mj_geomDistance(m, d, floor, mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM,
                                                              geom.arm_names[i]), 10.0, np.zeros(6))
         for i in geom.floor_geoms]
  np.testing.assert_allclose(c["floor"], ref, atol=_tol())
  assert float(jnp.min(c["self"])) > 0  # the home pose is free of self-contact
