"""jaxpick.sim: the Franka Emika Panda (MuJoCo Menagerie) in MJX / MuJoCo, batched validation.

Public API:

- model: :data:`EE_NAME`, :data:`HOME_Q`, :func:`model_path`, :func:`menagerie_path`,
  :func:`load_model`, :func:`joint_limits`, :class:`ModelNotFoundError`
- kinematics: :func:`forward_kinematics`, :func:`ee_pose`, :func:`task_space`, :func:`ik`
- scene: :class:`PlantScene`, :func:`make_cluster`, :func:`scene_xml`
- camera: :class:`CameraParams`, :func:`camera_pose`, :func:`box_to_target`
- demonstrations: :func:`make_demos`, :func:`save_demos`, :func:`load_demos`
"""

from jaxpick.sim._demos import check_demos, load_demos, make_demos, min_jerk, save_demos
from jaxpick.sim._kinematics import ee_pose, forward_kinematics, ik_one, mat_to_quat, task_space
from jaxpick.sim._model import (EE_NAME, HOME_Q, ModelNotFoundError, arm_xml, joint_limits,
                                load_model, menagerie_path, model_path)
from jaxpick.sim._scene import PlantScene, make_cluster, scene_xml
from jaxpick.sim._validate import (Thresholds, ValidationResult, kinematic_check, select_best,
                                   validate)
from jaxpick.sim._camera import CameraParams, box_to_target, camera_pose, project
from jaxpick.sim._rollout import rollout_mujoco
