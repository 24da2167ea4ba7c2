"""The ProMP evaluation report: real lab distributions and (simulated) demonstration sets.

:func:`promp_report` is what ``scripts/eval_promp.py`` and the README's main job call. It
writes PNG plots and ``report.json`` under ``out_dir`` and returns the report as a dict.

Parts:
  * ``lab_files``: sound/corrupt count of the lab's joint-space (and task-space) files, the
    start and end poses of the mean trajectories, and samples of the distributions.
  * a demonstration-set part (:func:`demo_set_report`) for each demo source: the simulated
    demonstrations (``runs/demos/demos.npz`` or ``--demos``) and ``lab_resampled``, pseudo-
    demonstrations drawn from the sound lab distributions (10 per file, 150-300 steps), so the
    whole pipeline also runs on real-derived data. Per target (demos grouped by
    ``(cluster_id, target_id)``) it reports reconstruction RMSE of every demo from its
    weights, KL(leave-one-out fit || full fit), the effect of joint coupling (KL between the
    full and the per-DoF fit, held-out log-likelihood under each, nearest-demo RMSE of
    samples), and the conditioning error at the held-out demo's final configuration.
  * optional ``validation`` through a ``validate_fn`` hook (``jaxpick.sim.validate`` when the
    simulation package provides it).
"""

from __future__ import annotations

import json
import os
import pathlib
import time
from typing import Callable

import jax
import jax.numpy as jnp
import numpy as np

from jaxpick import promp as _promp
from jaxpick.promp import (DEFAULT_COND_NOISE, PANDA_Q_MAX, PANDA_Q_MIN, START_MARGIN,
                           WeightDistribution, basis_functions, basis_matrix, basis_matrix_np,
                           demo_group_statistics, fit_weights, group_demos, pseudo_demos,
                           resample_to_phase, sample_between, sample_realism,
                           sample_trajectories, trajectory_mean, trajectory_step_cov)
from jaxpick.reports import _plots
from jaxpick.sim import best_sample

JOINT_NAMES = tuple(f"q{i}" for i in range(1, 8))


# ----------------------------------------------------------------------------------------
# Demonstration sets.


def _summary(x, mask=None):
  x = np.asarray(x, np.float64)
  if mask is not None:
    x = x[np.asarray(mask)]
  x = x[np.isfinite(x)] if x.size else x
  if x.size == 0:
    return {"n": 0}
  return {"n": int(x.size), "mean": float(x.mean()), "median": float(np.median(x)),
          "p95": float(np.percentile(x, 95)), "max": float(x.max()), "min": float(x.min())}


