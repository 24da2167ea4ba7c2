"""COCO loader and writer for the real scheduling data (and the synthetic data, same format).

The real files (``../shared/data/strawberry_scheduling/``):

- ``instances_{train,val}.json``: COCO detection format; ``bbox`` = ``[x, y, w, h]`` pixels,
  ``category_id`` = occlusion (0 occluded, 1 occluding, 2 occluded/occluding, 3 neither),
  ``caption`` = the human picking order within the image (1 = first).
- ``unripe.json``: ``[{"file_name": ..., "bboxes": [[x1, y1, x2, y2], ...]}, ...]``, Detectron2
  detections of unripe berries. The detector also fires on ripe berries: a detection that is
  the same berry as an annotated ripe box is dropped (see :func:`same_berry`).

**The leak.** Each image's annotations are listed in the human's picking order. The loader
therefore shuffles the berries of every scene with :func:`scene_permutation` (seeded by
``shuffle_seed`` and the file name, so independent of file position and annotation order).
"""

from __future__ import annotations

import json
import os
import pathlib

import numpy as np

from jaxpick.data import _checks
from jaxpick.data._checks import DatasetWarning, scene_permutation
from jaxpick.data.scene import OCCLUSION_NAMES, UNKNOWN_OCCLUSION, DatasetError, Scene

__all__ = ["load_coco", "save_coco", "load_unripe", "same_berry", "scene_permutation",
           "DatasetWarning", "MATCH_IOU", "MATCH_CENTRE_PX"]

MATCH_IOU = 0.3
"""A detection whose IoU with an annotated ripe box reaches this is that ripe berry."""
MATCH_CENTRE_PX = 30.0
"""... as is one whose centre lies closer than this to a ripe box's centre (the source's rule)."""

SHUFFLE_SEED = 0
"""Default seed of the per-scene berry permutation."""


def load_unripe(path) -> dict[str, np.ndarray]:
  """Reads ``unripe.json``: file name -> ``(k, 4)`` float64 COCO ``[x, y, w, h]`` boxes.

  Raises:
    DatasetError: malformed JSON, missing keys, non-numeric or non-finite coordinates,
      ``x2 <= x1`` or ``y2 <= y1``, or a file name listed twice.
  """
  path = os.fspath(path)
  data = _checks.read_json(path, "unripe detections")
  if not isinstance(data, list):
    raise DatasetError(f"{path}: expected a list of {{file_name, bboxes}} objects, "
                       f"got {type(data).__name__}")
  out: dict[str, np.ndarray] = {}
  for i, entry in enumerate(data):
    where = f"{path}: entry {i}"
    name = _checks.require(entry, "file_name", where)
    if not isinstance(name, str):
      raise DatasetError(f"{where}: file_name must be a string, got {name!r}")
    where = f"{path}: entry {i} (image {name!r})"
    raw = _checks.require(entry, "bboxes", where)
    if not isinstance(raw, list):
      raise DatasetError(f"{where}: bboxes must be a list, got {type(raw).__name__}")
    boxes = np.zeros((len(raw), 4))
    for j, b in enumerate(raw):
      bw = f"{where}, detection {j}"
      if not isinstance(b, (list, tuple)) or len(b) != 4:
        raise DatasetError(f"{bw}: expected [x1, y1, x2, y2], got {b!r}")
      x1, y1, x2, y2 = (_checks.number(v, bw, f"bbox[{k}]") for k, v in enumerate(b))
      if x2 <= x1 or y2 <= y1:
        raise DatasetError(f"{bw}: empty box [x1, y1, x2, y2] = {b!r}")
      boxes[j] = [x1, y1, x2 - x1, y2 - y1]
    if name in out:
      raise DatasetError(f"{where}: file name listed twice")
    out[name] = boxes
  return out


