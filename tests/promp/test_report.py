"""Tests of the ProMP evaluation report on small synthetic demonstration sets."""

import json

import jax
import numpy as np
import pytest

from jaxpick.data import DatasetWarning

from jaxpick.reports import promp as report
from tests.promp.helpers import synthetic_demos


def test_group_demos_pairs_cluster_and_target():
  cid = np.array([0, 0, 1, 1, 0])
  tid = np.array([3, 3, 3, 5, 3])
  index, mask, keys = report.group_demos(cid, tid)
  assert keys == [(0, 3), (1, 3), (1, 5)]
  assert mask.sum(1).tolist() == [3, 1, 1]
  assert sorted(index[0][mask[0]].tolist()) == [0, 1, 4]


def test_demo_set_report_small(tmp_path, key):
  rng = np.random.default_rng(0)
  q, lengths, _ = synthetic_demos(rng, 12, t_min=40, t_max=60, noise=1e-3,
                                  weight_scale=0.05)
  q = q.astype(np.float32)
  tid = np.repeat(np.arange(2), 6).astype(np.int32)
  calls = []

  def validate_fn(trajs, targets):
    calls.append((trajs.shape, targets.shape))
    return np.arange(trajs.shape[0]) % 3 == 0

  rep = report.demo_set_report(q, lengths, np.zeros_like(tid), tid, key=key, num_samples=4,
                               num_steps=50, out_dir=tmp_path, targets=np.zeros((12, 3)),
                               validate_fn=validate_fn)
  json.dumps(rep)
  assert rep["num_targets"] == 2 and rep["num_demos"] == 12
  assert rep["reconstruction_rmse_rad"]["max"] < 3e-3  # noise 1e-3 rad
  assert rep["loo_kl_full"]["n"] == 12 and rep["loo_kl_full"]["min"] > 0
  assert rep["conditioning"]["final_config_error_max_rad"]["max"] < 1e-2
  assert rep["conditioning"]["heldout_rmse_conditioned_rad"]["n"] == 12
  assert calls and calls[0][0][0] == 2 * 5  # mean + 4 samples per target
  assert 0 < rep["validation"]["success_rate_samples"] < 1
  for p in rep["plots"]:
    assert (tmp_path / p.split("/")[-1]).is_file()


def test_goal_conditioned_samples_end_at_the_goal_configuration(key):
  """The hook's goal configuration is where every goal-conditioned sample ends (noise 1e-6)."""
  rng = np.random.default_rng(1)
  q, lengths, _ = synthetic_demos(rng, 12, t_min=40, t_max=60, noise=1e-3, weight_scale=0.3)
  q = q.astype(np.float32)
  tid = np.repeat(np.arange(2), 6).astype(np.int32)
  q_goal = np.stack([q[0, lengths[0] - 1], q[6, lengths[6] - 1]]) + 0.05
  got = {}

  def goal_config_fn(targets, q_near):
    got["shapes"] = (targets.shape, q_near.shape)
    return q_goal, np.zeros(len(targets))

  def validate_fn(trajs, targets):
    k = trajs.shape[0] // 2
    end = np.asarray(trajs[:, -1]).reshape(2, k, 7)
    return (np.abs(end - q_goal[:, None]).max(-1) < 5e-3).reshape(-1)

  rep = report.demo_set_report(q, lengths, np.zeros_like(tid), tid, key=key, num_samples=4,
                               num_steps=50, targets=np.zeros((12, 3)), validate_fn=validate_fn,
                               goal_config_fn=goal_config_fn)
  v = rep["validation"]
  assert got["shapes"] == ((2, 3), (2, 7))
  assert v["success_rate_samples"] == 0.0  # unconditioned samples end elsewhere
  gc = v["goal_conditioned"]
  assert gc["success_rate_samples"] == 1.0 and gc["success_rate_mean_trajectory"] == 1.0
  assert all(gc["best_sample_valid"]) and len(gc["best_sample_index"]) == 2


@pytest.mark.slow
def test_eval_script_end_to_end(tmp_path):
  from jaxpick.cli.promp import run
  with pytest.warns(DatasetWarning, match="skipped 5 of 100"):
    rep = run(["--out", str(tmp_path), "--no-validate"])
  assert rep["lab_joint_space"]["num_corrupt"] == 5
  assert (tmp_path / "report.json").is_file()
