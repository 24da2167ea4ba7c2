"""The outcome-trained scorer (issue 17): features, invariances, training, checkpoints."""

import dataclasses
import json

import numpy as np
import pytest

from jaxpick import pipeline
from jaxpick import stats as jstats
from jaxpick.data import Scene
from jaxpick.data.outcomes import scene_to_dict
from jaxpick.train import (CONFIG_DIR, ConfigError, OutcomeTrainConfig, load_outcome_config,
                           outcome_config_from_dict, outcome_graphs, outcome_scheduler,
                           restore_outcome, scene_values, train_outcome, train_outcome_run)
from jaxpick.train import _outcome

TINY = OutcomeTrainConfig(hidden=4, heads=2, num_layers=1, epochs=30, batch_size=8, members=2,
                          warmup_steps=1, dropout=0.0, learning_rate=1e-2)


def _scene(rng, n):
  ripe = rng.random(n) < 0.6
  ripe[:2] = True
  return Scene(file_name="s", width=640, height=480,
               boxes=np.column_stack([rng.uniform(0, 500, (n, 2)), rng.uniform(20, 60, (n, 2))]),
               ripe=ripe, occlusion=np.where(ripe, rng.integers(0, 4, n), -1),
               order=np.zeros(n, np.int64), depth=rng.uniform(0.2, 0.5, n))


def _records(n_plants=12, seed=0):
  """Synthetic outcome records with a learnable rule: the nearest ripe berry (depth) picks
  clean, the others do not; harm grows with depth."""
  rng = np.random.default_rng(seed)
  recs = []
  for p in range(n_plants):
    steps = []
    for t in range(2):
      s = _scene(rng, int(rng.integers(3, 7)))
      dets = np.flatnonzero(s.ripe)
      near = dets[np.argmin(s.depth[dets])]
      cands = [{"det": int(d), "berry": int(d), "clean": float(d == near),
                "ripe_harmed": float(s.depth[d] > 0.4), "disturbance": 0.01 * float(d != near),
                "picked": 1.0, "target_damaged": 0.0, "others_damaged": 0.0,
                "others_lost": 0.0, "feasible": 1.0, "samples": []} for d in dets]
      steps.append({"t": t, "scene": scene_to_dict(s), "berry_index": list(range(s.n)),
                    "candidates": cands, "chosen": int(near), "chosen_by": "greedy"})
    recs.append({"version": 1, "plant": 10_000 + p, "steps": steps, "metrics": {},
                 "labels": 0, "rollouts": 0, "physics_steps": 0, "wall_seconds": 0.0})
  return recs


def _write(recs, path):
  path.mkdir(parents=True, exist_ok=True)
  (path / "outcomes_0of1.jsonl").write_text("".join(json.dumps(r) + "\n" for r in recs))
  return path


def test_graph_targets_sit_on_candidates():
  recs = _records(2)
  graphs, steps = outcome_graphs(recs, TINY)
  assert len(graphs) == len(steps) == 4
  for g, st in zip(graphs, steps):
    lab = np.asarray(g.nodes["labelled"])
    assert lab.sum() == len(st["candidates"])
    assert np.all(np.asarray(g.nodes["pickable"])[lab])
    assert g.nodes["x"].shape[1] == TINY.step_config().num_features + _outcome.DEPTH_FEATURES


@pytest.mark.parametrize("depth_edges", [False, True])
def test_scorer_invariant_to_node_order_and_padding(depth_edges):
  cfg = dataclasses.replace(TINY, depth_edges=depth_edges)
  target = _outcome._target(cfg)
  params = target["params"]
  rng = np.random.default_rng(1)
  s = _scene(rng, 7)
  v = scene_values(cfg, params, s, max_nodes=8)
  np.testing.assert_allclose(scene_values(cfg, params, s, max_nodes=16), v, rtol=1e-5, atol=1e-6)
  for _ in range(3):
    perm = rng.permutation(s.n)
    sp = Scene(file_name="p", width=s.width, height=s.height, boxes=s.boxes[perm],
               ripe=s.ripe[perm], occlusion=s.occlusion[perm], order=s.order[perm],
               depth=s.depth[perm])
    np.testing.assert_allclose(scene_values(cfg, params, sp, max_nodes=8), v[perm], rtol=1e-5,
                               atol=1e-6)
  assert np.all(np.isneginf(v[~s.ripe])) and np.all(np.isfinite(v[s.ripe]))


