"""Synthetic demonstrations for the ProMP tests: smooth trajectories from known weights."""

import numpy as np

from jaxpick.promp import basis_matrix_np


def synthetic_demos(rng, num_demos, *, num_dofs=7, num_basis=8, width=0.07, t_min=150,
                    t_max=300, noise=0.0, weight_scale=1.0):
  """Demos padded with their last value; returns (q (M, T_max, D), lengths, weights (M, D, B)).

  Trajectories are computed in float64 NumPy on each demo's own phase grid t / (L - 1).
  """
  lengths = rng.integers(t_min, t_max + 1, num_demos)
  w = weight_scale * rng.normal(size=(num_demos, num_dofs, num_basis))
  q = np.zeros((num_demos, t_max, num_dofs))
  for i, n in enumerate(lengths):
    phi = basis_matrix_np(phase=np.arange(n) / (n - 1), num_basis=num_basis, width=width)
    q[i, :n] = phi @ w[i].T + noise * rng.normal(size=(n, num_dofs))
    q[i, n:] = q[i, n - 1]
  return q, lengths.astype(np.int32), w
