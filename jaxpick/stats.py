"""Statistics of jaxpick's figures, written once: every report and protocol uses these.

A leaf module (NumPy and SciPy only), so that every layer may use it, from the scheduling
metrics (:mod:`jaxpick.schedule`) to the plant runs of :mod:`jaxpick.experiments`, which
re-exports these names.

- :func:`mean_se`: mean and standard error (NaNs dropped);
- :func:`mean_ci`: mean and the Student-t interval of the mean;
- :func:`paired_difference`: :func:`mean_ci` of ``a - b`` with a ``significant`` flag;
- :func:`paired_bootstrap`: a percentile interval of any statistic of paired samples
  (``scipy.stats.bootstrap`` with ``paired=True``);
- :func:`corrected_level`: the confidence level of one of several looks (Bonferroni);
- :func:`paired_t_test`: the two-sided p-value of a paired t-test (``scipy.stats.ttest_rel``);
- :func:`holm`: Holm's step-down adjustment of a family of p-values, and its decisions;
- :func:`summarize`: per-run means and paired differences against a baseline, over the
  plants every run shares (the benchmark's table).
"""

from __future__ import annotations

import warnings
from collections.abc import Callable, Sequence

import numpy as np

BENCHMARK_METRICS = ("yield", "ripe_damaged", "unripe_damaged", "lost", "attempts",
                     "sim_seconds", "wall_seconds")
"""Per-harvest outcomes of the physical benchmark (``yield`` = ripe berries picked
undamaged)."""


def mean_se(x) -> tuple[float, float]:
  """Mean and standard error (``std(ddof=1) / sqrt(n)``) of the finite-or-inf entries of ``x``
  (NaNs dropped). ``(nan, nan)`` for no entry; the SE is NaN for one."""
  x = np.asarray(x, np.float64).reshape(-1)
  x = x[~np.isnan(x)]
  if len(x) == 0:
    return float("nan"), float("nan")
  se = float(x.std(ddof=1) / np.sqrt(len(x))) if len(x) > 1 else float("nan")
  return float(x.mean()), se


def mean_ci(x, level: float = 0.95) -> dict:
  """Mean and the t-interval of the mean over the entries of ``x`` (n,).

  Returns:
    ``{"mean", "lo", "hi", "n"}``; ``lo``/``hi`` are NaN for fewer than two entries.

  Raises:
    ValueError: ``level`` outside (0, 1).
  """
  _check_level(level)
  from scipy import stats
  x = np.asarray(x, np.float64).reshape(-1)
  n = len(x)
  m = float(x.mean()) if n else float("nan")
  if n < 2:
    return {"mean": m, "lo": float("nan"), "hi": float("nan"), "n": n}
  h = float(stats.t.ppf(0.5 + level / 2, n - 1) * x.std(ddof=1) / np.sqrt(n))
  return {"mean": m, "lo": m - h, "hi": m + h, "n": n}


def paired_difference(a, b, level: float = 0.95) -> dict:
  """:func:`mean_ci` of the paired differences ``a - b`` (same items, same order), with
  ``significant``: the interval excludes 0.

  Raises:
    ValueError: ``a`` and ``b`` differ in length.
  """
  a, b = np.asarray(a, np.float64).reshape(-1), np.asarray(b, np.float64).reshape(-1)
  if a.shape != b.shape:
    raise ValueError(f"paired_difference: {len(a)} values against {len(b)}; pairs need equal "
                     "lengths")
  d = mean_ci(a - b, level)
  d["significant"] = bool(d["lo"] > 0 or d["hi"] < 0)
  return d


def paired_bootstrap(statistic: Callable, *samples, level: float = 0.95,
                     n_resamples: int = 10_000, seed: int = 0) -> tuple[float, float]:
  """Percentile interval of ``statistic(*samples)`` over paired resamples of the items.

  ``scipy.stats.bootstrap`` with ``paired=True`` and ``method="percentile"``: each resample
  draws item indices with replacement and applies them to every sample at once (one plant's
  values stay together). Resamples where the statistic is NaN (a ratio with a zero
  denominator, say) are dropped, as ``nanpercentile`` would.

  Args:
    statistic: ``(*samples, axis) -> value``, vectorised over ``axis`` (as scipy asks).
    samples: equal-length 1-D arrays, one value per item.
    level: confidence level; n_resamples: resamples; seed: the generator's seed.

  Returns:
    ``(lo, hi)``.
  """
  _check_level(level)
  from scipy import stats
  arrays = [np.asarray(s, np.float64).reshape(-1) for s in samples]
  if len({len(s) for s in arrays}) != 1:
    raise ValueError("paired_bootstrap: the samples differ in length")
  if len(arrays[0]) < 2:
    return float("nan"), float("nan")
  with warnings.catch_warnings():
    # SciPy warns when some resamples give NaN; they are dropped below, as documented.
    warnings.simplefilter("ignore", stats.DegenerateDataWarning)
    res = stats.bootstrap(arrays, statistic, paired=True, vectorized=True,
                          n_resamples=n_resamples, confidence_level=level,
                          method="percentile", random_state=np.random.default_rng(seed))
  dist = np.asarray(res.bootstrap_distribution, np.float64)
  tail = round(50 * (1 - level), 9)
  lo, hi = np.nanpercentile(dist, [tail, 100 - tail])
  return float(lo), float(hi)


def ratio_of_means(num, den, axis=-1):
  """``mean(num) / mean(den)`` along ``axis``, NaN where the denominator's mean is not > 0 (a
  :func:`paired_bootstrap` statistic: the fraction of a gap that a gain closes)."""
  n, d = np.mean(num, axis=axis), np.mean(den, axis=axis)
  return np.where(d > 0, n / np.where(d > 0, d, 1.0), np.nan)


