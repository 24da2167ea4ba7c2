"""The outcome-trained next-pick scheduler: features, graphs, training, checkpoint, scheduler.

Inputs are what the robot's camera gave (``docs/outcomes.md``): each step's observed
:class:`jaxpick.data.Scene` (boxes, ripeness, occlusion labels, ``Scene.depth``), turned into
the sequential scheduler's step graph (:func:`jaxpick.graphs.step_features` on the berries
in view; the last-pick features stay zero, an observation carries no memory) plus four depth
features per berry (decimetres): its depth, its depth minus the nearest pickable berry's, its
depth rank among the pickable berries (0 nearest) and its depth minus the mean depth of the
graph. Simulator state never enters.

Targets per labelled (candidate) node, from :func:`jaxpick.pipeline.load_outcomes`:
``clean`` (binary cross-entropy on channel 0's logit), ``ripe_harmed`` (squared error on
channel 1) and ``disturbance`` (squared error on channel 2, in decimetres), weighted by
``loss_clean``, ``loss_harm``, ``loss_disturbance``. Unlabelled nodes (unripe berries,
berries tried before, which the camera labels unripe) are context only.

Decoding (one forward pass per pick): the pickable berry of the largest value
``sigmoid(s0) - harm_weight * s1 - disturbance_weight * s2 / 10`` (the label value of
:func:`jaxpick.pipeline.candidate_value`); members average their three outputs first.

Training uses :func:`jaxpick.train.train_members` (jraph batches to one static budget, one
jitted ``lax.scan`` per epoch, members vmapped), optionally after pretraining on the human
orders of the real train split (the ``pick`` head's softmax on channel 0, depth features
zero). Configs: ``configs/outcome.json`` (+ ``--set key=value``), checkpoint by
:class:`jaxpick.train.RunCheckpoints` (Orbax) with the resolved config beside it.
"""

from __future__ import annotations

import dataclasses
import functools
import json
import os
import pathlib
import time
from collections.abc import Callable, Sequence
from typing import Any

import jax
import jax.numpy as jnp
import jraph
import numpy as np
import optax

from jaxpick._progress import progress as _progress
from jaxpick.stats import mean_se
from jaxpick.data import Scene
from jaxpick.graphs import (DEFAULT_STEP_FEATURES, EDGE_FEATURES, STEP_FEATURES, StepConfig,
                            budget_for, dense_edges, edge_features, pad_batch, rank01,
                            step_features, step_scenes, teacher_states)
from jaxpick.models import GATHyperparams, LossConfig, OutcomeGAT, hparams_of, loss_fn
from jaxpick.train._checkpoint import RunCheckpoints, read_config
from jaxpick._config import OptimConfig, field
from jaxpick.train._sequential import train_members
from jaxpick.train._steps import create_optimizer

DEPTH_FEATURES = 4
OUTCOME_STEP_FEATURES = tuple(f for f in DEFAULT_STEP_FEATURES if f != "last")
PICK = LossConfig(head="pick")


