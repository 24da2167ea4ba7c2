"""Min-max and easiness: references in float64 NumPy, invariants, jit / vmap, order leak."""

import json
import math

import jax
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from jaxpick._paths import data_path
from jaxpick.data import Scene, load_coco, pad_scenes, unpad_ranks
from jaxpick.data import synthetic
from jaxpick.schedule import heuristic_ranks
from jaxpick.schedule import (
    easiness_order, easiness_ranks, easiness_scores, min_max_order, min_max_ranks,
    order_metrics, order_to_ranks, random_ranks, ranks_to_order)
from tests.schedule.reference import ref_distance, ref_overlap

GROUP = {3: 0, 1: 1, 2: 2, 0: 3}


def ref_scores(s):
  """Min distances, easiness scores and groups, float64, loops."""
  n = s.n
  md = np.array([min([ref_distance(s.boxes[i], s.boxes[j]) for j in range(n) if j != i],
                     default=math.inf) for i in range(n)])
  diag = math.hypot(s.width, s.height)
  ea = []
  for i in range(n):
    dist = 1.0 if math.isinf(md[i]) else min(max(md[i] / diag, 0.0), 1.0)
    cov = max([ref_overlap(s.boxes[i], s.boxes[j]) for j in range(n) if j != i], default=0.0)
    if s.occlusion[i] in (0, 2):
      occ = 0.9 * (1 - cov) if cov > 0 else 0.7
    else:
      occ = 1.0
    ea.append(dist * occ)
  return md, np.array(ea)


def ref_orders(s):
  md, ea = ref_scores(s)
  r = [i for i in range(s.n) if s.ripe[i]]
  geo = lambda i: (-(s.boxes[i, 1] + s.boxes[i, 3]), -s.boxes[i, 2] * s.boxes[i, 3],
                   s.boxes[i, 0], s.boxes[i, 1], i)
  mm = sorted(r, key=lambda i: (GROUP[int(s.occlusion[i])], -md[i]) + geo(i))
  es = sorted(r, key=lambda i: (-ea[i],) + geo(i))
  return mm, es, md, ea


def gaps_ok(values, tol):
  """True when distinct values are at least ``tol`` apart (float32 cannot flip them)."""
  v = np.unique(np.asarray(values)[np.isfinite(values)])
  return len(v) < 2 or np.min(np.diff(v)) > tol


@st.composite
def scenes_st(draw, max_n=8):
  n = draw(st.integers(2, max_n))
  coords = draw(st.lists(st.tuples(st.integers(0, 1150), st.integers(0, 600), st.integers(10, 130),
                                   st.integers(10, 130)), min_size=n, max_size=n))
  ripe = draw(st.lists(st.booleans(), min_size=n, max_size=n))
  ripe[0] = True
  occ = draw(st.lists(st.integers(0, 3), min_size=n, max_size=n))
  ripe = np.array(ripe)
  return Scene("h.png", 1280, 720, np.array(coords, np.float64), ripe,
               np.where(ripe, occ, -1), np.zeros(n))


@given(scenes_st())
def test_orders_match_float64_reference(s):
  mm, es, md, ea = ref_orders(s)
  got_mm, got_es = min_max_order(s), easiness_order(s)
  assert sorted(got_mm.tolist()) == sorted(np.flatnonzero(s.ripe).tolist())
  assert sorted(got_es.tolist()) == sorted(np.flatnonzero(s.ripe).tolist())
  np.testing.assert_allclose(easiness_scores(s), ea, rtol=1e-4, atol=1e-6)
  assert np.all((easiness_scores(s) >= 0) & (easiness_scores(s) <= 1))
  if gaps_ok(md, 0.05):
    assert got_mm.tolist() == mm
  if gaps_ok(ea, 1e-4):
    assert got_es.tolist() == es


@given(scenes_st(), st.integers(0, 2**31 - 1))
@settings(max_examples=15)
def test_results_do_not_depend_on_listing_order(s, seed):
  perm = np.random.default_rng(seed).permutation(s.n)
  t = s.permute(perm)
  key = jax.random.key(seed)
  for fn in (min_max_order, easiness_order):
    # the sequence of picked boxes is the same, deterministic and random tie-break alike
    np.testing.assert_array_equal(s.boxes[fn(s)], t.boxes[fn(t)])
    np.testing.assert_array_equal(s.boxes[fn(s, key=key)], t.boxes[fn(t, key=key)])
  pa = pad_scenes([s])
  pb = pad_scenes([t])
  ra = np.asarray(_rand(pa.boxes[0], pa.ripe[0], pa.mask[0], key))[:s.n]
  rb = np.asarray(_rand(pb.boxes[0], pb.ripe[0], pb.mask[0], key))[:s.n]
  np.testing.assert_array_equal(s.boxes[ranks_to_order(ra)], t.boxes[ranks_to_order(rb)])


