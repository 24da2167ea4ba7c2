"""Locating the bundled real data (``../shared/data`` beside the project root)."""

from __future__ import annotations

import os
import pathlib

ENV_VAR = "JAXPICK_DATA"
PROJECT_ROOT = pathlib.Path(__file__).resolve().parent.parent


class DataNotFoundError(FileNotFoundError):
  """The bundled real data folder could not be found."""


class DataEnvError(ValueError):
  """``$JAXPICK_DATA`` is set to something that is not a folder.

  Not a :class:`DataNotFoundError`: code that falls back to synthetic data when the data is
  absent must not fall back when the user pointed at the data and mistyped it.
  """


def _from_env() -> pathlib.Path | None:
  """``$JAXPICK_DATA`` when set; a value that is not a folder is an error naming it."""
  value = os.environ.get(ENV_VAR)
  if value is None or not value.strip():
    return None
  p = pathlib.Path(value).expanduser()
  if not p.is_dir():
    raise DataEnvError(f"${ENV_VAR}={value}: no such folder (set it to the folder that "
                            "holds strawberry_scheduling/, franka_rtp_promp/ and "
                            "mujoco_menagerie/, or unset it)")
  return p


def _candidates() -> list[pathlib.Path]:
  out = []
  env = _from_env()
  if env is not None:
    return [env.resolve()]
  out.append(PROJECT_ROOT.parent / "shared" / "data")
  out.append(pathlib.Path.cwd().parent / "shared" / "data")
  return list(dict.fromkeys(p.resolve() for p in out))  # drop repeats, keep the order


def data_root(required: bool = True) -> pathlib.Path | None:
  """Returns the folder holding the real data sets.

  Uses ``$JAXPICK_DATA`` when it is set (only it: a value that is not a folder is an error,
  even with ``required=False``), else looks at ``<project root>/../shared/data`` and
  ``<cwd>/../shared/data``.

  Args:
    required: raise if no folder is found (else return ``None``).

  Raises:
    DataNotFoundError: naming every place searched, when ``required``.
    DataEnvError: ``$JAXPICK_DATA`` is set to something that is not a folder (naming it).
  """
  cands = _candidates()
  for c in cands:
    if c.is_dir():
      return c
  if required:
    raise DataNotFoundError(
        "jaxpick could not find the bundled real data. Looked in: "
        + ", ".join(str(c) for c in cands)
        + f". Set ${ENV_VAR} to the folder that holds strawberry_scheduling/, "
        "franka_rtp_promp/ and mujoco_menagerie/.")
  return None


def data_path(*parts: str, required: bool = True) -> pathlib.Path | None:
  """``data_root() / parts``, checked to exist when ``required``."""
  root = data_root(required=required)
  if root is None:
    return None
  p = root.joinpath(*parts)
  if required and not p.exists():
    raise DataNotFoundError(f"jaxpick: expected {p} inside the data folder {root}, it is missing.")
  return p if p.exists() else None
