"""Train state, optimiser and the module-level jitted train / eval steps."""

from __future__ import annotations

import functools
from typing import Any

import flax.struct
import jax
import jax.numpy as jnp
import jraph
import numpy as np
import optax

from jaxpick.graphs import Budget, batches, to_device
from jaxpick.models import GATScheduler, LossConfig, loss_fn, node_scores


@flax.struct.dataclass
class TrainState:
  """Parameters, optimiser state and the number of steps taken."""
  params: Any
  opt_state: Any
  step: jax.Array


@functools.lru_cache(maxsize=64)
def create_optimizer(*, optimizer: str = "adamw", learning_rate: float = 3e-3,
                     weight_decay: float = 1e-4, schedule: str = "cosine",
                     warmup_steps: int = 0, total_steps: int = 1000,
                     grad_clip: float | None = 1.0) -> optax.GradientTransformation:
  """optax chain: global-norm clipping, then Adam/AdamW with a (warmup-)cosine schedule.

  Cached on its arguments: the same settings give the same object, so the jitted
  :func:`train_step` (``tx`` is a static argument) compiles once per setting, also across
  runs in one process (a resume, a sweep over seeds).
  """
  if schedule == "cosine":
    lr = optax.warmup_cosine_decay_schedule(0.0, learning_rate, max(warmup_steps, 1),
                                            max(total_steps, warmup_steps + 2),
                                            learning_rate * 0.05)
  else:
    lr = learning_rate
  opt = (optax.adamw(lr, weight_decay=weight_decay) if optimizer == "adamw" else optax.adam(lr))
  parts = [optax.clip_by_global_norm(grad_clip)] if grad_clip else []
  return optax.chain(*parts, opt)


def init_state(model: GATScheduler, tx: optax.GradientTransformation, example: jraph.GraphsTuple,
               *, key: jax.Array) -> TrainState:
  """Initial parameters (from ``key``) and optimiser state (one jitted call)."""
  return _init_state(to_device(example), key, model=model, tx=tx)


@functools.partial(jax.jit, static_argnames=("model", "tx"))
def _init_state(example, key, *, model, tx):
  params = model.init(key, example)["params"]
  with jax.numpy_dtype_promotion("standard"):
    opt_state = tx.init(params)
  return TrainState(params=params, opt_state=opt_state, step=jnp.zeros((), jnp.int32))


@functools.partial(jax.jit, static_argnames=("model", "loss_config", "tx"))
def train_step(state: TrainState, graph: jraph.GraphsTuple, key: jax.Array, *,
               model: GATScheduler, loss_config: LossConfig,
               tx: optax.GradientTransformation) -> tuple[TrainState, jax.Array]:
  """One gradient step on a padded batch; dropout from ``fold_in(key, state.step)``.

  Returns:
    The new state and the batch loss (before the update).
  """
  dkey = jax.random.fold_in(key, state.step)

  def loss(params):
    out = model.apply({"params": params}, graph, deterministic=False, rngs={"dropout": dkey})
    return loss_fn(out, graph, loss_config)

  value, grads = jax.value_and_grad(loss)(state.params)
  # optax's Adam bias correction mixes a Python float with an int32 count; allow the
  # standard promotion there only (jaxpick itself is clean under strict promotion).
  with jax.numpy_dtype_promotion("standard"):
    updates, opt_state = tx.update(grads, state.opt_state, state.params)
  params = optax.apply_updates(state.params, updates)
  return TrainState(params=params, opt_state=opt_state, step=state.step + 1), value


@functools.partial(jax.jit, static_argnames=("model", "loss_config"))
def eval_step(params, graph: jraph.GraphsTuple, *, model: GATScheduler,
              loss_config: LossConfig) -> tuple[jax.Array, jax.Array, jax.Array]:
  """Deterministic forward pass: (node outputs (N, out_dim), node scores (N,), loss)."""
  out = model.apply({"params": params}, graph, deterministic=True)
  return out, node_scores(out, loss_config.head), loss_fn(out, graph, loss_config)


def predict(params, graphs: list[jraph.GraphsTuple], budget: Budget, *, model: GATScheduler,
            loss_config: LossConfig) -> tuple[list[np.ndarray], list[np.ndarray], float]:
  """Per graph: node scores (n,) and raw outputs (n, out_dim); and the mean batch loss."""
  scores, outs, losses, weights = [], [], [], []
  for b in batches(graphs, budget):
    out, s, l = eval_step(params, to_device(b), model=model, loss_config=loss_config)
    out, s = np.asarray(out), np.asarray(s)
    k = int(np.asarray(jraph.get_graph_padding_mask(b)).sum())
    start = 0
    for n in np.asarray(b.n_node)[:k]:
      scores.append(s[start:start + n])
      outs.append(out[start:start + n])
      start += int(n)
    losses.append(float(l))
    weights.append(k)
  return scores, outs, float(np.average(losses, weights=weights))
