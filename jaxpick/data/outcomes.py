"""The outcome-label records (``docs/outcomes.md``): reading them, and what they mean.

:class:`jaxpick.experiments.LabelJob` (run by :func:`jaxpick.experiments.run_plants`) writes one
JSON line per finished plant; this module is the format's lower half, which the outcome scorer's
training (:mod:`jaxpick.train`) reads without depending on the simulation: the record version, the
observed scene of a step (:func:`scene_from_dict` / :func:`scene_to_dict`), a candidate's value
under the generator's weights (:func:`candidate_value`) and :func:`load_outcomes`.
"""

from __future__ import annotations

import pathlib

import numpy as np

from jaxpick.data._checks import integer, number, read_json_lines, require
from jaxpick.data.scene import DatasetError, Scene

RECORD_VERSION = 1


def scene_to_dict(scene: Scene) -> dict:
  """The observed scene of a step record (rounded: 1e-3 px, 1e-5 m)."""
  return {"width": int(scene.width), "height": int(scene.height),
          "boxes": np.round(np.asarray(scene.boxes, np.float64), 3).tolist(),
          "ripe": np.asarray(scene.ripe, bool).astype(int).tolist(),
          "occlusion": np.asarray(scene.occlusion, np.int64).tolist(),
          "depth": np.round(np.asarray(scene.depth, np.float64), 5).tolist()}


def scene_from_dict(d: dict, name: str = "outcome") -> Scene:
  """The :class:`jaxpick.data.Scene` of a step record's ``scene`` (``order`` all 0)."""
  n = len(d["boxes"])
  return Scene(file_name=name, width=int(d["width"]), height=int(d["height"]),
               boxes=np.asarray(d["boxes"], np.float64).reshape(n, 4),
               ripe=np.asarray(d["ripe"], bool), occlusion=np.asarray(d["occlusion"], np.int64),
               order=np.zeros(n, np.int64), depth=np.asarray(d["depth"], np.float64))


MAX_DEPTH = 10.0
"""m: a berry's depth in a record beyond this is a unit error (millimetres), not a plant."""


def _checked_scene(d, where: str) -> Scene:
  """The step's scene, every field checked (``where`` names the step)."""
  where = f"{where}: scene"
  for key in ("width", "height", "boxes", "ripe", "occlusion", "depth"):
    require(d, key, where)
  w, h = integer(d["width"], where, "width"), integer(d["height"], where, "height")
  if not isinstance(d["boxes"], list):
    raise DatasetError(f"{where}: boxes must be a list of [x, y, w, h]")
  for key in ("ripe", "occlusion", "depth"):
    if not isinstance(d[key], list) or len(d[key]) != len(d["boxes"]):
      raise DatasetError(f"{where}: {key} must have one value per box ({len(d['boxes'])})")
  depth = [number(v, where, f"depth[{i}]") for i, v in enumerate(d["depth"])]
  if any(not 0 < v < MAX_DEPTH for v in depth):
    raise DatasetError(f"{where}: depth must be positive metres below {MAX_DEPTH:g} m, got "
                       f"{d['depth']!r:.80}")
  if any(v not in (0, 1) for v in d["ripe"]):
    raise DatasetError(f"{where}: ripe must be 0 or 1 per box, got {d['ripe']!r:.80}")
  boxes = np.asarray(d["boxes"], dtype=object)
  if boxes.ndim != 2 or boxes.shape[1:] != (4,):
    raise DatasetError(f"{where}: boxes must have shape (n, 4) [x, y, w, h]")
  try:
    return Scene(file_name="outcome", width=w, height=h,
                 boxes=[[number(v, where, "boxes") for v in b] for b in d["boxes"]],
                 ripe=np.asarray(d["ripe"], bool),
                 occlusion=[integer(v, where, "occlusion") for v in d["occlusion"]],
                 order=np.zeros(len(depth), np.int64), depth=depth)
  except DatasetError as e:  # Scene's own checks (box sizes, occlusion codes)
    raise DatasetError(f"{where}: {str(e).split(': ', 1)[-1]}") from None


