"""jaxpick.experiments: schedulers by name, plant runs on Dask, statistics and protocols.

A layer above :mod:`jaxpick.pipeline` and :mod:`jaxpick.train`, below the reports and the
commands (``docs/experiments.md``):

- **Schedulers by name** (:mod:`jaxpick.experiments._registry`): :func:`parse_scheduler`
  (``[label=]name[:arg]``), :func:`parse_schedulers`, :func:`make_scheduler`,
  :func:`scheduler_names`, :func:`scheduler_help`, :func:`register` (adding a scheduler is one
  registration), :class:`SchedulerSpec`, :class:`SchedulerEntry`, :class:`PlantContext`,
  :data:`ORACLE_RUNS`.
- **Plant jobs**: :class:`HarvestJob` (every run of one benchmark plant), :class:`LabelJob`
  (one plant's outcome labels), :func:`resolve_demos`; the physical benchmark's
  :func:`benchmark_job`, :data:`BENCHMARK_SCHEDULERS`, :data:`BENCHMARK_MODES`,
  :data:`DEFAULT_PLANTS`, :data:`DENSE_PLANTS`.
- **Plant runs** on Dask distributed: :func:`run_plants` (one task per plant, results written
  once by the driver, resumable, retried, one progress bar), :func:`cluster_client` (an
  embedded local cluster, or ``address=`` of a running one), :class:`RunSummary`,
  :class:`PlantRunError`, :data:`WORKER_ENV` (workers pinned to a core each:
  :mod:`jaxpick._affinity`), :func:`compilation_cache_dir`; reading results:
  :func:`read_plants`, :func:`per_plant_runs`.
- **Statistics**, once (:mod:`jaxpick.stats`, re-exported): :func:`mean_se`,
  :func:`mean_ci`, :func:`paired_difference`, :func:`paired_bootstrap`,
  :func:`corrected_level`, :func:`paired_t_test`, :func:`holm`, :func:`summarize`,
  :func:`ratio_of_means`.
- **Analyses of registered plans** (:mod:`jaxpick.experiments._analysis`):
  :func:`read_plan_lines` (a plan's run, checked: digest, runs, prefix), :class:`PlanLines`,
  :func:`comparison_family`, :func:`ladder_analysis`, :func:`first_pick`,
  :func:`first_pick_analysis`, :data:`REACH_HEADROOM`, :data:`FAMILY_ALPHA`.
- **Protocols**: :func:`write_plan` / :func:`check_plan` (a plan hashed before its run),
  :func:`freeze_files` / :func:`check_frozen` (the trained models a registered run uses,
  hashed file by file before it starts), :func:`run_plan`,
  :func:`select_candidate` / :data:`SELECTION_RULE`, :func:`gap_test`, :func:`reproduced` /
  :data:`REPRODUCED`.
"""

from jaxpick.experiments._registry import (ORACLE_RUNS, PlantContext, SchedulerEntry,
                                           SchedulerSpec, make_scheduler, parse_scheduler,
                                           parse_schedulers, register, scheduler_help,
                                           scheduler_names)
from jaxpick.stats import (BENCHMARK_METRICS, corrected_level, holm, mean_ci, mean_se,
                           paired_bootstrap, paired_difference, paired_t_test, ratio_of_means,
                           summarize)

# The jobs, the runner and the protocols import JAX, the simulator and Dask: loaded on first
# use, so that a command's --help can list the scheduler names without them.
_LAZY = {
    "HarvestJob": "_jobs", "LabelJob": "_jobs", "resolve_demos": "_jobs",
    "benchmark_job": "_jobs", "BENCHMARK_SCHEDULERS": "_jobs", "BENCHMARK_MODES": "_jobs",
    "DEFAULT_PLANTS": "_jobs", "DENSE_PLANTS": "_jobs",
    "PLAN_KEYS": "_protocol", "REPRODUCED": "_protocol", "SELECTION_RULE": "_protocol",
    "check_frozen": "_protocol", "check_plan": "_protocol", "freeze_files": "_protocol",
    "gap_test": "_protocol", "reproduced": "_protocol",
    "run_plan": "_protocol", "select_candidate": "_protocol", "write_plan": "_protocol",
    "FAMILY_ALPHA": "_analysis", "PlanLines": "_analysis", "REACH_HEADROOM": "_analysis",
    "comparison_family": "_analysis", "first_pick": "_analysis",
    "first_pick_analysis": "_analysis", "ladder_analysis": "_analysis",
    "read_plan_lines": "_analysis",
    "WORKER_ENV": "_runner", "PlantRunError": "_runner", "RunSummary": "_runner",
    "cluster_client": "_runner", "compilation_cache_dir": "_runner", "job_key": "_runner",
    "per_plant_runs": "_runner", "read_plants": "_runner", "run_plants": "_runner",
}


def __getattr__(name):
  if name in _LAZY:
    import importlib
    value = getattr(importlib.import_module(f"jaxpick.experiments.{_LAZY[name]}"), name)
    globals()[name] = value
    return value
  raise AttributeError(f"module 'jaxpick.experiments' has no attribute {name!r}")


def __dir__():
  return sorted(set(globals()) | set(_LAZY))


__all__ = [
    "HarvestJob", "LabelJob", "resolve_demos", "benchmark_job", "BENCHMARK_SCHEDULERS",
    "BENCHMARK_MODES", "DEFAULT_PLANTS", "DENSE_PLANTS",
    "PLAN_KEYS", "REPRODUCED", "SELECTION_RULE", "check_frozen", "check_plan", "freeze_files",
    "gap_test", "reproduced",
    "run_plan", "select_candidate", "write_plan",
    "FAMILY_ALPHA", "PlanLines", "REACH_HEADROOM", "comparison_family", "first_pick",
    "first_pick_analysis", "ladder_analysis", "read_plan_lines",
    "ORACLE_RUNS", "PlantContext", "SchedulerEntry", "SchedulerSpec", "make_scheduler",
    "parse_scheduler", "parse_schedulers", "register", "scheduler_help", "scheduler_names",
    "WORKER_ENV", "PlantRunError", "RunSummary", "cluster_client", "compilation_cache_dir",
    "job_key", "per_plant_runs", "read_plants", "run_plants",
    "BENCHMARK_METRICS", "corrected_level", "holm", "mean_ci", "mean_se", "paired_bootstrap",
    "paired_difference", "paired_t_test", "ratio_of_means", "summarize",
]
