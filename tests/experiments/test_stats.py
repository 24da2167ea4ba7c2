"""jaxpick.stats (re-exported by jaxpick.experiments) against SciPy and NumPy references."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp
from scipy import stats

from jaxpick import stats as js

_values = hnp.arrays(np.float64, st.integers(2, 40),
                     elements=st.floats(-100, 100, allow_nan=False, width=64))


@settings(max_examples=40, deadline=None)
@given(_values, st.sampled_from([0.9, 0.95, 0.99]))
def test_mean_ci_is_scipys_t_interval(x, level):
  c = js.mean_ci(x, level)
  assert c["n"] == len(x) and c["mean"] == pytest.approx(x.mean(), abs=1e-9)
  if x.std() > 1e-9:
    lo, hi = stats.t.interval(level, len(x) - 1, loc=x.mean(), scale=stats.sem(x))
    assert c["lo"] == pytest.approx(lo, rel=1e-9, abs=1e-9)
    assert c["hi"] == pytest.approx(hi, rel=1e-9, abs=1e-9)
  assert c["lo"] <= c["mean"] <= c["hi"]


@settings(max_examples=30, deadline=None)
@given(_values)
def test_mean_se_is_numpys(x):
  m, se = js.mean_se(np.concatenate([x, [np.nan]]))   # NaNs are dropped
  assert m == pytest.approx(x.mean(), abs=1e-9)
  assert se == pytest.approx(x.std(ddof=1) / np.sqrt(len(x)), rel=1e-9, abs=1e-12)


def test_small_samples_and_bad_levels():
  assert np.isnan(js.mean_ci([1.0])["lo"]) and js.mean_ci([])["n"] == 0
  assert np.isnan(js.mean_se([])[0]) and np.isnan(js.mean_se([2.0])[1])
  for bad in (0.0, 1.0, 1.5):
    with pytest.raises(ValueError, match="level"):
      js.mean_ci([1.0, 2.0], bad)
  with pytest.raises(ValueError, match="equal lengths"):
    js.paired_difference([1, 2, 3], [1, 2])


@settings(max_examples=30, deadline=None)
@given(_values, st.floats(-5, 5))
def test_paired_difference_is_the_t_interval_of_the_differences(a, shift):
  b = a[::-1] + shift
  d = js.paired_difference(a, b)
  ref = js.mean_ci(a - b)
  assert d["mean"] == pytest.approx(ref["mean"]) and d["lo"] == pytest.approx(ref["lo"],
                                                                              nan_ok=True)
  assert d["significant"] == bool(d["lo"] > 0 or d["hi"] < 0)


def test_paired_bootstrap_matches_scipy_and_a_resampling_loop():
  rng = np.random.default_rng(3)
  gain = rng.normal(1.0, 1.0, 60)
  gap = gain + rng.normal(1.0, 0.5, 60)
  lo, hi = js.paired_bootstrap(js.ratio_of_means, gain, gap, n_resamples=4000, seed=1)
  res = stats.bootstrap((gain, gap), js.ratio_of_means, paired=True, vectorized=True,
                        n_resamples=4000, method="percentile",
                        random_state=np.random.default_rng(1))
  assert (lo, hi) == pytest.approx((res.confidence_interval.low, res.confidence_interval.high))
  # an independent percentile bootstrap written out: the same interval up to resampling noise
  idx = np.random.default_rng(7).integers(0, 60, (4000, 60))
  ref = np.percentile(gain[idx].mean(1) / gap[idx].mean(1), [2.5, 97.5])
  assert lo == pytest.approx(ref[0], abs=0.03) and hi == pytest.approx(ref[1], abs=0.03)
  assert lo < gain.mean() / gap.mean() < hi


def test_ratio_of_means_is_nan_without_a_positive_gap():
  r = js.ratio_of_means(np.array([[1.0, 1.0], [1.0, 2.0]]), np.array([[0.0, 0.0], [1.0, 1.0]]))
  assert np.isnan(r[0]) and r[1] == pytest.approx(1.5)


def test_corrected_level_is_bonferroni():
  assert js.corrected_level(0.95, 1) == pytest.approx(0.95)
  assert js.corrected_level(0.95, 3) == pytest.approx(1 - 0.05 / 3)
  for bad in (0, -1, 1.5, True):
    with pytest.raises(ValueError, match="looks"):
      js.corrected_level(0.95, bad)


def test_summarize_pairs_each_run_with_the_baseline_of_its_mode():
  base = {p: {m: 1.0 for m in js.BENCHMARK_METRICS} for p in range(30)}
  better = {p: {**base[p], "yield": 1.0 + (1.0 if p % 3 else 0.0)} for p in range(30)}
  s = js.summarize({"min_max/pick_one": base, "x/pick_one": better, "oracle": better,
                    "min_max/pick_all": base, "x/pick_all": base,
                    "short/pick_one": {p: base[p] for p in range(10)}})
  assert s["x/pick_one"]["n"] == 10   # over the plants every run shares
  d = s["x/pick_one"]["diff_vs_min_max"]
  assert d["baseline"] == "min_max/pick_one" and d["yield"]["mean"] == pytest.approx(6 / 10)
  assert s["x/pick_all"]["diff_vs_min_max"]["baseline"] == "min_max/pick_all"
  assert s["oracle"]["diff_vs_min_max"]["baseline"] == "min_max/pick_one"
  assert "diff_vs_min_max" not in s["min_max/pick_one"]


# --- Holm's step-down and the paired t-test --------------------------------------------


def _holm_by_hand(p, alpha):
  """Holm as Holm (1979) states it: reject the smallest p-values while p_(i) <= alpha /
  (m - i + 1), stop at the first that is not."""
  m = len(p)
  reject = [False] * m
  for rank, i in enumerate(sorted(range(m), key=lambda k: p[k])):
    if p[i] > alpha / (m - rank):
      break
    reject[i] = True
  return reject


def test_holm_on_a_worked_example():
  # m = 5, alpha 0.05: thresholds 0.01, 0.0125, 0.0167, 0.025, 0.05 against the sorted p.
  p = [0.04, 0.001, 0.012, 0.03, 0.011]
  h = js.holm(p, 0.05)
  # sorted: 0.001*5=0.005, 0.011*4=0.044, 0.012*3=0.036 -> 0.044, 0.03*2=0.06, 0.04*1 -> 0.06
  assert h["adjusted"] == pytest.approx([0.06, 0.005, 0.044, 0.06, 0.044])
  assert h["reject"] == [False, True, True, False, True] == _holm_by_hand(p, 0.05)
  assert h["m"] == 5 and h["alpha"] == 0.05
  # Bonferroni would reject only 0.001 (< 0.01); Holm steps down to 0.011 and 0.012.
  assert sum(pi <= 0.05 / 5 for pi in p) == 1
  assert js.holm([0.7, 0.9])["adjusted"] == [1.0, 1.0]      # capped at 1, then monotone
  assert js.holm([0.2, 0.3])["adjusted"] == pytest.approx([0.4, 0.4])
  assert js.holm([0.6, 0.6, 0.6])["adjusted"] == [1.0, 1.0, 1.0]


def test_holm_refuses_bad_families():
  for bad in ([], [0.1, np.nan], [-0.1], [1.2]):
    with pytest.raises(ValueError, match="p-values"):
      js.holm(bad)
  with pytest.raises(ValueError, match="alpha"):
    js.holm([0.1], 1.0)


@settings(max_examples=80, deadline=None)
@given(st.lists(st.floats(0, 1, allow_nan=False), min_size=1, max_size=30),
       st.sampled_from([0.01, 0.05, 0.1]))
def test_holm_invariants(p, alpha):
  h = js.holm(p, alpha)
  adj, rej, p = np.array(h["adjusted"]), np.array(h["reject"]), np.array(p)
  assert (adj >= p - 1e-15).all() and (adj <= 1).all()           # adjusted >= raw
  idx = np.argsort(p, kind="stable")
  assert (np.diff(adj[idx]) >= 0).all()                            # monotone in rank order
  assert not (rej & (p > alpha)).any()                             # never more than unadjusted
  assert rej.sum() <= (p <= alpha).sum()
  assert (rej >= (p <= alpha / len(p))).all()                      # at least Bonferroni
  assert rej.tolist() == _holm_by_hand(p.tolist(), alpha)          # the step-down itself
  assert (rej == (adj <= alpha)).all()
  # the rejected ones are the smallest p-values
  if rej.any() and (~rej).any():
    assert p[rej].max() <= p[~rej].min()


@settings(max_examples=30, deadline=None)
@given(_values, st.floats(-5, 5))
def test_paired_t_test_is_scipys(a, shift):
  b = a[::-1] + shift
  d = a - b
  p = js.paired_t_test(a, b)
  if not d.any():
    assert p == 1.0
  elif d.std() > 1e-9 * max(1.0, abs(d).max()):
    assert p == pytest.approx(stats.ttest_rel(a, b).pvalue, rel=1e-9, abs=1e-12)
    # the 95 % t-interval of the difference excludes 0 exactly when p < 0.05
    ci = js.paired_difference(a, b)
    if abs(p - 0.05) > 1e-6:
      assert ci["significant"] == (p < 0.05)
  assert 0.0 <= p <= 1.0
  with pytest.raises(ValueError, match="pairs"):
    js.paired_t_test([1.0], [2.0])
