"""Parity with the source's released PyTorch Geometric checkpoints (skips without torch/PyG).

Runs ``../shared/data/bigi_gat/*.pth`` in PyG and, after :func:`scheduler_params_from_pyg`,
in jaxpick, on the source's 120 validation graphs with the source's own node features and
edges, and asserts the same outputs to 1e-5.
"""

import functools
import json

import jax
import jraph
import numpy as np
import pytest

from jaxpick._paths import data_path
from jaxpick.graphs import BIGI_DISTANCE_SCALE, Budget, pad_batch, undirected_edges
from jaxpick.schedule import pairwise_box_distance
from jaxpick.models import (SOURCE_HPARAMS, GATConv, GATScheduler, load_pyg_checkpoint,
                            scheduler_params_from_pyg)

BIGI = data_path("bigi_gat", required=False)
CHECKPOINTS = ("model_best_sched.pth", "model_20230224_132115.pth")


def _need_data():
  if BIGI is None or not (BIGI / "gnnann_val.json").exists():
    pytest.skip("PyG parity: ../shared/data/bigi_gat is absent (the bundled data set); "
                "this test checks the importer against the source's released models")


def _torch():
  torch = pytest.importorskip(
      "torch", reason="PyG parity SKIPPED: torch is not installed (pip install 'jaxpick[torch]')")
  tg = pytest.importorskip(
      "torch_geometric",
      reason="PyG parity SKIPPED: torch_geometric is not installed (pip install 'jaxpick[torch]')")
  return torch, tg


@functools.lru_cache(maxsize=1)
def source_graphs():
  """The source's graphs: features [x, y, occ_score, occ_leaf, ripeness], 'bigi' edges."""
  entries = json.loads((BIGI / "gnnann_val.json").read_text())
  n_max = max(len(e["boxes"]) for e in entries)
  padded = np.zeros((len(entries), n_max, 4), np.float32)
  for k, e in enumerate(entries):
    padded[k, :len(e["boxes"])] = e["boxes"]
  all_dist = np.asarray(jax.jit(jax.vmap(pairwise_box_distance))(padded), np.float64)
  out = []
  for k, e in enumerate(entries):
    boxes = np.asarray(e["boxes"], np.float64)
    dist = all_dist[k, :len(boxes), :len(boxes)].copy()
    np.fill_diagonal(dist, 0.0)
    x = np.stack([boxes[:, 0], boxes[:, 1], np.asarray(e["occ_score"], float),
                  np.asarray(e["occ_leaf"], float), np.asarray(e["ripeness"], float)], 1)
    pairs = undirected_edges(dist, "bigi")
    s = np.array([i for i, j in pairs] + [j for i, j in pairs], np.int32)
    r = np.array([j for i, j in pairs] + [i for i, j in pairs], np.int32)
    ea = (np.abs(dist[s, r]) / BIGI_DISTANCE_SCALE).astype(np.float32)[:, None]
    n = len(boxes)
    out.append(jraph.GraphsTuple(
        nodes={"x": x.astype(np.float32), "pickable": np.asarray(e["ripeness"]) == 1,
               "order": np.zeros(n, np.int32), "easiness": np.zeros(n, np.float32)},
        edges=ea, senders=s, receivers=r, globals=None,
        n_node=np.array([n], np.int32), n_edge=np.array([len(s)], np.int32)))
  return out


def test_source_topology_has_edges_both_ways():
  _need_data()
  for g in source_graphs()[:20]:
    pairs = set(zip(g.senders.tolist(), g.receivers.tolist()))
    assert all((j, i) in pairs for i, j in pairs)
    assert len(g.senders) > 0 and not any(i == j for i, j in pairs)