def corrected_level(level: float, looks: int) -> float:
  """The per-look confidence level that keeps the family-wise level ``level`` over ``looks``
  looks at one hypothesis (Bonferroni: ``1 - (1 - level) / looks``; 0.9833 for the third look
  at 0.95)."""
  _check_level(level)
  if isinstance(looks, bool) or not isinstance(looks, int) or looks < 1:
    raise ValueError(f"corrected_level: looks must be an integer >= 1, got {looks!r}")
  return 1.0 - (1.0 - level) / looks


def paired_t_test(a, b) -> float:
  """Two-sided p-value of the paired t-test of ``a - b`` (``scipy.stats.ttest_rel``; same
  items, same order). Differences that are all zero carry no evidence: p = 1 (SciPy's NaN).

  Raises:
    ValueError: ``a`` and ``b`` differ in length, or hold fewer than two pairs.
  """
  from scipy import stats
  a, b = np.asarray(a, np.float64).reshape(-1), np.asarray(b, np.float64).reshape(-1)
  if a.shape != b.shape or len(a) < 2:
    raise ValueError(f"paired_t_test: {len(a)} values against {len(b)}; needs two or more "
                     "pairs of equal length")
  d = a - b
  if not np.any(d):
    return 1.0
  with warnings.catch_warnings():
    # Constant non-zero differences: SciPy warns of a precision loss and returns p = 0.
    warnings.simplefilter("ignore", RuntimeWarning)
    p = float(stats.ttest_rel(a, b).pvalue)
  return 0.0 if np.isnan(p) else p


def holm(pvalues, alpha: float = 0.05) -> dict:
  r"""Holm's step-down procedure over one family of ``m`` hypotheses.

  With the p-values sorted, :math:`p_{(1)} \le \dots \le p_{(m)}`, the adjusted p-values are

  .. math:: \tilde p_{(i)} = \max_{j \le i} \min\bigl(1, (m - j + 1)\, p_{(j)}\bigr),

  and hypothesis :math:`(i)` is rejected when :math:`\tilde p_{(i)} \le \alpha`: the
  procedure rejects :math:`(1), (2), \dots` while :math:`p_{(i)} \le \alpha / (m - i + 1)`
  and stops at the first that is not. It keeps the family-wise error rate at ``alpha`` under
  any dependence between the tests. Ties keep their input order (a stable sort), which does
  not change the adjusted values.

  Args:
    pvalues: (m,) p-values in [0, 1].
    alpha: the family-wise level.

  Returns:
    ``{"adjusted": (m,) list, "reject": (m,) list of bool, "alpha", "m"}``, in the input order.

  Raises:
    ValueError: an empty family, a p-value outside [0, 1] or NaN, or ``alpha`` outside (0, 1).

  Example:
    >>> h = holm([0.01, 0.04, 0.03, 0.005])
    >>> [round(v, 6) for v in h["adjusted"]], h["reject"]
    ([0.03, 0.06, 0.06, 0.02], [True, False, False, True])

  References:
    S. Holm, A simple sequentially rejective multiple test procedure, Scand. J. Statist. 6
    (1979) 65-70.
  """
  if not 0.0 < float(alpha) < 1.0:
    raise ValueError(f"holm: alpha must be in (0, 1), got {alpha!r}")
  p = np.asarray(pvalues, np.float64).reshape(-1)
  if p.size == 0 or np.isnan(p).any() or (p < 0).any() or (p > 1).any():
    raise ValueError(f"holm: p-values must be a non-empty list in [0, 1], got {p.tolist()}")
  m = len(p)
  idx = np.argsort(p, kind="stable")
  steps = np.minimum(1.0, (m - np.arange(m)) * p[idx])
  adj = np.empty(m)
  adj[idx] = np.maximum.accumulate(steps)
  return {"adjusted": [float(v) for v in adj],
          "reject": [bool(v <= alpha) for v in adj], "alpha": float(alpha), "m": m}


def summarize(per_plant: dict, baseline: str = "min_max",
              metrics: Sequence[str] = BENCHMARK_METRICS, level: float = 0.95) -> dict:
  """Means with CIs over plants and paired differences against ``baseline``.

  Args:
    per_plant: ``{run name ("<scheduler>/<mode>" or "oracle"): {plant: metrics dict}}``.
    baseline: the scheduler compared against, in the same mode (the oracle and other runs
      without a mode against its Pick-One run).
    metrics: the metrics summarised (each run's dicts must hold them).
    level: confidence level of every interval.

  Returns:
    ``{run: {"n": plants, metric: mean_ci, "diff_vs_<baseline>": {"baseline": run, metric:
    paired_difference}}}``, over the plants every run shares.
  """
  common = set.intersection(*(set(v) for v in per_plant.values())) if per_plant else set()
  plants = sorted(common)
  out = {}
  for run, per in per_plant.items():
    row = {"n": len(plants)}
    for m in metrics:
      row[m] = mean_ci([per[p][m] for p in plants], level)
    mode = run.split("/")[1] if "/" in run else "pick_one"
    base = f"{baseline}/{mode}"
    if base in per_plant and base != run:
      row[f"diff_vs_{baseline}"] = {
          "baseline": base,
          **{m: paired_difference([per[p][m] for p in plants],
                                  [per_plant[base][p][m] for p in plants], level)
             for m in metrics}}
    out[run] = row
  return out


def _check_level(level) -> None:
  if not 0.0 < float(level) < 1.0:
    raise ValueError(f"confidence level must be in (0, 1), got {level!r}")


__all__ = ["BENCHMARK_METRICS", "mean_se", "mean_ci", "paired_difference", "paired_bootstrap",
           "ratio_of_means", "corrected_level", "paired_t_test", "holm", "summarize"]