@dataclasses.dataclass(frozen=True)
class OutcomeTrainConfig(OptimConfig, GATHyperparams):
  """Everything an outcome-scorer run depends on (``configs/outcome.json``).

  Attributes:
    step_features, edge_features, unripe_nodes: the step graph (:class:`StepConfig`).
    depth: add the four depth features.
    depth_edges: add the sender's depth minus the receiver's (dm) to every edge, so that
      attention can tell the berries in front of a candidate (on the arm's side) from those
      behind it.
    hidden, heads, num_layers, dropout, attention_dropout, v2, self_loops,
      use_edge_features: the :class:`jaxpick.models.OutcomeGAT` (inherited from
      :class:`jaxpick.models.GATHyperparams`, with its defaults; the head fields do not apply).
    learning_rate, weight_decay, warmup_steps, grad_clip, batch_size, seed: optimisation
      (AdamW, warmup-cosine; inherited from :class:`jaxpick._config.OptimConfig`).
    epochs, budget_slack: the epochs and the padding budget's slack.
    members: ensemble members (seeds ``seed + m``).
    loss_clean, loss_harm, loss_disturbance: loss weights of the per-candidate regressions.
    loss_choice: weight of the listwise choice loss (0: off): per step, the cross-entropy
      between ``softmax(v_label / choice_temperature)`` and ``softmax(v_model /
      choice_temperature)`` over its candidates, ``v`` the decoding value. It trains the
      decision the scheduler makes (which candidate is best) rather than each label alone.
    choice_temperature: the softmax temperature of that loss (value units).
    harm_weight, disturbance_weight: the decoding value's weights.
    pretrain_epochs: epochs on the human orders (real train split) before the outcome
      epochs (0: none).
    validation: a folder of validation labels (plant seeds disjoint from training and from
      the benchmark) for the report's label-level figures; None: none.
  """
  step_features: tuple = field(OUTCOME_STEP_FEATURES, "names", choices=tuple(STEP_FEATURES))
  edge_features: tuple = field(("dist", "offset"), "names", choices=tuple(EDGE_FEATURES))
  unripe_nodes: bool = field(True, "bool")
  depth: bool = field(True, "bool")
  depth_edges: bool = field(False, "bool")
  epochs: int = field(100, "int", 1, 10**6)
  budget_slack: float = field(1.25, "float", 1.0, 100.0)
  members: int = field(3, "int", 1, 256)
  loss_clean: float = field(1.0, "float", 0.0, 1e6)
  loss_harm: float = field(1.0, "float", 0.0, 1e6)
  loss_disturbance: float = field(1.0, "float", 0.0, 1e6)
  loss_choice: float = field(0.0, "float", 0.0, 1e6)
  choice_temperature: float = field(0.1, "float", 0.0, 1e6, low_open=True)
  harm_weight: float = field(1.0, "float")
  disturbance_weight: float = field(10.0, "float")
  pretrain_epochs: int = field(0, "int", 0, 10**6)
  validation: str | None = field(None, "path", optional=True)

  @classmethod
  def cross_check(cls, values):
    """The step graph's features must go together (:class:`StepConfig`)."""
    try:
      StepConfig(features=values["step_features"], edge_features=values["edge_features"],
                 context=False, unripe=values["unripe_nodes"])
    except ValueError as e:
      return "step_features", str(e)
    return None

  def step_config(self) -> StepConfig:
    return StepConfig(features=self.step_features, edge_features=self.edge_features,
                      context=False, unripe=self.unripe_nodes)

  def model(self) -> OutcomeGAT:
    return OutcomeGAT(hp=hparams_of(self))


outcome_config_from_dict = OutcomeTrainConfig.from_dict
"""A config from a dict (:meth:`jaxpick._config.Config.from_dict`)."""


def load_outcome_config(path=None, overrides: Sequence[str] = ()) -> OutcomeTrainConfig:
  """``configs/outcome.json`` (or ``path``) with ``--set key=value`` overrides (values parsed as
  JSON, else taken as strings).

  Raises:
    ConfigError: one line naming the file or ``--set``, the key and the value.
  """
  return OutcomeTrainConfig.load("outcome.json" if path is None else path, overrides)


# ----------------------------------------------------------------------------- features

def outcome_features(boxes, ripe, occlusion, scene_mask, size, depth, *, config: StepConfig,
                     use_depth: bool = True):
  """Node features ``(N, F)`` of one padded observation (no pick made in it yet).

  Args:
    boxes: ``(N, 4)``; ripe, scene_mask: ``(N,)`` bool; occlusion: ``(N,)`` int; size:
      ``(2,)``; depth: ``(N,)`` m (zeros where unknown).
    config: the step graph; use_depth: append the four depth features.

  Returns:
    ``(x, in_graph, pickable)`` as :func:`jaxpick.graphs.step_features`.
  """
  n = boxes.shape[0]
  x, keep, pick = step_features(boxes, ripe, occlusion, scene_mask, size, jnp.zeros(n, bool),
                                jnp.int32(-1), config=config)
  if not use_depth:
    return x, keep, pick
  d = jnp.asarray(depth, jnp.float32) * jnp.float32(10.0)      # decimetres
  dmin = jnp.min(jnp.where(pick, d, jnp.float32(jnp.inf)))
  dmin = jnp.where(jnp.isfinite(dmin), dmin, jnp.float32(0))
  kf = jnp.maximum(keep.sum(), 1).astype(jnp.float32)
  dmean = jnp.sum(jnp.where(keep, d, jnp.float32(0))) / kf
  cols = jnp.stack([d, d - dmin, rank01(d, pick), d - dmean], 1)
  cols = jnp.where(keep[:, None], cols, jnp.float32(0))
  return jnp.concatenate([x, cols], 1), keep, pick


@functools.lru_cache(maxsize=None)
def _batched_features(config: StepConfig, use_depth: bool):
  def one(boxes, ripe, occ, mask, size, depth):
    return outcome_features(boxes, ripe, occ, mask, size, depth, config=config,
                            use_depth=use_depth)
  return jax.jit(jax.vmap(one))


