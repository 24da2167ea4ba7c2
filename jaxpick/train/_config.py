"""Training configuration: a frozen dataclass, JSON config files and command-line overrides."""

from __future__ import annotations

import dataclasses
import difflib
import json
import math
import numbers
import os
from typing import Any

from jaxpick._config import ConfigError, parse_override, read_config_file
from jaxpick.graphs import DEFAULT_STEP_FEATURES, GraphConfig, StepConfig
from jaxpick.models import GATHyperparams, GATScheduler, LossConfig, StepGAT, hparams_of


DEFAULT_CONFIG = "default.json"
"""The file :func:`load_config` reads when no path is given (the best default)."""


@dataclasses.dataclass(frozen=True)
class TrainConfig(GATHyperparams):
  """Everything a training run depends on (written as JSON beside its checkpoints).

  Data: ``train_instances``/``train_unripe`` and ``val_instances``/``val_unripe`` are COCO
  files; ``None`` means the bundled real data (``jaxpick.data.real_data_paths``). A fraction
  ``holdout_fraction`` of the training scenes (chosen by ``split_seed``) is held out for early
  stopping and model selection; the validation split is only *reported*.
  """
  # data
  train_instances: str | None = None
  train_unripe: str | None = None
  val_instances: str | None = None
  val_unripe: str | None = None
  holdout_fraction: float = 0.2
  split_seed: int = 0
  # graphs
  features: tuple[str, ...] = ("box", "occlusion", "leaf", "ripe", "occ_onehot", "min_dist",
                               "min_dist_rank", "n_ripe", "easiness", "minmax_rank")
  topology: str = "full"
  k: int = 3
  edge_scale: str = "diagonal"
  # model: the fields of jaxpick.models.GATHyperparams (inherited, with their defaults)
  # loss
  pos_weight: float = 1.0
  first_two_positive: bool = False
  pick_temperature: float = 0.0
  listwise_weight: float = 0.0
  # optimisation
  optimizer: str = "adamw"
  learning_rate: float = 3e-3
  weight_decay: float = 1e-4
  schedule: str = "cosine"
  warmup_steps: int = 20
  grad_clip: float = 1.0
  batch_size: int = 32
  budget_slack: float | None = 1.25
  epochs: int = 60
  eval_every: int = 1
  patience: int = 15
  select_metric: str = "first_pick_accuracy"
  seed: int = 0
  data_parallel: bool = False
  # the sequential (next-pick) scheduler: a StepGAT on step graphs, teacher forcing, greedy /
  # beam decoding (jaxpick.train.train_sequential); the fields above that it uses: hidden,
  # heads, num_layers, dropout, attention_dropout, v2, self_loops, use_edge_features and the
  # optimisation fields (no early stopping: a fixed number of epochs).
  sequential: bool = False
  step_features: tuple[str, ...] = DEFAULT_STEP_FEATURES
  edge_features: tuple[str, ...] = ("dist", "offset")
  context_nodes: bool = False
  unripe_nodes: bool = True
  beam_width: int = 1
  recompute: bool = True    # False: the static ablation, one forward pass at step 0 orders all
  members: int = 1
  train_on_val: bool = False
  # decoding / evaluation
  decode: str = "all"
  n_shuffles: int = 20
  progress: bool = True
  plots: bool = True
  baselines: bool = True

  def __post_init__(self):
    for f in dataclasses.fields(self):
      object.__setattr__(self, f.name, FIELDS[f.name].check(f.name, getattr(self, f.name),
                                                            "TrainConfig"))
    _check_layers(self.sequential, self.num_layers, "TrainConfig")

  def graph_config(self) -> GraphConfig:
    return GraphConfig(features=self.features, topology=self.topology, k=self.k,
                       edge_scale=self.edge_scale)

  def model(self) -> GATScheduler:
    from jaxpick.models import HEADS
    if self.head not in HEADS:
      raise ValueError(f"unknown head {self.head!r}; known: {HEADS}")
    return GATScheduler(hp=hparams_of(self))

  def step_config(self) -> StepConfig:
    return StepConfig(features=self.step_features, edge_features=self.edge_features,
                      context=self.context_nodes, unripe=self.unripe_nodes)

  def step_model(self) -> StepGAT:
    return StepGAT(hp=hparams_of(self))

  def loss_config(self) -> LossConfig:
    return LossConfig(head=self.head, pos_weight=self.pos_weight,
                      first_two_positive=self.first_two_positive, num_classes=self.num_classes,
                      pick_temperature=self.pick_temperature,
                      listwise_weight=self.listwise_weight)

  def to_dict(self) -> dict[str, Any]:
    d = dataclasses.asdict(self)
    d["features"] = list(self.features)
    d["step_features"] = list(self.step_features)
    d["edge_features"] = list(self.edge_features)
    return d

  def replace(self, **kw) -> "TrainConfig":
    return dataclasses.replace(self, **kw)


