"""End to end: tiny config into tmp_path, Orbax round trip, exact resume, bad checkpoints."""

import json

import jax
import numpy as np
import pytest

from jaxpick.data import Scene
from jaxpick.train import (CheckpointError, evaluate_checkpoint, format_report, load_config,
                           restore_params, seed_sweep, train_and_evaluate, train_ensemble)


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


def test_end_to_end_tiny_resume_checkpoints_and_eval(tmp_path):
  """One test (the trained run is shared by all checks; pytest-xdist would split fixtures).

  1. tiny config, 3 epochs, into tmp_path: report, metrics.jsonl, config JSON, plots;
     Orbax round trip: restore_params gives the trained parameters.
  2. interrupted after epoch 1 and resumed: identical parameters, report and log.
  3. a different config in the same work dir, and corrupt files, raise CheckpointError.
  4. evaluate_checkpoint writes metrics.json; a permuted file gives the same metrics.
  """
  rng = np.random.default_rng(0)
  train = [_scene(rng, f"t{i}") for i in range(60)]
  val = [_scene(rng, f"v{i}") for i in range(20)]
  tiny = load_config("configs/tiny.json", ["epochs=3"])
  wd = tmp_path / "full"
  rep = train_and_evaluate(tiny, wd, train_scenes=train, val_scenes=val)
  # 1
  for k in ("first_pick_accuracy", "precision", "recall", "diagonal"):
    assert 0 <= rep["gat"][k] <= 1
  assert -1 <= rep["gat"]["kendall_tau"] <= 1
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
  text = format_report(saved)
  assert "GAT (pick)" in text and "min_max" in text
  # 2
  quick = tiny.replace(plots=False, baselines=False)   # cosmetic: same training
  wd2 = tmp_path / "resumed"
  out = train_and_evaluate(quick, wd2, train_scenes=train, val_scenes=val, stop_after_epoch=1)
  assert out["interrupted_at_epoch"] == 1
  assert len((wd2 / "metrics.jsonl").read_text().splitlines()) == 1
  resumed = train_and_evaluate(quick, wd2, train_scenes=train, val_scenes=val)
  jax.tree.map(np.testing.assert_array_equal, resumed["params"], rep["params"])
  assert resumed["gat"] == rep["gat"]
  assert (wd2 / "metrics.jsonl").read_text() == (wd / "metrics.jsonl").read_text()
  # 3
  with pytest.raises(CheckpointError, match="different config.*hidden"):
    train_and_evaluate(tiny.replace(hidden=8), wd, train_scenes=train, val_scenes=val)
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
  with pytest.raises(CheckpointError, match="nowhere: no such checkpoint"):
    restore_params(tmp_path / "nowhere")
  with pytest.raises(CheckpointError, match="not a jaxpick training work dir"):
    restore_params(tmp_path)
  # 4
  ev = evaluate_checkpoint(wd, val, tmp_path / "eval", plots=False, n_shuffles=2)
  assert set(ev["baselines"]) >= {"min_max", "easiness", "random_shuffled"}
  m = json.loads((tmp_path / "eval" / "metrics.json").read_text())
  for k in ("first_pick_accuracy", "precision", "recall", "diagonal", "kendall_tau"):
    assert m[k] == ev[k]
  assert ev["first_pick_accuracy"] == pytest.approx(rep["gat"]["first_pick_accuracy"])
  prng = np.random.default_rng(5)
  permuted = [s.permute(prng.permutation(s.n)) for s in val]
  ev2 = evaluate_checkpoint(wd, permuted, tmp_path / "eval2", plots=False, baselines=False)
  for k in ("first_pick_accuracy", "diagonal", "kendall_tau"):
    assert ev2[k] == pytest.approx(ev[k], abs=1e-12)
  # 5. an ensemble of 2: member 0 is the run above (same seed), ensemble = mean score
  ens = train_ensemble(quick.replace(plots=True), tmp_path / "ens", 2, train_scenes=train,
                       val_scenes=val)
  jax.tree.map(np.testing.assert_array_equal, ens["params"][0], rep["params"])
  assert ens["members"][0]["first_pick_accuracy"] == rep["gat"]["first_pick_accuracy"]
  assert "GAT (pick) x2" in format_report(json.loads((tmp_path / "ens" / "report.json").read_text()))
  ee = evaluate_checkpoint(tmp_path / "ens", val, tmp_path / "eval3", plots=False, baselines=False)
  assert ee["gat"]["n_models"] == 2
  assert ee["first_pick_accuracy"] == pytest.approx(ens["gat"]["first_pick_accuracy"])
  # 6. a seed sweep of 2 seeds, ensembles of 2: seed 0 is again the run above
  sw = seed_sweep(quick, tmp_path / "sweep", [0, 1], group=2, train_scenes=train, val_scenes=val)
  assert sw["models"][0]["first_pick_accuracy"] == rep["gat"]["first_pick_accuracy"]
  assert sw["models"][1]["first_pick_accuracy"] == ens["members"][1]["first_pick_accuracy"]
  assert sw["ensembles"][0]["first_pick_accuracy"] == pytest.approx(ens["gat"]["first_pick_accuracy"])
  assert sw["pick_one"]["first_pick_accuracy"]["mean"] == pytest.approx(
      sw["single"]["first_pick_accuracy"]["mean"])   # the first round is the same forward pass
  assert (tmp_path / "sweep" / "sweep.json").exists()


def test_config_overrides_and_errors(tmp_path):
  c = load_config("configs/tiny.json", ["head=listwise", "learning_rate=0.01",
                                         'features=["box","ripe"]', "budget_slack=null"])
  assert c.head == "listwise" and c.learning_rate == 0.01 and c.features == ("box", "ripe")
  assert c.budget_slack is None
  with pytest.raises(ValueError, match="unknown config key 'hiden'"):
    load_config(None, ["hiden=3"])
  with pytest.raises(ValueError, match="KEY=VALUE"):
    load_config(None, ["hidden"])
  p = tmp_path / "bad.json"
  p.write_text("{not json")
  with pytest.raises(ValueError, match="cannot read config"):
    load_config(p)
  with pytest.raises(ValueError, match="head=\"nope\": must be one of"):
    load_config(None, ["head=nope"])
