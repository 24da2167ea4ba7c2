"""Statistics of demonstration sets under a ProMP fit, and pseudo-demonstrations.

The engine behind the ProMP report (:mod:`jaxpick.reports.promp`): per target, the joint-coupled
and the per-DoF fits, leave-one-out KL (weight space and per-step trajectory marginals),
held-out log-likelihood, the conditioning error at the held-out demo's end, and the realism of
samples (nearest-demo RMSE). It returns arrays; the report summarises and draws them.
"""

from __future__ import annotations

import functools
import math

import jax
import jax.numpy as jnp
import numpy as np

from jaxpick.promp._basis import basis_functions
from jaxpick.promp._demos import DEFAULT_COND_NOISE
from jaxpick.promp._distributions import (WeightDistribution, condition,
                                          fit_weight_distribution, sample_trajectories,
                                          sample_weights, trajectory_mean)
from jaxpick.promp._kl import gaussian_kl, step_marginals, trajectory_kl


def _logpdf_chol(x, mean, cov):
  k = x.shape[-1]
  chol = jnp.linalg.cholesky(cov)
  z = jax.scipy.linalg.solve_triangular(chol, x - mean, lower=True)
  return -0.5 * (jnp.sum(z * z) + 2 * jnp.sum(jnp.log(jnp.diagonal(chol)))
                 + k * math.log(2 * math.pi))


def _traj_loglik(y, dist, phi, obs_noise):
  """sum_t log N(y_t; Phi_t mu, Psi_t^T Sigma Psi_t + sigma_y^2 I): per-step joint marginals."""
  m, c = step_marginals(dist, phi, obs_noise)
  return jnp.sum(jax.vmap(_logpdf_chol)(y, m, c))


@functools.partial(jax.jit, static_argnames=("num_dofs", "obs_noise"))
def _group_stats(w, mask, q_end, q_grid, *, num_dofs, obs_noise):
  """Per target: full/block fits, leave-one-out KL, held-out log-likelihood, conditioning.

  Weight-space KLs are only meaningful in float64 (the weight covariances have condition
  numbers ~1e11 with lambda = 1e-12; see docs/promp.md), so the report calls this with
  float64 inputs under ``jax.enable_x64``. Trajectory-space quantities use the per-step joint
  marginals with observation noise ``obs_noise`` (rad^2).

  Args:
    w: (G, N, D*B) weights; mask (G, N); q_end (G, N, D) final configurations;
      q_grid (G, N, T, D) demos resampled to the phase grid.
  """
  n = w.shape[1]
  phi = basis_functions(jnp.linspace(0.0, 1.0, q_grid.shape[2], dtype=w.dtype))
  psi_end = basis_functions(jnp.asarray(1.0, w.dtype))

  def one_group(wg, mg, qe, qg):
    full = fit_weight_distribution(wg, mg, num_dofs=num_dofs)
    blk = fit_weight_distribution(wg, mg, num_dofs=num_dofs, block_diagonal=True)
    kl_cpl = gaussian_kl(full.mean, full.cov, blk.mean, blk.cov)
    kl_cpl_t = trajectory_kl(full, blk, phi, obs_noise)

    def leave(i):
      mi = mg & (jnp.arange(n) != i)
      lf = fit_weight_distribution(wg, mi, num_dofs=num_dofs)
      lb = fit_weight_distribution(wg, mi, num_dofs=num_dofs, block_diagonal=True)
      kl_loo = gaussian_kl(lf.mean, lf.cov, full.mean, full.cov)
      kl_loo_b = gaussian_kl(lb.mean, lb.cov, blk.mean, blk.cov)
      kl_loo_t = trajectory_kl(lf, full, phi, obs_noise)
      ll_f = _traj_loglik(qg[i], lf, phi, obs_noise)
      ll_b = _traj_loglik(qg[i], lb, phi, obs_noise)
      c = condition(lf, 1.0, qe[i], DEFAULT_COND_NOISE)
      end_err = jnp.max(jnp.abs(psi_end @ c.mean.reshape(num_dofs, -1).T - qe[i]))
      rmse_c = jnp.sqrt(jnp.mean((trajectory_mean(c, phi) - qg[i]) ** 2))
      rmse_u = jnp.sqrt(jnp.mean((trajectory_mean(lf, phi) - qg[i]) ** 2))
      return kl_loo, kl_loo_b, kl_loo_t, ll_f, ll_b, end_err, rmse_c, rmse_u

    per = jax.vmap(leave)(jnp.arange(n))
    return full, blk, (kl_cpl, kl_cpl_t), per

  # lax.map (a scan over targets), not vmap: a vmap over targets of the nested leave-one-out
  # vmap deadlocked XLA:CPU (jaxlib 0.10.2) for >= 2 targets; one target at a time is fine.
  return jax.lax.map(lambda a: one_group(*a), (w, mask, q_end, q_grid))


