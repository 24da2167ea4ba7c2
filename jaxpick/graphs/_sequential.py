"""Step graphs of the sequential (next-pick) scheduler.

A person picks one berry, the cluster changes, and they pick the next. The sequential
scheduler models that process: at step ``t`` the graph holds the berries that are left, and
its node features are recomputed *on that set* (scene-relative ranks and offsets, the
distance to the last pick, the number left). One model scores the pickable nodes of the step
graph, a softmax over them gives the next pick.

Everything here is a pure function of one padded scene and a *state* (which berries are
picked, which was picked last), written in ``jax.numpy`` so that the same code builds the
training graphs (teacher forcing: the state after the human's first ``t`` picks) and runs
inside the jitted greedy / beam decoders (the state after the model's own picks).

Padded scene layout (:class:`StepScenes`, one row per scene): ``N`` berry slots, ``mask``
True for real berries. A step graph is the *fully connected* graph over the berries in it:

- ``context=False`` (default): the berries left (ripe, unpicked) and, if ``unripe``, the
  unripe ones; picked berries are removed.
- ``context=True``: picked berries stay as context nodes with ``picked = 1``.

Pickable nodes are the unpicked ripe berries. Node order carries no information: no feature
and no tie-break uses a slot index (ties of ranks share the mean rank).
"""

from __future__ import annotations

import dataclasses
import functools
import math
from collections.abc import Sequence
from typing import NamedTuple

import jax
import jax.numpy as jnp
import jraph
import numpy as np

from jaxpick.data.scene import NEITHER, OCCLUDED, OCCLUDED_OCCLUDING, OCCLUDING, Scene

# Node features of a step graph and their widths. "Relative" features are computed over the
# pickable berries of the step (the unpicked ripe ones).
STEP_FEATURES = {
    "box": 4,          # x / W, y / H, w / W, h / H
    "occ_onehot": 5,   # occluded, occluding, occluded/occluding, neither, unknown (unripe)
    "ripe": 1,         # 1 ripe, 0 unripe
    "picked": 1,       # 1 for a picked berry kept as a context node (context=True)
    "rel_x": 2,        # (cx - max cx) / W, x rank from the right in [0, 1] (0 = rightmost)
    "rel_y": 2,        # (cy - max cy) / H, y rank from the bottom in [0, 1] (0 = lowest)
    "rel_area": 2,     # area / largest area, area rank in [0, 1] (0 = largest)
    "rel_class": 2,    # (class - best class present) / 3, 1 if in the best class present
    "centroid": 2,     # (cx - mean cx) / W, (cy - mean cy) / H of the pickable berries
    "last": 4,         # distance to the last pick / diagonal, its rank, dx / W to it, 1 if any
    "n_left": 1,       # 1 / number of pickable berries
    "min_dist": 2,     # min box distance to another berry of the graph / diagonal, its rank
    "rule": 1,         # 1 for the berry the rule "best class, then rightmost" would pick
    "minmax_rank": 1,  # 1 - min-max position / n among the pickable berries, in (0, 1]
    "easiness": 1,     # easiness heuristic score on the step graph
}

EDGE_FEATURES = {
    "dist": 1,         # box distance / image diagonal
    "offset": 2,       # (cx_sender - cx_receiver) / W, (cy_sender - cy_receiver) / H
}

# Occlusion class, best first: neither, occluding, occluded/occluding, occluded.
_CLASS = np.array([3, 1, 2, 0], np.int32)   # indexed by occlusion code 0..3
_CLASS_OF = {NEITHER: 0, OCCLUDING: 1, OCCLUDED_OCCLUDING: 2, OCCLUDED: 3}
assert all(_CLASS[c] == k for c, k in _CLASS_OF.items())

DEFAULT_STEP_FEATURES = ("box", "occ_onehot", "ripe", "rel_x", "rel_y", "rel_area", "rel_class",
                         "centroid", "last", "n_left", "min_dist", "rule", "minmax_rank")


