"""The bundled real scheduling data set (``../shared/data/strawberry_scheduling``)."""

from __future__ import annotations

import pathlib

from jaxpick._paths import data_path
from jaxpick.data.coco import SHUFFLE_SEED, load_coco
from jaxpick.data.scene import Scene

SPLITS = ("train", "val")


def real_data_paths(split: str, *,
                    required: bool = True) -> tuple[pathlib.Path, pathlib.Path] | None:
  """``(instances_<split>.json, unripe.json)`` of the bundled data set.

  Args:
    split: ``"train"`` or ``"val"`` (the test split is held back and not bundled).
    required: raise when the data is absent (else return None).

  Raises:
    ValueError: unknown split.
    jaxpick._paths.DataNotFoundError: the data folder or a file is missing (when ``required``),
      naming where it looked.
  """
  if split not in SPLITS:
    raise ValueError(f"split must be one of {SPLITS}, got {split!r}")
  inst = data_path("strawberry_scheduling", f"instances_{split}.json", required=required)
  unripe = data_path("strawberry_scheduling", "unripe.json", required=required)
  if inst is None or unripe is None:
    return None
  return inst, unripe


def load_real(split: str, *, shuffle_seed: int | None = SHUFFLE_SEED, **kwargs) -> list[Scene]:
  """Loads a split of the bundled real data with its unripe detections (see ``load_coco``)."""
  inst, unripe = real_data_paths(split)
  return load_coco(inst, unripe, shuffle_seed=shuffle_seed, **kwargs)