def test_choice_loss_against_numpy_and_padding():
  """The listwise choice term equals a direct per-step computation, ignores unlabelled and
  padding nodes, and is 0-weighted away exactly."""
  import jax
  import jax.numpy as jnp
  from jaxpick.graphs import budget_for, pad_batch
  recs = _records(3, seed=4)
  graphs, steps = outcome_graphs(recs, TINY)
  batch = jax.tree.map(jnp.asarray, pad_batch(graphs, budget_for(graphs, len(graphs))))
  rng = np.random.default_rng(0)
  out = jnp.asarray(rng.normal(size=(batch.nodes["x"].shape[0], 3)), jnp.float32)
  base = float(_outcome.outcome_loss(1.0, 1.0, 1.0)(out, batch))
  both = float(_outcome.outcome_loss(1.0, 1.0, 1.0, 2.0, 0.1, 1.0, 10.0)(out, batch))
  o, start, ces = np.asarray(out, np.float64), 0, []
  for g in graphs:
    k = int(g.n_node[0])
    lab = np.asarray(g.nodes["labelled"])
    og = o[start:start + k][lab]
    start += k
    if lab.sum() < 2:
      continue
    v_lab = (np.asarray(g.nodes["clean"])[lab] - np.asarray(g.nodes["harm"])[lab]
             - np.asarray(g.nodes["disturb"])[lab])
    v_mod = 1 / (1 + np.exp(-og[:, 0])) - og[:, 1] - og[:, 2]
    p = np.exp(v_lab / 0.1 - (v_lab / 0.1).max())
    p /= p.sum()
    z = v_mod / 0.1
    logq = z - z.max() - np.log(np.exp(z - z.max()).sum())
    ces.append(-(p * logq).sum())
  assert ces
  np.testing.assert_allclose(both - base, 2.0 * np.mean(ces), rtol=2e-4)
  assert float(_outcome.outcome_loss(1.0, 1.0, 1.0, 0.0, 0.1, 1.0, 10.0)(out, batch)) == base
  g = jax.grad(lambda y: _outcome.outcome_loss(0.0, 0.0, 0.0, 1.0)(y, batch))(out)
  assert np.isfinite(np.asarray(g)).all()


@pytest.mark.slow
def test_tiny_training_decreases_loss_and_learns_the_rule():
  recs = _records(16)
  graphs, _ = outcome_graphs(recs, TINY)
  params, hist = train_outcome(TINY, graphs)
  assert hist["loss"][-1] < 0.6 * hist["loss"][0]
  m = _outcome.label_metrics(TINY, params, _records(8, seed=5))
  assert m["best_choice_rate"][0] > 0.7   # the nearest ripe berry is the clean one


@pytest.mark.slow
def test_run_checkpoint_restore_and_scheduler(tmp_path):
  data = _write(_records(6), tmp_path / "labels")
  cfg = dataclasses.replace(TINY, epochs=2)
  rep = train_outcome_run(cfg, data, tmp_path / "run")
  assert (tmp_path / "run" / "config.json").is_file() and rep["train_steps"] == 12
  config, params = restore_outcome(tmp_path / "run")
  assert config == cfg
  s = _scene(np.random.default_rng(2), 5)
  again = train_outcome_run(cfg, data, tmp_path / "run")   # complete: restored, not retrained
  assert again["train_seconds"] == rep["train_seconds"]
  order = outcome_scheduler(tmp_path / "run")(s)
  v = scene_values(config, params, s)
  assert sorted(order.tolist()) == np.flatnonzero(s.ripe).tolist()
  assert order[0] == int(np.argmax(v))


def test_run_refuses_benchmark_plants_and_overlap(tmp_path):
  recs = _records(2)
  recs[0]["plant"] = 7
  with pytest.raises(ValueError, match="benchmark"):
    train_outcome_run(TINY, _write(recs, tmp_path / "a"), tmp_path / "r1")
  data = _write(_records(2), tmp_path / "b")
  with pytest.raises(ValueError, match="share plants"):
    train_outcome_run(dataclasses.replace(TINY, validation=str(data)), data, tmp_path / "r2")


def test_config_errors(tmp_path):
  assert load_outcome_config() == outcome_config_from_dict(
      json.loads((CONFIG_DIR / "outcome.json").read_text()))
  # the one config mechanism's messages (jaxpick._config), as for every other config
  with pytest.raises(ConfigError, match="unknown config key 'hiden' .did you mean 'hidden'"):
    outcome_config_from_dict({"hiden": 3})
  with pytest.raises(ConfigError, match='epochs="many": must be an integer'):
    outcome_config_from_dict({"epochs": "many"})
  with pytest.raises(ConfigError, match=r"--set: epochs=0: must be an integer in \[1,"):
    load_outcome_config(None, ["epochs=0"])
  assert load_outcome_config(None, ["depth=false", "members=2"]).members == 2
  tiny = load_outcome_config(CONFIG_DIR / "outcome_tiny.json")
  assert tiny.epochs < 10