@dataclasses.dataclass(frozen=True)
class StepConfig:
  """How a step of a scene becomes a graph (hashable: a static argument of jitted code).

  Attributes:
    features: names from :data:`STEP_FEATURES`, concatenated in this order.
    edge_features: names from :data:`EDGE_FEATURES`.
    context: keep picked berries as context nodes (flag ``picked``) instead of removing them.
    unripe: keep unripe berries as (never pickable) nodes.
  """
  features: tuple[str, ...] = DEFAULT_STEP_FEATURES
  edge_features: tuple[str, ...] = ("dist", "offset")
  context: bool = False
  unripe: bool = True

  def __post_init__(self):
    object.__setattr__(self, "features", tuple(self.features))
    object.__setattr__(self, "edge_features", tuple(self.edge_features))
    bad = [f for f in self.features if f not in STEP_FEATURES]
    if bad:
      raise ValueError(f"StepConfig: unknown step features {bad}; known: {list(STEP_FEATURES)}")
    if not self.features:
      raise ValueError("StepConfig: features must name at least one step feature")
    bad = [f for f in self.edge_features if f not in EDGE_FEATURES]
    if bad:
      raise ValueError(f"StepConfig: unknown edge features {bad}; known: {list(EDGE_FEATURES)}")

  @property
  def num_features(self) -> int:
    return sum(STEP_FEATURES[f] for f in self.features)

  @property
  def num_edge_features(self) -> int:
    return max(1, sum(EDGE_FEATURES[f] for f in self.edge_features))


class StepScenes(NamedTuple):
  """Scenes padded to ``N`` berry slots (NumPy or jax arrays).

  Attributes:
    boxes: ``(S, N, 4)`` float32 COCO boxes in pixels.
    ripe: ``(S, N)`` bool.
    occlusion: ``(S, N)`` int32 codes (-1 unknown / padding).
    order: ``(S, N)`` int32 human ranks (0 none).
    mask: ``(S, N)`` bool real berries.
    size: ``(S, 2)`` float32 image width, height.
  """
  boxes: np.ndarray
  ripe: np.ndarray
  occlusion: np.ndarray
  order: np.ndarray
  mask: np.ndarray
  size: np.ndarray


def step_scenes(scenes: Sequence[Scene], n_max: int | None = None, *,
                multiple: int = 8) -> StepScenes:
  """Pads scenes to ``n_max`` slots (default: the largest scene, rounded up to ``multiple``).

  Raises:
    ValueError: a scene is larger than ``n_max``.
  """
  from jaxpick.data import pad_scenes
  scenes = list(scenes)
  p = pad_scenes(scenes, n_max, multiple=multiple)
  size = np.array([(s.width, s.height) for s in scenes], np.float32).reshape(-1, 2)
  return StepScenes(p.boxes, p.ripe, p.occlusion, p.order, p.mask, size)


# ----------------------------------------------------------------------------- features

def rank01(values, valid):
  """Rank of ``values`` among ``valid`` entries, ascending, in [0, 1]; ties share the mean
  rank (so no slot index decides); 0 where not valid."""
  lt = (values[None, :] < values[:, None]) & valid[None, :]
  eq = (values[None, :] == values[:, None]) & valid[None, :]
  f32 = jnp.float32
  r = lt.sum(1).astype(f32) + f32(0.5) * (eq.sum(1) - 1).astype(f32)
  m = valid.sum().astype(f32)
  return jnp.where(valid, r / jnp.maximum(m - 1, f32(1)), f32(0))


def _masked_max(x, valid):
  return jnp.max(jnp.where(valid, x, jnp.asarray(-jnp.inf, x.dtype)))


def _masked_min(x, valid):
  return jnp.min(jnp.where(valid, x, jnp.asarray(jnp.inf, x.dtype)))


def step_state(scene_mask, ripe, picked, config: StepConfig):
  """``(in_graph, pickable)`` masks of one padded scene in a state (``picked`` (N,) bool)."""
  pickable = scene_mask & ripe & ~picked
  keep = pickable | (scene_mask & ~ripe & config.unripe) | (scene_mask & picked & config.context)
  return keep, pickable


