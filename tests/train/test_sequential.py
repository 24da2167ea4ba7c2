"""The sequential (next-pick) scheduler: step graphs, teacher forcing, decoding, runs."""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from jaxpick.data import Scene
from jaxpick.graphs import (StepConfig, budget_for, dense_step_graph, pad_batch, step_features,
                            step_scenes, teacher_forcing_graphs, teacher_states)
from jaxpick.train import decode, load_config, train_members
from jaxpick.train._sequential import _decode, _greedy
from jaxpick.train._seqrun import _tx_fn


def _scene(n=6, seed=0, n_unripe=2):
  rng = np.random.default_rng(seed)
  m = n + n_unripe
  xy = rng.uniform(0, 1100, (m, 2))
  wh = rng.uniform(40, 120, (m, 2))
  ripe = np.r_[np.ones(n, bool), np.zeros(n_unripe, bool)]
  occ = np.where(ripe, rng.integers(0, 4, m), -1)
  order = np.zeros(m, int)
  order[:n] = rng.permutation(n) + 1
  return Scene(file_name=f"s{seed}.png", width=1280, height=720, boxes=np.c_[xy, wh],
               ripe=ripe, occlusion=occ, order=order)


CONFIG = StepConfig()
NO_LAST = StepConfig(features=tuple(f for f in CONFIG.features if f != "last"))


def _model_params(config=CONFIG, seed=0, members=1):
  c = load_config("tiny_sequential.json")
  model = c.step_model()
  graphs, _ = teacher_forcing_graphs([_scene()], config)
  ex = jax.tree.map(jnp.asarray, pad_batch(graphs[:1], budget_for(graphs[:1], 1)))
  keys = jnp.stack([jax.random.key(seed + i) for i in range(members)])
  return model, jax.vmap(lambda k: model.init(k, ex)["params"])(keys)


def test_teacher_states_follow_the_human_order():
  s = _scene(5, seed=1)
  arr = step_scenes([s])
  states = teacher_states(arr.order[0], arr.mask[0], arr.ripe[0])
  seq = np.argsort(np.where(s.order > 0, s.order, 99))[:5]
  assert len(states) == 4                       # the last step has a single choice
  for t, (picked, last, target) in enumerate(states):
    assert set(np.flatnonzero(picked)) == set(seq[:t])
    assert target == seq[t]
    assert last == (seq[t - 1] if t else -1)


@pytest.mark.parametrize("t", [0, 1, 2, 3])
def test_step_graph_is_the_scene_minus_the_first_human_picks(t):
  """Teacher forcing: the step-t graph equals the graph of the scene with the human's first
  t picks removed (features other than the distance to the last pick)."""
  s = _scene(5, seed=2)
  graphs, owner = teacher_forcing_graphs([s], NO_LAST)
  seq = np.argsort(np.where(s.order > 0, s.order, 99))[:5]
  rest = s.subset(np.setdiff1d(np.arange(s.n), seq[:t]))
  g0, _ = teacher_forcing_graphs([rest], NO_LAST)
  a, b = graphs[t], g0[0]
  # Same node multiset: compare sorted rows.
  key = lambda x: np.lexsort(x.T[::-1])
  xa, xb = a.nodes["x"][key(a.nodes["x"])], b.nodes["x"][key(b.nodes["x"])]
  np.testing.assert_allclose(xa, xb, atol=1e-6)
  assert int(a.n_edge[0]) == int(b.n_edge[0]) == a.n_node[0] * (a.n_node[0] - 1)
  target = a.nodes["x"][a.nodes["order"] == 1]
  target_b = b.nodes["x"][b.nodes["pickable"]]
  assert any(np.allclose(target[0], r, atol=1e-6) for r in target_b)


def test_last_pick_features_measure_the_distance_to_the_last_human_pick():
  s = _scene(4, seed=3)
  graphs, _ = teacher_forcing_graphs([s], CONFIG)
  off = sum({"box": 4, "occ_onehot": 5, "ripe": 1, "rel_x": 2, "rel_y": 2, "rel_area": 2,
             "rel_class": 2, "centroid": 2}[f]
            for f in CONFIG.features[:CONFIG.features.index("last")])
  assert np.all(graphs[0].nodes["x"][:, off + 3] == 0)     # no last pick at t = 0
  assert np.all(graphs[1].nodes["x"][:, off + 3] == 1)


