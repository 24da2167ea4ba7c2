"""Pick-One decoding: re-run the model after removing each picked berry from the scene."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from jaxpick.data.scene import Scene
from jaxpick.graphs import Budget, scenes_to_graphs
from jaxpick.schedule import order_to_ranks


def pick_one_ranks(params, scenes: Sequence[Scene], config, budget: Budget) -> list[np.ndarray]:
  """Per scene (n,) ranks from Pick-One decoding.

  At each round every scene with ripe berries left is rebuilt as a graph without the berries
  picked so far (features such as the minimum distance and the heuristics are recomputed),
  the model scores it, and its highest-scoring ripe berry is picked. Unripe berries stay.
  The rebuilt graphs have at most the nodes and edges of the full ones, so ``budget`` fits.
  """
  from jaxpick.train._steps import predict
  model, lcfg = config.model(), config.loss_config()
  gcfg = config.graph_config()
  picked = [[] for _ in scenes]
  alive = [np.ones(sc.n, bool) for sc in scenes]
  while True:
    todo = [k for k, sc in enumerate(scenes) if (alive[k] & sc.ripe).any()]
    if not todo:
      break
    subs = [scenes[k].subset(alive[k]) for k in todo]
    graphs = scenes_to_graphs(subs, gcfg, seed=None)
    scores, _, _ = predict(params, graphs, budget, model=model, loss_config=lcfg)
    for k, sub, s in zip(todo, subs, scores):
      idx = np.flatnonzero(alive[k])            # positions in the full scene
      ripe = np.flatnonzero(sub.ripe)
      best = ripe[int(np.argmax(np.asarray(s)[ripe]))]
      picked[k].append(int(idx[best]))
      alive[k][idx[best]] = False
  return [order_to_ranks(p, sc.n) for p, sc in zip(picked, scenes)]
