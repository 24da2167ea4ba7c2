"""The GAT scheduler: hand-written GAT / GATv2 layers, heads, losses and decoding."""

from jaxpick.models._dense import (DenseGATConv, DenseGATScheduler, DenseGraphs,
                                    dense_from_graphs)
from jaxpick.models._hparams import SOURCE_HPARAMS, GATHyperparams, hparams_of
from jaxpick.models._gat import (HEADS, GATConv, GATScheduler, PatchCNN, leaky_head, make_apply_fn,
                                 masked_segment_softmax)
from jaxpick.models._step import StepGAT
from jaxpick.models._outcome import OUTCOME_CHANNELS, OutcomeGAT
from jaxpick.models.import_pyg import (gatconv_params, load_pyg_checkpoint,
                                        scheduler_params_from_pyg)
from jaxpick.models._losses import (LossConfig, decode_orders, graph_log_softmax, loss_fn,
                                    node_scores, pick_target, plackett_luce_nll)

__all__ = [
    "GATHyperparams", "SOURCE_HPARAMS", "hparams_of",
    "DenseGATConv", "DenseGATScheduler", "DenseGraphs", "dense_from_graphs",
    "GATConv", "GATScheduler", "HEADS", "PatchCNN", "gatconv_params", "load_pyg_checkpoint",
    "scheduler_params_from_pyg", "LossConfig", "decode_orders", "graph_log_softmax",
    "leaky_head", "loss_fn", "make_apply_fn", "masked_segment_softmax", "node_scores",
    "pick_target", "plackett_luce_nll", "StepGAT", "OUTCOME_CHANNELS", "OutcomeGAT",
]
