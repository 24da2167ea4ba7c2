"""Tests of the vmapped ridge regression of ProMP weights."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from jaxpick import promp
from tests.promp.helpers import synthetic_demos


def _lstsq64(q, lengths, num_basis=8, width=0.07, ridge=1e-12):
  """Independent float64 reference: numpy lstsq of the augmented system, one demo at a time."""
  out = []
  for qi, n in zip(q, lengths):
    phi = promp.basis_matrix_np(phase=np.arange(n) / (n - 1), num_basis=num_basis, width=width)
    a = np.vstack([phi, np.sqrt(ridge) * np.eye(num_basis)])
    b = np.vstack([qi[:n], np.zeros((num_basis, qi.shape[1]))])
    out.append(np.linalg.lstsq(a, b, rcond=None)[0].T)
  return np.stack(out)


_fit_jit = jax.jit(promp.fit_weights)


@settings(max_examples=10)
@given(seed=st.integers(0, 2**31 - 1), t_min=st.integers(8, 60),
       scale=st.floats(0.01, 100.0))
def test_recovers_noise_free_weights_float32(seed, t_min, scale):
  rng = np.random.default_rng(seed)
  q, lengths, w = synthetic_demos(rng, 4, num_dofs=3, t_min=t_min, t_max=60,
                                  weight_scale=scale)
  w_hat = _fit_jit(jnp.asarray(q, jnp.float32), jnp.asarray(lengths))
  assert w_hat.shape == w.shape and w_hat.dtype == jnp.float32
  # QR error ~ cond(Phi) * eps32 relative to the weights (cond grows for short demos).
  np.testing.assert_allclose(w_hat, w, atol=1e-2 * np.abs(w).max())


def test_recovers_noise_free_weights_both_modes(maybe_jit):
  rng = np.random.default_rng(1)
  q, lengths, w = synthetic_demos(rng, 6)
  fit = maybe_jit(lambda q, n: promp.fit_weights(q, n))
  np.testing.assert_allclose(fit(jnp.asarray(q, jnp.float32), jnp.asarray(lengths)), w,
                             atol=5e-3)


def test_float64_matches_numpy_reference_to_machine_precision():
  rng = np.random.default_rng(2)
  q, lengths, w = synthetic_demos(rng, 5, noise=0.01)
  ref = _lstsq64(q, lengths)
  with jax.enable_x64(True):
    for solver in ("qr", "cholesky"):
      w_hat = promp.fit_weights(jnp.asarray(q), jnp.asarray(lengths), solver=solver)
      assert w_hat.dtype == jnp.float64
      np.testing.assert_allclose(w_hat, ref, rtol=1e-6, atol=1e-6 * np.abs(ref).max())
    # Noise-free: exact recovery in float64 without the ridge; lambda = 1e-12 biases the
    # weight along the smallest singular direction by about lambda / s_min^2 ~ 1e-4 relative.
    q0, l0, w0 = synthetic_demos(rng, 3)
    q0, l0 = jnp.asarray(q0), jnp.asarray(l0)
    np.testing.assert_allclose(promp.fit_weights(q0, l0, ridge=0.0), w0, atol=1e-9)
    err = np.abs(np.asarray(promp.fit_weights(q0, l0)) - w0).max()
    assert 1e-9 < err < 1e-3


def test_float32_normal_equations_are_nearly_singular_and_qr_is_not():
  """The documented conditioning problem: h = 0.07, lambda = 1e-12, float32."""
  phi = promp.basis_matrix_np()
  assert np.linalg.cond(phi.T @ phi) > 1 / np.finfo(np.float32).eps  # 4.6e8 > 1.7e7
  rng = np.random.default_rng(3)
  q, lengths, w = synthetic_demos(rng, 50, t_min=100, t_max=100)
  q32 = jnp.asarray(q, jnp.float32)
  err_qr = np.abs(np.asarray(promp.fit_weights(q32, lengths, solver="qr")) - w).max()
  w_ch = np.asarray(promp.fit_weights(q32, lengths, solver="cholesky"))
  err_ch = np.where(np.isfinite(w_ch), np.abs(w_ch - w), np.inf).max()
  assert err_qr < 5e-3
  assert err_ch > 100 * err_qr  # Cholesky of Phi^T Phi in float32 loses the small directions


def test_resample_method_close_to_masked_on_smooth_demos():
  rng = np.random.default_rng(4)
  q, lengths, w = synthetic_demos(rng, 8)
  q32 = jnp.asarray(q, jnp.float32)
  w_r = promp.fit_weights(q32, lengths, method="resample")
  phi = promp.basis_matrix(100)
  # Trajectories agree (weights differ along the near-null directions of Phi).
  traj_r = promp.reconstruct(w_r, phi)
  traj = promp.reconstruct(jnp.asarray(w, jnp.float32), phi)
  assert float(jnp.abs(traj_r - traj).max()) < 2e-3


def test_mean_of_regressed_trajectories_is_phi_mu():
  rng = np.random.default_rng(5)
  q, lengths, _ = synthetic_demos(rng, 10, noise=0.02)
  w = promp.fit_weights(jnp.asarray(q, jnp.float32), lengths)
  dist = promp.fit_weight_distribution(w)
  phi = promp.basis_matrix(100)
  mean_traj = promp.reconstruct(w, phi).mean(0)
  np.testing.assert_allclose(promp.trajectory_mean(dist, phi), mean_traj, atol=1e-5)


def test_padding_values_are_ignored():
  rng = np.random.default_rng(6)
  q, lengths, _ = synthetic_demos(rng, 4)
  q2 = q.copy()
  for i, n in enumerate(lengths):
    q2[i, n:] = 1e3 * rng.normal(size=q2[i, n:].shape)
  a = promp.fit_weights(jnp.asarray(q, jnp.float32), lengths)
  b = promp.fit_weights(jnp.asarray(q2, jnp.float32), lengths)
  np.testing.assert_array_equal(a, b)


def test_single_demo_without_lengths():
  rng = np.random.default_rng(7)
  q, lengths, w = synthetic_demos(rng, 1, t_min=80, t_max=80)
  np.testing.assert_allclose(promp.fit_weights(jnp.asarray(q[0], jnp.float32)), w[0], atol=5e-3)


@pytest.mark.parametrize("kw,msg", [
    ({"method": "spline"}, "method"),
    ({"solver": "inv"}, "solver"),
    ({"lengths": np.array([1, 50])}, "lengths"),
    ({"lengths": np.array([50, 51])}, "lengths"),
    ({"lengths": np.array([5, 30])}, "cannot determine"),
    ({"lengths": np.array([30])}, "shape"),
])
def test_bad_inputs_raise(kw, msg):
  q = jnp.zeros((2, 50, 7))
  with pytest.raises(ValueError, match=msg):
    promp.fit_weights(q, **kw)
