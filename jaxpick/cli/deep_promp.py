"""d-PMP, leave-one-cluster-out: image + target box -> ProMP, against the 3-D-goal MLP, the
nearest demonstrated ProMP and the per-DoF variant.

  jaxpick-deep-promp (or python scripts/eval_deep_promp.py)
      [--data runs/deep_promp_data/views.npz] [--config deep_promp.json] [--set key=value]
      [--out runs/deep_promp] [--samples 16] [--clusters 0 1 2 3 4]

For each held-out cluster, the d-PMP (``--config``) and its per-DoF variant are trained on the
other four clusters' renders (checkpoints in ``<out>/folds``, resumed when present), the
3-D-goal MLP on their goals, and all are scored on the held-out targets
(``jaxpick.dpmp.image_eval``: KL, RMSE, end-point error, validated sample fractions). Writes
``<out>/report.json``, ``<out>/loco.png`` and ``<out>/fan.png``, and prints the table.
"""

import pathlib
import time

from jaxpick.cli._common import command, make_parser, nonnegative_int

DEFAULT_DATA = "runs/deep_promp_data/views.npz"


def parser():
  ap = make_parser("jaxpick-deep-promp", __doc__)
  ap.add_argument("--data", default=DEFAULT_DATA,
                  help="image demonstration set (jaxpick-deep-promp-data)")
  ap.add_argument("--config", default="deep_promp.json", help="d-PMP config")
  ap.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                  help="override a config field (repeatable)")
  ap.add_argument("--out", default="runs/deep_promp", help="output folder")
  ap.add_argument("--samples", type=nonnegative_int, default=16,
                  help="samples per target for the validated fractions (0: skip)")
  ap.add_argument("--clusters", type=nonnegative_int, nargs="+", default=None,
                  help="held-out clusters (default all)")
  ap.add_argument("--mlp-steps", type=nonnegative_int, default=1500,
                  help="Adam steps of the 3-D-goal MLP")
  ap.add_argument("--seed", type=nonnegative_int, default=0, help="seed of samples and MLP")
  ap.add_argument("--figures-only", action="store_true",
                  help="redraw the figures of a finished run in --out (its report.json and "
                  "fold checkpoints; nothing is trained)")
  ap.add_argument("--fan-cluster", type=nonnegative_int, default=None,
                  help="held-out cluster of the fan picture (default: the first evaluated)")
  return ap


def _figures_only(a, cfg, data, out):
  import json

  from jaxpick.dpmp import image_eval, image_train
  from jaxpick.reports import deep_promp as rep_mod
  path = out / "report.json"
  if not path.is_file():
    raise FileNotFoundError(f"--figures-only: {path}: no report of a finished run")
  rep = json.loads(path.read_text())
  rep_mod.plot_loco({"rows": rep["rows"], "folds": rep["folds"]}, rep["summary"],
                    out / "loco.png")
  c = rep["rows"][0]["cluster"] if a.fan_cluster is None else a.fan_cluster
  prep = image_train.prepare(data, geometry=cfg.geometry, num_phases=cfg.num_phases,
                             obs_noise=cfg.obs_noise)
  fit = image_train.train(cfg.replace(held_out_cluster=int(c)), data,
                          out / "folds" / f"fold_{c}" / "image", prep=prep)
  _, _, test = image_train.split_samples(prep, int(c), cfg.val_fraction, cfg.seed)
  fig = image_eval.fan_figure(data, prep, fit, int(test[0]), seed=a.seed)
  rep_mod.plot_fan(fig, out / "fan.png")
  print(f"wrote {out / 'loco.png'} and {out / 'fan.png'}")
  return rep


def run(argv=None) -> dict:
  a = parser().parse_args(argv)
  import jax

  from jaxpick.dpmp import image_dataset, image_eval, image_train
  from jaxpick.reports import deep_promp as rep_mod
  cfg = image_train.load_config(a.config, a.overrides)
  data = image_dataset.load_dataset(a.data)
  out = pathlib.Path(a.out)
  if a.figures_only:
    return _figures_only(a, cfg, data, out)
  t0 = time.perf_counter()
  res = image_eval.evaluate_loco(data, cfg, clusters=a.clusters, num_samples=a.samples,
                                 seed=a.seed,
                                 baseline=image_eval.BaselineConfig(steps=max(a.mlp_steps, 1)),
                                 workdir=out / "folds", log=lambda s: print(s, flush=True))
  summary = image_eval.summarize(res["rows"])
  report = {"data": a.data, "config": cfg.to_dict(), "baseline_mlp_steps": a.mlp_steps,
            "samples": a.samples, "backend": jax.default_backend(), "summary": summary,
            "rows": res["rows"], "folds": res["folds"],
            "seconds": round(time.perf_counter() - t0, 1)}
  rep_mod.write_report(out / "report.json", report)
  rep_mod.plot_loco(res, summary, out / "loco.png")
  if res["figure"] is not None:
    rep_mod.plot_fan(res["figure"], out / "fan.png")
  print(rep_mod.format_table(summary))
  print(f"report: {out / 'report.json'} ({report['seconds']} s)")
  return report


main = command(run, "jaxpick-deep-promp")


if __name__ == "__main__":
  import sys
  sys.exit(main())
