"""The heuristic report: min-max, easiness and a random order against the human order.

The main job calls :func:`heuristic_report` on the real validation split. Each method is run
``n_shuffles`` times with random tie-breaks (``key`` = ``fold_in(seed, shuffle)``, one key
per scene) and the metrics are averaged ("mean over shufflings", with their standard
deviation); min-max and easiness are also reported once with the deterministic geometric
tie-break. Nothing depends on the order berries are listed in.
"""

from __future__ import annotations

import functools
import json
import os
import pathlib

import jax
import numpy as np

from jaxpick.data.batch import pad_scenes, unpad_ranks
from jaxpick.schedule.heuristics import easiness_ranks, min_max_ranks, random_ranks
from jaxpick.schedule.metrics import order_metrics

METHODS = ("min_max", "easiness", "random")
TITLES = {"min_max": "min-max", "easiness": "easiness", "random": "random order"}


def _rank_fn(method: str):
  if method == "min_max":
    return lambda b, r, o, m, d, k: min_max_ranks(b, r, o, m, key=k)
  if method == "easiness":
    return lambda b, r, o, m, d, k: easiness_ranks(b, r, o, m, diag=d, key=k)
  return lambda b, r, o, m, d, k: random_ranks(b, r, m, key=k)


@functools.lru_cache(maxsize=None)
def _batched(method: str, keyed: bool):
  """``jit(vmap(ranks))`` over scenes; cached so that repeated reports compile once per shape."""
  fn = _rank_fn(method)
  if not keyed:
    return jax.jit(jax.vmap(lambda b, r, o, m, d: fn(b, r, o, m, d, None)))
  return jax.jit(jax.vmap(fn))


_SCENE_MULTIPLE = 64  # batches are padded to multiples of 64 scenes and 16 berries, so that
_BERRY_MULTIPLE = 16  # reports on different scene sets share compiled code


def heuristic_ranks(scenes, method: str, *, n_shuffles: int = 0, seed: int = 0):
  """Ranks of every scene under one method.

  Args:
    scenes: list of :class:`jaxpick.data.Scene`.
    method: ``"min_max"``, ``"easiness"`` or ``"random"``.
    n_shuffles: 0 for the geometric tie-break (not allowed for ``"random"``), else the
      number of random tie-breaks. Shuffle ``i`` gives scene ``s`` the key
      ``split(fold_in(key(seed), i), len(scenes))[s]``.
    seed: root seed of the tie-break keys.

  Returns:
    ``n_shuffles == 0``: a list of per-scene ``(n_s,)`` rank arrays; else a list (one per
    shuffle) of such lists.
  """
  if method not in METHODS:
    raise ValueError(f"method must be one of {METHODS}, got {method!r}")
  scenes = list(scenes)
  n = len(scenes)
  p = pad_scenes(scenes, multiple=_BERRY_MULTIPLE)
  s_pad = max(_SCENE_MULTIPLE, -(-n // _SCENE_MULTIPLE) * _SCENE_MULTIPLE)
  args = tuple(np.concatenate([a, np.zeros((s_pad - n,) + a.shape[1:], a.dtype)])
               for a in (p.boxes, p.ripe, p.occlusion, p.mask, p.diag))
  if n_shuffles == 0:
    if method == "random":
      raise ValueError("the random order needs n_shuffles >= 1")
    return unpad_ranks(np.asarray(_batched(method, False)(*args))[:n], scenes)
  root = jax.random.key(seed)
  fn = _batched(method, True)
  filler = jax.random.split(jax.random.key(0), s_pad - n)  # keys of the padding scenes
  out = []
  for i in range(n_shuffles):
    keys = jax.random.split(jax.random.fold_in(root, i), n)
    ranks = np.asarray(fn(*args, jax.numpy.concatenate([keys, filler])))[:n]
    out.append(unpad_ranks(ranks, scenes))
  return out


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
  from jaxpick._paths import DataNotFoundError
  from jaxpick import data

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
  import matplotlib
  matplotlib.use("Agg")
  import matplotlib.pyplot as plt

  c = np.asarray(c, np.float64)
  k = min(max_labels, c.shape[0])
  folded_any = c.shape[0] > k
  if folded_any:
    folded = c[:k, :k].copy()
    folded[k - 1, :] += c[k:, :k].sum(0)
    folded[:, k - 1] += c[:k, k:].sum(1)
    folded[k - 1, k - 1] += c[k:, k:].sum()
    c = folded
  fig, ax = plt.subplots(figsize=(5.2, 4.4), dpi=110)
  im = ax.imshow(c, cmap="viridis", origin="upper")
  fig.colorbar(im, ax=ax, label="berries")
  ticks = [str(i + 1) for i in range(k)]
  if folded_any:
    ticks[-1] = f"{k}+"
  ax.set_xticks(range(k), ticks)
  ax.set_yticks(range(k), ticks)
  ax.set_xlabel("predicted position")
  ax.set_ylabel("human position")
  for i in range(k):
    for j in range(k):
      if c[i, j] >= 0.5:
        ax.text(j, i, f"{c[i, j]:.0f}", ha="center", va="center", fontsize=7,
                color="black" if c[i, j] > 0.6 * c.max() else "white")
  ax.set_title(title, fontsize=8)
  fig.tight_layout()
  fig.savefig(path)
  plt.close(fig)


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
