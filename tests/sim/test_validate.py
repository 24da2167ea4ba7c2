"""validate: MJX against MuJoCo C, the metrics' flags, the kinematic check, selection, sharding.

One small batch (N = 4, T = 12) and one plant are shared by every test; MJX compiles once in
this process (about 30 s on 2 CPU cores) and once in the 4-device subprocess.
"""

import json
import os
import pathlib
import subprocess
import sys

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from jaxpick import sim
from jaxpick.sim import _demos, _rollout

T = 12


def _min_jerk_path(q0, q1, t=T):
  s = np.asarray(sim.min_jerk(jnp.linspace(0.0, 1.0, t)))[:, None]
  return (1 - s) * q0[None] + s * q1[None]


@pytest.fixture(scope="module")
def batch(menagerie):
  home = sim.HOME_Q
  reach = _demos.REACH_POSTURE
  small = home + np.array([0.05, 0.05, 0.0, 0.05, 0.0, -0.05, 0.05])
  beyond = home + np.array([0.0, 0.0, 0.0, -0.15, 0.0, 0.0, 0.0])  # joint 4 past -3.0718
  part = home + 0.3 * (reach - home)
  traj = np.stack([_min_jerk_path(home, small), _min_jerk_path(home, part),
                   _min_jerk_path(home, beyond), _min_jerk_path(home, 0.5 * (home + small))])
  traj = traj.astype(np.float32)
  targets = np.asarray(sim.forward_kinematics(jnp.asarray(traj[:, -1])))
  # A pole through the hand (6 cm behind the tcp, which sits between the open fingers) at the
  # end of trajectory 1: only trajectory 1 runs into it.
  _, rot = sim.ee_pose(jnp.asarray(traj[1, -1]))
  p = targets[1].astype(np.float64) - 0.06 * np.asarray(rot)[:, 2]
  scene = sim.PlantScene(berries=np.zeros((0, 3)), stems=np.zeros((0, 2, 3)),
                         leaves=np.zeros((0, 2, 3)),
                         support=np.array([[[p[0], p[1], 0.0], [p[0], p[1], 1.2]]]))
  return traj, targets, scene


@pytest.fixture(scope="module")
def results(batch):
  """MuJoCo C results only (cheap); MJX is compiled once, in :func:`test_mjx`."""
  traj, targets, scene = batch
  return {"mujoco": sim.validate(traj, targets, scene=scene, backend="mujoco").as_numpy()}


def test_mjx(batch, results):
  """MJX equals MuJoCo C."""
  traj, targets, scene = batch
  _check_backends_agree(dict(results, mjx=sim.validate(traj, targets, scene=scene,
                                                       backend="mjx").as_numpy()))


@pytest.mark.slow   # 42 s from a cold cache: CI runs it with the slow tests
def test_sharded_mjx_and_mujoco_equal_the_one_device_run(batch, results, tmp_path):
  """The 4-device sharded run (a fresh process, which loads MJX's programs from the session's
  compilation cache or compiles them) equals the one-device run of both backends."""
  traj, targets, scene = batch
  results = dict(results, mjx=sim.validate(traj, targets, scene=scene, backend="mjx").as_numpy())
  _check_sharded_equals_unsharded(batch, results, tmp_path)


def _check_backends_agree(results):
  a, b = results["mjx"], results["mujoco"]
  np.testing.assert_allclose(a["final_q"], b["final_q"], atol=1e-4)
  for k in ("final_distance", "min_clearance_plant", "min_clearance_self", "min_clearance_floor",
            "tracking_error", "joint_limit_violation"):
    np.testing.assert_allclose(a[k], b[k], atol=1e-4, err_msg=k)
  np.testing.assert_allclose(a["peak_velocity"], b["peak_velocity"], atol=1e-3)
  np.testing.assert_allclose(a["peak_torque_ratio"], b["peak_torque_ratio"], rtol=1e-3)
  for k in ("success", "collision"):
    np.testing.assert_array_equal(a[k], b[k])