def outcome_edge_features(boxes, size, depth, senders, receivers, *, config: StepConfig,
                          depth_edges: bool = False):
  """``(E, D)`` edge features: the step graph's (:func:`jaxpick.graphs.edge_features`), plus
  with ``depth_edges`` the sender's depth minus the receiver's in decimetres."""
  e = edge_features(boxes, size, senders, receivers, config=config)
  if not depth_edges:
    return e
  d = jnp.asarray(depth, jnp.float32) * jnp.float32(10.0)
  return jnp.concatenate([e, (d[senders] - d[receivers])[:, None]], 1)


@functools.lru_cache(maxsize=None)
def _batched_edges(config: StepConfig, depth_edges: bool):
  def one(boxes, size, depth):
    s, r = dense_edges(boxes.shape[0])
    return outcome_edge_features(boxes, size, depth, s, r, config=config,
                                 depth_edges=depth_edges)
  return jax.jit(jax.vmap(one))


def _padded(scenes: Sequence[Scene], n_max: int | None = None):
  arr = step_scenes(scenes, n_max)
  depth = np.zeros(arr.mask.shape, np.float32)
  for k, s in enumerate(scenes):
    if s.depth is not None:
      depth[k, :s.n] = np.asarray(s.depth, np.float32)
  return arr, depth


def _compact_graphs(arr, depth, config: OutcomeTrainConfig, node_extra: list[dict]):
  """One compact ``GraphsTuple`` per padded scene; ``node_extra[k]``: per-node arrays
  ``(N,)`` added to the nodes (targets), restricted to the graph's nodes."""
  sc = config.step_config()
  x, keep, pick = (np.asarray(a) for a in _batched_features(sc, config.depth)(
      arr.boxes, arr.ripe, arr.occlusion, arr.mask, arr.size, depth))
  edges = np.asarray(_batched_edges(sc, config.depth_edges)(arr.boxes, arr.size, depth))
  n = arr.boxes.shape[1]
  s_all, r_all = dense_edges(n)
  graphs = []
  for k in range(arr.boxes.shape[0]):
    nodes = np.flatnonzero(keep[k])
    local = np.full(n, -1, np.int64)
    local[nodes] = np.arange(len(nodes))
    em = keep[k][s_all] & keep[k][r_all]
    nd = {"x": x[k, nodes], "mask": np.ones(len(nodes), bool), "pickable": pick[k, nodes]}
    nd.update({name: v[nodes] for name, v in node_extra[k].items()})
    graphs.append(jraph.GraphsTuple(
        nodes=nd, edges={"e": edges[k][em], "mask": np.ones(int(em.sum()), bool)},
        senders=local[s_all[em]].astype(np.int32), receivers=local[r_all[em]].astype(np.int32),
        globals=None, n_node=np.array([len(nodes)], np.int32),
        n_edge=np.array([int(em.sum())], np.int32)))
  return graphs


def outcome_graphs(records: Sequence[dict], config: OutcomeTrainConfig, *,
                   n_max: int | None = None) -> tuple[list[jraph.GraphsTuple], list[dict]]:
  """The training graphs of outcome records (:func:`jaxpick.pipeline.load_outcomes`): one
  per step, targets on the candidate nodes.

  Returns:
    ``(graphs, steps)``: per graph its step record plus ``"plant"``.
  """
  from jaxpick.data.outcomes import scene_from_dict
  scenes, extra, steps = [], [], []
  for rec in records:
    for st in rec["steps"]:
      s = scene_from_dict(st["scene"], f"plant_{rec['plant']}_t{st['t']}")
      n = s.n
      lab = np.zeros(n, bool)
      clean, harm, dist = (np.zeros(n, np.float32) for _ in range(3))
      for c in st["candidates"]:
        lab[c["det"]] = True
        clean[c["det"]], harm[c["det"]] = c["clean"], c["ripe_harmed"]
        dist[c["det"]] = 10.0 * c["disturbance"]
      scenes.append(s)
      extra.append({"labelled": lab, "clean": clean, "harm": harm, "disturb": dist,
                    "order": np.zeros(n, np.int32)})
      steps.append({**st, "plant": rec["plant"]})
  if not scenes:
    return [], []
  arr, depth = _padded(scenes, n_max)
  pad = arr.boxes.shape[1]
  extra = [{k: np.concatenate([v, np.zeros(pad - len(v), v.dtype)]) for k, v in e.items()}
           for e in extra]
  return _compact_graphs(arr, depth, config, extra), steps