def same_berry(detections: np.ndarray, ripe_boxes: np.ndarray, *, iou: float | None = MATCH_IOU,
               centre_px: float | None = MATCH_CENTRE_PX) -> np.ndarray:
  """Which detections are the same berry as an annotated ripe box.

  A detection matches when its IoU with some ripe box is at least ``iou`` or its centre lies
  closer than ``centre_px`` pixels to that box's centre (the source's ``true_unripe`` rule);
  pass ``None`` to disable either test. Neighbouring berries overlap a little, so any overlap
  at all would be too loose (on the val split IoU > 0 drops 177 of 825 detections, IoU >= 0.3
  drops 56, the centre rule 44).

  Args:
    detections: ``(k, 4)`` COCO boxes; ripe_boxes: ``(m, 4)`` COCO boxes.

  Returns:
    ``(k,)`` bool, True for detections to drop.
  """
  det = np.asarray(detections, np.float64).reshape(-1, 4)
  rip = np.asarray(ripe_boxes, np.float64).reshape(-1, 4)
  if len(det) == 0 or len(rip) == 0:
    return np.zeros(len(det), bool)
  drop = np.zeros(len(det), bool)
  if iou is not None:
    ix = (np.minimum(det[:, None, 0] + det[:, None, 2], rip[None, :, 0] + rip[None, :, 2])
          - np.maximum(det[:, None, 0], rip[None, :, 0]))
    iy = (np.minimum(det[:, None, 1] + det[:, None, 3], rip[None, :, 1] + rip[None, :, 3])
          - np.maximum(det[:, None, 1], rip[None, :, 1]))
    inter = np.clip(ix, 0, None) * np.clip(iy, 0, None)
    union = det[:, None, 2] * det[:, None, 3] + rip[None, :, 2] * rip[None, :, 3] - inter
    drop |= np.any(inter / union >= iou, axis=1)
  if centre_px is not None:
    dc = det[:, None, :2] + det[:, None, 2:] / 2 - (rip[None, :, :2] + rip[None, :, 2:] / 2)
    drop |= np.any(np.hypot(dc[..., 0], dc[..., 1]) < centre_px, axis=1)
  return drop


def _categories(data, path) -> dict[int, int]:
  """Maps the file's category ids to occlusion codes (by name)."""
  cats = data.get("categories")
  if cats is None:
    return {i: i for i in range(len(OCCLUSION_NAMES))}
  if not isinstance(cats, list):
    raise DatasetError(f"{path}: 'categories' must be a list")
  out = {}
  for i, c in enumerate(cats):
    where = f"{path}: category {i}"
    cid = _checks.integer(_checks.require(c, "id", where), where, "id")
    name = _checks.require(c, "name", where)
    if name not in OCCLUSION_NAMES:
      raise DatasetError(f"{where}: unknown occlusion name {name!r}; expected one of "
                         f"{list(OCCLUSION_NAMES)}")
    if cid in out:
      raise DatasetError(f"{where}: duplicate category id {cid}")
    out[cid] = OCCLUSION_NAMES.index(name)
  return out


