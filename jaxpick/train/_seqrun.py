"""Runs of the sequential scheduler: train + checkpoint, evaluate (all and clean scenes), and
grouped K-fold cross-validation beside the baselines.

Protocol (docs/gat.md): near-duplicate scenes (:func:`jaxpick.data.near_duplicate_groups`)
never span two folds; a figure is the mean over scenes with its standard error; "clean"
scenes of an evaluation file are those with no twin among the training scenes. Under grouped
CV every test scene is clean by construction.
"""

from __future__ import annotations

import json
import os
import pathlib
import time
from collections.abc import Callable, Sequence
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from jaxpick._progress import log, progress as _progress
from jaxpick.data import Scene, has_twin, near_duplicate_groups
from jaxpick.graphs import budget_for, step_scenes, teacher_forcing_graphs
from jaxpick.schedule import BASELINES, baseline_ranks, grouped_folds, scene_scores, summarize
from jaxpick.stats import mean_se
from jaxpick.train._checkpoint import CheckpointError, RunCheckpoints, read_config
from jaxpick.train._config import TrainConfig, config_from_dict
from jaxpick.train._ranker import fit_ranker, lightgbm_available, ranker_ranks
from jaxpick.train._sequential import decode, plan_batches, static_ranks, train_members
from jaxpick.train._steps import create_optimizer

Progress = bool | None
"""Whether a run shows its progress (a tqdm bar on a terminal, plain lines with rate and ETA
when piped: :mod:`jaxpick._progress`); None: the config's ``progress``. Any other truthy value
(an old ``progress=print`` callback) also turns it on."""


def _show(progress: Progress, config: TrainConfig) -> bool:
  return bool(config.progress if progress is None else progress)


def _tx_fn(config: TrainConfig):
  def make(total_steps: int):
    return create_optimizer(optimizer=config.optimizer, learning_rate=config.learning_rate,
                            weight_decay=config.weight_decay, schedule=config.schedule,
                            warmup_steps=config.warmup_steps, total_steps=total_steps,
                            grad_clip=config.grad_clip)
  return make


def train_sequential(config: TrainConfig, scenes: Sequence[Scene] | None = None, *,
                     graphs=None, budget=None, n_batches: int | None = None,
                     progress: Progress | None = None, on_epoch=None) -> tuple[Any, np.ndarray]:
  """Trains ``config.members`` sequential schedulers (seeds ``config.seed + m``) on every
  teacher-forcing step of ``scenes`` (or on prebuilt step ``graphs``; ``budget``,
  ``n_batches`` and ``on_epoch`` as in :func:`jaxpick.train.train_members`).

  A bar (or piped lines) over the epochs shows the mean loss when ``progress`` (default:
  the config's ``progress``) is on.

  Returns:
    ``(params, losses)``: parameters stacked over members, ``(epochs, members)`` losses.
  """
  if graphs is None:
    graphs, _ = teacher_forcing_graphs(scenes, config.step_config())
  seeds = range(config.seed, config.seed + config.members)
  bar = _progress(total=config.epochs, desc=f"sequential GAT ({config.members} members)",
                  unit="epoch", enabled=_show(progress, config))

  def report(epoch, loss):
    bar.set_postfix(loss=f"{loss:.4f}")
    bar.update(1)

  try:
    return train_members(config.step_model(), _tx_fn(config), graphs, seeds=seeds,
                         epochs=config.epochs, batch_size=config.batch_size,
                         slack=config.budget_slack, shuffle_seed=config.seed, budget=budget,
                         n_batches=n_batches, progress=report, on_epoch=on_epoch)
  finally:
    bar.close()


def predict_sequential(config: TrainConfig, params, scenes: Sequence[Scene], *,
                       width: int | None = None) -> list[np.ndarray]:
  """Ranks of every scene by the trained members (beam ``config.beam_width`` by default).

  With ``config.recompute`` False (the static ablation) the berries are ordered once by
  their scores in the step-0 graph, features never recomputed.
  """
  if not config.recompute:
    return static_ranks(params, scenes, model=config.step_model(), config=config.step_config())
  return decode(params, scenes, model=config.step_model(), config=config.step_config(),
                width=config.beam_width if width is None else width)


