"""The documented import surface of jaxpick.graphs, jaxpick.models and jaxpick.train."""

import jaxpick

SURFACE = {
    "graphs": ("GraphConfig", "Budget", "scene_to_graph", "scenes_to_graphs", "scene_geometry",
               "budget_for", "pad_batch", "batches", "node_graph_index", "undirected_edges",
               "polygon_sides", "colour_descriptor", "box_crops", "scene_patches", "TOPOLOGIES",
               "NODE_FEATURES"),
    "models": ("GATConv", "GATScheduler", "DenseGATConv", "DenseGATScheduler",
               "dense_from_graphs", "PatchCNN", "LossConfig", "loss_fn", "node_scores",
               "decode_orders", "plackett_luce_nll", "masked_segment_softmax",
               "scheduler_params_from_pyg", "gatconv_params", "load_pyg_checkpoint", "HEADS"),
    "train": ("TrainConfig", "load_config", "train_and_evaluate", "evaluate_checkpoint",
              "restore_params", "train_step", "eval_step", "create_optimizer", "init_state",
              "CheckpointError", "scheduler_metrics", "baseline_metrics", "pick_one_ranks",
              "data_parallel_train_step", "make_mesh", "shard", "replicate", "stacked_batches"),
}


def test_surface():
  for pkg, names in SURFACE.items():
    mod = getattr(jaxpick, pkg)
    for name in names:
      assert hasattr(mod, name), f"jaxpick.{pkg}.{name}"
      assert name in mod.__all__, f"jaxpick.{pkg}.__all__ lacks {name}"
