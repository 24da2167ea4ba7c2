"""Batching graphs to fixed node/edge/graph budgets, so a training run compiles once."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Iterator, Sequence

import jax
import jax.numpy as jnp
import jraph
import numpy as np


@dataclasses.dataclass(frozen=True)
class Budget:
  """Static sizes of a padded batch: ``n_node`` nodes, ``n_edge`` edges, ``n_graph`` graphs.

  ``n_graph`` counts the padding graph, so a batch holds at most ``n_graph - 1`` real graphs
  and at most ``n_node - 1`` real nodes (``jraph.pad_with_graphs`` needs one padding node).
  """
  n_node: int
  n_edge: int
  n_graph: int

  def __post_init__(self):
    if self.n_graph < 2 or self.n_node < 2 or self.n_edge < 0:
      raise ValueError(f"Budget needs n_graph >= 2, n_node >= 2, n_edge >= 0; got {self}")

  def fits(self, n_node: int, n_edge: int, n_graph: int) -> bool:
    return n_node < self.n_node and n_edge <= self.n_edge and n_graph < self.n_graph


def _round_up(x: float, multiple: int) -> int:
  return int(math.ceil(x / multiple) * multiple)


def budget_for(graphs: Sequence[jraph.GraphsTuple], batch_size: int, *,
               slack: float | None = None, multiple: int = 64) -> Budget:
  """A static budget for batches of up to ``batch_size`` graphs of ``graphs``.

  With ``slack=None`` the node/edge budgets are the sums over the ``batch_size`` largest
  graphs (by nodes and by edges separately), plus one padding node: every batch of
  ``batch_size`` graphs fits, so :func:`batches` always yields full batches (but typical
  batches are mostly padding). With ``slack`` s the budgets are s times the mean batch
  (``batch_size`` times the mean graph) plus the largest graph: little padding, and
  :func:`batches` closes a batch early when it is full (fewer graphs in that batch).
  Both are rounded up to ``multiple`` (the ogbg-molpcba recipe).

  Args:
    graphs: single graphs (``n_node`` of length 1) or batches of them.
    batch_size: most real graphs per batch.
    slack: None (worst case) or a factor >= 1.
    multiple: rounding.
  """
  if batch_size < 1:
    raise ValueError(f"batch_size must be >= 1, got {batch_size}")
  if slack is not None and slack < 1:
    raise ValueError(f"slack must be >= 1 or None, got {slack}")
  nn = np.sort(np.concatenate([np.asarray(g.n_node) for g in graphs]))[::-1]
  ne = np.sort(np.concatenate([np.asarray(g.n_edge) for g in graphs]))[::-1]
  if slack is None:
    n_node, n_edge = nn[:batch_size].sum() + 1, ne[:batch_size].sum()
  else:
    n_node = slack * nn.mean() * batch_size + nn[0] + 1
    n_edge = slack * ne.mean() * batch_size + ne[0]
  return Budget(n_node=_round_up(n_node, multiple), n_edge=_round_up(max(n_edge, 1), multiple),
                n_graph=batch_size + 1)


def pad_batch(graphs: Sequence[jraph.GraphsTuple], budget: Budget) -> jraph.GraphsTuple:
  """``jraph.batch`` then ``jraph.pad_with_graphs`` to ``budget`` (NumPy, host side).

  Raises:
    ValueError: the graphs do not fit the budget (message gives the sizes).
  """
  if not graphs:
    raise ValueError("pad_batch: no graphs")
  g = jraph.batch_np(list(graphs)) if hasattr(jraph, "batch_np") else jraph.batch(list(graphs))
  n, e, k = int(np.sum(g.n_node)), int(np.sum(g.n_edge)), len(g.n_node)
  if not budget.fits(n, e, k):
    raise ValueError(f"pad_batch: {k} graphs with {n} nodes and {e} edges do not fit {budget}")
  g = jraph.pad_with_graphs(g, budget.n_node, budget.n_edge, budget.n_graph)
  i32 = lambda a: np.asarray(a, np.int32)
  return g._replace(senders=i32(g.senders), receivers=i32(g.receivers), n_node=i32(g.n_node),
                    n_edge=i32(g.n_edge))


def batches(graphs: Sequence[jraph.GraphsTuple], budget: Budget, *,
            order: np.ndarray | None = None) -> Iterator[jraph.GraphsTuple]:
  """Packs graphs, in ``order``, greedily into padded batches of one static shape.

  Args:
    graphs: single graphs.
    budget: the static sizes.
    order: indices into ``graphs`` (an epoch's shuffle); default all in turn.

  Yields:
    Padded ``GraphsTuple`` batches, each of ``budget`` sizes.

  Raises:
    ValueError: one graph alone is larger than the budget.
  """
  order = np.arange(len(graphs)) if order is None else np.asarray(order)
  cur, n, e = [], 0, 0
  for i in order:
    g = graphs[int(i)]
    gn, ge = int(np.sum(g.n_node)), int(np.sum(g.n_edge))
    if not budget.fits(gn, ge, 1):
      raise ValueError(f"graph {int(i)} ({gn} nodes, {ge} edges) is larger than {budget}")
    if cur and not budget.fits(n + gn, e + ge, len(cur) + 1):
      yield pad_batch(cur, budget)
      cur, n, e = [], 0, 0
    cur.append(g)
    n, e = n + gn, e + ge
  if cur:
    yield pad_batch(cur, budget)


def node_graph_index(graph: jraph.GraphsTuple) -> jax.Array:
  """(N,) int32 graph index of every node (static length from ``nodes``; jit-safe)."""
  n_total = _num_nodes(graph)
  return jnp.repeat(jnp.arange(graph.n_node.shape[0], dtype=jnp.int32), graph.n_node,
                    total_repeat_length=n_total)


def _num_nodes(graph: jraph.GraphsTuple) -> int:
  leaves = jax.tree.leaves(graph.nodes)
  return int(leaves[0].shape[0])


def node_mask(graph: jraph.GraphsTuple) -> jax.Array:
  """(N,) bool, True for real nodes (``jraph.get_node_padding_mask``)."""
  return jraph.get_node_padding_mask(graph)


def edge_mask(graph: jraph.GraphsTuple) -> jax.Array:
  """(E,) bool, True for real edges (``jraph.get_edge_padding_mask``)."""
  return jraph.get_edge_padding_mask(graph)


def graph_mask(graph: jraph.GraphsTuple) -> jax.Array:
  """(G,) bool, True for real graphs (``jraph.get_graph_padding_mask``)."""
  return jraph.get_graph_padding_mask(graph)


def to_device(graph: jraph.GraphsTuple) -> jraph.GraphsTuple:
  """The batch with every leaf as a ``jax.Array`` (``None`` leaves kept)."""
  return jax.tree.map(jnp.asarray, graph)
