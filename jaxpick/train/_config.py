"""Training configuration: a frozen dataclass, JSON config files and command-line overrides."""

from __future__ import annotations

import dataclasses
import json
import os
import pathlib
from typing import Any

from jaxpick.graphs import DEFAULT_STEP_FEATURES, GraphConfig, StepConfig
from jaxpick.models import GATScheduler, LossConfig, StepGAT

CONFIG_DIR = pathlib.Path(__file__).resolve().parents[2] / "configs"


@dataclasses.dataclass(frozen=True)
class TrainConfig:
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
  # model
  head: str = "pick"
  hidden: int = 16
  heads: int = 4
  num_layers: int = 2
  num_classes: int = 5
  dropout: float = 0.1
  attention_dropout: float = 0.0
  self_loops: bool = True
  use_edge_features: bool = True
  v2: bool = False
  head_alpha: float = 0.01
  head_beta: float = 1.0
  residual: bool = True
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
    object.__setattr__(self, "features", tuple(self.features))
    object.__setattr__(self, "step_features", tuple(self.step_features))
    object.__setattr__(self, "edge_features", tuple(self.edge_features))
    if self.beam_width < 1 or self.members < 1:
      raise ValueError(f"beam_width and members must be >= 1, got {self.beam_width}, "
                       f"{self.members}")
    if not 0 <= self.holdout_fraction < 1:
      raise ValueError(f"holdout_fraction must be in [0, 1), got {self.holdout_fraction}")
    if self.optimizer not in ("adam", "adamw"):
      raise ValueError(f"optimizer must be 'adam' or 'adamw', got {self.optimizer!r}")
    if self.schedule not in ("constant", "cosine"):
      raise ValueError(f"schedule must be 'constant' or 'cosine', got {self.schedule!r}")
    if self.decode not in ("all", "pick_one"):
      raise ValueError(f"decode must be 'all' or 'pick_one', got {self.decode!r}")
    if self.select_metric not in ("first_pick_accuracy", "kendall_tau", "loss"):
      raise ValueError(f"select_metric must be first_pick_accuracy, kendall_tau or loss, "
                       f"got {self.select_metric!r}")
    if self.epochs < 1 or self.batch_size < 1 or self.eval_every < 1:
      raise ValueError("epochs, batch_size and eval_every must be >= 1")
    self.graph_config()   # validates features / topology
    self.model()
    self.step_config()    # validates the step features

  def graph_config(self) -> GraphConfig:
    return GraphConfig(features=self.features, topology=self.topology, k=self.k,
                       edge_scale=self.edge_scale)

  def model(self) -> GATScheduler:
    from jaxpick.models import HEADS
    if self.head not in HEADS:
      raise ValueError(f"unknown head {self.head!r}; known: {HEADS}")
    return GATScheduler(
        head=self.head, hidden=self.hidden, heads=self.heads, num_layers=self.num_layers,
        num_classes=self.num_classes, dropout=self.dropout,
        attention_dropout=self.attention_dropout, add_self_loops=self.self_loops,
        use_edge_features=self.use_edge_features, v2=self.v2, head_alpha=self.head_alpha,
        head_beta=self.head_beta, residual=self.residual)

  def step_config(self) -> StepConfig:
    return StepConfig(features=self.step_features, edge_features=self.edge_features,
                      context=self.context_nodes, unripe=self.unripe_nodes)

  def step_model(self) -> StepGAT:
    return StepGAT(hidden=self.hidden, heads=self.heads, num_layers=self.num_layers,
                   dropout=self.dropout, attention_dropout=self.attention_dropout, v2=self.v2,
                   self_loops=self.self_loops, use_edge_features=self.use_edge_features)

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


def config_from_dict(d: dict[str, Any], *, source: str = "config") -> TrainConfig:
  """A :class:`TrainConfig` from a dict; unknown keys raise ``ValueError`` naming them."""
  fields = {f.name for f in dataclasses.fields(TrainConfig)}
  bad = sorted(set(d) - fields)
  if bad:
    raise ValueError(f"{source}: unknown config keys {bad}")
  return TrainConfig(**d)


def load_config(path: str | os.PathLike | None = None,
                overrides: list[str] | tuple[str, ...] = ()) -> TrainConfig:
  """Reads a JSON config file (``None``: the defaults) and applies ``key=value`` overrides.

  Values are parsed as JSON when possible (``lr=3e-3``, ``features=["box","ripe"]``,
  ``budget_slack=null``), else taken as strings (``head=listwise``).

  Raises:
    ValueError: unreadable file, unknown keys or a malformed override (naming it).
  """
  d: dict[str, Any] = {}
  src = "defaults"
  if path is not None:
    p = pathlib.Path(path)
    if not p.exists() and (CONFIG_DIR / p).exists():
      p = CONFIG_DIR / p
    try:
      d = json.loads(p.read_text())
    except (OSError, json.JSONDecodeError) as e:
      raise ValueError(f"{p}: cannot read config ({e})") from e
    if not isinstance(d, dict):
      raise ValueError(f"{p}: a config file holds one JSON object")
    d.pop("_comment", None)
    src = str(p)
  for o in overrides:
    if "=" not in o:
      raise ValueError(f"override {o!r}: expected key=value")
    k, v = o.split("=", 1)
    try:
      d[k.strip()] = json.loads(v)
    except json.JSONDecodeError:
      d[k.strip()] = v
  return config_from_dict(d, source=src)
