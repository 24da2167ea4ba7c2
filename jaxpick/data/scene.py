"""The ``Scene`` record: one image of a strawberry cluster with its detected berries."""

from __future__ import annotations

import dataclasses

import numpy as np

OCCLUSION_NAMES = ("occluded", "occluding", "occluded/occluding", "neither")
OCCLUDED, OCCLUDING, OCCLUDED_OCCLUDING, NEITHER = 0, 1, 2, 3
UNKNOWN_OCCLUSION = -1


class DatasetError(ValueError):
  """Bad input data; the message names the file and the item."""


MAX_IMAGE_SIDE = 1 << 16
"""The largest image width or height (px) a scene may have (65536)."""


def _array(value, dtype, where: str, name: str) -> np.ndarray:
  try:
    a = np.asarray(value) if dtype is None else np.asarray(value, dtype)
  except (TypeError, ValueError) as e:
    raise DatasetError(f"{where}: {name} must be an array of numbers ({e})") from None
  if a.dtype.kind in "OUSV":
    raise DatasetError(f"{where}: {name} must be an array of numbers, got dtype {a.dtype}")
  return a


def _integers(value, where: str, name: str) -> np.ndarray:
  a = _array(value, None, where, name)
  if a.dtype == bool or not (np.issubdtype(a.dtype, np.integer)
                             or (np.isfinite(a).all() and (a == np.round(a)).all())):
    raise DatasetError(f"{where}: {name} must be integers, got {a.tolist()!r:.80}")
  return a.astype(np.int64)


def _shaped(a: np.ndarray, n: int, where: str, name: str) -> np.ndarray:
  if a.size != n or a.ndim > 1:
    raise DatasetError(f"{where}: {name} must have one value per box ({n}), got shape "
                       f"{a.shape}")
  return a.reshape(n)


