"""jaxpick.robot: a real camera frame to a validated Franka Panda trajectory.

Public API (see ``docs/robot.md``):

- camera files: :class:`Intrinsics`, :func:`load_intrinsics`, :func:`save_intrinsics`
  (RealSense layout), :func:`deproject`, :func:`project`, :func:`undistort_normalised`;
  :func:`load_hand_eye`, :func:`save_hand_eye`, :func:`parent_T_hand`,
  :func:`load_pose_pairs` (calibration poses); depth:
  :func:`load_depth_png`, :func:`save_depth_png`, :func:`box_depths` / :class:`BoxDepth`,
  :func:`load_depth_list`
- detections: :func:`load_coco_results`, :func:`load_via_detections`, :class:`Detections`,
  :func:`parse_category_map`, :func:`nms`, :func:`box_iou`, :func:`fill_occlusion`
- planning: :func:`plan_pick` / :class:`PickPlan`, :class:`PlanRefused`, :class:`Target`,
  :class:`Rejection`, :func:`controller_check` / :class:`ControllerCheck`,
  :func:`interpolate` (1 kHz), :func:`joint_torques` (inverse dynamics),
  :func:`check_joint_state`, :func:`berry_radius_from_box`, :func:`detected_obstacles`
- the files for the controller and the picture are written by :mod:`jaxpick.reports.robot`;
  the ``jaxpick-plan`` command is :mod:`jaxpick.cli.plan`
"""

from jaxpick.robot._camera import (HAND_FRAMES, MODELS, BoxDepth, Intrinsics, box_depths,
                                   deproject, load_depth_list, load_depth_png, load_hand_eye,
                                   load_intrinsics, load_pose_pairs, parent_T_hand, project,
                                   save_depth_png,
                                   save_hand_eye, save_intrinsics, undistort_normalised)
from jaxpick.robot._detections import (DEFAULT_CATEGORY_MAP, Detections, box_iou,
                                       fill_occlusion, load_coco_results, load_via_detections,
                                       nms, parse_category_map)
from jaxpick.robot._plan import (CONTROLLER_RATE, JERK_LIMITS, ControllerCheck, PickPlan,
                                 PlanRefused, Rejection, Target, berry_radius_from_box,
                                 check_joint_state, controller_check, detected_obstacles,
                                 interpolate, joint_torques, plan_pick)

__all__ = [
    "HAND_FRAMES", "MODELS", "BoxDepth", "Intrinsics", "box_depths", "deproject",
    "load_depth_list", "load_depth_png", "load_hand_eye", "load_intrinsics", "load_pose_pairs",
    "parent_T_hand",
    "project", "save_depth_png", "save_hand_eye", "save_intrinsics", "undistort_normalised",
    "DEFAULT_CATEGORY_MAP", "Detections", "box_iou", "fill_occlusion", "load_coco_results",
    "load_via_detections", "nms", "parse_category_map", "CONTROLLER_RATE", "JERK_LIMITS",
    "ControllerCheck", "PickPlan", "PlanRefused", "Rejection", "Target",
    "berry_radius_from_box", "check_joint_state", "detected_obstacles", "controller_check",
    "interpolate",
    "joint_torques", "plan_pick",
]
