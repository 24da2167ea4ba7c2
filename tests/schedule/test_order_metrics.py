"""Order metrics against hand-computed values and scipy."""

import numpy as np
import pytest
import scipy.stats
from hypothesis import given
from hypothesis import strategies as st

from jaxpick.schedule import order_metrics, order_to_ranks
from jaxpick.schedule.metrics import kendall_tau


def test_hand_computed_example():
  human = [np.array([1, 2, 3, 0]), np.array([2, 1])]
  pred = [np.array([1, 3, 2, 0]), np.array([1, 2])]
  m = order_metrics(pred, human)
  # scene 0: labels (1,1) (2,3) (3,2); scene 1: (2,1) (1,2)
  expected = np.zeros((3, 3), int)
  for h, p in [(1, 1), (2, 3), (3, 2), (2, 1), (1, 2)]:
    expected[h - 1, p - 1] += 1
  np.testing.assert_array_equal(m.correspondence, expected)
  assert m.diagonal_fraction == pytest.approx(1 / 5)
  assert m.first_pick_accuracy == pytest.approx(1 / 2)
  assert m.kendall_tau == pytest.approx((1 / 3 + -1) / 2)
  assert (m.n_scenes, m.n_berries) == (2, 5)
  d = m.to_dict(per_scene=True)
  assert d["correspondence"] == expected.tolist() and len(d["kendall_tau_per_scene"]) == 2


@st.composite
def orders(draw):
  n = draw(st.integers(2, 9))
  perm_h = draw(st.permutations(range(n)))
  perm_p = draw(st.permutations(range(n)))
  extra = draw(st.integers(0, 3))
  return order_to_ranks(perm_p, n + extra), order_to_ranks(perm_h, n + extra)


@given(st.lists(orders(), min_size=1, max_size=6))
def test_properties_against_scipy(pairs):
  pred, human = zip(*pairs)
  m = order_metrics(pred, human)
  taus = [scipy.stats.kendalltau(h[h > 0], p[h > 0]).statistic for p, h in pairs]
  assert m.kendall_tau == pytest.approx(np.mean(taus))
  assert m.correspondence.sum() == sum(int((h > 0).sum()) for h in human)
  # Rows and columns of c count each label's berries in each order.
  for k in range(m.correspondence.shape[0]):
    assert m.correspondence[k].sum() == sum(int((h == k + 1).sum()) for h in human)
    assert m.correspondence[:, k].sum() == sum(int((p == k + 1).sum()) for p in pred)
  perfect = order_metrics(human, human)
  assert perfect.diagonal_fraction == 1 and perfect.first_pick_accuracy == 1
  assert perfect.kendall_tau == pytest.approx(1)
  # the diagonal and first-pick figures from their definitions, counted here
  c = m.correspondence
  assert m.diagonal_fraction == pytest.approx(np.trace(c) / c.sum())
  firsts = [bool(h[p == 1][0] == 1) for p, h in pairs if (h > 0).any()]
  assert m.first_pick_accuracy == pytest.approx(np.mean(firsts))


def test_bad_input():
  with pytest.raises(ValueError, match="2 predicted orders but 1"):
    order_metrics([[1, 2], [1, 2]], [[1, 2]])
  with pytest.raises(ValueError, match="not a permutation"):
    order_metrics([[1, 1]], [[1, 2]])
  with pytest.raises(ValueError, match="different berries"):
    order_metrics([[1, 0, 2]], [[1, 2, 0]])
  with pytest.raises(ValueError, match="differ"):
    order_metrics([[1, 2, 0]], [[1, 2]])
  with pytest.raises(ValueError, match="smaller than"):
    order_metrics([[1, 2, 3]], [[1, 2, 3]], n_labels=2)


def test_padded_2d_input_works():
  pred = np.array([[1, 2, 0, 0], [2, 1, 3, 0]])
  human = np.array([[2, 1, 0, 0], [2, 1, 3, 0]])
  m = order_metrics(pred, human)
  assert m.first_pick_accuracy == 0.5 and m.n_berries == 5


@given(st.integers(2, 30), st.integers(0, 2**31 - 1))
def test_closed_form_kendall_tau_equals_scipy(m, seed):
  rng = np.random.default_rng(seed)
  a, b = rng.permutation(m) + 1, rng.permutation(m) + 1
  assert kendall_tau(a, b) == pytest.approx(scipy.stats.kendalltau(a, b).statistic, abs=1e-12)
  tied = np.minimum(a, 3)  # ties: falls back to scipy's tau-b
  assert kendall_tau(tied, b) == pytest.approx(scipy.stats.kendalltau(tied, b).statistic)


@given(st.lists(orders(), min_size=1, max_size=5))
def test_padded_jax_metrics_match(pairs):
  import jax
  from jaxpick.schedule import order_metrics_padded
  n = 12
  pred = np.zeros((len(pairs), n), np.int32)
  human = np.zeros((len(pairs), n), np.int32)
  for k, (p, h) in enumerate(pairs):
    pred[k, :len(p)] = p
    human[k, :len(h)] = h
  first, same, m, tau = jax.jit(jax.vmap(order_metrics_padded))(pred, human)
  ref = order_metrics(list(pred), list(human))
  assert float(np.mean(first)) == pytest.approx(ref.first_pick_accuracy)
  assert float(np.sum(same) / np.sum(m)) == pytest.approx(ref.diagonal_fraction)
  assert (float(np.mean(np.asarray(tau)[np.asarray(m) >= 2]))
          == pytest.approx(ref.kendall_tau, abs=1e-6))
