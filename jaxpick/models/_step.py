"""The sequential scheduler's network: a residual GAT over a step graph, one score per node.

``encoder -> [GAT -> ReLU -> Dropout, + skip] x L -> MLP head``:

- encoder: ``Dense(H*C) -> ReLU`` of the step features (one embedding per node);
- each of the ``L`` blocks adds ``Dropout(ReLU(GATConv(h)))`` to ``h`` (a residual GAT: the
  node keeps its own features while it attends to the berries around it; a plain GAT stack
  averages them away);
- head: ``Dense(H*C) -> ReLU -> Dense(1)``: the node's score; a softmax over the step's
  pickable nodes gives the next pick (the ``pick`` head and loss of :mod:`jaxpick.models`).

``num_layers = 0`` leaves out every attention layer: the same network without message
passing, the ablation that tells what the graph adds.
"""

from __future__ import annotations

import flax.linen as nn
import jraph

from jaxpick.models._gat import GATConv
from jaxpick.types import Array


class StepGAT(nn.Module):
  """Scores the nodes of step graphs (:func:`jaxpick.graphs.teacher_forcing_graphs`,
  :func:`jaxpick.graphs.dense_step_graph`).

  Attributes:
    hidden: channels per head C.
    heads: attention heads H (node embeddings have H*C channels).
    num_layers: residual GAT blocks L (0: no message passing).
    dropout: dropout after every block and in the head.
    attention_dropout: dropout on the attention weights.
    v2: GATv2 attention.
    use_edge_features: feed the edge features to the attention logits.
    self_loops: self loops in every GAT layer.
  """
  hidden: int = 16
  heads: int = 4
  num_layers: int = 2
  dropout: float = 0.1
  attention_dropout: float = 0.0
  v2: bool = False
  use_edge_features: bool = True
  self_loops: bool = True
  head: str = "pick"   # the loss / decoding head of jaxpick.models (always "pick")

  def out_dim(self) -> int:
    return 1

  @nn.compact
  def __call__(self, graph: jraph.GraphsTuple, *, deterministic: bool = True) -> Array:
    """``(N, 1)`` node scores of a (padded) batch of step graphs.

    ``graph.edges`` is ``{"e": (E, D), "mask": (E,) bool}``: edges with mask False (and
    jraph's padding edges) carry no message.
    """
    if self.hidden < 1 or self.heads < 1 or self.num_layers < 0:
      raise ValueError(f"StepGAT: hidden and heads must be >= 1 and num_layers >= 0, got "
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
    # No bias: a softmax over a step's nodes is shift-invariant, so a bias would get only
    # rounding-noise gradients (which Adam would turn into full-size steps).
    return nn.Dense(1, use_bias=False, name="head_out")(h)