def _method_table(preds: dict[str, list], scenes: Sequence[Scene], reference: str) -> dict:
  scores = {k: scene_scores(v, [s.order for s in scenes]) for k, v in preds.items()}
  table = {}
  for k, sc in scores.items():
    row = summarize(sc)
    if k != reference and reference in scores:
      for metric, key in (("first", "first_pick"), ("tau", "kendall_tau")):
        d, se = mean_se(np.asarray(scores[reference][metric], np.float64)
                        - np.asarray(sc[metric], np.float64))
        row[f"{key}_gain_of_{reference}"] = d
        row[f"{key}_gain_of_{reference}_se"] = se
    table[k] = row
  return table


def cross_validate(config: TrainConfig, scenes: Sequence[Scene] | None = None, *, k: int = 10,
                   seed: int = 0, gbm: bool = True, baselines: bool = True,
                   threshold: float | None = None,
                   progress: Progress | None = None) -> dict[str, Any]:
  """Grouped K-fold cross-validation of the sequential scheduler and the baselines.

  Args:
    config: the scheduler's config (``config.members`` models per fold, decoded with
      ``config.beam_width``).
    scenes: the scenes (default: the bundled train + val splits, 870 scenes).
    k: folds; seed: the fold assignment's seed.
    gbm: also cross-validate the LightGBM ranker (skipped, saying so, without lightgbm).
    baselines: also score :data:`jaxpick.schedule.BASELINES` on the same scenes.
    threshold: near-duplicate threshold in pixels (default
      :data:`jaxpick.data.DUPLICATE_PX`).
    progress: a bar (or piped lines) over the folds, with each fold's GAT first pick
      (default: the config's ``progress``).

  Returns:
    ``{"methods": {name: summary}, "folds": (S,) fold ids, "groups": ..., "ranks": {name:
    per-scene ranks}, "n_scenes", "n_groups", "seconds", "notes"}``; each summary is
    :func:`jaxpick.schedule.summarize`'s, plus the paired gain of the GAT over that method.
  """
  from jaxpick.data import load_real
  from jaxpick.data import DUPLICATE_PX
  if scenes is None:
    scenes = load_real("train") + load_real("val")
  scenes = list(scenes)
  t0 = time.perf_counter()
  groups = near_duplicate_groups(scenes, DUPLICATE_PX if threshold is None else threshold)
  folds = grouped_folds(groups, k, seed=seed)
  notes = []
  run_gbm = gbm and lightgbm_available()
  if gbm and not run_gbm:
    notes.append("lightgbm is not installed: the gradient-boosted ranker was not run "
                 "(pip install 'jaxpick[baselines]')")
  preds = {"gat": [None] * len(scenes)}
  if run_gbm:
    preds["gbm_ranker"] = [None] * len(scenes)
  arr = step_scenes(scenes)
  # One set of step graphs, one budget and one epoch length for every fold: one compilation.
  graphs, owner = teacher_forcing_graphs(arr, config.step_config())
  budget = budget_for(graphs, config.batch_size, slack=config.budget_slack)
  fold_graphs = [[graphs[i] for i in np.flatnonzero(folds[owner] != f)] for f in range(k)]
  n_batches = max(plan_batches(g, budget, config.batch_size) for g in fold_graphs)
  bar = _progress(total=k, desc=f"{k}-fold CV", unit="fold", enabled=_show(progress, config))
  for f in range(k):
    tr = np.flatnonzero(folds != f)
    te = np.flatnonzero(folds == f)
    t = time.perf_counter()
    params, losses = train_sequential(config, graphs=fold_graphs[f], budget=budget,
                                      n_batches=n_batches, progress=False)
    fold_arr = type(arr)(*(a[te] for a in arr))
    for i, r in zip(te, predict_sequential(config, params, fold_arr)):
      preds["gat"][i] = r
    if run_gbm:
      booster = fit_ranker(type(arr)(*(a[tr] for a in arr)), config.step_config())
      for i, r in zip(te, ranker_ranks(booster, fold_arr, config.step_config())):
        preds["gbm_ranker"][i] = r
    fp = np.mean([preds["gat"][i][scenes[i].order == 1][0] == 1 for i in te])
    bar.set_postfix(**{"fold": f + 1, "train/test scenes": f"{len(tr)}/{len(te)}",
                       "GAT first pick": f"{fp:.3f}", "loss": f"{losses[-1].mean():.4f}",
                       "fold seconds": f"{time.perf_counter() - t:.0f}"})
    bar.update(1)
  bar.close()
  preds = {name: [r[:s.n] for r, s in zip(v, scenes)] for name, v in preds.items()}
  if baselines:
    for b in BASELINES:
      preds[b] = baseline_ranks(scenes, b, seed=seed)
  return {"methods": _method_table(preds, scenes, "gat"), "folds": folds.tolist(),
          "groups": groups.tolist(),
          "ranks": {n: [r.tolist() for r in v] for n, v in preds.items()},
          "n_scenes": len(scenes), "n_groups": int(groups.max()) + 1 if len(groups) else 0,
          "k": k, "seed": seed, "seconds": time.perf_counter() - t0, "notes": notes}


