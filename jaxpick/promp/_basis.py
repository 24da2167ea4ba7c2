"""Normalised Gaussian basis functions on the movement phase.

A ProMP represents one degree of freedom as ``q(z) = psi(z)^T w + eps`` with the phase
``z = t / T`` in [0, 1], so demonstrations of any duration share one weight space (time
modulation). The basis is the normalised Gaussian (radial) basis of Paraschos et al.:

  b_i(z) = exp(-(z - c_i)^2 / (2 h)),   psi_i(z) = b_i(z) / sum_j b_j(z),

with centres ``c_k = (k - 1) / (B - 1)`` and ``h`` a *variance* (not a standard deviation).
The research group's lab fits used ``B = 8``, ``h = 0.07`` and 100 phase points.

Layout used throughout :mod:`jaxpick.promp`: a trajectory is ``(T, D)`` (time, DoF); the
weights of one demonstration are ``(D, B)``, flattened DoF-major to ``(D * B,)`` when a
joint distribution is built, matching the block basis ``blockdiag(Phi, ..., Phi)``.

References:
  Paraschos, Daniel, Peters, Neumann (2013), "Probabilistic Movement Primitives", NeurIPS,
  section 2.1 (basis functions, phase variable).
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np

# Defaults of the research group's lab fits (../shared/data/README.md).
DEFAULT_NUM_BASIS = 8
DEFAULT_WIDTH = 0.07
DEFAULT_NUM_STEPS = 100
DEFAULT_RIDGE = 1e-12


@dataclasses.dataclass(frozen=True)
class BasisConfig:
  """Static description of a normalised Gaussian basis (hashable: usable as a static arg).

  Attributes:
    num_basis: B, number of basis functions per DoF.
    width: h, the variance of each Gaussian bump in phase units (0.07 in the lab fits).
    num_steps: number of points of the default phase grid ``linspace(0, 1, num_steps)``.
  """
  num_basis: int = DEFAULT_NUM_BASIS
  width: float = DEFAULT_WIDTH
  num_steps: int = DEFAULT_NUM_STEPS

  def __post_init__(self):
    if self.num_basis < 2:
      raise ValueError(f"BasisConfig.num_basis must be >= 2, got {self.num_basis}")
    if not self.width > 0:
      raise ValueError(f"BasisConfig.width must be > 0, got {self.width}")
    if self.num_steps < 2:
      raise ValueError(f"BasisConfig.num_steps must be >= 2, got {self.num_steps}")

  @property
  def centers(self) -> np.ndarray:
    return np.linspace(0.0, 1.0, self.num_basis)


def phase_grid(num_steps: int = DEFAULT_NUM_STEPS, dtype=None) -> jax.Array:
  """``linspace(0, 1, num_steps)``: the phase of a trajectory sampled at ``num_steps`` points."""
  return jnp.linspace(0.0, 1.0, num_steps, dtype=dtype or jnp.result_type(float))


def basis_functions(phase: jax.Array, *, num_basis: int = DEFAULT_NUM_BASIS,
                    width: float = DEFAULT_WIDTH, centers: jax.Array | None = None) -> jax.Array:
  """Evaluates the normalised Gaussian basis at arbitrary phases.

  psi_i(z) = b_i(z) / sum_j b_j(z),  b_i(z) = exp(-(z - c_i)^2 / (2 h)).

  The normalisation is computed as a softmax of the log-bumps, so it stays finite for
  narrow bumps far from every centre (where every b_i underflows).

  Args:
    phase: ``(...,)`` phases (normally in [0, 1]); its dtype sets the output dtype.
    num_basis: B (ignored when ``centers`` is given).
    width: h, the bump variance.
    centers: optional ``(B,)`` centres; default ``linspace(0, 1, B)``.

  Returns:
    ``(..., B)`` basis activations; each row sums to 1.
  """
  phase = jnp.asarray(phase)
  if not jnp.issubdtype(phase.dtype, jnp.floating):
    phase = phase.astype(jnp.result_type(float))
  if centers is None:
    centers = jnp.linspace(0.0, 1.0, num_basis, dtype=phase.dtype)
  centers = jnp.asarray(centers, dtype=phase.dtype).reshape((1,) * phase.ndim + (-1,))
  logits = -((phase[..., None] - centers) ** 2) / jnp.asarray(2.0 * width, phase.dtype)
  return jax.nn.softmax(logits, axis=-1)


def basis_matrix(num_steps: int = DEFAULT_NUM_STEPS, *, num_basis: int = DEFAULT_NUM_BASIS,
                 width: float = DEFAULT_WIDTH, phase: jax.Array | None = None,
                 dtype=None) -> jax.Array:
  """The basis matrix Phi (T x B) on an evenly spaced phase grid (or given phases).

  Args:
    num_steps: T, grid size of ``linspace(0, 1, T)`` (ignored when ``phase`` is given).
    num_basis: B.
    width: h, the bump variance (0.07 in the lab fits).
    phase: optional ``(T,)`` phases to evaluate at instead of the grid.
    dtype: float dtype (default: JAX's default float, float32 unless x64 is on).

  Returns:
    ``(T, B)`` matrix Phi with ``Phi[t, i] = psi_i(z_t)``; rows sum to 1.

  Example:
    >>> phi = basis_matrix(100)          # the lab's Phi, 100 x 8
    >>> q = phi @ w                      # mean trajectory of one DoF from weights w (8,)

  References:
    Paraschos et al. (2013), eq. (2) and section 2.1.
  """
  if phase is None:
    phase = phase_grid(num_steps, dtype=dtype)
  elif dtype is not None:
    phase = jnp.asarray(phase, dtype=dtype)
  return basis_functions(phase, num_basis=num_basis, width=width)


def block_basis_matrix(phi: jax.Array, num_dofs: int) -> jax.Array:
  """The block basis Psi = blockdiag(Phi, ..., Phi) (D*T x D*B) for D DoFs.

  With weights flattened DoF-major (``w.reshape(D * B)`` of ``(D, B)``), ``Psi @ w`` is the
  trajectory flattened DoF-major (``q.T.reshape(D * T)`` of ``(T, D)``).

  Args:
    phi: ``(T, B)`` basis matrix.
    num_dofs: D.

  Returns:
    ``(D * T, D * B)`` block-diagonal matrix.
  """
  return jnp.kron(jnp.eye(num_dofs, dtype=phi.dtype), phi)


def basis_matrix_np(num_steps: int = DEFAULT_NUM_STEPS, *, num_basis: int = DEFAULT_NUM_BASIS,
                    width: float = DEFAULT_WIDTH, phase: np.ndarray | None = None) -> np.ndarray:
  """Host-side float64 NumPy version of :func:`basis_matrix` (for constants and references)."""
  z = np.linspace(0.0, 1.0, num_steps) if phase is None else np.asarray(phase, np.float64)
  c = np.linspace(0.0, 1.0, num_basis)
  logits = -((z[..., None] - c) ** 2) / (2.0 * width)
  b = np.exp(logits - logits.max(axis=-1, keepdims=True))
  return b / b.sum(axis=-1, keepdims=True)
