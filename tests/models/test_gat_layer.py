"""GATConv / GATv2 against a dense float64 NumPy reference written the slow way (loops)."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from jaxpick.models import GATConv, masked_segment_softmax


def _leaky(x, slope=0.2):
  return np.where(x > 0, x, slope * x)


def reference_gat(params, x, senders, receivers, edges, emask, *, heads, features, concat,
                  self_loops, v2):
  """Dense float64 GAT/GATv2, one node and one head at a time."""
  p = jax.tree.map(lambda a: np.asarray(a, np.float64), params)
  x = np.asarray(x, np.float64)
  n = x.shape[0]
  H, C = heads, features
  if v2:
    ws, wd = p["lin_src"]["kernel"], p["lin_dst"]["kernel"]
  else:
    ws = wd = p["lin"]["kernel"]
  # incoming edge lists
  inc = [[] for _ in range(n)]
  for k, (s, r) in enumerate(zip(senders, receivers)):
    if not emask[k]:
      continue
    if self_loops and s == r:
      continue
    inc[r].append((s, None if edges is None else np.asarray(edges[k], np.float64)))
  if self_loops:
    for i in range(n):
      fill = None
      if edges is not None:
        fill = (np.mean([e for _, e in inc[i]], axis=0) if inc[i]
                else np.zeros(edges.shape[1]))
      inc[i].append((i, fill))
  out = np.zeros((n, H, C))
  for i in range(n):
    for h in range(H):
      sl = slice(h * C, (h + 1) * C)
      logits, msgs = [], []
      for j, e in inc[i]:
        hj = x[j] @ ws[:, sl]
        hi = x[i] @ wd[:, sl]
        if v2:
          z = hj + hi
          if e is not None:
            z = z + e @ p["lin_edge"]["kernel"][:, sl]
          logits.append(float(_leaky(z) @ p["att"][h]))
        else:
          l = hj @ p["att_src"][h] + hi @ p["att_dst"][h]
          if e is not None:
            l += (e @ p["lin_edge"]["kernel"][:, sl]) @ p["att_edge"][h]
          logits.append(float(_leaky(l)))
        msgs.append(hj)
      if logits:
        a = np.exp(np.array(logits) - max(logits))
        a /= a.sum()
        out[i, h] = np.sum(a[:, None] * np.array(msgs), 0)
  y = out.reshape(n, H * C) if concat else out.mean(1)
  return y + p["bias"]


@st.composite
def graphs(draw):
  # few distinct shapes (each new shape costs compilations); the content is random
  n = draw(st.sampled_from([1, 6]))
  e = draw(st.sampled_from([0, 12]))
  f = 3
  d = draw(st.sampled_from([0, 1, 2]))
  seed = draw(st.integers(0, 2**31 - 1))
  rng = np.random.default_rng(seed)
  senders = rng.integers(0, n, e).astype(np.int32)
  receivers = rng.integers(0, n, e).astype(np.int32)
  x = rng.normal(size=(n, f)).astype(np.float32)
  edges = rng.uniform(0, 1, (e, d)).astype(np.float32) if d else None
  emask = rng.uniform(size=e) < 0.8
  return x, senders, receivers, edges, emask, seed


@settings(max_examples=12)
@given(g=graphs(), heads=st.integers(1, 3), features=st.integers(1, 3), concat=st.booleans(),
       self_loops=st.booleans(), v2=st.booleans())
def test_matches_dense_reference(g, heads, features, concat, self_loops, v2):
  x, s, r, edges, emask, seed = g
  layer = GATConv(features, heads=heads, concat=concat, add_self_loops=self_loops, v2=v2)
  params = layer.init(jax.random.key(seed), x, s, r, edges, emask)["params"]
  rng = np.random.default_rng(seed + 1)
  params = jax.tree.map(lambda a: jnp.asarray(rng.normal(size=a.shape), jnp.float32), params)
  got = layer.apply({"params": params}, x, s, r, edges, emask)
  want = reference_gat(params, x, s, r, edges, emask, heads=heads, features=features,
                       concat=concat, self_loops=self_loops, v2=v2)
  assert np.all(np.isfinite(np.asarray(got)))
  np.testing.assert_allclose(np.asarray(got), want, rtol=1e-5, atol=1e-5)


def test_eager_and_jit_both_match_the_dense_reference(maybe_jit, key):
  """Eager and jitted ``apply`` each against the float64 loop reference (not each other)."""
  x = jax.random.normal(key, (5, 3))
  s = jnp.array([0, 1, 2, 3, 4, 0], jnp.int32)
  r = jnp.array([1, 2, 3, 4, 0, 2], jnp.int32)
  e = jnp.linspace(0, 1, 6, dtype=jnp.float32)[:, None]
  layer = GATConv(4, heads=2)
  params = layer.init(key, x, s, r, e)
  f = maybe_jit(lambda p: layer.apply(p, x, s, r, e))
  want = reference_gat(params["params"], x, np.asarray(s), np.asarray(r), np.asarray(e),
                       np.ones(6, bool), heads=2, features=4, concat=True, self_loops=True,
                       v2=False)
  np.testing.assert_allclose(np.asarray(f(params)), want, rtol=1e-5, atol=1e-5)


def test_empty_segments_and_padding_give_zeros_not_nan(key):
  # node 2 has no incoming edges, edge 1 is padding: no NaN, node 2 = bias only
  x = jax.random.normal(key, (3, 2))
  s = jnp.array([0, 1], jnp.int32)
  r = jnp.array([1, 0], jnp.int32)
  mask = jnp.array([True, False])
  layer = GATConv(3, heads=2, add_self_loops=False)
  params = layer.init(key, x, s, r, None, mask)

  def total(p):
    return jnp.sum(layer.apply(p, x, s, r, None, mask))

  out = layer.apply(params, x, s, r, None, mask)
  np.testing.assert_array_equal(out[2], params["params"]["bias"])
  np.testing.assert_array_equal(out[0], params["params"]["bias"])   # its only edge is padding
  grads = jax.grad(total)(params)
  assert all(bool(jnp.all(jnp.isfinite(g))) for g in jax.tree.leaves(grads))


def test_masked_segment_softmax_sums_to_one():
  logits = jnp.array([[1.0], [2.0], [3.0], [50.0], [-1e30]])
  seg = jnp.array([0, 0, 1, 1, 2], jnp.int32)
  mask = jnp.array([True, True, True, False, True])
  a = masked_segment_softmax(logits, seg, 4, mask)
  np.testing.assert_allclose(a[:2, 0].sum(), 1.0, rtol=1e-6)
  assert float(a[2, 0]) == 1.0 and float(a[3, 0]) == 0.0 and float(a[4, 0]) == 1.0


def test_attention_dropout_needs_rng_and_changes_output(key):
  x = jax.random.normal(key, (4, 2))
  s = jnp.array([0, 1, 2, 3], jnp.int32)
  r = jnp.array([1, 2, 3, 0], jnp.int32)
  layer = GATConv(2, heads=2, attention_dropout=0.5)
  params = layer.init(key, x, s, r)
  det = layer.apply(params, x, s, r)
  drop = layer.apply(params, x, s, r, deterministic=False, rngs={"dropout": key})
  assert not np.allclose(det, drop)
  with pytest.raises(Exception):
    layer.apply(params, x, s, r, deterministic=False)
