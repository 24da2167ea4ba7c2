"""Order metrics: correspondence matrix, diagonal fraction, first-pick accuracy, Kendall tau.

Orders are passed as *rank arrays*, one per scene (the convention of ``Scene.order``): a 1-D
int array over the scene's berries with 1 = first pick, 2 = second, ..., and 0 for berries that
are not ranked (unripe ones, padding). Convert index orders with
:func:`jaxpick.schedule.order_to_ranks`. A padded ``(S, N)`` rank array works as well (a
sequence of rows), as does the output of ``jax.vmap(min_max_ranks)``.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

import numpy as np
import scipy.stats

from jaxpick.types import ArrayLike


@dataclasses.dataclass(frozen=True)
class OrderMetrics:
  """Agreement of predicted orders with reference (human) orders over many scenes.

  Attributes:
    correspondence: ``(K, K)`` int64, ``c[i, j]`` = number of berries with reference label
      ``i + 1`` and predicted label ``j + 1``; ``K`` the largest label.
    diagonal_fraction: ``trace(c) / sum(c)``: the fraction of berries given the same position.
    first_pick_accuracy: fraction of scenes whose predicted first berry is the reference first.
    kendall_tau: mean over scenes of Kendall's tau-b between the two rank arrays
      (:func:`kendall_tau`, equal to ``scipy.stats.kendalltau``; scenes with fewer than two ranked
      berries are left out).
    kendall_tau_per_scene: ``(S,)`` float64, NaN where undefined.
    n_scenes, n_berries: counts.
  """
  correspondence: np.ndarray
  diagonal_fraction: float
  first_pick_accuracy: float
  kendall_tau: float
  kendall_tau_per_scene: np.ndarray
  n_scenes: int
  n_berries: int

  def to_dict(self, *, per_scene: bool = False) -> dict:
    """JSON-ready dict (lists and floats)."""
    out = {
        "first_pick_accuracy": self.first_pick_accuracy,
        "diagonal_fraction": self.diagonal_fraction,
        "kendall_tau": self.kendall_tau,
        "n_scenes": self.n_scenes,
        "n_berries": self.n_berries,
        "correspondence": self.correspondence.tolist(),
    }
    if per_scene:
      out["kendall_tau_per_scene"] = [None if np.isnan(t) else float(t)
                                      for t in self.kendall_tau_per_scene]
    return out


def kendall_tau(a: np.ndarray, b: np.ndarray) -> float:
  """Kendall's tau between two rankings without ties (permutations of 1..m).

  ``(concordant - discordant) / (m (m - 1) / 2)``; without ties tau-a, tau-b and
  ``scipy.stats.kendalltau`` coincide (tested), and this closed form is about 50x faster than
  the scipy call on these small rankings, which matters for reports over many shufflings.
  Falls back to ``scipy.stats.kendalltau`` (tau-b) when there are ties.
  """
  a = np.asarray(a)
  b = np.asarray(b)
  m = len(a)
  if len(np.unique(a)) < m or len(np.unique(b)) < m:
    return float(scipy.stats.kendalltau(a, b).statistic)
  sa = np.sign(a[:, None] - a[None, :])
  sb = np.sign(b[:, None] - b[None, :])
  return float((sa * sb).sum() / (m * (m - 1)))


def _check_ranks(r: np.ndarray, what: str, s: int) -> None:
  if r.ndim != 1:
    raise ValueError(f"{what} ranks of scene {s} must be 1-D, got shape {r.shape}")
  pos = np.sort(r[r > 0])
  if np.any(r < 0) or not np.array_equal(pos, np.arange(1, len(pos) + 1)):
    raise ValueError(f"{what} ranks of scene {s} are not a permutation of 1..m "
                     f"(0 = unranked): {r.tolist()}")


def order_metrics(pred_ranks: Sequence[ArrayLike], human_ranks: Sequence[ArrayLike],
                  *, n_labels: int | None = None) -> OrderMetrics:
  """Compares predicted orders with human orders, scene by scene.

  Args:
    pred_ranks: per scene, ``(n_s,)`` int ranks (1 = first, 0 = unranked).
    human_ranks: per scene, ``(n_s,)`` int ranks over the same berries (the same entries
      nonzero), e.g. ``scene.order``.
    n_labels: size ``K`` of the correspondence matrix (default: the largest label seen).

  Returns:
    :class:`OrderMetrics`.

  Raises:
    ValueError: different numbers of scenes, shapes, rank sets that are not permutations of
      1..m, or predicted and human ranks on different berries.

  Example:
    >>> m = order_metrics([[1, 2, 0]], [[2, 1, 0]])
    >>> m.first_pick_accuracy, m.diagonal_fraction, m.kendall_tau
    (0.0, 0.0, -1.0)
  """
  if len(pred_ranks) != len(human_ranks):
    raise ValueError(f"{len(pred_ranks)} predicted orders but {len(human_ranks)} human orders")
  pairs = []
  k_max = 0
  for s, (p, h) in enumerate(zip(pred_ranks, human_ranks)):
    p = np.asarray(p).astype(np.int64)
    h = np.asarray(h).astype(np.int64)
    if p.shape != h.shape:
      raise ValueError(f"scene {s}: predicted ranks {p.shape} and human ranks {h.shape} differ")
    _check_ranks(p, "predicted", s)
    _check_ranks(h, "human", s)
    if not np.array_equal(p > 0, h > 0):
      raise ValueError(f"scene {s}: predicted and human orders rank different berries: "
                       f"{p.tolist()} vs {h.tolist()}")
    if np.any(h > 0):
      pairs.append((p[h > 0], h[h > 0]))
      k_max = max(k_max, int(h.max()))
  k = k_max if n_labels is None else int(n_labels)
  if k < k_max:
    raise ValueError(f"n_labels={k} is smaller than the largest label {k_max}")
  c = np.zeros((k, k), np.int64)
  first = []
  taus = []
  for p, h in pairs:
    np.add.at(c, (h - 1, p - 1), 1)
    first.append(bool(h[p == 1][0] == 1))
    if len(p) >= 2:
      taus.append(kendall_tau(p, h))
    else:
      taus.append(float("nan"))
  taus = np.asarray(taus, np.float64)
  total = int(c.sum())
  finite = taus[~np.isnan(taus)]
  return OrderMetrics(
      correspondence=c,
      diagonal_fraction=float(np.trace(c) / total) if total else float("nan"),
      first_pick_accuracy=float(np.mean(first)) if first else float("nan"),
      kendall_tau=float(finite.mean()) if len(finite) else float("nan"),
      kendall_tau_per_scene=taus,
      n_scenes=len(pairs),
      n_berries=total)


def order_metrics_padded(pred_ranks, human_ranks):
  """Per-scene first pick, position matches and Kendall tau on padded ranks, in ``jax.numpy``.

  A jit-able / vmappable companion of :func:`order_metrics` for evaluation inside training
  loops. Both inputs are ``(N,)`` int rank arrays of one scene (0 = unranked / padding) that
  rank the same berries, each a permutation of 1..m (not checked here).

  Returns:
    ``(first_pick, n_same, n_ranked, tau)``: ``first_pick`` 1.0 if the predicted first berry
    is the human's first; ``n_same`` berries with the same position; ``n_ranked`` = m;
    ``tau`` Kendall's tau (0 when m < 2). Aggregate over scenes as
    ``mean(first_pick)``, ``sum(n_same) / sum(n_ranked)`` and the mean of ``tau`` over scenes
    with ``n_ranked >= 2`` to get the :func:`order_metrics` figures.
  """
  import jax.numpy as jnp

  p = jnp.asarray(pred_ranks)
  h = jnp.asarray(human_ranks)
  ranked = h > 0
  first = jnp.any((p == 1) & (h == 1)).astype(jnp.float32)
  n_same = jnp.sum(ranked & (p == h))
  m = jnp.sum(ranked)
  pair = ranked[:, None] & ranked[None, :]
  sp = jnp.sign(p[:, None] - p[None, :])
  sh = jnp.sign(h[:, None] - h[None, :])
  conc = jnp.sum(jnp.where(pair, sp * sh, 0))
  denom = m * (m - 1)
  tau = jnp.where(denom > 0, conc / jnp.maximum(denom, 1), 0.0)
  return first, n_same, m, tau
