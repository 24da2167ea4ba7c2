"""Tests of weight/trajectory distributions, sampling, compression and conditioning."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from jaxpick import promp


def _random_dist(rng, d=3, b=8, rank=None, dtype=jnp.float32):
  p = d * b
  a = rng.normal(size=(p, rank or p)) * 0.3
  return promp.WeightDistribution(jnp.asarray(rng.normal(size=p), dtype),
                                  jnp.asarray(a @ a.T + 1e-3 * np.eye(p), dtype))


def test_weight_distribution_matches_numpy_and_block_variant():
  rng = np.random.default_rng(0)
  w = rng.normal(size=(30, 3, 8))
  x = w.reshape(30, -1)
  dist = promp.fit_weight_distribution(jnp.asarray(w, jnp.float32), shrinkage=0.0, jitter=0.0)
  np.testing.assert_allclose(dist.mean, x.mean(0), atol=1e-5)
  np.testing.assert_allclose(dist.cov, np.cov(x.T), atol=1e-4)
  blk = promp.fit_weight_distribution(jnp.asarray(w, jnp.float32), shrinkage=0.0, jitter=0.0,
                                      block_diagonal=True)
  c = np.asarray(blk.cov).reshape(3, 8, 3, 8)
  for i in range(3):
    np.testing.assert_allclose(c[i, :, i], np.cov(w[:, i].T), atol=1e-4)
    for j in range(3):
      if i != j:
        assert np.all(c[i, :, j] == 0)


def test_shrinkage_makes_few_demos_positive_definite(maybe_jit):
  rng = np.random.default_rng(1)
  w = jnp.asarray(rng.normal(size=(10, 7, 8)), jnp.float32)  # N = 10 < D B = 56
  dist = maybe_jit(promp.fit_weight_distribution)(w)
  evals = np.linalg.eigvalsh(np.asarray(dist.cov, np.float64))
  assert evals.min() > 0
  np.linalg.cholesky(np.asarray(dist.cov))  # float32 Cholesky succeeds
  s = np.cov(np.asarray(w).reshape(10, -1).T)
  assert np.linalg.matrix_rank(s) <= 9
  # The diagonal is the sample variance (shrinkage only touches the off-diagonal).
  np.testing.assert_allclose(np.diag(dist.cov), np.diag(s), rtol=1e-3)


def test_masked_groups_match_unpadded_fit():
  rng = np.random.default_rng(2)
  w = jnp.asarray(rng.normal(size=(12, 2, 8)), jnp.float32)
  mask = jnp.arange(12) < 7
  a = promp.fit_weight_distribution(w, mask)
  b = promp.fit_weight_distribution(w[:7])
  np.testing.assert_allclose(a.mean, b.mean, atol=1e-6)
  np.testing.assert_allclose(a.cov, b.cov, atol=1e-5)


def test_sample_moments_match_predicted_trajectory_distribution(key):
  rng = np.random.default_rng(3)
  dist = _random_dist(rng, d=2, b=8)
  phi = promp.basis_matrix(25)
  n = 100_000
  ys = promp.sample_trajectories(dist, phi, n, key=key, obs_noise=1e-3)
  assert ys.shape == (n, 25, 2)
  td = promp.trajectory_distribution(dist, phi, obs_noise=1e-3)
  flat = np.asarray(ys, np.float64).reshape(n, -1)
  emp_cov = np.cov(flat.T)
  pred = np.asarray(td.cov, np.float64).reshape(50, 50)
  sd = np.sqrt(np.diag(pred))
  # Standard error of a sample covariance entry is about sd_i sd_j sqrt(2 / n).
  assert np.abs(emp_cov - pred).max() < 6 * np.sqrt(2 / n) * sd.max() ** 2
  assert np.abs(flat.mean(0) - np.asarray(td.mean).reshape(-1)).max() < 6 * sd.max() / np.sqrt(n)
  step = promp.trajectory_step_cov(dist, phi, obs_noise=1e-3)
  np.testing.assert_allclose(step, np.einsum("tdte->tde", np.asarray(td.cov)), rtol=1e-5,
                             atol=1e-7)


def test_trajectory_cov_matches_block_basis_formula():
  rng = np.random.default_rng(4)
  with jax.enable_x64(True):
    dist = _random_dist(rng, d=3, b=8, dtype=jnp.float64)
    phi = promp.basis_matrix(10, dtype=jnp.float64)
    psi = np.asarray(promp.block_basis_matrix(phi, 3))  # DoF-major (D*T, D*B)
    ref = psi @ np.asarray(dist.cov) @ psi.T  # indices (d, t), (e, s)
    td = promp.trajectory_distribution(dist, phi)
    got = np.asarray(td.cov).transpose(1, 0, 3, 2).reshape(30, 30)
    np.testing.assert_allclose(got, ref, rtol=1e-10, atol=1e-12)


def test_sampling_singular_rank_one_covariance_is_exact(key):
  # The lab format: rank-1 per DoF. Samples must stay on mean + span(v1).
  v = np.linspace(-1, 1, 8)
  v /= np.linalg.norm(v)
  dist = promp.WeightDistribution(jnp.zeros(8), jnp.asarray(4.0 * np.outer(v, v), jnp.float32))
  w = np.asarray(promp.sample_weights(dist, 5000, key=key), np.float64)
  resid = w - np.outer(w @ v, v)
  assert np.abs(resid).max() < 1e-4
  np.testing.assert_allclose((w @ v).var(), 4.0, rtol=0.08)


@settings(max_examples=8)
@given(seed=st.integers(0, 2**31 - 1), rank=st.integers(1, 6))
def test_compression_full_rank_exact_and_variance_kept(seed, rank):
  rng = np.random.default_rng(seed)
  a = rng.normal(size=(6, rank))
  cov = jnp.asarray(a @ a.T, jnp.float32)
  full = promp.compress_covariance(cov, 6)
  np.testing.assert_allclose(promp.reconstruct_covariance(full), cov, atol=1e-4)
  np.testing.assert_allclose(full.variance_kept, 1.0, rtol=1e-6)
  # A rank-r matrix is reproduced exactly by its rank-r compression.
  low = promp.compress_covariance(cov, rank)
  np.testing.assert_allclose(promp.reconstruct_covariance(low), cov, atol=1e-4)
  np.testing.assert_allclose(low.variance_kept, 1.0, atol=1e-5)
  one = promp.compress_covariance(cov, 1)
  ev = np.linalg.eigvalsh(np.asarray(cov, np.float64))[::-1]
  np.testing.assert_allclose(one.variance_kept, ev[0] / ev.sum(), rtol=1e-4)


def test_compression_rank_out_of_range_raises():
  with pytest.raises(ValueError, match="rank"):
    promp.compress_covariance(jnp.eye(3), 4)


def test_conditioning_passes_through_via_point_and_shrinks_variance(maybe_jit):
  rng = np.random.default_rng(5)
  d, b = 7, 8
  dist = _random_dist(rng, d=d, b=b)
  phi = promp.basis_matrix(100)
  q_star = jnp.asarray(rng.normal(size=d), jnp.float32)
  noise = 1e-4
  for phase, t in ((1.0, 99), (0.5, None)):
    cond = maybe_jit(lambda dd, q: promp.condition(dd, phase, q, noise))(dist, q_star)
    psi_t = promp.basis_functions(jnp.asarray(phase, jnp.float32))
    mean_at = np.asarray(psi_t @ cond.mean.reshape(d, b).T)
    prior_s = np.asarray(promp.trajectory_step_cov(dist, psi_t[None]))[0]
    post_s = np.asarray(promp.trajectory_step_cov(cond, psi_t[None]))[0]
    # Exact posterior: mean = m + S (S + R)^-1 (q* - m), cov = S (S + R)^-1 R.
    m0 = np.asarray(psi_t @ dist.mean.reshape(d, b).T, np.float64)
    s64, r = prior_s.astype(np.float64), noise * np.eye(d)
    np.testing.assert_allclose(mean_at, m0 + s64 @ np.linalg.solve(s64 + r, q_star - m0),
                               atol=2e-3)
    np.testing.assert_allclose(post_s, s64 @ np.linalg.solve(s64 + r, r), atol=2e-5)
    assert np.abs(mean_at - np.asarray(q_star)).max() < 1e-2
    assert np.all(np.diag(post_s) <= noise * 1.05)
    assert np.all(np.diag(post_s) >= noise * 0.5)  # prior variance >> noise here
    if t is not None:  # the trajectory at the final phase point
      np.testing.assert_allclose(promp.trajectory_mean(cond, phi)[t], q_star, atol=1e-2)


def test_conditioning_float64_exact():
  rng = np.random.default_rng(6)
  with jax.enable_x64(True):
    dist = _random_dist(rng, d=2, b=8, dtype=jnp.float64)
    q = jnp.asarray([0.3, -0.2])
    cond = promp.condition(dist, 1.0, q, 1e-10)
    psi_t = promp.basis_functions(jnp.asarray(1.0, jnp.float64))
    np.testing.assert_allclose(psi_t @ cond.mean.reshape(2, 8).T, q, atol=1e-7)


def test_conditioning_dof_mismatch_raises():
  dist = promp.WeightDistribution(jnp.zeros(14), jnp.eye(14))
  with pytest.raises(ValueError, match="DoFs"):
    promp.condition(dist, 1.0, jnp.zeros(3))


def test_per_dof_shrinkage_keeps_trajectory_variance_of_ill_determined_weights():
  """With h = 0.07, lambda = 1e-12 noisy demos give weights with huge anti-correlated variance
  along Phi's near-null direction; the per-DoF target keeps it cancelling in trajectory space,
  a diagonal target does not (documented pitfall)."""
  from tests.promp.helpers import synthetic_demos
  rng = np.random.default_rng(7)
  q, lengths, _ = synthetic_demos(rng, 10, num_dofs=3, noise=1e-3, t_min=150, t_max=300,
                                  weight_scale=0.01)
  w = promp.fit_weights(jnp.asarray(q, jnp.float32), lengths)
  phi = promp.basis_matrix(100)
  traj_var = np.asarray(promp.reconstruct(w, phi), np.float64).var(0, ddof=1)  # (T, D)
  per_dof = promp.fit_weight_distribution(w)
  diag = promp.fit_weight_distribution(w, target="diagonal")
  v_pd = np.diagonal(np.asarray(promp.trajectory_step_cov(per_dof, phi)), axis1=1, axis2=2)
  v_dg = np.diagonal(np.asarray(promp.trajectory_step_cov(diag, phi)), axis1=1, axis2=2)
  # Shrinkage only touches cross-DoF entries, so per-DoF marginals equal the sample ones.
  np.testing.assert_allclose(v_pd, traj_var, rtol=2e-2, atol=1e-6)
  assert v_dg.max() > 100 * traj_var.max()


def test_unknown_target_and_missing_num_dofs_raise():
  w = jnp.zeros((5, 16))
  with pytest.raises(ValueError, match="target"):
    promp.fit_weight_distribution(w, target="identity", num_dofs=2)
  with pytest.raises(ValueError, match="num_dofs"):
    promp.fit_weight_distribution(w)


@pytest.mark.parametrize("target", ["diagonal", "per_dof"])
def test_shrinkage_intensity_matches_explicit_schafer_strimmer(target):
  rng = np.random.default_rng(8)
  n = 40
  w = rng.normal(size=(n, 3, 8)) * np.linspace(0.5, 2, 8)
  w[:, 1] += 0.8 * w[:, 0]  # cross-DoF correlation, so that alpha < 1
  x = w.reshape(n, -1)
  xc = x - x.mean(0)
  s = xc.T @ xc / (n - 1)
  wk = xc[:, :, None] * xc[:, None, :]
  var = ((wk - wk.mean(0)) ** 2).sum(0) * n / (n - 1) ** 3
  keep = np.eye(24) if target == "diagonal" else np.kron(np.eye(3), np.ones((8, 8)))
  off = 1 - keep
  alpha = np.clip((var * off).sum() / (s * s * off).sum(), 0, 1)
  ref = (1 - alpha) * s + alpha * s * keep
  with jax.enable_x64(True):
    got = promp.fit_weight_distribution(jnp.asarray(w), target=target, jitter=0.0)
  np.testing.assert_allclose(got.cov, ref, rtol=1e-10, atol=1e-12)
  assert 0 < alpha < 1