def evaluate_sequential(config: TrainConfig, params, scenes: Sequence[Scene],
                        train_scenes: Sequence[Scene], *, baselines: bool = True,
                        seed: int = 0) -> dict[str, Any]:
  """Figures on evaluation scenes, for all of them and for the clean ones (no twin among
  ``train_scenes``), beside the baselines on the same scenes."""
  scenes = list(scenes)
  preds = {"gat": predict_sequential(config, params, scenes)}
  if baselines:
    for b in BASELINES:
      preds[b] = baseline_ranks(scenes, b, seed=seed)
  twin = has_twin(scenes, list(train_scenes))
  clean = [i for i in range(len(scenes)) if not twin[i]]
  return {"all": _method_table(preds, scenes, "gat"),
          "clean": (_method_table({k: [v[i] for i in clean] for k, v in preds.items()},
                                  [scenes[i] for i in clean], "gat") if clean else {}),
          "n_scenes": len(scenes), "n_clean": len(clean),
          "ranks": preds["gat"]}


# ----------------------------------------------------------------------------- runs on disk

def _target(config: TrainConfig) -> dict[str, Any]:
  """A restore target with the structure of a run's saved state."""
  from jaxpick.graphs import budget_for, pad_batch
  dummy = Scene(file_name="dummy", width=100, height=100, boxes=[[10, 10, 5, 5], [40, 40, 5, 5]],
                ripe=[True, True], occlusion=[3, 3], order=[1, 2])
  graphs, _ = teacher_forcing_graphs([dummy], config.step_config())
  ex = jax.tree.map(jnp.asarray, pad_batch(graphs, budget_for(graphs, 1)))
  model = config.step_model()
  keys = jnp.stack([jax.random.key(i) for i in range(config.members)])
  return {"params": jax.vmap(lambda k: model.init(k, ex)["params"])(keys)}


def training_scenes(config: TrainConfig) -> list[Scene]:
  """The scenes a run of ``config`` was trained on (its train file, plus its val file when
  ``train_on_val``): the reference for the clean figures of an evaluation."""
  from jaxpick.train._loop import load_scenes
  scenes = load_scenes(config.train_instances, config.train_unripe, "train")
  if config.train_on_val:
    scenes = scenes + load_scenes(config.val_instances, config.val_unripe, "val")
  return scenes


