"""Data-parallel training on 4 forced host devices equals the unsharded computation."""

import json
import os
import pathlib
import subprocess
import sys

import pytest

HERE = pathlib.Path(__file__).parent


@pytest.mark.slow   # 41 s from a cold cache: CI runs it with the slow tests
def test_sharded_step_equals_unsharded_step():
  env = dict(os.environ)
  env["XLA_FLAGS"] = (env.get("XLA_FLAGS", "")
                      + " --xla_force_host_platform_device_count=4").strip()
  env["JAX_PLATFORMS"] = "cpu"
  r = subprocess.run([sys.executable, str(HERE / "_dp_check.py")], env=env, capture_output=True,
                     text=True, timeout=600, cwd=HERE.parents[1])
  assert r.returncode == 0, r.stderr[-3000:]
  out = json.loads(r.stdout.strip().splitlines()[-1])
  for k in ("dropout0.3",):
    assert out[k]["batch_devices"] == 4           # the batch really is split over 4 devices
    assert out[k]["param_spec"] is True           # parameters replicated on all 4
    assert out[k]["param_diff"] < 1e-6, out
    assert out[k]["loss_diff"] < 1e-6, out
  assert out["single"]["param_diff"] < 1e-7 and out["single"]["loss_diff"] < 1e-7, out
  # train_and_evaluate(data_parallel=True) ran 2 epochs on 4 devices: 24 fit scenes in batches
  # of 8 -> 3 batches per epoch -> 1 stacked step of 4 shards per epoch
  assert out["loop"]["epochs_run"] == 2 and out["loop"]["steps"] == 2, out
  # the reported accuracy is that of the returned ranks, recomputed from the human orders
  assert out["loop"]["acc"] == out["loop"]["acc_recomputed"], out
