"""Evaluation protocol: near-duplicate groups, grouped folds, standard errors, rules."""

import jax
import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from jaxpick.data import Scene, are_twins, has_twin, near_duplicate_groups, twin_pairs
from jaxpick.schedule import (BASELINES, baseline_ranks, grouped_folds, rule_order,
                              scene_scores, summarize)


def _scene(boxes, occ=None, order=None, name="s.png", ripe=None):
  boxes = np.asarray(boxes, float)
  n = len(boxes)
  return Scene(file_name=name, width=1280, height=720, boxes=boxes,
               ripe=np.ones(n, bool) if ripe is None else ripe,
               occlusion=np.full(n, 3) if occ is None else occ,
               order=np.arange(1, n + 1) if order is None else order)


BASE = [[100, 100, 50, 50], [400, 300, 60, 60], [800, 200, 40, 40]]


def test_twins_need_a_one_to_one_match_below_the_threshold():
  a = _scene(BASE)
  shifted = _scene(np.array(BASE) + [30, 0, 0, 0])
  far = _scene(np.array(BASE) + [[0, 0, 0, 0], [0, 0, 0, 0], [45, 0, 0, 0]])
  assert are_twins(a, shifted) and are_twins(a, a.permute([2, 0, 1]))
  assert not are_twins(a, far)                        # one berry moved 45 px
  assert not are_twins(a, _scene(BASE[:2]))           # different ripe counts
  assert are_twins(a, far, threshold=50)
  # Two berries of one scene near one berry of the other do not make a match.
  crowded = _scene([[100, 100, 50, 50], [110, 100, 50, 50], [800, 200, 40, 40]])
  assert not are_twins(a, crowded)
  with pytest.raises(ValueError, match="threshold"):
    are_twins(a, a, threshold=-1)


def test_unripe_berries_do_not_count_for_twins():
  a = _scene(BASE + [[600, 600, 30, 30]], ripe=np.array([1, 1, 1, 0], bool),
             occ=np.array([3, 3, 3, -1]), order=np.array([1, 2, 3, 0]))
  assert are_twins(a, _scene(BASE))


def test_groups_are_connected_components():
  chain = [_scene(np.array(BASE) + [30 * k, 0, 0, 0], name=f"c{k}.png") for k in range(3)]
  other = _scene([[10, 600, 40, 40], [1000, 600, 40, 40]], name="o.png")
  groups = near_duplicate_groups([chain[0], other, chain[2], chain[1]])
  # c0 ~ c1 ~ c2 (30 px steps) though c0 and c2 are 60 px apart
  assert groups[0] == groups[2] == groups[3] != groups[1]
  assert twin_pairs(chain) == [(0, 1), (1, 2)]
  assert has_twin([other, chain[2]], chain[:2]).tolist() == [False, True]


@settings(max_examples=40, deadline=None)
@given(st.lists(st.integers(0, 30), min_size=12, max_size=80), st.integers(2, 10),
       st.integers(0, 1000))
def test_no_group_spans_folds_and_folds_are_balanced(groups, k, seed):
  groups = np.asarray(groups)
  n_groups = len(np.unique(groups))
  if k > n_groups:
    with pytest.raises(ValueError):
      grouped_folds(groups, k, seed=seed)
    return
  folds = grouped_folds(groups, k, seed=seed)
  for g in np.unique(groups):
    assert len(np.unique(folds[groups == g])) == 1
  sizes = np.bincount(folds, minlength=k)
  assert sizes.max() - sizes.min() <= np.bincount(groups).max()
  np.testing.assert_array_equal(folds, grouped_folds(groups, k, seed=seed))


def test_summary_standard_errors_match_a_direct_computation():
  rng = np.random.default_rng(0)
  preds, human = [], []
  for _ in range(30):
    m = int(rng.integers(2, 7))
    human.append(np.r_[rng.permutation(m) + 1, 0])
    preds.append(np.r_[rng.permutation(m) + 1, 0])
  sc = scene_scores(preds, human)
  out = summarize(sc)
  first = np.array([p[h == 1][0] == 1 for p, h in zip(preds, human)], float)
  assert out["first_pick"] == pytest.approx(first.mean())
  assert out["first_pick_se"] == pytest.approx(first.std(ddof=1) / np.sqrt(30))
  same = np.array([np.sum((p == h) & (h > 0)) for p, h in zip(preds, human)], float)
  m = np.array([np.sum(h > 0) for h in human], float)
  d = same.sum() / m.sum()
  assert out["diagonal"] == pytest.approx(d)
  # ratio estimator's SE agrees with a bootstrap over scenes to ~15 %
  boot = []
  for _ in range(3000):
    i = rng.integers(0, 30, 30)
    boot.append(same[i].sum() / m[i].sum())
  assert out["diagonal_se"] == pytest.approx(np.std(boot), rel=0.15)


