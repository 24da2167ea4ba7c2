"""Near-duplicate scenes: consecutive frames of one cluster, annotated twice.

The source data holds many pairs of scenes whose ripe boxes match one-to-one within a few
tens of pixels (often adjacent file numbers). A model evaluated on a scene whose twin it was
trained on scores by recall. Every scheduler figure of jaxpick therefore keeps twins together
(:func:`near_duplicate_groups` for grouped cross-validation) or reports the "clean" scenes of
an evaluation file that have no twin in the training scenes (:func:`has_twin`).

Two scenes are twins when they have the same number of ripe berries and the one-to-one
matching of their ripe box centres that minimises the total distance
(``scipy.optimize.linear_sum_assignment``) has its largest centre offset below
``threshold`` pixels. Groups are the connected components of the twin relation.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import scipy.optimize

from jaxpick.data.scene import Scene

DUPLICATE_PX = 40.0
"""Default largest centre offset (pixels) of two matched ripe boxes of twin scenes."""


def _ripe_centres(scene: Scene) -> np.ndarray:
  b = scene.boxes[scene.ripe]
  return b[:, :2] + b[:, 2:] / 2


def _check_threshold(threshold: float) -> float:
  threshold = float(threshold)
  if not np.isfinite(threshold) or threshold < 0:
    raise ValueError(f"duplicate threshold must be a finite number >= 0 px, got {threshold}")
  return threshold


def are_twins(a: Scene, b: Scene, threshold: float = DUPLICATE_PX) -> bool:
  """True when ``a`` and ``b`` have equally many ripe berries whose centres match one-to-one
  with every matched offset below ``threshold`` pixels (scenes without ripe berries are
  never twins)."""
  threshold = _check_threshold(threshold)
  return _twins(_ripe_centres(a), _ripe_centres(b), threshold)


def _twins(ca: np.ndarray, cb: np.ndarray, threshold: float) -> bool:
  if len(ca) != len(cb) or len(ca) == 0:
    return False
  d = np.linalg.norm(ca[:, None] - cb[None], axis=-1)
  if d.min(1).max() >= threshold:   # quick reject: some berry has no partner close enough
    return False
  r, c = scipy.optimize.linear_sum_assignment(d)
  return bool(d[r, c].max() < threshold)


def twin_pairs(scenes: Sequence[Scene], others: Sequence[Scene] | None = None,
               threshold: float = DUPLICATE_PX) -> list[tuple[int, int]]:
  """Index pairs ``(i, j)`` of twins: within ``scenes`` (``i < j``) when ``others`` is None,
  else between ``scenes[i]`` and ``others[j]``."""
  threshold = _check_threshold(threshold)
  ca = [_ripe_centres(s) for s in scenes]
  cb = ca if others is None else [_ripe_centres(s) for s in others]
  by_count: dict[int, list[int]] = {}
  for j, c in enumerate(cb):
    by_count.setdefault(len(c), []).append(j)
  pairs = []
  for i, c in enumerate(ca):
    for j in by_count.get(len(c), ()):
      if (others is None and j <= i):
        continue
      if _twins(c, cb[j], threshold):
        pairs.append((i, j))
  return pairs


def near_duplicate_groups(scenes: Sequence[Scene], threshold: float = DUPLICATE_PX) -> np.ndarray:
  """Group id of every scene: the connected components of the twin relation.

  Returns:
    ``(S,)`` int64 ids in ``0..G-1``, numbered by each group's first scene (a scene without
    a twin is a group of its own).

  Example:
    >>> groups = near_duplicate_groups(scenes)       # doctest: +SKIP
    >>> folds = jaxpick.schedule.grouped_folds(groups, 10, seed=0)   # doctest: +SKIP
  """
  n = len(scenes)
  parent = np.arange(n)

  def find(a):
    while parent[a] != a:
      parent[a] = parent[parent[a]]
      a = parent[a]
    return a

  for i, j in twin_pairs(scenes, threshold=threshold):
    ri, rj = find(i), find(j)
    if ri != rj:
      parent[max(ri, rj)] = min(ri, rj)
  roots = np.array([find(i) for i in range(n)], np.int64)
  _, ids = np.unique(roots, return_inverse=True)
  return ids.astype(np.int64)


def has_twin(scenes: Sequence[Scene], reference: Sequence[Scene],
             threshold: float = DUPLICATE_PX) -> np.ndarray:
  """``(S,)`` bool: True where ``scenes[i]`` has a twin among ``reference`` (the training
  scenes). ``~has_twin(...)`` selects the *clean* evaluation scenes."""
  out = np.zeros(len(scenes), bool)
  for i, _ in twin_pairs(scenes, reference, threshold):
    out[i] = True
  return out