def step_features(boxes, ripe, occlusion, scene_mask, size, picked, last, *,
                  config: StepConfig):
  """Node features ``(N, F)`` of one padded scene in the state ``(picked, last)``.

  Args:
    boxes: ``(N, 4)`` COCO boxes; ripe, scene_mask: ``(N,)`` bool; occlusion: ``(N,)`` int;
    size: ``(2,)`` image width and height.
    picked: ``(N,)`` bool berries already picked.
    last: ``()`` int slot of the last pick, -1 before the first.
    config: the :class:`StepConfig`.

  Returns:
    ``(x, in_graph, pickable)``: ``(N, F)`` float32 features (zeros outside the graph),
    ``(N,)`` bool nodes of the step graph, ``(N,)`` bool pickable nodes.
  """
  from jaxpick import schedule

  boxes = jnp.asarray(boxes, jnp.float32)
  keep, pick = step_state(scene_mask, ripe, picked, config)
  w_img, h_img = size[0], size[1]
  diag = jnp.sqrt(w_img * w_img + h_img * h_img)
  x, y, w, h = boxes[:, 0], boxes[:, 1], boxes[:, 2], boxes[:, 3]
  cx, cy, area = x + w / 2, y + h / 2, w * h
  occ = jnp.asarray(occlusion)
  known = (occ >= 0) & (occ < 4)
  cls = jnp.where(known, jnp.asarray(_CLASS)[jnp.clip(occ, 0, 3)], 0).astype(jnp.float32)
  mf = jnp.maximum(pick.sum(), 1).astype(jnp.float32)
  cols = {}
  for name in config.features:
    if name == "box":
      cols[name] = [x / w_img, y / h_img, w / w_img, h / h_img]
    elif name == "occ_onehot":
      code = jnp.where(known, occ, 4)
      cols[name] = [(code == c).astype(jnp.float32) for c in range(5)]
    elif name == "ripe":
      cols[name] = [ripe.astype(jnp.float32)]
    elif name == "picked":
      cols[name] = [picked.astype(jnp.float32)]
    elif name == "rel_x":
      cols[name] = [(cx - _masked_max(cx, pick)) / w_img, rank01(-cx, pick)]
    elif name == "rel_y":
      cols[name] = [(cy - _masked_max(cy, pick)) / h_img, rank01(-cy, pick)]
    elif name == "rel_area":
      cols[name] = [area / _masked_max(area, pick), rank01(-area, pick)]
    elif name == "rel_class":
      best = _masked_min(cls, pick)
      cols[name] = [(cls - best) / 3.0, (cls == best).astype(jnp.float32)]
    elif name == "centroid":
      mx = jnp.sum(jnp.where(pick, cx, 0)) / mf
      my = jnp.sum(jnp.where(pick, cy, 0)) / mf
      cols[name] = [(cx - mx) / w_img, (cy - my) / h_img]
    elif name == "last":
      has = last >= 0
      lb = boxes[jnp.maximum(last, 0)]
      d = schedule.box_distance(boxes, jnp.broadcast_to(lb, boxes.shape)) / diag
      lcx = lb[0] + lb[2] / 2
      zero = jnp.float32(0)
      cols[name] = [jnp.where(has, d, zero), jnp.where(has, rank01(d, pick), zero),
                    jnp.where(has, (cx - lcx) / w_img, zero),
                    jnp.broadcast_to(has, cx.shape).astype(jnp.float32)]
    elif name == "n_left":
      cols[name] = [jnp.ones(cx.shape, jnp.float32) / mf]
    elif name == "min_dist":
      md = jnp.minimum(schedule.min_distances(boxes, keep) / diag, jnp.float32(1))
      cols[name] = [md, rank01(-md, pick)]
    elif name == "rule":
      best = pick & (cls == _masked_min(cls, pick))
      right = x + w
      cols[name] = [(best & (right == _masked_max(right, best))).astype(jnp.float32)]
    elif name == "minmax_rank":
      r = schedule.min_max_ranks(boxes, pick, occ, keep).astype(jnp.float32)
      cols[name] = [jnp.where(pick, 1 - (r - 1) / mf, jnp.float32(0))]
    elif name == "easiness":
      cols[name] = [schedule.easiness_scores_padded(boxes, occ, keep, diag=diag)]
  feats = jnp.stack([jnp.asarray(c, jnp.float32) for n in config.features for c in cols[n]], 1)
  feats = jnp.where(keep[:, None] & jnp.isfinite(feats), feats, jnp.float32(0))
  return feats, keep, pick


