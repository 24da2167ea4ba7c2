"""Loader for VGG Image Annotator (VIA 2.x) JSON, the format people annotate orders with.

An export ("Annotation > Export as JSON") maps ``"<filename><size>"`` to
``{"filename", "size", "regions": [...], "file_attributes": {...}}``; a saved project wraps the
same mapping in ``{"_via_img_metadata": ...}``. Both are read. Each region::

  {"shape_attributes": {"name": "rect", "x": 10, "y": 20, "width": 50, "height": 60},
   "region_attributes": {"scheduling": "1", "occlusion": "neither"}}

- ``scheduling``: the picking order (1 = first), a number or a string of digits; all ripe
  regions of an image carry one, or none does.
- ``occlusion``: one of ``occluded``, ``occluding``, ``occluded/occluding``, ``neither`` (a
  string, or a VIA checkbox dict with one option set).
- optional ``ripeness`` / ``ripe``: ``ripe`` / ``unripe`` (or 1 / 0, true / false); default
  ripe. Unripe regions need no occlusion or order.
- ``polygon`` shapes are read as their bounding box; other shapes are refused.

VIA does not store image sizes: they come from ``file_attributes`` ``width`` / ``height`` when
present, else from the image in ``image_dir`` when it exists, else from ``image_size``.
"""

from __future__ import annotations

import os
import pathlib

import numpy as np

from jaxpick.data import _checks
from jaxpick.data.coco import SHUFFLE_SEED
from jaxpick.data.scene import OCCLUSION_NAMES, UNKNOWN_OCCLUSION, DatasetError, Scene

_TRUE = {"1", "true", "ripe", "yes"}
_FALSE = {"0", "false", "unripe", "no"}


def _choice(value, where: str, name: str):
  """A VIA attribute value: a string, or a checkbox dict with exactly one option set."""
  if isinstance(value, dict):
    on = [k for k, v in value.items() if v]
    if len(on) != 1:
      raise DatasetError(f"{where}: {name} must have exactly one option set, got {value!r}")
    return on[0]
  return value


def _ripe(attrs: dict, where: str) -> bool:
  for name in ("ripeness", "ripe"):
    if name in attrs:
      v = _choice(attrs[name], where, name)
      s = str(v).strip().lower()
      if s in _TRUE:
        return True
      if s in _FALSE:
        return False
      raise DatasetError(f"{where}: {name} must be ripe/unripe (or 1/0), got {v!r}")
  return True


def _box(shape, where: str) -> list[float]:
  if not isinstance(shape, dict):
    raise DatasetError(f"{where}: shape_attributes must be an object")
  kind = shape.get("name")
  if kind == "rect":
    return [_checks.number(_checks.require(shape, k, where), where, k)
            for k in ("x", "y", "width", "height")]
  if kind == "polygon":
    xs = _checks.require(shape, "all_points_x", where)
    ys = _checks.require(shape, "all_points_y", where)
    if not isinstance(xs, list) or not isinstance(ys, list) or len(xs) != len(ys) or not xs:
      raise DatasetError(f"{where}: polygon needs equal, non-empty all_points_x/all_points_y")
    xs = [_checks.number(v, where, "all_points_x") for v in xs]
    ys = [_checks.number(v, where, "all_points_y") for v in ys]
    return [min(xs), min(ys), max(xs) - min(xs), max(ys) - min(ys)]
  raise DatasetError(f"{where}: unsupported region shape {kind!r} (expected 'rect' or 'polygon')")


def _size(entry, name: str, where: str, image_dir, image_size) -> tuple[int, int]:
  fa = entry.get("file_attributes") or {}
  if isinstance(fa, dict) and "width" in fa and "height" in fa:
    return _checks.image_size(_checks.integer(fa["width"], where, "width"),
                              _checks.integer(fa["height"], where, "height"), where)
  if image_dir is not None:
    p = pathlib.Path(image_dir) / name
    if p.exists():
      from PIL import Image, UnidentifiedImageError
      try:
        with Image.open(p) as im:
          return _checks.image_size(*im.size, f"{where} (image file {p})")
      except (OSError, UnidentifiedImageError) as e:
        raise DatasetError(f"{where}: cannot read the image {p} for its size ({e})") from e
  return _checks.image_size(image_size[0], image_size[1], where)