def train_sequential_run(config: TrainConfig, workdir: str | os.PathLike, *,
                         train_scenes: Sequence[Scene] | None = None,
                         val_scenes: Sequence[Scene] | None = None,
                         progress: Progress | None = None) -> dict[str, Any]:
  """Trains the sequential scheduler, writes its checkpoint and report.

  Trains on the config's training scenes (with ``train_on_val`` also on the validation
  scenes: the default model, which then has no held-out figures; use :func:`cross_validate`
  for those). Otherwise evaluates on the validation scenes, all and clean.

  Writes ``workdir/checkpoints/best/<epochs>`` (Orbax; parameters stacked over members),
  ``workdir/config.json``, ``workdir/report.json``, ``workdir/metrics.json`` (the final
  validation figures) and ``workdir/metrics.jsonl``: the training log, one JSON line per
  epoch and member (:func:`epoch_rows`). The log is rewritten whole and atomically after
  every epoch, as the static path writes its own (``train_and_evaluate``), and saved in the
  checkpoint's record: a run killed before its checkpoint trains again from scratch and
  writes the same log, a complete run rewrites it from the checkpoint, so a resumed run's
  log equals that of a run never interrupted.

  Returns:
    The report (as written to ``report.json``); with a validation split also, in memory
    only, ``"ranks"`` (the GAT's ranks of every validation scene) and ``"scenes"`` (those
    scenes), for :func:`jaxpick.reports.train.write_sequential_plots`.
  """
  from jaxpick.train._loop import _write_metrics, load_scenes, write_text_atomic
  if not config.sequential:
    raise ValueError("train_sequential_run needs a config with sequential=true")
  workdir = pathlib.Path(workdir)
  if train_scenes is None:
    train_scenes = load_scenes(config.train_instances, config.train_unripe, "train")
  if val_scenes is None:
    val_scenes = load_scenes(config.val_instances, config.val_unripe, "val")
  train_scenes, val_scenes = list(train_scenes), list(val_scenes)
  fit = train_scenes + val_scenes if config.train_on_val else train_scenes
  log_path = workdir / "metrics.jsonl"
  ck = RunCheckpoints(workdir, config.to_dict())   # raises if the workdir holds another config
  try:
    if ck.best.latest_step() is not None:
      # The run is complete already (same config): evaluate its checkpoint again.
      state, meta = ck.restore("best", _target(config))
      params, curve, seconds = state["params"], meta["history"], meta["train_seconds"]
      if "metrics" in meta:   # runs saved before the log existed have none
        _write_metrics(log_path, meta["metrics"])
      if _show(progress, config):
        log.info("%s: the run was complete; evaluating its checkpoint", workdir)
    else:
      rows: list[dict] = []
      _write_metrics(log_path, rows)   # a log of an interrupted attempt is replaced
      held_out = [] if config.train_on_val else val_scenes
      log_epoch = epoch_rows(config, held_out, rows, log_path, _write_metrics)
      t0 = time.perf_counter()
      params, losses = train_sequential(config, fit, progress=progress, on_epoch=log_epoch)
      seconds = time.perf_counter() - t0
      curve = np.nanmean(losses, 1).tolist()
      ck.save("best", config.epochs, {"params": params},
              {"epoch": config.epochs, "members": config.members, "train_seconds": seconds,
               "history": curve,   # the mean training loss of every epoch
               "metrics": rows})   # metrics.jsonl's rows
  finally:
    ck.close()
  report: dict[str, Any] = {"config": config.to_dict(), "train_scenes": len(fit),
                            "train_seconds": seconds, "loss_curve": curve}
  if not config.train_on_val and val_scenes:
    ev = evaluate_sequential(config, params, val_scenes, train_scenes,
                             baselines=config.baselines)
    report["val"] = {k: v for k, v in ev.items() if k != "ranks"}
  else:
    report["val"] = None
    report["note"] = ("trained on train + val: no held-out figures here; see "
                      "scripts/train_gat.py --cv for grouped cross-validation")
  write_text_atomic(workdir / "report.json", json.dumps(report, indent=1))
  if report["val"] is not None:
    write_text_atomic(workdir / "metrics.json", json.dumps(report["val"], indent=1))
    # In memory only (not in report.json), for the plots: the GAT's ranks of every
    # validation scene and the scenes (as train_and_evaluate returns them).
    report["ranks"], report["scenes"] = ev["ranks"], val_scenes
  return report


