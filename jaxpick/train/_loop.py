"""``train_and_evaluate(config, workdir)``: the whole training run, resumable."""

from __future__ import annotations

import json
import logging
import os
import pathlib
import time
from collections.abc import Sequence

import jax
import numpy as np

from jaxpick._progress import progress
from jaxpick.data.scene import Scene
from jaxpick.graphs import Budget, budget_for, scenes_to_graphs
from jaxpick.train._checkpoint import RunCheckpoints
from jaxpick.train._config import TrainConfig
from jaxpick.train._evaluate import baseline_metrics, ranks_from_scores, scheduler_metrics
from jaxpick.train._steps import (TrainState, create_optimizer, init_state, predict,
                                  train_step)

log = logging.getLogger("jaxpick.train")


def load_scenes(instances: str | None, unripe: str | None, split: str) -> list[Scene]:
  """COCO scenes (shuffled by the loader); ``instances=None`` means the bundled ``split``."""
  from jaxpick.data import load_coco, load_real
  if instances is None:
    return load_real(split)
  return load_coco(instances, unripe)


def split_holdout(n: int, fraction: float, seed: int) -> tuple[np.ndarray, np.ndarray]:
  """Indices (fit, holdout) of a seeded split by scene."""
  perm = np.random.default_rng(seed).permutation(n)
  k = int(round(n * fraction))
  return np.sort(perm[k:]), np.sort(perm[:k])


def epoch_order(n: int, seed: int, epoch: int) -> np.ndarray:
  """The scene order of one epoch: depends only on (seed, epoch), so a resume reproduces."""
  return np.random.default_rng([seed, epoch]).permutation(n)


class Data:
  """Graphs of one run: fit / holdout (from train) and the reported split (val)."""

  def __init__(self, config: TrainConfig, train: Sequence[Scene], val: Sequence[Scene] | None):
    gcfg = config.graph_config()
    if not train:
      from jaxpick.data.scene import DatasetError
      raise DatasetError("no training scenes (an empty file, or every scene skipped)")
    fit_idx, hold_idx = split_holdout(len(train), config.holdout_fraction, config.split_seed)
    if len(fit_idx) == 0 or len(hold_idx) == 0:
      from jaxpick._config import ConfigError
      raise ConfigError(f"holdout_fraction={config.holdout_fraction} of {len(train)} training "
                        f"scenes leaves {len(fit_idx)} to fit and {len(hold_idx)} to hold out; "
                        "both need at least one scene")
    self.fit_scenes = [train[i] for i in fit_idx]
    self.hold_scenes = [train[i] for i in hold_idx]
    self.fit, self.fit_scenes = scenes_to_graphs(self.fit_scenes, gcfg, seed=config.split_seed,
                                                 return_scenes=True)
    self.hold, self.hold_scenes = scenes_to_graphs(self.hold_scenes, gcfg,
                                                   seed=config.split_seed + 1, return_scenes=True)
    self.val, self.val_scenes = ([], [])
    if val:
      self.val, self.val_scenes = scenes_to_graphs(val, gcfg, seed=config.split_seed + 2,
                                                   return_scenes=True)
    everything = self.fit + self.hold + self.val
    self.budget = budget_for(everything, config.batch_size, slack=config.budget_slack)
    self.eval_budget = self.budget


def evaluate(params, graphs, scenes, budget: Budget, config: TrainConfig) -> dict:
  """Loss and scheduler metrics of ``params`` on graphs built from ``scenes``."""
  model, lcfg = config.model(), config.loss_config()
  if config.decode == "pick_one":
    from jaxpick.train._pick_one import pick_one_ranks
    ranks = pick_one_ranks(params, scenes, config, budget)
    _, outs, loss = predict(params, graphs, budget, model=model, loss_config=lcfg)
  else:
    scores, outs, loss = predict(params, graphs, budget, model=model, loss_config=lcfg)
    ranks = ranks_from_scores(scores, scenes)
  probs = None
  if config.head == "first":
    probs = [1 / (1 + np.exp(-o[:, 0].astype(np.float64))) for o in outs]
  m = scheduler_metrics(ranks, scenes, first_probs=probs)
  m["loss"] = loss
  m["ranks"] = ranks
  return m


def _select_value(m: dict, metric: str) -> float:
  return -m["loss"] if metric == "loss" else m[metric]


def _meta_default() -> dict:
  return {"epoch": 0, "best_value": None, "best_epoch": -1, "bad_evals": 0, "history": [],
          "stopped": False}


