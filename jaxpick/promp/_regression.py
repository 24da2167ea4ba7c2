"""Ridge regression of ProMP weights from demonstrations of different lengths.

For one demonstration ``q`` (T x D) with phases ``z_t = t / (T - 1)`` the weights of every DoF
solve the ridge problem

  w_d = argmin ||Phi w - q_d||^2 + lambda ||w||^2 = (Phi^T Phi + lambda I)^-1 Phi^T q_d,

(the source's equation 5.1, lambda = 1e-12). All DoFs share the design matrix Phi, so they
are solved together as D right-hand sides; demonstrations are vmapped.

Conditioning. With the lab's basis (B = 8, h = 0.07, 100 steps) Phi has condition number
2.1e4, so the normal matrix Phi^T Phi has 4.6e8: far beyond 1 / eps(float32) = 1.7e7. Forming
Phi^T Phi in float32 destroys the two smallest singular directions, and a Cholesky solve of
the normal equations returns weights that are wrong by O(1) along them (the trajectories
they produce are still close, because Phi maps those directions to almost nothing). lambda =
1e-12 does not help: it is far below eps(float32) * ||Phi^T Phi||. jaxpick therefore never
forms the normal equations by default: ``solver="qr"`` solves the equivalent augmented least
squares problem ``[Phi; sqrt(lambda) I] w = [q; 0]`` by a Householder QR, whose error grows
with cond(Phi), not cond(Phi)^2; ``method="resample"`` uses one ridge pseudo-inverse computed
once by SVD in float64 on the host. ``solver="cholesky"`` (normal equations) is kept for
comparison and is accurate in float64 only. See ``tests/promp/test_regression.py``.

References:
  Paraschos et al. (2013), section 2.2; Golub & Van Loan, "Matrix Computations" (4th ed.),
  section 5.3 (least squares via QR vs normal equations).
"""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp
import numpy as np
from jax.scipy.linalg import cho_factor, cho_solve, solve_triangular

from jaxpick.promp._basis import (DEFAULT_NUM_BASIS, DEFAULT_NUM_STEPS, DEFAULT_RIDGE,
                                  DEFAULT_WIDTH, basis_functions, basis_matrix_np)

_METHODS = ("masked", "resample")
_SOLVERS = ("qr", "cholesky")


def demo_phase(num_steps_max: int, length: jax.Array, dtype) -> tuple[jax.Array, jax.Array]:
  """Phases ``t / (length - 1)`` of a padded demonstration and its validity mask.

  Args:
    num_steps_max: T_max, the padded length.
    length: scalar, number of valid steps (>= 2).
    dtype: float dtype of the phases.

  Returns:
    ``(phase (T_max,), mask (T_max,) bool)``; padded steps get phase 1 and mask False.
  """
  length = jnp.asarray(length)
  t = jnp.arange(num_steps_max, dtype=length.dtype)
  denom = jnp.maximum(length - 1, 1).astype(dtype)
  phase = jnp.minimum(t.astype(dtype) / denom, jnp.asarray(1.0, dtype))
  return phase, t < length


def _solve_masked(q, length, *, num_basis, width, ridge, solver):
  """Weights (D, B) of one padded demonstration (T_max, D) with ``length`` valid steps."""
  dtype = q.dtype
  phase, mask = demo_phase(q.shape[0], length, dtype)
  m = mask.astype(dtype)[:, None]
  a = basis_functions(phase, num_basis=num_basis, width=width) * m  # (T, B)
  b = q * m  # (T, D)
  eye = jnp.eye(num_basis, dtype=dtype)
  if solver == "qr":
    a_aug = jnp.concatenate([a, jnp.asarray(np.sqrt(ridge), dtype) * eye], axis=0)
    b_aug = jnp.concatenate([b, jnp.zeros((num_basis, b.shape[1]), dtype)], axis=0)
    qmat, r = jnp.linalg.qr(a_aug, mode="reduced")
    w = solve_triangular(r, qmat.T @ b_aug, lower=False)
  else:
    g = a.T @ a + jnp.asarray(ridge, dtype) * eye
    w = cho_solve(cho_factor(g, lower=True), a.T @ b)
  return w.T


def ridge_pseudo_inverse(phi: np.ndarray, ridge: float = DEFAULT_RIDGE) -> np.ndarray:
  """``(Phi^T Phi + lambda I)^-1 Phi^T`` (B x T) from an SVD, in float64 on the host.

  ``V diag(s / (s^2 + lambda)) U^T``: no normal matrix is formed, no inverse is taken.
  """
  u, s, vt = np.linalg.svd(np.asarray(phi, np.float64), full_matrices=False)
  return (vt.T * (s / (s * s + ridge))) @ u.T


def resample_to_phase(q: jax.Array, length: jax.Array, num_steps: int) -> jax.Array:
  """Linearly interpolates a padded demonstration onto ``num_steps`` evenly spaced phases.

  Args:
    q: ``(T_max, D)`` padded demonstration.
    length: number of valid steps (>= 2).
    num_steps: size of the phase grid.

  Returns:
    ``(num_steps, D)``: ``q`` at times ``z (length - 1)``, ``z = linspace(0, 1, num_steps)``.
  """
  dtype = q.dtype
  z = jnp.linspace(0.0, 1.0, num_steps, dtype=dtype)
  s = z * (length - 1).astype(dtype)
  i0 = jnp.clip(jnp.floor(s).astype(jnp.int32), 0, q.shape[0] - 1)
  i1 = jnp.minimum(i0 + 1, jnp.maximum(length - 1, 0))
  f = (s - i0.astype(dtype))[:, None]
  return q[i0] * (1 - f) + q[i1] * f


