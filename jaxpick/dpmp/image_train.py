"""Training the d-PMP (:mod:`jaxpick.dpmp.image_model`): config, optax loop, Orbax checkpoints.

The loss of a minibatch of (view, target) samples is the mean over samples of
``sum_t KL(target_t || predicted_t) / T`` (:func:`jaxpick.promp.trajectory_kl`): the analytic
Gaussian KL between the per-step joint marginals (7-D, ``sigma_y^2 = obs_noise``) of the
target's demonstration ProMP and of the prediction, on ``num_phases`` phases. The targets'
marginals are computed once in float64 on the host (their weight covariances are too
ill-conditioned for float32, ``docs/promp.md``); the network runs in float32.

Splits: ``held_out_cluster`` (0..4, or -1 for none) is never seen; of the other clusters'
targets a fraction ``val_fraction`` (all views of a target together, chosen by ``seed``)
selects the ``best`` checkpoint (lowest mean validation KL, every ``eval_every`` steps).

Work directory (``RunCheckpoints`` of :mod:`jaxpick.train`): ``config.json`` (the resolved
config), ``checkpoints/latest/<step>``, ``checkpoints/best/<step>`` (each the parameters, the
optimiser state and ``{"epoch": step, "history": ...}``). A run in a work directory that has a
``latest`` checkpoint resumes from it; minibatch ``i`` is drawn with ``fold_in(key, i)``, so an
interrupted and resumed run ends with the same parameters as one that ran through.
"""

from __future__ import annotations

import dataclasses
import functools
import os
import time
from collections.abc import Callable

import jax
import jax.numpy as jnp
import numpy as np
import optax

from jaxpick._config import ConfigError, OptimConfig, field  # ConfigError: the one config error
from jaxpick.promp import DEFAULT_OBS_NOISE, WeightDistribution, basis_matrix_np, trajectory_kl
from jaxpick.promp.deep import step_marginals
from jaxpick.dpmp.image_model import (GEOMETRY, ImageDeepProMP, box_masks, to_distribution,
                                       view_inputs)

DEFAULT_CONFIG = "deep_promp.json"


@dataclasses.dataclass(frozen=True)
class DeepProMPConfig(OptimConfig):
  """Everything a d-PMP training run depends on (written as JSON beside its checkpoints).

  The optimiser fields and ``seed`` are :class:`jaxpick._config.OptimConfig`'s (AdamW,
  warm-up then cosine decay), with the d-PMP's defaults below.
  """
  # the .npz of jaxpick-deep-promp-data (None: the default)
  dataset: str | None = field(None, "path", optional=True)
  # never trained on (-1: train on all five)
  held_out_cluster: int = field(-1, "int", -1, 4)
  # of the training targets, for the best checkpoint
  val_fraction: float = field(0.2, "float", 0.0, 1.0, low_open=True, high_open=True)
  geometry: str = field("points", "str", choices=GEOMETRY)
  channels: tuple[int, ...] = field((8, 16, 32, 32), "ints", 1, 512)
  input_pool: int = field(2, "int", 1, 16)
  hidden: tuple[int, ...] = field((128, 128), "ints", 1, 4096)
  rank: int = field(8, "int", 1, 64)
  per_dof: bool = field(False, "bool")
  steps: int = field(600, "int", 1, 10**7)
  learning_rate: float = 2e-3   # OptimConfig's fields with the d-PMP's defaults
  warmup_steps: int = 50
  grad_clip: float = 10.0
  eval_every: int = field(100, "int", 1, 10**7)
  num_phases: int = field(25, "int", 2, 1000)
  obs_noise: float = field(DEFAULT_OBS_NOISE, "float", 0.0, 1.0, low_open=True)
  progress: bool = field(True, "bool")

  def model(self) -> ImageDeepProMP:
    return ImageDeepProMP(channels=self.channels, input_pool=self.input_pool,
                          hidden=self.hidden, rank=self.rank, per_dof=self.per_dof)


