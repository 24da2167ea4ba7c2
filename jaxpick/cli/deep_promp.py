"""Deep ProMP, leave-one-cluster-out: goal -> weight distribution, against the nearest demo ProMP.

Usage:
  python scripts/eval_deep_promp.py [--demos runs/demos/demos.npz] [--out runs/deep_promp]
      [--steps 1500] [--hidden 64 64] [--rank 4] [--seed 0]

For each of the five simulated clusters, a :class:`jaxpick.promp.deep.DeepProMP` is trained
on the ProMPs fitted to the other four clusters' targets (input: the pre-grasp goal
position). It is then scored on the held-out cluster's targets against their own fitted
ProMPs: the summed per-step trajectory KL, and the tcp error of the predicted mean's end. The
baseline is the ProMP of the nearest training target, which is what
:func:`jaxpick.pipeline.plan_reach` uses. Writes ``<out>/report.json`` and
``<out>/deep_promp.png``.
"""

import json
import pathlib
import time

from jaxpick.cli._common import command, make_parser, nonnegative_int, positive_int


def parser():
  ap = make_parser("jaxpick-deep-promp", __doc__)
  ap.add_argument("--demos", default=None, help="demonstration .npz (default: "
                  "runs/demos/demos.npz if it exists, else generated)")
  ap.add_argument("--out", default="runs/deep_promp", help="output folder")
  ap.add_argument("--steps", type=positive_int, default=1500, help="training steps per fold")
  ap.add_argument("--hidden", type=positive_int, nargs="+", default=[64, 64],
                  help="MLP hidden widths")
  ap.add_argument("--rank", type=positive_int, default=4, help="low-rank covariance factors")
  ap.add_argument("--seed", type=nonnegative_int, default=0, help="root seed")
  ap.add_argument("--samples", type=nonnegative_int, default=16,
                  help="samples per reach for the validated comparison (0: skip it)")
  return ap


