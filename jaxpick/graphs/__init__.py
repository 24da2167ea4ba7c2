"""Scenes as ``jraph.GraphsTuple``: node features, topologies, padding to static budgets."""

from jaxpick.graphs._batch import (Budget, batches, budget_for, edge_mask, graph_mask,
                                   node_graph_index, node_mask, pad_batch, to_device)
from jaxpick.graphs._patches import (DESCRIPTOR_DIM, box_crops, colour_descriptor,
                                     scene_patches)
from jaxpick.graphs._sequential import (DEFAULT_STEP_FEATURES, EDGE_FEATURES, STEP_FEATURES,
                                        StepConfig, batched_step_features, StepScenes, dense_edges,
                                        dense_step_graph,
                                        edge_features, max_slots, rank01, step_features,
                                        step_scenes,
                                        step_state, teacher_forcing_graphs, teacher_states)
from jaxpick.graphs._build import (BIGI_DISTANCE_SCALE, NODE_FEATURES, TOPOLOGIES, GraphConfig,
                                   node_features, scene_geometry,
                                   line_sides, polygon_sides, scene_to_graph, scenes_to_graphs,
                                   shuffle_scene, undirected_edges)

__all__ = [
    "DEFAULT_STEP_FEATURES", "EDGE_FEATURES", "STEP_FEATURES", "StepConfig", "StepScenes",
    "batched_step_features",
    "dense_edges", "dense_step_graph", "edge_features", "max_slots", "step_features",
    "step_scenes", "step_state", "teacher_forcing_graphs", "teacher_states",
    "BIGI_DISTANCE_SCALE", "Budget", "DESCRIPTOR_DIM", "box_crops", "colour_descriptor",
    "scene_patches", "GraphConfig", "NODE_FEATURES", "TOPOLOGIES", "batches",
    "budget_for", "edge_mask", "graph_mask", "node_features", "node_graph_index", "node_mask",
    "pad_batch", "scene_geometry", "line_sides", "polygon_sides", "rank01", "scene_to_graph",
    "scenes_to_graphs", "shuffle_scene", "to_device", "undirected_edges",
]