def human_graphs(scenes: Sequence[Scene], config: OutcomeTrainConfig) -> list[jraph.GraphsTuple]:
  """Pretraining graphs: every teacher-forcing step of the human orders (picked berries
  removed from the scene, the human's next pick ``order == 1``), with the outcome features
  (depth unknown: zeros) and no outcome labels."""
  steps, extra = [], []
  for s in scenes:
    for picked, _, target in teacher_states(np.asarray(s.order), np.ones(s.n, bool),
                                            np.asarray(s.ripe)):
      keep = ~picked
      idx = np.flatnonzero(keep)
      sub = Scene(file_name=s.file_name, width=s.width, height=s.height, boxes=s.boxes[idx],
                  ripe=s.ripe[idx], occlusion=s.occlusion[idx], order=np.zeros(len(idx), np.int64),
                  depth=np.zeros(len(idx)))
      order = np.zeros(len(idx), np.int32)
      order[np.searchsorted(idx, target)] = 1
      steps.append(sub)
      z = np.zeros(len(idx), np.float32)
      extra.append({"labelled": np.zeros(len(idx), bool), "clean": z, "harm": z,
                    "disturb": z, "order": order})
  arr, depth = _padded(steps)
  pad = arr.boxes.shape[1]
  extra = [{k: np.concatenate([v, np.zeros(pad - len(v), v.dtype)]) for k, v in e.items()}
           for e in extra]
  return _compact_graphs(arr, depth, config, extra)


# ----------------------------------------------------------------------------- losses

@functools.lru_cache(maxsize=None)
def outcome_loss(w_clean: float, w_harm: float, w_dist: float, w_choice: float = 0.0,
                 temperature: float = 0.1, harm_weight: float = 1.0,
                 disturbance_weight: float = 10.0) -> Callable:
  """``(out (N, 3), graph) -> scalar`` (cached, so the jitted epoch sees one function per
  setting):

  - the masked mean over labelled nodes of ``w_clean BCE(s0, clean) + w_harm (s1 - harm)^2
    + w_dist (s2 - disturb)^2``;
  - plus ``w_choice`` times the mean over graphs with at least two labelled nodes of the
    listwise cross-entropy ``-sum_i p_i log q_i``, with ``p = softmax(v_label / T)`` and
    ``q = softmax(v_model / T)`` over the graph's labelled nodes. ``v`` is the decoding value
    (``clean - harm_weight harm - disturbance_weight disturbance``; the model's with
    ``sigmoid(s0)``), ``T = temperature``.
  """
  def loss(out, graph):
    f32 = jnp.float32
    m = graph.nodes["labelled"] & jraph.get_node_padding_mask(graph)
    bce = optax.sigmoid_binary_cross_entropy(out[:, 0], graph.nodes["clean"])
    per = (f32(w_clean) * bce
           + f32(w_harm) * (out[:, 1] - graph.nodes["harm"]) ** 2
           + f32(w_dist) * (out[:, 2] - graph.nodes["disturb"]) ** 2)
    total = jnp.sum(jnp.where(m, per, f32(0))) / jnp.maximum(m.sum(), 1).astype(f32)
    if not w_choice:
      return total
    n_graph = graph.n_node.shape[0]
    seg = jnp.repeat(jnp.arange(n_graph), graph.n_node, total_repeat_length=m.shape[0])
    v_lab = _value(graph.nodes["clean"], graph.nodes["harm"], graph.nodes["disturb"],
                   harm_weight, disturbance_weight)
    v_mod = _value(jax.nn.sigmoid(out[:, 0]), out[:, 1], out[:, 2], harm_weight,
                   disturbance_weight)
    neg = f32(-1e9)
    p = jraph.segment_softmax(jnp.where(m, v_lab / f32(temperature), neg), seg, n_graph)
    logq = _segment_log_softmax(jnp.where(m, v_mod / f32(temperature), neg), seg, n_graph)
    ce = jax.ops.segment_sum(jnp.where(m, -p * logq, f32(0)), seg, n_graph)
    many = jax.ops.segment_sum(m.astype(jnp.int32), seg, n_graph) >= 2
    choice = jnp.sum(jnp.where(many, ce, f32(0))) / jnp.maximum(many.sum(), 1).astype(f32)
    return total + f32(w_choice) * choice
  return loss


