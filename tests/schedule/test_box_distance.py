"""Box distance and overlap: against a float64 reference written the slow way, and properties."""

import jax
import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from jaxpick.schedule import (
    box_distance, overlap_fraction, pairwise_box_distance, pairwise_overlap_fraction)
from tests.schedule.reference import ref_distance, ref_overlap


N_PAD = 9  # pad to one shape so that each test compiles once


def _pad(b):
  out = np.tile(np.asarray([[0.0, 0.0, 10.0, 10.0]], np.float32), (N_PAD, 1))
  out[:len(b)] = b
  return out


_pairwise_distance = jax.jit(pairwise_box_distance)
_pairwise_overlap = jax.jit(pairwise_overlap_fraction)

boxes_st = st.lists(
    st.tuples(st.integers(0, 1200), st.integers(0, 650), st.integers(5, 200),
              st.integers(5, 200)).map(lambda t: [float(v) for v in t]),
    min_size=2, max_size=9)


@given(boxes_st)
def test_matches_float64_reference_and_is_symmetric(boxes):
  b = np.asarray(boxes, np.float32)
  n = len(b)
  d = np.asarray(_pairwise_distance(_pad(b)))[:n, :n]
  for i in range(n):
    for j in range(n):
      if i != j:
        r = ref_distance(boxes[i], boxes[j])
        np.testing.assert_allclose(d[i, j], r, rtol=1e-4, atol=1e-2)
  np.testing.assert_array_equal(d, d.T)  # bitwise: ties between mutual neighbours are exact
  c = b[:, :2] + b[:, 2:] / 2
  centre = np.hypot(*(c[:, None] - c[None]).transpose(2, 0, 1))
  assert np.all(d <= centre + 1e-3)
  assert np.all(np.isfinite(d))


def test_degenerate_cases_are_finite():
  a = np.array([100.0, 100.0, 40.0, 40.0], np.float32)
  vertical = np.array([90.0, 300.0, 60.0, 40.0], np.float32)  # same centre x
  np.testing.assert_allclose(box_distance(a, vertical), 200 - 50)
  np.testing.assert_allclose(box_distance(a, a), -40)             # coincident centres
  horizontal = np.array([300.0, 100.0, 40.0, 40.0], np.float32)
  np.testing.assert_allclose(box_distance(a, horizontal), 200 - 40)
  g = jax.jit(jax.grad(lambda x: box_distance(x, a)))(a)  # no NaN from the guarded division
  assert np.all(np.isfinite(np.asarray(g)))


@given(boxes_st)
def test_overlap_fraction_matches_reference(boxes):
  b = np.asarray(boxes, np.float32)
  f = np.asarray(_pairwise_overlap(_pad(b)))[:len(b), :len(b)]
  for i in range(len(b)):
    for j in range(len(b)):
      np.testing.assert_allclose(f[i, j], ref_overlap(boxes[i], boxes[j]), rtol=1e-5, atol=1e-6)
  assert np.all((f >= 0) & (f <= 1))
  np.testing.assert_allclose(np.diag(f), 1)
  np.testing.assert_allclose(ref_overlap(boxes[0], boxes[0]), 1)


def test_overlap_fraction_is_not_symmetric_and_zero_area_is_safe():
  small = np.array([10.0, 10.0, 10.0, 10.0], np.float32)
  big = np.array([0.0, 0.0, 100.0, 100.0], np.float32)
  np.testing.assert_allclose(overlap_fraction(small, big), 1)
  np.testing.assert_allclose(overlap_fraction(big, small), 0.01)
  np.testing.assert_allclose(overlap_fraction(np.zeros(4, np.float32), big), 0)
