"""The documented import surface of jaxpick.data and jaxpick.schedule (issue 2, section 5)."""

import inspect

import numpy as np

import jaxpick


def test_data_surface():
  d = jaxpick.data
  for name in ("Scene", "DatasetError", "DatasetWarning", "load_coco", "load_via", "save_coco",
               "load_unripe", "same_berry", "scene_permutation", "pad_scenes", "unpad_ranks",
               "PaddedScenes", "load_real", "real_data_paths", "draw_scene", "synthetic",
               "OCCLUSION_NAMES", "OCCLUDED", "OCCLUDING", "OCCLUDED_OCCLUDING", "NEITHER",
               "UNKNOWN_OCCLUSION"):
    assert hasattr(d, name), name
    assert name in d.__all__, name
  assert issubclass(d.DatasetError, ValueError)
  assert (d.OCCLUDED, d.OCCLUDING, d.OCCLUDED_OCCLUDING, d.NEITHER, d.UNKNOWN_OCCLUSION) == (
      0, 1, 2, 3, -1)
  fields = {f for f in d.Scene.__dataclass_fields__}
  assert {"file_name", "width", "height", "boxes", "ripe", "occlusion", "order",
          "image_path"} <= fields
  sig = inspect.signature(d.load_coco)
  assert list(sig.parameters)[:2] == ["instances_path", "unripe_path"]
  assert sig.parameters["unripe_path"].default is None
  for name in ("generate_scene", "generate_scenes", "write_dataset", "load_scene_image",
               "render_scene", "SyntheticConfig"):
    assert hasattr(d.synthetic, name), name


def test_schedule_surface():
  s = jaxpick.schedule
  for name in ("box_distance", "min_max_order", "easiness_order", "easiness_scores",
               "order_metrics", "OrderMetrics", "order_to_ranks", "ranks_to_order",
               "min_max_ranks", "easiness_ranks", "random_ranks", "overlap_fraction",
               "pairwise_box_distance", "min_distances", "order_metrics_padded", "kendall_tau"):
    assert hasattr(s, name), name
    assert name in s.__all__, name
  from jaxpick.reports import schedule as report
  assert callable(report.heuristic_report) and callable(report.format_report)
  scene = jaxpick.data.Scene("x.png", 1280, 720, [[0, 0, 10, 10], [500, 0, 10, 10]],
                             [True, True], [3, 3], [1, 2])
  order = s.min_max_order(scene)
  assert order.dtype.kind == "i" and sorted(order.tolist()) == [0, 1]
  assert isinstance(s.easiness_scores(scene), np.ndarray)


def test_pipeline_surface():
  p = jaxpick.pipeline
  for name in ("observe", "Observation", "view_configuration", "fit_library", "ProMPLibrary",
               "plan_reach", "ReachPlan", "pregrasp_goal", "harvest", "HarvestResult",
               "PickRecord", "compare_modes", "heuristic_scheduler", "gat_scheduler", "MODES",
               "harvest_physical", "harvest_plant", "PlantMemo", "BenchmarkConfig",
               "label_plant", "rollout_candidates", "ExpectedOutcomeOracle",
               "nearest_scheduler"):
    assert hasattr(p, name), name
    assert name in p.__all__, name
  assert set(p.MODES) == {"pick_one", "pick_all"}
  assert list(inspect.signature(p.harvest).parameters)[:3] == ["plant", "library", "scheduler"]


def test_experiments_surface():
  e = jaxpick.experiments
  for name in ("parse_scheduler", "parse_schedulers", "make_scheduler", "register",
               "scheduler_names", "scheduler_help", "HarvestJob", "LabelJob", "benchmark_job",
               "run_plants", "cluster_client", "PlantRunError", "RunSummary", "read_plants",
               "per_plant_runs", "mean_ci", "paired_difference", "paired_bootstrap",
               "corrected_level", "summarize", "write_plan", "check_plan", "gap_test",
               "select_candidate", "reproduced", "holm", "paired_t_test", "read_plan_lines",
               "ladder_analysis", "first_pick_analysis", "REACH_HEADROOM", "freeze_files",
               "check_frozen", "run_plan"):
    assert hasattr(e, name) and name in e.__all__, name
  assert {"min_max", "easiness", "nearest", "random", "gat", "outcome", "expected_oracle",
          "oracle", "noisy_oracle", *jaxpick.schedule.RULES} <= set(e.scheduler_names())
  assert jaxpick.experiments.mean_ci is jaxpick.stats.mean_ci   # one implementation


def test_calib_and_robot_surface():
  c, r = jaxpick.calib, jaxpick.robot
  for name in ("calibrate_hand_eye", "HandEyeResult", "park_martin", "pose_residuals",
               "pair_residuals", "transform_error", "so3_exp", "so3_log"):
    assert hasattr(c, name) and name in c.__all__, name
  for name in ("load_intrinsics", "load_hand_eye", "load_depth_png", "box_depths",
               "load_depth_list", "load_coco_results", "load_via_detections", "nms",
               "parse_category_map", "plan_pick", "PickPlan", "PlanRefused", "controller_check",
               "joint_torques", "load_pose_pairs", "deproject"):
    assert hasattr(r, name) and name in r.__all__, name
  from jaxpick.cli import plan as cli
  from jaxpick.reports import robot as report
  assert callable(cli.main) and callable(report.write_plan)
  assert list(inspect.signature(r.plan_pick).parameters)[:7] == [
      "det", "surface_depths", "intr", "hand_T_cam", "q_current", "library", "scheduler"]


def test_console_scripts_point_at_callables():
  import importlib
  import pathlib
  import tomllib
  meta = tomllib.loads((pathlib.Path(__file__).resolve().parents[1] / "pyproject.toml")
                      .read_text())
  scripts = meta["project"]["scripts"]
  assert scripts["jaxpick-plan"] == "jaxpick.cli.plan:main"
  for target in scripts.values():
    module, fn = target.split(":")
    assert callable(getattr(importlib.import_module(module), fn)), target
