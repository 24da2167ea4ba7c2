"""jaxpick's one config mechanism: every command and run config goes through it.

A config is a JSON file (a path, or the name of one shipped in ``configs/``) plus
``--set KEY=VALUE`` overrides. :func:`check_values` checks and converts every value with its
key's check, and raises the one error type, :class:`ConfigError`, in one line naming the file
(or ``--set``), the key and the value; an unknown key gets a ``did you mean``. The schema of
a key is either a :class:`FieldSpec` (type and range) on a field of a :class:`Config`
dataclass (``TrainConfig``, ``OutcomeTrainConfig``, ``DeepProMPConfig``; the optimiser
fields are :class:`OptimConfig`'s) or, for the commands' run configs, the argparse option
itself (``jaxpick/cli/_runconfig.py``). docs/guide.md says why this is not a library.

Light on purpose (stdlib only, no JAX): the commands import it before they parse arguments.
"""

from __future__ import annotations

import dataclasses
import difflib
import json
import math
import numbers
import os
import pathlib
from collections.abc import Callable, Mapping, Sequence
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

  The message is one line naming the source (the config file, ``--set`` or the
  config class), the key and the value.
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


def parse_overrides(overrides: Sequence[str]) -> tuple[dict[str, Any], dict[str, str]]:
  """``({key: value}, {key: "--set"})`` of ``--set KEY=VALUE`` overrides (the last one wins):
  the values and their source for :func:`check_values` (``"--set: hidden=0: must be ..."``)."""
  values, sources = {}, {}
  for o in overrides:
    k, values[k] = parse_override(o)
    sources[k] = "--set"
  return values, sources


def _shown(v: Any) -> str:
  try:
    return json.dumps(v)
  except (TypeError, ValueError):
    return repr(v)


def check_values(values: Mapping[str, Any], checks: Mapping[str, Callable[[Any], Any]],
                 source: str, sources: Mapping[str, str] | None = None) -> dict[str, Any]:
  """``values``, each converted by its key's check: the one place config values are checked.

  Args:
    values: key -> value (JSON types).
    checks: key -> a function returning the converted value or raising ``ValueError(why)``.
    source: where the values come from, named in the messages (a file, a class name).
    sources: per-key sources overriding ``source`` (``"--set"``).

  Raises:
    ConfigError: ``"<source>: unknown config key 'hiden' (did you mean 'hidden'?)"`` or
      ``"<source>: hidden=0: must be an integer in [1, 4096]"``.
  """
  out = {}
  for k, v in values.items():
    where = (sources or {}).get(k, source)
    if k not in checks:
      hint = difflib.get_close_matches(k, list(checks), 1)
      raise ConfigError(f"{where}: unknown config key {k!r}"
                        + (f" (did you mean {hint[0]!r}?)" if hint else ""))
    try:
      out[k] = checks[k](v)
    except ValueError as e:
      raise ConfigError(f"{where}: {k}={_shown(v)}: {e}") from None
  return out


@dataclasses.dataclass(frozen=True)
class FieldSpec:
  """Type and range of one config field; called on a value, returns it normalised.

  Attributes:
    kind: ``"int"``, ``"float"``, ``"bool"``, ``"str"`` (a name from ``choices``), ``"path"``
      (a file name), ``"names"`` (a non-empty list of distinct names from ``choices``) or
      ``"ints"`` (a non-empty list of integers in ``[low, high]``).
    low, high: inclusive bounds of numbers (``None``: unbounded).
    low_open: ``low`` itself is excluded.
    high_open: ``high`` itself is excluded.
    choices: allowed names (``"str"`` and ``"names"``).
    optional: ``None`` (JSON ``null``) is allowed.
  """
  kind: str
  low: float | None = None
  high: float | None = None
  low_open: bool = False
  high_open: bool = False
  choices: tuple[str, ...] = ()
  optional: bool = False

  def describe(self) -> str:
    """The rule in words, e.g. ``an integer in [1, 4096]``."""
    def num(x):
      return str(int(x)) if float(x).is_integer() and abs(x) < 1e15 else f"{x:g}"
    what = {"int": "an integer", "float": "a number", "bool": "true or false",
            "str": "one of " + ", ".join(map(repr, self.choices)), "path": "a file name",
            "names": "a non-empty list of distinct names from " + ", ".join(self.choices),
            "ints": "a non-empty list of integers"}[self.kind]
    if self.kind in ("int", "float", "ints") and (self.low is not None or self.high is not None):
      if self.high is None:
        what += f" {'>' if self.low_open else '>='} {num(self.low)}"
      elif self.low is None:
        what += f" {'<' if self.high_open else '<='} {num(self.high)}"
      else:
        what += (f" in {'(' if self.low_open else '['}{num(self.low)}, {num(self.high)}"
                 f"{')' if self.high_open else ']'}")
    return what + (" (or null)" if self.optional else "")

  def __call__(self, value: Any) -> Any:
    """``value`` normalised (ints as int, lists as tuples), or ``ValueError(why)``."""
    bad = ValueError(f"must be {self.describe()}")
    if value is None:
      if self.optional:
        return None
      raise bad
    k = self.kind
    if k == "bool":
      if not isinstance(value, bool):
        raise bad
      return value
    if k in ("int", "float"):
      if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise bad
      v = float(value)
      if not math.isfinite(v) or (k == "int" and v != int(v)):
        raise bad
      v = int(value) if k == "int" else v
      lo_bad = self.low is not None and (v <= self.low if self.low_open else v < self.low)
      hi_bad = self.high is not None and (v >= self.high if self.high_open else v > self.high)
      if lo_bad or hi_bad:
        raise bad
      return v
    if k == "path":
      if not isinstance(value, (str, os.PathLike)) or not os.fspath(value).strip():
        raise bad
      return os.fspath(value)
    if k == "str":
      if not isinstance(value, str) or value not in self.choices:
        hint = difflib.get_close_matches(str(value), self.choices, 1)
        raise ValueError(f"{bad}" + (f" (did you mean {hint[0]!r}?)" if hint else ""))
      return value
    if isinstance(value, str) or not isinstance(value, (list, tuple)) or not value:
      raise bad
    if k == "ints":
      try:
        return tuple(FieldSpec("int", self.low, self.high)(v) for v in value)
      except ValueError:
        raise bad from None
    if k == "names":
      if not all(isinstance(v, str) for v in value):
        raise bad
      unknown = [v for v in value if v not in self.choices]
      if unknown:
        raise ValueError(f"unknown names {unknown}; known: {', '.join(self.choices)}")
      dup = sorted({v for v in value if list(value).count(v) > 1})
      if dup:
        raise ValueError(f"names listed twice: {dup}")
      return tuple(value)
    raise AssertionError(k)


