"""jaxpick.sim: the Franka Emika Panda (MuJoCo Menagerie) in MJX / MuJoCo, batched validation.

Public API (see ``docs/sim.md``):

- model: :data:`EE_NAME` (``"tcp"``), :data:`HOME_Q`, :func:`model_path` (the MJCF file
  simulated), :func:`menagerie_path` (the search), :func:`load_model`, :func:`arm_xml`,
  :func:`joint_limits`, :class:`ModelNotFoundError`; the Panda's datasheet limits
  :data:`VELOCITY_LIMITS`, :data:`ACCELERATION_LIMITS`, :data:`TORQUE_LIMITS`, the control
  step :data:`CONTROL_DT` (1/30 s), :data:`JOINT_NAMES`
- kinematics: :func:`forward_kinematics` (... x 7 -> ... x 3, the ``tcp`` site),
  :func:`ee_pose`, :func:`task_space`, :func:`mat_to_quat`, :func:`ik_one`,
  :func:`goal_configuration`
- scene: :class:`PlantScene`, :func:`make_cluster`, :func:`scene_xml`
- camera: :class:`CameraParams`, :func:`camera_pose`, :func:`box_to_target`, :func:`project`
- renders (offscreen MuJoCo, ``MUJOCO_GL=egl``): :func:`render_views` (RGB + depth of the
  eye-in-hand camera), :data:`RENDER_CAMERA` (256 x 144), :func:`scaled_camera`,
  :data:`MAX_DEPTH`, :class:`RenderError`
- demonstrations: :func:`make_demos`, :func:`save_demos`, :func:`load_demos`,
  :func:`check_demos`, :func:`load_or_make_demos`, :func:`min_jerk`
- validation: :func:`validate` (``backend="auto" | "mjx" | "mujoco"``, sharded over all
  devices), :func:`kinematic_check`, :func:`select_best`, :func:`group_success_rate`,
  :class:`Thresholds`,
  :class:`ValidationResult`, :func:`rollout_mujoco`
- physical plants (contacts on): :class:`PhysPlant`, :class:`PlantParams`, :class:`PickModel`,
  :func:`make_plant` / :class:`PlantConfig` (generator matched to the real annotations,
  :func:`scene_statistics`, ``REAL_*`` counts), :func:`make_plant_sim` / :class:`PlantSim`,
  :class:`PlantState`, :func:`initial_state`, :func:`plant_scene`, :func:`rest_geometry`,
  :func:`execute` (MuJoCo C or MJX) / :class:`ExecTrace`, :func:`make_mjx_executor`,
  :func:`reach_outcome` / :class:`ReachOutcome`, :func:`plant_clearance`
- cluster mechanics (issue 24; the benchmark's ``physics="cluster"``): :class:`ClusterParams`
  (every constant, with its source), :func:`make_cluster_sim` / :class:`ClusterSim`,
  :func:`cluster_xml`, :class:`ClusterState`, :func:`initial_cluster_state`,
  :func:`cluster_scene`, :func:`berry_centres`, :func:`execute_pick` / :class:`PickOutcome`,
  :func:`pick_controls` (one pick's references, the return leg included),
  :func:`apply_berry_force` / :class:`ForceResult` (a force on one berry, no arm: the tests' rig),
  :data:`CLUSTER_PLANTS` (its generator), :data:`REAL_UNRIPE_SIZE_QUANTILES`
- MJX with contacts (issue 14): :class:`MjxOptions`, :data:`TUNED_MJX` (the executor's
  default), :data:`REFERENCE_MJX` (the model's own solver settings), :func:`mjx_model_for`,
  :func:`choose_backend` / :func:`explain_backend` / :class:`BackendChoice` /
  :data:`MJX_MIN_BATCH` / :data:`MEASURED_CONTACT_RATES` (``backend="auto"`` of
  :func:`execute`: the fastest measured backend)
- MuJoCo Warp (issue 27; optional, needs ``warp-lang``): :func:`make_warp_executor`,
  :class:`WarpOptions`, :data:`REFERENCE_WARP`, :func:`warp_available`, :data:`WARP_PIN`
- building blocks for benchmarks: :data:`REACH_POSTURE`, :func:`batch_mesh`,
  :func:`make_mjx_rollout`, :func:`import_mjx`, :func:`cpu_safe_jit`, :func:`feedforward_gain`,
  :func:`control_targets`, :func:`host_threads`, :data:`DEFAULT_SUBSTEPS`, :func:`mjx_numpy_config`
"""

from jaxpick.sim._cluster import (ClusterParams, ClusterSim, ClusterState, ForceResult,
                                  PickOutcome, apply_berry_force, berry_centres, pick_controls,
                                  cluster_scene, cluster_xml, execute_pick,
                                  initial_cluster_state, make_cluster_sim)
from jaxpick.sim._camera import CameraParams, box_to_target, camera_pose, project
from jaxpick.sim._demos import (approach_direction, check_demos, load_demos, load_or_make_demos,
                                make_demos, min_jerk, save_demos)
from jaxpick.sim._collision import Geometry, geometry_for
from jaxpick.sim._kinematics import (body_poses, ee_pose, forward_kinematics, goal_configuration,
                                     ik_one, mat_to_quat, task_space)
