"""Hand-written graph attention layers (GAT, GATv2) on jraph's segment ops.

Notation for one layer with H heads of C channels, node features h (N, F), edges j -> i with
optional features e_ij (E, D):

GAT (Velickovic et al. 2018, eq. 1-4; with edge features as PyTorch Geometric's ``GATConv``):

  Wh = h W                         (N, H, C)   one shared linear map, split into heads
  l_ij = LeakyReLU_0.2(a_src . Wh_j + a_dst . Wh_i + a_edge . (e_ij W_e))
  alpha_ij = softmax_j(l_ij) over the incoming edges of i (segment softmax)
  h'_i = sum_j alpha_ij Wh_j       then concat (H*C) or mean over heads (C), plus bias.

GATv2 (Brody et al. 2022, eq. 7):

  l_ij = a . LeakyReLU_0.2(W_src h_j + W_dst h_i + W_e e_ij),  h'_i = sum_j alpha_ij W_src h_j.

Self loops (optional, as ``GATConv(add_self_loops=True, fill_value='mean')``): existing self
loops are ignored and one loop per node is added, its edge feature the mean of the node's
incoming edge features (0 for a node without incoming edges).

Padding: edges where ``edge_mask`` is False get weight exactly 0; a node without any (real)
incoming edge gets zeros from the aggregation (then bias), never NaN.

References:
  Velickovic, Cucurull, Casanova, Romero, Lio, Bengio. Graph Attention Networks. ICLR 2018.
  Brody, Alon, Yahav. How Attentive are Graph Attention Networks? ICLR 2022.
"""

from __future__ import annotations

from collections.abc import Callable

import flax.linen as nn
import jax
import jax.numpy as jnp
import jraph

from jaxpick.models._hparams import HEADS, SOURCE_HPARAMS, GATHyperparams

Array = jax.Array

_glorot = nn.initializers.glorot_uniform()


def masked_segment_softmax(logits: Array, segment_ids: Array, num_segments: int,
                           mask: Array | None = None) -> Array:
  """Softmax of ``logits`` (E, H) over edges sharing a segment id, ignoring masked edges.

  Masked edges get exactly 0; segments with no unmasked edge produce no output (their
  edges are all 0). Stable: the per-segment maximum is subtracted first.

  Args:
    logits: (E, ...) float.
    segment_ids: (E,) int in [0, num_segments).
    num_segments: static number of segments.
    mask: (E,) bool, or None for all edges.

  Returns:
    (E, ...) weights that sum to 1 over the unmasked edges of every non-empty segment.
  """
  if mask is None:
    mask = jnp.ones(logits.shape[:1], bool)
  m = mask.reshape(mask.shape + (1,) * (logits.ndim - 1))
  neg = jnp.asarray(jnp.finfo(logits.dtype).min, logits.dtype)
  safe = jnp.where(m, logits, neg)
  seg_max = jraph.segment_max(safe, segment_ids, num_segments)
  seg_max = jax.lax.stop_gradient(jnp.where(jnp.isfinite(seg_max), seg_max, 0))
  ex = jnp.where(m, jnp.exp(safe - seg_max[segment_ids]), 0)
  denom = jraph.segment_sum(ex, segment_ids, num_segments)
  denom = denom[segment_ids]
  return jnp.where(m, ex / jnp.where(denom > 0, denom, 1), 0)


def _self_loop_inputs(num_nodes: int, senders: Array, receivers: Array, edges: Array | None,
                      edge_mask: Array | None):
  """Appends one self loop per node; drops (masks) existing self loops."""
  e = senders.shape[0]
  senders = jnp.asarray(senders, jnp.int32)
  receivers = jnp.asarray(receivers, jnp.int32)
  mask = jnp.ones((e,), bool) if edge_mask is None else edge_mask
  mask = mask & (senders != receivers)
  loops = jnp.arange(num_nodes, dtype=jnp.int32)
  new_s = jnp.concatenate([senders, loops])
  new_r = jnp.concatenate([receivers, loops])
  new_mask = jnp.concatenate([mask, jnp.ones((num_nodes,), bool)])
  new_e = None
  if edges is not None:
    w = mask.astype(edges.dtype)[:, None]
    tot = jraph.segment_sum(edges * w, receivers, num_nodes)
    cnt = jraph.segment_sum(w, receivers, num_nodes)
    fill = tot / jnp.where(cnt > 0, cnt, 1)
    new_e = jnp.concatenate([edges, fill], 0)
  return new_s, new_r, new_e, new_mask


class _Kernel(nn.Module):
  """A bare Dense kernel (params ``{"kernel": (D, K)}``, glorot), returned un-applied."""
  shape: tuple[int, int]

  @nn.compact
  def __call__(self) -> Array:
    return self.param("kernel", _glorot, self.shape)