def field(default: Any, kind: str, *args, **kw) -> Any:
  """A dataclass field of a :class:`Config` with its :class:`FieldSpec` (``FieldSpec(kind,
  *args, **kw)``), e.g. ``hidden: int = field(16, "int", 1, 4096)``."""
  return dataclasses.field(default=default, metadata={"spec": FieldSpec(kind, *args, **kw)})


@dataclasses.dataclass(frozen=True)
class Config:
  """Base of jaxpick's typed configs: frozen dataclasses whose fields carry a :class:`FieldSpec`.

  Every field is checked (and normalised: lists become tuples) when an instance is made; a
  field redeclared in a subclass to change its default keeps the spec of its first
  declaration. :meth:`cross_check` adds the checks that involve several fields.
  """

  def __post_init__(self):
    name = type(self).__name__
    values = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}
    for k, v in check_values(values, self.specs(), name).items():
      object.__setattr__(self, k, v)
    self._raise_cross(vars(self), name, {})

  @classmethod
  def specs(cls) -> dict[str, FieldSpec]:
    """Every field's spec: the nearest declaration that has one."""
    out = {}
    for c in reversed(cls.__mro__):
      for f in getattr(c, "__dataclass_fields__", {}).values():
        if "spec" in f.metadata:
          out[f.name] = f.metadata["spec"]
    return out

  @classmethod
  def cross_check(cls, values: dict[str, Any]) -> tuple[str, str] | None:
    """``(key, why)`` if the (checked) field values do not go together, else None."""
    del values
    return None

  @classmethod
  def _raise_cross(cls, values: dict, source: str, sources: Mapping[str, str]) -> None:
    bad = cls.cross_check(values)
    if bad:
      k, why = bad
      raise ConfigError(f"{sources.get(k, source)}: {k}={_shown(values[k])}: {why}")

  @classmethod
  def from_dict(cls, d: dict[str, Any], *, source: str | None = None,
                sources: Mapping[str, str] | None = None):
    """An instance from a dict (missing keys keep the defaults).

    Raises:
      ConfigError: not a dict, an unknown key or a bad value, in one line naming ``source``
        (or the key's entry of ``sources``), the key and the value.
    """
    source = source or cls.__name__
    if not isinstance(d, dict):
      raise ConfigError(f"{source}: a config holds one JSON object, got {type(d).__name__}")
    checked = check_values(d, cls.specs(), source, sources)
    defaults = {f.name: f.default for f in dataclasses.fields(cls)}
    cls._raise_cross({**defaults, **checked}, source, sources or {})
    return cls(**checked)

  @classmethod
  def load(cls, path: str | os.PathLike | None, overrides: Sequence[str] = ()):
    """A config file (a path or a shipped name; ``None``: the defaults) and ``--set``
    overrides (:func:`parse_override`).

    Raises:
      ConfigError: unreadable file, unknown key, malformed override or bad value, in one
        line naming the file (or ``--set KEY=VALUE``), the key and the value.
    """
    d, src = read_config_file(path) if path is not None else ({}, f"{cls.__name__} defaults")
    sets, sources = parse_overrides(overrides)
    return cls.from_dict({**d, **sets}, source=src, sources=sources)

  def to_dict(self) -> dict[str, Any]:
    """The fields as JSON types (tuples as lists): what is written beside a checkpoint."""
    return {k: list(v) if isinstance(v, tuple) else v for k, v in dataclasses.asdict(self).items()}

  def replace(self, **kw):
    return dataclasses.replace(self, **kw)


@dataclasses.dataclass(frozen=True)
class OptimConfig(Config):
  """The fields every training config shares (GAT, outcome scorer, d-PMP), defined once.

  Attributes:
    learning_rate: peak learning rate (after ``warmup_steps`` linear warm-up steps).
    weight_decay: AdamW's decoupled weight decay.
    warmup_steps: linear warm-up steps.
    grad_clip: global-norm gradient clipping (0: none).
    batch_size: graphs or samples per step.
    seed: the run's root random key.
  """
  learning_rate: float = field(3e-3, "float", 0.0, 10.0, low_open=True)
  weight_decay: float = field(1e-4, "float", 0.0, 10.0)
  warmup_steps: int = field(20, "int", 0, 10**7)
  grad_clip: float = field(1.0, "float", 0.0, 1e6)
  batch_size: int = field(32, "int", 1, 65536)
  seed: int = field(0, "int", 0, 2**31 - 1)
