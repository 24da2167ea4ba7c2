"""d-PMP (issue 15): encoder shapes, box masks, geometry channels, config, data format, the KL
training step, checkpoint resume, patch embeddings and a render smoke test."""

import dataclasses
import os

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxpick import promp
from jaxpick.data import DatasetError
from jaxpick.dpmp import image_dataset, image_model, image_train

H, W = 16, 24


def _dataset(seed=0, n_clusters=2, views=2, per_cluster=3):
  """A small data set in the module's format whose target ProMP depends on the box position."""
  rng = np.random.default_rng(seed)
  k = 56
  a = rng.normal(0, 0.3, (2, k))
  f = rng.normal(0, 0.05, (k, 3))
  cov = f @ f.T + 1e-4 * np.eye(k)
  v_all = n_clusters * views
  image = rng.integers(0, 255, (v_all, H, W, 3)).astype(np.uint8)
  depth = rng.uniform(0.4, 0.8, (v_all, H, W)).astype(np.float32)
  cam = np.repeat(np.eye(4, dtype=np.float32)[None], v_all, 0)
  g_all = n_clusters * per_cluster
  centres = rng.uniform([3, 3], [W - 3, H - 3], (g_all, 2))
  sv, st, box = [], [], []
  for v in range(v_all):
    c = v // views
    for g in range(c * per_cluster, (c + 1) * per_cluster):
      u, w = centres[g] + rng.normal(0, 0.3, 2)
      sv.append(v)
      st.append(g)
      box.append([u - 1.5, w - 1.5, 3.0, 3.0])
  x = (centres - [W / 2, H / 2]) / [W / 2, H / 2]
  m = 3
  return {
      "format_version": np.int32(1), "image": image, "depth": depth,
      "intrinsics": np.array([[20, 0, W / 2], [0, 20, H / 2], [0, 0, 1]], np.float32),
      "q_view": np.zeros((v_all, 7), np.float32), "cam_pose": cam,
      "view_cluster": np.repeat(np.arange(n_clusters), views).astype(np.int32),
      "sample_view": np.array(sv, np.int32), "sample_target": np.array(st, np.int32),
      "box": np.array(box, np.float32),
      "target_cluster": np.repeat(np.arange(n_clusters), per_cluster).astype(np.int32),
      "target_id": np.tile(np.arange(per_cluster), n_clusters).astype(np.int32),
      "target_berry": rng.normal(size=(g_all, 3)).astype(np.float32),
      "target_goal": rng.normal(size=(g_all, 3)).astype(np.float32),
      "promp_mean": x @ a, "promp_cov": np.repeat(cov[None], g_all, 0),
      "demo_q": rng.normal(0, 0.1, (g_all * m, 20, 7)).astype(np.float32),
      "demo_length": np.full(g_all * m, 20, np.int32),
      "demo_target": np.repeat(np.arange(g_all), m).astype(np.int32)}


TINY = ["channels=[4]", "hidden=[16]", "rank=2", "input_pool=1", "num_phases=6",
        "batch_size=6", "warmup_steps=1", "progress=false"]