def demo_set_report(q: np.ndarray, lengths: np.ndarray, cluster_id: np.ndarray,
                    target_id: np.ndarray, *, key: jax.Array, num_samples: int = 64,
                    num_steps: int = 100, name: str = "demos", out_dir=None,
                    targets: np.ndarray | None = None, obs_noise: float = 1e-4,
                    validate_fn: Callable | None = None, goal_config_fn: Callable | None = None,
                    stats_x64: bool = True) -> dict:
  """Fits ProMPs per target on a demonstration set and evaluates them.

  Args:
    q: ``(M, T_max, 7)`` joint trajectories padded with their last value.
    lengths: ``(M,)`` valid steps.
    cluster_id, target_id: ``(M,)``; a target is a ``(cluster_id, target_id)`` pair.
    key: PRNG key for sampling.
    num_samples: samples per target for the realism and validation checks.
    num_steps: phase grid of the trajectory distributions.
    name: label used in plots.
    out_dir: where to write plots (None: no plots).
    targets: optional ``(M, 3)`` target positions (base frame), for validation.
    obs_noise: sigma_y^2 (rad^2) of the trajectory-space log-likelihoods and KLs.
    validate_fn: optional hook ``(trajectories (K, T, 7), targets (K, 3)) -> success (K,)``.
    goal_config_fn: optional hook ``(targets (G, 3), q_near (G, 7)) -> (q_goal (G, 7),
      residual (G,))`` (``jaxpick.sim.goal_configuration``); with it, goal-conditioned samples
      are validated too.
    stats_x64: compute the per-target statistics in float64 (weight-space KLs are then
      free of the float32 jitter). Off by default: in this configuration jaxlib 0.10.2 on
      CPU hung intermittently (see docs/promp.md).

  Returns:
    A JSON-serialisable dict.
  """
  t0 = time.perf_counter()
  q32 = jnp.asarray(q, jnp.float32)
  lengths = np.asarray(lengths, np.int32)
  m, _, d = q.shape
  w = fit_weights(q32, lengths)  # (M, D, B)
  w.block_until_ready()
  t_fit = time.perf_counter() - t0

  # Reconstruction RMSE of each demo from its weights, on its own valid steps.
  def recon_rmse(qi, wi, n):
    ph = jnp.minimum(jnp.arange(qi.shape[0], dtype=jnp.float32) / (n - 1).astype(jnp.float32),
                     1.0)
    err = basis_functions(ph) @ wi.T - qi
    valid = (jnp.arange(qi.shape[0]) < n).astype(jnp.float32)[:, None]
    return jnp.sqrt(jnp.sum(err ** 2 * valid) / (n.astype(jnp.float32) * qi.shape[1]))
  rmse = np.asarray(jax.jit(jax.vmap(recon_rmse))(q32, w, jnp.asarray(lengths)))

  index, mask, keys = group_demos(cluster_id, target_id)
  wg = jnp.asarray(np.asarray(w).reshape(m, -1)[index])
  q_end = jnp.asarray(np.asarray(q)[np.arange(m), lengths - 1][index], jnp.float32)
  q_grid_all = jax.jit(jax.vmap(resample_to_phase, in_axes=(0, 0, None)),
                       static_argnums=2)(q32, jnp.asarray(lengths), num_steps)
  q_grid = q_grid_all[jnp.asarray(index)]
  mask_j = jnp.asarray(mask)
  t1 = time.perf_counter()
  with jax.enable_x64(stats_x64):
    f64 = lambda x: jnp.asarray(np.asarray(x), jnp.float64 if stats_x64 else jnp.float32)
    full, blk, (kl_cpl, kl_cpl_t), per = demo_group_statistics(
        f64(wg), mask_j, f64(q_end), f64(q_grid), num_dofs=d, obs_noise=float(obs_noise))
    kl_loo, kl_loo_b, kl_loo_t, ll_f, ll_b, end_err, rmse_c, rmse_u = (np.asarray(x)
                                                                       for x in per)
    kl_cpl, kl_cpl_t = np.asarray(kl_cpl), np.asarray(kl_cpl_t)
    full_np = jax.tree.map(np.asarray, full)  # float64 (stats_x64) for the conditioning
    full = jax.tree.map(lambda x: np.asarray(x, np.float32), full)
    blk = jax.tree.map(lambda x: np.asarray(x, np.float32), blk)
  full = jax.tree.map(jnp.asarray, full)
  blk = jax.tree.map(jnp.asarray, blk)
  k_real, k_val = jax.random.split(key)
  realism = np.asarray(sample_realism(full, blk, q_grid, mask_j, k_real,
                                       num_samples=num_samples))
  t_stats = time.perf_counter() - t1
  ok = mask & (mask.sum(1, keepdims=True) >= 3)  # LOO needs >= 2 demos left
  lim_lo, lim_hi = PANDA_Q_MIN, PANDA_Q_MAX
  mean_traj = np.asarray(jax.vmap(trajectory_mean, in_axes=(0, None))(
      full, basis_matrix(num_steps)))

  rep = {
      "num_demos": int(m), "num_targets": len(keys), "demos_per_target": _summary(mask.sum(1)),
      "length": _summary(lengths), "fit_seconds": t_fit, "stats_seconds": t_stats,
      "reconstruction_rmse_rad": _summary(rmse),
      "obs_noise_rad2": float(obs_noise), "stats_dtype": "float64" if stats_x64 else "float32",
      "loo_kl_full": _summary(kl_loo, ok), "loo_kl_per_dof": _summary(kl_loo_b, ok),
      "loo_kl_full_trajectory_steps": _summary(kl_loo_t, ok),
      "loo_kl_full_per_target_mean": [float(np.mean(kl_loo[g][ok[g]])) if ok[g].any()
                                      else None for g in range(len(keys))],
      "coupling": {
          "kl_full_vs_per_dof": _summary(kl_cpl),
          "kl_full_vs_per_dof_trajectory_steps": _summary(kl_cpl_t),
          "heldout_loglik_full": _summary(ll_f, ok),
          "heldout_loglik_per_dof": _summary(ll_b, ok),
          "heldout_loglik_gain_full_minus_per_dof": _summary(ll_f - ll_b, ok),
          "fraction_heldout_better_under_full": float(np.mean((ll_f > ll_b)[ok]))
          if ok.any() else None,
          "sample_nearest_demo_rmse_full": _summary(realism[:, 0]),
          "sample_nearest_demo_rmse_per_dof": _summary(realism[:, 1]),
      },
      "conditioning": {
          "noise_rad2": DEFAULT_COND_NOISE,
          "final_config_error_max_rad": _summary(end_err, ok),
          "heldout_rmse_conditioned_rad": _summary(rmse_c, ok),
          "heldout_rmse_unconditioned_rad": _summary(rmse_u, ok),
      },
      "mean_trajectories_within_joint_limits": float(np.mean(np.all(
          (mean_traj >= lim_lo) & (mean_traj <= lim_hi), axis=(1, 2)))),
      "mean_trajectories_within_joint_limits_per_joint": np.mean(np.all(
          (mean_traj >= lim_lo) & (mean_traj <= lim_hi), axis=1), axis=0).tolist(),
  }
  if validate_fn is not None and targets is not None:
    rep["validation"] = _validate(full, index, np.asarray(targets), validate_fn, k_val,
                                  num_samples, num_steps, goal_config_fn, full_np)
  if out_dir is not None:
    rep["plots"] = _plot_demo_set(out_dir, name, q_grid, mask, full, blk, ll_f, ll_b, ok,
                                  num_steps)
  return rep


