"""The outcome scorer: the sequential scheduler's residual GAT with three outcome heads.

``encoder -> [GAT -> ReLU -> Dropout, + skip] x L -> Dense -> ReLU -> Dense(3)``, the
:class:`jaxpick.models.StepGAT` trunk with a biased three-channel output per node:

- channel 0: the logit of the clean-pick probability of picking this berry now;
- channel 1: the expected number of other ripe berries it damages or loses;
- channel 2: the expected summed displacement of the other berries, in decimetres.

A scheduler picks the pickable node of the largest
``sigmoid(s0) - harm_weight * s1 - disturbance_weight * s2 / 10`` (one forward pass per pick).
Pretraining on human orders uses channel 0 alone with the ``pick`` head's softmax loss.
"""

from __future__ import annotations

import flax.linen as nn
import jraph

from jaxpick.models._hparams import GATHyperparams
from jaxpick.models._step import residual_trunk
from jaxpick.types import Array

OUTCOME_CHANNELS = ("clean_logit", "ripe_harmed", "disturbance_dm")


class OutcomeGAT(nn.Module):
  """Per-node outcome predictions ``(N, 3)`` of (padded) step graphs.

  Attributes:
    hp: the hyperparameters (:class:`jaxpick.models.GATHyperparams`), as for
      :class:`jaxpick.models.StepGAT`, whose residual trunk it shares.
  """
  hp: GATHyperparams = GATHyperparams()

  @nn.compact
  def __call__(self, graph: jraph.GraphsTuple, *, deterministic: bool = True) -> Array:
    """``(N, 3)`` node outputs; ``graph.edges`` is ``{"e": (E, D), "mask": (E,) bool}``."""
    h = residual_trunk(self, graph, deterministic=deterministic)
    return nn.Dense(len(OUTCOME_CHANNELS), name="head_out")(h)
