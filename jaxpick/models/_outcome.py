"""The outcome scorer: the sequential scheduler's residual GAT with three outcome heads.

``encoder -> [GAT -> ReLU -> Dropout, + skip] x L -> Dense -> ReLU -> Dense(3)``, the
:class:`jaxpick.models.StepGAT` trunk with a biased three-channel output per node:

- channel 0: the logit of the clean-pick probability of picking this berry now;
- channel 1: the expected number of other ripe berries it damages or loses;
- channel 2: the expected summed displacement of the other berries, in decimetres.

A scheduler picks the pickable node of the largest
``sigmoid(s0) - harm_weight * s1 - disturbance_weight * s2 / 10`` (one forward pass per pick).
Pretraining on human orders uses channel 0 alone with the ``pick`` head's softmax loss.
"""

from __future__ import annotations

import flax.linen as nn
import jraph

from jaxpick.models._gat import GATConv
from jaxpick.types import Array

OUTCOME_CHANNELS = ("clean_logit", "ripe_harmed", "disturbance_dm")


class OutcomeGAT(nn.Module):
  """Per-node outcome predictions ``(N, 3)`` of (padded) step graphs.

  Attributes: as :class:`jaxpick.models.StepGAT` (hidden, heads, num_layers, dropout,
  attention_dropout, v2, use_edge_features, self_loops).
  """
  hidden: int = 16
  heads: int = 4
  num_layers: int = 2
  dropout: float = 0.1
  attention_dropout: float = 0.0
  v2: bool = False
  use_edge_features: bool = True
  self_loops: bool = True

  @nn.compact
  def __call__(self, graph: jraph.GraphsTuple, *, deterministic: bool = True) -> Array:
    """``(N, 3)`` node outputs; ``graph.edges`` is ``{"e": (E, D), "mask": (E,) bool}``."""
    if self.hidden < 1 or self.heads < 1 or self.num_layers < 0:
      raise ValueError(f"OutcomeGAT: hidden and heads must be >= 1 and num_layers >= 0, got "
                       f"hidden={self.hidden}, heads={self.heads}, num_layers={self.num_layers}")
    width = self.hidden * self.heads
    emask = jraph.get_edge_padding_mask(graph)
    edges = graph.edges
    if isinstance(edges, dict):
      emask = emask & edges["mask"]
      edges = edges["e"]
    edges = edges if self.use_edge_features else None
    h = nn.relu(nn.Dense(width, name="encoder")(graph.nodes["x"]))
    for i in range(self.num_layers):
      m = GATConv(self.hidden, heads=self.heads, concat=True,
                  attention_dropout=self.attention_dropout, add_self_loops=self.self_loops,
                  v2=self.v2, name=f"conv{i + 1}")(h, graph.senders, graph.receivers, edges,
                                                   emask, deterministic=deterministic)
      h = h + nn.Dropout(self.dropout)(nn.relu(m), deterministic=deterministic)
    h = nn.relu(nn.Dense(width, name="head_hidden")(h))
    h = nn.Dropout(self.dropout)(h, deterministic=deterministic)
    return nn.Dense(len(OUTCOME_CHANNELS), name="head_out")(h)
