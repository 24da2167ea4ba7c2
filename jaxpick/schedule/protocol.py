"""The evaluation protocol of every scheduler figure: grouped folds, mean +- standard error.

- :func:`grouped_folds`: K folds over scenes such that a group of near-duplicate scenes
  (:func:`jaxpick.data.near_duplicate_groups`) never spans two folds.
- :func:`scene_scores` / :func:`summarize`: per-scene first pick, position matches and
  Kendall tau, and their means over scenes with standard errors. First-pick accuracy and tau
  are means of per-scene values (SE = sd / sqrt(S)); the diagonal fraction is a ratio of sums
  over scenes (matched berries / ranked berries), whose SE is the ratio estimator's
  (delta method): ``sqrt(sum((a_s - D m_s)^2) / (S (S - 1))) / mean(m)``.
- :data:`BASELINES` / :func:`baseline_ranks`: the rules, min-max (with and without the unripe
  detections), easiness and a random order, each leak-free.
"""

from __future__ import annotations

from collections.abc import Sequence

import jax
import numpy as np

from jaxpick.data.scene import Scene
from jaxpick.schedule.heuristics import easiness_order, min_max_order, order_to_ranks
from jaxpick.schedule.metrics import order_metrics
from jaxpick.schedule.rules import RULES, rule_order
from jaxpick.stats import mean_se

BASELINES = (*RULES, "min_max", "min_max_ripe_only", "easiness", "random")
"""Baseline schedulers reported beside every learned scheduler (see :func:`baseline_ranks`)."""


def grouped_folds(groups: Sequence[int], k: int = 10, *, seed: int = 0) -> np.ndarray:
  """Fold index in ``0..k-1`` of every scene; all scenes of a group share a fold.

  Groups are shuffled with ``seed``, then assigned largest first to the fold that holds the
  fewest scenes so far, so folds differ in size by at most the largest group.

  Args:
    groups: ``(S,)`` group id of every scene.
    k: number of folds (``2 <= k <= number of groups``).
    seed: shuffle seed.

  Raises:
    ValueError: ``k`` out of range.
  """
  groups = np.asarray(groups)
  ids, inverse, counts = np.unique(groups, return_inverse=True, return_counts=True)
  if not 2 <= k <= len(ids):
    raise ValueError(f"k must be in [2, {len(ids)}] (the number of groups), got {k}")
  rng = np.random.default_rng(seed)
  perm = rng.permutation(len(ids))
  perm = perm[np.argsort(-counts[perm], kind="stable")]
  load = np.zeros(k, np.int64)
  fold_of = np.zeros(len(ids), np.int64)
  for g in perm:
    f = int(np.argmin(load))
    fold_of[g] = f
    load[f] += counts[g]
  return fold_of[inverse]


def scene_scores(pred_ranks: Sequence, human_ranks: Sequence) -> dict[str, np.ndarray]:
  """Per-scene agreement with the human order.

  Returns:
    ``first`` (S,) 1.0 where the predicted first is the human first; ``same`` (S,) berries at
    the human's position; ``ranked`` (S,) ranked berries; ``tau`` (S,) Kendall tau (NaN with
    fewer than two ranked berries). Checks as :func:`jaxpick.schedule.order_metrics`.
  """
  m = order_metrics(pred_ranks, human_ranks)
  first, same, ranked = [], [], []
  for p, h in zip(pred_ranks, human_ranks):
    p, h = np.asarray(p), np.asarray(h)
    r = h > 0
    if not r.any():
      continue
    first.append(float(p[h == 1][0] == 1))
    same.append(int(np.sum(r & (p == h))))
    ranked.append(int(r.sum()))
  return {"first": np.asarray(first), "same": np.asarray(same, np.float64),
          "ranked": np.asarray(ranked, np.float64), "tau": m.kendall_tau_per_scene}


def summarize(scores: dict[str, np.ndarray]) -> dict[str, float]:
  """Means over scenes and standard errors of :func:`scene_scores` output.

  Returns:
    ``{"first_pick", "first_pick_se", "diagonal", "diagonal_se", "kendall_tau",
    "kendall_tau_se", "n_scenes"}``.
  """
  fp, fp_se = mean_se(scores["first"])
  tau, tau_se = mean_se(scores["tau"])
  a, m = scores["same"], scores["ranked"]
  s = len(m)
  d = float(a.sum() / m.sum()) if s else float("nan")
  d_se = (float(np.sqrt(np.sum((a - d * m) ** 2) / (s * (s - 1))) / m.mean())
          if s > 1 else float("nan"))
  return {"first_pick": fp, "first_pick_se": fp_se, "diagonal": d, "diagonal_se": d_se,
          "kendall_tau": tau, "kendall_tau_se": tau_se, "n_scenes": s}


def evaluate_ranks(pred_ranks: Sequence, scenes: Sequence[Scene],
                   subset: np.ndarray | None = None) -> dict[str, float]:
  """:func:`summarize` of predicted ranks against the scenes' human orders (optionally only
  the scenes where the bool mask ``subset`` is True, e.g. the clean ones)."""
  idx = range(len(scenes)) if subset is None else np.flatnonzero(subset)
  return summarize(scene_scores([pred_ranks[i] for i in idx], [scenes[i].order for i in idx]))


def baseline_ranks(scenes: Sequence[Scene], method: str, *, seed: int = 0) -> list[np.ndarray]:
  """Ranks of every scene under a baseline of :data:`BASELINES`.

  Ties are broken at random (one draw per scene, keys ``split(key(seed), S)``), never by
  list position. ``min_max_ripe_only`` runs min-max on the ripe berries alone (the unripe
  detections ignored); ``random`` is one uniformly random order per scene.
  """
  if method not in BASELINES:
    raise ValueError(f"unknown baseline {method!r}; known: {BASELINES}")
  from jaxpick.schedule.heuristics import random_ranks, _padded_inputs

  keys = jax.random.split(jax.random.key(seed), max(len(scenes), 1))
  out = []
  for s, key in zip(scenes, keys):
    if method in RULES:
      o = rule_order(s, method, key=key)
    elif method == "min_max":
      o = min_max_order(s, key=key)
    elif method == "min_max_ripe_only":
      idx = np.flatnonzero(s.ripe)
      o = idx[min_max_order(s.subset(s.ripe), key=key)]
    elif method == "easiness":
      o = easiness_order(s, key=key)
    else:
      boxes, ripe, _, mask = _padded_inputs(s)
      out.append(np.asarray(random_ranks(boxes, ripe, mask, key=key))[:s.n].astype(np.int64))
      continue
    out.append(order_to_ranks(o, s.n))
  return out
