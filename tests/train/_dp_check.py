"""Run in a subprocess with 4 host devices (see test_parallel.py); prints one JSON line."""

import json
import sys

import jax
import numpy as np
import optax

jax.config.update("jax_numpy_dtype_promotion", "strict")
jax.config.update("jax_numpy_rank_promotion", "raise")

sys.path.insert(0, __file__.rsplit("/", 1)[0])
from test_train import _scene  # noqa: E402

from jaxpick.graphs import budget_for, pad_batch, scenes_to_graphs, to_device  # noqa: E402
from jaxpick.models import SOURCE_HPARAMS, GATScheduler, LossConfig  # noqa: E402
from jaxpick.train import create_optimizer, init_state, train_step  # noqa: E402
from jaxpick.train._parallel import (data_parallel_train_step, make_mesh, replicate,  # noqa: E402
                                     shard, stacked_batches)


def main():
  assert len(jax.devices()) == 4, jax.devices()
  rng = np.random.default_rng(0)
  graphs = scenes_to_graphs([_scene(rng, f"s{i}") for i in range(30)])
  budget = budget_for(graphs, 4)
  out = {}
  for dropout in (0.3,):
    model = GATScheduler(hp=SOURCE_HPARAMS.replace(head="pick", hidden=4, heads=2, dropout=dropout))
    lcfg = LossConfig(head="pick")
    # plain SGD: Adam normalises near-zero gradients, so summation-order round-off
    # (1e-9) could flip an update of size lr; SGD keeps differences at round-off level.
    tx = optax.sgd(0.1)
    key = jax.random.key(1)
    s0 = init_state(model, tx, pad_batch(graphs[:1], budget), key=jax.random.key(0))
    stacks = list(stacked_batches(graphs, budget, 4))   # 8 batches -> 2 stacks of 4
    mesh = make_mesh()
    sharded, unsharded = replicate(s0, mesh), s0
    for sb in stacks:
      sharded, l1 = data_parallel_train_step(sharded, shard(sb, mesh), key, model=model,
                                             loss_config=lcfg, tx=tx)
      unsharded, l2 = data_parallel_train_step(unsharded, to_device(sb), key, model=model,
                                               loss_config=lcfg, tx=tx)
    diff = max(float(np.max(np.abs(np.asarray(a) - np.asarray(b))))
               for a, b in zip(jax.tree.leaves(sharded.params), jax.tree.leaves(unsharded.params)))
    leaf = jax.tree.leaves(sharded.params)[0]
    spec = bool(leaf.sharding.is_fully_replicated and len(leaf.devices()) == 4)
    out[f"dropout{dropout}"] = {"param_diff": diff, "loss_diff": abs(float(l1) - float(l2)),
                                "param_spec": spec,
                                "batch_devices": len(shard(stacks[0], mesh).edges.devices())}
  # D = 1 on one device equals the plain train_step (no dropout)
  model = GATScheduler(hp=SOURCE_HPARAMS.replace(head="pick", hidden=4, heads=2, dropout=0.0))
  s0 = init_state(model, tx, pad_batch(graphs[:1], budget), key=jax.random.key(0))
  mesh1 = make_mesh(jax.devices()[:1])
  b = next(iter(stacked_batches(graphs, budget, 1)))
  a, la = data_parallel_train_step(replicate(s0, mesh1), shard(b, mesh1), key, model=model,
                                   loss_config=lcfg, tx=tx)
  c, lc = train_step(s0, to_device(jax.tree.map(lambda x: x[0], b)), key, model=model,
                     loss_config=lcfg, tx=tx)
  out["single"] = {"param_diff": max(float(np.max(np.abs(np.asarray(x) - np.asarray(y))))
                                     for x, y in zip(jax.tree.leaves(a.params),
                                                     jax.tree.leaves(c.params))),
                   "loss_diff": abs(float(la) - float(lc))}
  # the whole training loop with data_parallel=True on the 4 devices
  import tempfile
  from jaxpick.train import load_config, train_and_evaluate
  cfg = load_config("configs/tiny.json", ["epochs=2", "data_parallel=true", "plots=false",
                                          "baselines=false"])
  scenes = [_scene(rng, f"t{i}") for i in range(40)]
  with tempfile.TemporaryDirectory() as wd:
    rep = train_and_evaluate(cfg, wd, train_scenes=scenes[:30], val_scenes=scenes[30:])
  from jaxpick.schedule import order_metrics
  recomputed = order_metrics(rep["ranks"], [s.order for s in rep["scenes"]]).first_pick_accuracy
  out["loop"] = {"epochs_run": rep["epochs_run"], "acc": rep["gat"]["first_pick_accuracy"],
                 "acc_recomputed": recomputed, "steps": rep["steps"]}
  print(json.dumps(out))


if __name__ == "__main__":
  main()