GROUP_CHUNK = 1


def demo_group_statistics(w, mask, q_end, q_grid, *, num_dofs, obs_noise, chunk=GROUP_CHUNK):
  """:func:`_group_stats` (per target: full and per-DoF fits, leave-one-out KL, held-out
  log-likelihood, conditioning error) over chunks of ``chunk`` targets (the last one padded),
  concatenated.

  One compilation for all chunks. Chunking works around an XLA:CPU hang (jaxlib 0.10.2) seen
  with this computation on 95 targets at once (30 at once ran fine); see docs/promp.md.
  """
  g = w.shape[0]
  outs = []
  for start in range(0, g, chunk):
    idx = np.minimum(np.arange(start, start + chunk), g - 1)
    outs.append(_group_stats(w[idx], mask[idx], q_end[idx], q_grid[idx], num_dofs=num_dofs,
                             obs_noise=obs_noise))
  return jax.tree.map(lambda *xs: jnp.concatenate(xs)[:g], *outs)


@functools.partial(jax.jit, static_argnames=("num_samples",))
def sample_realism(full, blk, q_grid, mask, key, *, num_samples):
  """Nearest-demo RMSE of samples from the full and the per-DoF fit, per target."""
  phi = basis_functions(jnp.linspace(0.0, 1.0, q_grid.shape[2], dtype=q_grid.dtype))

  def one(f, b, qg, m, k):
    kf, kb = jax.random.split(k)
    out = []
    for dist, kk in ((f, kf), (b, kb)):
      ys = sample_trajectories(dist, phi, num_samples, key=kk)  # (S, T, D)
      d = jnp.sqrt(jnp.mean((ys[:, None] - qg[None]) ** 2, axis=(2, 3)))  # (S, N)
      d = jnp.where(m[None], d, jnp.inf)
      out.append(jnp.mean(jnp.min(d, axis=1)))
    return jnp.stack(out)

  keys = jax.random.split(key, q_grid.shape[0])
  return jax.vmap(one)(full, blk, q_grid, mask, keys)


def pseudo_demos(records, *, key: jax.Array, n_per_target: int = 10, t_min: int = 150,
                     t_max: int = 300, noise_std: float = 1e-3):
  """Pseudo-demonstrations from ProMP distributions (e.g. the lab's files): sampled weights on
  random durations.

  Each demo draws weights from the file's distribution, a duration in [t_min, t_max] steps,
  evaluates Phi on its own phase grid and adds i.i.d. noise of ``noise_std`` rad.

  Args:
    records: objects with ``mean`` ``(D, B)`` and ``weight_cov()`` ``(D*B, D*B)``
      (:class:`jaxpick.promp.LabProMP`).

  Returns:
    ``(q (M, t_max, 7) float32, lengths (M,), cluster_id (M,) zeros, target_id (M,))``.
  """
  f = len(records)
  mean = jnp.asarray(np.stack([r.mean.reshape(-1) for r in records]), jnp.float32)
  cov = jnp.asarray(np.stack([r.weight_cov() for r in records]), jnp.float32)
  d, b = records[0].mean.shape
  kw, kl, kn = jax.random.split(key, 3)
  w = jax.vmap(lambda mu, c, k: sample_weights(WeightDistribution(mu, c), n_per_target, key=k))(
      mean, cov, jax.random.split(kw, f)).reshape(f * n_per_target, d, b)
  lengths = jax.random.randint(kl, (f * n_per_target,), t_min, t_max + 1)

  def one(wi, n, k):
    ph = jnp.minimum(jnp.arange(t_max, dtype=jnp.float32) / (n - 1).astype(jnp.float32), 1.0)
    qi = basis_functions(ph) @ wi.T + noise_std * jax.random.normal(k, (t_max, d))
    last = qi[n - 1]
    return jnp.where((jnp.arange(t_max) >= n)[:, None], last[None], qi)
  q = jax.jit(jax.vmap(one))(w, lengths, jax.random.split(kn, f * n_per_target))
  tid = np.repeat(np.arange(f), n_per_target).astype(np.int32)
  return np.asarray(q), np.asarray(lengths, np.int32), np.zeros_like(tid), tid