def test_flags(results, batch):
  r = results["mujoco"]
  assert r["success"].tolist() == [True, False, False, True]
  assert r["collision"].tolist() == [False, True, False, False]
  assert r["min_clearance_plant"][1] < 0 < r["min_clearance_plant"][0]
  assert r["joint_limit_violation"][2] > 0.05 and r["joint_limit_violation"][0] == 0
  # Trajectory 1 crosses 0.66 rad in 0.37 s: beyond the Panda's velocity limits.
  assert np.max(r["peak_velocity"][1] / sim._model.VELOCITY_LIMITS) > 1
  assert np.all(r["final_distance"][[0, 3]] < 2e-3)
  assert np.isfinite(r["time_to_reach"][0]) and r["time_to_reach"][0] <= (T - 1) / 30 + 1e-6


def test_kinematic_check_matches_references(batch, results):
  traj, targets, scene = batch
  k = sim.kinematic_check(traj, targets, scene=scene).as_numpy()
  np.testing.assert_allclose(k["final_distance"], 0, atol=2e-6)  # targets are FK of the ends
  np.testing.assert_array_equal(k["collision"], results["mujoco"]["collision"])
  assert k["joint_limit_violation"][2] == pytest.approx(0.15 - (3.0718 - 3.07), abs=1e-5)
  ref_v = np.abs(np.diff(traj, axis=1)).max(1) * 30
  np.testing.assert_allclose(k["peak_velocity"], ref_v, rtol=1e-5)


def test_mjx_kinematics_match_mujoco():
  mjx = _rollout.import_mjx()
  m = sim.load_model()
  with _rollout.mjx_numpy_config():
    mx = mjx.put_model(m)
  lo, hi = sim.joint_limits()
  qs = np.random.default_rng(0).uniform(lo, hi, (4, 7)).astype(np.float32)
  sid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, sim.EE_NAME)
  fk = sim._kinematics.cpu_safe_jit(jax.vmap(
      lambda q: mjx.kinematics(mx, mjx.make_data(mx).replace(qpos=q)).site_xpos[sid]))
  with _rollout.mjx_numpy_config():
    out = np.asarray(fk(jnp.asarray(qs)))
  d = mujoco.MjData(m)
  for q, p in zip(qs, out):
    d.qpos[:] = q
    mujoco.mj_kinematics(m, d)
    np.testing.assert_allclose(p, d.site_xpos[sid], atol=1e-4)
  np.testing.assert_allclose(out, sim.forward_kinematics(jnp.asarray(qs)), atol=1e-5)


def test_select_best(results):
  r = sim.ValidationResult(**results["mujoco"])
  assert sim.select_best(r, np.array([0, 0, 1, 1])).tolist() == [0, 3]
  assert sim.select_best(r, np.array([0, 1, 1, 2])).tolist() == [0, -1, 3]
  cost = np.array([0.0, 0.0, 0.0, -1.0])
  assert sim.select_best(r, np.array([0, 0, 0, 0]), cost).tolist() == [3]
  with pytest.raises(ValueError, match="groups"):
    sim.select_best(r, np.zeros(3, int))
  rate = sim.group_success_rate(r, np.array([0, 2, 2, 0]))
  np.testing.assert_array_equal(rate[[0, 2]], [1.0, 0.0])
  assert np.isnan(rate[1])


def test_input_errors(batch):
  traj, targets, scene = batch
  with pytest.raises(ValueError, match=r"\(N, T >= 2, 7\)"):
    sim.validate(traj[..., :6], targets)
  with pytest.raises(ValueError, match="targets must be"):
    sim.validate(traj, targets[:2])
  bad = traj.copy()
  bad[2, 3, 1] = np.nan
  with pytest.raises(ValueError, match=r"trajectories\[2\] is not finite"):
    sim.validate(bad, targets)
  with pytest.raises(ValueError, match="backend"):
    sim.validate(traj, targets, backend="bullet")