def test_gap_test_against_direct_computation():
  from jaxpick.experiments import gap_test
  rng = np.random.default_rng(0)
  mm, orc, out = (rng.integers(0, 5, 30) for _ in range(3))
  per = {r: {p: {"yield": int(v[p]), "ripe_damaged": 0} for p in range(30)}
         for r, v in (("min_max/pick_one", mm), ("oracle", orc), ("outcome/pick_one", out))}
  t = gap_test(per)
  d = (out - mm) - (orc - mm) / 2
  assert t["excess"]["mean"] == pytest.approx(d.mean())
  from scipy import stats
  lo, hi = stats.t.interval(0.95, len(d) - 1, loc=d.mean(), scale=stats.sem(d))
  assert (t["excess"]["lo"], t["excess"]["hi"]) == pytest.approx((lo, hi))
  assert t["passes"] == bool(lo > 0)
  assert jstats.mean_ci(out - mm)["mean"] == pytest.approx(t["gain"]["mean"])
  # a corrected level: wider t-intervals and wider bootstrap tails
  t3 = gap_test(per, level=0.9833)
  lo3, hi3 = stats.t.interval(0.9833, len(d) - 1, loc=d.mean(), scale=stats.sem(d))
  assert (t3["excess"]["lo"], t3["excess"]["hi"]) == pytest.approx((lo3, hi3))
  assert t3["level"] == 0.9833 and lo3 < lo
  assert t3["fraction_closed_ci"][0] <= t["fraction_closed_ci"][0]
  assert t3["fraction_closed_ci"][1] >= t["fraction_closed_ci"][1]



def _metrics(y, d=0):
  keys = ("unripe_damaged", "lost", "attempts", "sim_seconds", "wall_seconds")
  return {**{m: 0.0 for m in keys}, "yield": int(y), "ripe_damaged": int(d)}


def test_selection_rule_and_protocol_report(tmp_path):
  """The protocol's selection: largest mean yield over the plants every candidate shares,
  ties by ripe damage then name; a missing candidate is an error; the report splits the test
  plants at 100."""
  from jaxpick.experiments import select_candidate
  from jaxpick.reports.outcomes import protocol_report
  plants = range(20_000, 20_006)
  per = {"min_max/pick_one": {p: _metrics(2) for p in plants},
         "outcome:a/pick_one": {p: _metrics(3, 1) for p in plants},
         "outcome:b/pick_one": {p: _metrics(3, 0) for p in plants},
         "outcome:c/pick_one": {p: _metrics(4) for p in plants[:3]}}
  per["outcome:c/pick_one"].update({p: _metrics(0) for p in plants[3:5]})   # one plant short
  sel = select_candidate(per, ["a", "b", "c"])
  assert sel["validation_plants"] == list(plants[:5])
  # c: (4 * 3 + 0 * 2) / 5 = 2.4 < 3; a and b tie on yield, b damages less
  assert sel["chosen"] == "b"
  assert sel["validation"]["outcome:c/pick_one"]["yield"]["mean"] == pytest.approx(2.4)
  assert select_candidate(per, ["a"])["chosen"] == "a"
  per2 = {**per, "outcome:b/pick_one": {p: _metrics(3, 1) for p in plants}}
  assert select_candidate(per2, ["b", "a"])["chosen"] == "a"    # full tie: by name
  with pytest.raises(ValueError, match="outcome:z"):
    select_candidate(per, ["a", "z"])
  test = {r: {p: _metrics(y + (p % 3 == 0)) for p in range(0, 200, 7)}
          for r, y in (("min_max/pick_one", 1), ("outcome/pick_one", 2), ("oracle", 3))}
  rep, md = protocol_report({**sel, "run": "runs/b"}, test)
  assert rep["all"]["gap_test"]["plants"] == len(range(0, 200, 7))
  assert rep["plants_0_99"]["gap_test"]["plants"] == len(range(0, 100, 7))
  assert rep["plants_100_up"]["gap_test"]["plants"] == len(range(105, 200, 7))
  assert rep["all"]["gap_test"]["gain"]["mean"] == pytest.approx(1.0)
  assert "Chosen: **b**" in md and "plants_100_up" in md
  from jaxpick.reports.outcomes import plot_gains
  png = plot_gains(rep, tmp_path / "gains.png")
  assert png.endswith("gains.png") and (tmp_path / "gains.png").stat().st_size > 1000
