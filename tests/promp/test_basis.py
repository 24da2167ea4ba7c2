"""Tests of the normalised Gaussian basis."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from hypothesis import given, strategies as st

from jaxpick import promp


def test_defaults_are_the_lab_basis():
  phi = promp.basis_matrix()
  assert phi.shape == (100, 8)
  assert phi.dtype == jnp.float32
  # Independent reference: the README's formula written out in float64.
  z = np.linspace(0, 1, 100)[:, None]
  c = np.arange(8)[None] / 7
  b = np.exp(-(z - c) ** 2 / (2 * 0.07))
  np.testing.assert_allclose(phi, b / b.sum(1, keepdims=True), rtol=1e-5, atol=1e-7)


_basis_jit = jax.jit(lambda z, width: promp.basis_functions(z, num_basis=8, width=width))


@pytest.mark.parametrize("num_steps,num_basis", [(2, 2), (37, 5), (100, 12)])
def test_shapes_rows_sum_to_one(num_steps, num_basis):
  phi = np.asarray(promp.basis_matrix(num_steps, num_basis=num_basis, width=0.05))
  assert phi.shape == (num_steps, num_basis)
  np.testing.assert_allclose(phi.sum(1), 1.0, rtol=1e-5)


@given(width=st.floats(1e-3, 1.0), shift=st.floats(-0.2, 0.2))
def test_rows_sum_to_one_and_nonnegative(width, shift):
  num_steps, num_basis = 30, 8
  z = np.linspace(0, 1, num_steps) + shift
  phi = np.asarray(_basis_jit(jnp.asarray(z, jnp.float32), width))
  assert np.all(phi >= 0)
  np.testing.assert_allclose(phi.sum(1), 1.0, rtol=1e-5)
  # float32 rounding of z and of the exponent -(z - c)^2 / (2 h) grows like eps32 * |z - c| / h:
  # about 6e-9 / h in phi, so the tolerance against float64 widens for narrow bumps.
  np.testing.assert_allclose(phi, promp.basis_matrix_np(phase=z, num_basis=num_basis,
                                                        width=width), atol=2e-6 + 2e-8 / width)


def test_narrow_bumps_far_from_centres_stay_finite():
  # b_i underflows for every i at z = 0.5 with h = 1e-4 and B = 2: the naive ratio is 0/0.
  phi = promp.basis_functions(jnp.array([0.5, 0.51]), num_basis=2, width=1e-4)
  assert np.all(np.isfinite(phi))
  np.testing.assert_allclose(phi[0], [0.5, 0.5], atol=1e-6)


def test_block_basis_maps_flat_weights_to_flat_trajectory(key):
  phi = promp.basis_matrix(20)
  w = jax.random.normal(key, (3, 8))
  psi = promp.block_basis_matrix(phi, 3)
  assert psi.shape == (60, 24)
  np.testing.assert_allclose(psi @ w.reshape(-1), (phi @ w.T).T.reshape(-1), rtol=1e-5,
                             atol=1e-6)


def test_jit_and_float64():
  f = jax.jit(lambda z: promp.basis_functions(z))
  np.testing.assert_allclose(f(promp.phase_grid(100)), promp.basis_matrix(), atol=1e-7)
  with jax.enable_x64(True):
    phi = promp.basis_matrix(dtype=jnp.float64)
    assert phi.dtype == jnp.float64
    np.testing.assert_allclose(phi, promp.basis_matrix_np(), rtol=1e-13)


@pytest.mark.parametrize("kw", [{"num_basis": 1}, {"width": 0.0}, {"num_steps": 1}])
def test_config_rejects_bad_values(kw):
  with pytest.raises(ValueError):
    promp.BasisConfig(**kw)


def test_public_import_surface():
  import jaxpick
  for name in promp.__all__:
    assert hasattr(jaxpick.promp, name), name
  for name in ("basis_matrix", "fit_weights", "gaussian_kl", "gaussian_kl_cholesky",
               "gaussian_kl_diag", "fit_weight_distribution", "sample_trajectories",
               "compress_covariance", "condition", "load_lab_promps", "write_lab_promp"):
    assert name in promp.__all__
