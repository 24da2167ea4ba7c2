"""Figures, tables and the JSON report of the d-PMP leave-one-cluster-out evaluation
(:func:`jaxpick.dpmp.image_eval.evaluate_loco`)."""

from __future__ import annotations

import json
import pathlib

import numpy as np

from jaxpick.reports import _plots

LABELS = {"image": "d-PMP (image)", "image_per_dof": "d-PMP per-DoF", "goal_mlp": "3-D-goal MLP",
          "nearest": "nearest demo ProMP"}
COLOURS = {"image": "tab:red", "image_per_dof": "tab:orange", "goal_mlp": "tab:blue",
           "nearest": "tab:gray"}


def plot_loco(result: dict, summary: dict, path) -> pathlib.Path:
  """Validation curves of the image model per fold, and per-cluster held-out KL and RMSE
  (mean +- SE over the cluster's targets) of every method."""
  from jaxpick.dpmp.image_eval import METHODS
  plt = _plots.plt()
  rows = result["rows"]
  clusters = sorted({r["cluster"] for r in rows})
  fig, axes = plt.subplots(1, 3, figsize=(15, 4))
  for f in result["folds"]:
    h = np.array(f["histories"]["image"], np.float64)
    if len(h):
      axes[0].plot(h[:, 0], h[:, 2], label=f"without cluster {f['cluster']}")
  axes[0].set_xlabel("step")
  axes[0].set_ylabel("validation KL per phase (training clusters)")
  axes[0].set_yscale("log")
  axes[0].legend(fontsize=7)
  width = 0.8 / len(METHODS)
  for ax, m, lab in ((axes[1], "kl", "held-out trajectory KL (sum over 25 phases)"),
                     (axes[2], "rmse", "RMSE of the mean to the demos (rad)")):
    for j, name in enumerate(METHODS):
      mu, se = [], []
      for c in clusters:
        v = np.array([r[f"{name}_{m}"] for r in rows if r["cluster"] == c])
        mu.append(v.mean())
        se.append(v.std(ddof=1) / np.sqrt(len(v)) if len(v) > 1 else 0.0)
      ax.bar(np.arange(len(clusters)) + (j - 1.5) * width, mu, width, yerr=se, capsize=2,
             color=COLOURS[name], label=LABELS[name])
    ax.set_xticks(np.arange(len(clusters)), [f"held out {c}" for c in clusters])
    ax.set_ylabel(lab + ", mean +- SE")
    if m == "kl":
      ax.set_yscale("log")
    ax.legend(fontsize=7)
  return pathlib.Path(_plots.save(fig, path, dpi=70))


def plot_fan(figure: dict, path) -> pathlib.Path:
  """The render with the target box and the tcp paths of sampled trajectories (image model
  and nearest demo ProMP) and of the target's demonstrations, projected into the view."""
  plt = _plots.plt()
  from matplotlib.patches import Rectangle
  img = figure["image"]
  h, w = img.shape[:2]
  fig, axes = plt.subplots(1, 2, figsize=(10, 3.2))
  for ax, name in zip(axes, ("image", "nearest")):
    ax.imshow(img)
    for d in figure["demos"]:
      ax.plot(d[:, 0], d[:, 1], color="white", lw=0.8, alpha=0.7)
    for s in figure["fans"][name]:
      ax.plot(s[:, 0], s[:, 1], color="yellow" if name == "image" else "cyan", lw=0.6,
              alpha=0.8)
    x, y, bw, bh = figure["box"]
    ax.add_patch(Rectangle((x, y), bw, bh, fill=False, edgecolor="lime", lw=1.2))
    ax.set_xlim(0, w)
    ax.set_ylim(h, 0)
    ax.set_title(f"{LABELS[name]}: 16 samples (tcp); white: demos", fontsize=8)
    ax.axis("off")
  fig.suptitle(f"held-out cluster {figure['cluster']}, berry {figure['target']}, view "
               f"{figure['view']} (box: green)", fontsize=9)
  return pathlib.Path(_plots.save(fig, path, dpi=80))