def test_dense_step_graph_matches_the_compact_graph():
  """Masked slots never change a real node's output (padding invariance)."""
  s = _scene(6, seed=4)
  model, params = _model_params()
  p = jax.tree.map(lambda a: a[0], params)
  arr = step_scenes([s], 16)
  graphs, _ = teacher_forcing_graphs(arr, CONFIG)
  states = teacher_states(arr.order[0], arr.mask[0], arr.ripe[0])
  apply = jax.jit(lambda g: model.apply({"params": p}, g))
  dense = jax.jit(lambda picked, last: dense_step_graph(
      arr.boxes[0], arr.ripe[0], arr.occlusion[0], arr.mask[0], arr.size[0], picked, last,
      config=CONFIG))
  budget = budget_for(graphs, 1)
  for g, (picked, last, _) in zip(graphs, states):
    gc = jax.tree.map(jnp.asarray, pad_batch([g], budget))
    out_c = np.asarray(apply(gc))[:g.n_node[0], 0]
    gd = dense(picked, last)
    keep = np.asarray(gd.nodes["mask"])[:-1]
    out_d = np.asarray(apply(gd))[:-1, 0][keep]
    np.testing.assert_allclose(out_c, out_d, rtol=1e-5, atol=1e-5)


@settings(max_examples=10, deadline=None)
@given(st.integers(0, 10_000))
def test_decoding_is_permutation_invariant(seed):
  s = _scene(6, seed=seed % 50)
  perm = np.random.default_rng(seed).permutation(s.n)
  model, params = _model_params()
  r = decode(params, [s], model=model, config=CONFIG)[0]
  rp = decode(params, [s.permute(perm)], model=model, config=CONFIG)[0]
  np.testing.assert_array_equal(rp, r[perm])


@pytest.mark.slow   # 23 s from a cold cache: CI runs it with the slow tests
def test_beam_width_one_equals_greedy_and_beam_never_scores_lower():
  scenes = [_scene(4, seed=k, n_unripe=1) for k in range(6)]
  model, params = _model_params(members=2)
  arr = step_scenes(scenes)
  args = (arr.boxes, arr.ripe, arr.occlusion, arr.mask, arr.size)
  rg, lg = _greedy(params, *args, model=model, config=CONFIG)
  rb, lb = _decode(params, *args, model=model, config=CONFIG, width=1)
  np.testing.assert_array_equal(np.asarray(rg), np.asarray(rb))
  np.testing.assert_allclose(np.asarray(lg), np.asarray(lb), rtol=1e-5)
  _, l3 = _decode(params, *args, model=model, config=CONFIG, width=3)
  assert np.all(np.asarray(l3) >= np.asarray(lg) - 1e-5)
  for r, s in zip(decode(params, scenes, model=model, config=CONFIG, width=3), scenes):
    assert sorted(r[s.ripe]) == list(range(1, s.n_ripe + 1)) and np.all(r[~s.ripe] == 0)


def test_training_decreases_the_loss_and_learns_a_planted_rule():
  """Scenes whose human always picks the rightmost berry left: the trained model does too."""
  scenes = []
  for k in range(40):
    s = _scene(4, seed=100 + k, n_unripe=0)
    right = s.boxes[:, 0] + s.boxes[:, 2]
    scenes.append(dataclasses.replace(s, order=np.argsort(np.argsort(-right)) + 1))
  c = load_config("tiny_sequential.json", ["epochs=12", "hidden=8", "dropout=0.0"])
  graphs, _ = teacher_forcing_graphs(scenes, c.step_config())
  params, losses = train_members(c.step_model(), _tx_fn(c), graphs, seeds=[0, 1],
                                 epochs=c.epochs, batch_size=16)
  assert losses.shape == (12, 2)
  assert np.all(losses[-1] < 0.7 * losses[0])
  test = [_scene(4, seed=900 + k, n_unripe=0) for k in range(20)]
  ranks = decode(params, test, model=c.step_model(), config=c.step_config())
  hits = [r[np.argmax(s.boxes[:, 0] + s.boxes[:, 2])] == 1 for r, s in zip(ranks, test)]
  assert np.mean(hits) >= 0.9


@pytest.mark.slow
def test_members_train_independently_of_each_other():
  scenes = [_scene(4, seed=k) for k in range(10)]
  c = load_config("tiny_sequential.json")
  graphs, _ = teacher_forcing_graphs(scenes, c.step_config())
  both, _ = train_members(c.step_model(), _tx_fn(c), graphs, seeds=[3, 4], epochs=2,
                          batch_size=8)
  one, _ = train_members(c.step_model(), _tx_fn(c), graphs, seeds=[4], epochs=2, batch_size=8)
  jax.tree.map(lambda a, b: np.testing.assert_allclose(a[1], b[0], rtol=1e-4, atol=1e-5),
               both, one)


def test_step_features_jit_equals_eager():
  s = _scene(5, seed=7)
  arr = step_scenes([s])
  picked = np.zeros(arr.mask.shape[1], bool)
  picked[0] = True
  args = (arr.boxes[0], arr.ripe[0], arr.occlusion[0], arr.mask[0], arr.size[0], picked, 0)
  eager = step_features(*args, config=CONFIG)
  jitted = jax.jit(lambda *a: step_features(*a, config=CONFIG))(*args)
  for a, b in zip(eager, jitted):
    np.testing.assert_allclose(np.asarray(a), np.asarray(b), rtol=1e-6)
  assert np.asarray(eager[0])[~np.asarray(eager[1])].sum() == 0   # zeros outside the graph