def _value(p_clean, harm, disturb_dm, harm_weight: float, disturbance_weight: float):
  """The decoding value ``p_clean - harm_weight harm - disturbance_weight disturbance`` of
  the scorer's channels (the disturbance channel is in decimetres, the weight per metre)."""
  f32 = jnp.float32
  return (p_clean - f32(harm_weight) * harm
          - f32(disturbance_weight) * disturb_dm / f32(10))


def _segment_log_softmax(logits, seg, n):
  mx = jax.ops.segment_max(logits, seg, n)
  z = logits - jax.lax.stop_gradient(mx)[seg]
  return z - jnp.log(jax.ops.segment_sum(jnp.exp(z), seg, n))[seg]


def _pick_loss(out, graph):
  return loss_fn(out[:, :1], graph, PICK)


def _tx_fn(config: OutcomeTrainConfig):
  def make(total_steps: int):
    return create_optimizer(optimizer="adamw", learning_rate=config.learning_rate,
                            weight_decay=config.weight_decay, schedule="cosine",
                            warmup_steps=config.warmup_steps, total_steps=total_steps,
                            grad_clip=config.grad_clip)
  return make


def train_outcome(config: OutcomeTrainConfig, graphs: Sequence[jraph.GraphsTuple], *,
                  pretrain: Sequence[jraph.GraphsTuple] = (),
                  progress: bool = False) -> tuple[Any, dict]:
  """Trains ``config.members`` scorers (after ``config.pretrain_epochs`` on ``pretrain``).

  ``progress``: a bar (or piped lines with rate and ETA) over the epochs of each phase.

  Returns:
    ``(params stacked over members, {"loss": (epochs,) mean outcome loss per epoch,
    "pretrain_loss": ...})``.
  """
  seeds = range(config.seed, config.seed + config.members)
  model = config.model()
  hist: dict = {}
  init = None

  bars = []

  def report(tag, total):
    bar = _progress(total=total, desc=f"outcome scorer, {tag}", unit="epoch",
                    enabled=bool(progress), min_interval=10.0)
    bars.append(bar)

    def f(epoch, loss):
      bar.set_postfix(loss=f"{loss:.4f}")
      bar.update(1)
    return f

  all_graphs = list(graphs) + list(pretrain)
  budget = budget_for(all_graphs, config.batch_size, slack=config.budget_slack)
  if config.pretrain_epochs and pretrain:
    init, lp = train_members(model, _tx_fn(config), list(pretrain), seeds=seeds,
                             epochs=config.pretrain_epochs, batch_size=config.batch_size,
                             budget=budget, shuffle_seed=config.seed + 1000, loss=_pick_loss,
                             progress=report("pretrain", config.pretrain_epochs))
    hist["pretrain_loss"] = np.nanmean(lp, 1).tolist()
  params, lo = train_members(model, _tx_fn(config), list(graphs), seeds=seeds,
                             epochs=config.epochs, batch_size=config.batch_size, budget=budget,
                             shuffle_seed=config.seed,
                             loss=outcome_loss(config.loss_clean, config.loss_harm,
                                               config.loss_disturbance, config.loss_choice,
                                               config.choice_temperature, config.harm_weight,
                                               config.disturbance_weight),
                             progress=report("outcome", config.epochs), init_params=init)
  hist["loss"] = np.nanmean(lo, 1).tolist()
  for bar in bars:
    bar.close()
  return params, hist


# ----------------------------------------------------------------------------- prediction

@functools.partial(jax.jit, static_argnames=("model",))
def _apply_members(params, graph, *, model):
  out = jax.vmap(lambda p: model.apply({"params": p}, graph, deterministic=True))(params)
  return jnp.mean(out, 0)


def predict_outcomes(config: OutcomeTrainConfig, params, graphs: Sequence[jraph.GraphsTuple],
                     *, batch: int = 64) -> list[np.ndarray]:
  """Per graph, ``(n_nodes, 3)``: ``P(clean)``, predicted ripe harmed, disturbance (m)."""
  if not graphs:
    return []
  budget = budget_for(list(graphs), batch, slack=None)
  out = []
  model = config.model()
  for a in range(0, len(graphs), batch):
    part = list(graphs[a:a + batch])
    g = pad_batch(part, budget)
    o = np.asarray(_apply_members(params, jax.tree.map(jnp.asarray, g), model=model))
    start = 0
    for gr in part:
      k = int(gr.n_node[0])
      y = o[start:start + k]
      out.append(np.stack([1 / (1 + np.exp(-y[:, 0])), y[:, 1], y[:, 2] / 10.0], 1))
      start += k
  return out