def check_record(rec, where: str) -> dict:
  """One plant record checked: version, plant, and every step's scene and candidates (the
  fields the outcome scorer reads). Returns ``rec``.

  Raises:
    DatasetError: naming ``where`` (the file and line), the step, the candidate and the field.
  """
  if not isinstance(rec, dict):
    raise DatasetError(f"{where}: expected a JSON object, got {type(rec).__name__}")
  if rec.get("version") != RECORD_VERSION:
    raise DatasetError(f"{where}: record version {rec.get('version')}, expected "
                       f"{RECORD_VERSION}")
  integer(require(rec, "plant", where), where, "plant")
  steps = require(rec, "steps", where)
  if not isinstance(steps, list):
    raise DatasetError(f"{where}: steps must be a list, got {type(steps).__name__}")
  for k, st in enumerate(steps):
    at = f"{where}: step {k}"
    if not isinstance(st, dict):
      raise DatasetError(f"{at}: expected a JSON object, got {type(st).__name__}")
    integer(require(st, "t", at), at, "t")
    scene = _checked_scene(require(st, "scene", at), at)
    cands = require(st, "candidates", at)
    if not isinstance(cands, list):
      raise DatasetError(f"{at}: candidates must be a list")
    seen = set()
    for j, c in enumerate(cands):
      cw = f"{at}: candidate {j}"
      det = integer(require(c, "det", cw), cw, "det")
      if not 0 <= det < scene.n:
        raise DatasetError(f"{cw}: det {det} is not a berry of the scene ({scene.n} boxes)")
      if not scene.ripe[det]:
        raise DatasetError(f"{cw}: det {det} is not a ripe berry")
      if det in seen:
        raise DatasetError(f"{cw}: det {det} is listed twice")
      seen.add(det)
      clean = number(require(c, "clean", cw), cw, "clean")
      if not 0 <= clean <= 1:
        raise DatasetError(f"{cw}: clean must be in [0, 1], got {clean!r}")
      for key in ("ripe_harmed", "disturbance"):
        if number(require(c, key, cw), cw, key) < 0:
          raise DatasetError(f"{cw}: {key} must be >= 0, got {c[key]!r}")
  return rec


HARM_WEIGHT = 1.0
"""Value of one other ripe berry damaged or lost, in clean picks (one berry is one berry)."""
DISTURBANCE_WEIGHT = 10.0
"""Value of a metre of summed displacement of the other berries, in clean picks: the
oracle's exchange rate (``ReachOutcome.disturbance``: 10 per damaged berry, 100 per metre)."""


def candidate_value(label: dict, harm_weight: float = HARM_WEIGHT,
                    disturbance_weight: float = DISTURBANCE_WEIGHT) -> float:
  """The label value the generator's greedy policy maximises:
  ``clean - harm_weight * ripe_harmed - disturbance_weight * disturbance``."""
  return (float(label["clean"]) - harm_weight * float(label["ripe_harmed"])
          - disturbance_weight * float(label["disturbance"]))


def load_outcomes(out_dir) -> list[dict]:
  """Every plant record of ``<out>/outcomes*.jsonl`` (``outcomes.jsonl`` of a plant run, and
  the ``outcomes_<I>of<N>.jsonl`` shards of earlier rounds; sorted by plant; a torn last line
  is skipped, duplicates keep the first), each checked by :func:`check_record`.

  Raises:
    DatasetError: no outcome file, files without a record, a line that is not JSON, or a
      record that breaks the format (naming the file, the line and the item).
  """
  files = sorted(pathlib.Path(out_dir).glob("outcomes*.jsonl"))
  if not files:
    raise DatasetError(f"{out_dir}: no outcomes*.jsonl (label files of jaxpick-outcomes "
                       "generate) in this folder")
  recs = {}
  for path in files:
    for i, _, rec in read_json_lines(path)[0]:
      check_record(rec, f"{path}: line {i}")
      recs.setdefault(int(rec["plant"]), rec)
  if not recs:
    raise DatasetError(f"{out_dir}: the outcomes_*.jsonl files hold no outcome records")
  return [recs[p] for p in sorted(recs)]