def epoch_rows(config: TrainConfig, val_scenes: Sequence[Scene], rows: list[dict],
               path: pathlib.Path, write: Callable[[pathlib.Path, list[dict]], None]):
  """The ``on_epoch`` callback of a sequential run's training: appends one row per member
  to ``rows`` and rewrites ``path`` with ``write(path, rows)``.

  A row is ``{"epoch" (1-based), "member", "seed", "train_loss"}`` plus, when there are
  held-out ``val_scenes`` (not ``train_on_val``), the member's teacher-forced
  ``val_loss``, ``val_next_pick_accuracy`` and ``val_first_pick_accuracy``
  (:func:`jaxpick.train.evaluate_members`).
  """
  from jaxpick.train._sequential import evaluate_members
  val_graphs, owner = (teacher_forcing_graphs(list(val_scenes), config.step_config())
                       if val_scenes else ([], None))
  model = config.step_model()

  def on_epoch(epoch: int, params, member_losses) -> None:
    val = (evaluate_members(model, params, val_graphs, owner, batch_size=config.batch_size)
           if val_graphs else None)
    for m, loss in enumerate(np.asarray(member_losses, np.float64)):
      row = {"epoch": epoch + 1, "member": m, "seed": config.seed + m,
             "train_loss": float(loss)}
      if val is not None:
        row.update({f"val_{k}": float(v[m]) for k, v in val.items()})
      rows.append(row)
    write(path, rows)

  return on_epoch


def restore_sequential(workdir: str | os.PathLike) -> tuple[TrainConfig, Any]:
  """``(config, params)`` of a sequential run's checkpoint (parameters stacked over members).

  Raises:
    CheckpointError: no such run, not a sequential run, or an unreadable checkpoint.
  """
  workdir = pathlib.Path(workdir)
  d = read_config(workdir)
  config = config_from_dict(d, source=os.fspath(workdir / "config.json"))
  if not config.sequential:
    raise CheckpointError(f"{workdir}: not a sequential scheduler run (sequential=false)")
  state, _ = RunCheckpoints.read(workdir, "best", _target(config))
  return config, state["params"]


def _table_lines(methods: dict[str, dict]) -> list[str]:
  lines = [f"{'method':<20} {'first pick':>16} {'diagonal':>16} {'Kendall tau':>16}"
           f" {'GAT gain, first':>18}"]
  for name, m in methods.items():
    gain = m.get("first_pick_gain_of_gat")
    g = "" if gain is None else f"{gain:+.3f} +- {m['first_pick_gain_of_gat_se']:.3f}"
    lines.append(f"{name:<20} {m['first_pick']:>8.3f} +- {m['first_pick_se']:.3f}"
                 f" {m['diagonal']:>8.3f} +- {m['diagonal_se']:.3f}"
                 f" {m['kendall_tau']:>8.3f} +- {m['kendall_tau_se']:.3f} {g:>18}")
  return lines


def format_cv(report: dict[str, Any]) -> str:
  """The CV table as text (mean +- standard error over scenes)."""
  lines = [f"grouped {report['k']}-fold CV over {report['n_scenes']} scenes "
           f"({report['n_groups']} near-duplicate groups), mean +- se over scenes"]
  lines += _table_lines(report["methods"])
  lines += report.get("notes", [])
  return "\n".join(lines)


def format_split(report: dict[str, Any]) -> str:
  """The all / clean tables of :func:`evaluate_sequential` as text."""
  lines = [f"all {report['n_scenes']} scenes, mean +- se over scenes"]
  lines += _table_lines(report["all"])
  if report["n_clean"] == 0:
    lines += ["", "clean: none: every scene has a near-duplicate among the training scenes "
              "(were they trained on?)"]
  else:
    lines += ["", f"clean: the {report['n_clean']} scenes with no near-duplicate in the "
              "training scenes"]
    lines += _table_lines(report["clean"])
  return "\n".join(lines)