def node_values(config: OutcomeTrainConfig, pred: np.ndarray) -> np.ndarray:
  """The decoding value of predicted outcomes ``(n, 3)`` (module docstring)."""
  return pred[:, 0] - config.harm_weight * pred[:, 1] - config.disturbance_weight * pred[:, 2]


def label_metrics(config: OutcomeTrainConfig, params, records: Sequence[dict]) -> dict:
  """Label-level figures on outcome records (validation plants), over the steps with at
  least two candidates: the label value of the model's choice, of min-max's choice (on the
  same observed scene), of the depth rule's (the nearest candidate), of a uniformly random
  choice (expected) and of the best candidate;
  the fraction of steps where the model picks a best candidate; clean-probability error.
  Means with standard errors over steps."""
  from jaxpick import schedule
  from jaxpick.data.outcomes import candidate_value, scene_from_dict
  graphs, steps = outcome_graphs(records, config)
  preds = predict_outcomes(config, params, graphs)
  vals = {"model": [], "min_max": [], "nearest": [], "random": [], "best": []}
  hit, mae = [], []
  for st, p in zip(steps, preds):
    cands = st["candidates"]
    scene = scene_from_dict(st["scene"])
    v_true = {c["det"]: candidate_value(c, config.harm_weight, config.disturbance_weight)
              for c in cands}
    dets = sorted(v_true)
    # graph nodes are the scene's in-graph slots in order: det -> its local node
    in_graph = _in_graph_slots(scene, config)
    local = {int(d): int(np.searchsorted(in_graph, d)) for d in dets}
    for c in cands:
      mae.append(abs(p[local[c["det"]], 0] - c["clean"]))
    if len(dets) < 2:
      continue
    v_model = node_values(config, p)
    choice = max(dets, key=lambda d: v_model[local[d]])
    mm = int(np.asarray(schedule.min_max_order(scene))[0])
    best = max(v_true.values())
    vals["model"].append(v_true[choice])
    vals["min_max"].append(v_true.get(mm, np.nan))
    if scene.depth is not None:
      vals["nearest"].append(v_true[int(schedule.nearest_order(scene)[0])])
    vals["random"].append(float(np.mean(list(v_true.values()))))
    vals["best"].append(best)
    hit.append(v_true[choice] >= best - 1e-9)
  out = {"steps": len(vals["model"]), "candidates": len(mae)}
  for k, v in vals.items():
    v = np.asarray(v, np.float64)
    out[f"value_{k}"] = _mean_se(v)
  out["value_model_minus_min_max"] = _mean_se(np.asarray(vals["model"])
                                              - np.asarray(vals["min_max"]))
  if len(vals["nearest"]) == len(vals["model"]):
    out["value_model_minus_nearest"] = _mean_se(np.asarray(vals["model"])
                                                - np.asarray(vals["nearest"]))
  out["best_choice_rate"] = _mean_se(np.asarray(hit, np.float64))
  out["clean_mae"] = _mean_se(np.asarray(mae, np.float64))
  return out


def _mean_se(v: np.ndarray) -> list:
  """``[mean, se]`` of the finite entries (:func:`jaxpick.stats.mean_se`)."""
  v = np.asarray(v, np.float64)
  return list(mean_se(v[np.isfinite(v)]))


def _in_graph_slots(scene: Scene, config: OutcomeTrainConfig) -> np.ndarray:
  """Slots of ``scene`` that are nodes of its step graph (ripe, and unripe when kept)."""
  ripe = np.asarray(scene.ripe, bool)
  return np.flatnonzero(ripe | (~ripe & config.unripe_nodes))


# ----------------------------------------------------------------------------- runs on disk

def _target(config: OutcomeTrainConfig) -> dict:
  dummy = Scene(file_name="dummy", width=100, height=100, boxes=[[10, 10, 5, 5], [40, 40, 5, 5]],
                ripe=[True, True], occlusion=[3, 3], order=[0, 0], depth=[0.3, 0.4])
  arr, depth = _padded([dummy])
  z = np.zeros(arr.boxes.shape[1], np.float32)
  g = _compact_graphs(arr, depth, config, [{"labelled": z > 0, "clean": z, "harm": z,
                                            "disturb": z, "order": z.astype(np.int32)}])
  ex = jax.tree.map(jnp.asarray, pad_batch(g, budget_for(g, 1)))
  model = config.model()
  keys = jnp.stack([jax.random.key(i) for i in range(config.members)])
  return {"params": jax.vmap(lambda k: model.init(k, ex)["params"])(keys)}