VALIDATE_STEPS = 200  # 6.7 s at 30 Hz, inside the demonstrations' 150-300 steps
VALIDATE_SAMPLES = 8


def _outcome(out, shape):
  """``(success, score)`` arrays of ``shape`` from a validate hook's result."""
  score = None
  if hasattr(out, "success"):
    out = {k: getattr(out, k) for k in ("success", "score") if hasattr(out, k)}
  if isinstance(out, dict):
    succ = np.asarray(out["success"]).reshape(shape)
    if "score" in out:
      score = np.asarray(out["score"], np.float64).reshape(shape)
  else:
    succ = np.asarray(out).reshape(shape)
  return succ, succ.astype(np.float64) if score is None else score


def _validate(full, index, targets, validate_fn, key, num_samples, num_steps,
              goal_config_fn=None, full_cond=None):
  """Samples trajectories per target, validates them, picks the best sample per target.

  Trajectories are evaluated on ``VALIDATE_STEPS`` control steps (30 Hz) and validated
  without a plant scene (arm, floor and self-collision only). Two kinds of samples:

  * *unconditioned*: straight from each target's ProMP (what the demonstrations spread is);
  * *goal-conditioned* (when ``goal_config_fn`` is given): the ProMP conditioned on the goal
    configuration ``goal_config_fn(target, final configuration of the mean)`` at phase 1 and on
    the mean's start, clipped ``START_MARGIN`` inside the joint limits (the robot's current
    configuration), at phase 0, both with via-point variance ``DEFAULT_COND_NOISE``. This is
    how a ProMP is used to reach a given berry; the best sample is picked among these.
    ``full_cond`` (default ``full``) is the distribution conditioned, ideally the float64 fit:
    a float32 copy of an ill-conditioned weight covariance is not positive semi-definite.
  """
  del num_steps
  num_samples = min(num_samples, VALIDATE_SAMPLES)
  num_steps = VALIDATE_STEPS
  phi = basis_matrix(num_steps)
  k_un, k_c = jax.random.split(key)
  keys = jax.random.split(k_un, index.shape[0])
  ys = jax.vmap(lambda f, k: sample_trajectories(f, phi, num_samples, key=k))(full, keys)
  means = jax.vmap(trajectory_mean, in_axes=(0, None))(full, phi)
  trajs = jnp.concatenate([means[:, None], ys], axis=1)  # sample 0 is the mean
  g, s = trajs.shape[:2]
  tg_g = np.asarray(targets[index[:, 0]], np.float32)
  rep = {"samples_per_target": int(s - 1)}
  if goal_config_fn is not None:
    q_goal, resid = (np.asarray(x) for x in goal_config_fn(tg_g, np.asarray(means[:, -1])))
    lo, hi = PANDA_Q_MIN + START_MARGIN, PANDA_Q_MAX - START_MARGIN
    q_start = np.clip(np.asarray(means[:, 0]), lo, hi)
    kc = jax.random.split(k_c, g)
    cs, cm = [], []
    # float64: the weight covariances have eigenvalues up to ~1e5-1e6 along directions that
    # cancel in trajectory space, so float32 conditioning loses the via-point variance to
    # round-off (indefinite innovations, NaN). One target at a time: batched Cholesky solves
    # hung XLA:CPU (docs/promp.md).
    with jax.enable_x64(True):
      f64 = lambda x: jnp.asarray(np.asarray(x), jnp.float64)
      phi64 = f64(phi)
      src = full if full_cond is None else full_cond
      for i in range(g):
        mu, y = sample_between(jax.tree.map(lambda x: f64(x[i]), src), f64(q_start[i]),
                               f64(q_goal[i]), phi64, num_samples, key=kc[i],
                               noise=DEFAULT_COND_NOISE)
        cs.append(np.asarray(y, np.float32))
        cm.append(np.asarray(mu, np.float32))
    cond = np.concatenate([np.stack(cm)[:, None], np.stack(cs)], axis=1)  # (G, 1 + S, T, D)
    # A non-positive-definite innovation (float32 fits) gives NaN: count those samples as
    # failures (validated in place of the unconditioned mean) rather than stop the report.
    finite = np.isfinite(cond).all(axis=(2, 3))
    cond = np.where(finite[..., None, None], cond, np.asarray(means)[:, None])
    trajs = jnp.concatenate([trajs, jnp.asarray(cond)], axis=1)
    rep["goal_conditioned_nonfinite"] = int((~finite).sum())
    rep["goal_config_residual_m"] = _summary(resid)
  k = trajs.shape[1]
  tg = jnp.asarray(np.repeat(tg_g[:, None], k, axis=1).reshape(g * k, 3))
  succ, score = _outcome(validate_fn(trajs.reshape(g * k, num_steps, -1), tg), (g, k))
  un, un_score = succ[:, :s], score[:, :s]
  rep.update({
      "success_rate_mean_trajectory": float(un[:, 0].mean()),
      "success_rate_samples": float(un[:, 1:].mean()),
      "success_rate_per_target": [float(x) for x in un[:, 1:].mean(1)],
      "targets_with_a_successful_sample": float(np.mean(un.any(1))),
      # the highest score, valid or not (best_sample_valid says which are)
      "best_sample_index": [int(x) for x in best_sample(-un_score, np.ones(un.shape, bool))]})
  if goal_config_fn is not None:
    cd, cd_score = succ[:, s:] & finite, np.where(finite, score[:, s:], -np.inf)
    cd_best = best_sample(-cd_score[:, 1:], np.ones(cd[:, 1:].shape, bool))
    rep["goal_conditioned"] = {
        "noise_rad2": DEFAULT_COND_NOISE,
        "success_rate_mean_trajectory": float(cd[:, 0].mean()),
        "success_rate_samples": float(cd[:, 1:].mean()),
        "success_rate_per_target": [float(x) for x in cd[:, 1:].mean(1)],
        "targets_with_a_successful_sample": float(np.mean(cd[:, 1:].any(1))),
        # Index into the conditioned samples (0 .. S-1) of the best one per target.
        "best_sample_index": [int(x) for x in cd_best],
        "best_sample_valid": [bool(cd[i, 1 + j]) for i, j in enumerate(cd_best)]}
  return rep