def sequential_scheduler(workdir: str | os.PathLike, *, max_nodes: int = 64
                         ) -> Callable[[Scene], np.ndarray]:
  """``scene -> order`` (indices of its ripe berries, first pick first) of a trained
  sequential run: greedy / beam decoding of the whole order by the run's members. In
  Pick-One mode a harvester calls it again on the re-observed scene before every pick.

  Scenes are padded to ``max_nodes`` slots, so every call reuses one compilation.
  """
  config, params = restore_sequential(workdir)

  def schedule_fn(scene: Scene) -> np.ndarray:
    if scene.n > max_nodes:
      raise ValueError(f"sequential scheduler: {scene.n} berries in {scene.file_name!r}, more "
                       f"than max_nodes={max_nodes}")
    ripe = np.flatnonzero(scene.ripe)
    if ripe.size == 0:
      return ripe
    ranks = predict_sequential(config, params, step_scenes([scene], max_nodes))[0]
    return ripe[np.argsort(ranks[ripe], kind="stable")]

  return schedule_fn


ABLATIONS = {
    "default": [],
    "beam 3": ["beam_width=3"],
    "static (no recomputed steps)": ["recompute=false"],
    "no attention (num_layers=0)": ["num_layers=0"],
    "context nodes (picked kept, flagged)": ["context_nodes=true", "step_features=" + json.dumps(
        ["box", "occ_onehot", "ripe", "rel_x", "rel_y", "rel_area", "rel_class", "centroid",
         "last", "n_left", "min_dist", "rule", "minmax_rank", "picked"])],
    "unripe berries as nodes": ["unripe_nodes=true"],
    "no relative features": ["step_features=" + json.dumps(
        ["box", "occ_onehot", "ripe", "last", "n_left", "min_dist"])],
    "single member": ["members=1"],
}
"""The ablations of docs/gat.md: name -> ``key=value`` overrides of the default config."""


def ablation_table(config: TrainConfig, *, k: int = 10, seed: int = 0,
                   names: Sequence[str] | None = None,
                   progress: Progress | None = None) -> dict[str, Any]:
  """Grouped K-fold CV of the :data:`ABLATIONS` of ``config`` (same folds for all); the
  first runs with the baselines and the LightGBM ranker.

  Returns:
    ``{name: summary of the GAT}`` plus ``"_first"`` holding the first run's whole report.
  """
  from jaxpick.data import load_real
  from jaxpick.train._config import config_from_dict
  scenes = load_real("train") + load_real("val")
  out: dict[str, Any] = {}
  names = list(names or ABLATIONS)
  bar = _progress(total=len(names), desc="ablations", unit="run",
                  enabled=_show(progress, config))
  for i, name in enumerate(names):
    d = config.to_dict()
    for o in ABLATIONS[name]:
      key, value = o.split("=", 1)
      try:
        d[key] = json.loads(value)
      except json.JSONDecodeError:
        d[key] = value
    c = config_from_dict(d, source=f"ablation {name!r}")
    rep = cross_validate(c, scenes, k=k, seed=seed, gbm=i == 0, baselines=i == 0,
                         progress=_show(progress, config))
    out[name] = rep["methods"]["gat"]
    if i == 0:
      out["_first"] = {kk: v for kk, v in rep.items() if kk != "ranks"}
    m = out[name]
    bar.set_postfix(**{"last": name, "first pick": f"{m['first_pick']:.3f} +- "
                       f"{m['first_pick_se']:.3f}", "diagonal": f"{m['diagonal']:.3f}",
                       "tau": f"{m['kendall_tau']:.3f}", "seconds": f"{rep['seconds']:.0f}"})
    bar.update(1)
  bar.close()
  return out
