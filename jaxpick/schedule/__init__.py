"""Heuristic schedulers (min-max, easiness) and order metrics.

Public API::

  box_distance(a, b), pairwise_box_distance(boxes), overlap_fraction(a, b),
  pairwise_overlap_fraction(boxes), intersection_area(a, b), box_centres(boxes)
  min_max_order(scene, *, key=None), easiness_order(scene, *, key=None), easiness_scores(scene)
  easiness_source_order(scene, *, key=None)   # the source's unclipped easiness
  min_max_ranks(boxes, ripe, occlusion, mask, *, key=None)        # padded, jit / vmap
  easiness_ranks(boxes, ripe, occlusion, mask, *, diag, key=None) # padded, jit / vmap
  easiness_scores_padded(...), occlusion_scores(...), min_distances(boxes, mask)
  order_metrics(pred_ranks, human_ranks) -> OrderMetrics; order_metrics_padded(pred, human) (jnp)
  order_to_ranks(order, n), ranks_to_order(ranks)
  rule_ranks(boxes, ripe, occlusion, mask, *, rule, size, key), rule_order(scene, rule), RULES
  grouped_folds(groups, k, seed), scene_scores, summarize, evaluate_ranks
  baseline_ranks(scenes, method, seed), BASELINES (rules, min-max +- unripe, easiness, random)
  heuristic_ranks(scenes, method, *, n_shuffles, seed)  # host lists of scenes, batched
  (the heuristic report: jaxpick.reports.schedule.heuristic_report)
"""

from jaxpick.schedule.distance import (
    box_centres, box_distance, intersection_area, overlap_fraction, pairwise_box_distance,
    pairwise_overlap_fraction)
from jaxpick.schedule.heuristics import (
    BERRY_SCORE, DEFAULT_DIAG, LEAF_SCORE, easiness_order, easiness_source_order, easiness_ranks,
    easiness_scores,
    easiness_scores_padded, min_distances, min_max_order, min_max_ranks, occlusion_scores,
    order_to_ranks, random_ranks, ranks_to_order, box_uniforms, HEURISTIC_METHODS,
    heuristic_ranks)
from jaxpick.schedule.rules import (RULES, leftmost_order, nearest_order, occlusion_class,
                                    rule_order, rule_ranks)
from jaxpick.schedule.protocol import (BASELINES, baseline_ranks, evaluate_ranks, grouped_folds,
                                       scene_scores, summarize)
from jaxpick.schedule.metrics import OrderMetrics, kendall_tau, order_metrics, order_metrics_padded

__all__ = [
    "box_centres", "box_distance", "intersection_area", "overlap_fraction",
    "pairwise_box_distance", "pairwise_overlap_fraction",
    "min_distances", "occlusion_scores", "easiness_scores_padded", "easiness_scores",
    "min_max_ranks", "easiness_ranks", "random_ranks", "box_uniforms", "min_max_order",
    "easiness_order",
    "easiness_source_order",
    "order_to_ranks", "ranks_to_order", "order_metrics", "OrderMetrics", "order_metrics_padded",
    "kendall_tau",
    "DEFAULT_DIAG", "LEAF_SCORE", "BERRY_SCORE",
    "RULES", "occlusion_class", "rule_order", "rule_ranks", "nearest_order", "leftmost_order",
    "BASELINES", "baseline_ranks", "evaluate_ranks", "grouped_folds",
    "scene_scores", "summarize", "HEURISTIC_METHODS", "heuristic_ranks",
]