# ----------------------------------------------------------------------------------------
# The lab's files.


def lab_files_report(folder=None, *, key: jax.Array, num_samples: int = 200,
                     num_steps: int = 100, out_dir=None, space: str = "joint") -> tuple[dict, list]:
  """Counts sound/corrupt lab files, start/end poses, sample statistics.

  Returns:
    ``(report dict, sound records)``.
  """
  s = _promp.load_lab_promps(folder, space=space)
  rep = {"folder": s.folder, "num_files": s.num_files, "num_sound": len(s.sound),
         "num_corrupt": len(s.corrupt), "corrupt": s.corrupt}
  if space != "joint" or not s.sound:
    return rep, list(s.sound)
  mean, s1, v1 = s.stacked()
  phi = basis_matrix_np(num_steps)
  traj = np.einsum("tb,fdb->ftd", phi, mean)  # (F, T, D)
  sd = np.sqrt(np.einsum("tb,fdb->ftd", phi, v1) ** 2 * s1[:, None, :])
  rep["start_pose"] = {"mean": traj[:, 0].mean(0).tolist(), "min": traj[:, 0].min(0).tolist(),
                       "max": traj[:, 0].max(0).tolist()}
  rep["end_pose"] = {"mean": traj[:, -1].mean(0).tolist(), "min": traj[:, -1].min(0).tolist(),
                     "max": traj[:, -1].max(0).tolist()}
  rep["trajectory_std_max_rad"] = sd.max(axis=(0, 1)).tolist()
  rep["weight_s1"] = _summary(s1)
  # Samples of each sound distribution (exact, rank 1 per DoF).
  dists = WeightDistribution(jnp.asarray(mean.reshape(len(mean), -1), jnp.float32),
                             jnp.asarray(np.stack([p.weight_cov() for p in s.sound]),
                                         jnp.float32))
  keys = jax.random.split(key, len(mean))
  phi_j = basis_matrix(num_steps)
  ys = np.asarray(jax.jit(jax.vmap(lambda dd, k: sample_trajectories(dd, phi_j, num_samples,
                                                                     key=k)))(dists, keys))
  inside = (ys >= PANDA_Q_MIN) & (ys <= PANDA_Q_MAX)  # (F, S, T, D)
  rep["samples_per_file"] = num_samples
  rep["fraction_samples_within_joint_limits"] = float(np.all(inside, axis=(2, 3)).mean())
  rep["fraction_samples_within_joint_limits_per_joint"] = np.all(inside, axis=2).mean(
      axis=(0, 1)).tolist()
  tol = 0.02  # rad
  rep["fraction_samples_within_joint_limits_tol_0.02"] = float(np.all(
      (ys >= PANDA_Q_MIN - tol) & (ys <= PANDA_Q_MAX + tol), axis=(2, 3)).mean())
  rep["sample_vs_predicted_std_max_abs_diff_rad"] = float(np.abs(ys.std(1) - sd).max())
  if out_dir is not None:
    rep["plots"] = [_plot_lab_fans(out_dir, traj, sd, ys, [p.name for p in s.sound])]
  return rep, list(s.sound)