def train_outcome_run(config: OutcomeTrainConfig, data_dir, workdir, *,
                      progress: bool = False) -> dict:
  """Trains the outcome scorer on the labels in ``data_dir`` (one or several folders,
  ``os.pathsep``-separated) and writes ``workdir/checkpoints`` (Orbax), ``config.json``,
  ``report.json``. A complete run of the same config is evaluated again, not retrained.

  Raises:
    ValueError: no labels, or validation labels that share a plant with the training ones.
  """
  from jaxpick.data.outcomes import load_outcomes
  workdir = pathlib.Path(workdir)
  records = []
  for d in str(data_dir).split(os.pathsep):
    records += load_outcomes(d)
  held = sorted({r["plant"] for r in records if r["plant"] < 100})
  if held:
    raise ValueError(f"{data_dir}: labels of benchmark plants {held[:5]} (seeds 0..99 are "
                     "held out)")
  val = load_outcomes(config.validation) if config.validation else []
  both = {r["plant"] for r in records} & {r["plant"] for r in val}
  if both:
    raise ValueError(f"validation labels {config.validation} share plants {sorted(both)[:5]} "
                     "with the training labels")
  graphs, _ = outcome_graphs(records, config)
  if not graphs:
    raise ValueError(f"{data_dir}: no labelled steps")
  pretrain = []
  if config.pretrain_epochs:
    from jaxpick.data import load_real
    pretrain = human_graphs(load_real("train"), config)
  ck = RunCheckpoints(workdir, config.to_dict())
  try:
    if ck.best.latest_step() is not None:
      state, meta = ck.restore("best", _target(config))
      params, hist, seconds = state["params"], meta["history"], meta["train_seconds"]
    else:
      t0 = time.perf_counter()
      params, hist = train_outcome(config, graphs, pretrain=pretrain, progress=progress)
      seconds = time.perf_counter() - t0
      ck.save("best", config.epochs, {"params": params},
              {"epoch": config.epochs, "members": config.members, "train_seconds": seconds,
               "history": hist})
  finally:
    ck.close()
  report = {"config": config.to_dict(), "train_plants": len(records),
            "train_steps": len(graphs),
            "train_labels": int(sum(int(np.asarray(g.nodes["labelled"]).sum()) for g in graphs)),
            "pretrain_steps": len(pretrain), "train_seconds": seconds, "history": hist}
  report["train"] = label_metrics(config, params, records)
  if val:
    report["validation"] = label_metrics(config, params, val)
    report["validation_plants"] = len(val)
  (workdir / "report.json").write_text(json.dumps(report, indent=1))
  return report


def restore_outcome(workdir) -> tuple[OutcomeTrainConfig, Any]:
  """``(config, params)`` of an outcome run's checkpoint."""
  workdir = pathlib.Path(workdir)
  config = outcome_config_from_dict(read_config(workdir), source=str(workdir / "config.json"))
  state, _ = RunCheckpoints.read(workdir, "best", _target(config))
  return config, state["params"]


def _dense_graph(boxes, ripe, occ, mask, size, depth, *, config: OutcomeTrainConfig):
  n = boxes.shape[0]
  sc = config.step_config()
  x, keep, pick = outcome_features(boxes, ripe, occ, mask, size, depth, config=sc,
                                   use_depth=config.depth)
  s, r = dense_edges(n)
  e = outcome_edge_features(boxes, size, depth, s, r, config=sc, depth_edges=config.depth_edges)
  pad = lambda a, v: jnp.concatenate([a, jnp.full((1,) + a.shape[1:], v, a.dtype)])
  nodes = {"x": pad(x, 0), "mask": pad(keep, False), "pickable": pad(pick, False)}
  g = jraph.GraphsTuple(nodes=nodes, edges={"e": e, "mask": keep[s] & keep[r]},
                        senders=jnp.asarray(s), receivers=jnp.asarray(r), globals=None,
                        n_node=jnp.array([n, 1], jnp.int32),
                        n_edge=jnp.array([len(s), 0], jnp.int32))
  return g, pick


@functools.partial(jax.jit, static_argnames=("config",))
def _scene_values(params, boxes, ripe, occ, mask, size, depth, *, config):
  g, pick = _dense_graph(boxes, ripe, occ, mask, size, depth, config=config)
  out = _apply_members(params, g, model=config.model())[:boxes.shape[0]]
  v = _value(jax.nn.sigmoid(out[:, 0]), out[:, 1], out[:, 2], config.harm_weight,
             config.disturbance_weight)
  return jnp.where(pick, v, -jnp.inf)


