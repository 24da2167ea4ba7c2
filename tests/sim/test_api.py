"""The public import surface of jaxpick.sim."""

import jaxpick
from jaxpick import sim


def test_public_names():
  # the documented names (docs/sim.md, docs/architecture.md) are exported: a fixed list, so
  # dropping one from __all__ (or the import) fails here
  for name in ("load_model", "forward_kinematics", "goal_configuration", "make_cluster",
               "scene_xml", "validate", "kinematic_check", "Thresholds", "ValidationResult",
               "best_sample", "select_best", "resolve_backend", "rollout_mujoco", "make_demos",
               "load_demos", "load_or_make_demos", "CameraParams", "camera_pose", "make_plant",
               "make_plant_sim", "execute", "reach_outcome", "make_mjx_executor",
               "geometry_for", "body_poses", "N_CLUSTERS", "approach_direction"):
    assert name in sim.__all__ and callable(getattr(sim, name)) or name == "N_CLUSTERS", name
  # and nothing in __all__ is missing or private
  for name in sim.__all__:
    assert hasattr(sim, name) and not name.startswith("_"), name
  assert jaxpick.sim is sim
  assert sim.EE_NAME == "tcp"
  assert sim.HOME_Q.shape == (7,)