def train_and_evaluate(config: TrainConfig, workdir: str | os.PathLike, *,
                       train_scenes: Sequence[Scene] | None = None,
                       val_scenes: Sequence[Scene] | None = None,
                       stop_after_epoch: int | None = None) -> dict:
  """Trains the GAT scheduler, with early stopping and Orbax checkpoints; evaluates the best.

  Model selection (early stopping, the best checkpoint) uses only the holdout part of the
  training scenes; the validation split is evaluated once at the end with the best
  parameters and reported beside min-max, easiness and random on the same scenes.

  Resuming: if ``workdir`` holds checkpoints of the same config, training continues after the
  last saved epoch and reproduces the uninterrupted run (data order from (seed, epoch),
  dropout keys from ``fold_in(root, step)``): the parameters, ``metrics.jsonl`` (rewritten
  from the checkpointed history, so no row is duplicated or lost) and ``report.json`` (but
  ``train_seconds``) are those of a run that was never interrupted. Without the latest
  checkpoint it resumes from the best one; what it resumed is logged on ``jaxpick.train``.

  Args:
    config: the run's :class:`TrainConfig`.
    workdir: output folder (config.json, checkpoints/, metrics.jsonl, report.json; the
      commands add plots/ through :func:`jaxpick.reports.train.add_run_plots`).
    train_scenes, val_scenes: scenes to use instead of the config's files.
    stop_after_epoch: stop (as if interrupted) after this epoch; for tests of resuming.

  Returns:
    The report dict (also written to ``workdir/report.json``): ``gat`` (val metrics of the
    best checkpoint), ``baselines``, ``holdout`` (best holdout metrics), ``best_epoch``,
    ``epochs_run``, ``train_seconds``, ``budget``.

  Raises:
    jaxpick.train.CheckpointError: the work dir holds checkpoints of another config, or
      corrupt ones.
  """
  t0 = time.time()
  workdir = pathlib.Path(workdir)
  workdir.mkdir(parents=True, exist_ok=True)
  ckpt = RunCheckpoints(workdir, config.to_dict())
  if train_scenes is None:
    train_scenes = load_scenes(config.train_instances, config.train_unripe, "train")
  if val_scenes is None:
    val_scenes = load_scenes(config.val_instances, config.val_unripe, "val")
  data = Data(config, list(train_scenes), list(val_scenes))
  model, lcfg = config.model(), config.loss_config()
  n_shards = len(jax.devices()) if config.data_parallel else 1
  n_batches = sum(1 for _ in _batch_sizes(data.fit, data.budget, config, 0))
  steps_per_epoch = -(-n_batches // n_shards)
  tx = create_optimizer(optimizer=config.optimizer, learning_rate=config.learning_rate,
                        weight_decay=config.weight_decay, schedule=config.schedule,
                        warmup_steps=config.warmup_steps,
                        total_steps=steps_per_epoch * config.epochs, grad_clip=config.grad_clip)
  root = jax.random.key(config.seed)
  init_key, drop_key = jax.random.split(root)
  from jaxpick.graphs import pad_batch
  example = pad_batch(data.fit[:1], data.budget)
  state = init_state(model, tx, example, key=init_key)
  log_path = workdir / "metrics.jsonl"
  state, meta = _resume(ckpt, state, log_path)
  _write_metrics(log_path, meta["history"])   # the checkpoint's rows: no duplicate, none lost
  mesh = None
  if config.data_parallel:
    from jaxpick.train._parallel import (data_parallel_train_step, make_mesh, replicate, shard,
                                         stacked_batches)
    mesh = make_mesh()
    state = replicate(state, mesh)

  bar = progress(total=config.epochs, initial=meta["epoch"], enabled=config.progress,
                 desc=f"train GAT ({workdir})", unit="epoch")
  from jaxpick.graphs import batches, to_device
  epoch = meta["epoch"]
  while epoch < config.epochs and not meta["stopped"]:
    order = epoch_order(len(data.fit), config.seed, epoch)
    losses = []
    if mesh is None:
      for b in batches(data.fit, data.budget, order=order):
        state, loss = train_step(state, to_device(b), drop_key, model=model, loss_config=lcfg,
                                 tx=tx)
        losses.append(loss)
    else:
      for sb in stacked_batches(data.fit, data.budget, mesh.size, order=order):
        state, loss = data_parallel_train_step(state, shard(sb, mesh), drop_key, model=model,
                                               loss_config=lcfg, tx=tx)
        losses.append(loss)
    epoch += 1
    meta["epoch"] = epoch
    train_loss = float(np.mean(jax.device_get(losses)))
    if epoch % config.eval_every == 0 or epoch == config.epochs:
      hm = evaluate(jax.device_get(state.params), data.hold, data.hold_scenes, data.eval_budget,
                    config)
      rec = {"epoch": epoch, "step": int(state.step), "train_loss": train_loss,
             "holdout_loss": hm["loss"]}
      rec.update({f"holdout_{k}": hm[k] for k in
                  ("first_pick_accuracy", "precision", "recall", "diagonal", "kendall_tau")})
      meta["history"].append(rec)
      _write_metrics(log_path, meta["history"])
      value = _select_value(hm, config.select_metric)
      if meta["best_value"] is None or value > meta["best_value"]:
        meta.update(best_value=value, best_epoch=epoch, bad_evals=0)
        ckpt.save("best", epoch, state, meta)
      else:
        meta["bad_evals"] += 1
        if meta["bad_evals"] >= config.patience:
          meta["stopped"] = True
      bar.set_postfix(loss=f"{train_loss:.3f}", acc=f"{hm['first_pick_accuracy']:.3f}")
    ckpt.save("latest", epoch, state, meta)
    bar.update(1)
    if stop_after_epoch is not None and epoch >= stop_after_epoch:
      ckpt.close()
      bar.close()
      return {"interrupted_at_epoch": epoch, "params": state.params}
  bar.close()
  ckpt.wait()
  best_state, best_meta = ckpt.restore("best", jax.device_get(state))
  ckpt.close()
  train_seconds = time.time() - t0

  report = {"config": config.to_dict(), "best_epoch": best_meta["best_epoch"],
            "epochs_run": meta["epoch"], "early_stopped": meta["stopped"],
            "train_seconds": train_seconds, "steps": int(state.step),
            "budget": vars(data.budget) if hasattr(data.budget, "__dict__") else str(data.budget),
            "n_fit": len(data.fit), "n_holdout": len(data.hold), "n_val": len(data.val)}
  hm = evaluate(best_state.params, data.hold, data.hold_scenes, data.eval_budget, config)
  report["holdout"] = {k: v for k, v in hm.items() if k != "ranks"}
  if data.val:
    vm = evaluate(best_state.params, data.val, data.val_scenes, data.eval_budget, config)
    report["gat"] = {k: v for k, v in vm.items() if k != "ranks"}
    if config.baselines:
      report["baselines"] = baseline_metrics(data.val_scenes,
                                             n_shuffles=max(config.n_shuffles, 2), seed=config.seed)
  report["params_count"] = int(sum(np.size(x) for x in jax.tree.leaves(best_state.params)))
  write_text_atomic(workdir / "report.json", json.dumps(report, indent=1))
  # In memory only (not in report.json): what a report needs to draw the run
  # (jaxpick.reports.train.add_run_plots).
  report["params"] = best_state.params
  report["history"] = meta["history"]
  if data.val:
    report["ranks"], report["scenes"] = vm["ranks"], data.val_scenes
  return report


def write_text_atomic(path: pathlib.Path, text: str) -> None:
  """Writes ``text`` to ``path`` through a temporary file and a rename: a reader (or a run
  killed half-way) sees the old file or the new one, never a part."""
  path = pathlib.Path(path)
  tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
  with open(tmp, "w", encoding="utf-8") as fh:
    fh.write(text)
    fh.flush()
    os.fsync(fh.fileno())
  os.replace(tmp, path)


def _write_metrics(path: pathlib.Path, history: list[dict]) -> None:
  """``metrics.jsonl``: one JSON line per evaluation, rewritten from the checkpointed history.

  Written whole (atomically) rather than appended, so an interruption between the write and
  the next checkpoint cannot leave a row that the resumed run writes again.
  """
  if not history:
    path.unlink(missing_ok=True)
    return
  write_text_atomic(path, "".join(json.dumps(rec) + "\n" for rec in history))


def _resume(ckpt: RunCheckpoints, state: TrainState, log_path: pathlib.Path):
  """``(state, meta)`` to continue from: the latest checkpoint, else the best one, else new.

  Says what it resumed on the ``jaxpick.train`` logger (a missing latest checkpoint, or a
  log without checkpoints, as warnings).
  """
  latest, best = ckpt.latest_step(), ckpt.best_step()
  if latest is not None:
    state, meta = ckpt.restore("latest", state)
    log.info("%s: resuming after epoch %d (step %d) from %s", ckpt.workdir, meta["epoch"],
             int(state.step), ckpt.dir / "latest" / str(latest))
    return state, meta
  if best is not None:
    state, meta = ckpt.restore("best", state)
    log.warning("%s: the latest checkpoint is missing; resuming after epoch %d from the best "
                "checkpoint %s (the epochs after it are trained again)", ckpt.workdir,
                meta["epoch"], ckpt.dir / "best" / str(best))
    return state, meta
  if log_path.exists() and log_path.stat().st_size:
    log.warning("%s: no checkpoint to resume from; training from scratch (the old %s is "
                "replaced)", ckpt.workdir, log_path.name)
  return state, _meta_default()


def _batch_sizes(graphs, budget, config, epoch):
  from jaxpick.graphs import batches
  yield from batches(graphs, budget, order=epoch_order(len(graphs), config.seed, epoch))


def member_dirs(workdir: str | os.PathLike) -> list[pathlib.Path]:
  """The member work dirs ``model_0, model_1, ...`` of an ensemble work dir (sorted)."""
  wd = pathlib.Path(workdir)
  dirs = [p for p in wd.glob("model_*") if p.is_dir() and p.name[6:].isdigit()]
  return sorted(dirs, key=lambda p: int(p.name[6:]))


def ensemble_scores(params_list, graphs, budget: Budget, config: TrainConfig) -> list[np.ndarray]:
  """Per graph, the mean node score of several parameter sets (same config)."""
  model, lcfg = config.model(), config.loss_config()
  all_scores = [predict(p, graphs, budget, model=model, loss_config=lcfg)[0] for p in params_list]
  return [np.mean([s[g] for s in all_scores], 0) for g in range(len(graphs))]


def train_ensemble(config: TrainConfig, workdir: str | os.PathLike, n_models: int = 5, *,
                   train_scenes: Sequence[Scene] | None = None,
                   val_scenes: Sequence[Scene] | None = None) -> dict:
  """Trains ``n_models`` GATs (seeds ``config.seed + k``) and evaluates their mean score.

  Each member is an ordinary :func:`train_and_evaluate` run in ``workdir/model_k`` (resumable,
  its own checkpoints, early stopping on the train holdout). The ensemble orders berries by
  the members' mean node score. Writes ``workdir/report.json``.

  Returns:
    ``gat`` (ensemble metrics on val), ``members`` (each member's val metrics),
    ``members_mean`` / ``members_sd``, ``baselines``, ``holdout`` (ensemble), counts, seconds.
  """
  if n_models < 1:
    raise ValueError(f"n_models must be >= 1, got {n_models}")
  t0 = time.time()
  workdir = pathlib.Path(workdir)
  workdir.mkdir(parents=True, exist_ok=True)
  if train_scenes is None:
    train_scenes = load_scenes(config.train_instances, config.train_unripe, "train")
  if val_scenes is None:
    val_scenes = load_scenes(config.val_instances, config.val_unripe, "val")
  reports = []
  for k in range(n_models):
    cfg = config.replace(seed=config.seed + k, plots=False, baselines=(k == 0))
    reports.append(train_and_evaluate(cfg, workdir / f"model_{k}", train_scenes=train_scenes,
                                      val_scenes=val_scenes))
  data = Data(config, list(train_scenes), list(val_scenes))
  params = [r["params"] for r in reports]
  keys = ("first_pick_accuracy", "precision", "recall", "diagonal", "kendall_tau")
  out = {"config": config.to_dict(), "n_models": n_models,
         "seeds": [config.seed + k for k in range(n_models)],
         "best_epoch": [r["best_epoch"] for r in reports],
         "n_fit": len(data.fit), "n_holdout": len(data.hold), "n_val": len(data.val),
         "members": [{k: r["gat"][k] for k in keys} for r in reports]}
  for k in keys:
    v = np.array([m[k] for m in out["members"]])
    out.setdefault("members_mean", {})[k] = float(v.mean())
    out.setdefault("members_sd", {})[k] = float(v.std(ddof=1)) if len(v) > 1 else 0.0
  hs = ensemble_scores(params, data.hold, data.budget, config)
  out["holdout"] = scheduler_metrics(ranks_from_scores(hs, data.hold_scenes), data.hold_scenes)
  vs = ensemble_scores(params, data.val, data.budget, config)
  ranks = ranks_from_scores(vs, data.val_scenes)
  out["gat"] = scheduler_metrics(ranks, data.val_scenes)
  out["baselines"] = reports[0].get("baselines", {})
  out["train_seconds"] = time.time() - t0
  write_text_atomic(workdir / "report.json", json.dumps(out, indent=1))
  out["params"] = params   # in memory only, as in train_and_evaluate
  out["history"] = [json.loads(l) for l in
                    (workdir / "model_0" / "metrics.jsonl").read_text().splitlines()]
  out["ranks"], out["scenes"] = ranks, data.val_scenes
  return out