def test_encoder_and_head_shapes_and_valid_covariances(key):
  enc = image_model.ImageEncoder(channels=(4, 6), input_pool=2)
  x = jax.random.normal(key, (2, H, W, 7), jnp.float32)
  mask = image_model.box_masks(jnp.array([[2.0, 3.0, 4.0, 4.0]] * 2, jnp.float32), H, W)
  p = jax.eval_shape(enc.init, key, x, mask)  # shapes only: tracing, no compilation
  out = jax.eval_shape(enc.apply, p, x, mask)
  assert out.shape == (2, enc.feature_dim(7)) == (2, 7 + 10 + 6)
  assert [p["params"][f"conv_{i}"]["kernel"].shape for i in range(2)] == [(3, 3, 8, 4),
                                                                           (3, 3, 4, 6)]
  model = image_model.ImageDeepProMP(channels=(4,), hidden=(8,), rank=3)
  params = jax.jit(model.init)(key, x, mask)["params"]
  mean, factor, log_var = jax.jit(model.apply)({"params": params}, x, mask)
  assert mean.shape == (2, 56) and factor.shape == (2, 56, 3) and log_var.shape == (2, 56)
  for per_dof in (False, True):
    d = image_model.to_distribution((mean, factor * 30.0, log_var), per_dof=per_dof)
    c = np.asarray(d.cov, np.float64)
    assert c.shape == (2, 56, 56)
    np.testing.assert_allclose(c, np.swapaxes(c, 1, 2), atol=1e-6)
    assert np.linalg.eigvalsh(c).min() > 0
    off = c * (1 - np.asarray(promp.block_mask(7, 8), np.float64))
    assert (np.abs(off).max() == 0) == per_dof  # per-DoF: joints uncoupled; else coupled


@pytest.mark.parametrize("box", [(2.3, 4.7, 3.2, 1.9), (-1.5, 10.2, 4.0, 9.0), (0.0, 0.0, 24.0,
                                                                               16.0)])
def test_box_masks_match_a_supersampled_reference(box):
  m = np.asarray(image_model.box_masks(jnp.asarray([box], jnp.float32), H, W))[0]
  s = 40  # sub-samples per pixel side
  u = (np.arange(W * s) + 0.5) / s
  v = (np.arange(H * s) + 0.5) / s
  inside = ((u[None] >= box[0]) & (u[None] < box[0] + box[2])
            & (v[:, None] >= box[1]) & (v[:, None] < box[1] + box[3]))
  ref = inside.reshape(H, s, W, s).mean((1, 3))
  np.testing.assert_allclose(m, ref, atol=2.0 / s)


def test_point_channels_back_project_like_box_to_target():
  from jaxpick import sim
  cam = sim.CameraParams(width=W, height=H, fx=20.0, fy=20.0, cx=W / 2, cy=H / 2)
  rng = np.random.default_rng(3)
  r, _ = np.linalg.qr(rng.normal(size=(3, 3)))
  pose = np.eye(4)
  pose[:3, :3] = r * np.sign(np.linalg.det(r))
  pose[:3, 3] = [0.3, -0.1, 0.6]
  depth = rng.uniform(0.3, 1.2, (H, W))
  x = image_model.view_inputs(np.zeros((H, W, 3), np.uint8), depth, pose, cam.matrix, "points")
  assert x.shape == (H, W, 7)
  i, j = 5, 9
  box = np.array([j, i, 1.0, 1.0])  # the pixel's centre is the box centre
  ref = np.asarray(sim.box_to_target(jnp.asarray(box), jnp.asarray(depth[i, j]),
                                     jnp.asarray(pose), cam))
  got = x[i, j, 4:] * image_model.POINT_SCALE + image_model.POINT_CENTRE
  np.testing.assert_allclose(got, ref, atol=1e-5)
  with pytest.raises(ValueError, match="geometry"):
    image_model.view_inputs(np.zeros((H, W, 3), np.uint8), depth, pose, cam.matrix, "xyz")


def test_trajectory_kl_is_the_sum_of_step_kls_of_a_float64_reference():
  rng = np.random.default_rng(4)
  phi = promp.basis_matrix_np(6)
  k = 56
  dists = []
  for _ in range(2):
    f = rng.normal(0, 0.1, (k, 5))
    dists.append(promp.WeightDistribution(rng.normal(0, 0.2, k), f @ f.T + 1e-3 * np.eye(k)))
  with jax.enable_x64(True):
    got = float(promp.trajectory_kl(*[promp.WeightDistribution(jnp.asarray(d.mean),
                                                               jnp.asarray(d.cov))
                                      for d in dists], phi, 1e-4))
    same = float(promp.trajectory_kl(dists[0], dists[0], phi, 1e-4))
  ref = 0.0
  for t in range(phi.shape[0]):
    psi = np.kron(np.eye(7), phi[t][None])  # (7, 56)
    m = [psi @ d.mean for d in dists]
    c = [psi @ d.cov @ psi.T + 1e-4 * np.eye(7) for d in dists]
    ci = np.linalg.inv(c[1])
    ref += 0.5 * (np.trace(ci @ c[0]) + (m[1] - m[0]) @ ci @ (m[1] - m[0]) - 7
                  + np.log(np.linalg.det(c[1]) / np.linalg.det(c[0])))
  np.testing.assert_allclose(got, ref, rtol=1e-8)
  assert abs(same) < 1e-9


