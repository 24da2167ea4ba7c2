"""Reader and writer of the research group's ProMP JSON files, with corrupt-entry detection.

Format (``../shared/data/franka_rtp_promp/{joint_space,task_space}/N.json``): a list of one
entry per DoF, each ``{"mean_vector": [B weights], "covariance_vector": [s1, v1 (B values)]}``
where the weight covariance of that DoF is the rank-1 ``s1 v1 v1^T`` (first singular value
and vector). There is no cross-DoF covariance in this format, so a file reads as a
block-diagonal :class:`~jaxpick.promp.WeightDistribution`.

Files are checked before use; a corrupt entry is never passed on silently. Checks:
  * the JSON parses and is a list of D dicts with both keys;
  * every vector has the expected length (B and 1 + B) and all values are finite;
  * s1 >= 0;
  * not all DoFs identical (a known corruption: the seven joints carry the same weights);
  * (joint space) the mean trajectory stays within the Panda's joint range widened by
    ``margin`` rad.
This runs on the host in float64 NumPy (file I/O never happens inside jit).
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import pathlib
import re
import warnings

import jax.numpy as jnp
import numpy as np

from jaxpick.data.scene import DatasetError
from jaxpick.promp._basis import (DEFAULT_NUM_BASIS, DEFAULT_NUM_STEPS, DEFAULT_WIDTH,
                                  basis_matrix_np)
from jaxpick.promp._distributions import WeightDistribution

# Franka Emika Panda joint limits (rad), from Franka's datasheet (same as the menagerie MJCF).
PANDA_Q_MIN = np.array([-2.8973, -1.7628, -2.8973, -3.0718, -2.8973, -0.0175, -2.8973])
PANDA_Q_MAX = np.array([2.8973, 1.7628, 2.8973, -0.0698, 2.8973, 3.7525, 2.8973])
DEFAULT_LIMIT_MARGIN = 0.25  # rad beyond a limit that counts as "far outside the range"
SPACES = ("joint", "task")
_SPACE_DIRS = {"joint": "joint_space", "task": "task_space"}


class CorruptProMPError(DatasetError):
  """A ProMP JSON file failed a check; ``problems`` lists every failed check."""

  def __init__(self, path, problems):
    self.path = str(path)
    self.problems = list(problems)
    shown = "; ".join(self.problems[:3])
    more = f" (and {len(self.problems) - 3} more)" if len(self.problems) > 3 else ""
    super().__init__(f"{path}: corrupt ProMP file: {shown}{more}")


@dataclasses.dataclass(frozen=True, eq=False)
class LabProMP:
  """One per-DoF ProMP file of the research group (float64, host side).

  Attributes:
    name: file stem (the image id, e.g. ``"17"``).
    path: source path (or ``""``).
    space: ``"joint"`` or ``"task"``.
    mean: ``(D, B)`` weight means.
    s1: ``(D,)`` first singular value of each DoF's weight covariance.
    v1: ``(D, B)`` first singular vector of each DoF's weight covariance.
  """
  name: str
  path: str
  space: str
  mean: np.ndarray
  s1: np.ndarray
  v1: np.ndarray

  @property
  def num_dofs(self) -> int:
    return self.mean.shape[0]

  @property
  def num_basis(self) -> int:
    return self.mean.shape[1]

  def weight_cov(self) -> np.ndarray:
    """``(D*B, D*B)`` block-diagonal weight covariance ``blockdiag(s1_d v1_d v1_d^T)``."""
    d, b = self.mean.shape
    cov = np.zeros((d * b, d * b))
    for i in range(d):
      cov[i * b:(i + 1) * b, i * b:(i + 1) * b] = self.s1[i] * np.outer(self.v1[i], self.v1[i])
    return cov

  def distribution(self, dtype=None) -> WeightDistribution:
    """As a :class:`WeightDistribution` (DoF-major weights; rank <= D, so singular)."""
    dtype = dtype or jnp.result_type(float)
    return WeightDistribution(jnp.asarray(self.mean.reshape(-1), dtype),
                              jnp.asarray(self.weight_cov(), dtype))


MAX_ABS_VALUE = 1e6
"""Largest |weight| a file may hold (the lab's are below 2,400); s1 (a variance) up to its
square (the lab's are below 1.6e7)."""
UNIT_TOLERANCE = 1e-6
"""How far the norm of a singular vector v1 may be from 1."""


def _vector(value) -> tuple[np.ndarray, str]:
  """A flat list of JSON numbers as float64, or ``(empty, problem)``."""
  if not isinstance(value, list):
    return np.zeros(0), f"is {type(value).__name__}, expected a list of numbers"
  for i, v in enumerate(value):
    if isinstance(v, bool) or not isinstance(v, (int, float)):
      return np.zeros(0), f"[{i}] is {v!r:.40}, expected a number"
  return np.asarray(value, np.float64), ""


def check_entries(entries, *, space: str = "joint", num_dofs: int = 7,
                  num_basis: int = DEFAULT_NUM_BASIS, width: float = DEFAULT_WIDTH,
                  num_steps: int = DEFAULT_NUM_STEPS, margin: float = DEFAULT_LIMIT_MARGIN,
                  q_min: np.ndarray = PANDA_Q_MIN, q_max: np.ndarray = PANDA_Q_MAX) -> list[str]:
  """Returns the list of problems of parsed JSON ``entries`` (empty when sound).

  Args:
    entries: the parsed JSON (expected: a list of D dicts).
    space: ``"joint"`` (joint-range check on) or ``"task"``.
    num_dofs: expected D (7).
    num_basis: expected B (8).
    width, num_steps: basis used for the mean-trajectory range check.
    margin: rad beyond a joint limit that counts as far outside the joint range.
    q_min, q_max: ``(D,)`` joint limits.

  Returns:
    Human-readable problems, each naming the DoF (1-based) it concerns.
  """
  if space not in SPACES:
    raise ValueError(f"space must be one of {SPACES}, got {space!r}")
  if not isinstance(entries, list):
    return [f"top level is {type(entries).__name__}, expected a list of {num_dofs} entries"]
  probs = []
  if len(entries) != num_dofs:
    probs.append(f"{len(entries)} entries, expected {num_dofs} (one per DoF)")
  means = []
  for i, e in enumerate(entries):
    tag = f"DoF {i + 1}"
    if not isinstance(e, dict) or "mean_vector" not in e or "covariance_vector" not in e:
      probs.append(f"{tag}: not a dict with 'mean_vector' and 'covariance_vector'")
      continue
    mv, mv_bad = _vector(e["mean_vector"])
    cv, cv_bad = _vector(e["covariance_vector"])
    if mv_bad or cv_bad:
      probs += [f"{tag}: {k} {why}" for k, why in (("mean_vector", mv_bad),
                                                  ("covariance_vector", cv_bad)) if why]
      continue
    if mv.size != num_basis:
      probs.append(f"{tag}: mean_vector has {mv.size} values, expected {num_basis}")
    if cv.size != num_basis + 1:
      probs.append(f"{tag}: covariance_vector has {cv.size} values, expected {num_basis + 1} "
                   "(s1 and v1)")
    if not np.all(np.isfinite(mv)):
      probs.append(f"{tag}: mean_vector has non-finite values")
    if not np.all(np.isfinite(cv)):
      probs.append(f"{tag}: covariance_vector has non-finite values")
    elif cv.size and cv[0] < 0:
      probs.append(f"{tag}: negative singular value s1 = {cv[0]:g}")
    if np.all(np.isfinite(mv)) and np.abs(mv).max(initial=0) > MAX_ABS_VALUE:
      probs.append(f"{tag}: mean_vector has values beyond +-{MAX_ABS_VALUE:g} "
                   f"(max |w| = {np.abs(mv).max():.3g})")
    if np.all(np.isfinite(cv)) and cv.size == num_basis + 1:
      if cv[0] > MAX_ABS_VALUE ** 2:
        probs.append(f"{tag}: singular value s1 = {cv[0]:.3g} beyond {MAX_ABS_VALUE ** 2:g}")
      norm = float(np.linalg.norm(cv[1:]))
      if abs(norm - 1) > UNIT_TOLERANCE:
        probs.append(f"{tag}: singular vector v1 has norm {norm:.6g}, expected 1")
    if mv.size == num_basis and np.all(np.isfinite(mv)):
      means.append(mv)
  if (len(means) == len(entries) == num_dofs and num_dofs > 1
      and max(np.abs(m).max(initial=0) for m in means) <= MAX_ABS_VALUE):
    mm = np.stack(means)
    if np.allclose(mm, mm[:1], rtol=1e-9, atol=1e-12):
      probs.append(f"all {num_dofs} DoFs carry identical weights")
    if space == "joint":
      phi = basis_matrix_np(num_steps, num_basis=num_basis, width=width)
      traj = phi @ mm.T  # (T, D)
      lo = traj.min(0) < np.asarray(q_min) - margin
      hi = traj.max(0) > np.asarray(q_max) + margin
      for j in np.nonzero(lo | hi)[0]:
        probs.append(f"DoF {j + 1}: mean trajectory spans [{traj[:, j].min():.4g}, "
                     f"{traj[:, j].max():.4g}] rad, far outside the joint range "
                     f"[{q_min[j]:.4f}, {q_max[j]:.4f}] (margin {margin} rad)")
  return probs


def parse_entries(entries, *, name: str = "", path: str = "", space: str = "joint",
                  strict: bool = True, **check_kw) -> LabProMP:
  """Builds a :class:`LabProMP` from parsed JSON, raising on any problem.

  Raises:
    CorruptProMPError: when :func:`check_entries` reports problems (``strict``); with
      ``strict=False`` only structural problems (shapes, non-finite values) raise.
  """
  probs = check_entries(entries, space=space, **check_kw)
  structural = [p for p in probs if "identical" not in p and "joint range" not in p]
  if (strict and probs) or structural:
    raise CorruptProMPError(path or name, probs)
  mean = np.array([e["mean_vector"] for e in entries], np.float64)
  cv = np.array([e["covariance_vector"] for e in entries], np.float64)
  return LabProMP(name=name, path=str(path), space=space, mean=mean, s1=cv[:, 0], v1=cv[:, 1:])


def read_lab_promp(path, *, space: str | None = None, strict: bool = True, **check_kw) -> LabProMP:
  """Reads and checks one JSON file.

  Args:
    path: the ``.json`` file.
    space: ``"joint"`` / ``"task"``; default from the parent folder name (``joint_space``...).
    strict: raise on every problem (default) instead of only structural ones.
    **check_kw: forwarded to :func:`check_entries`.

  Raises:
    CorruptProMPError: naming the file and every problem (a subclass of ``DatasetError``).
  """
  path = pathlib.Path(path)
  if space is None:
    space = "task" if path.parent.name.startswith("task") else "joint"
  try:
    entries = json.loads(path.read_text(encoding="utf-8"))
  except FileNotFoundError as e:
    raise DatasetError(f"{path}: ProMP file not found") from e
  except (OSError, UnicodeDecodeError, json.JSONDecodeError, RecursionError) as e:
    why = "not UTF-8 text" if isinstance(e, UnicodeDecodeError) else str(e)[:200]
    raise CorruptProMPError(path, [f"invalid JSON ({type(e).__name__}: {why})"]) from None
  return parse_entries(entries, name=path.stem, path=str(path), space=space, strict=strict,
                       **check_kw)


@dataclasses.dataclass(frozen=True)
class LabProMPSet:
  """The files of one folder: the sound ones and the problems of the corrupt ones.

  Attributes:
    folder: the folder read.
    sound: sound files, sorted by numeric name.
    corrupt: ``{name: [problems]}`` of the rejected files.
  """
  folder: str
  sound: tuple
  corrupt: dict

  @property
  def num_files(self) -> int:
    return len(self.sound) + len(self.corrupt)

  def stacked(self):
    """``(mean (F, D, B), s1 (F, D), v1 (F, D, B))`` of the sound files."""
    return (np.stack([p.mean for p in self.sound]), np.stack([p.s1 for p in self.sound]),
            np.stack([p.v1 for p in self.sound]))


def _natural_key(p):
  return [int(t) if t.isdigit() else t for t in re.split(r"(\d+)", p.stem)]


def load_lab_promps(folder=None, *, space: str = "joint", **check_kw) -> LabProMPSet:
  """Reads every ``*.json`` of a folder, separating sound files from corrupt ones.

  Args:
    folder: the folder (default: ``<data>/franka_rtp_promp/joint_space`` or ``task_space``).
    space: ``"joint"`` or ``"task"``.
    **check_kw: forwarded to :func:`check_entries`.

  Every corrupt file is skipped and recorded in ``corrupt``; one
  :class:`~jaxpick.data.DatasetWarning` counts them and names the first few with their
  first problem.

  Returns:
    :class:`LabProMPSet`; nothing corrupt is ever in ``sound``.

  Raises:
    DatasetError: when the folder is missing, holds no JSON file or no sound one (naming the
      folder and the first problems).
  """
  if space not in SPACES:
    raise ValueError(f"space must be one of {SPACES}, got {space!r}")
  if folder is None:
    from jaxpick._paths import data_path
    folder = data_path("franka_rtp_promp", _SPACE_DIRS[space])
  folder = pathlib.Path(folder)
  if not folder.is_dir():
    raise DatasetError(f"{folder}: ProMP folder not found")
  files = sorted((f for f in folder.glob("*.json") if f.is_file()), key=_natural_key)
  if not files:
    raise DatasetError(f"{folder}: no *.json ProMP files in this folder")
  sound, corrupt = [], {}
  for f in files:
    try:
      sound.append(read_lab_promp(f, space=space, **check_kw))
    except CorruptProMPError as e:
      corrupt[f.stem] = e.problems
  examples = "; ".join(f"{k}.json: {v[0]}" for k, v in list(corrupt.items())[:3])
  if not sound:
    raise DatasetError(f"{folder}: none of the {len(files)} ProMP files is sound ({examples}"
                       f"{', ...' if len(corrupt) > 3 else ''})")
  if corrupt:
    from jaxpick.data import DatasetWarning
    warnings.warn(DatasetWarning(
        f"{folder}: skipped {len(corrupt)} of {len(files)} ProMP files that failed the checks "
        f"({examples}{', ...' if len(corrupt) > 3 else ''})"), stacklevel=2)
  return LabProMPSet(folder=str(folder), sound=tuple(sound), corrupt=corrupt)


def to_lab_entries(mean: np.ndarray, s1: np.ndarray, v1: np.ndarray) -> list[dict]:
  """The JSON entries (list of per-DoF dicts) of ``mean (D, B)``, ``s1 (D,)``, ``v1 (D, B)``."""
  mean, s1, v1 = (np.asarray(a, np.float64) for a in (mean, s1, v1))
  if mean.ndim != 2 or v1.shape != mean.shape or s1.shape != mean.shape[:1]:
    raise ValueError(f"to_lab_entries: expected mean (D, B), s1 (D,), v1 (D, B), got "
                     f"{mean.shape}, {s1.shape}, {v1.shape}")
  return [{"mean_vector": [float(x) for x in mean[d]],
           "covariance_vector": [float(s1[d])] + [float(x) for x in v1[d]]}
          for d in range(mean.shape[0])]


def lab_format_from_distribution(dist: WeightDistribution, num_dofs: int):
  """Compresses a joint weight distribution to the lab format (per-DoF rank-1 blocks).

  Cross-DoF covariance is dropped (the format cannot hold it) and each DoF's block is
  replaced by its leading singular triple, as the source did.

  Returns:
    ``(mean (D, B), s1 (D,), v1 (D, B))`` float64 NumPy arrays.
  """
  mean = np.asarray(dist.mean, np.float64).reshape(num_dofs, -1)
  b = mean.shape[1]
  cov = np.asarray(dist.cov, np.float64)
  s1, v1 = np.zeros(num_dofs), np.zeros((num_dofs, b))
  for d in range(num_dofs):
    u, s, _ = np.linalg.svd(cov[d * b:(d + 1) * b, d * b:(d + 1) * b])
    s1[d], v1[d] = s[0], u[:, 0]
  return mean, s1, v1


def write_lab_promp(path, mean: np.ndarray, s1: np.ndarray, v1: np.ndarray) -> pathlib.Path:
  """Writes one file in the lab's format (floats as JSON numbers, full precision).

  Raises:
    ValueError: on bad shapes or non-finite values (nothing corrupt is written).
  """
  entries = to_lab_entries(mean, s1, v1)
  if not all(math.isfinite(x) for e in entries for k in e for x in e[k]):
    raise ValueError(f"write_lab_promp: refusing to write non-finite values to {path}")
  path = pathlib.Path(path)
  os.makedirs(path.parent, exist_ok=True)
  path.write_text(json.dumps(entries))
  return path