@dataclasses.dataclass(frozen=True)
class FieldSpec:
  """Type and range of one :class:`TrainConfig` field.

  Attributes:
    kind: ``"int"``, ``"float"``, ``"bool"``, ``"str"`` (a name from ``choices``), ``"path"``
      (a file name) or ``"names"`` (a non-empty list of distinct names from ``choices``).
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
            "names": "a non-empty list of distinct names from " + ", ".join(self.choices)
            }[self.kind]
    if self.kind in ("int", "float") and (self.low is not None or self.high is not None):
      if self.high is None:
        what += f" {'>' if self.low_open else '>='} {num(self.low)}"
      elif self.low is None:
        what += f" {'<' if self.high_open else '<='} {num(self.high)}"
      else:
        what += (f" in {'(' if self.low_open else '['}{num(self.low)}, {num(self.high)}"
                 f"{')' if self.high_open else ']'}")
    return what + (" (or null)" if self.optional else "")

  def check(self, name: str, value: Any, source: str) -> Any:
    """``value`` normalised (ints as int, lists as tuples), or :class:`ConfigError`."""
    shown = json.dumps(value) if _jsonable(value) else repr(value)

    def bad(why: str = ""):
      return ConfigError(f"{source}: {name}={shown}: {why or 'must be ' + self.describe()}")
    if value is None:
      if self.optional:
        return None
      raise bad()
    k = self.kind
    if k == "bool":
      if not isinstance(value, bool):
        raise bad()
      return value
    if k in ("int", "float"):
      if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise bad()
      v = float(value)
      if not math.isfinite(v):
        raise bad()
      if k == "int":
        if v != int(v):
          raise bad()
        v = int(value)
      lo_bad = self.low is not None and (v <= self.low if self.low_open else v < self.low)
      hi_bad = self.high is not None and (v >= self.high if self.high_open else v > self.high)
      if lo_bad or hi_bad:
        raise bad()
      return v
    if k == "path":
      if not isinstance(value, (str, os.PathLike)) or not os.fspath(value).strip():
        raise bad()
      return os.fspath(value)
    if k == "str":
      if not isinstance(value, str) or value not in self.choices:
        hint = difflib.get_close_matches(str(value), self.choices, 1)
        raise bad(f"must be {self.describe()}" + (f" (did you mean {hint[0]!r}?)" if hint else ""))
      return value
    if k == "names":
      if (isinstance(value, str) or not isinstance(value, (list, tuple)) or not value
          or not all(isinstance(v, str) for v in value)):
        raise bad()
      unknown = [v for v in value if v not in self.choices]
      if unknown:
        raise bad(f"unknown names {unknown}; known: {', '.join(self.choices)}")
      dup = sorted({v for v in value if list(value).count(v) > 1})
      if dup:
        raise bad(f"names listed twice: {dup}")
      return tuple(value)
    raise AssertionError(k)


def _jsonable(v) -> bool:
  try:
    json.dumps(v)
    return True
  except (TypeError, ValueError):
    return False


def _field_table() -> dict[str, FieldSpec]:
  from jaxpick.graphs import EDGE_FEATURES, NODE_FEATURES, STEP_FEATURES, TOPOLOGIES
  from jaxpick.models import HEADS
  F = FieldSpec
  path = F("path", optional=True)
  unit = F("float", 0.0, 1.0, high_open=True)   # a probability that is not 1
  return {
      "train_instances": path, "train_unripe": path, "val_instances": path, "val_unripe": path,
      "holdout_fraction": F("float", 0.0, 1.0, low_open=True, high_open=True),
      "split_seed": F("int", 0, 2**32 - 1),
      "features": F("names", choices=tuple(NODE_FEATURES)),
      "topology": F("str", choices=tuple(TOPOLOGIES)),
      "k": F("int", 1, 64),
      "edge_scale": F("str", choices=("diagonal", "bigi")),
      "head": F("str", choices=tuple(HEADS)),
      "hidden": F("int", 1, 4096),
      "heads": F("int", 1, 64),
      "num_layers": F("int", 0, 32),   # >= 2 for the static GAT (checked in TrainConfig)
      "num_classes": F("int", 2, 64),
      "dropout": unit, "attention_dropout": unit,
      "self_loops": F("bool"), "use_edge_features": F("bool"), "v2": F("bool"),
      "head_alpha": F("float", -1e3, 1e3), "head_beta": F("float", -1e3, 1e3),
      "residual": F("bool"),
      "pos_weight": F("float", 0.0, 1e6, low_open=True),
      "first_two_positive": F("bool"),
      "pick_temperature": F("float", 0.0, 1e6),
      "listwise_weight": F("float", 0.0, 1e6),
      "optimizer": F("str", choices=("adam", "adamw")),
      "learning_rate": F("float", 0.0, 10.0, low_open=True),
      "weight_decay": F("float", 0.0, 10.0),
      "schedule": F("str", choices=("constant", "cosine")),
      "warmup_steps": F("int", 0, 10**7),
      "grad_clip": F("float", 0.0, 1e6),
      "batch_size": F("int", 1, 65536),
      "budget_slack": F("float", 1.0, 100.0, optional=True),
      "epochs": F("int", 1, 10**6),
      "eval_every": F("int", 1, 10**6),
      "patience": F("int", 1, 10**6),
      "select_metric": F("str", choices=("first_pick_accuracy", "kendall_tau", "loss")),
      "seed": F("int", 0, 2**31 - 1),
      "data_parallel": F("bool"),
      "decode": F("str", choices=("all", "pick_one")),
      "n_shuffles": F("int", 1, 10**5),
      "progress": F("bool"), "plots": F("bool"), "baselines": F("bool"),
      "sequential": F("bool"),
      "step_features": F("names", choices=tuple(STEP_FEATURES)),
      "edge_features": F("names", choices=tuple(EDGE_FEATURES)),
      "context_nodes": F("bool"), "unripe_nodes": F("bool"),
      "beam_width": F("int", 1, 64),
      "recompute": F("bool"),
      "members": F("int", 1, 256),
      "train_on_val": F("bool"),
  }


FIELDS: dict[str, FieldSpec] = _field_table()
"""Type and range of every :class:`TrainConfig` field: the one place configs are checked."""


def _unknown_key(key: str, where: str) -> ConfigError:
  hint = difflib.get_close_matches(key, list(FIELDS), 1)
  return ConfigError(f"{where}: unknown config key {key!r}"
                     + (f" (did you mean {hint[0]!r}?)" if hint else ""))


def config_from_dict(d: dict[str, Any], *, source: str = "config",
                     sources: dict[str, str] | None = None) -> TrainConfig:
  """A :class:`TrainConfig` from a dict, every value checked against :data:`FIELDS`.

  Args:
    d: field values (JSON types; missing fields keep the dataclass defaults).
    source: where the values come from, named in error messages.
    sources: per-key sources overriding ``source`` (e.g. ``"--set hidden=0"``).

  Raises:
    ConfigError: an unknown key, a value of the wrong type or out of range; one line naming
      the source, the field and the value.
  """
  sources = sources or {}
  if not isinstance(d, dict):
    raise ConfigError(f"{source}: a config holds one JSON object, got {type(d).__name__}")
  checked = {}
  for k, v in d.items():
    where = sources.get(k, source)
    if k not in FIELDS:
      raise _unknown_key(k, where)
    checked[k] = FIELDS[k].check(k, v, where)
  _check_layers(checked.get("sequential", False), checked.get("num_layers", 2),
                sources.get("num_layers", source))
  return TrainConfig(**checked)


def _check_layers(sequential: bool, num_layers: int, source: str) -> None:
  """The static GAT needs two or more layers; the sequential one also runs with 0 or 1."""
  if not sequential and num_layers < 2:
    raise ConfigError(f"{source}: num_layers={num_layers}: must be an integer in [2, 32] for "
                      "the static GAT (0 and 1 only with sequential=true)")


def load_config(path: str | os.PathLike | None = DEFAULT_CONFIG,
                overrides: list[str] | tuple[str, ...] = ()) -> TrainConfig:
  """Reads a JSON config file and applies ``key=value`` overrides.

  Args:
    path: a config file, or the name of one shipped in ``configs/`` (``"tiny.json"``);
      default ``configs/default.json`` (the best default). ``None``: the dataclass defaults,
      which every config file overrides.
    overrides: ``key=value`` strings (``--set``). Values are parsed as JSON when possible
      (``learning_rate=3e-3``, ``features=["box","ripe"]``, ``budget_slack=null``), else
      taken as strings (``head=listwise``).

  Raises:
    ConfigError: unreadable file, unknown keys, a malformed override or a bad value, each in
      one line naming the file (or ``--set KEY=VALUE``), the field and the value.
  """
  d: dict[str, Any] = {}
  src = "TrainConfig defaults"
  if path is not None:
    d, src = read_config_file(path)
  sources = {}
  for o in overrides:
    k, d[k] = parse_override(o)
    if k not in FIELDS:
      raise _unknown_key(k, f"--set {o}")
    sources[k] = "--set"
  return config_from_dict(d, source=src, sources=sources)