def test_dataset_check_accepts_the_format_and_names_bad_items(tmp_path):
  d = _dataset()
  image_dataset.check_dataset(d)
  p = image_dataset.save_dataset(tmp_path / "v.npz", d)
  back = image_dataset.load_dataset(p)
  np.testing.assert_array_equal(back["box"], d["box"])
  bad = dict(d, sample_view=d["sample_view"].copy())
  bad["sample_view"][2] = 99
  with pytest.raises(DatasetError, match=r"'sample_view'\[2\] = 99"):
    image_dataset.check_dataset(bad, "x.npz")
  with pytest.raises(DatasetError, match="missing keys"):
    image_dataset.check_dataset({k: v for k, v in d.items() if k != "box"})
  with pytest.raises(DatasetError, match="no such"):
    image_dataset.load_dataset(tmp_path / "none.npz")


def test_config_files_overrides_and_errors():
  cfg = image_train.load_config("deep_promp.json")
  assert cfg.geometry == "points" and cfg.channels == (8, 16, 32, 32)
  tiny = image_train.load_config("deep_promp_tiny.json", ["rank=3", "geometry=rays"])
  assert tiny.rank == 3 and tiny.geometry == "rays" and tiny.steps == 6
  with pytest.raises(image_train.ConfigError, match="did you mean 'rank'"):
    image_train.load_config("deep_promp.json", ["rnk=3"])
  with pytest.raises(image_train.ConfigError, match="channels"):
    image_train.load_config(None, ["channels=[0, 4]"])
  with pytest.raises(image_train.ConfigError, match="geometry"):
    image_train.load_config(None, ["geometry=xyz"])


def test_kl_training_step_decreases_the_loss_on_a_tiny_set():
  d = _dataset()
  cfg = image_train.load_config(None, TINY + ["steps=40", "eval_every=40",
                                              "learning_rate=0.01", "val_fraction=0.3"])
  prep = image_train.prepare(d, geometry=cfg.geometry, num_phases=cfg.num_phases)
  train, _, _ = image_train.split_samples(prep, -1, cfg.val_fraction, cfg.seed)
  fit = image_train.train(cfg, d, prep=prep)
  # the initial parameters, as train() makes them (same key split)
  k_init, _ = jax.random.split(jax.random.key(cfg.seed))
  init = image_train.init_params(cfg, prep, d["promp_mean"][np.unique(
      prep.sample_target[train])].mean(0), key=k_init)
  before = dataclasses.replace(fit, params=init)

  def loss(f):
    pred = image_train.predict(f, prep, train)
    return float(np.mean(promp.trajectory_kl((prep.marg_mean[prep.sample_target[train]],
                                              prep.marg_cov[prep.sample_target[train]]),
                                             pred, prep.phi)))
  assert loss(fit) < 0.8 * loss(before)  # 112 -> 80 nats (jaxlib 0.10.2, CPU)
  assert fit.history[-1][0] == 40 and fit.best_step == 40


