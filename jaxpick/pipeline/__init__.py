"""jaxpick.pipeline: scene -> schedule -> target -> trajectory distribution -> validated trajectory.

Public API (see ``docs/pipeline.md``):

- observing a simulated plant: :func:`observe` (the detections as a
  :class:`jaxpick.data.Scene`, with depths and occlusion labels), :class:`Observation`,
  :func:`view_configuration`
- reaching: :func:`fit_library` / :class:`ProMPLibrary` (one ProMP per demonstrated target;
  :func:`library_from_distributions` for predicted ones, e.g. a deep ProMP's),
  :func:`pregrasp_goal`, :func:`plan_reach` / :class:`ReachPlan` (goal-conditioned samples,
  validated in simulation, the best valid one; :func:`validate_candidates`, the shared rule);
  task-space ProMPs: ``fit_library(demos, space="task")``, :func:`plan_reach_task`,
  :func:`task_goal_pose`, :func:`task_to_joint` (IK along the trajectory)
- the return leg (thesis 5.3): :func:`plan_return` / :class:`ReturnPlan` (from the pick
  configuration back to the view pose; the reach's ProMP run backwards,
  :func:`reverse_distribution`)
- harvesting: :func:`harvest` (Pick-One or Pick-All) / :class:`HarvestResult`,
  :class:`PickRecord`, :func:`compare_modes`, schedulers :func:`heuristic_scheduler` and
  :func:`gat_scheduler`
- the physical harvest benchmark (plants that move, bruise and lose berries;
  ``docs/pipeline.md``): :func:`harvest_physical` (Pick-One, Pick-All, ``"oracle"``;
  :func:`harvest_plant`: every run of one plant, its benchmark line, the runs sharing their
  identical picks through :class:`PlantMemo`) /
  :class:`PhysHarvest`, :class:`PickAttempt`, :class:`BenchmarkConfig`, :func:`plan_pick`,
  :func:`random_scheduler`, :data:`BENCHMARK_METRICS`; :func:`benchmark_sim` (a plant for
  ``BenchmarkConfig.physics``, :data:`BENCHMARK_PHYSICS`: ``"reach"`` or ``"cluster"``,
  issue 24); statistics in :mod:`jaxpick.stats`, plant runs and scheduler names in
  :mod:`jaxpick.experiments`, files and plots in
  :mod:`jaxpick.reports.benchmark`
- run-time latency of one pick (issue 14): :func:`plan_first_pick` (scene -> schedule ->
  condition -> validate, timed per stage) / :class:`PickPlan`, :func:`make_gat_ranker` (the
  GAT compiled once for a fixed budget), :func:`make_sequential_ranker` (the sequential GAT's
  first pick in one forward pass)
- outcome labels (``docs/outcomes.md``; plant runs of them: :mod:`jaxpick.experiments`):
  :func:`label_plant`,
  :func:`load_outcomes`, :class:`OutcomeConfig`, :func:`candidate_value`,
  :func:`scene_from_dict`, :func:`nearest_scheduler` (the depth rule),
  :func:`rollout_candidates` (one step's roll-outs), :class:`ExpectedOutcomeOracle` (the ceiling
  of a label-predicting scheduler), :data:`OUTCOME_TRAIN_SEEDS`, :data:`OUTCOME_VALIDATION_SEEDS`
"""

from jaxpick.pipeline._benchmark import METRICS as BENCHMARK_METRICS
from jaxpick.pipeline._benchmark import PHYSICS as BENCHMARK_PHYSICS
from jaxpick.pipeline._benchmark import (BenchmarkConfig, PhysHarvest, PickAttempt,
                                         PlantMemo, benchmark_sim, harvest_physical, harvest_plant,
                                         plan_pick, random_scheduler)
from jaxpick.pipeline._harvest import (MODES, HarvestResult, PickRecord, Scheduler,
                                       compare_modes, gat_scheduler, harvest,
                                       heuristic_scheduler)
from jaxpick.pipeline._latency import (PickPlan, make_gat_ranker, make_sequential_ranker,
                                       plan_first_pick)
from jaxpick.pipeline._outcomes import TRAIN_SEEDS as OUTCOME_TRAIN_SEEDS
from jaxpick.pipeline._outcomes import VALIDATION_SEEDS as OUTCOME_VALIDATION_SEEDS
from jaxpick.data.outcomes import candidate_value, load_outcomes, scene_from_dict
from jaxpick.pipeline._outcomes import (ExpectedOutcomeOracle, OutcomeConfig, label_plant,
                                        nearest_scheduler, rollout_candidates)
from jaxpick.pipeline._observe import Observation, observe, view_configuration
from jaxpick.pipeline._reach import (DEFAULT_STANDOFF, DEFAULT_STEPS, ProMPLibrary, ReachPlan,
                                     fit_library, library_from_distributions, plan_reach,
                                     pregrasp_goal, validate_candidates)
from jaxpick.pipeline._task import plan_reach_task, task_goal_pose, task_to_joint
from jaxpick.pipeline._return import ReturnPlan, plan_return, reverse_distribution

__all__ = [
    "MODES", "HarvestResult", "PickRecord", "Scheduler", "compare_modes", "gat_scheduler",
    "harvest", "heuristic_scheduler", "Observation", "observe", "view_configuration",
    "DEFAULT_STANDOFF", "DEFAULT_STEPS", "ProMPLibrary", "ReachPlan", "fit_library",
    "plan_reach", "pregrasp_goal", "library_from_distributions", "validate_candidates",
    "plan_reach_task", "task_goal_pose", "task_to_joint",
    "ReturnPlan", "plan_return", "reverse_distribution",
    "BENCHMARK_METRICS", "BenchmarkConfig", "PhysHarvest", "PickAttempt", "harvest_physical",
    "harvest_plant", "PlantMemo", "benchmark_sim", "BENCHMARK_PHYSICS",
    "plan_pick", "random_scheduler",
    "PickPlan", "make_gat_ranker", "make_sequential_ranker", "plan_first_pick",
    "OUTCOME_TRAIN_SEEDS", "OUTCOME_VALIDATION_SEEDS", "ExpectedOutcomeOracle", "OutcomeConfig",
    "candidate_value", "rollout_candidates",
    "label_plant", "load_outcomes",
    "nearest_scheduler", "scene_from_dict",
]
