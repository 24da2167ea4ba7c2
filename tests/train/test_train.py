"""End to end: tiny config into tmp_path, Orbax round trip, exact resume, bad checkpoints."""

import json
import pathlib

import jax
import numpy as np
import pytest

from jaxpick.data import Scene
from jaxpick.train import (CheckpointError, evaluate, evaluate_checkpoint, load_config,
                           restore_params, train_and_evaluate)
from jaxpick.graphs import budget_for, scenes_to_graphs


def _scene(rng, name):
  n = int(rng.integers(2, 8))
  xy = rng.uniform(0, 1100, (n, 2))
  wh = rng.uniform(30, 150, (n, 2))
  ripe = rng.uniform(size=n) < 0.8
  ripe[:2] = True
  occ = np.where(ripe, rng.integers(0, 4, n), -1)
  order = np.zeros(n, int)
  # a learnable human: picks berries from the left
  ri = np.flatnonzero(ripe)
  order[ri[np.argsort(xy[ri, 0])]] = np.arange(1, len(ri) + 1)
  return Scene(file_name=name, width=1280, height=720, boxes=np.concatenate([xy, wh], 1),
               ripe=ripe, occlusion=occ, order=order)


@pytest.fixture(scope="module")
def data():
  rng = np.random.default_rng(0)
  return ([_scene(rng, f"t{i}") for i in range(60)], [_scene(rng, f"v{i}") for i in range(20)])


@pytest.fixture(scope="module")
def tiny():
  return load_config("configs/tiny.json", ["epochs=3"])


@pytest.fixture(scope="module")
def full_run(tmp_path_factory, data, tiny):
  wd = tmp_path_factory.mktemp("full")
  return wd, train_and_evaluate(tiny, wd, train_scenes=data[0], val_scenes=data[1])


def test_end_to_end_tiny_with_orbax_round_trip(full_run, tiny):
  wd, rep = full_run
  for k in ("first_pick_accuracy", "precision", "recall", "diagonal", "kendall_tau"):
    assert 0 <= rep["gat"][k] <= 1 or k == "kendall_tau"
  assert set(rep["baselines"]) >= {"min_max", "easiness", "random_shuffled"}
  lines = (wd / "metrics.jsonl").read_text().splitlines()
  assert [json.loads(l)["epoch"] for l in lines] == [1, 2, 3]
  assert json.loads((wd / "config.json").read_text())["hidden"] == tiny.hidden
  assert (wd / "checkpoints" / "config.json").exists()
  for f in rep["plots"]:
    assert (wd / "plots" / f).stat().st_size > 1000
  cfg, params = restore_params(wd)
  assert cfg == tiny
  jax.tree.map(np.testing.assert_array_equal, params, rep["params"])
  saved = json.loads((wd / "report.json").read_text())
  assert saved["gat"]["first_pick_accuracy"] == rep["gat"]["first_pick_accuracy"]


def test_resume_reproduces_uninterrupted_run(tmp_path, full_run, data, tiny):
  _, rep = full_run
  quick = tiny.replace(plots=False, baselines=False)   # cosmetic: same training
  out = train_and_evaluate(quick, tmp_path, train_scenes=data[0], val_scenes=data[1],
                           stop_after_epoch=1)
  assert out["interrupted_at_epoch"] == 1
  resumed = train_and_evaluate(quick, tmp_path, train_scenes=data[0], val_scenes=data[1])
  jax.tree.map(np.testing.assert_array_equal, resumed["params"], rep["params"])
  assert resumed["gat"] == rep["gat"]
  a = (tmp_path / "metrics.jsonl").read_text()
  b = (full_run[0] / "metrics.jsonl").read_text()
  assert a == b


def test_mismatched_and_corrupt_checkpoints(tmp_path, full_run, data, tiny):
  wd, _ = full_run
  with pytest.raises(CheckpointError, match="different config.*hidden"):
    train_and_evaluate(tiny.replace(hidden=8), wd, train_scenes=data[0], val_scenes=data[1])
  # corrupt a copy of the run
  import shutil
  bad = tmp_path / "bad"
  shutil.copytree(wd, bad)
  files = [p for p in (bad / "checkpoints" / "latest").rglob("*") if p.is_file()
           and p.stat().st_size > 0 and "state" in p.parts]
  assert files
  for p in files:
    p.write_bytes(b"\x00garbage" * 3)
  with pytest.raises(CheckpointError, match="cannot restore"):
    restore_params(bad, which="latest")
  with pytest.raises(CheckpointError, match="not a jaxpick training work dir"):
    restore_params(tmp_path / "nowhere")


def test_evaluate_checkpoint_and_permuted_files_give_same_metrics(tmp_path, full_run, data):
  wd, _ = full_run
  val = data[1]
  out = evaluate_checkpoint(wd, val, tmp_path / "eval", plots=False, n_shuffles=2)
  assert set(out["baselines"]) >= {"min_max", "easiness", "random_shuffled"}
  m = json.loads((tmp_path / "eval" / "metrics.json").read_text())
  for k in ("first_pick_accuracy", "precision", "recall", "diagonal", "kendall_tau"):
    assert m[k] == out[k]
  rng = np.random.default_rng(5)
  permuted = [s.permute(rng.permutation(s.n)) for s in val]
  out2 = evaluate_checkpoint(wd, permuted, tmp_path / "eval2", plots=False, n_shuffles=2,
                             baselines=False)
  for k in ("first_pick_accuracy", "diagonal", "kendall_tau"):
    assert out2[k] == pytest.approx(out[k], abs=1e-12)


def test_config_overrides_and_errors(tmp_path):
  c = load_config("configs/tiny.json", ["head=listwise", "learning_rate=0.01",
                                         'features=["box","ripe"]', "budget_slack=null"])
  assert c.head == "listwise" and c.learning_rate == 0.01 and c.features == ("box", "ripe")
  assert c.budget_slack is None
  with pytest.raises(ValueError, match="unknown config keys"):
    load_config(None, ["hiden=3"])
  with pytest.raises(ValueError, match="key=value"):
    load_config(None, ["hidden"])
  p = tmp_path / "bad.json"
  p.write_text("{not json")
  with pytest.raises(ValueError, match="cannot read config"):
    load_config(p)
  with pytest.raises(ValueError, match="unknown head"):
    load_config(None, ["head=nope"])