@pytest.mark.parametrize("name", CHECKPOINTS)
def test_checkpoint_matches_pyg(name):
  _need_data()
  torch, tg = _torch()
  from torch_geometric.nn import GATConv as PygGAT

  state = load_pyg_checkpoint(BIGI / name)

  class Net(torch.nn.Module):

    def __init__(self):
      super().__init__()
      self.conv1 = PygGAT(5, 8, heads=5, edge_dim=1)
      self.conv2 = PygGAT(40, 1, heads=5, concat=False, edge_dim=1)
      self.linear = torch.nn.Linear(1, 1, bias=False)

    def forward(self, x, ei, ea):
      x = self.conv1(x, ei, ea).relu()
      x = self.conv2(x, ei, ea)
      return torch.sigmoid(self.linear(x))

  net = Net()
  sd = {k.replace("lin_src.", "lin."): torch.tensor(v) for k, v in state.items()
        if "lin_dst." not in k}
  net.load_state_dict(sd)
  net.eval()

  graphs = source_graphs()
  with torch.no_grad():
    data = [tg.data.Data(x=torch.tensor(g.nodes["x"]),
                         edge_index=torch.tensor(np.stack([g.senders, g.receivers]),
                                                 dtype=torch.long),
                         edge_attr=torch.tensor(g.edges)) for g in graphs]
    b = tg.data.Batch.from_data_list(data)
    want = net(b.x, b.edge_index, b.edge_attr).numpy()[:, 0]

  params = scheduler_params_from_pyg(state)
  model = GATScheduler(hp=SOURCE_HPARAMS.replace(head="first", hidden=8, heads=5))
  n = sum(int(g.n_node[0]) for g in graphs)
  e = sum(int(g.n_edge[0]) for g in graphs)
  batch = pad_batch(graphs, Budget(n + 7, e + 5, len(graphs) + 3))
  got = jax.nn.sigmoid(jax.jit(model.apply)({"params": params}, batch))[:n, 0]
  np.testing.assert_allclose(np.asarray(got), want, rtol=1e-5, atol=1e-5)
  assert np.ptp(want) > 1e-3  # a non-trivial comparison: outputs differ between nodes


def test_importer_rejects_bipartite_and_missing_keys():
  _need_data()
  pytest.importorskip("torch", reason="PyG importer check SKIPPED: reading the source's .pth "
                      "checkpoints needs torch (pip install 'jaxpick[torch]')")
  state = load_pyg_checkpoint(BIGI / CHECKPOINTS[0])
  bad = dict(state)
  bad["conv1.lin_dst.weight"] = bad["conv1.lin_dst.weight"] + 1
  with pytest.raises(ValueError, match="bipartite"):
    scheduler_params_from_pyg(bad)
  bad = {k: v for k, v in state.items() if k != "conv2.att_src"}
  with pytest.raises(ValueError, match="conv2.att_src"):
    scheduler_params_from_pyg(bad)


def test_single_pyg_gatconv_layer_with_self_loop_fill_mean():
  """One random GATConv (edge features, self loops with fill_value='mean') vs GATConv."""
  torch, tg = _torch()
  from torch_geometric.nn import GATConv as PygGAT
  from jaxpick.models import gatconv_params
  torch.manual_seed(0)
  conv = PygGAT(3, 4, heads=2, edge_dim=2, concat=True)
  with torch.no_grad():
    conv.bias.normal_()
  rng = np.random.default_rng(0)
  x = rng.normal(size=(6, 3)).astype(np.float32)
  s = np.array([0, 1, 2, 3, 4, 5, 0, 2, 3], np.int64)
  r = np.array([1, 2, 3, 4, 5, 0, 3, 0, 3], np.int64)   # includes a self loop 3->3
  ea = rng.uniform(size=(9, 2)).astype(np.float32)
  with torch.no_grad():
    want = conv(torch.tensor(x), torch.tensor(np.stack([s, r])), torch.tensor(ea)).numpy()
  p = gatconv_params({k: v.numpy() for k, v in conv.state_dict().items()}, "")
  got = GATConv(4, heads=2).apply({"params": p}, x, s.astype(np.int32), r.astype(np.int32), ea)
  np.testing.assert_allclose(np.asarray(got), want, rtol=1e-5, atol=1e-5)