def load_coco(instances_path, unripe_path=None, *, shuffle_seed: int | None = SHUFFLE_SEED,
              min_ripe: int = 2, image_dir=None, match_iou: float | None = MATCH_IOU,
              match_centre_px: float | None = MATCH_CENTRE_PX) -> list[Scene]:
  """Loads a COCO ``instances_*.json`` (and optionally the unripe detections) as scenes.

  Every image becomes a :class:`Scene` whose berries are the annotated ripe ones (order from
  ``caption``, occlusion from ``category_id``) plus the unripe detections of that image that
  are not the same berry as a ripe one (:func:`same_berry`), which get occlusion -1 and
  order 0. The berries of each scene are then listed in the order
  ``scene_permutation(file_name, n, shuffle_seed)``: ripe ones in file order, then unripe
  ones in file order, permuted. ``shuffle_seed=None`` keeps that file order (and with it the
  human-order leak of the real files: use it only to round-trip files).

  Args:
    instances_path: the COCO file.
    unripe_path: optional ``unripe.json``. Images it does not list get no unripe berries.
    shuffle_seed: seed of the per-scene berry permutation (default 0), or None.
    min_ripe: images with fewer ripe berries are skipped with one counted
      :class:`DatasetWarning` (the source drops them as trivial); 0 keeps all.
    image_dir: if given, ``scene.image_path = image_dir / file_name``.
    match_iou, match_centre_px: the same-berry rule of :func:`same_berry`.

  Returns:
    Scenes in the order of the file's ``images`` list.

  Raises:
    DatasetError: malformed JSON, missing keys, unknown occlusion names or category ids,
      non-positive or non-finite sizes, non-numeric values, boxes far outside the image,
      order labels that are not a permutation of 1..n within an image, duplicate ids or file
      names, annotations pointing at missing images. The message names file, image and
      annotation.

  Example:
    >>> from jaxpick._paths import data_path
    >>> d = data_path("strawberry_scheduling")
    >>> scenes = load_coco(d / "instances_val.json", d / "unripe.json")  # doctest: +SKIP
  """
  path = os.fspath(instances_path)
  data = _checks.read_json(path, "COCO instances")
  if not isinstance(data, dict):
    raise DatasetError(f"{path}: expected a COCO object with 'images' and 'annotations', "
                       f"got {type(data).__name__}")
  images = _checks.require(data, "images", path)
  anns = _checks.require(data, "annotations", path)
  if not isinstance(images, list) or not isinstance(anns, list):
    raise DatasetError(f"{path}: 'images' and 'annotations' must be lists")
  if not images:
    raise DatasetError(f"{path}: the COCO file lists no images")
  cat_map = _categories(data, path)

  info: dict[int, tuple[str, int, int]] = {}
  names: set[str] = set()
  for i, im in enumerate(images):
    where = f"{path}: images[{i}]"
    iid = _checks.integer(_checks.require(im, "id", where), where, "id")
    name = _checks.require(im, "file_name", where)
    if not isinstance(name, str) or not name:
      raise DatasetError(f"{where}: file_name must be a non-empty string, got {name!r}")
    where = f"{path}: image {name!r} (id {iid})"
    w, h = _checks.image_size(_checks.require(im, "width", where),
                              _checks.require(im, "height", where), where)
    if iid in info:
      raise DatasetError(f"{where}: duplicate image id {iid}")
    if name in names:
      raise DatasetError(f"{where}: duplicate file name {name!r}")
    info[iid] = (name, w, h)
    names.add(name)

  per_image: dict[int, list] = {iid: [] for iid in info}
  ann_ids: set[int] = set()
  for k, a in enumerate(anns):
    where = f"{path}: annotations[{k}]"
    aid = _checks.integer(_checks.require(a, "id", where), where, "id")
    where = f"{path}: annotation id {aid}"
    iid = _checks.integer(_checks.require(a, "image_id", where), where, "image_id")
    if iid not in info:
      raise DatasetError(f"{where}: image_id {iid} is not in 'images'")
    name, w, h = info[iid]
    where = f"{path}: image {name!r}, annotation id {aid}"
    if aid in ann_ids:
      raise DatasetError(f"{where}: duplicate annotation id {aid}")
    ann_ids.add(aid)
    box = _checks.xywh_box(_checks.require(a, "bbox", where), where, w, h)
    cid = _checks.integer(_checks.require(a, "category_id", where), where, "category_id")
    if cid not in cat_map:
      raise DatasetError(f"{where}: unknown category_id {cid}; known: {sorted(cat_map)}")
    cap = a.get("caption")
    order = None if cap is None or cap == "" else _checks.integer(cap, where, "caption (order)")
    per_image[iid].append((aid, box, cat_map[cid], order))

  unripe = load_unripe(unripe_path) if unripe_path is not None else {}
  img_dir = pathlib.Path(image_dir) if image_dir is not None else None
  scenes, skipped, unlisted = [], [], []
  for iid, (name, w, h) in info.items():
    where = f"{path}: image {name!r} (id {iid})"
    rows = per_image[iid]
    if len(rows) < min_ripe:
      skipped.append(name)
      continue
    order = _checks.order_labels([r[3] for r in rows], where)
    rboxes = np.array([r[1] for r in rows], np.float64).reshape(-1, 4)
    uboxes = np.zeros((0, 4))
    if unripe_path is not None:
      if name not in unripe:
        unlisted.append(name)
      else:
        det = unripe[name]
        for j, b in enumerate(det):
          _checks.xywh_box(list(b), f"{os.fspath(unripe_path)}: image {name!r}, detection {j}",
                           w, h)
        uboxes = det[~same_berry(det, rboxes, iou=match_iou, centre_px=match_centre_px)]
    n_r, n_u = len(rboxes), len(uboxes)
    scene = Scene(
        file_name=name, width=w, height=h,
        boxes=np.concatenate([rboxes, uboxes]),
        ripe=np.r_[np.ones(n_r, bool), np.zeros(n_u, bool)],
        occlusion=np.r_[[r[2] for r in rows], np.full(n_u, UNKNOWN_OCCLUSION)].astype(np.int64),
        order=np.r_[order, np.zeros(n_u, np.int64)],
        image_path=None if img_dir is None else os.fspath(img_dir / name),
        image_id=iid,
        ann_ids=np.r_[[r[0] for r in rows], np.full(n_u, -1)].astype(np.int64))
    if shuffle_seed is not None:
      scene = scene.permute(scene_permutation(name, scene.n, shuffle_seed))
    scenes.append(scene)
  _checks.warn_skipped(path, skipped, len(info), f"with fewer than {min_ripe} ripe berries")
  if unripe_path is not None:
    _checks.warn_skipped(unripe_path, unlisted, len(info) - len(skipped),
                         "that have no entry in the unripe detections (loaded without unripe "
                         "berries)")
  return scenes


