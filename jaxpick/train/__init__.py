"""Training the GAT scheduler: optax steps, early stopping, Orbax checkpoints, reports."""

from jaxpick.train._checkpoint import CheckpointError, RunCheckpoints, read_config
from jaxpick._config import (CONFIG_DIR, ConfigError, FieldSpec, OptimConfig, parse_override,
                             read_config_file)
from jaxpick.train._config import FIELDS, TrainConfig, config_from_dict, load_config
from jaxpick.train._evaluate import baseline_metrics, ranks_from_scores, scheduler_metrics
from jaxpick.train._loop import (ensemble_scores, epoch_order, evaluate, member_dirs,
                                 split_holdout, train_and_evaluate, train_ensemble)
from jaxpick.train._outcome import (OutcomeTrainConfig, label_metrics, load_outcome_config,
                                    outcome_config_from_dict, outcome_features, outcome_graphs,
                                    outcome_human_agreement, outcome_loss, outcome_orders,
                                    outcome_scheduler, predict_outcomes, restore_outcome,
                                    scene_values, train_outcome, train_outcome_run)
from jaxpick.train._parallel import (data_parallel_train_step, make_mesh, replicate, shard,
                                     stack_batches, stacked_batches)
from jaxpick.train._pick_one import pick_one_ranks
from jaxpick.train._checkpoint import restore_params
from jaxpick.train._runs import (evaluate_checkpoint, format_report,
                                   seed_sweep)
from jaxpick.train._ranker import RankerConfig, fit_ranker, lightgbm_available, ranker_ranks
from jaxpick.train._sequential import decode, evaluate_members, static_ranks, train_members
from jaxpick.train._seqrun import (ABLATIONS, ablation_table, cross_validate, evaluate_sequential,
                                   format_cv, format_split,
                                   predict_sequential, restore_sequential, sequential_scheduler,
                                   train_sequential, training_scenes,
                                   train_sequential_run)
from jaxpick.train._steps import (TrainState, create_optimizer, eval_step, init_state, predict,
                                  train_step)

__all__ = [
    "RankerConfig", "fit_ranker", "lightgbm_available", "ranker_ranks", "decode", "static_ranks",
    "OutcomeTrainConfig", "label_metrics", "load_outcome_config", "outcome_config_from_dict",
    "outcome_features", "outcome_graphs", "outcome_human_agreement", "outcome_loss",
    "outcome_orders", "outcome_scheduler", "predict_outcomes", "restore_outcome",
    "scene_values", "train_outcome", "train_outcome_run",
    "train_members", "evaluate_members", "ABLATIONS", "ablation_table", "cross_validate",
    "evaluate_sequential", "format_cv", "format_split", "predict_sequential",
    "restore_sequential", "sequential_scheduler", "train_sequential", "train_sequential_run",
    "training_scenes",
    "CheckpointError", "ConfigError", "read_config_file", "parse_override", "CONFIG_DIR", "FIELDS",
    "FieldSpec", "OptimConfig", "RunCheckpoints",
    "TrainConfig", "TrainState", "baseline_metrics",
    "config_from_dict", "create_optimizer", "epoch_order", "eval_step", "evaluate",
    "evaluate_checkpoint", "format_report", "seed_sweep", "train_ensemble", "ensemble_scores",
    "member_dirs", "restore_params", "data_parallel_train_step", "make_mesh",
    "replicate", "shard", "stacked_batches", "stack_batches",
    "init_state", "load_config", "pick_one_ranks", "predict", "ranks_from_scores",
    "read_config", "scheduler_metrics", "split_holdout", "train_and_evaluate", "train_step",
]