def test_isolated_unoccluded_berry_is_first_for_min_max():
  boxes = [[100, 100, 60, 60], [170, 110, 60, 60], [230, 90, 60, 60], [1100, 500, 60, 60],
           [160, 300, 40, 40]]
  s = Scene("i.png", 1280, 720, boxes, [1, 1, 1, 1, 0], [3, 3, 0, 3, -1], [0] * 5)
  assert min_max_order(s)[0] == 3
  assert easiness_order(s)[0] == 3
  # ... unless it is occluded: the group comes first.
  s2 = Scene("i.png", 1280, 720, boxes, [1, 1, 1, 1, 0], [3, 3, 0, 0, -1], [0] * 5)
  assert min_max_order(s2)[0] in (0, 1)
  assert min_max_order(s2).tolist()[-2:] == [3, 2]  # occluded group: most isolated first


def test_group_order_and_easiness_scores_bounds():
  boxes = np.array([[0, 0, 50, 50], [400, 0, 50, 50], [800, 0, 50, 50], [1200, 0, 50, 50],
                    [20, 20, 50, 50]], float)
  s = Scene("g.png", 1280, 720, boxes, [1, 1, 1, 1, 1], [0, 2, 1, 3, 3], [0] * 5)
  order = min_max_order(s).tolist()
  assert order.index(3) < order.index(2) < order.index(1) < order.index(0)
  sc = easiness_scores(s)
  assert np.all((sc >= 0) & (sc <= 1))
  assert sc[0] == 0  # overlapping box: clipped distance score 0
  # occluded with no overlapping box: the leaf score; overlapped: 0.9 x free fraction
  s3 = Scene("g.png", 1280, 720, [[0, 0, 50, 50], [900, 0, 50, 50], [25, 0, 50, 50]],
             [1, 1, 0], [0, 0, -1], [0] * 3)
  sc3 = easiness_scores(s3)
  md = ref_scores(s3)[0]
  np.testing.assert_allclose(sc3[1], 0.7 * md[1] / math.hypot(1280, 720), rtol=1e-5)
  assert sc3[0] == 0


_vmm = jax.jit(jax.vmap(min_max_ranks))
_vea = jax.jit(jax.vmap(lambda b, r, o, m, d: easiness_ranks(b, r, o, m, diag=d)))
_rand = jax.jit(lambda b, r, m, k: random_ranks(b, r, m, key=k))


@given(st.lists(scenes_st(max_n=7), min_size=4, max_size=4))
@settings(max_examples=10)
def test_vmap_over_padded_scenes_equals_per_scene(scenes):
  p = pad_scenes(scenes, 10)  # padding beyond the per-scene bucket changes nothing
  mm = _vmm(p.boxes, p.ripe, p.occlusion, p.mask)
  ea = _vea(p.boxes, p.ripe, p.occlusion, p.mask, p.diag)
  for s, a, b in zip(scenes, unpad_ranks(mm, scenes), unpad_ranks(ea, scenes)):
    np.testing.assert_array_equal(ranks_to_order(a), min_max_order(s))
    np.testing.assert_array_equal(ranks_to_order(b), easiness_order(s))
  assert np.all(np.asarray(mm)[~p.mask] == 0) and np.all(np.asarray(ea)[~p.ripe] == 0)


def test_eager_and_jit_agree(maybe_jit):
  s = synthetic.generate_scenes(1, seed=5)[0]
  p = pad_scenes([s])
  f = maybe_jit(min_max_ranks)
  got = np.asarray(f(p.boxes[0], p.ripe[0], p.occlusion[0], p.mask[0]))[:s.n]
  np.testing.assert_array_equal(ranks_to_order(got), min_max_order(s))


