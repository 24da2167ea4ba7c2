"""Training configuration: a frozen dataclass, JSON config files and command-line overrides.

The mechanism (:class:`jaxpick._config.Config`: field specs, ``--set``, the one
:class:`ConfigError`) is shared with every other config; this module holds the GAT run's fields.
"""

from __future__ import annotations

import dataclasses
import os

from jaxpick._config import FieldSpec, OptimConfig, field
from jaxpick.graphs import (DEFAULT_STEP_FEATURES, EDGE_FEATURES, NODE_FEATURES, STEP_FEATURES,
                            TOPOLOGIES, GraphConfig, StepConfig)
from jaxpick.models import GATHyperparams, GATScheduler, LossConfig, StepGAT, hparams_of

DEFAULT_CONFIG = "default.json"
"""The file :func:`load_config` reads when no path is given (the best default)."""


@dataclasses.dataclass(frozen=True)
class TrainConfig(OptimConfig, GATHyperparams):
  """Everything a training run depends on (written as JSON beside its checkpoints).

  Data: ``train_instances``/``train_unripe`` and ``val_instances``/``val_unripe`` are COCO
  files; ``None`` means the bundled real data (``jaxpick.data.real_data_paths``). A fraction
  ``holdout_fraction`` of the training scenes (chosen by ``split_seed``) is held out for early
  stopping and model selection; the validation split is only *reported*. The model fields
  are :class:`jaxpick.models.GATHyperparams`'s, the optimiser's
  :class:`jaxpick._config.OptimConfig`'s (inherited, with their defaults and specs).
  """
  # data
  train_instances: str | None = field(None, "path", optional=True)
  train_unripe: str | None = field(None, "path", optional=True)
  val_instances: str | None = field(None, "path", optional=True)
  val_unripe: str | None = field(None, "path", optional=True)
  holdout_fraction: float = field(0.2, "float", 0.0, 1.0, low_open=True, high_open=True)
  split_seed: int = field(0, "int", 0, 2**32 - 1)
  # graphs
  features: tuple[str, ...] = field(("box", "occlusion", "leaf", "ripe", "occ_onehot", "min_dist",
                                     "min_dist_rank", "n_ripe", "easiness", "minmax_rank"),
                                    "names", choices=tuple(NODE_FEATURES))
  topology: str = field("full", "str", choices=tuple(TOPOLOGIES))
  k: int = field(3, "int", 1, 64)
  edge_scale: str = field("diagonal", "str", choices=("diagonal", "bigi"))
  # loss
  pos_weight: float = field(1.0, "float", 0.0, 1e6, low_open=True)
  first_two_positive: bool = field(False, "bool")
  pick_temperature: float = field(0.0, "float", 0.0, 1e6)
  listwise_weight: float = field(0.0, "float", 0.0, 1e6)
  # optimisation (besides OptimConfig's)
  optimizer: str = field("adamw", "str", choices=("adam", "adamw"))
  schedule: str = field("cosine", "str", choices=("constant", "cosine"))
  budget_slack: float | None = field(1.25, "float", 1.0, 100.0, optional=True)
  epochs: int = field(60, "int", 1, 10**6)
  eval_every: int = field(1, "int", 1, 10**6)
  patience: int = field(15, "int", 1, 10**6)
  select_metric: str = field("first_pick_accuracy", "str",
                             choices=("first_pick_accuracy", "kendall_tau", "loss"))
  data_parallel: bool = field(False, "bool")
  # the sequential (next-pick) scheduler: a StepGAT on step graphs, teacher forcing, greedy /
  # beam decoding (jaxpick.train.train_sequential); the fields above that it uses: hidden,
  # heads, num_layers, dropout, attention_dropout, v2, self_loops, use_edge_features and the
  # optimisation fields (no early stopping: a fixed number of epochs).
  sequential: bool = field(False, "bool")
  step_features: tuple[str, ...] = field(DEFAULT_STEP_FEATURES, "names",
                                         choices=tuple(STEP_FEATURES))
  edge_features: tuple[str, ...] = field(("dist", "offset"), "names",
                                         choices=tuple(EDGE_FEATURES))
  context_nodes: bool = field(False, "bool")
  unripe_nodes: bool = field(True, "bool")
  beam_width: int = field(1, "int", 1, 64)
  # False: the static ablation, one forward pass at step 0 orders all
  recompute: bool = field(True, "bool")
  members: int = field(1, "int", 1, 256)
  train_on_val: bool = field(False, "bool")
  # decoding / evaluation
  decode: str = field("all", "str", choices=("all", "pick_one"))
  n_shuffles: int = field(20, "int", 1, 10**5)
  progress: bool = field(True, "bool")
  plots: bool = field(True, "bool")
  baselines: bool = field(True, "bool")

  @classmethod
  def cross_check(cls, values):
    """The static GAT needs two or more layers; the sequential one also runs with 0 or 1."""
    if not values["sequential"] and values["num_layers"] < 2:
      return "num_layers", ("must be an integer in [2, 32] for the static GAT (0 and 1 only "
                            "with sequential=true)")
    return None

  def graph_config(self) -> GraphConfig:
    return GraphConfig(features=self.features, topology=self.topology, k=self.k,
                       edge_scale=self.edge_scale)

  def model(self) -> GATScheduler:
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


FIELDS: dict[str, FieldSpec] = TrainConfig.specs()
"""Type and range of every :class:`TrainConfig` field (from the fields' declarations)."""

config_from_dict = TrainConfig.from_dict
"""``config_from_dict(d, *, source=None, sources=None)``:
:meth:`jaxpick._config.Config.from_dict`."""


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
  return TrainConfig.load(path, overrides)