# ----------------------------------------------------------------------------------------
# Plots (host side, matplotlib Agg).


def _plot_lab_fans(out_dir, traj, sd, ys, names, which=(0, 10, 40, 80)):
  plt = _plots.plt()
  which = [i for i in which if i < len(traj)]
  fig, axes = plt.subplots(len(which), 7, figsize=(21, 2.6 * len(which)), squeeze=False)
  z = np.linspace(0, 1, traj.shape[1])
  for r, i in enumerate(which):
    for j in range(7):
      ax = axes[r, j]
      for y in ys[i, :20, :, j]:
        ax.plot(z, y, color="0.7", lw=0.5)
      ax.fill_between(z, traj[i, :, j] - 2 * sd[i, :, j], traj[i, :, j] + 2 * sd[i, :, j],
                      alpha=0.3, color="C0")
      ax.plot(z, traj[i, :, j], color="C0")
      ax.axhline(PANDA_Q_MIN[j], color="C3", lw=0.5, ls="--")
      ax.axhline(PANDA_Q_MAX[j], color="C3", lw=0.5, ls="--")
      if r == 0:
        ax.set_title(JOINT_NAMES[j])
      if j == 0:
        ax.set_ylabel(f"file {names[i]}\nrad")
      if r == len(which) - 1:
        ax.set_xlabel("phase z")
  fig.suptitle("Lab ProMPs (joint space): mean +- 2 sigma, 20 samples (grey), joint limits (red)")
  return _plots.save(fig, pathlib.Path(out_dir) / "promp_lab_fans.png")


