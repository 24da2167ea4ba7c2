"""What every report's plots share: the Agg backend and one count-matrix heatmap."""

from __future__ import annotations

import os
from collections.abc import Sequence

import numpy as np


def plt():
  """``matplotlib.pyplot`` on the Agg backend (no display needed)."""
  import matplotlib
  matplotlib.use("Agg")
  import matplotlib.pyplot as pyplot
  return pyplot


def save(fig, path, *, dpi: int = 80) -> str:
  """Lays out, writes (parent folders created) and closes a figure; returns the path."""
  import pathlib
  path = pathlib.Path(path)
  path.parent.mkdir(parents=True, exist_ok=True)
  fig.tight_layout()
  fig.savefig(path, dpi=dpi)
  plt().close(fig)
  return str(path)


def fold_labels(c: np.ndarray, max_labels: int) -> tuple[np.ndarray, bool]:
  """Folds rows / columns ``>= max_labels`` of a count matrix into the last kept one.

  The one rule for large label counts: a 300-berry scene adds its positions 10..300 to the
  last row / column ("10+"), so no count is dropped (the total is unchanged).

  Returns:
    ``(folded matrix, whether anything was folded)``.
  """
  c = np.asarray(c, np.float64)
  kr, kc = min(max_labels, c.shape[0]), min(max_labels, c.shape[1])
  if (kr, kc) == c.shape:
    return c, False
  out = c[:kr, :kc].copy()
  out[kr - 1, :] += c[kr:, :kc].sum(0)
  out[:, kc - 1] += c[:kr, kc:].sum(1)
  out[kr - 1, kc - 1] += c[kr:, kc:].sum()
  return out, True


def correspondence_heatmap(c: np.ndarray, path: str | os.PathLike, *, title: str, xlabel: str,
                           ylabel: str, yticks: Sequence[str] | None = None,
                           max_labels: int = 10) -> None:
  """A count matrix (rows: reference label, columns: predicted label) as an annotated heatmap.

  Labels above ``max_labels`` are folded into the last row / column (:func:`fold_labels`),
  whose tick then reads ``"K+"``. ``yticks`` names the rows instead (e.g. occlusion classes).
  """
  p = plt()
  c, folded = fold_labels(c, max_labels)
  fig, ax = p.subplots(figsize=(1.6 + 0.45 * c.shape[1], 1.2 + 0.42 * c.shape[0]), dpi=110)
  im = ax.imshow(c, cmap="viridis", origin="upper")
  fig.colorbar(im, ax=ax, fraction=0.046, label="berries")
  xt = [str(j + 1) for j in range(c.shape[1])]
  yt = list(yticks[:c.shape[0]]) if yticks else [str(i + 1) for i in range(c.shape[0])]
  if folded:
    if c.shape[1] == max_labels:
      xt[-1] = f"{max_labels}+"
    if not yticks and c.shape[0] == max_labels:
      yt[-1] = f"{max_labels}+"
  ax.set_xticks(range(c.shape[1]), xt)
  ax.set_yticks(range(c.shape[0]), yt)
  ax.set_xlabel(xlabel)
  ax.set_ylabel(ylabel)
  top = c.max() if c.size else 0.0
  for i in range(c.shape[0]):
    for j in range(c.shape[1]):
      if c[i, j] >= 0.5:
        ax.text(j, i, f"{c[i, j]:.0f}", ha="center", va="center", fontsize=7,
                color="black" if c[i, j] > 0.6 * top else "white")
  ax.set_title(title, fontsize=8)
  save(fig, path, dpi=110)
