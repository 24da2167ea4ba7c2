"""Demonstrations: the generator's invariants, the file format and the loader's checks."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from hypothesis import given, strategies as st

from jaxpick import sim
from jaxpick.data.scene import DatasetError


pytestmark = pytest.mark.xdist_group("sim_demos")   # its fixture built once, on one worker


@pytest.fixture(scope="module")
def demos(menagerie):
  return sim.make_demos(key=jax.random.key(0), n_per_target=2, n_berries=2, t_min=20, t_max=40)


def test_shapes_and_dtypes(demos):
  m = 5 * 2 * 2
  assert demos["q"].shape == (m, 40, 7) and demos["q"].dtype == np.float32
  assert demos["x"].shape == (m, 40, 7) and demos["x"].dtype == np.float32
  for k in ("length", "target_id", "cluster_id"):
    assert demos[k].shape == (m,) and demos[k].dtype == np.int32
  assert demos["target_pos"].shape == (m, 3) and demos["target_pos"].dtype == np.float32
  assert demos["dt"].shape == () and np.isclose(demos["dt"], 1 / 30)
  assert set(np.unique(demos["cluster_id"])) == set(range(5))
  assert demos["length"].min() >= 20 and demos["length"].max() <= 40


def test_generator_invariants(demos):
  q, n = demos["q"], demos["length"]
  idx = np.arange(len(q))
  last = q[idx, n - 1]
  # Starts near home, ends at the IK goal, which is in front of the target berry.
  assert np.abs(q[:, 0] - sim.HOME_Q).max() < 0.05
  p_end = np.asarray(sim.forward_kinematics(jnp.asarray(last)))
  np.testing.assert_allclose(p_end, demos["goal_pos"], atol=1e-3)
  standoff = np.linalg.norm(demos["target_pos"] - demos["goal_pos"], axis=1)
  assert np.all((standoff > 0.059) & (standoff < 0.081))
  # Berries come from the fixed clusters.
  for i in idx:
    sc = sim.make_cluster(int(demos["cluster_id"][i]), 2)
    np.testing.assert_allclose(demos["target_pos"][i], sc.berries[demos["target_id"][i]], atol=1e-6)
  # Minimum-jerk timing: at rest at both ends.
  v0 = np.abs(q[:, 1] - q[:, 0]).max()
  v_end = np.abs(q[idx, n - 1] - q[idx, n - 2]).max()
  v_mid = np.abs(np.diff(q, axis=1)).max()
  assert v0 < 0.05 * v_mid and v_end < 0.05 * v_mid
  # Quaternions are continuous (no sign flips) and in the home hemisphere.
  assert np.linalg.norm(np.diff(demos["x"][..., 3:], axis=1), axis=-1).max() < 0.1
  assert np.all(demos["x"][..., 3:] @ sim._kinematics.home_quat() > 0)
  # Task space is the FK of joint space.
  np.testing.assert_allclose(demos["x"], np.asarray(sim.task_space(jnp.asarray(q))), atol=1e-5)
  lo, hi = sim.joint_limits()
  assert np.all((q >= lo) & (q <= hi))


@given(st.floats(0, 1))
def test_min_jerk_profile(tau):
  s = float(sim.min_jerk(jnp.float32(tau)))
  assert -1e-6 <= s <= 1 + 1e-6
  assert abs(float(sim.min_jerk(jnp.float32(1 - tau))) - (1 - s)) < 1e-5  # symmetric


def test_round_trip(demos, tmp_path):
  p = sim.save_demos(tmp_path / "d" / "demos.npz", demos)
  back = sim.load_demos(p)
  for k in demos:
    np.testing.assert_array_equal(back[k], demos[k])


@pytest.mark.parametrize("edit, match", [
    (lambda d: d.pop("x"), "missing keys"),
    (lambda d: d.update(q=d["q"].astype(np.float64)), "'q' must be float32"),
    (lambda d: d.update(length=d["length"].astype(np.int64)), "'length' must be int32"),
    (lambda d: d.update(dt=np.float32(0.01)), "'dt' must be 1/30"),
    (lambda d: d["length"].__setitem__(3, 99), "demonstration 3 has length"),
    (lambda d: d["q"].__setitem__((2, -1, 0), 0.5), "demonstration 2 is not padded"),
    (lambda d: d["q"].__setitem__((4, 1, 3), np.nan), "demonstration 4 has non-finite"),
    (lambda d: d["q"].__setitem__((5, 1, 3), 0.5), "demonstration 5 leaves the Panda's joint"),
    (lambda d: d["x"].__setitem__((6, 1, 3), 2.0), "demonstration 6 has a non-unit quaternion"),
    (lambda d: d["x"].__setitem__((7, slice(5, None), slice(3, None)), -d["x"][7, 5:, 3:]),
     "demonstration 7 has a quaternion sign flip"),
    (lambda d: d.update(target_pos=d["target_pos"][:3]), "'target_pos' must have shape"),
])
def test_loader_rejects(demos, tmp_path, edit, match):
  d = {k: np.array(v) for k, v in demos.items()}
  edit(d)
  p = tmp_path / "bad.npz"
  np.savez(p, **d)
  with pytest.raises(DatasetError, match=match) as e:
    sim.load_demos(p)
  assert str(p) in str(e.value)


def test_loader_missing_and_unreadable(tmp_path):
  with pytest.raises(DatasetError, match="no such demonstration file"):
    sim.load_demos(tmp_path / "none.npz")
  (tmp_path / "junk.npz").write_text("not a zip")
  with pytest.raises(DatasetError, match="not a readable"):
    sim.load_demos(tmp_path / "junk.npz")
