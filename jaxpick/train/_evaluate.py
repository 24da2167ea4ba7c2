"""Scheduler metrics from node scores, the heuristic baselines, and Pick-One decoding."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from jaxpick.data.scene import Scene
from jaxpick.schedule import heuristic_ranks, order_metrics, order_to_ranks


def ranks_from_scores(scores: Sequence[np.ndarray], scenes: Sequence[Scene]) -> list[np.ndarray]:
  """Per scene (n,) ranks (1 = first) of the ripe berries by decreasing score, 0 unripe.

  Exact score ties (rare with float outputs) fall back to node position, which is random
  because graphs are built from shuffled scenes.
  """
  out = []
  for s, sc in zip(scores, scenes):
    idx = np.flatnonzero(sc.ripe)
    order = idx[np.argsort(-np.asarray(s, np.float64)[idx], kind="stable")]
    out.append(order_to_ranks(order, sc.n))
  return out


def scheduler_metrics(pred_ranks: Sequence[np.ndarray], scenes: Sequence[Scene], *,
                      first_probs: Sequence[np.ndarray] | None = None) -> dict:
  """Metrics of predicted orders against the human orders of ``scenes``.

  ``precision``/``recall`` are those of the first-to-pick classification: with
  ``first_probs`` (the binary head) a ripe berry is predicted first when its probability is
  above 0.5; otherwise the predicted first is the top-ranked berry of each scene (then
  precision = recall = first-pick accuracy).

  Returns:
    ``{"first_pick_accuracy", "precision", "recall", "diagonal", "kendall_tau",
    "correspondence", "n_scenes", "n_berries"}``.
  """
  human = [np.where(sc.ripe, sc.order, 0) for sc in scenes]
  m = order_metrics(list(pred_ranks), human)
  tp = fp = fn = 0
  for k, sc in enumerate(scenes):
    true_first = (human[k] == 1)
    if first_probs is not None:
      pred = (np.asarray(first_probs[k]) > 0.5) & sc.ripe
    else:
      pred = np.asarray(pred_ranks[k]) == 1
    tp += int(np.sum(pred & true_first))
    fp += int(np.sum(pred & ~true_first))
    fn += int(np.sum(~pred & true_first))
  return {
      "first_pick_accuracy": m.first_pick_accuracy,
      "precision": tp / (tp + fp) if tp + fp else 0.0,
      "recall": tp / (tp + fn) if tp + fn else 0.0,
      "diagonal": m.diagonal_fraction,
      "kendall_tau": m.kendall_tau,
      "correspondence": m.correspondence.tolist(),
      "n_scenes": m.n_scenes,
      "n_berries": m.n_berries,
  }


def baseline_metrics(scenes: Sequence[Scene], *, n_shuffles: int = 20, seed: int = 0) -> dict:
  """Min-max, easiness (geometric tie-break, and mean/sd over random tie-breaks) and random.

  Uses :func:`jaxpick.schedule.heuristic_ranks`; nothing depends on node order.
  """
  scenes = list(scenes)
  out = {}
  for method in ("min_max", "easiness"):
    out[method] = scheduler_metrics(heuristic_ranks(scenes, method), scenes)
  for method in ("min_max", "easiness", "random"):
    runs = heuristic_ranks(scenes, method, n_shuffles=n_shuffles, seed=seed)
    ms = [scheduler_metrics(r, scenes) for r in runs]
    d = {}
    for name in ("first_pick_accuracy", "precision", "recall", "diagonal", "kendall_tau"):
      v = np.array([m[name] for m in ms])
      d[name] = float(v.mean())
      d[name + "_sd"] = float(v.std(ddof=1)) if len(v) > 1 else 0.0
    d["correspondence"] = np.mean([m["correspondence"] for m in ms], 0).tolist()
    out[f"{method}_shuffled"] = d
  return out