class GATConv(nn.Module):
  """Multi-head graph attention layer (GAT, or GATv2 with ``v2=True``).

  Attributes:
    features: channels C per head.
    heads: number of heads H.
    concat: concatenate heads (output H*C) or average them (output C).
    negative_slope: LeakyReLU slope of the attention logits.
    attention_dropout: dropout rate on the attention weights (training only).
    add_self_loops: add one self loop per node (edge feature: mean of incoming ones).
    use_bias: add a bias to the output.
    v2: GATv2 attention (Brody et al. 2022) instead of GAT.

  Parameters (names match PyTorch Geometric for :mod:`jaxpick.models.import_pyg`):
    ``lin`` (GAT) or ``lin_src``/``lin_dst`` (GATv2): Dense kernels (F, H*C), no bias;
    ``lin_edge``: (D, H*C); ``att_src``, ``att_dst``, ``att_edge`` (H, C) for GAT or ``att``
    (H, C) for GATv2; ``bias``.
  """
  features: int
  heads: int = 1
  concat: bool = True
  negative_slope: float = 0.2
  attention_dropout: float = 0.0
  add_self_loops: bool = True
  use_bias: bool = True
  v2: bool = False

  @nn.compact
  def __call__(self, nodes: Array, senders: Array, receivers: Array,
               edges: Array | None = None, edge_mask: Array | None = None, *,
               deterministic: bool = True, return_attention: bool = False):
    """Applies the layer.

    Args:
      nodes: (N, F) node features.
      senders, receivers: (E,) int edge endpoints (messages flow sender -> receiver).
      edges: optional (E, D) edge features.
      edge_mask: optional (E,) bool, False for padding edges.
      deterministic: disable attention dropout (needs an rng ``"dropout"`` when False).
      return_attention: also return the attention weights.

    Returns:
      (N, H*C) if ``concat`` else (N, C); with ``return_attention`` a tuple
      ``(out, (senders, receivers, alpha))`` with alpha (E', H) over the edges used
      (self loops appended at the end when added).
    """
    H, C = self.heads, self.features
    n = nodes.shape[0]
    if self.add_self_loops:
      senders, receivers, edges, edge_mask = _self_loop_inputs(n, senders, receivers, edges,
                                                               edge_mask)
    if edge_mask is None:
      edge_mask = jnp.ones(senders.shape, bool)

    if not self.v2:
      xs = nn.Dense(H * C, use_bias=False, kernel_init=_glorot, name="lin")(nodes)
      xs = xs.reshape(n, H, C)
      xd = xs
      att_src = self.param("att_src", _glorot, (H, C))
      att_dst = self.param("att_dst", _glorot, (H, C))
      logits = (jnp.sum(xs * att_src[None], -1)[senders]
                + jnp.sum(xd * att_dst[None], -1)[receivers])
      if edges is not None:
        w_e = _Kernel((edges.shape[-1], H * C), name="lin_edge")()
        att_edge = self.param("att_edge", _glorot, (H, C))
        # a_edge . (W_e e) = e . (W_e a_edge): an (E, D) x (D, H) product instead of
        # materialising the (E, H, C) edge embeddings.
        w_att = jnp.einsum("dhc,hc->dh", w_e.reshape(-1, H, C), att_edge)
        logits = logits + edges @ w_att
      logits = nn.leaky_relu(logits, self.negative_slope)
    else:
      xs = nn.Dense(H * C, use_bias=False, kernel_init=_glorot, name="lin_src")(nodes)
      xd = nn.Dense(H * C, use_bias=False, kernel_init=_glorot, name="lin_dst")(nodes)
      xs, xd = xs.reshape(n, H, C), xd.reshape(n, H, C)
      z = xs[senders] + xd[receivers]
      if edges is not None:
        w_e = _Kernel((edges.shape[-1], H * C), name="lin_edge")()
        z = z + (edges @ w_e).reshape(-1, H, C)
      att = self.param("att", _glorot, (H, C))
      logits = jnp.sum(nn.leaky_relu(z, self.negative_slope) * att[None], -1)

    alpha = masked_segment_softmax(logits, receivers, n, edge_mask)      # (E, H)
    if self.attention_dropout > 0:
      alpha = nn.Dropout(self.attention_dropout)(alpha, deterministic=deterministic)
    out = jraph.segment_sum(xs[senders] * alpha[..., None], receivers, n)  # (N, H, C)
    out = out.reshape(n, H * C) if self.concat else out.mean(1)
    if self.use_bias:
      out = out + self.param("bias", nn.initializers.zeros, (out.shape[-1],))[None]
    if return_attention:
      return out, (senders, receivers, alpha)
    return out


def leaky_head(x: Array, alpha: float, beta: float) -> Array:
  """The source's score head f(x) = beta * max(0, x) + alpha * min(0, x)."""
  return beta * jnp.maximum(x, 0) + alpha * jnp.minimum(x, 0)


