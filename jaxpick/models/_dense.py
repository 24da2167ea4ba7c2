"""A dense per-graph formulation of the same GAT (for speed comparisons; same parameters).

Graphs are padded to ``n_max`` nodes each and stacked: node features (B, N, F), an adjacency
mask (B, N, N) with ``adj[b, i, j]`` True when j sends to i, and edge features (B, N, N, D).
Attention is a masked softmax over the last axis and aggregation a batched einsum, so there
are no gathers or scatters. Real clusters have at most ~30 berries, which keeps N^2 small.

:class:`DenseGATConv` / :class:`DenseGATScheduler` use exactly the parameter tree of
:class:`jaxpick.models.GATConv` / :class:`jaxpick.models.GATScheduler` (GAT, not v2), so a
model trained with one runs in the other; ``tests/models`` checks they agree.
The jraph ``GraphsTuple`` stays the interchange format: :func:`dense_from_graphs` converts.
"""

from __future__ import annotations

from collections.abc import Sequence

import flax.linen as nn
import flax.struct
import jax
import jax.numpy as jnp
import jraph
import numpy as np

from jaxpick.models._gat import GATConv, _glorot, _Kernel, scheduler_output
from jaxpick.models._hparams import SOURCE_HPARAMS, GATHyperparams

Array = jax.Array


@flax.struct.dataclass
class DenseGraphs:
  """B graphs padded to N nodes: ``x`` (B, N, F), ``adj`` (B, N, N) bool (receiver, sender),
  ``edges`` (B, N, N, D), ``mask`` (B, N) real nodes, ``pickable`` (B, N), ``order`` (B, N)."""
  x: Array
  adj: Array
  edges: Array
  mask: Array
  pickable: Array
  order: Array


def dense_from_graphs(graphs: Sequence[jraph.GraphsTuple], n_max: int,
                      n_graphs: int | None = None) -> DenseGraphs:
  """Stacks single graphs into a :class:`DenseGraphs` (NumPy, host side).

  Args:
    graphs: single graphs (``n_node`` of length 1).
    n_max: nodes per graph after padding.
    n_graphs: graphs after padding (default ``len(graphs)``); extra graphs are empty.

  Raises:
    ValueError: a graph with more than ``n_max`` nodes, or too many graphs.
  """
  b = len(graphs) if n_graphs is None else n_graphs
  if len(graphs) > b:
    raise ValueError(f"{len(graphs)} graphs do not fit n_graphs={b}")
  f = graphs[0].nodes["x"].shape[1]
  d = graphs[0].edges.shape[1]
  x = np.zeros((b, n_max, f), np.float32)
  adj = np.zeros((b, n_max, n_max), bool)
  e = np.zeros((b, n_max, n_max, d), np.float32)
  mask = np.zeros((b, n_max), bool)
  pick = np.zeros((b, n_max), bool)
  order = np.zeros((b, n_max), np.int32)
  for k, g in enumerate(graphs):
    n = int(g.n_node[0])
    if n > n_max:
      raise ValueError(f"graph {k} has {n} nodes, more than n_max={n_max}")
    x[k, :n] = g.nodes["x"]
    adj[k, g.receivers, g.senders] = True
    e[k, g.receivers, g.senders] = g.edges
    mask[k, :n] = True
    pick[k, :n] = g.nodes["pickable"]
    order[k, :n] = g.nodes["order"]
  return DenseGraphs(x=x, adj=adj, edges=e, mask=mask, pickable=pick, order=order)


