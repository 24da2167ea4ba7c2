"""Config files of every jaxpick command, below every package: where the shipped ones are,
the one error type, reading one file and parsing one ``--set KEY=VALUE``.

Light on purpose (no JAX): the commands import it before they parse their arguments.
:mod:`jaxpick.train` re-exports these names (``jaxpick.train.ConfigError``, ...).
"""

from __future__ import annotations

import json
import os
import pathlib
from typing import Any


def _config_dir() -> pathlib.Path:
  """The shipped configs: ``jaxpick/configs`` in an installed wheel, else the clone's ``configs/``.

  ``pyproject.toml`` maps the clone's top-level ``configs/`` folder onto the package
  ``jaxpick.configs``, so the clone's folder is the one source of truth for both.
  """
  here = pathlib.Path(__file__).resolve().parent
  for c in (here / "configs", here.parent / "configs"):
    if (c / "default.json").is_file():
      return c
  return here.parent / "configs"


CONFIG_DIR = _config_dir()


class ConfigError(ValueError):
  """A config value that is unknown, mistyped or out of range.

  The message is one line naming the source (the config file, ``--set`` or ``TrainConfig``),
  the field and the value.
  """


def read_config_file(path: str | os.PathLike, *, error: type[Exception] = ConfigError,
                     shipped: bool = True, what: str = "a config file") -> tuple[dict, str]:
  """The JSON object of a config file and the file's name (its ``_comment`` key dropped).

  Args:
    path: a file, or (``shipped``) the name of one shipped in ``configs/``.
    error: the exception raised (``ConfigError``; a checkpoint reader passes its own).
    shipped: also look in :data:`CONFIG_DIR`.
    what: how the file is named in the messages.

  Raises:
    error: no such file, unreadable, not JSON, or not one JSON object; one line naming it.
  """
  p = pathlib.Path(path)
  if shipped and not p.exists() and (CONFIG_DIR / p).exists():
    p = CONFIG_DIR / p
  if not p.is_file():
    names = ", ".join(sorted(c.name for c in CONFIG_DIR.glob("*.json")))
    raise error(f"{p}: config file not found" + (f" (shipped configs: {names or 'none'})"
                                                  if shipped else ""))
  try:
    d = json.loads(p.read_text(encoding="utf-8"))
  except (OSError, UnicodeDecodeError, json.JSONDecodeError) as e:
    raise error(f"{p}: cannot read config ({e})") from e
  if not isinstance(d, dict):
    raise error(f"{p}: {what} holds one JSON object, got {type(d).__name__}")
  d.pop("_comment", None)
  return d, str(p)


def parse_override(o: str) -> tuple[str, Any]:
  """``(key, value)`` of one ``--set KEY=VALUE``: the value parsed as JSON when it is JSON
  (``3e-3``, ``["box","ripe"]``, ``null``, ``true``), else taken as a string (``listwise``).

  Raises:
    ConfigError: no ``=`` (one line naming the override).
  """
  if not isinstance(o, str) or "=" not in o:
    raise ConfigError(f"--set {o}: expected KEY=VALUE")
  k, v = (t.strip() for t in o.split("=", 1))
  try:
    return k, json.loads(v)
  except json.JSONDecodeError:
    return k, v