def load_config(path: str | os.PathLike | None = DEFAULT_CONFIG,
                overrides: list[str] | tuple[str, ...] = ()) -> DeepProMPConfig:
  """Reads a JSON config (a path, or the name of one in ``configs/``; ``None``: the defaults)
  and ``key=value`` overrides (values parsed as JSON when possible, else strings).

  Raises:
    ConfigError: unreadable file, unknown key, malformed override or bad value, in one line
      naming the file or ``--set KEY=VALUE``.
  """
  return DeepProMPConfig.load(path, overrides)


# --------------------------------------------------------------------------------------------
# Data on the device


@dataclasses.dataclass(frozen=True, eq=False)
class PreparedData:
  """A data set turned into network inputs (host NumPy, float32).

  Attributes:
    inputs: (V, H, W, C) per-view inputs (:func:`jaxpick.dpmp.image_model.view_inputs`).
    sample_view, sample_target: (N,) int32; box: (N, 4) float32.
    marg_mean, marg_cov: (G, T, 7), (G, T, 7, 7) the targets' per-step marginals (float32,
      computed in float64).
    target_cluster: (G,) int32.
    phi: (T, B) basis of the phase grid.
  """
  inputs: np.ndarray
  sample_view: np.ndarray
  sample_target: np.ndarray
  box: np.ndarray
  marg_mean: np.ndarray
  marg_cov: np.ndarray
  target_cluster: np.ndarray
  phi: np.ndarray


def prepare(data: dict, *, geometry: str = "points", num_phases: int = 25,
            obs_noise: float = DEFAULT_OBS_NOISE) -> PreparedData:
  """Network inputs of every view and the targets' marginals (on the host)."""
  inputs = np.stack([view_inputs(data["image"][v], data["depth"][v], data["cam_pose"][v],
                                 data["intrinsics"], geometry)
                     for v in range(len(data["image"]))])
  phi = basis_matrix_np(num_phases)
  marg = step_marginals(WeightDistribution(data["promp_mean"], data["promp_cov"]), phi,
                        obs_noise)
  return PreparedData(inputs=inputs, sample_view=np.asarray(data["sample_view"], np.int32),
                      sample_target=np.asarray(data["sample_target"], np.int32),
                      box=np.asarray(data["box"], np.float32),
                      marg_mean=np.asarray(marg.mean, np.float32),
                      marg_cov=np.asarray(marg.cov, np.float32),
                      target_cluster=np.asarray(data["target_cluster"], np.int32),
                      phi=phi.astype(np.float32))