class DenseGATConv(GATConv):
  """:class:`jaxpick.models.GATConv` (GAT attention) on dense padded graphs: the same fields
  (inherited) and the same parameters; GATv2 (``v2=True``) is not implemented here.

  Duplicate edges are not representable (the adjacency is a set); graphs built by
  :mod:`jaxpick.graphs` have none.
  """

  @nn.compact
  def __call__(self, x: Array, adj: Array, edges: Array | None, mask: Array, *,
               deterministic: bool = True) -> Array:
    """x (B, N, F), adj (B, N, N), edges (B, N, N, D) or None, mask (B, N) -> (B, N, H*C | C)."""
    if self.v2:
      raise ValueError("DenseGATConv: GATv2 attention (v2=True) is only in GATConv")
    H, C = self.heads, self.features
    b, n, _ = x.shape
    eye = jnp.eye(n, dtype=bool)[None]
    if self.add_self_loops:
      adj = adj & ~eye
    xs = nn.Dense(H * C, use_bias=False, kernel_init=_glorot, name="lin")(x).reshape(b, n, H, C)
    att_src = self.param("att_src", _glorot, (H, C))
    att_dst = self.param("att_dst", _glorot, (H, C))
    a_s = jnp.einsum("bjhc,hc->bjh", xs, att_src)
    a_d = jnp.einsum("bihc,hc->bih", xs, att_dst)
    logits = a_d[:, :, None, :] + a_s[:, None, :, :]                       # (B, N, N, H)
    if edges is not None:
      if self.add_self_loops:
        w = adj.astype(edges.dtype)[..., None]
        cnt = jnp.sum(w, 2)
        fill = jnp.sum(edges * w, 2) / jnp.where(cnt > 0, cnt, 1)          # (B, N, D)
        edges = jnp.where(eye[..., None], fill[:, :, None, :], edges)
      w_e = _Kernel((edges.shape[-1], H * C), name="lin_edge")()
      att_edge = self.param("att_edge", _glorot, (H, C))
      w_att = jnp.einsum("dhc,hc->dh", w_e.reshape(-1, H, C), att_edge)
      logits = logits + jnp.einsum("bijd,dh->bijh", edges, w_att)
    if self.add_self_loops:
      adj = adj | (eye & mask[:, :, None])
    logits = nn.leaky_relu(logits, self.negative_slope)
    m = adj[..., None]
    neg = jnp.asarray(jnp.finfo(logits.dtype).min, logits.dtype)
    logits = jnp.where(m, logits, neg)
    mx = jax.lax.stop_gradient(jnp.max(logits, 2, keepdims=True))
    ex = jnp.where(m, jnp.exp(logits - mx), 0)
    den = jnp.sum(ex, 2, keepdims=True)
    alpha = ex / jnp.where(den > 0, den, 1)
    if self.attention_dropout > 0:
      alpha = nn.Dropout(self.attention_dropout)(alpha, deterministic=deterministic)
    out = jnp.einsum("bijh,bjhc->bihc", alpha, xs)
    out = out.reshape(b, n, H * C) if self.concat else out.mean(2)
    if self.use_bias:
      out = out + self.param("bias", nn.initializers.zeros, (out.shape[-1],))[None, None]
    return out


class DenseGATScheduler(nn.Module):
  """:class:`jaxpick.models.GATScheduler` (GAT layers) on :class:`DenseGraphs`; same params."""
  hp: GATHyperparams = SOURCE_HPARAMS

  @property
  def head(self) -> str:
    return self.hp.head

  @nn.compact
  def __call__(self, g: DenseGraphs, *, deterministic: bool = True) -> Array:
    """Node outputs (B, N, out_dim)."""
    edges = g.edges if self.hp.use_edge_features else None
    kw = dict(heads=self.hp.heads, attention_dropout=self.hp.attention_dropout,
              add_self_loops=self.hp.self_loops)
    x = g.x
    for i in range(self.hp.num_layers - 1):
      x = DenseGATConv(self.hp.hidden, concat=True, name=f"conv{i + 1}", **kw)(
          x, g.adj, edges, g.mask, deterministic=deterministic)
      x = nn.relu(x)
      x = nn.Dropout(self.hp.dropout)(x, deterministic=deterministic)
    d = self.hp.num_classes if self.hp.head == "order_class" else 1
    x = DenseGATConv(d, concat=False, name=f"conv{self.hp.num_layers}", **kw)(
        x, g.adj, edges, g.mask, deterministic=deterministic)
    return scheduler_output(self, x, g.x)