def load_via(path, *, image_size: tuple[int, int] = (1280, 720), image_dir=None,
             shuffle_seed: int | None = SHUFFLE_SEED, min_ripe: int = 2) -> list[Scene]:
  """Loads a VIA 2.x JSON export or project as scenes.

  Args:
    path: the VIA JSON file.
    image_size: ``(width, height)`` for images whose size the file does not give.
    image_dir: folder of the images (sets ``scene.image_path``; sizes are read from there).
    shuffle_seed: seed of the per-scene berry permutation, as in
      :func:`jaxpick.data.load_coco` (None keeps the region order).
    min_ripe: images with fewer ripe berries are skipped with a counted warning.

  Returns:
    Scenes in file order; ``image_id`` is the position in the file, ``ann_ids`` the region
    index within its image (-1 never occurs).

  Raises:
    DatasetError: malformed JSON, missing keys, unsupported shapes, unknown occlusion names,
      non-numeric or non-finite values, non-positive sizes, boxes far outside the image, order
      labels that are not a permutation of 1..n, a ripe region without occlusion, duplicate
      file names. Messages name the file, image and region.
  """
  path = os.fspath(path)
  data = _checks.read_json(path, "VIA annotation")
  if isinstance(data, dict) and "_via_img_metadata" in data:
    data = data["_via_img_metadata"]
  if not isinstance(data, dict):
    raise DatasetError(f"{path}: expected a VIA object mapping image keys to metadata, got "
                       f"{type(data).__name__}")
  if not data:
    raise DatasetError(f"{path}: the VIA file lists no images")
  scenes, skipped, names = [], [], set()
  for pos, (k, entry) in enumerate(data.items()):
    where = f"{path}: entry {k!r}"
    name = _checks.require(entry, "filename", where)
    if not isinstance(name, str) or not name:
      raise DatasetError(f"{where}: filename must be a non-empty string, got {name!r}")
    where = f"{path}: image {name!r}"
    if name in names:
      raise DatasetError(f"{where}: listed twice")
    names.add(name)
    regions = _checks.require(entry, "regions", where)
    if isinstance(regions, dict):  # VIA 1.x stores regions under string indices
      keys = list(regions)
      bad = [k for k in keys if not str(k).strip().lstrip("+-").isdigit()]
      if bad:
        raise DatasetError(f"{where}: VIA 1.x regions must be keyed by region indices "
                           f"('0', '1', ...), got key {bad[0]!r}")
      regions = [regions[i] for i in sorted(keys, key=lambda s: int(s))]
    if not isinstance(regions, list):
      raise DatasetError(f"{where}: regions must be a list")
    w, h = _size(entry, name, where, image_dir, image_size)
    boxes, ripe, occ, labels = [], [], [], []
    for r, reg in enumerate(regions):
      rw = f"{where}, region {r}"
      box = _box(_checks.require(reg, "shape_attributes", rw), rw)
      boxes.append(_checks.xywh_box(box, rw, w, h))
      attrs = reg.get("region_attributes") or {}
      if not isinstance(attrs, dict):
        raise DatasetError(f"{rw}: region_attributes must be an object")
      is_ripe = _ripe(attrs, rw)
      ripe.append(is_ripe)
      if not is_ripe:
        occ.append(UNKNOWN_OCCLUSION)
        labels.append(None)
        continue
      if "occlusion" not in attrs:
        raise DatasetError(f"{rw}: ripe region without an 'occlusion' attribute")
      o = _choice(attrs["occlusion"], rw, "occlusion")
      if o not in OCCLUSION_NAMES:
        raise DatasetError(f"{rw}: unknown occlusion name {o!r}; expected one of "
                           f"{list(OCCLUSION_NAMES)}")
      occ.append(OCCLUSION_NAMES.index(o))
      s = attrs.get("scheduling")
      labels.append(None if s is None or s == "" else _checks.integer(s, rw, "scheduling"))
    ripe_arr = np.asarray(ripe, bool)
    if ripe_arr.sum() < min_ripe:
      skipped.append(name)
      continue
    order = np.zeros(len(regions), np.int64)
    order[ripe_arr] = _checks.order_labels([lab for lab, rp in zip(labels, ripe) if rp], where)
    scene = Scene(
        file_name=name, width=w, height=h, boxes=np.asarray(boxes, np.float64).reshape(-1, 4),
        ripe=ripe_arr, occlusion=np.asarray(occ, np.int64), order=order,
        image_path=None if image_dir is None else os.fspath(pathlib.Path(image_dir) / name),
        image_id=pos, ann_ids=np.arange(len(regions)))
    if shuffle_seed is not None:
      scene = scene.permute(_checks.scene_permutation(name, scene.n, shuffle_seed))
    scenes.append(scene)
  _checks.warn_skipped(path, skipped, len(data), f"with fewer than {min_ripe} ripe berries")
  return scenes


def scenes_to_via(scenes) -> dict:
  """The VIA 2.x export dict of scenes (rect regions; for tests and for re-annotation)."""
  out = {}
  for s in scenes:
    regions = []
    for i in range(s.n):
      x, y, w, h = (float(v) for v in s.boxes[i])
      attrs = {"ripeness": "ripe" if s.ripe[i] else "unripe"}
      if s.ripe[i]:
        attrs["occlusion"] = OCCLUSION_NAMES[int(s.occlusion[i])]
        if s.order[i] > 0:
          attrs["scheduling"] = str(int(s.order[i]))
      regions.append({"shape_attributes": {"name": "rect", "x": x, "y": y, "width": w,
                                           "height": h},
                      "region_attributes": attrs})
    out[f"{s.file_name}-1"] = {"filename": s.file_name, "size": -1, "regions": regions,
                               "file_attributes": {"width": str(s.width),
                                                   "height": str(s.height)}}
  return out
