"""Grouping demonstrations by target, and the conditioning constants shared by the planners.

These are the names that both the ProMP report (:mod:`jaxpick.reports.promp`) and the reach
planner (:mod:`jaxpick.pipeline`) need; they live here, below both.
"""

from __future__ import annotations

import numpy as np

DEFAULT_COND_NOISE = 1e-6  # rad^2: via-point variance used when conditioning on a start or goal
START_MARGIN = 2e-3  # rad: a conditioned start is kept this far inside the joint limits


def group_demos(cluster_id: np.ndarray, target_id: np.ndarray):
  """Groups demonstrations by target ``(cluster_id, target_id)`` on the host.

  Returns:
    ``(index (G, N_max) int, mask (G, N_max) bool, keys [(cluster, target)] * G)``; padded
    slots point at demo 0 and are masked out.
  """
  pairs = np.stack([np.asarray(cluster_id), np.asarray(target_id)], 1)
  keys, inv = np.unique(pairs, axis=0, return_inverse=True)
  inv = inv.reshape(-1)
  counts = np.bincount(inv, minlength=len(keys))
  n_max = int(counts.max())
  index = np.zeros((len(keys), n_max), np.int64)
  mask = np.zeros((len(keys), n_max), bool)
  fill = np.zeros(len(keys), np.int64)
  for i, g in enumerate(inv):
    index[g, fill[g]] = i
    mask[g, fill[g]] = True
    fill[g] += 1
  return index, mask, [tuple(int(v) for v in k) for k in keys]