def scene_values(config: OutcomeTrainConfig, params, scene: Scene, *, max_nodes: int = 32
                 ) -> np.ndarray:
  """``(n,)`` decoding values of a scene's berries (``-inf`` where not pickable), one
  jitted forward pass on the scene padded to ``max_nodes`` slots (dense edges)."""
  if scene.n > max_nodes:
    raise ValueError(f"outcome scheduler: {scene.n} berries in {scene.file_name!r}, more than "
                     f"max_nodes={max_nodes}")
  arr, depth = _padded([scene], max_nodes)
  v = _scene_values(params, arr.boxes[0], arr.ripe[0], arr.occlusion[0], arr.mask[0],
                    arr.size[0], depth[0], config=config)
  return np.asarray(v)[:scene.n]


def outcome_scheduler(workdir, *, max_nodes: int = 32, harm_weight: float | None = None,
                      disturbance_weight: float | None = None) -> Callable[[Scene], np.ndarray]:
  """``scene -> order`` of a trained outcome run: the ripe berries by decreasing value
  (ties: the box geometry, ``lexsort`` on x then y, never the detection index). In Pick-One
  the harvester calls it again on every re-observed scene, so only the first entry is used.

  ``harm_weight`` / ``disturbance_weight`` override the run's decoding weights (the
  validation harvests compare settings of one trained model).
  """
  config, params = restore_outcome(workdir)
  over = {k: float(v) for k, v in (("harm_weight", harm_weight),
                                  ("disturbance_weight", disturbance_weight)) if v is not None}
  config = dataclasses.replace(config, **over)

  def schedule_fn(scene: Scene) -> np.ndarray:
    ripe = np.flatnonzero(scene.ripe)
    if ripe.size == 0:
      return ripe
    v = scene_values(config, params, scene, max_nodes=max_nodes)[ripe]
    b = np.asarray(scene.boxes)[ripe]
    return ripe[np.lexsort((b[:, 1], b[:, 0], -v))]

  return schedule_fn


def outcome_orders(config: OutcomeTrainConfig, params, scene: Scene, *,
                   max_nodes: int = 32) -> np.ndarray:
  """``(n,)`` ranks (1 = first, 0 unripe) of a whole order decoded greedily: pick the best
  berry, remove it from the scene, recompute the features, repeat (for the human-order
  metrics)."""
  ranks = np.zeros(scene.n, np.int64)
  left = np.arange(scene.n)
  depth = np.zeros(scene.n) if scene.depth is None else np.asarray(scene.depth, np.float64)
  for r in range(1, int(np.asarray(scene.ripe).sum()) + 1):
    sub = Scene(file_name=scene.file_name, width=scene.width, height=scene.height,
                boxes=np.asarray(scene.boxes)[left], ripe=np.asarray(scene.ripe)[left],
                occlusion=np.asarray(scene.occlusion)[left], order=np.zeros(len(left), np.int64),
                depth=depth[left])
    v = scene_values(config, params, sub, max_nodes=max_nodes)
    i = int(np.argmax(v))
    ranks[left[i]] = r
    left = np.delete(left, i)
  return ranks


def outcome_human_agreement(workdir, *, max_nodes: int = 32) -> dict:
  """Agreement of a trained outcome run with the human orders of the real val split
  (:mod:`jaxpick.schedule.protocol`: first pick, diagonal, Kendall tau; all scenes and the
  clean ones, those with no near-duplicate in the train split), beside min-max. Real scenes
  carry no depth: the depth features are zero there."""
  from jaxpick.data import has_twin, load_real
  from jaxpick.schedule import baseline_ranks, evaluate_ranks
  config, params = restore_outcome(workdir)
  val, train = load_real("val"), load_real("train")
  big = max(s.n for s in val)
  n_max = max(max_nodes, -(-big // 8) * 8)
  preds = {"outcome": [outcome_orders(config, params, s, max_nodes=n_max) for s in val],
           "min_max": baseline_ranks(val, "min_max"), "random": baseline_ranks(val, "random")}
  twin = has_twin(val, train)
  clean = [i for i in range(len(val)) if not twin[i]]
  out = {"n_scenes": len(val), "n_clean": len(clean), "all": {}, "clean": {}}
  for k, v in preds.items():
    out["all"][k] = evaluate_ranks(v, val)
    out["clean"][k] = evaluate_ranks([v[i] for i in clean], [val[i] for i in clean])
  return out