def _check_inputs(trajectories, lengths, num_basis, method, solver):
  if method not in _METHODS:
    raise ValueError(f"fit_weights: method must be one of {_METHODS}, got {method!r}")
  if solver not in _SOLVERS:
    raise ValueError(f"fit_weights: solver must be one of {_SOLVERS}, got {solver!r}")
  if trajectories.ndim not in (2, 3):
    raise ValueError("fit_weights: trajectories must be (T, D) or (M, T, D), got shape "
                     f"{trajectories.shape}")
  if lengths is not None and not isinstance(lengths, jax.core.Tracer):
    ln = np.asarray(lengths)
    m = trajectories.shape[0] if trajectories.ndim == 3 else None
    if m is not None and ln.shape != (m,):
      raise ValueError(f"fit_weights: lengths must have shape ({m},), got {ln.shape}")
    if ln.size and (ln.min() < 2 or ln.max() > trajectories.shape[-2]):
      raise ValueError(f"fit_weights: lengths must lie in [2, {trajectories.shape[-2]}], got "
                       f"min {ln.min()} max {ln.max()}")
    if method == "masked" and ln.size and ln.min() < num_basis:
      raise ValueError(f"fit_weights: a demonstration of {ln.min()} steps cannot determine "
                       f"{num_basis} weights (method='masked'); use more steps or fewer basis "
                       "functions")


def fit_weights(trajectories: jax.Array, lengths: jax.Array | None = None, *,
                num_basis: int = DEFAULT_NUM_BASIS, width: float = DEFAULT_WIDTH,
                ridge: float = DEFAULT_RIDGE, method: str = "masked", solver: str = "qr",
                num_steps: int = DEFAULT_NUM_STEPS) -> jax.Array:
  """Regresses ProMP weights of every DoF of one or many demonstrations.

  w = (Phi^T Phi + lambda I)^-1 Phi^T q, per DoF and per demonstration (vmapped), with each
  demonstration on its own phase grid ``z_t = t / (length - 1)``.

  Args:
    trajectories: ``(T_max, D)`` or ``(M, T_max, D)`` float; demonstrations padded (with
      any values) beyond their ``lengths``.
    lengths: ``(M,)`` int valid steps per demonstration (default: all ``T_max``).
    num_basis: B.
    width: h, the basis variance.
    ridge: lambda (1e-12 as in the source).
    method: ``"masked"`` (default) fits each demonstration on its own samples with a masked
      least-squares problem (exact); ``"resample"`` first interpolates each demonstration
      linearly onto ``num_steps`` phases, then applies one precomputed ridge pseudo-inverse
      (one matmul for all demos; faster, adds the interpolation error).
    solver: for ``"masked"``: ``"qr"`` (default, stable in float32) or ``"cholesky"`` (normal
      equations; float64 only, see the module docstring).
    num_steps: phase grid of ``method="resample"``.

  Returns:
    ``(D, B)`` or ``(M, D, B)`` weights in the dtype of ``trajectories``.

  Raises:
    ValueError: on unknown method/solver, bad shapes, or (when concrete) lengths outside
      [2, T_max] or shorter than B for the masked method.

  Example:
    >>> w = fit_weights(q, lengths)              # q (M, T_max, 7) -> w (M, 7, 8)
    >>> q_hat = jnp.einsum("tb,mdb->mtd", basis_matrix(100), w)

  References:
    Paraschos et al. (2013), section 2.2; the source's equation 5.1.
  """
  trajectories = jnp.asarray(trajectories)
  if not jnp.issubdtype(trajectories.dtype, jnp.floating):
    trajectories = trajectories.astype(jnp.result_type(float))
  _check_inputs(trajectories, lengths, num_basis, method, solver)
  single = trajectories.ndim == 2
  q = trajectories[None] if single else trajectories
  m, t_max, _ = q.shape
  if lengths is None:
    lengths = jnp.full((m,), t_max, jnp.int32)
  lengths = jnp.asarray(lengths).astype(jnp.int32).reshape(m)
  w = _fit_batch(q, lengths, num_basis=num_basis, width=width, ridge=float(ridge),
                 method=method, solver=solver, num_steps=num_steps)
  return w[0] if single else w


@functools.partial(jax.jit, static_argnames=("num_basis", "width", "ridge", "method", "solver",
                                             "num_steps"))
def _fit_batch(q, lengths, *, num_basis, width, ridge, method, solver, num_steps):
  """(M, T_max, D), (M,) -> (M, D, B); jitted so that eager callers compile once."""
  if method == "masked":
    fn = functools.partial(_solve_masked, num_basis=num_basis, width=width, ridge=ridge,
                           solver=solver)
    return jax.vmap(fn)(q, lengths)
  phi64 = basis_matrix_np(num_steps, num_basis=num_basis, width=width)
  pinv = jnp.asarray(ridge_pseudo_inverse(phi64, ridge), q.dtype)  # (B, T)
  qs = jax.vmap(resample_to_phase, in_axes=(0, 0, None))(q, lengths, num_steps)
  return jnp.einsum("bt,mtd->mdb", pinv, qs)


def reconstruct(weights: jax.Array, phi: jax.Array) -> jax.Array:
  """Trajectories ``Phi w`` from weights: ``(..., D, B)`` and ``(T, B)`` -> ``(..., T, D)``."""
  return jnp.einsum("tb,...db->...td", phi, weights)