from jaxpick.sim._model import (ACCELERATION_LIMITS, CONTROL_DT, DEFAULT_SUBSTEPS, EE_NAME,
                                HOME_Q, JOINT_NAMES, TORQUE_LIMITS, VELOCITY_LIMITS,
                                ModelNotFoundError, arm_xml, joint_limits, load_model,
                                menagerie_path, model_path)
from jaxpick.sim._physics import (MEASURED_CONTACT_RATES, BackendChoice, executor_args,
                                  explain_backend, rollout_inputs, trace_from_executor)
from jaxpick.sim._physics import (MJX_MIN_BATCH, REFERENCE_MJX, TUNED_MJX, ExecTrace, MjxOptions,
                                  PhysPlant, PickModel, PlantParams, PlantSim, PlantState,
                                  ReachOutcome, choose_backend, execute, initial_state,
                                  make_mjx_executor, make_plant_sim, mjx_model_for,
                                  plant_clearance, plant_scene, reach_outcome, rest_geometry)
from jaxpick.sim._warp import (REFERENCE_WARP, WARP_PIN, WarpOptions, make_warp_executor,
                               warp_available)
from jaxpick.sim._plants import (CLUSTER_PLANTS, REAL_OCCLUSION_COUNTS, REAL_RIPE_HIST,
                                 REAL_SPACING_QUARTILES, REAL_UNRIPE_HIST,
                                 REAL_UNRIPE_SIZE_QUANTILES, PlantConfig, make_plant,
                                 scene_statistics)
from jaxpick.sim._demos import REACH_POSTURE
from jaxpick.sim._kinematics import cpu_safe_jit
from jaxpick.sim._rollout import (control_targets, feedforward_gain, host_threads, import_mjx,
                                  make_mjx_rollout, mjx_numpy_config, rollout_mujoco)
from jaxpick.sim._validate import batch_mesh
from jaxpick.sim._render import (MAX_DEPTH, RENDER_CAMERA, RenderError, render_views,
                                 scaled_camera)
from jaxpick.sim._scene import N_CLUSTERS, PlantScene, make_cluster, scene_xml
from jaxpick.sim._validate import (Thresholds, ValidationResult, group_success_rate,
                                   best_sample, kinematic_check, resolve_backend, select_best,
                                   validate)

__all__ = [
    "EE_NAME", "HOME_Q", "ModelNotFoundError", "arm_xml", "joint_limits", "load_model",
    "menagerie_path", "model_path", "forward_kinematics", "body_poses", "Geometry", "geometry_for",
    "ee_pose", "task_space", "mat_to_quat",
    "ik_one", "goal_configuration", "PlantScene", "make_cluster", "scene_xml", "CameraParams",
    "camera_pose",
    "box_to_target", "project", "make_demos", "save_demos", "load_demos", "check_demos",
    "load_or_make_demos",
    "min_jerk", "validate", "kinematic_check", "select_best", "best_sample", "resolve_backend",
    "group_success_rate", "Thresholds",
    "ValidationResult",
    "rollout_mujoco", "VELOCITY_LIMITS", "ACCELERATION_LIMITS", "TORQUE_LIMITS", "CONTROL_DT",
    "JOINT_NAMES",
    "ExecTrace", "PhysPlant", "PickModel", "PlantParams", "PlantSim", "PlantState",
    "ReachOutcome", "execute", "initial_state", "make_mjx_executor", "make_plant_sim",
    "plant_clearance", "plant_scene", "reach_outcome", "rest_geometry", "REAL_OCCLUSION_COUNTS",
    "REAL_RIPE_HIST", "REAL_SPACING_QUARTILES", "REAL_UNRIPE_HIST", "PlantConfig", "make_plant",
    "scene_statistics", "N_CLUSTERS", "approach_direction",
    # issue 14: contact-rich MJX settings and the backend choice; public names for benchmarks/
    "MjxOptions", "REFERENCE_MJX", "TUNED_MJX", "MJX_MIN_BATCH", "choose_backend",
    "mjx_model_for", "REACH_POSTURE", "batch_mesh", "make_mjx_rollout", "import_mjx",
    "cpu_safe_jit", "feedforward_gain", "control_targets", "host_threads", "DEFAULT_SUBSTEPS",
    "mjx_numpy_config",
    # issue 27: MuJoCo Warp (optional: needs warp-lang)
    "WarpOptions", "REFERENCE_WARP", "WARP_PIN", "make_warp_executor", "warp_available",
    "explain_backend", "BackendChoice", "MEASURED_CONTACT_RATES", "rollout_inputs",
    "executor_args", "trace_from_executor",
    "MAX_DEPTH", "RENDER_CAMERA", "RenderError", "render_views", "scaled_camera",
    # issue 24: cluster mechanics (contacts between plant parts, gravity, grasp, detach, return)
    "ClusterParams", "ClusterSim", "ClusterState", "PickOutcome", "berry_centres",
    "apply_berry_force", "ForceResult", "pick_controls",
    "cluster_scene", "cluster_xml", "execute_pick", "initial_cluster_state", "make_cluster_sim",
    "CLUSTER_PLANTS", "REAL_UNRIPE_SIZE_QUANTILES",
]