def _plot_demo_set(out_dir, name, q_grid, mask, full, blk, ll_f, ll_b, ok, num_steps):
  plt = _plots.plt()
  phi = basis_matrix(num_steps)
  g = 0
  mean = np.asarray(trajectory_mean(jax.tree.map(lambda x: x[g], full), phi))
  sd = np.sqrt(np.maximum(np.diagonal(np.asarray(trajectory_step_cov(
      jax.tree.map(lambda x: x[g], full), phi)), axis1=1, axis2=2), 0))
  z = np.linspace(0, 1, num_steps)
  fig, axes = plt.subplots(1, 7, figsize=(21, 3))
  qg = np.asarray(q_grid[g])[mask[g]]
  for j in range(7):
    ax = axes[j]
    for y in qg[:, :, j]:
      ax.plot(z, y, color="0.5", lw=0.7)
    ax.fill_between(z, mean[:, j] - 2 * sd[:, j], mean[:, j] + 2 * sd[:, j], alpha=0.3)
    ax.plot(z, mean[:, j], color="C0")
    ax.set_title(JOINT_NAMES[j])
    ax.set_xlabel("phase z")
  fig.suptitle(f"{name}: target 0, demos (grey) and the joint-coupled ProMP mean +- 2 sigma")
  p1 = _plots.save(fig, pathlib.Path(out_dir) / f"promp_{name}_fan.png")
  fig, ax = plt.subplots(figsize=(5, 4))
  lf, lb = np.asarray(ll_f)[ok], np.asarray(ll_b)[ok]
  fin = np.isfinite(lf) & np.isfinite(lb)
  lf, lb = lf[fin], lb[fin]
  ax.scatter(lb, lf, s=6)
  lo, hi = np.percentile(np.concatenate([lf, lb]), [1, 99]) if lf.size else (0, 1)
  ax.plot([lo, hi], [lo, hi], "k--", lw=0.8)
  ax.set_xlim(lo, hi)
  ax.set_ylim(lo, hi)
  ax.set_xlabel("held-out log-lik (sum of per-step marginals), per-DoF")
  ax.set_ylabel("held-out log-lik, joint-coupled")
  ax.set_title(f"{name}: joint coupling (leave-one-out)")
  p2 = _plots.save(fig, pathlib.Path(out_dir) / f"promp_{name}_coupling.png")
  return [p1, p2]


# ----------------------------------------------------------------------------------------
# Entry point.


def _sim_function(name: str):
  """``jaxpick.sim.<name>`` when the simulation package provides it, else ``None``."""
  try:
    from jaxpick import sim
  except ImportError:
    return None
  return getattr(sim, name, None)


def default_validate_fn():
  """``jaxpick.sim.validate`` when the simulation package provides it, else ``None``."""
  return _sim_function("validate")


def default_goal_config_fn():
  """``jaxpick.sim.goal_configuration`` when the simulation package provides it, else ``None``."""
  return _sim_function("goal_configuration")


