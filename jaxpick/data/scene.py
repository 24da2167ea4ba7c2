"""The ``Scene`` record: one image of a strawberry cluster with its detected berries."""

from __future__ import annotations

import dataclasses

import numpy as np

OCCLUSION_NAMES = ("occluded", "occluding", "occluded/occluding", "neither")
OCCLUDED, OCCLUDING, OCCLUDED_OCCLUDING, NEITHER = 0, 1, 2, 3
UNKNOWN_OCCLUSION = -1


class DatasetError(ValueError):
  """Bad input data; the message names the file and the item."""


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
    n = len(self.boxes)
    boxes = np.asarray(self.boxes, np.float64).reshape(n, 4)
    object.__setattr__(self, "boxes", boxes)
    object.__setattr__(self, "ripe", np.asarray(self.ripe, bool).reshape(n))
    object.__setattr__(self, "occlusion", np.asarray(self.occlusion, np.int64).reshape(n))
    object.__setattr__(self, "order", np.asarray(self.order, np.int64).reshape(n))
    ids = np.full(n, -1, np.int64) if self.ann_ids is None else np.asarray(self.ann_ids, np.int64)
    object.__setattr__(self, "ann_ids", ids.reshape(n))
    if self.depth is not None:
      object.__setattr__(self, "depth", np.asarray(self.depth, np.float64).reshape(n))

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