def test_rules_follow_their_definitions():
  boxes = np.array([[100, 100, 50, 50], [900, 500, 60, 60], [640, 340, 10, 10],
                    [500, 50, 200, 200]], np.float32)
  occ = np.array([3, 0, 3, 1])
  s = _scene(boxes, occ=occ)
  assert rule_order(s, "rightmost").tolist() == [1, 3, 2, 0]
  assert rule_order(s, "class_rightmost").tolist() == [2, 0, 3, 1]
  assert rule_order(s, "largest")[0] == 3
  assert rule_order(s, "lowest")[0] == 1
  assert rule_order(s, "centre")[0] == 2
  with pytest.raises(ValueError, match="unknown rule"):
    rule_order(s, "leftmost")


def test_rule_ties_ignore_list_position():
  """Two berries with the same right edge: the random tie-break follows the boxes."""
  boxes = np.array([[100, 100, 50, 50], [120, 300, 30, 30], [500, 100, 20, 20]], np.float32)
  s = _scene(boxes)
  for seed in range(5):
    key = jax.random.key(seed)
    o = rule_order(s, "rightmost", key=key)
    op = rule_order(s.permute([1, 2, 0]), "rightmost", key=key)
    np.testing.assert_array_equal(np.array([1, 2, 0])[op], o)


@pytest.mark.parametrize("method", BASELINES)
def test_baselines_give_rank_permutations_of_the_ripe_berries(method):
  s = _scene(BASE + [[600, 600, 30, 30]], ripe=np.array([1, 1, 1, 0], bool),
             occ=np.array([3, 0, 1, -1]), order=np.array([2, 1, 3, 0]))
  r = baseline_ranks([s, s], method, seed=3)
  assert len(r) == 2
  assert sorted(r[0][:3].tolist()) == [1, 2, 3] and r[0][3] == 0
  again = baseline_ranks([s, s], method, seed=3)          # seeded: reproducible
  assert all(np.array_equal(a, b) for a, b in zip(r, again))


def test_min_max_ripe_only_ignores_unripe_neighbours():
  # berry 0 is isolated among ripe berries but has an unripe neighbour
  boxes = [[100, 100, 50, 50], [700, 300, 50, 50], [760, 300, 50, 50], [160, 100, 50, 50]]
  s = _scene(boxes, ripe=np.array([1, 1, 1, 0], bool), occ=np.array([3, 3, 3, -1]),
             order=np.array([1, 2, 3, 0]))
  assert baseline_ranks([s], "min_max_ripe_only")[0][0] == 1
  assert baseline_ranks([s], "min_max")[0][0] != 1


def test_nearest_order_is_the_depth_rule():
  """Ripe berries by depth, ties by x then y; unripe ones left out; no depth is an error.
  The harvest benchmark's depth rule is this function."""
  from jaxpick import pipeline
  from jaxpick.schedule import nearest_order
  s = Scene(file_name="d", width=100, height=100,
            boxes=[[50, 5, 5, 5], [10, 9, 5, 5], [10, 2, 5, 5], [0, 0, 5, 5], [70, 0, 5, 5]],
            ripe=[True, True, True, False, True], occlusion=[3, 3, 3, -1, 3],
            order=[0] * 5, depth=[0.3, 0.3, 0.3, 0.1, 0.2])
  assert nearest_order(s).tolist() == [4, 2, 1, 0]
  assert pipeline.nearest_scheduler()(s).tolist() == [4, 2, 1, 0]
  with pytest.raises(ValueError, match="'nd' carries no depth"):
    nearest_order(Scene(file_name="nd", width=100, height=100, boxes=[[0, 0, 5, 5]],
                        ripe=[True], occlusion=[3], order=[0]))
