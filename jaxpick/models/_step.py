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
    h = residual_trunk(self, graph, deterministic=deterministic)
    # No bias: a softmax over a step's nodes is shift-invariant, so a bias would get only
    # rounding-noise gradients (which Adam would turn into full-size steps).
    return nn.Dense(1, use_bias=False, name="head_out")(h)


def residual_trunk(module: nn.Module, graph: jraph.GraphsTuple, *,
                   deterministic: bool) -> Array:
  """``encoder -> [GAT -> ReLU -> Dropout, + skip] x L -> Dense -> ReLU -> Dropout``: the
  node embeddings ``(N, H*C)`` of :class:`StepGAT` and the outcome scorer, from
  ``module.hp``. Called inside a compact ``__call__`` (the submodules belong to ``module``:
  ``encoder``, ``conv1..L``, ``head_hidden``), so both networks share parameter names."""
  hp = module.hp
  if hp.hidden < 1 or hp.heads < 1 or hp.num_layers < 0:
    raise ValueError(f"{type(module).__name__}: hidden and heads must be >= 1 and num_layers "
                     f">= 0, got hidden={hp.hidden}, heads={hp.heads}, "
                     f"num_layers={hp.num_layers}")
  width = hp.hidden * hp.heads
  edges, emask = graph_edges(graph, hp.use_edge_features)
  h = nn.relu(nn.Dense(width, name="encoder")(graph.nodes["x"]))
  for i in range(hp.num_layers):
    m = GATConv(hp.hidden, heads=hp.heads, concat=True, attention_dropout=hp.attention_dropout,
                add_self_loops=hp.self_loops, v2=hp.v2, name=f"conv{i + 1}")(
                    h, graph.senders, graph.receivers, edges, emask,
                    deterministic=deterministic)
    h = h + nn.Dropout(hp.dropout)(nn.relu(m), deterministic=deterministic)
  h = nn.relu(nn.Dense(width, name="head_hidden")(h))
  return nn.Dropout(hp.dropout)(h, deterministic=deterministic)
