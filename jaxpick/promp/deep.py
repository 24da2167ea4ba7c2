"""Deep ProMP: a network from target features to a ProMP weight distribution, trained with KL.

The network (:class:`DeepProMP`, an MLP) maps a feature vector of a target (for the
simulated demonstrations: the pre-grasp goal position; image embeddings can be appended) to a
weight distribution ``N(mu, Sigma)`` over the ``D * B`` ProMP weights, with
``Sigma = F F^T + diag(exp(s))`` (``F`` of rank ``r``), so every prediction is a valid
covariance. It is trained to match the ProMPs fitted to each target's demonstrations.

The loss is the KL divergence ``KL(target || predicted)``, summed over the per-time-step joint
marginals (7-dim, observation noise ``sigma_y^2``) on a phase grid. It is not the weight-space
KL: the weight covariances fitted to demonstrations have eigenvalues up to ~1e5 along
directions that cancel in trajectory space (``docs/promp.md``). A weight-space KL would be
dominated by those directions, and in float32 it is not even computable.
"""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Sequence

import flax.linen as nn
import jax
import jax.numpy as jnp
import numpy as np
import optax

from jaxpick.promp._basis import DEFAULT_NUM_BASIS, basis_matrix_np
from jaxpick.promp._distributions import WeightDistribution
from jaxpick.promp._kl import DEFAULT_OBS_NOISE, StepMarginals, trajectory_kl
from jaxpick.promp._kl import step_marginals as _step_marginals

__all__ = ["DEFAULT_OBS_NOISE", "DEFAULT_PHASES", "DeepProMP", "DeepProMPFit", "Marginals",
           "StepMarginals", "fit_deep_promp", "step_marginals", "to_distribution",
           "trajectory_kl"]
DEFAULT_PHASES = 25


class DeepProMP(nn.Module):
  """MLP from features ``(..., F)`` to a weight distribution over ``num_dofs * num_basis``.

  Attributes:
    num_dofs, num_basis: D and B.
    rank: rank r of the covariance factor.
    hidden: widths of the hidden layers (ReLU).
    min_log_var: floor of the diagonal's log variance (keeps ``Sigma`` positive definite).
  """
  num_dofs: int = 7
  num_basis: int = DEFAULT_NUM_BASIS
  rank: int = 8
  hidden: Sequence[int] = (128, 128)
  min_log_var: float = -14.0

  @nn.compact
  def __call__(self, x: jax.Array) -> tuple[jax.Array, jax.Array, jax.Array]:
    """Returns ``(mean (..., K), factor (..., K, r), log_var (..., K))``, K = D * B."""
    k = self.num_dofs * self.num_basis
    h = x
    for i, w in enumerate(self.hidden):
      h = nn.relu(nn.Dense(w, name=f"hidden_{i}")(h))
    mean = nn.Dense(k, name="mean")(h)
    factor = nn.Dense(k * self.rank, name="factor",
                      kernel_init=nn.initializers.variance_scaling(0.01, "fan_in", "normal"))(h)
    log_var = nn.Dense(k, name="log_var")(h)
    log_var = self.min_log_var + nn.softplus(log_var - self.min_log_var)
    return mean, factor.reshape(factor.shape[:-1] + (k, self.rank)), log_var


def to_distribution(outputs) -> WeightDistribution:
  """The :class:`WeightDistribution` of a :class:`DeepProMP` output."""
  mean, factor, log_var = outputs
  k = log_var.shape[-1]
  eye = jnp.eye(k, dtype=log_var.dtype).reshape((1,) * (log_var.ndim - 1) + (k, k))
  cov = jnp.einsum("...ir,...jr->...ij", factor, factor) + jnp.exp(log_var)[..., None] * eye
  return WeightDistribution(mean, cov)


Marginals = StepMarginals  # the name this module used before the KL moved to promp._kl


def step_marginals(dists: WeightDistribution, phi, obs_noise: float = DEFAULT_OBS_NOISE
                   ) -> StepMarginals:
  """Per-step marginals of a batch of weight distributions as NumPy arrays, computed in
  float64 on the host (where the ill-conditioned fitted covariances lose nothing to
  round-off): :func:`jaxpick.promp.step_marginals` under ``jax.enable_x64``."""
  with jax.enable_x64(True):
    m = _step_marginals(WeightDistribution(jnp.asarray(np.asarray(dists.mean), jnp.float64),
                                           jnp.asarray(np.asarray(dists.cov), jnp.float64)),
                        jnp.asarray(np.asarray(phi), jnp.float64), obs_noise)
    return StepMarginals(np.asarray(m.mean), np.asarray(m.cov))