def edge_features(boxes, size, senders, receivers, *, config: StepConfig):
  """``(E, D)`` float32 edge features of the sender -> receiver pairs of one scene."""
  from jaxpick import schedule

  boxes = jnp.asarray(boxes, jnp.float32)
  w_img, h_img = size[0], size[1]
  diag = jnp.sqrt(w_img * w_img + h_img * h_img)
  c = boxes[:, :2] + boxes[:, 2:] / 2
  cols = []
  for name in config.edge_features:
    if name == "dist":
      cols.append(schedule.box_distance(boxes[senders], boxes[receivers]) / diag)
    elif name == "offset":
      cols += [(c[senders, 0] - c[receivers, 0]) / w_img, (c[senders, 1] - c[receivers, 1]) / h_img]
  if not cols:
    return jnp.zeros((senders.shape[0], 1), jnp.float32)
  return jnp.stack(cols, 1).astype(jnp.float32)


def dense_edges(n: int) -> tuple[np.ndarray, np.ndarray]:
  """Senders and receivers of every ordered pair ``i != j`` of ``n`` slots (static)."""
  s, r = np.nonzero(~np.eye(n, dtype=bool))
  return s.astype(np.int32), r.astype(np.int32)


def dense_step_graph(boxes, ripe, occlusion, scene_mask, size, picked, last, *,
                     config: StepConfig) -> jraph.GraphsTuple:
  """The step graph of one padded scene as a one-graph ``GraphsTuple`` over all ``N`` slots
  plus one padding node (jraph's padding graph), so ``n_node = [N, 1]``.

  Slots outside the step graph stay as nodes with ``nodes["mask"] = False``; every edge
  touching them is masked (``edges["mask"]``), so they never change a real node's output.
  This is the form the jitted decoders use (static shapes for every state).
  """
  n = boxes.shape[0]
  x, keep, pick = step_features(boxes, ripe, occlusion, scene_mask, size, picked, last,
                                config=config)
  s, r = dense_edges(n)
  e = edge_features(boxes, size, s, r, config=config)
  emask = keep[s] & keep[r]
  # jraph's padding masks need a padding graph with at least one node: one extra slot.
  pad = lambda a, v: jnp.concatenate([a, jnp.full((1,) + a.shape[1:], v, a.dtype)])
  nodes = {"x": pad(x, 0), "mask": pad(keep, False), "pickable": pad(pick, False),
           "order": jnp.zeros(n + 1, jnp.int32)}
  return jraph.GraphsTuple(nodes=nodes, edges={"e": e, "mask": emask}, senders=jnp.asarray(s),
                           receivers=jnp.asarray(r), globals=None,
                           n_node=jnp.array([n, 1], jnp.int32),
                           n_edge=jnp.array([len(s), 0], jnp.int32))


# ----------------------------------------------------------------------------- teacher forcing

def teacher_states(order_row: np.ndarray, mask_row: np.ndarray, ripe_row: np.ndarray
                   ) -> list[tuple[np.ndarray, int, int]]:
  """The teacher-forcing states of one scene: ``(picked, last, target)`` for each human
  step with at least two pickable berries (``picked`` = the human's first t picks)."""
  ripe = np.flatnonzero(mask_row & ripe_row & (order_row > 0))
  seq = ripe[np.argsort(order_row[ripe], kind="stable")]
  n = len(mask_row)
  out = []
  for t in range(len(seq) - 1):
    picked = np.zeros(n, bool)
    picked[seq[:t]] = True
    out.append((picked, int(seq[t - 1]) if t else -1, int(seq[t])))
  return out


