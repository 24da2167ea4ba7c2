"""The heuristic report: min-max, easiness and a random order against the human order.

The main job calls :func:`heuristic_report` on the real validation split. Each method is run
``n_shuffles`` times with random tie-breaks (``key`` = ``fold_in(seed, shuffle)``, one key
per scene) and the metrics are averaged ("mean over shufflings", with their standard
deviation); min-max and easiness are also reported once with the deterministic geometric
tie-break. Nothing depends on the order berries are listed in.
"""

from __future__ import annotations

import json
import os
import pathlib

import numpy as np

from jaxpick.schedule import HEURISTIC_METHODS, heuristic_ranks, order_metrics
from jaxpick.reports._plots import correspondence_heatmap

METHODS = HEURISTIC_METHODS
TITLES = {"min_max": "min-max", "easiness": "easiness",
          "easiness_source": "easiness (the source's, unclipped)", "random": "random order"}


def _summary(ms) -> dict:
  out = {}
  for name in ("first_pick_accuracy", "diagonal_fraction", "kendall_tau"):
    v = np.array([getattr(m, name) for m in ms])
    out[name] = float(v.mean())
    out[name + "_sd"] = float(v.std(ddof=1)) if len(v) > 1 else 0.0
  c = np.mean([m.correspondence for m in ms], axis=0)
  out["correspondence_mean"] = c.round(4).tolist()
  out["n_shuffles"] = len(ms)
  out["n_scenes"] = ms[0].n_scenes
  out["n_berries"] = ms[0].n_berries
  return out


def heuristic_report(scenes, out_dir, *, n_shuffles: int = 100, seed: int = 0,
                     split_name: str = "val", plots: bool = True) -> dict:
  """Runs min-max, easiness and a random order against the human order; writes the report.

  Writes ``out_dir/heuristics.json`` (the returned dict) and, with ``plots``,
  ``out_dir/correspondence_<method>.png`` heatmaps (mean count of berries with human label i
  and predicted label j over the shufflings; matplotlib Agg).

  Args:
    scenes: labelled scenes (every ripe berry has an order label).
    out_dir: folder to write to (created).
    n_shuffles: random tie-breaks to average over (>= 2).
    seed: root seed.
    split_name: a label for the report.
    plots: write the PNG heatmaps.

  Returns:
    ``{"split", "n_scenes", "n_berries", "n_shuffles", "seed", "methods": {method:
    {"first_pick_accuracy", "..._sd", "diagonal_fraction", "kendall_tau", ...,
    "correspondence_mean"}}, "geometric_tie_break": {method: {...}}, "files": [...]}``.

  Raises:
    ValueError: unlabelled scenes or ``n_shuffles < 2``.
  """
  scenes = list(scenes)
  if n_shuffles < 2:
    raise ValueError(f"n_shuffles must be at least 2, got {n_shuffles}")
  bad = [s.file_name for s in scenes if not s.has_order]
  if bad:
    raise ValueError(f"{len(bad)} scenes have no human order (e.g. {bad[:3]})")
  human = [s.order for s in scenes]
  out_dir = pathlib.Path(out_dir)
  out_dir.mkdir(parents=True, exist_ok=True)
  report = {"split": split_name, "n_scenes": len(scenes),
            "n_berries": int(sum(s.n_ripe for s in scenes)), "n_shuffles": n_shuffles,
            "seed": seed, "methods": {}, "geometric_tie_break": {}, "files": []}
  for method in METHODS:
    runs = heuristic_ranks(scenes, method, n_shuffles=n_shuffles, seed=seed)
    report["methods"][method] = _summary([order_metrics(r, human) for r in runs])
    if method != "random":
      m = order_metrics(heuristic_ranks(scenes, method), human)
      report["geometric_tie_break"][method] = m.to_dict()
  if plots:
    for method in METHODS:
      f = out_dir / f"correspondence_{method}.png"
      plot_correspondence(np.array(report["methods"][method]["correspondence_mean"]), f,
                          title=f"{TITLES[method]} vs human ({split_name}, mean over "
                                f"{n_shuffles} tie-breaks)")
      report["files"].append(os.fspath(f))
  path = out_dir / "heuristics.json"
  report["files"].append(os.fspath(path))
  with open(path, "w", encoding="utf-8") as fh:
    json.dump(report, fh, indent=1)
  return report


def default_report(out_dir="runs/heuristics", *, n_shuffles: int = 100, seed: int = 0,
                   synthetic_scenes: int = 120, log=print) -> dict:
  """The main job's report: the bundled real val split, or synthetic scenes when it is absent.

  Loads ``instances_val.json`` + ``unripe.json`` with :func:`jaxpick.data.load_real`, runs
  :func:`heuristic_report` into ``out_dir`` and logs :func:`format_report`. When the real
  data cannot be found, says so (through ``log``) and uses ``synthetic_scenes`` synthetic
  scenes (seed ``seed``) instead; the returned dict's ``"split"`` is then ``"synthetic"``.
  """
  from jaxpick import data
  from jaxpick._paths import DataNotFoundError

  try:
    inst, unripe = data.real_data_paths("val")
    scenes, name = data.load_coco(inst, unripe), "val"
  except DataNotFoundError as e:
    log(f"NOTE: the real data set is absent ({e}).\nFalling back to {synthetic_scenes} "
        "SYNTHETIC scenes: the figures below are not the real validation figures.")
    scenes, name = data.synthetic.generate_scenes(synthetic_scenes, seed=seed), "synthetic"
  rep = heuristic_report(scenes, out_dir, n_shuffles=n_shuffles, seed=seed, split_name=name)
  log(format_report(rep))
  return rep


def plot_correspondence(c: np.ndarray, path, *, title: str = "", max_labels: int = 10) -> None:
  """Heatmap of a correspondence matrix (rows: human label, columns: predicted label).

  Labels above ``max_labels`` are folded into the last row / column (few scenes are that big).
  """
  correspondence_heatmap(c, path, title=title, xlabel="predicted position",
                         ylabel="human position", max_labels=max_labels)


def format_report(report: dict) -> str:
  """A readable table of a :func:`heuristic_report` result."""
  lines = [f"Heuristic schedulers vs the human order: {report['split']} split, "
           f"{report['n_scenes']} scenes, {report['n_berries']} ripe berries",
           f"(random tie-breaks: mean +- sd over {report['n_shuffles']} shufflings, "
           f"seed {report['seed']})", "",
           f"{'method':<24}{'first pick':>14}{'diagonal':>14}{'Kendall tau':>14}"]
  for method in METHODS:
    m = report["methods"][method]
    lines.append(f"{TITLES[method]:<24}"
                 + "".join(f"{m[k]:>8.3f} +-{m[k + '_sd']:.3f}"
                           for k in ("first_pick_accuracy", "diagonal_fraction", "kendall_tau")))
  for method, m in report["geometric_tie_break"].items():
    lines.append(f"{TITLES[method] + ' (geometric tie)':<24}"
                 + "".join(f"{m[k]:>8.3f}      "
                           for k in ("first_pick_accuracy", "diagonal_fraction", "kendall_tau")))
  return "\n".join(lines)