@dataclasses.dataclass(frozen=True, eq=False)
class Scene:
  """One image of a cluster: berries (ripe and unripe) with boxes and labels.

  Attributes:
    file_name: image file name as in the annotation file.
    width, height: image size in pixels.
    boxes: (n, 4) float64, COCO ``[x, y, w, h]`` in pixels, (x, y) the top-left corner, y down.
    ripe: (n,) bool.
    occlusion: (n,) int: 0 occluded, 1 occluding, 2 occluded/occluding, 3 neither,
      -1 unknown (unripe berries).
    order: (n,) int: the human picking order, 1 = first, 0 = none (unripe or unlabelled).
    image_path: where the pixels are, if known.
    image_id: the id in the source file, if any.
    ann_ids: (n,) int annotation ids in the source file (-1 for berries without one).
    depth: (n,) float64 distance of each berry's centre from the camera along its axis, m,
      where a depth camera measured it (the simulated observations of
      :func:`jaxpick.pipeline.observe`); None for the annotated images.
  """
  file_name: str
  width: int
  height: int
  boxes: np.ndarray
  ripe: np.ndarray
  occlusion: np.ndarray
  order: np.ndarray
  image_path: str | None = None
  image_id: int | None = None
  ann_ids: np.ndarray | None = None
  depth: np.ndarray | None = None

  def __post_init__(self):
    where = f"scene {self.file_name!r}"
    if not isinstance(self.file_name, str) or not self.file_name:
      raise DatasetError(f"{where}: file_name must be a non-empty string")
    for name in ("width", "height"):
      v = getattr(self, name)
      if (isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating))
          or not np.isfinite(v) or v != int(v) or not 0 < v <= MAX_IMAGE_SIDE):
        raise DatasetError(f"{where}: {name} must be a whole number of pixels in "
                           f"[1, {MAX_IMAGE_SIDE}], got {v!r}")
      object.__setattr__(self, name, int(v))
    boxes = _array(self.boxes, np.float64, where, "boxes")
    if boxes.size == 0:
      boxes = boxes.reshape(0, 4)
    if boxes.ndim != 2 or boxes.shape[1] != 4:
      raise DatasetError(f"{where}: boxes must have shape (n, 4) [x, y, w, h], got "
                         f"{boxes.shape}")
    n = len(boxes)
    bad = ~np.isfinite(boxes).all(1)
    if bad.any():
      raise DatasetError(f"{where}: box {int(np.argmax(bad))} has non-finite values "
                         f"{boxes[bad][0].tolist()}")
    bad = (boxes[:, 2] <= 0) | (boxes[:, 3] <= 0)
    if bad.any():
      raise DatasetError(f"{where}: box {int(np.argmax(bad))} must have positive width and "
                         f"height, got {boxes[bad][0].tolist()}")
    big = np.abs(boxes).max(1) > 4 * MAX_IMAGE_SIDE
    if big.any():
      raise DatasetError(f"{where}: box {int(np.argmax(big))} lies far outside any image, "
                         f"got {boxes[big][0].tolist()}")
    object.__setattr__(self, "boxes", boxes)
    ripe = _array(self.ripe, None, where, "ripe")
    if ripe.size and ripe.dtype != bool and not (np.issubdtype(ripe.dtype, np.integer)
                                   and np.isin(ripe, (0, 1)).all()):
      raise DatasetError(f"{where}: ripe must be booleans, got dtype {ripe.dtype}")
    object.__setattr__(self, "ripe", _shaped(ripe.astype(bool), n, where, "ripe"))
    occ = _shaped(_integers(self.occlusion, where, "occlusion"), n, where, "occlusion")
    if not np.isin(occ, (UNKNOWN_OCCLUSION, *range(len(OCCLUSION_NAMES)))).all():
      raise DatasetError(f"{where}: occlusion codes must be -1..{len(OCCLUSION_NAMES) - 1}, "
                         f"got {sorted(set(occ.tolist()))}")
    object.__setattr__(self, "occlusion", occ)
    order = _shaped(_integers(self.order, where, "order"), n, where, "order")
    if (order < 0).any():
      raise DatasetError(f"{where}: order labels must be >= 0 (0 = none), got {order.tolist()}")
    object.__setattr__(self, "order", order)
    ids = (np.full(n, -1, np.int64) if self.ann_ids is None
           else _integers(self.ann_ids, where, "ann_ids"))
    object.__setattr__(self, "ann_ids", _shaped(ids, n, where, "ann_ids"))
    if self.depth is not None:
      depth = np.asarray(self.depth, np.float64)
      object.__setattr__(self, "depth", _shaped(depth, n, where, "depth"))

  @property
  def n(self) -> int:
    """Number of berries (ripe and unripe)."""
    return len(self.boxes)

  @property
  def n_ripe(self) -> int:
    return int(self.ripe.sum())

  @property
  def has_order(self) -> bool:
    """True when every ripe berry carries a human order label."""
    return bool(self.n_ripe) and bool(np.all(self.order[self.ripe] > 0))

  def permute(self, perm) -> "Scene":
    """Returns the same scene with its berries listed in ``perm`` order."""
    perm = np.asarray(perm)
    return dataclasses.replace(
        self, boxes=self.boxes[perm], ripe=self.ripe[perm], occlusion=self.occlusion[perm],
        order=self.order[perm], ann_ids=self.ann_ids[perm],
        depth=None if self.depth is None else self.depth[perm])

  def subset(self, keep) -> "Scene":
    """Returns the scene restricted to berries where ``keep`` (bool mask or indices)."""
    return self.permute(np.arange(self.n)[keep])

  def __eq__(self, other):
    if not isinstance(other, Scene):
      return NotImplemented
    return (self.file_name == other.file_name and self.width == other.width
            and self.height == other.height and self.image_path == other.image_path
            and self.image_id == other.image_id
            and all(np.array_equal(getattr(self, f), getattr(other, f))
                    for f in ("boxes", "ripe", "occlusion", "order", "ann_ids")))
