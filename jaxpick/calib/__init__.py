"""jaxpick.calib: eye-in-hand (hand-eye) calibration, ``A X = X B``.

Public API (see ``docs/robot.md``):

- :func:`calibrate_hand_eye` / :class:`HandEyeResult`: Park-Martin closed form over all pose
  pairs, then a joint nonlinear refinement of ``hand_T_cam`` and ``base_T_marker`` (optax
  L-BFGS, float64), with per-pose and per-pair residuals
- :func:`park_martin` (the closed form alone), :func:`marker_in_base`,
  :func:`pose_residuals`, :func:`pair_residuals`, :func:`transform_error`
- SE(3) helpers: :func:`so3_exp`, :func:`so3_log`, :func:`make_transform`,
  :func:`invert_transform`, :func:`check_transforms`, :func:`check_pose_set` (whether
  a pose set determines the transform)
"""

from jaxpick.calib._handeye import (DEFAULT_SIGMA_ROT, DEFAULT_SIGMA_TRANS, HandEyeResult,
                                    calibrate_hand_eye, check_pose_set, check_transforms,
                                    invert_transform, make_transform, marker_in_base,
                                    pair_residuals, park_martin,
                                    pose_residuals, so3_exp, so3_log, transform_error)

__all__ = [
    "DEFAULT_SIGMA_ROT", "DEFAULT_SIGMA_TRANS", "HandEyeResult", "calibrate_hand_eye",
    "check_pose_set", "check_transforms", "invert_transform", "make_transform", "marker_in_base",
    "pair_residuals", "park_martin", "pose_residuals", "so3_exp", "so3_log", "transform_error",
]
