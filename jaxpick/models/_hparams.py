"""The GAT schedulers' hyperparameters: one frozen dataclass, shared.

:class:`GATScheduler`, its dense twin :class:`DenseGATScheduler` and the sequential
:class:`StepGAT` take one ``hp: GATHyperparams`` attribute; :class:`jaxpick.train.TrainConfig`
inherits these fields (and their defaults) from it, so a config's ``hidden`` is the model's
``hidden`` by construction.
"""

from __future__ import annotations

import dataclasses

from jaxpick._config import Config, field

HEADS = ("first", "order_class", "easiness", "pick", "listwise")


@dataclasses.dataclass(frozen=True)
class GATHyperparams(Config):
  """Hyperparameters of a GAT scheduler.

  Attributes:
    head: ``"first"`` (one logit per node, sigmoid/BCE), ``"order_class"`` (``num_classes``
      logits per node, CE), ``"easiness"`` (one score through ``leaky_head``, MSE), ``"pick"``
      (one score, softmax over a graph's ripe nodes) or ``"listwise"`` (Plackett-Luce). The
      sequential :class:`StepGAT` always scores with ``"pick"``.
    hidden: channels per head of the hidden layers.
    heads: attention heads of every layer.
    num_layers: GAT layers (>= 2 for the static schedulers; residual blocks, >= 0, for
      :class:`StepGAT`).
    num_classes: classes of ``"order_class"``.
    dropout: feature dropout after the hidden layers.
    attention_dropout: dropout on the attention weights.
    self_loops: self loops in every GAT layer.
    use_edge_features: feed the edge features to the attention logits.
    v2: GATv2 attention.
    head_alpha, head_beta: slopes of ``leaky_head`` (the easiness head).
    residual: a Dense skip of the input features to the final score (static schedulers; off in
      the source).

  The defaults are jaxpick's (those of ``TrainConfig``); :data:`SOURCE_HPARAMS` are the
  source's (hidden 8, 5 heads, dropout 0.2, no residual, the first-to-pick head).
  """
  head: str = field("pick", "str", choices=HEADS)
  hidden: int = field(16, "int", 1, 4096)
  heads: int = field(4, "int", 1, 64)
  num_layers: int = field(2, "int", 0, 32)   # >= 2 for the static GAT (TrainConfig checks)
  num_classes: int = field(5, "int", 2, 64)
  dropout: float = field(0.1, "float", 0.0, 1.0, high_open=True)
  attention_dropout: float = field(0.0, "float", 0.0, 1.0, high_open=True)
  self_loops: bool = field(True, "bool")
  use_edge_features: bool = field(True, "bool")
  v2: bool = field(False, "bool")
  head_alpha: float = field(0.01, "float", -1e3, 1e3)
  head_beta: float = field(1.0, "float", -1e3, 1e3)
  residual: bool = field(True, "bool")


SOURCE_HPARAMS = GATHyperparams(head="first", hidden=8, heads=5, dropout=0.2, residual=False)


def hparams_of(obj) -> GATHyperparams:
  """The :class:`GATHyperparams` part of a config (any object with those attributes)."""
  return GATHyperparams(**{f.name: getattr(obj, f.name)
                           for f in dataclasses.fields(GATHyperparams)})
