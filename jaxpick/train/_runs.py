"""Evaluating a trained static checkpoint on any data set, seed sweeps, and their text table.

What is returned is data; ``jaxpick-eval`` writes it (:mod:`jaxpick.reports.train`)."""

from __future__ import annotations

import json
import os
import pathlib
from collections.abc import Sequence


from jaxpick.data.scene import Scene
from jaxpick.graphs import budget_for, scenes_to_graphs
from jaxpick.train._checkpoint import restore_params


def evaluate_checkpoint(checkpoint: str | os.PathLike, scenes: Sequence[Scene], *,
                        n_shuffles: int = 20, baselines: bool = True) -> dict:
  """Evaluates a checkpoint and the heuristics on ``scenes``.

  Returns:
    ``{"gat": {first_pick_accuracy, precision, recall, diagonal, kendall_tau, ...},
    "baselines": {...}, "n_scenes", "checkpoint"}``; the top level also repeats the GAT's
    ``first_pick_accuracy``, ``precision``, ``recall``, ``diagonal``, ``kendall_tau``. In
    memory only (not JSON): ``"ranks"`` and the ``"scenes"`` they rank, for
    :func:`jaxpick.reports.train.write_evaluation`.
  """
  from jaxpick.train._evaluate import baseline_metrics, ranks_from_scores, scheduler_metrics
  from jaxpick.train._loop import ensemble_scores, evaluate, member_dirs
  members = member_dirs(checkpoint)
  if members:   # an ensemble work dir (train_ensemble): mean score of its members
    restored = [restore_params(m) for m in members]
    config = restored[0][0]
  else:
    config, params = restore_params(checkpoint)
  scenes = [s for s in scenes if s.has_order]
  if not scenes:
    raise ValueError("evaluate_checkpoint: no scene with a human order to evaluate against")
  graphs, scenes = scenes_to_graphs(scenes, config.graph_config(), seed=config.split_seed + 2,
                                    return_scenes=True)
  budget = budget_for(graphs, config.batch_size, slack=config.budget_slack)
  if members:
    ranks = ranks_from_scores(ensemble_scores([p for _, p in restored], graphs, budget, config),
                              scenes)
    m = scheduler_metrics(ranks, scenes)
    m["n_models"] = len(members)
  else:
    m = evaluate(params, graphs, scenes, budget, config)
    ranks = m.pop("ranks")
  out = {k: m[k] for k in ("first_pick_accuracy", "precision", "recall", "diagonal",
                           "kendall_tau")}
  out.update(gat=m, n_scenes=len(scenes), checkpoint=os.fspath(checkpoint))
  if baselines:
    out["baselines"] = baseline_metrics(scenes, n_shuffles=n_shuffles, seed=0)
  out["ranks"], out["scenes"] = ranks, scenes
  return out


def format_report(report: dict) -> str:
  """A text table of a :func:`jaxpick.train.train_and_evaluate` report (GAT vs heuristics)."""
  g, b = report["gat"], report.get("baselines", {})
  head = report.get("config", {}).get("head", "?")
  if "n_models" in report:
    rows = [(f"GAT ({head}) x{report['n_models']}", g),
            ("  members, mean", report["members_mean"])]
  else:
    rows = [(f"GAT ({head})", g)]
  rows += [(k, b[k]) for k in ("min_max", "easiness", "random_shuffled") if k in b]
  lines = [f"validation split ({report['n_val']} scenes); model chosen on a "
           f"{report['n_holdout']}-scene holdout of train; best epoch {report['best_epoch']}, "
           f"{report['train_seconds']:.0f} s",
           f"{'method':<22}{'first-pick':>11}{'precision':>10}{'recall':>8}{'diagonal':>10}"
           f"{'Kendall tau':>13}"]
  for name, m in rows:
    lines.append(f"{name:<22}{m['first_pick_accuracy']:>11.3f}{m['precision']:>10.3f}"
                 f"{m['recall']:>8.3f}{m['diagonal']:>10.3f}{m['kendall_tau']:>13.3f}")
  return "\n".join(lines)


def seed_sweep(config, workdir: str | os.PathLike, seeds, *, group: int = 5,
               pick_one: bool = True, train_scenes=None, val_scenes=None) -> dict:
  """Single models for many seeds, their mean/sd, and ensembles of consecutive groups.

  Trains ``train_and_evaluate(config.replace(seed=s), workdir/seed_s)`` for every seed (resumable),
  then on the val split: every model's metrics (and with ``pick_one`` its Pick-One metrics),
  mean / sd / min / max over seeds, and the ensembles (mean score) of seeds
  ``seeds[0:group]``, ``seeds[group:2*group]``, ... with their mean / sd. Writes
  ``workdir/sweep.json``. This is how docs/gat.md's tables were produced.
  """
  import numpy as np
  from jaxpick.train._evaluate import ranks_from_scores, scheduler_metrics
  from jaxpick.train._loop import Data, ensemble_scores, evaluate, load_scenes, train_and_evaluate
  workdir = pathlib.Path(workdir)
  seeds = list(seeds)
  train = (load_scenes(config.train_instances, config.train_unripe, "train")
           if train_scenes is None else list(train_scenes))
  val = (load_scenes(config.val_instances, config.val_unripe, "val")
         if val_scenes is None else list(val_scenes))
  keys = ("first_pick_accuracy", "precision", "recall", "diagonal", "kendall_tau")
  rows, params, baselines = [], [], None
  for k, s in enumerate(seeds):
    cfg = config.replace(seed=s, plots=False, baselines=(k == 0), progress=False)
    r = train_and_evaluate(cfg, workdir / f"seed_{s}", train_scenes=train, val_scenes=val)
    baselines = baselines or r.get("baselines")
    params.append(r["params"])
    rows.append({"seed": s, "best_epoch": r["best_epoch"], **{q: r["gat"][q] for q in keys}})
  data = Data(config, train, val)
  if pick_one:
    for row, p in zip(rows, params):
      m = evaluate(p, data.val, data.val_scenes, data.budget, config.replace(decode="pick_one"))
      row["pick_one"] = {q: m[q] for q in keys}

  def stats(ms):
    out = {}
    for q in keys:
      v = np.array([m[q] for m in ms])
      out[q] = {"mean": float(v.mean()), "sd": float(v.std(ddof=1)) if len(v) > 1 else 0.0,
                "min": float(v.min()), "max": float(v.max())}
    return out

  ens = []
  for g in range(len(seeds) // group):
    idx = range(g * group, (g + 1) * group)
    sc = ensemble_scores([params[i] for i in idx], data.val, data.budget, config)
    m = scheduler_metrics(ranks_from_scores(sc, data.val_scenes), data.val_scenes)
    ens.append({"seeds": [seeds[i] for i in idx], **{q: m[q] for q in keys}})
  out = {"config": config.to_dict(), "seeds": seeds, "models": rows, "single": stats(rows),
         "pick_one": stats([r["pick_one"] for r in rows]) if pick_one else None,
         "ensembles": ens, "ensemble": stats(ens) if ens else None,
         "baselines": {k: {q: v for q, v in b.items() if q != "correspondence"}
                       for k, b in (baselines or {}).items()}}
  workdir.mkdir(parents=True, exist_ok=True)
  (workdir / "sweep.json").write_text(json.dumps(out, indent=1))
  return out
