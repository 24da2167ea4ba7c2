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

from jaxpick.models._gat import GATConv, graph_edges
from jaxpick.models._hparams import GATHyperparams
from jaxpick.types import Array


class StepGAT(nn.Module):
  """Scores the nodes of step graphs (:func:`jaxpick.graphs.teacher_forcing_graphs`,
  :func:`jaxpick.graphs.dense_step_graph`).

  Attributes:
    hp: the hyperparameters (:class:`jaxpick.models.GATHyperparams`): ``hidden`` channels per
      head C, ``heads`` H (node embeddings have H*C channels), ``num_layers`` residual GAT
      blocks L (0: no message passing), ``dropout`` after every block and in the head,
      ``attention_dropout``, ``v2``, ``use_edge_features``, ``self_loops``. The head fields
      do not apply: a step graph is always scored with the ``"pick"`` head.
  """
  hp: GATHyperparams = GATHyperparams()

  @property
  def head(self) -> str:
    return "pick"   # the loss / decoding head of jaxpick.models

  def out_dim(self) -> int:
    return 1

  @nn.compact
  def __call__(self, graph: jraph.GraphsTuple, *, deterministic: bool = True) -> Array:
    """``(N, 1)`` node scores of a (padded) batch of step graphs.

    ``graph.edges`` is ``{"e": (E, D), "mask": (E,) bool}``: edges with mask False (and
    jraph's padding edges) carry no message.
    """
    if self.hp.hidden < 1 or self.hp.heads < 1 or self.hp.num_layers < 0:
      raise ValueError(f"StepGAT: hidden and heads must be >= 1 and num_layers >= 0, got "
                       f"hidden={self.hp.hidden}, heads={self.hp.heads}, num_layers={self.hp.num_layers}")
    width = self.hp.hidden * self.hp.heads
    edges, emask = graph_edges(graph, self.hp.use_edge_features)
    h = nn.relu(nn.Dense(width, name="encoder")(graph.nodes["x"]))
    for i in range(self.hp.num_layers):
      m = GATConv(self.hp.hidden, heads=self.hp.heads, concat=True,
                  attention_dropout=self.hp.attention_dropout, add_self_loops=self.hp.self_loops,
                  v2=self.hp.v2, name=f"conv{i + 1}")(h, graph.senders, graph.receivers, edges,
                                                   emask, deterministic=deterministic)
      h = h + nn.Dropout(self.hp.dropout)(nn.relu(m), deterministic=deterministic)
    h = nn.relu(nn.Dense(width, name="head_hidden")(h))
    h = nn.Dropout(self.hp.dropout)(h, deterministic=deterministic)
    # No bias: a softmax over a step's nodes is shift-invariant, so a bias would get only
    # rounding-noise gradients (which Adam would turn into full-size steps).
    return nn.Dense(1, use_bias=False, name="head_out")(h)
