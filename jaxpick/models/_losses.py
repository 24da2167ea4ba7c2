"""Losses of the scheduler heads and decoding of node outputs into picking orders.

Every loss takes the model's node outputs (N, out_dim) and a padded ``jraph.GraphsTuple`` whose
``nodes`` carry ``pickable`` (ripe), ``order`` (human order, 1 = first, 0 = none) and
``easiness``. Only real, pickable nodes carry loss; padding and unripe berries never do.
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import jraph
import numpy as np
import optax

from jaxpick.graphs import node_graph_index

Array = jax.Array


@dataclasses.dataclass(frozen=True)
class LossConfig:
  """Loss options (hashable; a static argument of the jitted steps).

  Attributes:
    head: the model head (see :class:`jaxpick.models.GATScheduler`).
    pos_weight: BCE weight of positive nodes (``first``); 1 = none.
    first_two_positive: the source's balancing: order 1 and 2 both positive (``first``).
    num_classes: ``order_class`` classes; labels >= num_classes are merged into the last.
    pick_temperature: ``pick``: target distribution q_i ~ exp(-(order_i - 1) / T) over the
      ripe nodes; 0 gives the one-hot human first pick (cross-entropy).
    max_order: static bound on order labels for the Plackett-Luce loss.
    listwise_weight: ``pick``: add this times the Plackett-Luce loss of the whole order.
  """
  head: str = "first"
  pos_weight: float = 1.0
  first_two_positive: bool = False
  num_classes: int = 5
  pick_temperature: float = 0.0
  max_order: int = 32
  listwise_weight: float = 0.0


def _masks(graph: jraph.GraphsTuple):
  real = jraph.get_node_padding_mask(graph)
  pick = real & graph.nodes["pickable"]
  return real, pick


def _masked_mean(x: Array, mask: Array) -> Array:
  m = mask.astype(x.dtype)
  return jnp.sum(x * m) / jnp.maximum(jnp.sum(m), 1)


def graph_log_softmax(scores: Array, graph: jraph.GraphsTuple, mask: Array) -> Array:
  """(N,) log-softmax of node scores within each graph over the nodes where ``mask``.

  Nodes outside ``mask`` get 0 (not a valid log-probability; mask them downstream).
  """
  seg = node_graph_index(graph)
  g = graph.n_node.shape[0]
  neg = jnp.asarray(jnp.finfo(scores.dtype).min, scores.dtype)
  s = jnp.where(mask, scores, neg)
  mx = jax.lax.stop_gradient(jraph.segment_max(s, seg, g))
  mx = jnp.where(jnp.isfinite(mx), mx, 0)
  ex = jnp.where(mask, jnp.exp(s - mx[seg]), 0)
  lse = jnp.log(jnp.maximum(jraph.segment_sum(ex, seg, g), jnp.finfo(scores.dtype).tiny)) + mx
  return jnp.where(mask, s - lse[seg], 0)


def plackett_luce_nll(scores: Array, graph: jraph.GraphsTuple, mask: Array,
                      max_order: int = 32) -> Array:
  """(G,) negative log-likelihood of each graph's human order under Plackett-Luce.

  P(pi) = prod_k exp(s_{pi_k}) / sum_{j: order_j >= k} exp(s_j), over the ripe nodes.
  The denominators are segment log-sum-exps over the nodes still unpicked at each position
  k = 1..max_order (static), so the cost is O(max_order * N).

  References:
    Plackett 1975; Luce 1959; Cao et al., Learning to Rank: from Pairwise Approach to
    Listwise Approach (ListNet/ListMLE), ICML 2007/2008.
  """
  seg = node_graph_index(graph)
  g = graph.n_node.shape[0]
  order = graph.nodes["order"]
  labelled = mask & (order > 0)
  neg = jnp.asarray(jnp.finfo(scores.dtype).min, scores.dtype)
  s = jnp.where(labelled, scores, neg)
  mx = jax.lax.stop_gradient(jraph.segment_max(s, seg, g))
  mx = jnp.where(jnp.isfinite(mx), mx, 0)
  ex = jnp.where(labelled, jnp.exp(s - mx[seg]), 0)                       # (N,)
  ks = jnp.arange(1, max_order + 1, dtype=order.dtype)                     # (K,)
  remaining = labelled[None, :] & (order[None, :] >= ks[:, None])          # (K, N)
  tot = jax.vmap(lambda r: jraph.segment_sum(jnp.where(r, ex, 0), seg, g))(remaining)  # (K, G)
  tiny = jnp.finfo(scores.dtype).tiny
  lse = jnp.log(jnp.maximum(tot, tiny)) + mx[None, :]                      # (K, G)
  k_idx = jnp.clip(order - 1, 0, max_order - 1)
  term = jnp.where(labelled & (order <= max_order), lse[k_idx, seg] - s, 0)
  return jraph.segment_sum(term, seg, g)


def loss_fn(outputs: Array, graph: jraph.GraphsTuple, config: LossConfig) -> Array:
  """Scalar loss of one padded batch.

  Node losses (``first``, ``order_class``, ``easiness``) average over the real ripe nodes;
  graph losses (``pick``, ``listwise``) over the real graphs with at least one ripe node.
  """
  real, pick = _masks(graph)
  order = graph.nodes["order"]
  head = config.head
  if head == "first":
    logit = outputs[:, 0]
    pos = (order == 1) | ((order == 2) & config.first_two_positive)
    y = pos.astype(logit.dtype)
    ll = optax.sigmoid_binary_cross_entropy(logit, y)
    w = jnp.where(pos, jnp.asarray(config.pos_weight, logit.dtype), 1)
    return _masked_mean(ll * w, pick)
  if head == "order_class":
    cls = jnp.clip(order - 1, 0, config.num_classes - 1)
    ll = optax.softmax_cross_entropy_with_integer_labels(outputs, cls)
    return _masked_mean(ll, pick & (order > 0))
  if head == "easiness":
    return _masked_mean((outputs[:, 0] - graph.nodes["easiness"]) ** 2, pick)
  seg = node_graph_index(graph)
  g = graph.n_node.shape[0]
  has = jraph.segment_sum(pick.astype(jnp.int32), seg, g) > 0
  if head == "pick":
    logp = graph_log_softmax(outputs[:, 0], graph, pick)
    q = pick_target(graph, pick, config.pick_temperature)
    ce = jraph.segment_sum(jnp.where(pick, -q * logp, 0), seg, g)
    total = _masked_mean(ce, has)
    if config.listwise_weight:
      pl = _masked_mean(plackett_luce_nll(outputs[:, 0], graph, pick, config.max_order), has)
      total = total + config.listwise_weight * pl
    return total
  if head == "listwise":
    return _masked_mean(plackett_luce_nll(outputs[:, 0], graph, pick, config.max_order), has)
  raise ValueError(f"loss_fn: unknown head {head!r}")


def pick_target(graph: jraph.GraphsTuple, pick: Array, temperature: float) -> Array:
  """(N,) target pick distribution within each graph (see :class:`LossConfig`)."""
  order = graph.nodes["order"]
  if temperature <= 0:
    return (pick & (order == 1)).astype(jnp.float32)
  logits = -(order.astype(jnp.float32) - 1) / temperature
  return jnp.exp(graph_log_softmax(logits, graph, pick & (order > 0)))


def node_scores(outputs: Array, head: str) -> Array:
  """(N,) a score per node, higher = pick earlier, for any head."""
  if head == "order_class":
    p = jax.nn.softmax(outputs, -1)
    return -jnp.sum(p * jnp.arange(1, outputs.shape[-1] + 1, dtype=p.dtype)[None], -1)
  return outputs[:, 0]


def decode_orders(scores: np.ndarray, graph: jraph.GraphsTuple, *,
                  padded: bool = True) -> list[np.ndarray]:
  """Per real graph, indices (into that graph's nodes) of its ripe nodes, first pick first.

  Host-side NumPy. ``graph`` is a padded batch (``padded=True``: the trailing padding graphs are
  dropped) or a plain ``jraph.batch`` of real graphs (``padded=False``). Sorting is by decreasing
  score; exact ties (rare with float scores) are broken by node position, which carries no
  information when graphs come from shuffled scenes.
  """
  scores = np.asarray(scores, np.float64)
  n_node = np.asarray(graph.n_node)
  pick = np.asarray(graph.nodes["pickable"])
  n_real = int(np.asarray(jraph.get_graph_padding_mask(graph)).sum()) if padded else len(n_node)
  out, start = [], 0
  for k in range(n_real):
    n = int(n_node[k])
    s, p = scores[start:start + n], pick[start:start + n]
    idx = np.flatnonzero(p)
    out.append(idx[np.argsort(-s[idx], kind="stable")])
    start += n
  return out