def format_table(summary: dict) -> str:
  """Mean +- SE over held-out targets of every method and metric, and the per-cluster wins."""
  from jaxpick.dpmp.image_eval import METHODS, METRICS
  units = {"kl": ("KL", 1.0, ".1f"), "rmse": ("RMSE mrad", 1e3, ".1f"),
           "end_error": ("end mm", 1e3, ".1f"), "valid_uncond": ("valid uncond", 1.0, ".3f"),
           "valid_cond": ("valid cond", 1.0, ".3f")}
  ov = summary["overall"]
  lines = [f"{'method':<20}" + "".join(f"{units[m][0]:>22}" for m in METRICS)]
  for name in METHODS:
    cells = []
    for m in METRICS:
      s = ov.get(f"{name}_{m}")
      if s is None:
        cells.append(f"{'-':>22}")
      else:
        _, k, fmt = units[m]
        cells.append(f"{format(s['mean'] * k, fmt) + ' +- ' + format(s['se'] * k, fmt):>22}")
    lines.append(f"{LABELS[name]:<20}" + "".join(cells))
  for k, v in summary["wins"].items():
    lines.append(f"{k}: {v['count']} of {v['of']} clusters {v['clusters']}")
  return "\n".join(lines)


def write_report(path, report: dict) -> pathlib.Path:
  """Writes the report (NumPy arrays dropped, numbers as plain floats) as JSON."""
  def clean(x):
    if isinstance(x, dict):
      return {str(k): clean(v) for k, v in x.items() if not isinstance(v, np.ndarray)}
    if isinstance(x, (list, tuple)):
      return [clean(v) for v in x]
    if isinstance(x, np.generic):
      return x.item()
    return x
  path = pathlib.Path(path)
  path.parent.mkdir(parents=True, exist_ok=True)
  path.write_text(json.dumps(clean(report), indent=1))
  return path


def markdown_tables(summary: dict) -> str:
  """Markdown: mean +- SE over held-out targets per method, and the per-cluster means of KL
  and RMSE (the best per cluster in bold)."""
  from jaxpick.dpmp.image_eval import METHODS
  ov = summary["overall"]
  head = ("| method | held-out KL (sum, 25 phases) | RMSE to the demos (mrad) | end-point error "
          "(mm) | valid samples, unconditioned | valid samples, goal-conditioned |")
  out = [head, "|---|---|---|---|---|---|"]
  scale = {"kl": (1.0, ".1f"), "rmse": (1e3, ".1f"), "end_error": (1e3, ".1f"),
           "valid_uncond": (1.0, ".3f"), "valid_cond": (1.0, ".3f")}
  for name in METHODS:
    cells = []
    for m, (k, fmt) in scale.items():
      s = ov.get(f"{name}_{m}")
      cells.append("-" if s is None else
                   f"{format(s['mean'] * k, fmt)} +- {format(s['se'] * k, fmt)}")
    out.append(f"| {LABELS[name]} | " + " | ".join(cells) + " |")
  pc = summary["per_cluster"]
  out += ["", "| held-out cluster | KL: " + " / ".join(LABELS[n] for n in METHODS)
          + " | RMSE (mrad): " + " / ".join(LABELS[n] for n in METHODS) + " |",
          "|---|---|---|"]
  for c in sorted(pc, key=int):
    row = pc[c]
    cells = []
    for m, k in (("kl", 1.0), ("rmse", 1e3)):
      vals = [row[f"{n}_{m}"] * k for n in METHODS]
      best = int(np.argmin(vals))
      cells.append(" / ".join(f"**{v:.1f}**" if i == best else f"{v:.1f}"
                              for i, v in enumerate(vals)))
    out.append(f"| {c} | " + " | ".join(cells) + " |")
  return "\n".join(out)