def test_step_config_rejects_unknown_features():
  with pytest.raises(ValueError, match="unknown step features"):
    StepConfig(features=("box", "colour"))
  with pytest.raises(ValueError, match="unknown edge features"):
    StepConfig(edge_features=("angle",))


@pytest.fixture(scope="module")
def real_small():
  from jaxpick.data import load_real
  try:
    return load_real("train")[:30], load_real("val")[:16]
  except Exception as e:  # the real data is absent
    pytest.skip(f"the real scheduling data is needed here: {e}")


@pytest.mark.slow   # 57 s from a cold cache: CI runs it with the slow tests
def test_run_checkpoint_restore_and_eval_end_to_end(tmp_path, real_small):
  from jaxpick.cli import evaluate
  from jaxpick.train import predict_sequential, restore_sequential, train_sequential_run
  train, val = real_small
  c = load_config("tiny_sequential.json", ["train_on_val=false"])
  rep = train_sequential_run(c, tmp_path / "run", train_scenes=train, val_scenes=val)
  assert rep["train_scenes"] == 30 and len(rep["loss_curve"]) == c.epochs
  assert set(rep["val"]) >= {"all", "clean", "n_clean"}
  assert rep["val"]["all"]["gat"]["n_scenes"] == 16
  assert rep["val"]["clean"]["gat"]["n_scenes"] == rep["val"]["n_clean"] <= 16
  # metrics.jsonl: one row per epoch and member; its training losses are the loss curve,
  # its last first-pick accuracy is each member's own greedy decoding of the val scenes.
  import json
  log = (tmp_path / "run" / "metrics.jsonl").read_text()
  rows = [json.loads(line) for line in log.splitlines()]
  assert [(r["epoch"], r["member"], r["seed"]) for r in rows] == [
      (e, m, c.seed + m) for e in range(1, c.epochs + 1) for m in range(c.members)]
  assert set(rows[0]) == {"epoch", "member", "seed", "train_loss", "val_loss",
                          "val_next_pick_accuracy", "val_first_pick_accuracy"}
  for e in range(c.epochs):
    np.testing.assert_allclose(np.mean([r["train_loss"] for r in rows if r["epoch"] == e + 1]),
                               rep["loss_curve"][e], rtol=1e-6)
  assert all(np.isfinite(r["val_loss"]) and 0 <= r["val_next_pick_accuracy"] <= 1
             for r in rows)
  config, params = restore_sequential(tmp_path / "run")
  for m in range(c.members):
    one = jax.tree.map(lambda a, m=m: a[m:m + 1], params)
    ranks = predict_sequential(config, one, val, width=1)
    first = np.mean([r[s.order == 1][0] == 1 for r, s in zip(ranks, val)])
    assert rows[-c.members + m]["val_first_pick_accuracy"] == pytest.approx(first), m
  assert config == c
  again = predict_sequential(config, params, val)
  first = [np.asarray(r) for r in
           predict_sequential(c, params, val)]
  assert all(np.array_equal(a, b) for a, b in zip(again, first))
  # A second run of the same config re-evaluates the saved checkpoint: same figures.
  (tmp_path / "run" / "metrics.jsonl").unlink()
  rep2 = train_sequential_run(c, tmp_path / "run", train_scenes=train, val_scenes=val)
  assert rep2["val"]["all"]["gat"] == rep["val"]["all"]["gat"]
  assert (tmp_path / "run" / "metrics.json").exists()
  assert (tmp_path / "run" / "metrics.jsonl").read_text() == log   # from the checkpoint
  # jaxpick-eval on the run: the same all / clean figures, written to metrics.json.
  from jaxpick.data import save_coco
  save_coco(val, tmp_path / "val.json")
  out = evaluate.run(["--checkpoint", str(tmp_path / "run"), "--data", str(tmp_path / "val.json"),
                      "--out", str(tmp_path / "eval"), "--no-plots"])
  written = json.loads((tmp_path / "eval" / "metrics.json").read_text())
  assert written["n_scenes"] == 16 and out["all"]["gat"]["n_scenes"] == 16


@pytest.mark.slow
def test_cross_validation_keeps_groups_in_folds(real_small):
  from jaxpick.train import cross_validate, format_cv
  train, val = real_small
  scenes = train + val
  c = load_config("tiny_sequential.json", ["members=1"])
  rep = cross_validate(c, scenes, k=3, seed=0)
  folds, groups = np.asarray(rep["folds"]), np.asarray(rep["groups"])
  for g in np.unique(groups):
    assert len(np.unique(folds[groups == g])) == 1
  from jaxpick.schedule import BASELINES
  assert {"gat", *BASELINES} <= set(rep["methods"])
  assert all(m["n_scenes"] == len(scenes) for m in rep["methods"].values())
  text = format_cv(rep)
  assert "class_rightmost" in text and "3-fold" in text