def promp_report(data_dir=None, demos=None, out_dir="runs/promp", *, seed: int = 0,
                 num_samples: int = 64, validate_fn: Callable | None | str = "auto",
                 goal_config_fn: Callable | None | str = "auto", lab_pseudo: bool = True,
                 progress: bool = False) -> dict:
  """Runs the ProMP evaluation and writes ``report.json`` and PNG plots to ``out_dir``.

  Args:
    data_dir: the ``franka_rtp_promp`` folder (default: the bundled data; ``False``, or the
      bundled data absent, skips the lab-file part and says so).
    demos: path of a demonstration ``.npz`` (``jaxpick.sim.load_demos`` format); default
      ``runs/demos/demos.npz`` when it exists, else none; ``False`` skips this part.
    out_dir: output folder.
    seed: root seed (one key per part via ``fold_in``).
    num_samples: samples per target for realism/validation.
    validate_fn: ``(trajectories (K, T, 7), targets (K, 3)) -> success (K,)`` or a dict with
      ``success`` (and optionally ``score``); ``"auto"`` uses ``jaxpick.sim.validate`` if it
      exists; ``None`` skips validation.
    goal_config_fn: IK hook for the goal-conditioned samples (see :func:`demo_set_report`);
      ``"auto"`` uses ``jaxpick.sim.goal_configuration`` if it exists; ``None`` validates
      unconditioned samples only.
    lab_pseudo: also run the demo-set analysis on pseudo-demos drawn from the lab files.
    progress: report each finished part (a bar on a terminal, log lines when piped; see
      :func:`jaxpick._progress.progress`).

  Returns:
    The report dict (also written to ``out_dir/report.json``).
  """
  if isinstance(num_samples, bool) or not isinstance(num_samples, int) or num_samples < 1:
    raise ValueError(f"promp_report: num_samples must be an integer >= 1, got {num_samples!r}")
  if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
    raise ValueError(f"promp_report: seed must be an integer >= 0, got {seed!r}")
  out_dir = pathlib.Path(out_dir)
  os.makedirs(out_dir, exist_ok=True)
  root = jax.random.key(seed)
  if validate_fn == "auto":
    validate_fn = default_validate_fn()
  if goal_config_fn == "auto":
    goal_config_fn = default_goal_config_fn()
  if data_dir is None:
    from jaxpick._paths import data_path
    data_dir = data_path("franka_rtp_promp", required=False)
    if data_dir is None:
      print("jaxpick: the research group's ProMP files (franka_rtp_promp) were not found; "
            "the lab-file part of the ProMP report is skipped.")
  rep = {"backend": jax.default_backend(), "device": str(jax.devices()[0])}
  t0 = time.perf_counter()
  from jaxpick._progress import progress as _progress
  bar = _progress(total=4, desc="ProMP report", unit="parts", enabled=progress)

  def done(part: str) -> None:
    bar.set_postfix(done=part, s=f"{time.perf_counter() - t0:.0f}")
    bar.update(1)

  records = []
  if data_dir:  # None (not found) or False: skip the lab files
    data_dir = pathlib.Path(data_dir)
    lab, records = lab_files_report(data_dir / "joint_space", key=jax.random.fold_in(root, 0),
                                    out_dir=out_dir)
    rep["lab_joint_space"] = lab
    if (data_dir / "task_space").is_dir():
      rep["lab_task_space"], _ = lab_files_report(data_dir / "task_space", space="task",
                                                  key=jax.random.fold_in(root, 1))
  done("lab files")
  if lab_pseudo and records:
    q, n, cid, tid = pseudo_demos(records, key=jax.random.fold_in(root, 2))
    targets = None
    if validate_fn is not None:
      from jaxpick.sim import forward_kinematics
      phi = basis_matrix_np(2)
      end = np.stack([r.mean @ phi[-1] for r in records])  # mean final pose per file
      targets = np.asarray(forward_kinematics(jnp.asarray(end, jnp.float32)))[tid]
    rep["lab_resampled"] = demo_set_report(
        q, n, cid, tid, key=jax.random.fold_in(root, 3), num_samples=num_samples,
        name="lab_resampled", out_dir=out_dir, targets=targets, validate_fn=validate_fn,
        goal_config_fn=goal_config_fn)
  done("lab resampled")
  if demos is None and pathlib.Path("runs/demos/demos.npz").is_file():
    demos = "runs/demos/demos.npz"
  if demos:  # None (none found) or False: no demonstration part
    from jaxpick.sim import load_demos
    dd = load_demos(demos)
    rep["sim_demos"] = demo_set_report(
        dd["q"], dd["length"], dd["cluster_id"], dd["target_id"],
        key=jax.random.fold_in(root, 4), num_samples=num_samples, name="sim_demos",
        out_dir=out_dir, targets=dd.get("goal_pos", dd["target_pos"]), validate_fn=validate_fn,
        goal_config_fn=goal_config_fn)
    rep["sim_demos"]["path"] = str(demos)
  done("simulated demos")
  rep["validation_hook"] = ("jaxpick.sim.validate" if validate_fn is default_validate_fn()
                            and validate_fn is not None else
                            ("custom" if validate_fn is not None else "none (not available)"))
  rep["seconds"] = time.perf_counter() - t0
  (out_dir / "report.json").write_text(json.dumps(rep, indent=1, default=_json_default))
  done("report.json")
  bar.close()
  return rep


