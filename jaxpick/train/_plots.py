"""PNG plots of a run (matplotlib, Agg): curves, confusion matrix, correspondence heatmaps."""

from __future__ import annotations

import os
import pathlib
from collections.abc import Sequence

import numpy as np

from jaxpick.data.scene import OCCLUSION_NAMES, Scene


def _plt():
  import matplotlib
  matplotlib.use("Agg")
  import matplotlib.pyplot as plt
  return plt


def plot_curves(history: Sequence[dict], path: str | os.PathLike) -> None:
  """Loss (train, holdout) and holdout first-pick accuracy / Kendall tau against epoch."""
  plt = _plt()
  ep = [h["epoch"] for h in history]
  fig, ax = plt.subplots(1, 2, figsize=(10, 3.8))
  ax[0].plot(ep, [h["train_loss"] for h in history], label="train")
  ax[0].plot(ep, [h["holdout_loss"] for h in history], label="holdout")
  ax[0].set_xlabel("epoch")
  ax[0].set_ylabel("loss")
  ax[0].legend()
  ax[1].plot(ep, [h["holdout_first_pick_accuracy"] for h in history], label="first-pick acc.")
  ax[1].plot(ep, [h["holdout_kendall_tau"] for h in history], label="Kendall tau")
  ax[1].set_xlabel("epoch")
  ax[1].set_title("holdout (part of train, used for early stopping)")
  ax[1].legend()
  fig.tight_layout()
  fig.savefig(path, dpi=110)
  plt.close(fig)


def heatmap(m: np.ndarray, path: str | os.PathLike, *, title: str, xlabel: str, ylabel: str,
            yticks: Sequence[str] | None = None, max_labels: int = 10) -> None:
  """A count matrix as an annotated heatmap (first ``max_labels`` columns / rows)."""
  plt = _plt()
  m = np.asarray(m, float)[:max_labels, :max_labels]
  fig, ax = plt.subplots(figsize=(1.0 + 0.55 * m.shape[1], 1.0 + 0.5 * m.shape[0]))
  im = ax.imshow(m, cmap="viridis")
  for i in range(m.shape[0]):
    for j in range(m.shape[1]):
      ax.text(j, i, f"{m[i, j]:.0f}", ha="center", va="center",
              color="w" if m[i, j] < m.max() / 2 else "k", fontsize=7)
  ax.set_xticks(range(m.shape[1]), [str(j + 1) for j in range(m.shape[1])])
  ax.set_yticks(range(m.shape[0]),
                yticks[:m.shape[0]] if yticks else [str(i + 1) for i in range(m.shape[0])])
  ax.set_xlabel(xlabel)
  ax.set_ylabel(ylabel)
  ax.set_title(title, fontsize=9)
  fig.colorbar(im, ax=ax, fraction=0.046)
  fig.tight_layout()
  fig.savefig(path, dpi=110)
  plt.close(fig)


def correspondence(a: Sequence[np.ndarray], b: Sequence[np.ndarray]) -> np.ndarray:
  """c[i, j] = berries with rank i+1 in ``a`` and j+1 in ``b`` (over scenes)."""
  k = max(int(np.max(x)) for x in a)
  c = np.zeros((k, k), np.int64)
  for x, y in zip(a, b):
    x, y = np.asarray(x), np.asarray(y)
    sel = x > 0
    np.add.at(c, (x[sel] - 1, y[sel] - 1), 1)
  return c


def occlusion_by_order(ranks: Sequence[np.ndarray], scenes: Sequence[Scene]) -> np.ndarray:
  """(4, K) counts of ripe berries by occlusion category (rows) and predicted position."""
  k = max(int(np.max(r)) for r in ranks)
  c = np.zeros((4, k), np.int64)
  for r, sc in zip(ranks, scenes):
    sel = (np.asarray(r) > 0) & (sc.occlusion >= 0)
    np.add.at(c, (sc.occlusion[sel], np.asarray(r)[sel] - 1), 1)
  return c


def write_report_plots(out_dir: str | os.PathLike, *, scenes: Sequence[Scene],
                       gat_ranks: Sequence[np.ndarray], minmax_ranks: Sequence[np.ndarray],
                       easiness_ranks: Sequence[np.ndarray], split: str,
                       history: Sequence[dict] | None = None) -> list[str]:
  """All plots of a report; returns the file names written."""
  out = pathlib.Path(out_dir)
  out.mkdir(parents=True, exist_ok=True)
  files = []
  human = [np.where(sc.ripe, sc.order, 0) for sc in scenes]
  if history:
    plot_curves(history, out / "gat_curves.png")
    files.append("gat_curves.png")
  tp = fp = fn = tn = 0
  for r, h in zip(gat_ranks, human):
    sel = h > 0
    pf, hf = (np.asarray(r) == 1)[sel], (h == 1)[sel]
    tp += int(np.sum(pf & hf))
    fp += int(np.sum(pf & ~hf))
    fn += int(np.sum(~pf & hf))
    tn += int(np.sum(~pf & ~hf))
  heatmap(np.array([[tn, fp], [fn, tp]]), out / "gat_confusion_first.png",
          title=f"first-to-pick confusion, GAT ({split})", xlabel="predicted (2 = first)",
          ylabel="human", yticks=["not first", "first"])
  files.append("gat_confusion_first.png")
  for name, ref, lab in (("human", human, "human order"), ("minmax", minmax_ranks, "min-max"),
                         ("easiness", easiness_ranks, "easiness")):
    heatmap(correspondence(ref, gat_ranks), out / f"gat_vs_{name}.png",
            title=f"GAT order vs {lab} ({split})", xlabel="GAT position", ylabel=lab)
    files.append(f"gat_vs_{name}.png")
  heatmap(occlusion_by_order(gat_ranks, scenes), out / "gat_occlusion_by_order.png",
          title=f"occlusion by GAT-predicted position ({split})", xlabel="GAT position",
          ylabel="occlusion", yticks=list(OCCLUSION_NAMES))
  files.append("gat_occlusion_by_order.png")
  return files