@dataclasses.dataclass(frozen=True, eq=False)
class DeepProMPFit:
  """A trained :class:`DeepProMP` and how to use it.

  Attributes:
    model: the module; params: its parameters.
    x_mean, x_std: feature standardisation (applied by :meth:`predict`).
    history: training loss per logged step, ``[(step, loss)]``.
  """
  model: DeepProMP
  params: dict
  x_mean: np.ndarray
  x_std: np.ndarray
  history: list

  def predict(self, x) -> WeightDistribution:
    """Weight distributions for features ``(N, F)`` (float32)."""
    z = (np.asarray(x, np.float32) - self.x_mean) / self.x_std
    return to_distribution(_apply(self.model, self.params, jnp.asarray(z, jnp.float32)))


@functools.partial(jax.jit, static_argnums=0)
def _apply(model, params, x):
  return model.apply({"params": params}, x)


def fit_deep_promp(x, targets: WeightDistribution, *, key: jax.Array, steps: int = 3000,
                   learning_rate: float = 3e-3, model: DeepProMP | None = None,
                   num_phases: int = DEFAULT_PHASES, obs_noise: float = DEFAULT_OBS_NOISE,
                   log_every: int = 100) -> DeepProMPFit:
  """Trains a :class:`DeepProMP` on (features, fitted ProMP) pairs, full batch, Adam.

  Args:
    x: ``(N, F)`` features of N targets.
    targets: the N fitted weight distributions (mean ``(N, K)``, cov ``(N, K, K)``; float64
      preferred).
    key: PRNG key (initialisation).
    steps, learning_rate: Adam steps (cosine decay to 0).
    model: the module (default ``DeepProMP()`` with K = 56).
    num_phases: phase points of the trajectory KL.
    obs_noise: sigma_y^2 of the per-step marginals.
    log_every: loss logging interval.

  Raises:
    ValueError: mismatched shapes, or fewer than 2 targets.
  """
  x = np.asarray(x, np.float64)
  n = x.shape[0]
  if x.ndim != 2 or n < 2:
    raise ValueError(f"fit_deep_promp: features must be (N >= 2, F), got {x.shape}")
  model = DeepProMP() if model is None else model
  k = model.num_dofs * model.num_basis
  if np.shape(targets.mean) != (n, k) or np.shape(targets.cov) != (n, k, k):
    raise ValueError(f"fit_deep_promp: targets must be mean ({n}, {k}) and cov ({n}, {k}, {k}) "
                     f"for {n} features, got {np.shape(targets.mean)} and "
                     f"{np.shape(targets.cov)}")
  phi = basis_matrix_np(num_phases, num_basis=model.num_basis)
  marg = step_marginals(targets, phi, obs_noise)
  x_mean, x_std = x.mean(0), np.maximum(x.std(0), 1e-6)
  z = jnp.asarray((x - x_mean) / x_std, jnp.float32)
  tm, tc = jnp.asarray(marg.mean, jnp.float32), jnp.asarray(marg.cov, jnp.float32)
  phi32 = jnp.asarray(phi, jnp.float32)
  params = model.init(key, z[:1])["params"]
  # Start the mean head at the average target (a sane first prediction).
  mean_bias = jnp.asarray(np.asarray(targets.mean, np.float64).mean(0), jnp.float32)
  params = {**params, "mean": {**params["mean"], "bias": mean_bias}}
  tx = optax.adam(optax.cosine_decay_schedule(learning_rate, steps))
  # optax mixes its int32 step count with floats: standard promotion there only (as in
  # jaxpick.train; jaxpick itself is clean under strict promotion).
  with jax.numpy_dtype_promotion("standard"):
    opt = tx.init(params)

  def loss_fn(p):
    return jnp.mean(trajectory_kl((tm, tc), to_distribution(model.apply({"params": p}, z)),
                                  phi32, obs_noise)) / num_phases

  @jax.jit
  def step(p, o):
    loss, g = jax.value_and_grad(loss_fn)(p)
    with jax.numpy_dtype_promotion("standard"):
      upd, o = tx.update(g, o, p)
    return optax.apply_updates(p, upd), o, loss

  history = []
  for i in range(steps):
    params, opt, loss = step(params, opt)
    if i % log_every == 0 or i == steps - 1:
      history.append((i, float(loss)))
  return DeepProMPFit(model=model, params=params, x_mean=x_mean.astype(np.float32),
                      x_std=x_std.astype(np.float32), history=history)
