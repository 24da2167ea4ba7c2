"""Deep ProMP: network -> weight distribution, trained with the trajectory KL."""

import jax.numpy as jnp
import numpy as np
import pytest

from jaxpick import promp
from jaxpick.promp import deep


def _targets(n, rng):
  """Weight distributions whose mean depends smoothly on a 2-D feature; one shared covariance."""
  x = rng.uniform(-1, 1, (n, 2))
  k = 56
  a = rng.normal(0, 0.3, (2, k))
  mean = x @ a + 0.1 * np.sin(3 * x[:, :1])
  f = rng.normal(0, 0.05, (k, 3))
  cov = np.repeat((f @ f.T + 1e-4 * np.eye(k))[None], n, 0)
  return x, promp.WeightDistribution(mean, cov)


def test_output_is_a_valid_distribution(key):
  model = deep.DeepProMP(rank=3, hidden=(16,))
  x = jnp.ones((4, 2), jnp.float32)
  params = model.init(key, x)["params"]
  d = deep.to_distribution(model.apply({"params": params}, x))
  assert d.mean.shape == (4, 56) and d.cov.shape == (4, 56, 56)
  np.testing.assert_allclose(d.cov, np.swapaxes(np.asarray(d.cov), 1, 2), atol=1e-7)
  assert float(np.min(np.linalg.eigvalsh(np.asarray(d.cov, np.float64)))) > 0


def test_trajectory_kl_is_zero_on_itself_and_positive_elsewhere():
  rng = np.random.default_rng(0)
  _, t = _targets(3, rng)
  phi = promp.basis_matrix_np(10)
  marg = deep.step_marginals(t, phi)
  same = deep.trajectory_kl(marg, promp.WeightDistribution(jnp.asarray(t.mean, jnp.float32),
                                                           jnp.asarray(t.cov, jnp.float32)), phi)
  np.testing.assert_allclose(same, 0.0, atol=1e-3)
  shifted = promp.WeightDistribution(jnp.asarray(t.mean + 0.05, jnp.float32),
                                     jnp.asarray(t.cov, jnp.float32))
  assert np.all(np.asarray(deep.trajectory_kl(marg, shifted, phi)) > 1.0)


def test_training_fits_and_generalises_between_targets(key):
  rng = np.random.default_rng(1)
  x, t = _targets(48, rng)
  tr, te = np.arange(40), np.arange(40, 48)
  fit = deep.fit_deep_promp(x[tr], promp.WeightDistribution(t.mean[tr], t.cov[tr]), key=key,
                            steps=1000, model=deep.DeepProMP(hidden=(64,), rank=3), log_every=100)
  assert fit.history[-1][1] < 0.1 * fit.history[0][1]  # measured 20.6 -> 1.02
  phi = promp.basis_matrix_np(deep.DEFAULT_PHASES)
  marg = deep.step_marginals(promp.WeightDistribution(t.mean[te], t.cov[te]), phi)
  held = np.asarray(deep.trajectory_kl(marg, fit.predict(x[te]), phi))
  # Against predicting the training targets' average distribution for every held-out target:
  avg = promp.WeightDistribution(jnp.asarray(np.repeat(t.mean[tr].mean(0)[None], 8, 0),
                                             jnp.float32), jnp.asarray(t.cov[te], jnp.float32))
  base = np.asarray(deep.trajectory_kl(marg, avg, phi))
  assert np.median(held) < 0.05 * np.median(base)  # measured 67 vs 3,789


def test_bad_shapes_are_refused(key):
  rng = np.random.default_rng(2)
  x, t = _targets(4, rng)
  with pytest.raises(ValueError, match="targets must be"):
    deep.fit_deep_promp(x[:3], t, key=key, steps=1)
  with pytest.raises(ValueError, match="features must be"):
    deep.fit_deep_promp(x[:1], promp.WeightDistribution(t.mean[:1], t.cov[:1]), key=key, steps=1)
