"""One-line scheduling rules: strong, leak-free baselines for any learned scheduler.

Each rule sorts the ripe berries by a key of their boxes and occlusion labels (most
significant first). Ties never look at list position: with ``key=None`` the heuristics'
geometric tie-break applies, with a PRNG key a uniformly random choice among tied berries
(:func:`jaxpick.schedule.box_uniforms`), as for min-max and easiness.

Rules (:data:`RULES`):

- ``rightmost``: largest right edge ``x + w`` first (people pick from right to left: 58 % of
  consecutive human picks in the real data move leftwards);
- ``class_rightmost``: best occlusion class first (neither > occluding > occluded/occluding >
  occluded), then the rightmost;
- ``largest``: largest box area first;
- ``lowest``: lowest in the image first (largest bottom edge ``y + h``);
- ``centre``: closest box centre to the image centre first.
"""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp
import numpy as np

from jaxpick.data.scene import Scene
from jaxpick.schedule.heuristics import (_GROUP, _default_mask, _padded_inputs, _ranks,
                                         ranks_to_order)
from jaxpick.types import Array, ArrayLike, PRNGKey

RULES = ("rightmost", "class_rightmost", "largest", "lowest", "centre")


def occlusion_class(occlusion: ArrayLike) -> Array:
  """Occlusion class, best first: 0 neither, 1 occluding, 2 occluded/occluding, 3 occluded
  (unknown codes count as neither, as in min-max)."""
  occlusion = jnp.asarray(occlusion)
  table = jnp.array([_GROUP[c] for c in range(4)], jnp.int32)
  return jnp.where((occlusion >= 0) & (occlusion < 4), table[jnp.clip(occlusion, 0, 3)], 0)


def rule_ranks(boxes: ArrayLike, ripe: ArrayLike, occlusion: ArrayLike,
               mask: ArrayLike | None = None, *, rule: str,
               size: ArrayLike = (1280.0, 720.0), key: PRNGKey | None = None) -> Array:
  """Ranks of the ripe berries of one padded scene under ``rule`` (jit / vmap-able).

  Args:
    boxes: ``(N, 4)`` COCO boxes; ripe: ``(N,)`` bool; occlusion: ``(N,)`` int codes;
    mask: ``(N,)`` valid entries (default all).
    rule: one of :data:`RULES` (static).
    size: image width and height (``centre`` only).
    key: optional PRNG key for random tie-breaks.

  Returns:
    ``(N,)`` int32 ranks, 1..n_ripe for valid ripe berries, 0 elsewhere.

  Example:
    >>> import numpy as np
    >>> boxes = np.array([[0, 0, 10, 10], [50, 0, 10, 10], [20, 0, 10, 10]], np.float32)
    >>> rule_ranks(boxes, np.ones(3, bool), np.array([3, 0, 3]), rule="class_rightmost").tolist()
    [2, 3, 1]
  """
  if rule not in RULES:
    raise ValueError(f"unknown rule {rule!r}; known: {RULES}")
  boxes = jnp.asarray(boxes, jnp.float32)
  mask = _default_mask(boxes, mask)
  ripe = jnp.asarray(ripe, bool) & mask
  x, y, w, h = boxes[:, 0], boxes[:, 1], boxes[:, 2], boxes[:, 3]
  if rule == "rightmost":
    primary = [-(x + w)]
  elif rule == "class_rightmost":
    primary = [occlusion_class(occlusion), -(x + w)]
  elif rule == "largest":
    primary = [-(w * h)]
  elif rule == "lowest":
    primary = [-(y + h)]
  else:
    size = jnp.asarray(size, jnp.float32)
    primary = [jnp.hypot(x + w / 2 - size[0] / 2, y + h / 2 - size[1] / 2)]
  return _ranks(primary, boxes, ripe, key)


@functools.partial(jax.jit, static_argnames=("rule",))
def _scene_rule(boxes, ripe, occ, mask, size, key, rule):
  return rule_ranks(boxes, ripe, occ, mask, rule=rule, size=size, key=key)


def nearest_order(scene: Scene) -> np.ndarray:
  """The depth rule: the ripe berries by increasing observed depth (``Scene.depth``; ties: x,
  then y of the box), first pick first.

  Raises:
    ValueError: the scene carries no depth.
  """
  if scene.depth is None:
    raise ValueError(f"nearest_order: scene {scene.file_name!r} carries no depth")
  r = np.flatnonzero(scene.ripe)
  b = np.asarray(scene.boxes)[r]
  return r[np.lexsort((b[:, 1], b[:, 0], np.asarray(scene.depth)[r]))]


def leftmost_order(scene: Scene) -> np.ndarray:
  """The source's "leftest" first pick as an order: the ripe berries by increasing left box
  edge ``x`` (ties: top edge ``y``, then listing), first pick first. Not one of
  :data:`RULES` (the leak-free rules fitted to the human orders): the mirror of
  ``rightmost`` for the source's policy comparison."""
  r = np.flatnonzero(scene.ripe)
  b = np.asarray(scene.boxes)[r]
  return r[np.lexsort((b[:, 1], b[:, 0]))].astype(np.int64)


def rule_order(scene: Scene, rule: str, *, key: PRNGKey | None = None) -> np.ndarray:
  """Order of one scene under ``rule``: indices of its ripe berries, first pick first."""
  if rule not in RULES:
    raise ValueError(f"unknown rule {rule!r}; known: {RULES}")
  if scene.n == 0:
    return np.zeros(0, np.int64)
  boxes, ripe, occ, mask = _padded_inputs(scene)
  size = np.array([scene.width, scene.height], np.float32)
  ranks = np.asarray(_scene_rule(boxes, ripe, occ, mask, size, key, rule))
  return ranks_to_order(ranks[:scene.n])
