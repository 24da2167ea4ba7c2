"""The dense per-graph GAT equals the segment-op GAT (same parameters)."""

import jax
import numpy as np
import pytest

from jaxpick.graphs import GraphConfig, budget_for, pad_batch, scenes_to_graphs
from jaxpick.data import Scene
from jaxpick.models import SOURCE_HPARAMS, DenseGATScheduler, GATScheduler, dense_from_graphs

ALL_FEATURES = ("box", "center", "occlusion", "leaf", "ripe", "occ_onehot", "min_dist",
                "min_dist_rank", "n_ripe", "easiness", "minmax_rank")


def random_scene(rng, name):
  n = int(rng.integers(2, 9))
  ripe = rng.uniform(size=n) < 0.75
  ripe[0] = True
  order = np.zeros(n, int)
  order[ripe] = rng.permutation(int(ripe.sum())) + 1
  return Scene(file_name=name, width=1280, height=720,
               boxes=np.concatenate([rng.uniform(0, 1100, (n, 2)),
                                     rng.uniform(30, 150, (n, 2))], 1),
               ripe=ripe, occlusion=np.where(ripe, rng.integers(0, 4, n), -1), order=order)


@pytest.mark.parametrize("topology,loops,edge_feats", [("full", True, True), ("bigi", True, True),
                                                       ("knn", False, False)])
def test_dense_equals_segment(topology, loops, edge_feats):
  rng = np.random.default_rng(7)
  graphs = scenes_to_graphs([random_scene(rng, name=f"s{i}") for i in range(6)],
                            GraphConfig(features=ALL_FEATURES, topology=topology, k=2))
  kw = dict(head="order_class", hidden=4, heads=3, self_loops=loops,
            use_edge_features=edge_feats, residual=True)
  seg = GATScheduler(hp=SOURCE_HPARAMS.replace(**kw))
  den = DenseGATScheduler(hp=SOURCE_HPARAMS.replace(**kw))
  batch = pad_batch(graphs, budget_for(graphs, 6))
  params = seg.init(jax.random.key(0), batch)["params"]
  want = np.asarray(seg.apply({"params": params}, batch))
  dg = dense_from_graphs(graphs, n_max=12, n_graphs=8)
  got = np.asarray(jax.jit(den.apply)({"params": params}, dg))
  start = 0
  for k, g in enumerate(graphs):
    n = int(g.n_node[0])
    np.testing.assert_allclose(got[k, :n], want[start:start + n], rtol=1e-5, atol=1e-5)
    start += n
  assert np.all(np.isfinite(got))
  with pytest.raises(ValueError, match="more than n_max"):
    dense_from_graphs(graphs, n_max=1)
