"""Analytic KL divergence between multivariate Gaussians, from Cholesky factors.

  KL(p || q) = 1/2 [ tr(Sq^-1 Sp) + (mq - mp)^T Sq^-1 (mq - mp) - k + ln(|Sq| / |Sp|) ]

computed without any inverse: with ``Sp = Lp Lp^T`` and ``Sq = Lq Lq^T``,
``tr(Sq^-1 Sp) = ||Lq^-1 Lp||_F^2``, the quadratic term is ``||Lq^-1 (mq - mp)||^2`` and
``ln |S| = 2 sum log diag L`` (distrax's formulation).

The source's equation 3.6 prints a factor 1/3 instead of 1/2 and drops (mq - mp) from the
quadratic term; this module implements the correct formula above.

All functions act on one pair and broadcast over leading batch axes (``jnp.vectorize``,
i.e. vmap), are jit-able and differentiable.

References:
  Kullback & Leibler (1951); e.g. Duchi, "Derivations for linear algebra and optimization",
  section 9 (KL of multivariate normals); distrax ``MultivariateNormalTri.kl_divergence``.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
from jax.scipy.linalg import solve_triangular


def default_jitter(dtype) -> float:
  """Relative diagonal loading used by :func:`gaussian_kl`: ``10 * eps(dtype)``.

  1.2e-6 in float32, 2.2e-15 in float64: negligible for well-conditioned covariances, and
  enough to make the Cholesky factor of a singular (e.g. rank-1) covariance finite.
  """
  return float(10 * jnp.finfo(dtype).eps)


def _chol(cov, jitter):
  k = cov.shape[-1]
  cov = 0.5 * (cov + cov.T)
  # Relative to trace(S) >= lambda_max (not to the mean diagonal): Cholesky is backward stable
  # only when lambda_min exceeds about k eps lambda_max, and the ProMP weight covariances put
  # nearly all of their trace in one direction (float32 Cholesky of a 10-demo, 56-dim fit
  # failed with the mean-diagonal scale).
  scale = jnp.maximum(jnp.trace(cov), jnp.finfo(cov.dtype).tiny)
  return jnp.linalg.cholesky(cov + jnp.asarray(jitter, cov.dtype) * scale
                             * jnp.eye(k, dtype=cov.dtype))


def _check_pair(mean_p, a_p, mean_q, a_q, name, square=True):
  for m, a, lab in ((mean_p, a_p, "p"), (mean_q, a_q, "q")):
    if m.ndim < 1:
      raise ValueError(f"{name}: mean_{lab} must have a trailing dimension, got shape {m.shape}")
    k = m.shape[-1]
    want = (k, k) if square else (k,)
    if a.shape[-len(want):] != want:
      raise ValueError(f"{name}: mean_{lab} has dimension {k} but its covariance has shape "
                       f"{a.shape}")
  if mean_p.shape[-1] != mean_q.shape[-1]:
    raise ValueError(f"{name}: dimension mismatch, p has {mean_p.shape[-1]}, q has "
                     f"{mean_q.shape[-1]}")


def _promote(*xs):
  dtype = jnp.result_type(*[jnp.asarray(x).dtype for x in xs])
  if not jnp.issubdtype(dtype, jnp.floating):
    dtype = jnp.result_type(float)
  return [jnp.asarray(x, dtype) for x in xs]


def _kl_chol_one(mean_p, chol_p, mean_q, chol_q):
  k = mean_p.shape[-1]
  a = solve_triangular(chol_q, chol_p, lower=True)
  diff = solve_triangular(chol_q, mean_q - mean_p, lower=True)
  logdet = 2.0 * (jnp.sum(jnp.log(jnp.abs(jnp.diagonal(chol_q))))
                  - jnp.sum(jnp.log(jnp.abs(jnp.diagonal(chol_p)))))
  return 0.5 * (jnp.sum(a * a) + jnp.sum(diff * diff) - k + logdet)


_kl_chol = jnp.vectorize(_kl_chol_one, signature="(k),(k,k),(k),(k,k)->()")


def gaussian_kl_cholesky(mean_p: jax.Array, chol_p: jax.Array, mean_q: jax.Array,
                         chol_q: jax.Array) -> jax.Array:
  """KL(p || q) from lower Cholesky factors ``Sp = Lp Lp^T``, ``Sq = Lq Lq^T``.

  Args:
    mean_p: ``(..., k)``.
    chol_p: ``(..., k, k)`` lower-triangular with nonzero diagonal.
    mean_q: ``(..., k)``.
    chol_q: ``(..., k, k)``.

  Returns:
    ``(...)`` KL divergences (batch axes broadcast).

  Raises:
    ValueError: at trace time on a dimension mismatch.
  """
  mean_p, chol_p, mean_q, chol_q = _promote(mean_p, chol_p, mean_q, chol_q)
  _check_pair(mean_p, chol_p, mean_q, chol_q, "gaussian_kl_cholesky")
  return _kl_chol(mean_p, chol_p, mean_q, chol_q)


def gaussian_kl(mean_p: jax.Array, cov_p: jax.Array, mean_q: jax.Array, cov_q: jax.Array, *,
                jitter: float | None = None) -> jax.Array:
  """KL(p || q) between ``N(mean_p, cov_p)`` and ``N(mean_q, cov_q)``.

  0.5 [ tr(Sq^-1 Sp) + (mq - mp)^T Sq^-1 (mq - mp) - k + ln(|Sq| / |Sp|) ],

  evaluated from Cholesky factors (no inverses). Both covariances are symmetrised and loaded
  with ``jitter * trace(S) * I`` before factorisation (default
  :func:`default_jitter`: 10 eps of the dtype), so the result is finite for ill-conditioned
  and even singular input; it is then the KL of the slightly regularised Gaussians.

  Args:
    mean_p: ``(..., k)``.
    cov_p: ``(..., k, k)`` symmetric positive (semi)definite.
    mean_q: ``(..., k)``.
    cov_q: ``(..., k, k)``.
    jitter: relative diagonal loading (``None``: :func:`default_jitter`; 0 for none).

  Returns:
    ``(...)`` KL divergences in nats (batch axes broadcast, as under vmap).

  Raises:
    ValueError: at trace time on a dimension mismatch.

  Example:
    >>> gaussian_kl(jnp.zeros(2), jnp.eye(2), jnp.ones(2),
    ...             2 * jnp.eye(2))  # 0.5 (1 + 1 - 2 + 2 ln 2)

  References:
    The source's equation 3.6, corrected (factor 1/2, (mq - mp) in the quadratic term).
  """
  mean_p, cov_p, mean_q, cov_q = _promote(mean_p, cov_p, mean_q, cov_q)
  _check_pair(mean_p, cov_p, mean_q, cov_q, "gaussian_kl")
  jit = default_jitter(mean_p.dtype) if jitter is None else jitter
  chol = jnp.vectorize(lambda c: _chol(c, jit), signature="(k,k)->(k,k)")
  return _kl_chol(mean_p, chol(cov_p), mean_q, chol(cov_q))


def _kl_diag_one(mean_p, var_p, mean_q, var_q):
  k = mean_p.shape[-1]
  return 0.5 * (jnp.sum(var_p / var_q) + jnp.sum((mean_q - mean_p) ** 2 / var_q) - k
                + jnp.sum(jnp.log(var_q)) - jnp.sum(jnp.log(var_p)))


def gaussian_kl_diag(mean_p: jax.Array, var_p: jax.Array, mean_q: jax.Array,
                     var_q: jax.Array) -> jax.Array:
  """KL(p || q) for diagonal covariances given as variances (the fast path).

  0.5 sum_i [ vp_i / vq_i + (mq_i - mp_i)^2 / vq_i - 1 + ln vq_i - ln vp_i ].

  Args:
    mean_p, var_p, mean_q, var_q: ``(..., k)``; variances > 0.

  Returns:
    ``(...)`` KL divergences.
  """
  mean_p, var_p, mean_q, var_q = _promote(mean_p, var_p, mean_q, var_q)
  _check_pair(mean_p, var_p, mean_q, var_q, "gaussian_kl_diag", square=False)
  return jnp.vectorize(_kl_diag_one, signature="(k),(k),(k),(k)->()")(mean_p, var_p, mean_q,
                                                                      var_q)


# --------------------------------------------------------------------------------------------
# The per-step trajectory KL (one function for the ProMP report and the deep ProMPs).

DEFAULT_OBS_NOISE = 1e-4
"""sigma_y^2 (rad^2) of the per-step trajectory marginals used by :func:`trajectory_kl`."""


class StepMarginals(NamedTuple):
  """Per-time-step joint marginals of a trajectory distribution.

  Attributes:
    mean: ``(..., T, D)`` ``Phi_t mu``.
    cov: ``(..., T, D, D)`` ``Psi_t^T Sigma Psi_t + sigma_y^2 I``.
  """
  mean: jax.Array
  cov: jax.Array


def step_marginals(dist, phi: jax.Array, obs_noise: float = DEFAULT_OBS_NOISE) -> StepMarginals:
  """The :class:`StepMarginals` of a weight distribution (or a batch of them).

  Args:
    dist: a ``WeightDistribution`` with mean ``(..., D*B)`` and cov ``(..., D*B, D*B)``
      (DoF-major weights).
    phi: ``(T, B)`` basis matrix.
    obs_noise: sigma_y^2, added to every step's covariance.

  Returns:
    mean ``(..., T, D)`` and cov ``(..., T, D, D)`` in the dtype of ``dist``.
  """
  from jaxpick.promp._distributions import (WeightDistribution, trajectory_mean,
                                            trajectory_step_cov)
  mean = jnp.asarray(dist.mean)
  cov = jnp.asarray(dist.cov)
  k = mean.shape[-1]
  if cov.shape[-2:] != (k, k) or cov.shape[:-2] != mean.shape[:-1]:
    raise ValueError(f"step_marginals: mean {mean.shape} and cov {cov.shape} do not match")
  phi = jnp.asarray(phi, mean.dtype)
  if k % phi.shape[-1]:
    raise ValueError(f"step_marginals: {k} weights are not a multiple of {phi.shape[-1]} basis "
                     "functions")
  batch = mean.shape[:-1]
  m, c = mean.reshape((-1, k)), cov.reshape((-1, k, k))

  def one(mi, ci):
    d = WeightDistribution(mi, ci)
    return trajectory_mean(d, phi), trajectory_step_cov(d, phi, obs_noise)

  tm, tc = jax.vmap(one)(m, c)
  return StepMarginals(tm.reshape(batch + tm.shape[1:]), tc.reshape(batch + tc.shape[1:]))


def _marginals_of(x, phi, obs_noise):
  from jaxpick.promp._distributions import WeightDistribution
  if isinstance(x, StepMarginals):
    return x
  if isinstance(x, WeightDistribution):
    return step_marginals(x, phi, obs_noise)
  mean, cov = x  # any (mean (..., T, D), cov (..., T, D, D)) pair
  return StepMarginals(jnp.asarray(mean), jnp.asarray(cov))


def trajectory_kl(p, q, phi: jax.Array, obs_noise: float = DEFAULT_OBS_NOISE, *,
                  jitter: float | None = None) -> jax.Array:
  """``sum_t KL(p_t || q_t)`` over the per-step joint marginals on a phase grid.

  ``p_t = N(Phi_t mu_p, Psi_t^T Sigma_p Psi_t + sigma_y^2 I)`` (D-dimensional, the joints
  coupled), likewise ``q_t``; each term is :func:`gaussian_kl`. This is the trajectory-space
  divergence jaxpick uses instead of the weight-space KL, whose fitted covariances have
  eigenvalues up to ~1e5 along directions that cancel in trajectory space (``docs/promp.md``).

  Args:
    p, q: each a ``WeightDistribution`` (mean ``(..., D*B)``), a :class:`StepMarginals`, or a
      ``(mean (..., T, D), cov (..., T, D, D))`` tuple of precomputed marginals (e.g. targets
      computed once in float64 on the host). Batch axes broadcast.
    phi: ``(T, B)`` basis matrix (used for the weight distributions).
    obs_noise: sigma_y^2 added to the step covariances of weight distributions.
    jitter: as in :func:`gaussian_kl`.

  Returns:
    ``(...)`` summed KLs in nats.

  Example:
    >>> d = WeightDistribution(jnp.zeros(56), jnp.eye(56))
    >>> trajectory_kl(d, d, basis_matrix_np(25))   # 0.0

  References:
    Paraschos et al. (2013), eq. 2 (the step marginal); the KL as in :func:`gaussian_kl`.
  """
  mp, mq = _marginals_of(p, phi, obs_noise), _marginals_of(q, phi, obs_noise)
  a, b, c, d = _promote(mp.mean, mp.cov, mq.mean, mq.cov)
  return jnp.sum(gaussian_kl(a, b, c, d, jitter=jitter), axis=-1)
