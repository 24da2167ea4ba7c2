"""Tests of the analytic Gaussian KL against independent references."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from jaxpick import promp


def kl_numpy64(mp, sp, mq, sq):
  """Textbook formula in float64 with explicit inverses/determinants (the reference)."""
  mp, sp, mq, sq = (np.asarray(a, np.float64) for a in (mp, sp, mq, sq))
  k = mp.shape[-1]
  sqi = np.linalg.inv(sq)
  d = mq - mp
  return 0.5 * (np.trace(sqi @ sp) + d @ sqi @ d - k
                + np.linalg.slogdet(sq)[1] - np.linalg.slogdet(sp)[1])


def random_gaussian(rng, k, cond_scale=1.0):
  a = rng.normal(size=(k, k))
  return rng.normal(size=k), a @ a.T / k + cond_scale * 0.1 * np.eye(k)


_kl_jit = jax.jit(promp.gaussian_kl)


@settings(max_examples=15)
@given(seed=st.integers(0, 2**31 - 1))
def test_nonnegative_and_matches_float64_reference(seed):
  rng = np.random.default_rng(seed)
  mp, sp = random_gaussian(rng, 6)
  mq, sq = random_gaussian(rng, 6)
  kl = float(_kl_jit(*(jnp.asarray(x, jnp.float32) for x in (mp, sp, mq, sq))))
  ref = kl_numpy64(mp, sp, mq, sq)
  assert kl >= -1e-5
  assert ref >= 0
  np.testing.assert_allclose(kl, ref, rtol=2e-4, atol=1e-4)


def test_zero_for_equal_distributions(maybe_jit):
  rng = np.random.default_rng(0)
  m, s = random_gaussian(rng, 8)
  kl = maybe_jit(promp.gaussian_kl)(*(jnp.asarray(x, jnp.float32) for x in (m, s, m, s)))
  assert abs(float(kl)) < 1e-5


def test_float64_exact():
  rng = np.random.default_rng(1)
  mp, sp = random_gaussian(rng, 10)
  mq, sq = random_gaussian(rng, 10)
  with jax.enable_x64(True):
    kl = promp.gaussian_kl(*(jnp.asarray(x) for x in (mp, sp, mq, sq)))
    assert kl.dtype == jnp.float64
    np.testing.assert_allclose(float(kl), kl_numpy64(mp, sp, mq, sq), rtol=1e-10)


def test_one_dimensional_closed_form(maybe_jit):
  mp, vp, mq, vq = 0.3, 0.5, -1.1, 2.0
  closed = np.log(np.sqrt(vq) / np.sqrt(vp)) + (vp + (mp - mq) ** 2) / (2 * vq) - 0.5
  f = maybe_jit(promp.gaussian_kl)
  kl = f(jnp.array([mp]), jnp.array([[vp]]), jnp.array([mq]), jnp.array([[vq]]))
  np.testing.assert_allclose(float(kl), closed, rtol=1e-5)
  kl_d = promp.gaussian_kl_diag(jnp.array([mp]), jnp.array([vp]), jnp.array([mq]),
                                jnp.array([vq]))
  np.testing.assert_allclose(float(kl_d), closed, rtol=1e-5)


def test_monte_carlo_agreement(key):
  rng = np.random.default_rng(2)
  mp, sp = random_gaussian(rng, 4)
  mq, sq = random_gaussian(rng, 4)
  n = 400_000
  x = jax.random.multivariate_normal(key, jnp.asarray(mp), jnp.asarray(sp), (n,))
  x = np.asarray(x, np.float64)
  def logpdf(x, m, s):
    d = x - m
    sol = np.linalg.solve(s, d.T).T
    return -0.5 * ((d * sol).sum(1) + np.linalg.slogdet(s)[1] + len(m) * np.log(2 * np.pi))
  lr = logpdf(x, mp, sp) - logpdf(x, mq, sq)
  mc, se = lr.mean(), lr.std() / np.sqrt(n)
  kl = float(promp.gaussian_kl(*(jnp.asarray(a, jnp.float32) for a in (mp, sp, mq, sq))))
  assert abs(kl - mc) < 5 * se + 1e-4, (kl, mc, se)


@settings(max_examples=10)
@given(seed=st.integers(0, 2**31 - 1))
def test_invariant_under_shared_affine_map(seed):
  rng = np.random.default_rng(seed)
  k = 5
  mp, sp = random_gaussian(rng, k)
  mq, sq = random_gaussian(rng, k)
  a = rng.normal(size=(k, k)) + 2 * np.eye(k)
  b = rng.normal(size=k)
  with jax.enable_x64(True):
    kl1 = promp.gaussian_kl(*(jnp.asarray(x) for x in (mp, sp, mq, sq)))
    kl2 = promp.gaussian_kl(jnp.asarray(a @ mp + b), jnp.asarray(a @ sp @ a.T),
                            jnp.asarray(a @ mq + b), jnp.asarray(a @ sq @ a.T))
  np.testing.assert_allclose(float(kl2), float(kl1), rtol=1e-7, atol=1e-9)


def test_batched_cholesky_and_diag_variants_agree(key):
  rng = np.random.default_rng(3)
  n, k = 16, 56
  gs = [random_gaussian(rng, k) for _ in range(2 * n)]
  mp = jnp.asarray(np.stack([g[0] for g in gs[:n]]), jnp.float32)
  sp = jnp.asarray(np.stack([g[1] for g in gs[:n]]), jnp.float32)
  mq = jnp.asarray(np.stack([g[0] for g in gs[n:]]), jnp.float32)
  sq = jnp.asarray(np.stack([g[1] for g in gs[n:]]), jnp.float32)
  kl = jax.jit(promp.gaussian_kl)(mp, sp, mq, sq)
  assert kl.shape == (n,)
  ref = np.array([kl_numpy64(mp[i], sp[i], mq[i], sq[i]) for i in range(n)])
  np.testing.assert_allclose(kl, ref, rtol=1e-3)
  kl_v = jax.vmap(promp.gaussian_kl)(mp, sp, mq, sq)
  np.testing.assert_allclose(kl_v, kl, rtol=1e-5)
  kl_c = promp.gaussian_kl_cholesky(mp, jnp.linalg.cholesky(sp), mq, jnp.linalg.cholesky(sq))
  np.testing.assert_allclose(kl_c, ref, rtol=1e-3)
  vp, vq = jnp.diagonal(sp, axis1=-2, axis2=-1), jnp.diagonal(sq, axis1=-2, axis2=-1)
  kl_d = promp.gaussian_kl_diag(mp, vp, mq, vq)
  kl_full_diag = promp.gaussian_kl(mp, jax.vmap(jnp.diag)(vp), mq, jax.vmap(jnp.diag)(vq),
                                   jitter=0.0)
  np.testing.assert_allclose(kl_d, kl_full_diag, rtol=1e-4)


def test_gradients_finite(maybe_jit):
  rng = np.random.default_rng(4)
  mp, sp = random_gaussian(rng, 4)
  mq, sq = random_gaussian(rng, 4)
  args = [jnp.asarray(x, jnp.float32) for x in (mp, sp, mq, sq)]
  grads = maybe_jit(jax.grad(promp.gaussian_kl, argnums=(0, 1, 2, 3)))(*args)
  for g in grads:
    assert np.all(np.isfinite(g))
  # d KL / d mean_p = Sq^-1 (mp - mq).
  np.testing.assert_allclose(grads[0], np.linalg.solve(sq, mp - mq), rtol=1e-3, atol=1e-4)


def test_finite_on_ill_conditioned_and_singular_input():
  # The lab's covariances are rank 1 per DoF (s1 v1 v1^T, s1 ~ 3e4): singular.
  rng = np.random.default_rng(5)
  v = rng.normal(size=8)
  sp = 3e4 * np.outer(v, v)
  sq = 1e4 * np.outer(v, v) + 1e-3 * np.eye(8)
  kl = promp.gaussian_kl(jnp.zeros(8), jnp.asarray(sp, jnp.float32), jnp.ones(8),
                         jnp.asarray(sq, jnp.float32))
  assert np.isfinite(float(kl)) and float(kl) >= 0
  grads = jax.grad(promp.gaussian_kl, argnums=(1, 3))(
      jnp.zeros(8), jnp.asarray(sp, jnp.float32), jnp.ones(8), jnp.asarray(sq, jnp.float32))
  assert all(np.all(np.isfinite(g)) for g in grads)
  # Without jitter the exactly singular p has -inf log-determinant (or a NaN factor).
  kl0 = promp.gaussian_kl(jnp.zeros(8), jnp.asarray(sp, jnp.float32), jnp.ones(8),
                          jnp.asarray(sq, jnp.float32), jitter=0.0)
  assert not np.isfinite(float(kl0)) or float(kl0) > 1e3 * float(kl)


def test_dimension_mismatch_raises():
  with pytest.raises(ValueError, match="dimension"):
    promp.gaussian_kl(jnp.zeros(3), jnp.eye(3), jnp.zeros(4), jnp.eye(4))
  with pytest.raises(ValueError, match="covariance"):
    promp.gaussian_kl(jnp.zeros(3), jnp.eye(4), jnp.zeros(3), jnp.eye(3))
  with pytest.raises(ValueError):
    promp.gaussian_kl_diag(jnp.zeros(3), jnp.ones(2), jnp.zeros(3), jnp.ones(3))


def test_kl_is_finite_and_zero_for_a_float32_fit_of_ten_demos():
  # A 56-dim covariance of 10 demos (rank-deficient, nearly all trace in one direction):
  # float32 Cholesky failed when the jitter was relative to the mean diagonal (NaN KL).
  t = np.linspace(0, 1, 100, dtype=np.float32)[:, None]
  demos = np.stack([np.sin(t * np.arange(1, 8) + 0.05 * k) for k in range(10)])
  d = promp.fit_weight_distribution(promp.fit_weights(demos))
  assert d.cov.dtype == np.float32
  kl_pp = promp.gaussian_kl(d.mean, d.cov, d.mean, d.cov)
  assert np.isfinite(kl_pp) and abs(float(kl_pp)) < 1e-3
  shifted = d.mean + 0.1
  assert float(promp.gaussian_kl(d.mean, d.cov, shifted, d.cov)) > 0.0