def run(argv=None) -> dict:
  a = parser().parse_args(argv)
  if a.demos is not None and not pathlib.Path(a.demos).is_file():
    raise FileNotFoundError(f"--demos: {a.demos}: no such file (a jaxpick-demos .npz)")
  import jax
  import jax.numpy as jnp
  import numpy as np

  from jaxpick import pipeline, promp, sim
  from jaxpick.sim import load_or_make_demos
  from jaxpick.promp import deep
  out = pathlib.Path(a.out)
  out.mkdir(parents=True, exist_ok=True)
  t_start = time.perf_counter()
  demos, where = load_or_make_demos(a.demos)
  lib = pipeline.fit_library(demos)
  cluster = np.array([k[0] for k in lib.keys])
  phi = promp.basis_matrix_np(deep.DEFAULT_PHASES)
  marg = deep.step_marginals(promp.WeightDistribution(lib.mean, lib.cov), phi)
  phi_end = promp.basis_matrix_np(phase=np.array([1.0]))[0]

  def end_error(means, goals):
    q_end = np.einsum("b,ndb->nd", phi_end, np.asarray(means).reshape(len(goals), 7, -1))
    tcp = np.asarray(sim.forward_kinematics(jnp.asarray(q_end, jnp.float32)))
    return np.linalg.norm(tcp - goals, axis=1)

  model = deep.DeepProMP(hidden=tuple(a.hidden), rank=a.rank)
  rows, curves = [], {}
  for held in sorted(set(cluster.tolist())):
    tr, te = cluster != held, cluster == held
    t0 = time.perf_counter()
    fit = deep.fit_deep_promp(lib.goals[tr], promp.WeightDistribution(lib.mean[tr], lib.cov[tr]),
                              key=jax.random.key(a.seed), steps=a.steps, model=model)
    pred = fit.predict(lib.goals[te])
    kl_deep = np.asarray(deep.trajectory_kl((marg.mean[te], marg.cov[te]), pred, phi))
    idx_tr = np.flatnonzero(tr)
    near = idx_tr[np.argmin(np.linalg.norm(lib.goals[te][:, None] - lib.goals[tr][None], axis=-1),
                            axis=1)]
    with jax.enable_x64(True):
      kl_nn = np.asarray(deep.trajectory_kl(
          (marg.mean[te], marg.cov[te]),
          promp.WeightDistribution(jnp.asarray(lib.mean[near]), jnp.asarray(lib.cov[near])), phi))
    kl_train = np.asarray(deep.trajectory_kl((marg.mean[tr], marg.cov[tr]),
                                             fit.predict(lib.goals[tr]), phi))
    row = {"held_out_cluster": held, "n_train": int(tr.sum()), "n_test": int(te.sum()),
           "train_kl_median": float(np.median(kl_train)),
           "test_kl_median_deep": float(np.median(kl_deep)),
           "test_kl_median_nearest": float(np.median(kl_nn)),
           "test_kl_mean_deep": float(np.mean(kl_deep)),
           "test_kl_mean_nearest": float(np.mean(kl_nn)),
           "deep_better_fraction": float(np.mean(kl_deep < kl_nn)),
           "end_error_median_m_deep": float(np.median(end_error(pred.mean, lib.goals[te]))),
           "end_error_median_m_nearest": float(np.median(end_error(lib.mean[near],
                                                                   lib.goals[te]))),
           "seconds": round(time.perf_counter() - t0, 1)}
    if a.samples:
      # Goal-conditioned reaches to every berry of the held-out plant, validated with it, from
      # the train-only library (nearest target) and from the deep ProMP's predictions.
      plant = sim.make_cluster(int(held))
      q_view = pipeline.view_configuration(plant.berries)
      goals = np.stack([pipeline.pregrasp_goal(b)[0] for b in plant.berries])
      dp = fit.predict(goals)
      libs = {"nearest": pipeline.library_from_distributions(
                  lib.goals[tr], lib.mean[tr], lib.cov[tr]),
              "deep": pipeline.library_from_distributions(goals, np.asarray(dp.mean),
                                                          np.asarray(dp.cov))}
      for name, L in libs.items():
        plans = [pipeline.plan_reach(L, b, q_start=q_view, key=jax.random.key(i), plant=plant,
                                     num_samples=a.samples) for i, b in enumerate(plant.berries)]
        row[f"reach_success_{name}"] = float(np.mean([p.success for p in plans]))
        row[f"reach_valid_samples_{name}"] = float(np.mean([p.num_valid / p.num_samples
                                                            for p in plans]))
    rows.append(row)
    curves[held] = fit.history
    print(json.dumps(row), flush=True)
  rep = {"demos": where, "targets": len(lib), "model": {"hidden": list(a.hidden),
                                                        "rank": a.rank, "steps": a.steps},
         "phases": deep.DEFAULT_PHASES, "obs_noise_rad2": deep.DEFAULT_OBS_NOISE,
         "backend": jax.default_backend(), "rows": rows,
         "seconds": round(time.perf_counter() - t_start, 1)}
  import matplotlib
  matplotlib.use("Agg")
  import matplotlib.pyplot as plt
  fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(11, 4))
  for held, h in curves.items():
    s, l = zip(*h)
    ax1.plot(s, l, label=f"without cluster {held}")
  ax1.set_yscale("log")
  ax1.set_xlabel("Adam step")
  ax1.set_ylabel("mean per-step KL (training targets)")
  ax1.legend()
  x = np.arange(len(rows))
  ax2.bar(x - 0.2, [r["test_kl_median_nearest"] for r in rows], 0.4, label="nearest demo ProMP")
  ax2.bar(x + 0.2, [r["test_kl_median_deep"] for r in rows], 0.4, label="deep ProMP")
  ax2.set_xticks(x, [f"cluster {r['held_out_cluster']}" for r in rows])
  ax2.set_ylabel("held-out trajectory KL, median")
  ax2.legend()
  fig.tight_layout()
  fig.savefig(out / "deep_promp.png", dpi=80)
  plt.close(fig)
  rep["plot"] = str(out / "deep_promp.png")
  (out / "report.json").write_text(json.dumps(rep, indent=1))
  print(f"{'held out':>8} {'KL deep':>8} {'KL nearest':>10} {'deep better':>11} "
        f"{'end err deep':>12} {'end err nearest':>15} {'valid samples deep / nearest':>29}")
  for r in rows:
    valid = (f"{r['reach_valid_samples_deep']:.3f} / {r['reach_valid_samples_nearest']:.3f}"
             if "reach_valid_samples_deep" in r else "-")
    print(f"{r['held_out_cluster']:>8} {r['test_kl_median_deep']:>8.1f} "
          f"{r['test_kl_median_nearest']:>10.1f} {r['deep_better_fraction']:>11.2f} "
          f"{r['end_error_median_m_deep'] * 1e3:>9.1f} mm "
          f"{r['end_error_median_m_nearest'] * 1e3:>12.1f} mm {valid:>29}")
  print(f"report: {out / 'report.json'} ({rep['seconds']} s)")
  return rep


main = command(run, "jaxpick-deep-promp")


if __name__ == "__main__":
  import sys
  sys.exit(main())
