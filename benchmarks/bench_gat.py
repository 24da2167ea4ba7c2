#!/usr/bin/env python
"""Train-step throughput of the GAT scheduler: jaxpick vs PyTorch Geometric, same process.

Architecture (the source's): GAT(F=5 -> 8 x 5 heads, concat) -> ReLU -> Dropout(0.2) ->
GAT(40 -> 1 x 5 heads, mean) -> Linear(1, 1, no bias); edge features (1-D box distance), self
loops with mean-filled edge features; BCE on ripe nodes; Adam. One train step = forward,
backward and optimiser update on a batch of B graphs.

Graphs: the bundled real training scenes with the source's topology (``bigi``), or
synthetic random scenes when the data is absent. K batches of exactly B graphs are drawn once;
jaxpick pads them to one static budget (the largest of the K, rounded up to 64), PyG gets the
same graphs unpadded. Graphs per second = B * steps / wall time (after warm-up / compile).

Two timings of each (issue 14): **queued** (steps dispatched back to back, one wait at the
end: throughput) and **synchronised** (the loss read back after every step: latency). PyG's
loss on ``out[mask]`` (boolean indexing) waits for the GPU every step whatever the loop does;
its variants ``masked`` (the same BCE as a masked mean) and ``compiled`` (``masked`` with
``torch.compile(dynamic=True)`` on the model) are timed too (``--pyg-variants``).

Runs unchanged on CPU and GPU:
  python benchmarks/bench_gat.py --out runs/bench_gat.json [--quick]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time

import numpy as np


def _scenes(n, seed=0):
  from jaxpick._paths import data_root
  if data_root(required=False) is not None:
    from jaxpick.data import load_real
    return load_real("train"), "real train split (750 scenes)"
  from jaxpick.data import Scene
  rng = np.random.default_rng(seed)
  out = []
  for i in range(n):
    k = int(rng.integers(2, 20))
    xy = rng.uniform(0, 1100, (k, 2))
    wh = rng.uniform(30, 150, (k, 2))
    ripe = rng.uniform(size=k) < 0.7
    ripe[0] = True
    order = np.zeros(k, int)
    order[ripe] = rng.permutation(int(ripe.sum())) + 1
    out.append(Scene(file_name=f"s{i}", width=1280, height=720,
                     boxes=np.concatenate([xy, wh], 1), ripe=ripe,
                     occlusion=np.where(ripe, 3, -1), order=order))
  return out, f"synthetic random scenes ({n})"


def bench_jax(batches_np, budget, steps, warmup):
  import jax
  from jaxpick.graphs import to_device
  from jaxpick.models import SOURCE_HPARAMS, GATScheduler, LossConfig
  from jaxpick.train import create_optimizer, init_state, train_step
  model = GATScheduler(hp=SOURCE_HPARAMS)
  lcfg = LossConfig(head="first")
  tx = create_optimizer(optimizer="adam", learning_rate=1e-3, schedule="constant",
                        grad_clip=None)
  dev = [to_device(b) for b in batches_np]
  state = init_state(model, tx, batches_np[0], key=jax.random.key(0))
  key = jax.random.key(1)
  t0 = time.perf_counter()
  state, loss = train_step(state, dev[0], key, model=model, loss_config=lcfg, tx=tx)
  loss.block_until_ready()
  compile_s = time.perf_counter() - t0
  for i in range(warmup):
    state, loss = train_step(state, dev[i % len(dev)], key, model=model, loss_config=lcfg, tx=tx)
  loss.block_until_ready()
  t0 = time.perf_counter()
  for i in range(steps):
    state, loss = train_step(state, dev[i % len(dev)], key, model=model, loss_config=lcfg, tx=tx)
  jax.block_until_ready(state.params)
  queued = (time.perf_counter() - t0) / steps
  # Synchronised: wait for every step's loss before the next is dispatched (latency).
  t0 = time.perf_counter()
  for i in range(steps):
    state, loss = train_step(state, dev[i % len(dev)], key, model=model, loss_config=lcfg, tx=tx)
    float(loss)
  sync = (time.perf_counter() - t0) / steps
  return queued, compile_s, sync


def bench_data_parallel(batches_np, steps, warmup):
  """jaxpick data-parallel step: one padded batch per device, sharded over all devices."""
  import jax
  from jaxpick.models import SOURCE_HPARAMS, GATScheduler, LossConfig
  from jaxpick.train import (create_optimizer, data_parallel_train_step, init_state, make_mesh,
                             replicate, shard)
  from jaxpick.train import stack_batches
  mesh = make_mesh()
  d = mesh.size
  model = GATScheduler(hp=SOURCE_HPARAMS)
  lcfg = LossConfig(head="first")
  tx = create_optimizer(optimizer="adam", learning_rate=1e-3, schedule="constant",
                        grad_clip=None)
  stacks = [shard(stack_batches([batches_np[(i + j) % len(batches_np)] for j in range(d)]), mesh)
            for i in range(len(batches_np))]
  state = replicate(init_state(model, tx, batches_np[0], key=jax.random.key(0)), mesh)
  key = jax.random.key(1)
  t0 = time.perf_counter()
  state, loss = data_parallel_train_step(state, stacks[0], key, model=model, loss_config=lcfg,
                                         tx=tx)
  loss.block_until_ready()
  compile_s = time.perf_counter() - t0
  for i in range(warmup):
    state, loss = data_parallel_train_step(state, stacks[i % len(stacks)], key, model=model,
                                           loss_config=lcfg, tx=tx)
  loss.block_until_ready()
  t0 = time.perf_counter()
  for i in range(steps):
    state, loss = data_parallel_train_step(state, stacks[i % len(stacks)], key, model=model,
                                           loss_config=lcfg, tx=tx)
  jax.block_until_ready(state.params)
  return (time.perf_counter() - t0) / steps, compile_s, d


def bench_dense(graph_lists, n_max, steps, warmup):
  """The same model and loss in the dense per-graph formulation
  (jaxpick.models.DenseGATScheduler)."""
  import functools
  import jax
  import jax.numpy as jnp
  import optax
  from jaxpick.models import SOURCE_HPARAMS, DenseGATScheduler, dense_from_graphs
  model = DenseGATScheduler(hp=SOURCE_HPARAMS)
  tx = optax.adam(1e-3)
  dense = [jax.tree.map(jnp.asarray, dense_from_graphs(gl, n_max)) for gl in graph_lists]
  params = model.init(jax.random.key(0), dense[0])["params"]
  opt_state = tx.init(params)

  @jax.jit
  def step(params, opt_state, g, key):
    def loss(p):
      out = model.apply({"params": p}, g, deterministic=False, rngs={"dropout": key})[..., 0]
      y = (g.order == 1).astype(out.dtype)
      ll = optax.sigmoid_binary_cross_entropy(out, y)
      m = (g.pickable & g.mask).astype(out.dtype)
      return jnp.sum(ll * m) / jnp.maximum(jnp.sum(m), 1)
    v, gr = jax.value_and_grad(loss)(params)
    up, opt_state = tx.update(gr, opt_state, params)
    return optax.apply_updates(params, up), opt_state, v

  key = jax.random.key(1)
  t0 = time.perf_counter()
  params, opt_state, v = step(params, opt_state, dense[0], key)
  v.block_until_ready()
  compile_s = time.perf_counter() - t0
  for i in range(warmup):
    params, opt_state, v = step(params, opt_state, dense[i % len(dense)],
                                jax.random.fold_in(key, i))
  v.block_until_ready()
  t0 = time.perf_counter()
  for i in range(steps):
    params, opt_state, v = step(params, opt_state, dense[i % len(dense)],
                                jax.random.fold_in(key, i))
  jax.block_until_ready(params)
  return (time.perf_counter() - t0) / steps, compile_s


def bench_pyg(graph_lists, steps, warmup, device, variant="index"):
  """PyG step times ``{"queued": s, "sync": s, "compile_s": s}``.

  ``variant``: ``"index"`` (the loss on ``out[mask]``, boolean indexing, which makes the host
  wait for the GPU every step), ``"masked"`` (the same BCE as a masked mean, no wait inside a
  step) or ``"compiled"`` (``"masked"`` with the model's forward through ``torch.compile``,
  ``dynamic=True``: node and edge counts vary between batches).
  """
  import torch
  from torch_geometric.data import Batch, Data
  from torch_geometric.nn import GATConv

  class Net(torch.nn.Module):

    def __init__(self):
      super().__init__()
      self.conv1 = GATConv(5, 8, heads=5, edge_dim=1)
      self.conv2 = GATConv(40, 1, heads=5, concat=False, edge_dim=1)
      self.linear = torch.nn.Linear(1, 1, bias=False)

    def forward(self, x, ei, ea):
      x = torch.nn.functional.dropout(self.conv1(x, ei, ea).relu(), 0.2, self.training)
      return self.linear(self.conv2(x, ei, ea))

  net = Net().to(device)
  opt = torch.optim.Adam(net.parameters(), lr=1e-3)
  data = []
  for gl in graph_lists:
    b = Batch.from_data_list([
        Data(x=torch.tensor(g.nodes["x"]),
             edge_index=torch.tensor(np.stack([g.senders, g.receivers]).astype(np.int64)),
             edge_attr=torch.tensor(g.edges),
             y=torch.tensor((g.nodes["order"] == 1).astype(np.float32)),
             m=torch.tensor(g.nodes["pickable"])) for g in gl]).to(device)
    data.append(b)
  net.train()
  fwd = torch.compile(net, dynamic=True) if variant == "compiled" else net

  def step(b):
    opt.zero_grad(set_to_none=True)
    out = fwd(b.x, b.edge_index, b.edge_attr)[:, 0]
    if variant == "index":
      loss = torch.nn.functional.binary_cross_entropy_with_logits(out[b.m], b.y[b.m])
    else:
      m = b.m.to(out.dtype)
      ll = torch.nn.functional.binary_cross_entropy_with_logits(out, b.y, reduction="none")
      loss = (ll * m).sum() / m.sum().clamp(min=1.0)
    loss.backward()
    opt.step()
    return loss

  sync = (lambda: torch.cuda.synchronize()) if device.type == "cuda" else (lambda: None)
  t0 = time.perf_counter()
  step(data[0])
  sync()
  compile_s = time.perf_counter() - t0
  for i in range(warmup + (len(data) if variant == "compiled" else 0)):
    step(data[i % len(data)])
  sync()
  t0 = time.perf_counter()
  for i in range(steps):
    step(data[i % len(data)])
  sync()
  queued = (time.perf_counter() - t0) / steps
  t0 = time.perf_counter()
  for i in range(steps):
    float(step(data[i % len(data)]).detach())
  return {"queued": queued, "sync": (time.perf_counter() - t0) / steps, "compile_s": compile_s}


def main(argv=None):
  ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
  ap.add_argument("--out", default="runs/bench_gat.json")
  ap.add_argument("--quick", action="store_true", help="few steps (a smoke run)")
  ap.add_argument("--batch-sizes", type=int, nargs="+", default=[32, 1024])
  ap.add_argument("--steps", type=int, default=None)
  ap.add_argument("--no-pyg", action="store_true")
  ap.add_argument("--data-parallel", action="store_true",
                  help="also time the data-parallel step over all devices (B graphs per device)")
  ap.add_argument("--pyg-variants", nargs="*", default=["masked", "compiled"],
                  help="extra PyG variants: masked (no boolean indexing), compiled "
                       "(masked + torch.compile)")
  ap.add_argument("--torch-threads", type=int, default=None,
                  help="torch.set_num_threads for PyG (default: torch's own choice)")
  args = ap.parse_args(argv)

  import jax
  from jaxpick.graphs import Budget, GraphConfig, pad_batch, scenes_to_graphs
  scenes, source = _scenes(1500)
  gcfg = GraphConfig(features=("center", "occlusion", "leaf", "ripe"), topology="bigi")
  graphs = scenes_to_graphs(scenes, gcfg)
  print(f"jax {jax.__version__} backend={jax.default_backend()} devices={jax.devices()}")
  print(f"python {platform.python_version()}, {os.cpu_count()} CPUs; graphs: {source}, "
        f"{np.mean([g.n_node[0] for g in graphs]):.1f} nodes / "
        f"{np.mean([g.n_edge[0] for g in graphs]):.1f} edges per graph on average")
  torch = None
  if not args.no_pyg:
    try:
      import torch
      import torch_geometric
      if args.torch_threads:
        torch.set_num_threads(args.torch_threads)
      tdev = torch.device("cuda" if torch.cuda.is_available() else "cpu")
      print(f"torch {torch.__version__} torch_geometric {torch_geometric.__version__} "
            f"device={tdev} threads={torch.get_num_threads()}")
    except ImportError as e:
      print(f"PyG not available ({e}); jaxpick only")
      torch = None
  rng = np.random.default_rng(0)
  results = []
  for bs in args.batch_sizes:
    k = 4 if bs >= 512 else 8
    lists = [[graphs[i] for i in rng.choice(len(graphs), bs, replace=bs > len(graphs))]
             for _ in range(k)]
    n_max = max(sum(int(g.n_node[0]) for g in gl) for gl in lists) + 1
    e_max = max(sum(int(g.n_edge[0]) for g in gl) for gl in lists)
    budget = Budget(-(-n_max // 64) * 64, -(-e_max // 64) * 64, bs + 1)
    padded = [pad_batch(gl, budget) for gl in lists]
    steps = args.steps or ((5 if args.quick else 50) if bs <= 64 else (3 if args.quick else 20))
    warm = 2 if args.quick else 5
    t_jax, compile_s, t_jax_sync = bench_jax(padded, budget, steps, warm)
    n_max = -(-max(int(g.n_node[0]) for g in graphs) // 8) * 8
    t_dense, compile_dense = bench_dense(lists, n_max, steps, warm)
    row = {"batch": bs, "steps": steps, "budget_nodes": budget.n_node,
           "budget_edges": budget.n_edge, "jaxpick_step_ms": t_jax * 1e3,
           "jaxpick_graphs_per_s": bs / t_jax, "jaxpick_compile_s": compile_s,
           "jaxpick_sync_step_ms": t_jax_sync * 1e3,
           "dense_n_max": n_max, "dense_step_ms": t_dense * 1e3,
           "dense_graphs_per_s": bs / t_dense, "dense_compile_s": compile_dense}
    if args.data_parallel:
      t_dp, c_dp, n_dev = bench_data_parallel(padded, steps, warm)
      row.update(dp_devices=n_dev, dp_step_ms=t_dp * 1e3, dp_graphs_per_s=n_dev * bs / t_dp,
                 dp_compile_s=c_dp, dp_scaling_vs_single=(n_dev * bs / t_dp) / (bs / t_jax))
    print(f"jaxpick at B = {bs}: queued {t_jax * 1e3:.2f} ms, sync {t_jax_sync * 1e3:.2f} ms",
          flush=True)
    if torch is not None:
      p = bench_pyg(lists, steps, warm, tdev)
      print(f"PyG index at B = {bs}: queued {p['queued'] * 1e3:.2f} ms, sync "
            f"{p['sync'] * 1e3:.2f} ms", flush=True)
      t_pyg = p["queued"]
      row.update(pyg_step_ms=t_pyg * 1e3, pyg_graphs_per_s=bs / t_pyg,
                 speedup_vs_pyg=t_pyg / t_jax, dense_speedup_vs_pyg=t_pyg / t_dense,
                 pyg_sync_step_ms=p["sync"] * 1e3, sync_speedup_vs_pyg=p["sync"] / t_jax_sync)
      for variant in args.pyg_variants:
        try:
          p = bench_pyg(lists, steps, warm, tdev, variant)
        except Exception as e:  # noqa: BLE001  (torch.compile may be unavailable: recorded)
          row[f"pyg_{variant}_error"] = f"{type(e).__name__}: {str(e)[:300]}"
          print(f"PyG {variant} failed: {row[f'pyg_{variant}_error']}", flush=True)
          continue
        print(f"PyG {variant} at B = {bs}: queued {p['queued'] * 1e3:.2f} ms, sync "
              f"{p['sync'] * 1e3:.2f} ms, first step {p['compile_s']:.1f} s", flush=True)
        row.update({f"pyg_{variant}_step_ms": p["queued"] * 1e3,
                    f"pyg_{variant}_sync_step_ms": p["sync"] * 1e3,
                    f"pyg_{variant}_first_step_s": p["compile_s"],
                    f"speedup_vs_pyg_{variant}": p["queued"] / t_jax,
                    f"sync_speedup_vs_pyg_{variant}": p["sync"] / t_jax_sync})
    results.append(row)
    print(json.dumps(row), flush=True)
  nan = float("nan")
  print("\n| batch | jaxpick segment ms/step (graphs/s) | jaxpick dense ms/step (graphs/s) | "
        "PyG GATConv ms/step (graphs/s) | segment / PyG | dense / PyG |")
  print("|---:|---:|---:|---:|---:|---:|")
  for r in results:
    print(f"| {r['batch']} | {r['jaxpick_step_ms']:.2f} ({r['jaxpick_graphs_per_s']:.0f}) | "
          f"{r['dense_step_ms']:.2f} ({r['dense_graphs_per_s']:.0f}) | "
          f"{r.get('pyg_step_ms', nan):.2f} ({r.get('pyg_graphs_per_s', nan):.0f}) | "
          f"{r.get('speedup_vs_pyg', nan):.2f}x | {r.get('dense_speedup_vs_pyg', nan):.2f}x |")
  print("\n| batch | jaxpick queued / sync ms | PyG index queued / sync ms | PyG masked | "
        "PyG compiled | sync ratio vs PyG index / masked / compiled |")
  print("|---:|---:|---:|---:|---:|---:|")
  for r in results:
    f = lambda k: r.get(k, nan)  # noqa: E731
    print(f"| {r['batch']} | {r['jaxpick_step_ms']:.2f} / {r['jaxpick_sync_step_ms']:.2f} | "
          f"{f('pyg_step_ms'):.2f} / {f('pyg_sync_step_ms'):.2f} | "
          f"{f('pyg_masked_step_ms'):.2f} / {f('pyg_masked_sync_step_ms'):.2f} | "
          f"{f('pyg_compiled_step_ms'):.2f} / {f('pyg_compiled_sync_step_ms'):.2f} | "
          f"{f('sync_speedup_vs_pyg'):.2f}x / {f('sync_speedup_vs_pyg_masked'):.2f}x / "
          f"{f('sync_speedup_vs_pyg_compiled'):.2f}x |")
  if args.data_parallel:
    print("\n| batch per device | devices | data-parallel ms/step | graphs/s | vs one device |")
    print("|---:|---:|---:|---:|---:|")
    for r in results:
      print(f"| {r['batch']} | {r['dp_devices']} | {r['dp_step_ms']:.2f} | "
            f"{r['dp_graphs_per_s']:.0f} | {r['dp_scaling_vs_single']:.2f}x |")
  meta = {"backend": jax.default_backend(), "devices": [str(d) for d in jax.devices()],
          "jax": jax.__version__, "graphs": source, "cpu_count": os.cpu_count(),
          "torch": None if torch is None else torch.__version__,
          "torch_device": None if torch is None else str(tdev)}
  os.makedirs(os.path.dirname(os.path.abspath(args.out)), exist_ok=True)
  with open(args.out, "w") as fh:
    json.dump({"meta": meta, "results": results}, fh, indent=1)
  print(f"wrote {args.out}")
  return 0


if __name__ == "__main__":
  sys.exit(main())
