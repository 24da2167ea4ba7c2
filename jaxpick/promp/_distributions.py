"""Gaussian weight and trajectory distributions, sampling, compression and conditioning.

A ProMP over D DoFs with B basis functions is a Gaussian over the DoF-major flattened weights
``w in R^{D B}``: ``w ~ N(mu, Sigma)``. The trajectory at phase z is ``y(z) = Psi(z)^T w +
eps``, ``Psi(z) = blockdiag(psi(z), ..., psi(z))``, so the trajectory distribution is
Gaussian with mean ``Psi^T mu`` and covariance ``Psi^T Sigma Psi + Sigma_y``.

The full covariance couples all joints (the improvement the source proposes over one ProMP
per joint); :func:`fit_weight_distribution` with ``block_diagonal=True`` gives the per-DoF
variant for comparison.

References:
  Paraschos et al. (2013), sections 2.1-2.3 (eqs. 2-6, conditioning eq. 5);
  Schäfer & Strimmer (2005), "A shrinkage approach to large-scale covariance matrix
  estimation", SAGMB 4(1), target D (diagonal), Table 1.
"""

from __future__ import annotations

import functools
from typing import NamedTuple

import jax
import jax.numpy as jnp
from jax.scipy.linalg import cho_factor, cho_solve

from jaxpick.promp._basis import DEFAULT_WIDTH, basis_functions

DEFAULT_JITTER = 1e-9


class WeightDistribution(NamedTuple):
  """``N(mean, cov)`` over DoF-major flattened weights (a pytree; batch by leading axes).

  Attributes:
    mean: ``(D * B,)``.
    cov: ``(D * B, D * B)``.
  """
  mean: jax.Array
  cov: jax.Array


class TrajectoryDistribution(NamedTuple):
  """Gaussian trajectory distribution on T phase points.

  Attributes:
    mean: ``(T, D)`` mean trajectory ``Phi mu``.
    cov: ``(T, D, T, D)`` full covariance ``Psi Sigma Psi^T + Sigma_y`` (``cov[t, d, s, e]``
      = Cov(q_t[d], q_s[e])); reshape to ``(T*D, T*D)`` for a time-major vector.
  """
  mean: jax.Array
  cov: jax.Array


def _weights_matrix(weights):
  if weights.ndim == 3:  # (N, D, B)
    return weights.reshape(weights.shape[0], -1)
  if weights.ndim == 2:
    return weights
  raise ValueError(f"weights must be (N, D, B) or (N, D*B), got shape {weights.shape}")