_SHARDED = r"""
import json, sys
import numpy as np, jax
from jaxpick import sim
d = np.load(sys.argv[1])
scene = sim.PlantScene(berries=np.zeros((0, 3)), stems=np.zeros((0, 2, 3)),
                       leaves=np.zeros((0, 2, 3)), support=d["support"])
out = {"n_dev": len(jax.devices())}
for b in ("mjx", "mujoco"):
  r = sim.validate(d["traj"][:3], d["targets"][:3], scene=scene, backend=b)
  out[b] = {k: v.tolist() for k, v in r.as_numpy().items()}
  out[b + "_sharding"] = str(r.final_distance.sharding)
print("RESULT" + json.dumps(out))
"""


def _check_sharded_equals_unsharded(batch, results, tmp_path):
  """4 host devices, N = 3 padded to 4: the same numbers as the one-device path."""
  traj, targets, scene = batch
  np.savez(tmp_path / "b.npz", traj=traj, targets=targets, support=scene.support)
  env = dict(os.environ, XLA_FLAGS="--xla_force_host_platform_device_count=4",
             JAX_PLATFORMS="cpu")
  root = pathlib.Path(__file__).resolve().parents[2]
  proc = subprocess.run([sys.executable, "-c", _SHARDED, str(tmp_path / "b.npz")], env=env,
                        cwd=root, capture_output=True, text=True, timeout=600)
  assert proc.returncode == 0, proc.stderr[-3000:]
  out = json.loads(proc.stdout.split("RESULT")[-1])
  assert out["n_dev"] == 4
  for b in ("mjx", "mujoco"):
    for k, v in out[b].items():
      np.testing.assert_allclose(np.asarray(v, float), results[b][k][:3].astype(float),
                                 atol=1e-5, err_msg=f"{b} {k}")


def test_removed_berries_leave_the_collision_test_without_recompiling():
  from jaxpick.sim import _validate
  from jaxpick.sim import _kinematics as K
  xpos, _ = K.body_poses(jnp.asarray(sim.HOME_Q, jnp.float32))
  p = np.asarray(xpos[K.arm_chain().names.index("hand")], np.float64)  # inside the hand capsule
  far = p + np.array([0.0, 0.5, 0.0])
  plant = sim.PlantScene(berries=np.stack([p, far]),
                         stems=np.stack([[p + [0, 0, 0.2], p], [far + [0, 0, 0.2], far]]),
                         leaves=np.zeros((0, 2, 3)), support=np.zeros((0, 2, 3)))
  q = np.repeat(sim.HOME_Q[None, None], 2, 0).repeat(5, 1).astype(np.float32)
  goals = np.repeat(p[None], 2, 0)
  hit = sim.kinematic_check(q, goals, scene=plant)
  assert np.all(np.asarray(hit.collision)) and np.all(np.asarray(hit.min_clearance_plant) < 0)
  misses = _validate._compiled.cache_info().misses
  gone = sim.kinematic_check(q, goals, scene=plant, removed=[0])
  same = sim.kinematic_check(q, goals, scene=plant, removed=np.array([True, False]))
  assert _validate._compiled.cache_info().misses == misses  # a mask, not a new model
  assert not np.any(np.asarray(gone.collision))
  assert np.all(np.asarray(gone.min_clearance_plant) > 0.3)  # only the far berry is left
  np.testing.assert_array_equal(np.asarray(gone.min_clearance_plant),
                                np.asarray(same.min_clearance_plant))
  with pytest.raises(ValueError, match="removed"):
    sim.kinematic_check(q, goals, scene=plant, removed=[2])


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 3), st.integers(0, 6), st.integers(0, 10**6))
def test_best_sample_is_the_lowest_cost_valid_sample(n_rows, n_samples, seed):
  """Against a plain loop: the first index of the minimum cost among valid samples, else -1."""
  rng = np.random.default_rng(seed)
  cost = rng.integers(0, 4, (n_rows, n_samples)).astype(float)   # ties are frequent
  valid = rng.uniform(size=cost.shape) < 0.6
  got = sim.best_sample(cost, valid)
  assert got.shape == (n_rows,)
  for r in range(n_rows):
    cand = [j for j in range(n_samples) if valid[r, j]]
    want = min(cand, key=lambda j: (cost[r, j], j)) if cand else -1
    assert got[r] == want
  with pytest.raises(ValueError, match="must match"):
    sim.best_sample(np.zeros((2, 3)), np.ones((2, 2), bool))
