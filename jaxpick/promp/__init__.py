"""Probabilistic movement primitives (ProMPs) and the analytic Gaussian KL.

Basis and regression (:func:`basis_matrix`, :func:`fit_weights`), weight and trajectory
distributions with joint coupling, sampling, rank-k compression, conditioning on via-points,
the research group's JSON format with corrupt-entry detection, and
:func:`gaussian_kl` (with Cholesky and diagonal variants). The deep ProMP (a network from
target features to a weight distribution, trained with the trajectory KL) is in
:mod:`jaxpick.promp.deep`. See ``docs/promp.md``.

References:
  Paraschos, Daniel, Peters, Neumann (2013), "Probabilistic Movement Primitives", NeurIPS.
"""

from jaxpick.promp._basis import (DEFAULT_NUM_BASIS, DEFAULT_NUM_STEPS, DEFAULT_RIDGE,
                                  DEFAULT_WIDTH, BasisConfig, basis_functions, basis_matrix,
                                  basis_matrix_np, block_basis_matrix, phase_grid)
from jaxpick.promp._demos import DEFAULT_COND_NOISE, START_MARGIN, group_demos
from jaxpick.promp._distributions import (DEFAULT_JITTER, LowRankCovariance,
                                          TrajectoryDistribution, WeightDistribution,
                                          block_mask, compress_covariance, condition,
                                          fit_weight_distribution, psd_sqrt,
                                          reconstruct_covariance, sample_between,
                                          sample_trajectories,
                                          sample_weights, trajectory_distribution,
                                          trajectory_mean, trajectory_step_cov)
from jaxpick.promp._evaluate import demo_group_statistics, pseudo_demos, sample_realism
from jaxpick.promp._io import (DEFAULT_LIMIT_MARGIN, PANDA_Q_MAX, PANDA_Q_MIN,
                               CorruptProMPError, LabProMP, LabProMPSet, check_entries,
                               lab_format_from_distribution, load_lab_promps, parse_entries,
                               read_lab_promp, to_lab_entries, write_lab_promp)
from jaxpick.promp._kl import (DEFAULT_OBS_NOISE, StepMarginals, default_jitter, gaussian_kl,
                               gaussian_kl_cholesky, gaussian_kl_diag, step_marginals,
                               trajectory_kl)
from jaxpick.promp._regression import (demo_phase, fit_weights, reconstruct,
                                       resample_to_phase, ridge_pseudo_inverse)

__all__ = [
    "BasisConfig", "DEFAULT_NUM_BASIS", "DEFAULT_NUM_STEPS", "DEFAULT_RIDGE", "DEFAULT_WIDTH",
    "basis_functions", "basis_matrix", "basis_matrix_np", "block_basis_matrix", "phase_grid",
    "fit_weights", "reconstruct", "resample_to_phase", "ridge_pseudo_inverse", "demo_phase",
    "WeightDistribution", "TrajectoryDistribution", "LowRankCovariance", "DEFAULT_JITTER",
    "fit_weight_distribution", "block_mask", "trajectory_mean", "trajectory_step_cov",
    "trajectory_distribution", "psd_sqrt", "sample_weights", "sample_trajectories",
    "sample_between",
    "compress_covariance", "reconstruct_covariance", "condition",
    "gaussian_kl", "gaussian_kl_cholesky", "gaussian_kl_diag", "default_jitter",
    "DEFAULT_OBS_NOISE", "StepMarginals", "step_marginals", "trajectory_kl",
    "PANDA_Q_MIN", "PANDA_Q_MAX", "DEFAULT_LIMIT_MARGIN", "CorruptProMPError", "LabProMP",
    "LabProMPSet", "check_entries", "parse_entries", "read_lab_promp", "load_lab_promps",
    "to_lab_entries", "lab_format_from_distribution", "write_lab_promp",
    "group_demos", "DEFAULT_COND_NOISE", "START_MARGIN",
    "demo_group_statistics", "sample_realism", "pseudo_demos",
]
