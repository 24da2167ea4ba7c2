"""Data-parallel training over a ``jax.sharding.Mesh``: one code path for 1 CPU, 1 or 8 GPUs.

A *stacked* batch holds D padded batches of one static budget, stacked on a new leading axis
(D = number of devices in the mesh). The leading axis is sharded over the mesh axis
``"data"``; parameters and optimiser state are replicated. The step ``vmap``s the model and
the loss over the leading axis and averages the shard losses (weighted by real graphs per
shard), so ``jax.jit`` partitions the work and inserts the gradient all-reduce itself
(GSPMD): no ``pmap``, no hand-written ``psum``.

Reference: JAX, "Distributed arrays and automatic parallelization" (jax.sharding).
"""

from __future__ import annotations

import functools
from collections.abc import Iterator, Sequence

import jax
import jax.numpy as jnp
import jraph
import numpy as np
import optax
from jax.sharding import Mesh, NamedSharding, PartitionSpec as P

from jaxpick.graphs import Budget, batches
from jaxpick.models import GATScheduler, LossConfig, loss_fn
from jaxpick.train._steps import TrainState

AXIS = "data"


def make_mesh(devices: Sequence[jax.Device] | None = None) -> Mesh:
  """A 1-D mesh with axis ``"data"`` over ``devices`` (default: all devices)."""
  devices = jax.devices() if devices is None else list(devices)
  return Mesh(np.asarray(devices), (AXIS,))


def empty_batch(like: jraph.GraphsTuple, budget: Budget) -> jraph.GraphsTuple:
  """A padded batch of ``budget`` with no real graph (all padding), shaped like ``like``."""
  z = jax.tree.map(lambda a: np.zeros((budget.n_node,) + a.shape[1:], a.dtype), like.nodes)
  ze = np.zeros((budget.n_edge,) + like.edges.shape[1:], like.edges.dtype)
  n_node = np.zeros(budget.n_graph, np.int32)
  n_node[0] = budget.n_node
  n_edge = np.zeros(budget.n_graph, np.int32)
  n_edge[0] = budget.n_edge
  return jraph.GraphsTuple(nodes=z, edges=ze, senders=np.zeros(budget.n_edge, np.int32),
                           receivers=np.zeros(budget.n_edge, np.int32), globals=None,
                           n_node=n_node, n_edge=n_edge)


def stack_batches(group: Sequence[jraph.GraphsTuple]) -> jraph.GraphsTuple:
  """Stacks padded batches of one budget on a new leading axis (NumPy)."""
  return jax.tree.map(lambda *a: np.stack(a), *group)


def stacked_batches(graphs: Sequence[jraph.GraphsTuple], budget: Budget, n_shards: int, *,
                    order: np.ndarray | None = None) -> Iterator[jraph.GraphsTuple]:
  """Groups :func:`jaxpick.graphs.batches` into stacks of ``n_shards`` (the last one filled
  with empty batches)."""
  group = []
  for b in batches(graphs, budget, order=order):
    group.append(b)
    if len(group) == n_shards:
      yield stack_batches(group)
      group = []
  if group:
    group += [empty_batch(group[0], budget)] * (n_shards - len(group))
    yield stack_batches(group)


def shard(stacked: jraph.GraphsTuple, mesh: Mesh) -> jraph.GraphsTuple:
  """Places a stacked batch with its leading axis split over the mesh's ``"data"`` axis."""
  s = NamedSharding(mesh, P(AXIS))
  return jax.tree.map(lambda a: jax.device_put(a, s), stacked)


def replicate(tree, mesh: Mesh):
  """Places a pytree (parameters, optimiser state) fully replicated on the mesh."""
  s = NamedSharding(mesh, P())
  return jax.tree.map(lambda a: jax.device_put(a, s), tree)


def _real_graphs(g: jraph.GraphsTuple) -> jax.Array:
  return jnp.sum(jraph.get_graph_padding_mask(g).astype(jnp.float32))


@functools.partial(jax.jit, static_argnames=("model", "loss_config", "tx"))
def data_parallel_train_step(state: TrainState, stacked: jraph.GraphsTuple, key: jax.Array, *,
                             model: GATScheduler, loss_config: LossConfig,
                             tx: optax.GradientTransformation) -> tuple[TrainState, jax.Array]:
  """One step on a stacked batch (D shards); the loss is the graph-weighted shard mean.

  With D = 1 this is :func:`jaxpick.train.train_step` on ``stacked[0]`` except that the
  dropout key is ``fold_in(fold_in(key, step), shard)``.
  """
  dkey = jax.random.fold_in(key, state.step)
  d = jax.tree.leaves(stacked.nodes)[0].shape[0]

  def shard_loss(params, g, i):
    out = model.apply({"params": params}, g, deterministic=False,
                      rngs={"dropout": jax.random.fold_in(dkey, i)})
    return loss_fn(out, g, loss_config), _real_graphs(g)

  def loss(params):
    losses, w = jax.vmap(shard_loss, in_axes=(None, 0, 0))(params, stacked, jnp.arange(d))
    return jnp.sum(losses * w) / jnp.maximum(jnp.sum(w), 1)

  value, grads = jax.value_and_grad(loss)(state.params)
  with jax.numpy_dtype_promotion("standard"):
    updates, opt_state = tx.update(grads, state.opt_state, state.params)
  params = optax.apply_updates(state.params, updates)
  return TrainState(params=params, opt_state=opt_state, step=state.step + 1), value
