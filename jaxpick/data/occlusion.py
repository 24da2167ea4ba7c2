"""The occlusion labelling rule, shared by the synthetic annotator, the simulated camera and
the robot's detections.

A berry is *occluded* when one berry in front covers at least ``berry_occlusion`` of its box,
or leaves in front cover at least ``leaf_occlusion`` of it; it is *occluding* when it covers
that much of a berry behind it. The codes are :data:`jaxpick.data.OCCLUDED` etc.; unripe berries
get :data:`jaxpick.data.UNKNOWN_OCCLUSION`.
"""

from __future__ import annotations

import numpy as np

from jaxpick.data.scene import (NEITHER, OCCLUDED, OCCLUDED_OCCLUDING, OCCLUDING,
                                UNKNOWN_OCCLUSION)

LEAF_OCCLUSION = 0.09   # fraction of a box covered by leaves in front
BERRY_OCCLUSION = 0.45  # fraction of a box covered by one berry in front


def berry_cover(boxes, depth, present=None) -> np.ndarray:
  """``C[i, j]``: fraction of box ``i`` covered by box ``j`` when ``j`` is present and in front.

  Args:
    boxes: ``(n, 4)`` ``[x, y, w, h]``.
    depth: ``(n,)`` distance from the camera; NaN (unknown) is behind everything, so a box of
      unknown depth never covers another.
    present: ``(n,)`` bool (default all): absent boxes cover nothing.

  Returns:
    ``(n, n)`` float64 in [0, 1], 0 on the diagonal.
  """
  b = np.asarray(boxes, np.float64).reshape(-1, 4)
  n = len(b)
  z = np.asarray(depth, np.float64).reshape(n)
  z = np.where(np.isfinite(z), z, np.inf)
  present = np.ones(n, bool) if present is None else np.asarray(present, bool)
  ix = (np.minimum(b[:, None, 0] + b[:, None, 2], b[None, :, 0] + b[None, :, 2])
        - np.maximum(b[:, None, 0], b[None, :, 0]))
  iy = (np.minimum(b[:, None, 1] + b[:, None, 3], b[None, :, 1] + b[None, :, 3])
        - np.maximum(b[:, None, 1], b[None, :, 1]))
  inter = np.clip(ix, 0, None) * np.clip(iy, 0, None)
  frac = inter / np.maximum(b[:, 2] * b[:, 3], 1e-12)[:, None]
  front = z[None, :] < z[:, None]
  return np.where(front & present[None, :] & ~np.eye(n, dtype=bool), frac, 0.0)


def occlusion_codes(cover, leaf=None, ripe=None, *, leaf_occlusion: float = LEAF_OCCLUSION,
                    berry_occlusion: float = BERRY_OCCLUSION) -> np.ndarray:
  """Occlusion codes from :func:`berry_cover` (and the leaf cover of each box).

  Args:
    cover: ``(n, n)`` from :func:`berry_cover`.
    leaf: ``(n,)`` fraction of each box covered by leaves in front (default: no leaves).
    ripe: ``(n,)`` bool; unripe boxes get ``UNKNOWN_OCCLUSION`` (default: all ripe).

  Returns:
    ``(n,)`` int64 codes.
  """
  cover = np.asarray(cover, np.float64)
  n = cover.shape[0]
  leaf = np.zeros(n) if leaf is None else np.asarray(leaf, np.float64)
  occluded = (leaf >= leaf_occlusion) | (cover.max(1, initial=0.0) >= berry_occlusion)
  occluding = (cover >= berry_occlusion).any(0)
  code = np.where(occluded & occluding, OCCLUDED_OCCLUDING,
                  np.where(occluded, OCCLUDED, np.where(occluding, OCCLUDING, NEITHER)))
  if ripe is not None:
    code = np.where(np.asarray(ripe, bool), code, UNKNOWN_OCCLUSION)
  return code.astype(np.int64)