def save_coco(scenes, path, *, unripe_path=None) -> None:
  """Writes scenes as a COCO ``instances`` file (and their unripe berries as ``unripe.json``).

  Ripe berries become annotations in the scene's berry order, with ``category_id`` = occlusion
  and ``caption`` = order (omitted for unlabelled scenes). Image ids are the scenes'
  ``image_id`` (or their position when missing or repeated), annotation ids the scenes'
  ``ann_ids`` (or a running count when missing or repeated). ``area`` is ``w * h``,
  ``iscrowd`` 0. Unripe berries, which COCO has no category for, go to ``unripe_path`` as
  ``{"file_name", "bboxes": [[x1, y1, x2, y2], ...]}`` like the real ``unripe.json``.

  ``load_coco(path, unripe_path, shuffle_seed=None)`` gives back each scene with its ripe
  berries first (in order), then its unripe ones.

  Raises:
    DatasetError: a ripe berry with unknown occlusion, or a scene whose ripe berries are
      partly labelled.
  """
  scenes = list(scenes)
  iids = [s.image_id for s in scenes]
  if any(i is None for i in iids) or len(set(iids)) != len(iids):
    iids = list(range(len(scenes)))
  all_aids = [int(a) for s in scenes for a in s.ann_ids[s.ripe]]
  keep_aids = all(a >= 0 for a in all_aids) and len(set(all_aids)) == len(all_aids)
  images, annotations, unripe = [], [], []
  next_id = 0
  for s, iid in zip(scenes, iids):
    images.append({"file_name": s.file_name, "height": int(s.height), "width": int(s.width),
                   "id": int(iid)})
    ripe_idx = np.flatnonzero(s.ripe)
    labelled = s.order[ripe_idx] > 0
    if labelled.any() and not labelled.all():
      raise DatasetError(f"scene {s.file_name!r}: only some ripe berries carry an order label")
    for i in ripe_idx:
      if not 0 <= s.occlusion[i] < len(OCCLUSION_NAMES):
        raise DatasetError(f"scene {s.file_name!r}, berry {i}: ripe berry with unknown "
                           f"occlusion {s.occlusion[i]}")
      x, y, w, h = (float(v) for v in s.boxes[i])
      ann = {"id": int(s.ann_ids[i]) if keep_aids else next_id, "bbox": [x, y, w, h],
             "image_id": int(iid), "category_id": int(s.occlusion[i]), "iscrowd": 0,
             "area": w * h}
      next_id += 1
      if labelled.any():
        ann["caption"] = int(s.order[i])
      annotations.append(ann)
    ub = s.boxes[~s.ripe]
    unripe.append({"file_name": s.file_name,
                   "bboxes": [[float(x), float(y), float(x + w), float(y + h)]
                              for x, y, w, h in ub]})
  cats = [{"supercategory": n, "name": n, "id": i} for i, n in enumerate(OCCLUSION_NAMES)]
  _write_json(path, {"categories": cats, "images": images, "annotations": annotations})
  if unripe_path is not None:
    _write_json(unripe_path, unripe)


def _write_json(path, obj) -> None:
  path = pathlib.Path(path)
  path.parent.mkdir(parents=True, exist_ok=True)
  with open(path, "w", encoding="utf-8") as f:
    json.dump(obj, f)
