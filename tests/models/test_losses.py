"""Head losses against direct NumPy computations; padding never changes a loss."""

import itertools

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxpick.graphs import Budget, pad_batch
from jaxpick.models import LossConfig, decode_orders, loss_fn, node_scores, plackett_luce_nll
import jraph


def _graph(order, pickable):
  n = len(order)
  return jraph.GraphsTuple(
      nodes={"x": np.zeros((n, 1), np.float32), "pickable": np.asarray(pickable, bool),
             "order": np.asarray(order, np.int32),
             "easiness": np.linspace(0, 1, n, dtype=np.float32)},
      edges=np.zeros((0, 1), np.float32), senders=np.zeros(0, np.int32),
      receivers=np.zeros(0, np.int32), globals=None, n_node=np.array([n], np.int32),
      n_edge=np.array([0], np.int32))


def _pl_numpy(scores, order):
  """-log P(order) under Plackett-Luce, by the product formula."""
  idx = [i for i in np.argsort(order) if order[i] > 0]
  nll = 0.0
  for k, i in enumerate(idx):
    rest = idx[k:]
    nll -= scores[i] - np.log(np.sum(np.exp(scores[rest])))
  return nll


def test_plackett_luce_matches_numpy_and_is_a_distribution():
  rng = np.random.default_rng(0)
  g1 = _graph([2, 0, 1, 3], [1, 0, 1, 1])   # node 1 unripe
  g2 = _graph([1, 2], [1, 1])
  b = pad_batch([g1, g2], Budget(10, 4, 4))
  s = rng.normal(size=10).astype(np.float32)
  nll = np.asarray(plackett_luce_nll(jnp.asarray(s), b, jnp.asarray(b.nodes["pickable"])))
  np.testing.assert_allclose(nll[0], _pl_numpy(s[:4], np.array([2, 0, 1, 3])), rtol=1e-5)
  np.testing.assert_allclose(nll[1], _pl_numpy(s[4:6], np.array([1, 2])), rtol=1e-5)
  assert nll[2] == 0 and nll[3] == 0
  # probabilities of all orders of 3 berries sum to 1
  tot = 0.0
  for perm in itertools.permutations([1, 2, 3]):
    g = pad_batch([_graph(list(perm), [1, 1, 1])], Budget(4, 1, 2))
    tot += float(np.exp(-plackett_luce_nll(jnp.asarray(s[:4]), g,
                                           jnp.asarray(g.nodes["pickable"]))[0]))
  np.testing.assert_allclose(tot, 1.0, rtol=1e-5)


@pytest.mark.parametrize("head,dim", [("first", 1), ("order_class", 5), ("easiness", 1),
                                      ("pick", 1), ("listwise", 1)])
def test_losses_ignore_padding_and_unripe(head, dim):
  rng = np.random.default_rng(1)
  g1 = _graph([2, 0, 1, 3], [1, 0, 1, 1])
  g2 = _graph([1, 2, 0], [1, 1, 0])
  cfg = LossConfig(head=head, num_classes=5)
  small = pad_batch([g1, g2], Budget(8, 1, 3))
  big = pad_batch([g1, g2], Budget(20, 7, 6))
  out = rng.normal(size=(20, dim)).astype(np.float32)
  l_small = float(loss_fn(jnp.asarray(out[:8]), small, cfg))
  out2 = out.copy()
  out2[1] += 100.0    # an unripe node's output never matters
  out2[6] -= 50.0
  l_big = float(loss_fn(jnp.asarray(out2), big, cfg))
  np.testing.assert_allclose(l_small, l_big, rtol=1e-5)
  assert np.isfinite(l_small)


def test_pick_and_first_losses_by_hand():
  g = pad_batch([_graph([2, 0, 1], [1, 0, 1])], Budget(4, 1, 2))
  s = np.array([0.3, 5.0, -0.2, 9.0], np.float32)
  pick = float(loss_fn(jnp.asarray(s[:, None]), g, LossConfig(head="pick")))
  np.testing.assert_allclose(pick, -(-0.2 - np.log(np.exp(0.3) + np.exp(-0.2))), rtol=1e-5)
  bce = float(loss_fn(jnp.asarray(s[:, None]), g, LossConfig(head="first", pos_weight=3.0)))
  sig = lambda x: 1 / (1 + np.exp(-x))
  want = (-np.log(1 - sig(0.3)) - 3.0 * np.log(sig(-0.2))) / 2
  np.testing.assert_allclose(bce, want, rtol=1e-5)
  two = float(loss_fn(jnp.asarray(s[:, None]), g,
                      LossConfig(head="first", first_two_positive=True)))
  np.testing.assert_allclose(two, (-np.log(sig(0.3)) - np.log(sig(-0.2))) / 2, rtol=1e-5)


def test_decode_orders_and_class_scores():
  g = pad_batch([_graph([2, 0, 1], [1, 0, 1]), _graph([1, 2], [1, 1])], Budget(7, 1, 3))
  s = np.array([0.1, 9.0, 0.5, 2.0, 3.0, 0, 0])
  orders = decode_orders(s, g)
  assert [o.tolist() for o in orders] == [[2, 0], [1, 0]]
  logits = jnp.array([[5.0, 0, 0], [0, 0, 5.0]])
  sc = node_scores(logits, "order_class")
  assert float(sc[0]) > float(sc[1])
