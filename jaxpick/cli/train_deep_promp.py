"""Trains the d-PMP (eye-in-hand image + target box -> ProMP weight distribution).

  jaxpick-train-deep-promp [--config deep_promp.json] [--set key=value ...]
      [--data runs/deep_promp_data/views.npz] [--workdir runs/deep_promp_train]

Config: a JSON file (``configs/deep_promp.json`` by default, ``deep_promp_tiny.json`` for a
smoke run) with ``--set key=value`` overrides (fields: ``jaxpick.dpmp.image_train.
DeepProMPConfig``). The resolved config is written to ``<workdir>/config.json``; Orbax
checkpoints ``latest`` and ``best`` go to ``<workdir>/checkpoints``; a work directory with a
``latest`` checkpoint is resumed (with the same config). ``<workdir>/metrics.json`` holds the
training history. The data set comes from ``jaxpick-deep-promp-data``.
"""

import json
import pathlib
import time

from jaxpick.cli._common import command, make_parser

DEFAULT_DATA = "runs/deep_promp_data/views.npz"


def parser():
  ap = make_parser("jaxpick-train-deep-promp", __doc__)
  ap.add_argument("--config", default="deep_promp.json",
                  help="config file (a path, or the name of one in configs/)")
  ap.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                  help="override a config field (repeatable)")
  ap.add_argument("--data", default=None,
                  help=f"image demonstration set (default: the config's dataset, else "
                  f"{DEFAULT_DATA})")
  ap.add_argument("--workdir", default="runs/deep_promp_train", help="checkpoints and config")
  return ap


def run(argv=None) -> dict:
  a = parser().parse_args(argv)
  from jaxpick.dpmp import image_dataset, image_train
  cfg = image_train.load_config(a.config, a.overrides)
  data_path = a.data or cfg.dataset or DEFAULT_DATA
  data = image_dataset.load_dataset(data_path)
  t0 = time.perf_counter()
  fit = image_train.train(cfg, data, a.workdir, log=lambda s: print(s, flush=True))
  metrics = {"data": str(data_path), "best_step": fit.best_step,
             "history": [list(h) for h in fit.history],
             "seconds": round(time.perf_counter() - t0, 1)}
  out = pathlib.Path(a.workdir) / "metrics.json"
  out.write_text(json.dumps(metrics, indent=1))
  print(f"best step {fit.best_step}, {metrics['seconds']} s; wrote {out}", flush=True)
  return metrics


main = command(run, "jaxpick-train-deep-promp")


if __name__ == "__main__":
  import sys
  sys.exit(main())