class PatchCNN(nn.Module):
  """A small CNN encoder of box crops (N, S, S, 3) -> (N, features), trained with the GAT."""
  features: int = 8

  @nn.compact
  def __call__(self, crops: Array) -> Array:
    x = nn.relu(nn.Conv(8, (3, 3), strides=(2, 2), name="conv_a")(crops))
    x = nn.relu(nn.Conv(16, (3, 3), strides=(2, 2), name="conv_b")(x))
    x = jnp.mean(x, axis=(1, 2))
    return nn.Dense(self.features, name="proj")(x)


def graph_edges(graph: jraph.GraphsTuple, use_edge_features: bool
                ) -> tuple[Array | None, Array]:
  """``(edge features or None, edge mask)`` of a padded batch.

  jraph's padding edges are masked out; step graphs of the sequential scheduler carry
  ``graph.edges = {"e": (E, D) features, "mask": (E,) bool}`` and their mask is applied too.
  """
  emask = jraph.get_edge_padding_mask(graph)
  edges = graph.edges
  if isinstance(edges, dict):
    emask = emask & edges["mask"]
    edges = edges["e"]
  return (edges if use_edge_features else None), emask


class GATScheduler(nn.Module):
  """The scheduler of the source: GAT -> ReLU -> Dropout -> GAT -> head.

  Attributes:
    hp: the hyperparameters (:class:`jaxpick.models.GATHyperparams`; the source's are
      :data:`jaxpick.models.SOURCE_HPARAMS`).
    cnn_features: if > 0, encode ``nodes["crops"]`` (N, S, S, 3) with :class:`PatchCNN`
      into this many features, concatenated to ``nodes["x"]`` (trained jointly).
  """
  hp: GATHyperparams = SOURCE_HPARAMS
  cnn_features: int = 0

  @property
  def head(self) -> str:
    return self.hp.head

  def out_dim(self) -> int:
    return self.hp.num_classes if self.hp.head == "order_class" else 1

  @nn.compact
  def __call__(self, graph: jraph.GraphsTuple, *, deterministic: bool = True) -> Array:
    """Node outputs (N, out_dim): logits (``first``, ``order_class``) or scores.

    Args:
      graph: a (padded) batch; ``graph.nodes["x"]`` (N, F) features, ``graph.edges`` (E, D).
      deterministic: no dropout (else an rng ``"dropout"`` is needed).
    """
    if self.hp.head not in HEADS:
      raise ValueError(f"GATScheduler: unknown head {self.hp.head!r}; known: {HEADS}")
    if self.hp.num_layers < 2:
      raise ValueError(f"GATScheduler: num_layers must be >= 2, got {self.hp.num_layers}")
    x0 = graph.nodes["x"]
    if self.cnn_features:
      if "crops" not in graph.nodes:
        raise ValueError("GATScheduler(cnn_features>0) needs graph.nodes['crops'] "
                         "(scenes_to_graphs(..., crops=...))")
      x0 = jnp.concatenate([x0, PatchCNN(self.cnn_features, name="cnn")(graph.nodes["crops"])], -1)
    edges, emask = graph_edges(graph, self.hp.use_edge_features)
    kw = dict(heads=self.hp.heads, attention_dropout=self.hp.attention_dropout,
              add_self_loops=self.hp.self_loops, v2=self.hp.v2)
    x = x0
    for i in range(self.hp.num_layers - 1):
      x = GATConv(self.hp.hidden, concat=True, name=f"conv{i + 1}", **kw)(
          x, graph.senders, graph.receivers, edges, emask, deterministic=deterministic)
      x = nn.relu(x)
      x = nn.Dropout(self.hp.dropout)(x, deterministic=deterministic)
    d = self.out_dim()
    x = GATConv(d, concat=False, name=f"conv{self.hp.num_layers}", **kw)(
        x, graph.senders, graph.receivers, edges, emask, deterministic=deterministic)
    return scheduler_output(self, x, x0)


def scheduler_output(module: nn.Module, x: Array, x0: Array) -> Array:
  """The scheduler's tail after its last GAT layer: ``linear`` (no bias), the optional
  residual ``skip`` Dense of the input features ``x0``, and :func:`leaky_head` for the
  easiness head. Called from inside a compact ``__call__`` (the submodules belong to
  ``module``), so :class:`GATScheduler` and the dense variant share parameter names."""
  d = x.shape[-1]
  hp = module.hp
  x = nn.Dense(d, use_bias=False, name="linear")(x)
  if hp.residual:
    x = x + nn.Dense(d, name="skip")(x0)
  if hp.head == "easiness":
    x = leaky_head(x, hp.head_alpha, hp.head_beta)
  return x


def make_apply_fn(model: GATScheduler) -> Callable:
  """``(params, graph, *, key=None) -> node outputs``; dropout on when a key is given."""

  def apply_fn(params, graph, *, key=None):
    if key is None:
      return model.apply({"params": params}, graph, deterministic=True)
    return model.apply({"params": params}, graph, deterministic=False, rngs={"dropout": key})

  return apply_fn
