"""Patch embeddings on synthetic scenes: colour descriptor, crops, jointly trained CNN."""

import jax
import numpy as np
import pytest

from jaxpick.data import synthetic
from jaxpick.graphs import (DESCRIPTOR_DIM, GraphConfig, box_crops, budget_for, colour_descriptor,
                            pad_batch, scene_patches, scenes_to_graphs, to_device)
from jaxpick.models import SOURCE_HPARAMS, GATScheduler, LossConfig
from jaxpick.train import create_optimizer, init_state, train_step


@pytest.fixture(scope="module")
def synth():
  out = [synthetic.generate_scene(0, index=i) for i in range(2)]
  return [s for s, _ in out], [im for _, im in out]


def test_crops_and_descriptor(synth):
  scenes, images = synth
  sc, im = scenes[0], images[0]
  c = box_crops(im, sc.boxes, 8)
  assert c.shape == (sc.n, 8, 8, 3) and c.dtype == np.float32 and 0 <= c.min() <= c.max() <= 1
  # the crop's centre pixel is the image pixel at the box centre (nearest sampling)
  b = sc.boxes[0]
  x = int(b[0] + (4.5 / 8) * b[2])
  y = int(b[1] + (4.5 / 8) * b[3])
  np.testing.assert_allclose(c[0, 4, 4], im[min(y, 719), min(x, 1279)] / 255.0, atol=1e-6)
  d = colour_descriptor(im, sc.boxes)
  assert d.shape == (sc.n, DESCRIPTOR_DIM) and np.all(np.isfinite(d))
  np.testing.assert_allclose(d[:, 6:14].sum(1)[d[:, 6:14].sum(1) > 0], 1, rtol=1e-6)
  # ripe berries are red: their mean red exceeds their mean green more than unripe ones'
  all_d = np.concatenate([colour_descriptor(i, s.boxes) for s, i in synth_pairs(synth)])
  ripe = np.concatenate([s.ripe for s in scenes])
  redness = all_d[:, 0] - all_d[:, 1]
  assert redness[ripe].mean() > redness[~ripe].mean()
  with pytest.raises(ValueError, match="H, W, 3"):
    box_crops(im[..., 0], sc.boxes)


def synth_pairs(synth):
  return list(zip(*synth))


def test_descriptor_as_node_feature_and_cnn_trains_jointly(synth):
  scenes, images = synth
  patches = scene_patches(scenes, images, "colour")
  cfg = GraphConfig(features=("box", "patch"))
  g = scenes_to_graphs(scenes, cfg, patches=patches)
  assert g[0].nodes["x"].shape[1] == 4 + DESCRIPTOR_DIM
  crops = scene_patches(scenes, images, "crops", size=8)
  graphs = scenes_to_graphs(scenes, GraphConfig(features=("box",)), crops=crops)
  assert graphs[0].nodes["crops"].shape[1:] == (8, 8, 3)
  batch = to_device(pad_batch(graphs, budget_for(graphs, len(graphs))))
  model = GATScheduler(hp=SOURCE_HPARAMS.replace(head="pick", hidden=4, heads=2, dropout=0.0),
                       cnn_features=4)
  lcfg = LossConfig(head="pick")
  tx = create_optimizer(learning_rate=3e-2, schedule="constant", total_steps=30)
  state = init_state(model, tx, batch, key=jax.random.key(0))
  assert "cnn" in state.params
  key = jax.random.key(1)
  cnn0 = jax.tree.map(np.asarray, state.params["cnn"])
  losses = []
  for _ in range(15):
    state, l = train_step(state, batch, key, model=model, loss_config=lcfg, tx=tx)
    losses.append(float(l))
  assert losses[-1] < losses[0]
  moved = jax.tree.map(lambda a, b: float(np.abs(np.asarray(a) - b).max()), state.params["cnn"],
                       cnn0)
  assert max(jax.tree.leaves(moved)) > 0     # the CNN is trained jointly
  with pytest.raises(ValueError, match="crops"):
    no_crops = to_device(pad_batch(scenes_to_graphs(scenes, GraphConfig(features=("box",))),
                                   budget_for(graphs, len(graphs))))
    model.init(jax.random.key(0), no_crops)