def test_converters_round_trip_and_reject_bad_input():
  order = np.array([4, 0, 2])
  r = order_to_ranks(order, 6)
  np.testing.assert_array_equal(r, [2, 0, 3, 0, 1, 0])
  np.testing.assert_array_equal(ranks_to_order(r), order)
  with pytest.raises(ValueError):
    order_to_ranks([1, 1], 3)
  with pytest.raises(ValueError):
    order_to_ranks([3], 3)
  with pytest.raises(ValueError):
    ranks_to_order([1, 3, 0])


def test_permuting_a_real_files_annotations_changes_no_result(tmp_path):
  """The leak test: shuffle every image's annotation list; nothing may change."""
  src = data_path("strawberry_scheduling", "instances_val.json", required=False)
  if src is None:
    pytest.skip("real data absent (../shared/data/strawberry_scheduling): leak test not run")
  unripe = data_path("strawberry_scheduling", "unripe.json")
  d = json.loads(src.read_text())
  rng = np.random.default_rng(1)
  d["annotations"] = [d["annotations"][i] for i in rng.permutation(len(d["annotations"]))]
  d["images"] = d["images"][::-1]
  p = tmp_path / "perm.json"
  p.write_text(json.dumps(d))
  a = {s.file_name: s for s in load_coco(src, unripe)}
  b = {s.file_name: s for s in load_coco(p, unripe)}
  names = sorted(a)
  sa, sb = [a[n] for n in names], [b[n] for n in names]
  for method, shuffles in (("min_max", 0), ("easiness", 0), ("min_max", 2), ("random", 2)):
    ra = heuristic_ranks(sa, method, n_shuffles=shuffles)
    rb = heuristic_ranks(sb, method, n_shuffles=shuffles)
    if shuffles:
      ra, rb = ra[1], rb[1]
    for x, y, r1, r2 in zip(sa, sb, ra, rb):
      np.testing.assert_array_equal(x.ann_ids[ranks_to_order(r1)], y.ann_ids[ranks_to_order(r2)])
    ma = order_metrics(ra, [s.order for s in sa])
    mb = order_metrics(rb, [s.order for s in sb])
    assert ma.to_dict(per_scene=True) == mb.to_dict(per_scene=True)
  # Index tie-breaks on the file order would read the answer (0.58 first-pick in NOTES.md);
  # ours does not: min-max stays near its shuffled-tie value.
  assert order_metrics(heuristic_ranks(sa, "min_max"),
                       [s.order for s in sa]).first_pick_accuracy < 0.52


def test_easiness_source_keeps_negative_distances_hand_computed():
  """The source's unclipped easiness on a hand-computed scene (50 x 50 boxes, one row).

  Centres x: A 125, B 155, D 175, C 625 (all at y 125). Box distances (aligned: |dx| - 50):
  A-B -20, B-D -30, A-D 0, C-D 400, C-B 420. Minimum distances: A -20, B -30, D -30, C 400.
  Occlusion scores: A, B, C "neither" -> 1; D "occluded" and overlapped by B over 30 of its
  50 px width (f = 0.6) -> 0.9 x 0.4 = 0.36. Source scores x diag: C 400, D -10.8, A -20,
  B -30: order C, D, A, B. Clipped: C 400 / diag and A = B = D = 0, a tie broken by the
  geometric key (same bottom, same area, smaller x first): C, A, B, D.
  """
  from jaxpick.schedule import easiness_source_order, heuristic_ranks
  boxes = [[100, 100, 50, 50], [130, 100, 50, 50], [600, 100, 50, 50], [150, 100, 50, 50]]
  s = Scene("e.png", 1280, 720, boxes, [1, 1, 1, 1], [3, 3, 3, 0], [0] * 4)
  diag = math.hypot(1280, 720)
  np.testing.assert_allclose(easiness_scores(s, clip=False) * diag, [-20, -30, 400, -10.8],
                             rtol=1e-5)
  np.testing.assert_allclose(easiness_scores(s) * diag, [0, 0, 400, 0], atol=1e-4)
  assert easiness_source_order(s).tolist() == [2, 3, 0, 1]
  assert easiness_order(s).tolist() == [2, 0, 1, 3]
  # the batched form agrees, and permuting the listing changes no picked box
  assert ranks_to_order(heuristic_ranks([s], "easiness_source")[0]).tolist() == [2, 3, 0, 1]
  t = s.permute(np.array([3, 1, 0, 2]))
  np.testing.assert_array_equal(s.boxes[easiness_source_order(s)],
                                t.boxes[easiness_source_order(t)])