def fit_weight_distribution(weights: jax.Array, mask: jax.Array | None = None, *,
                            num_dofs: int | None = None, block_diagonal: bool = False,
                            shrinkage: float | jax.Array | None = None,
                            target: str = "per_dof",
                            jitter: float = DEFAULT_JITTER) -> WeightDistribution:
  """Fits ``N(mu, Sigma)`` to the weights of the demonstrations of one target.

  ``mu`` is the sample mean and ``S`` the unbiased sample covariance (``1 / (N - 1)``). With
  few demonstrations (N < D B, typically 10 demos and 56 weights) S is singular, so it is
  shrunk towards a target T,

    Sigma = (1 - alpha) S + alpha T + jitter * mean(diag S) * I,

  with ``alpha`` estimated from the data unless given (Schäfer & Strimmer 2005:
  ``alpha = sum_{(i,j) off T} Var(s_ij) / sum_{(i,j) off T} s_ij^2``, over the entries the
  target sets to zero, clipped to [0, 1]).

  Targets: ``"per_dof"`` (default) is the block-diagonal S (one ProMP per joint), so the
  estimate interpolates between the joint-coupled and the per-DoF ProMP and keeps every
  within-DoF correlation; it is positive definite once N - 1 >= B. ``"diagonal"`` is
  diag(S). Beware the diagonal target with ill-determined weights (h = 0.07, lambda = 1e-12):
  the weights then carry huge, exactly anti-correlated variance along the near-null
  direction of Phi (the lab files' s1 ~ 1e4-1e6), which cancels in trajectory space; removing
  those correlations turns it into trajectory variance of tens of rad.

  Args:
    weights: ``(N, D, B)`` or ``(N, D * B)`` weights of N demonstrations.
    mask: optional ``(N,)`` bool, which demonstrations to use (for padded groups under vmap;
      at least 2 must be True).
    num_dofs: D, needed for the per-DoF target/variant when weights are ``(N, D * B)``.
    block_diagonal: zero all cross-DoF blocks (the per-DoF ProMP for comparison).
    shrinkage: fixed alpha in [0, 1] (None: estimated; 0: plain sample covariance).
    target: ``"per_dof"`` or ``"diagonal"``.
    jitter: diagonal loading relative to mean(diag S) (default 1e-9; keep it small, see
      above: the mean diagonal is dominated by the ill-determined directions).

  Returns:
    :class:`WeightDistribution` with mean ``(D*B,)`` and cov ``(D*B, D*B)``.

  Raises:
    ValueError: on bad shapes, an unknown target, or a per-DoF request without a known D.
  """
  weights = jnp.asarray(weights)
  if weights.ndim == 3:
    num_dofs = weights.shape[1]
  x = _weights_matrix(weights)
  n, p = x.shape
  dtype = x.dtype
  m = jnp.ones((n,), dtype) if mask is None else jnp.asarray(mask).astype(dtype)
  cnt = m.sum()
  mean = (m[:, None] * x).sum(0) / cnt
  xc = (x - mean[None]) * m[:, None]
  s = xc.T @ xc / jnp.maximum(cnt - 1, 1)
  diag = jnp.diagonal(s)
  eye = jnp.eye(p, dtype=dtype)
  if target not in ("per_dof", "diagonal"):
    raise ValueError(f"fit_weight_distribution: target must be 'per_dof' or 'diagonal', got "
                     f"{target!r}")
  if (target == "per_dof" or block_diagonal) and num_dofs is None:
    raise ValueError("fit_weight_distribution: the per-DoF target/variant needs num_dofs for "
                     "(N, D*B) weights")
  keep = block_mask(num_dofs, p // num_dofs, dtype) if target == "per_dof" else eye
  if shrinkage is None:
    # Schäfer & Strimmer (2005): Var(s_ij) = n / (n-1)^3 sum_k (w_kij - mean_k w_kij)^2 with
    # w_kij = xc_ki xc_kj.
    # sum_k (w_kij - wbar_ij)^2 = sum_k xc_ki^2 xc_kj^2 - n wbar_ij^2: one matmul, no
    # (N, p, p) temporary (padded rows of xc are zero).
    wbar = xc.T @ xc / cnt
    x2 = xc * xc
    var_s = (x2.T @ x2 - cnt * wbar * wbar) * cnt / jnp.maximum(cnt - 1, 1) ** 3
    off = 1 - keep
    den = (s * s * off).sum()
    alpha = jnp.where(den > 0, (var_s * off).sum() / jnp.where(den > 0, den, 1), 1.0)
    alpha = jnp.clip(alpha, 0.0, 1.0)
  else:
    alpha = jnp.asarray(shrinkage, dtype)
  cov = (1 - alpha) * s + alpha * (s * keep)
  if block_diagonal:
    cov = cov * block_mask(num_dofs, p // num_dofs, dtype)
  scale = jnp.maximum(jnp.mean(diag), jnp.finfo(dtype).tiny)
  cov = cov + jnp.asarray(jitter, dtype) * scale * eye
  return WeightDistribution(mean, 0.5 * (cov + cov.T))


def block_mask(num_dofs: int, num_basis: int, dtype=None) -> jax.Array:
  """``kron(I_D, ones(B, B))``: 1 inside the per-DoF diagonal blocks, 0 elsewhere."""
  dtype = dtype or jnp.result_type(float)
  return jnp.kron(jnp.eye(num_dofs, dtype=dtype), jnp.ones((num_basis, num_basis), dtype))


def trajectory_mean(dist: WeightDistribution, phi: jax.Array) -> jax.Array:
  """Mean trajectory ``Phi mu`` (T, D) from ``(D*B,)`` mean and ``(T, B)`` basis."""
  b = phi.shape[-1]
  return phi @ dist.mean.reshape(-1, b).T


def _step_cov_blocks(dist, phi):
  b = phi.shape[-1]
  d = dist.mean.shape[-1] // b
  c = dist.cov.reshape(d, b, d, b)
  return c, d


def trajectory_step_cov(dist: WeightDistribution, phi: jax.Array,
                        obs_noise: float | jax.Array = 0.0) -> jax.Array:
  """Per-time-step covariance ``Psi_t^T Sigma Psi_t + sigma_y^2 I`` (T, D, D).

  Args:
    dist: weight distribution over D*B weights.
    phi: ``(T, B)`` basis.
    obs_noise: sigma_y^2, the observation-noise variance (scalar or ``(D,)``).
  """
  c, d = _step_cov_blocks(dist, phi)
  out = jnp.einsum("tb,dbec,tc->tde", phi, c, phi)
  noise = jnp.broadcast_to(jnp.asarray(obs_noise, phi.dtype), (d,))
  return out + jnp.diag(noise)[None]


def trajectory_distribution(dist: WeightDistribution, phi: jax.Array,
                            obs_noise: float | jax.Array = 0.0) -> TrajectoryDistribution:
  """Full trajectory distribution: mean ``Phi mu`` and covariance ``Psi Sigma Psi^T + Sigma_y``.

  Args:
    dist: weight distribution over D*B DoF-major weights.
    phi: ``(T, B)`` basis matrix.
    obs_noise: sigma_y^2, variance of i.i.d. observation noise (scalar or ``(D,)``).

  Returns:
    :class:`TrajectoryDistribution` with mean ``(T, D)`` and cov ``(T, D, T, D)``.

  References:
    Paraschos et al. (2013), eq. (3).
  """
  c, d = _step_cov_blocks(dist, phi)
  t = phi.shape[0]
  cov = jnp.einsum("tb,dbec,sc->tdse", phi, c, phi)
  noise = jnp.broadcast_to(jnp.asarray(obs_noise, phi.dtype), (d,))
  cov = cov + (jnp.eye(t, dtype=phi.dtype)[:, None, :, None] * jnp.diag(noise)[None, :, None, :])
  return TrajectoryDistribution(trajectory_mean(dist, phi), cov)


def psd_sqrt(cov: jax.Array) -> jax.Array:
  """A factor L with ``L L^T = cov`` from ``eigh`` (negative eigenvalues clipped to 0).

  Used for sampling so that rank-deficient covariances (the lab's rank-1 ones) are sampled
  exactly, without the bias a Cholesky jitter would add. Eigenvalues below
  ``n * eps * lambda_max`` count as zero.
  """
  evals, evecs = jnp.linalg.eigh(0.5 * (cov + jnp.swapaxes(cov, -1, -2)))
  # Eigenvalues within rounding of zero (|lambda| <= n eps lambda_max) are set to 0, so an
  # exactly singular covariance is not widened by sqrt(eps lambda_max) along its null space.
  n = cov.shape[-1]
  tol = n * jnp.finfo(cov.dtype).eps * jnp.max(jnp.abs(evals), axis=-1, keepdims=True)
  evals = jnp.where(evals > tol, evals, 0)
  return evecs * jnp.sqrt(evals)[..., None, :]


def sample_weights(dist: WeightDistribution, num_samples: int, *, key: jax.Array) -> jax.Array:
  """Draws ``(num_samples, D*B)`` weights from ``N(mean, cov)`` (cov may be singular)."""
  eps = jax.random.normal(key, (num_samples, dist.mean.shape[-1]), dist.mean.dtype)
  return dist.mean[None] + eps @ psd_sqrt(dist.cov).T


def sample_trajectories(dist: WeightDistribution, phi: jax.Array, num_samples: int, *,
                        key: jax.Array, obs_noise: float | jax.Array = 0.0) -> jax.Array:
  """Samples trajectories ``Phi w_s (+ eps)`` with ``w_s ~ N(mu, Sigma)``.

  Args:
    dist: weight distribution.
    phi: ``(T, B)`` basis.
    num_samples: S (static).
    key: PRNG key (keyword-only).
    obs_noise: sigma_y^2; when > 0, i.i.d. Gaussian noise of that variance is added.

  Returns:
    ``(S, T, D)`` trajectories.
  """
  kw, ke = jax.random.split(key)
  w = sample_weights(dist, num_samples, key=kw)
  b = phi.shape[-1]
  y = jnp.einsum("tb,sdb->std", phi, w.reshape(num_samples, -1, b))
  noise = jnp.broadcast_to(jnp.asarray(obs_noise, phi.dtype), (y.shape[-1],))
  return y + jnp.sqrt(noise)[None, None] * jax.random.normal(ke, y.shape, y.dtype)


class LowRankCovariance(NamedTuple):
  """Rank-k SVD of a covariance: ``cov ~= u diag(s) v^T`` (the source keeps k = 1).

  Attributes:
    s: ``(k,)`` leading singular values.
    u: ``(p, k)`` left singular vectors.
    v: ``(p, k)`` right singular vectors (equal to u for a PSD matrix).
    variance_kept: fraction of the total variance (trace) kept, ``sum s[:k] / sum s``.
  """
  s: jax.Array
  u: jax.Array
  v: jax.Array
  variance_kept: jax.Array


def compress_covariance(cov: jax.Array, rank: int) -> LowRankCovariance:
  """Rank-k compression of a (PSD) covariance by SVD.

  For a PSD matrix the singular values are the eigenvalues, so ``sum(s[:k]) / sum(s)`` is the
  fraction of the trace (total variance) the compressed matrix keeps.

  Args:
    cov: ``(p, p)`` covariance.
    rank: k in [1, p] (static).

  Returns:
    :class:`LowRankCovariance`.
  """
  p = cov.shape[-1]
  if not 1 <= rank <= p:
    raise ValueError(f"compress_covariance: rank must be in [1, {p}], got {rank}")
  u, s, vt = jnp.linalg.svd(cov, full_matrices=False)
  total = jnp.maximum(s.sum(-1), jnp.finfo(cov.dtype).tiny)
  return LowRankCovariance(s[..., :rank], u[..., :, :rank], jnp.swapaxes(vt, -1, -2)[..., :, :rank],
                           s[..., :rank].sum(-1) / total)


def reconstruct_covariance(low_rank: LowRankCovariance) -> jax.Array:
  """``u diag(s) v^T`` from :func:`compress_covariance`."""
  return (low_rank.u * low_rank.s[..., None, :]) @ jnp.swapaxes(low_rank.v, -1, -2)


def condition(dist: WeightDistribution, phase: float | jax.Array, q_star: jax.Array,
              noise: float | jax.Array = 1e-6, *, width: float = DEFAULT_WIDTH,
              num_basis: int | None = None) -> WeightDistribution:
  """Conditions a ProMP on passing through ``q_star`` (D,) at ``phase`` (Gaussian conditioning).

  With ``Psi`` (D*B x D) the block basis at ``phase`` and ``Sigma_y = noise * I`` the via-point
  noise:

    K = Sigma Psi (Sigma_y + Psi^T Sigma Psi)^-1
    mu' = mu + K (q_star - Psi^T mu),   Sigma' = Sigma - K Psi^T Sigma.

  The conditioned trajectory mean at ``phase`` equals ``q_star`` up to the ratio noise /
  prior variance, and its covariance there is ``S (S + Sigma_y)^-1 Sigma_y`` (S = prior
  covariance at the via-point), i.e. about Sigma_y when the prior is wide. Use ``phase=1`` to
  steer the distribution to a new final configuration.

  Args:
    dist: weight distribution (D*B).
    phase: via-point phase in [0, 1].
    q_star: ``(D,)`` desired joint configuration.
    noise: via-point variance (scalar or ``(D,)``; > 0).
    width: basis variance h.
    num_basis: B (default: D*B / len(q_star)).

  Returns:
    The conditioned :class:`WeightDistribution`.

  References:
    Paraschos et al. (2013), eq. (5).
  """
  q_star = jnp.asarray(q_star, dist.mean.dtype)
  d = q_star.shape[-1]
  b = num_basis or dist.mean.shape[-1] // d
  if d * b != dist.mean.shape[-1]:
    raise ValueError(f"condition: q_star has {d} DoFs, which does not divide the "
                     f"{dist.mean.shape[-1]} weights")
  psi_t = basis_functions(jnp.asarray(phase, dist.mean.dtype), num_basis=b, width=width)
  psi = jnp.kron(jnp.eye(d, dtype=psi_t.dtype), psi_t[:, None])  # (D*B, D)
  s_psi = dist.cov @ psi  # (D*B, D)
  noise = jnp.broadcast_to(jnp.asarray(noise, psi.dtype), (d,))
  innov = psi.T @ s_psi + jnp.diag(noise)
  cf = cho_factor(innov, lower=True)
  mean = dist.mean + s_psi @ cho_solve(cf, q_star - psi.T @ dist.mean)
  cov = dist.cov - s_psi @ cho_solve(cf, s_psi.T)
  return WeightDistribution(mean, 0.5 * (cov + cov.T))


@functools.partial(jax.jit, static_argnames=("num_samples",))
def sample_between(dist: WeightDistribution, q_start: jax.Array, q_goal: jax.Array,
                   phi: jax.Array, num_samples: int, *, key: jax.Array,
                   noise: float | jax.Array = 1e-6) -> tuple[jax.Array, jax.Array]:
  """Mean and samples of a ProMP conditioned to start at ``q_start`` and end at ``q_goal``.

  :func:`condition` at phase 1 on ``q_goal``, then at phase 0 on ``q_start``, both with
  via-point variance ``noise``; then :func:`trajectory_mean` and :func:`sample_trajectories`
  on ``phi``. Use float64 for weight covariances fitted to demonstrations (their float32
  copies are not positive semi-definite, and the conditioning then gives NaN).

  Returns:
    ``(mean (T, D), samples (num_samples, T, D))``.
  """
  c = condition(condition(dist, 1.0, q_goal, noise), 0.0, q_start, noise)
  return trajectory_mean(c, phi), sample_trajectories(c, phi, num_samples, key=key)