def format_promp_report(rep: dict) -> str:
  """A readable summary of a :func:`promp_report` result (what ``scripts/eval_promp.py`` prints)."""
  lines = [f"backend {rep['backend']} ({rep['device']}), {rep['seconds']:.1f} s"]
  if "lab_joint_space" not in rep:
    lines.append("lab joint-space files: not found (skipped)")
  else:
    lab = rep["lab_joint_space"]
    lines.append(f"lab joint-space files: {lab['num_sound']} sound, {lab['num_corrupt']} corrupt "
          f"{sorted(lab['corrupt'], key=int)}")
    for k in ("start_pose", "end_pose"):
      lines.append(f"  {k} mean: " + " ".join(f"{v:+.2f}" for v in lab[k]["mean"]))
    lines.append("  samples inside the joint limits: "
          f"{lab['fraction_samples_within_joint_limits']:.3f}"
          " (per joint "
          f"{[round(v, 3) for v in lab['fraction_samples_within_joint_limits_per_joint']]})")
  for part in ("lab_resampled", "sim_demos"):
    if part not in rep:
      continue
    r = rep[part]
    c, k = r["coupling"], r["conditioning"]
    lines.append(f"{part}: {r['num_demos']} demos, {r['num_targets']} targets")
    lines.append(f"  reconstruction RMSE mean {r['reconstruction_rmse_rad']['mean']:.2e} rad, "
          f"max {r['reconstruction_rmse_rad']['max']:.2e}")
    lines.append(f"  KL(LOO || full) weight space median {r['loo_kl_full']['median']:.3f}, "
          f"trajectory steps median {r['loo_kl_full_trajectory_steps']['median']:.3f}")
    lines.append(f"  coupling: KL(full || per-DoF) median {c['kl_full_vs_per_dof']['median']:.3f}; "
          "held-out log-lik gain median "
          f"{c['heldout_loglik_gain_full_minus_per_dof']['median']:.2f}"
          f"; nearest-demo RMSE of samples full {c['sample_nearest_demo_rmse_full']['mean']:.4f}"
          f" vs per-DoF {c['sample_nearest_demo_rmse_per_dof']['mean']:.4f} rad")
    lines.append(f"  conditioning on the held-out final pose: end error max "
          f"{k['final_config_error_max_rad']['max']:.2e} rad; held-out RMSE "
          f"{k['heldout_rmse_conditioned_rad']['mean']:.4f} (conditioned) vs "
          f"{k['heldout_rmse_unconditioned_rad']['mean']:.4f} rad")
    if "validation" in r:
      v = r["validation"]
      lines.append(f"  validation: success of samples {v['success_rate_samples']:.3f}, mean "
            f"trajectory {v['success_rate_mean_trajectory']:.3f}")
      if "goal_conditioned" in v:
        c = v["goal_conditioned"]
        lines.append(f"  goal-conditioned: success of samples {c['success_rate_samples']:.3f}, "
                     f"mean {c['success_rate_mean_trajectory']:.3f}, targets with a valid sample "
                     f"{c['targets_with_a_successful_sample']:.3f} (IK residual max "
                     f"{v['goal_config_residual_m']['max'] * 1e3:.1f} mm)")
  lines.append(f"validation hook: {rep['validation_hook']}")
  return "\n".join(lines)


def _json_default(o):
  if isinstance(o, (np.floating, np.integer)):
    return o.item()
  if isinstance(o, np.ndarray):
    return o.tolist()
  raise TypeError(f"not JSON serialisable: {type(o)}")
