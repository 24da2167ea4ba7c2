"""A sequential gradient-boosted next-pick ranker (LightGBM ``lambdarank``): the baseline a
user would pick instead of a GNN.

Same process as the sequential GAT: one ranking query per teacher-forcing step (the berries
left after the human's first t picks, features recomputed on that set by
:func:`jaxpick.graphs.step_features`), greedy decoding. Optional: needs ``lightgbm``
(``pip install jaxpick[baselines]``); everything else in jaxpick runs without it.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

import numpy as np

from jaxpick.data import Scene
from jaxpick.graphs import (StepConfig, StepScenes, batched_step_features, step_scenes,
                            teacher_states)


@dataclasses.dataclass(frozen=True)
class RankerConfig:
  """LightGBM settings of the ranker (defaults fixed before any evaluation on val)."""
  num_boost_round: int = 200
  learning_rate: float = 0.05
  num_leaves: int = 15
  min_data_in_leaf: int = 20
  seed: int = 0
  num_threads: int = 1


def lightgbm_available() -> bool:
  try:
    import lightgbm  # noqa: F401  (availability check only)
  except ImportError:
    return False
  return True


def _lgb():
  try:
    import lightgbm
  except ImportError as e:
    raise ImportError("the gradient-boosted ranker needs lightgbm: "
                      "pip install 'jaxpick[baselines]'") from e
  return lightgbm


def _as_arrays(scenes) -> StepScenes:
  return scenes if isinstance(scenes, StepScenes) else step_scenes(scenes)


def fit_ranker(scenes: Sequence[Scene] | StepScenes, step_config: StepConfig = StepConfig(),
               config: RankerConfig = RankerConfig()):
  """Fits the ranker on every teacher-forcing step of the scenes' human orders.

  Returns:
    a ``lightgbm.Booster``.
  """
  lgb = _lgb()
  arr = _as_arrays(scenes)
  rows = [(k, p, last, target) for k in range(arr.boxes.shape[0])
          for p, last, target in teacher_states(arr.order[k], arr.mask[k], arr.ripe[k])]
  if not rows:
    raise ValueError("fit_ranker: no scene has two or more ordered ripe berries")
  k = np.array([r[0] for r in rows])
  x, _, pick = (np.asarray(a) for a in batched_step_features(step_config)(
      arr.boxes[k], arr.ripe[k], arr.occlusion[k], arr.mask[k], arr.size[k],
      np.stack([r[1] for r in rows]), np.array([r[2] for r in rows], np.int32)))
  feats, labels, sizes = [], [], []
  for i, r in enumerate(rows):
    idx = np.flatnonzero(pick[i])
    feats.append(x[i, idx])
    labels.append((idx == r[3]).astype(np.int32))
    sizes.append(len(idx))
  data = lgb.Dataset(np.concatenate(feats), np.concatenate(labels), group=sizes)
  params = dict(objective="lambdarank", learning_rate=config.learning_rate,
                num_leaves=config.num_leaves, min_data_in_leaf=config.min_data_in_leaf,
                seed=config.seed, deterministic=True, num_threads=config.num_threads,
                verbose=-1)
  return lgb.train(params, data, num_boost_round=config.num_boost_round)


def ranker_ranks(booster, scenes: Sequence[Scene] | StepScenes,
                 step_config: StepConfig = StepConfig()) -> list[np.ndarray]:
  """Greedy orders of the ranker: at each step the highest-scored pickable berry (all scenes
  advance together: one feature call and one prediction per step)."""
  arr = _as_arrays(scenes)
  s_count, n = arr.mask.shape
  picked = np.zeros((s_count, n), bool)
  last = np.full(s_count, -1, np.int32)
  ranks = np.zeros((s_count, n), np.int64)
  fn = batched_step_features(step_config)
  for t in range(int((arr.mask & arr.ripe).sum(1).max(initial=0))):
    x, _, pick = (np.asarray(a) for a in fn(arr.boxes, arr.ripe, arr.occlusion, arr.mask,
                                            arr.size, picked, last))
    if not pick.any():
      break
    score = booster.predict(x.reshape(s_count * n, -1)).reshape(s_count, n)
    score = np.where(pick, score, -np.inf)
    i = np.argmax(score, 1)
    has = pick.any(1)
    rows = np.flatnonzero(has)
    picked[rows, i[rows]] = True
    ranks[rows, i[rows]] = t + 1
    last = np.where(has, i, last).astype(np.int32)
  counts = arr.mask.sum(1)
  return [ranks[s, :counts[s]] for s in range(s_count)]