@pytest.mark.slow
def test_checkpoint_resume_reproduces_an_uninterrupted_run(tmp_path):
  d = _dataset()
  cfg = image_train.load_config(None, TINY + ["steps=8", "eval_every=2"])
  prep = image_train.prepare(d, geometry=cfg.geometry, num_phases=cfg.num_phases)
  full = image_train.train(cfg, d, tmp_path / "a", prep=prep)
  part = image_train.train(cfg, d, tmp_path / "b", prep=prep, stop_after=4)
  assert [h[0] for h in part.history] == [2, 4]
  lines = []
  resumed = image_train.train(cfg, d, tmp_path / "b", prep=prep, log=lines.append)
  assert any("resumed at step 4" in s for s in lines)
  assert [h[0] for h in resumed.history] == [h[0] for h in full.history] == [2, 4, 6, 8]
  np.testing.assert_allclose(np.array(resumed.history)[:, 1:], np.array(full.history)[:, 1:],
                             rtol=1e-5)
  assert resumed.best_step == full.best_step
  for a, b in zip(jax.tree.leaves(full.params), jax.tree.leaves(resumed.params)):
    np.testing.assert_allclose(a, b, rtol=1e-5, atol=1e-6)
  assert (tmp_path / "b" / "config.json").is_file()
  from jaxpick.train import CheckpointError
  with pytest.raises(CheckpointError, match="different config"):
    image_train.train(cfg.replace(rank=3), d, tmp_path / "b", prep=prep)


@pytest.mark.slow
def test_patch_embeddings_are_the_encoders_box_features(key):
  d = _dataset()
  cfg = image_train.load_config(None, TINY + ["steps=1", "eval_every=1"])
  prep = image_train.prepare(d, geometry=cfg.geometry, num_phases=cfg.num_phases)
  fit = image_train.train(cfg, d, prep=prep)
  boxes = d["box"][d["sample_view"] == 0]
  e = image_train.patch_embeddings(fit, prep.inputs[0], boxes)
  assert e.shape == (len(boxes), 7 + 4 + 4)  # inputs, one conv level, global context
  one = image_train.patch_embeddings(fit, prep.inputs[0], boxes[1:2])
  np.testing.assert_allclose(e[1:2], one, rtol=1e-5, atol=1e-6)
  # the box-weighted mean of the input channels leads the vector
  m = np.asarray(image_model.box_masks(jnp.asarray(boxes[:1]), H, W))[0]
  ref = (prep.inputs[0] * m[..., None]).sum((0, 1)) / m.sum()
  np.testing.assert_allclose(e[0, :7], ref, rtol=1e-4, atol=1e-5)
  assert image_train.patch_embeddings(fit, prep.inputs[0], np.zeros((0, 4))).shape[0] == 0


@pytest.mark.slow
def test_render_smoke_boxes_land_on_red_berries():
  os.environ.setdefault("MUJOCO_GL", "egl")
  from jaxpick import pipeline, sim
  try:
    sim.model_path()
  except sim.ModelNotFoundError as e:
    pytest.skip(f"no menagerie Panda: {e}")
  plant = sim.make_cluster(0)
  q = pipeline.view_configuration(plant.berries)
  try:
    rgb, depth = sim.render_views(plant, q)
  except sim.RenderError as e:
    pytest.skip(f"SKIPPED LOUDLY: no offscreen OpenGL for MuJoCo ({e})")
  cam = sim.RENDER_CAMERA
  assert rgb.shape == (cam.height, cam.width, 3) and rgb.dtype == np.uint8
  assert depth.shape == (cam.height, cam.width) and depth.dtype == np.float32
  ob = pipeline.observe(plant, q_view=q, camera=cam)
  assert len(ob.berry_index) >= 10
  for b, z in zip(ob.scene.boxes, ob.depth):
    u, v = int(b[0] + b[2] / 2), int(b[1] + b[3] / 2)
    r, g, bl = rgb[v, u].astype(int)
    assert r > g + 40 and r > bl + 40, (b, rgb[v, u])   # a red berry where the box says
    assert abs(depth[v, u] - (z - plant.berry_radius)) < 0.01  # its front surface