def split_samples(prep: PreparedData, held_out_cluster: int, val_fraction: float, seed: int
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
  """(train, val, test) sample indices: test the held-out cluster's samples, val those of a
  ``val_fraction`` of the other targets (whole targets), train the rest."""
  cl = prep.target_cluster[prep.sample_target]
  test = np.flatnonzero(cl == held_out_cluster)
  targets = np.unique(prep.sample_target[cl != held_out_cluster])
  rng = np.random.default_rng([15, seed])
  n_val = max(1, int(round(val_fraction * len(targets)))) if len(targets) > 1 else 0
  val_t = rng.choice(targets, n_val, replace=False) if n_val else np.zeros(0, np.int64)
  is_val = np.isin(prep.sample_target, val_t)
  train = np.flatnonzero((cl != held_out_cluster) & ~is_val)
  val = np.flatnonzero((cl != held_out_cluster) & is_val)
  return train, val, test


# --------------------------------------------------------------------------------------------
# The loop


@dataclasses.dataclass(frozen=True, eq=False)
class ImageFit:
  """A trained d-PMP.

  Attributes:
    config: the run's config; model: the module; params: the selected (best) parameters.
    history: ``[(step, train loss, val KL or None)]``.
    best_step: the step of ``params``; seconds: training time this call.
  """
  config: DeepProMPConfig
  model: ImageDeepProMP
  params: dict
  history: list
  best_step: int
  seconds: float


def _loss(model, per_dof, params, x, mask, tm, tc, phi, obs_noise):
  out = model.apply({"params": params}, x, mask)
  dist = to_distribution(out, per_dof=per_dof, num_basis=phi.shape[-1])
  kl = trajectory_kl((tm, tc), dist, phi, obs_noise)
  return jnp.mean(kl) / phi.shape[0]


@functools.lru_cache(maxsize=8)
def _make_fns(model, per_dof: bool, obs: float, batch_size: int, tx_key: tuple):
  """Jitted train and eval steps, cached so that every fold and resumed run reuses one
  compilation (all shapes are fixed: the training indices are padded to N samples)."""
  tx = _optimizer_from_key(tx_key)

  def batch(inputs, sv, st, box, tm, tc, idx):
    x = inputs[sv[idx]]
    mask = box_masks(box[idx], inputs.shape[1], inputs.shape[2])
    return x, mask, tm[st[idx]], tc[st[idx]]

  @jax.jit
  def train_step(params, opt, step, key, inputs, sv, st, box, tm, tc, phi, train_idx, n_train):
    k = jax.random.fold_in(key, step)
    pick = jax.random.randint(k, (batch_size,), 0, n_train)  # with replacement
    x, mask, a, b = batch(inputs, sv, st, box, tm, tc, train_idx[pick])
    loss, g = jax.value_and_grad(lambda p: _loss(model, per_dof, p, x, mask, a, b, phi, obs))(
        params)
    with jax.numpy_dtype_promotion("standard"):  # optax mixes its int32 count with floats
      upd, opt = tx.update(g, opt, params)
    return optax.apply_updates(params, upd), opt, loss

  @jax.jit
  def eval_kl(params, inputs, sv, st, box, tm, tc, phi, idx):
    x, mask, a, b = batch(inputs, sv, st, box, tm, tc, idx)
    out = model.apply({"params": params}, x, mask)
    return trajectory_kl((a, b), to_distribution(out, per_dof=per_dof, num_basis=phi.shape[-1]),
                         phi, obs)

  return train_step, eval_kl


EVAL_CHUNK = 64


def _chunked(fn, idx, *args):
  """fn over ``idx`` in chunks of :data:`EVAL_CHUNK` (the last padded), concatenated."""
  out = []
  for s in range(0, len(idx), EVAL_CHUNK):
    part = idx[s:s + EVAL_CHUNK]
    pad = np.concatenate([part, np.repeat(part[-1:], EVAL_CHUNK - len(part))])
    out.append(np.asarray(fn(*args, jnp.asarray(pad, jnp.int32)))[:len(part)])
  return np.concatenate(out) if out else np.zeros(0)


def _tx_key(cfg) -> tuple:
  return (cfg.learning_rate, cfg.warmup_steps, cfg.steps, cfg.grad_clip, cfg.weight_decay)


def _optimizer_from_key(key: tuple):
  lr, warmup, steps, clip, wd = key
  sched = optax.warmup_cosine_decay_schedule(0.0, lr, min(warmup, steps - 1), steps, lr * 1e-2)
  parts = [optax.clip_by_global_norm(clip)] if clip > 0 else []
  return optax.chain(*parts, optax.adamw(sched, weight_decay=wd))


def _optimizer(cfg):
  """AdamW, warm-up then cosine decay to 1 % of ``learning_rate``, global-norm clipping."""
  return _optimizer_from_key(_tx_key(cfg))


def init_params(cfg: DeepProMPConfig, prep: PreparedData, mean_init: np.ndarray, *, key):
  """Initial parameters; the head's mean bias starts at ``mean_init`` (K,) (the average
  training target), a sane first prediction."""
  model = cfg.model()
  x = jnp.asarray(prep.inputs[:1])
  mask = box_masks(jnp.asarray(prep.box[:1]), x.shape[1], x.shape[2])
  params = model.init(key, x, mask)["params"]
  head = params["head"]
  head = {**head, "mean": {**head["mean"], "bias": jnp.asarray(mean_init, jnp.float32)}}
  return {**params, "head": head}


def train(cfg: DeepProMPConfig, data: dict, workdir: str | os.PathLike | None = None, *,
          prep: PreparedData | None = None, log: Callable[[str], None] | None = None,
          stop_after: int | None = None) -> ImageFit:
  """Trains a d-PMP; with a ``workdir``, checkpoints (latest, best) and resumes there.

  Args:
    cfg: the config.
    data: the image demonstration set (:func:`jaxpick.dpmp.image_dataset.load_dataset`).
    workdir: where ``config.json`` and the checkpoints go (None: in memory only).
    prep: :func:`prepare` of ``data`` with this config's geometry/phases (to share it
      between runs).
    log: called with progress lines.
    stop_after: stop (with a ``latest`` checkpoint) after this many steps of this call
      (to test resuming).

  Returns:
    An :class:`ImageFit` holding the best parameters (on the validation targets).

  Raises:
    ValueError: no training samples.
    jaxpick.train.CheckpointError: a work directory written with another config.
  """
  t0 = time.perf_counter()
  prep = prepare(data, geometry=cfg.geometry, num_phases=cfg.num_phases,
                 obs_noise=cfg.obs_noise) if prep is None else prep
  train_idx, val_idx, _ = split_samples(prep, cfg.held_out_cluster, cfg.val_fraction, cfg.seed)
  if len(train_idx) == 0:
    raise ValueError("train: no training samples (every cluster held out?)")
  model = cfg.model()
  tx = _optimizer(cfg)
  key = jax.random.key(cfg.seed)
  k_init, k_data = jax.random.split(key)
  tr_targets = np.unique(prep.sample_target[train_idx])
  mean_init = np.asarray(data["promp_mean"], np.float64)[tr_targets].mean(0)
  params = init_params(cfg, prep, mean_init, key=k_init)
  with jax.numpy_dtype_promotion("standard"):
    opt = tx.init(params)
  state = {"params": params, "opt": opt}
  best = {"params": params}
  history: list = []
  best_val, best_step, start = np.inf, 0, 0
  ckpt = None
  if workdir is not None:
    from jaxpick.train import RunCheckpoints
    ckpt = RunCheckpoints(workdir, cfg.to_dict())
    if ckpt.latest_step() is not None:
      state, meta = ckpt.restore("latest", state)
      start = int(meta["epoch"])
      history = [tuple(h) for h in meta["history"]]
      best_val, best_step = float(meta.get("best_val", np.inf)), int(meta.get("best_step", 0))
      if ckpt.best_step() is not None:
        best, _ = ckpt.restore("best", best)
      if log:
        log(f"resumed at step {start} from {ckpt.dir / 'latest'}")
  train_step, eval_kl = _make_fns(model, cfg.per_dof, cfg.obs_noise, cfg.batch_size,
                                  _tx_key(cfg))
  dev = [jnp.asarray(a) for a in (prep.inputs, prep.sample_view, prep.sample_target, prep.box,
                                  prep.marg_mean, prep.marg_cov)]
  phi = jnp.asarray(prep.phi)
  n_all = len(prep.sample_view)
  tr = jnp.asarray(np.concatenate([train_idx, np.zeros(n_all - len(train_idx), np.int64)]),
                   jnp.int32)
  n_train = jnp.asarray(len(train_idx), jnp.int32)
  params, opt = state["params"], state["opt"]
  end = cfg.steps if stop_after is None else min(cfg.steps, start + stop_after)
  loss = float("nan")
  for step in range(start, end):
    params, opt, loss_j = train_step(params, opt, jnp.asarray(step, jnp.int32), k_data, *dev,
                                     phi, tr, n_train)
    is_last = step == cfg.steps - 1
    if (step + 1) % cfg.eval_every == 0 or is_last or step + 1 == end:
      loss = float(loss_j)
      val = (float(np.mean(_chunked(eval_kl, val_idx, params, *dev, phi))) / cfg.num_phases
             if len(val_idx) else loss)
      history.append((step + 1, loss, val))
      if val < best_val:
        best_val, best_step, best = val, step + 1, {"params": params}
        if ckpt is not None:
          ckpt.save("best", step + 1, best, {"epoch": step + 1, "history": history})
      if ckpt is not None:
        ckpt.save("latest", step + 1, {"params": params, "opt": opt},
                  {"epoch": step + 1, "history": history, "best_val": best_val,
                   "best_step": best_step})
      if log and cfg.progress:
        log(f"step {step + 1}/{cfg.steps}: train KL/step {loss:.3f}, val KL/step {val:.3f} "
            f"(best {best_val:.3f} at {best_step}), {time.perf_counter() - t0:.0f} s")
  if ckpt is not None:
    ckpt.close()
  return ImageFit(config=cfg, model=model, params=best["params"], history=history,
                  best_step=best_step, seconds=time.perf_counter() - t0)


@functools.partial(jax.jit, static_argnums=(0, 1, 2))
def _predict_chunk(model, per_dof, num_basis, params, inputs, sv, box, i):
  x = inputs[sv[i]]
  mask = box_masks(box[i], inputs.shape[1], inputs.shape[2])
  d = to_distribution(model.apply({"params": params}, x, mask), per_dof=per_dof,
                      num_basis=num_basis)
  return d.mean, d.cov


def predict(fit: ImageFit, prep: PreparedData, idx) -> WeightDistribution:
  """The predicted weight distributions (float32) of samples ``idx`` (N,) of ``prep``."""
  idx = np.asarray(idx)
  args = (fit.params, jnp.asarray(prep.inputs), jnp.asarray(prep.sample_view),
          jnp.asarray(prep.box))
  means, covs = [], []
  for s in range(0, len(idx), EVAL_CHUNK):
    part = idx[s:s + EVAL_CHUNK]
    pad = np.concatenate([part, np.repeat(part[-1:], EVAL_CHUNK - len(part))])
    m, c = _predict_chunk(fit.model, fit.config.per_dof, fit.model.num_basis, *args,
                          jnp.asarray(pad, jnp.int32))
    means.append(np.asarray(m)[:len(part)])
    covs.append(np.asarray(c)[:len(part)])
  k = fit.model.num_dofs * fit.model.num_basis
  return WeightDistribution(np.concatenate(means) if means else np.zeros((0, k), np.float32),
                            np.concatenate(covs) if covs else np.zeros((0, k, k), np.float32))


def patch_embeddings(fit: ImageFit, inputs: np.ndarray, boxes: np.ndarray) -> np.ndarray:
  """The encoder's features (n, E) of each box of one view: the berries' patch embeddings.

  Args:
    fit: a trained d-PMP.
    inputs: (H, W, C) the view's :func:`jaxpick.dpmp.image_model.view_inputs` (with
      ``fit.config.geometry``).
    boxes: (n, 4) COCO boxes of the berries (e.g. ``jaxpick.pipeline.observe(...).scene.boxes``
      at the same camera).

  Returns:
    (n, E) float32, in the order of ``boxes`` (``scenes_to_graphs(..., patches=...)``).
  """
  x = jnp.asarray(inputs, jnp.float32)
  b = jnp.asarray(np.asarray(boxes, np.float32).reshape(-1, 4))
  if b.shape[0] == 0:
    c = fit.model.channels
    return np.zeros((0, x.shape[-1] + sum(c) + c[-1]), np.float32)
  mask = box_masks(b, x.shape[0], x.shape[1])
  xs = jnp.broadcast_to(x[None], (b.shape[0],) + x.shape)
  return np.asarray(_features(fit.model, fit.params, xs, mask), np.float32)


@functools.partial(jax.jit, static_argnums=0)
def _features(model, params, x, mask):
  return model.apply({"params": params}, x, mask, method="features")


def view_patch_embeddings(fit: ImageFit, data: dict, prep: PreparedData | None = None
                          ) -> list[tuple[np.ndarray, np.ndarray]]:
  """Per view of ``data``: ``(boxes (n, 4), embeddings (n, E))`` of every visible berry, in
  the data set's sample order, which is the order of
  ``jaxpick.pipeline.observe(plant, q_view=data["q_view"][v], camera=jaxpick.sim.RENDER_CAMERA)
  .scene`` (plant order, visible berries): the GAT's patch embeddings of that scene
  (``jaxpick.graphs.scenes_to_graphs(..., patches=[e for _, e in ...])``).
  """
  prep = prepare(data, geometry=fit.config.geometry, num_phases=fit.config.num_phases,
                 obs_noise=fit.config.obs_noise) if prep is None else prep
  out = []
  for v in range(len(prep.inputs)):
    idx = np.flatnonzero(prep.sample_view == v)
    boxes = prep.box[idx]
    out.append((boxes, patch_embeddings(fit, prep.inputs[v], boxes)))
  return out