@functools.lru_cache(maxsize=None)
def batched_step_features(config: StepConfig):
  """``jit(vmap(step_features))`` for one config (cached: one compilation per config and
  shape): ``(boxes, ripe, occlusion, mask, size, picked, last)`` with a leading batch axis
  -> ``(x, in_graph, pickable)``."""
  def one(boxes, ripe, occ, mask, size, picked, last):
    return step_features(boxes, ripe, occ, mask, size, picked, last, config=config)
  return jax.jit(jax.vmap(one))


@functools.lru_cache(maxsize=None)
def _batched_dense_edges(config: StepConfig):
  """``jit(vmap)`` of the edge features of every ordered slot pair of a scene (they do not
  depend on the step, so they are computed once per scene)."""
  def one(boxes, size):
    s, r = dense_edges(boxes.shape[0])
    return edge_features(boxes, size, s, r, config=config)
  return jax.jit(jax.vmap(one))


def teacher_forcing_graphs(scenes: Sequence[Scene] | StepScenes, config: StepConfig = StepConfig()
                           ) -> tuple[list[jraph.GraphsTuple], np.ndarray]:
  """One compact ``GraphsTuple`` per teacher-forcing step of every scene.

  Step ``t`` of a scene is the scene minus the human's first ``t`` picks (``t = 0`` is the
  whole scene); its target (``nodes["order"] == 1``) is the human's pick ``t + 1``. Steps
  with a single pickable berry carry no choice and are left out. Node features of all steps
  are computed in one vmapped call of :func:`step_features` (:func:`batched_step_features`),
  edge features once per scene (they do not depend on the step); each graph then keeps only
  its own nodes and the fully connected edges among them.

  Returns:
    ``(graphs, scene_index)``: the graphs and, per graph, the index of its scene.
  """
  arr = scenes if isinstance(scenes, StepScenes) else step_scenes(scenes)
  states, owner = [], []
  for k in range(arr.boxes.shape[0]):
    for picked, last, target in teacher_states(arr.order[k], arr.mask[k], arr.ripe[k]):
      states.append((picked, last, target))
      owner.append(k)
  owner = np.asarray(owner, np.int64)
  if not states:
    return [], owner
  picked = np.stack([s[0] for s in states])
  last = np.asarray([s[1] for s in states], np.int32)
  x, keep, pick = (np.asarray(a) for a in batched_step_features(config)(
      arr.boxes[owner], arr.ripe[owner], arr.occlusion[owner], arr.mask[owner],
      arr.size[owner], picked, last))
  scene_edges = np.asarray(_batched_dense_edges(config)(arr.boxes, arr.size))
  n = arr.boxes.shape[1]
  s_all, r_all = dense_edges(n)
  graphs = []
  for i, (_, _, target) in enumerate(states):
    nodes = np.flatnonzero(keep[i])
    local = np.full(n, -1, np.int64)
    local[nodes] = np.arange(len(nodes))
    em = keep[i][s_all] & keep[i][r_all]
    order = np.zeros(len(nodes), np.int32)
    order[local[target]] = 1
    graphs.append(jraph.GraphsTuple(
        nodes={"x": x[i, nodes], "mask": np.ones(len(nodes), bool),
               "pickable": pick[i, nodes], "order": order},
        edges={"e": scene_edges[owner[i]][em], "mask": np.ones(int(em.sum()), bool)},
        senders=local[s_all[em]].astype(np.int32), receivers=local[r_all[em]].astype(np.int32),
        globals=None, n_node=np.array([len(nodes)], np.int32),
        n_edge=np.array([int(em.sum())], np.int32)))
  return graphs, owner


def max_slots(scenes: Sequence[Scene]) -> int:
  """Slots for :func:`step_scenes` of these scenes: the largest scene rounded up to 8."""
  largest = max((s.n for s in scenes), default=1)
  return max(8, int(math.ceil(largest / 8) * 8))
