"""Padding scenes to a static size, for the vectorised (jit / vmap) heuristics and models."""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from jaxpick.data.scene import UNKNOWN_OCCLUSION, Scene


class PaddedScenes(NamedTuple):
  """A batch of ``S`` scenes padded to ``N`` berries (NumPy arrays; pass them to jitted code).

  Attributes:
    boxes: ``(S, N, 4)`` float32 COCO boxes (zeros in padding).
    ripe: ``(S, N)`` bool (False in padding).
    occlusion: ``(S, N)`` int32 (-1 in padding and for unripe berries).
    order: ``(S, N)`` int32 human ranks, 1 = first, 0 = none / padding.
    mask: ``(S, N)`` bool, True for real berries.
    diag: ``(S,)`` float32 image diagonals.
  """
  boxes: np.ndarray
  ripe: np.ndarray
  occlusion: np.ndarray
  order: np.ndarray
  mask: np.ndarray
  diag: np.ndarray


def pad_scenes(scenes, n_max: int | None = None, *, multiple: int = 8) -> PaddedScenes:
  """Pads scenes to ``n_max`` berries (default: the largest, rounded up to ``multiple``).

  Berries keep their positions (entry ``i`` of scene ``s`` is ``scenes[s].boxes[i]``).

  Raises:
    ValueError: if a scene has more than ``n_max`` berries.
  """
  scenes = list(scenes)
  largest = max((s.n for s in scenes), default=0)
  if n_max is None:
    n_max = max(multiple, -(-largest // multiple) * multiple)
  if largest > n_max:
    raise ValueError(f"a scene has {largest} berries, more than n_max={n_max}")
  s_count = len(scenes)
  boxes = np.zeros((s_count, n_max, 4), np.float32)
  ripe = np.zeros((s_count, n_max), bool)
  occ = np.full((s_count, n_max), UNKNOWN_OCCLUSION, np.int32)
  order = np.zeros((s_count, n_max), np.int32)
  mask = np.zeros((s_count, n_max), bool)
  diag = np.zeros(s_count, np.float32)
  for k, s in enumerate(scenes):
    n = s.n
    boxes[k, :n] = s.boxes
    ripe[k, :n] = s.ripe
    occ[k, :n] = s.occlusion
    order[k, :n] = s.order
    mask[k, :n] = True
    diag[k] = math.hypot(s.width, s.height)
  return PaddedScenes(boxes, ripe, occ, order, mask, diag)


def unpad_ranks(ranks, scenes) -> list[np.ndarray]:
  """Splits ``(S, N)`` padded ranks into per-scene ``(n_s,)`` int64 arrays."""
  ranks = np.asarray(ranks)
  return [ranks[k, :s.n].astype(np.int64) for k, s in enumerate(scenes)]
