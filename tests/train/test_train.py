"""End to end: tiny config into a tmp folder, Orbax round trip, exact resume, bad checkpoints,
evaluation, ensembles and seed sweeps."""

import json

import jax
import numpy as np
import pytest

from jaxpick.data import Scene
from jaxpick.schedule import order_metrics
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


# The trained run is shared by the tests below (one module-scoped fixture); the xdist group
# keeps them on one worker so that it is trained once (``make test`` runs --dist loadgroup).
pytestmark = pytest.mark.xdist_group("train_end_to_end")


@pytest.fixture(scope="module")
def run(tmp_path_factory):
  """tiny config, 3 epochs, on 60 + 20 scenes of a left-to-right human."""
  rng = np.random.default_rng(0)
  train = [_scene(rng, f"t{i}") for i in range(60)]
  val = [_scene(rng, f"v{i}") for i in range(20)]
  tiny = load_config("configs/tiny.json", ["epochs=3"])
  root = tmp_path_factory.mktemp("train_e2e")
  wd = root / "full"
  rep = train_and_evaluate(tiny, wd, train_scenes=train, val_scenes=val)
  return dict(train=train, val=val, tiny=tiny, quick=tiny.replace(plots=False, baselines=False),
              wd=wd, rep=rep, root=root)


def test_run_writes_its_files_and_its_metrics_are_the_ranks(run):
  rep, wd, tiny, val = run["rep"], run["wd"], run["tiny"], run["val"]
  # the reported metrics are those of the returned ranks against the human orders
  m = order_metrics(rep["ranks"], [s.order for s in rep["scenes"]])
  assert rep["gat"]["first_pick_accuracy"] == pytest.approx(m.first_pick_accuracy)
  assert rep["gat"]["diagonal"] == pytest.approx(m.diagonal_fraction)
  assert sorted(s.file_name for s in rep["scenes"]) == sorted(s.file_name for s in val)
  assert set(rep["baselines"]) >= {"min_max", "easiness", "random_shuffled"}
  lines = (wd / "metrics.jsonl").read_text().splitlines()
  assert [json.loads(l)["epoch"] for l in lines] == [1, 2, 3]
  assert rep["history"] == [json.loads(l) for l in lines]
  assert json.loads((wd / "config.json").read_text())["hidden"] == tiny.hidden
  assert (wd / "checkpoints" / "config.json").exists()
  saved = json.loads((wd / "report.json").read_text())
  assert saved["gat"]["first_pick_accuracy"] == rep["gat"]["first_pick_accuracy"]
  assert not {"ranks", "scenes", "history", "params"} & set(saved)
  text = format_report(saved)
  assert "GAT (pick)" in text and "min_max" in text


def test_report_draws_the_run_and_records_the_files(run, tmp_path):
  import shutil

  from jaxpick.reports.train import add_run_plots
  wd = tmp_path / "copy"
  shutil.copytree(run["wd"], wd)
  files = add_run_plots(dict(run["rep"]), wd / "report.json", wd / "plots")
  assert "gat_curves.png" in files and "gat_vs_human.png" in files
  for f in files:
    assert (wd / "plots" / f).stat().st_size > 1000
  assert json.loads((wd / "report.json").read_text())["plots"] == files


def test_orbax_round_trip_restores_the_trained_parameters(run):
  cfg, params = restore_params(run["wd"])
  assert cfg == run["tiny"]
  jax.tree.map(np.testing.assert_array_equal, params, run["rep"]["params"])


def test_interrupted_run_resumes_to_identical_parameters_and_log(run):
  quick, train, val = run["quick"], run["train"], run["val"]
  wd2 = run["root"] / "resumed"
  out = train_and_evaluate(quick, wd2, train_scenes=train, val_scenes=val, stop_after_epoch=1)
  assert out["interrupted_at_epoch"] == 1
  assert len((wd2 / "metrics.jsonl").read_text().splitlines()) == 1
  resumed = train_and_evaluate(quick, wd2, train_scenes=train, val_scenes=val)
  jax.tree.map(np.testing.assert_array_equal, resumed["params"], run["rep"]["params"])
  assert resumed["gat"] == run["rep"]["gat"]
  assert (wd2 / "metrics.jsonl").read_text() == (run["wd"] / "metrics.jsonl").read_text()


def test_other_config_and_corrupt_checkpoints_raise(run, tmp_path):
  import shutil
  with pytest.raises(CheckpointError, match="different config.*hidden"):
    train_and_evaluate(run["tiny"].replace(hidden=8), run["wd"], train_scenes=run["train"],
                       val_scenes=run["val"])
  bad = tmp_path / "bad"
  shutil.copytree(run["wd"], bad)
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


def test_evaluate_checkpoint_matches_training_and_ignores_berry_order(run, tmp_path):
  from jaxpick.reports.train import write_evaluation
  wd, val, rep = run["wd"], run["val"], run["rep"]
  ev = evaluate_checkpoint(wd, val, n_shuffles=2)
  assert set(ev["baselines"]) >= {"min_max", "easiness", "random_shuffled"}
  path = write_evaluation(ev, tmp_path / "eval", plots=False)
  m = json.loads(path.read_text())
  for k in ("first_pick_accuracy", "precision", "recall", "diagonal", "kendall_tau"):
    assert m[k] == ev[k]
  assert ev["first_pick_accuracy"] == pytest.approx(rep["gat"]["first_pick_accuracy"])
  prng = np.random.default_rng(5)
  permuted = [s.permute(prng.permutation(s.n)) for s in val]
  ev2 = evaluate_checkpoint(wd, permuted, baselines=False)
  for k in ("first_pick_accuracy", "diagonal", "kendall_tau"):
    assert ev2[k] == pytest.approx(ev[k], abs=1e-12)


def test_ensemble_member_zero_is_the_single_run_and_sweep_agrees(run):
  quick, train, val, rep, root = run["quick"], run["train"], run["val"], run["rep"], run["root"]
  # an ensemble of 2: member 0 is the run above (same seed), ensemble = mean score
  ens = train_ensemble(quick, root / "ens", 2, train_scenes=train, val_scenes=val)
  jax.tree.map(np.testing.assert_array_equal, ens["params"][0], rep["params"])
  assert ens["members"][0]["first_pick_accuracy"] == rep["gat"]["first_pick_accuracy"]
  assert "GAT (pick) x2" in format_report(json.loads((root / "ens" / "report.json").read_text()))
  ee = evaluate_checkpoint(root / "ens", val, baselines=False)
  assert ee["gat"]["n_models"] == 2
  assert ee["first_pick_accuracy"] == pytest.approx(ens["gat"]["first_pick_accuracy"])
  # a seed sweep of 2 seeds, ensembles of 2: seed 0 is again the run above
  sw = seed_sweep(quick, root / "sweep", [0, 1], group=2, train_scenes=train, val_scenes=val)
  assert sw["models"][0]["first_pick_accuracy"] == rep["gat"]["first_pick_accuracy"]
  assert sw["models"][1]["first_pick_accuracy"] == ens["members"][1]["first_pick_accuracy"]
  assert sw["ensembles"][0]["first_pick_accuracy"] == pytest.approx(
      ens["gat"]["first_pick_accuracy"])
  assert sw["pick_one"]["first_pick_accuracy"]["mean"] == pytest.approx(
      sw["single"]["first_pick_accuracy"]["mean"])   # the first round is the same forward pass
  assert (root / "sweep" / "sweep.json").exists()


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
