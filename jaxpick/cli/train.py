"""Trains the GAT scheduler (thin wrapper over ``jaxpick.train.train_and_evaluate``).

With no arguments it trains the default model (``configs/default.json``), an ensemble of 5
seeds, on the bundled real data into ``runs/gat`` (members in ``runs/gat/model_k``), choosing
each member's checkpoint on a holdout part of the training split and reporting the ensemble on
the validation split beside min-max, easiness and random.

Run a second time with the same --workdir and config, it resumes where it stopped (and says
from which checkpoint); the result is that of an uninterrupted run.

Examples (``jaxpick-train`` or ``python scripts/train_gat.py``):
  jaxpick-train
  jaxpick-train --config listwise.json --ensemble 1 --workdir runs/gat_pl
  jaxpick-train --set epochs=10 --set learning_rate=1e-3
  jaxpick-train --sweep 0-24 --workdir runs/gat_sweep   # docs/gat.md tables
  jaxpick-train --data my_train.json --unripe my_unripe.json \\
      --val-data my_val.json --val-unripe my_unripe.json
"""

import argparse
import json
import pathlib

from jaxpick.cli._common import command, make_parser, positive_int


def _seed_range(text: str) -> range:
  a, sep, b = text.partition("-")
  try:
    lo, hi = int(a), int(b)
  except ValueError:
    raise argparse.ArgumentTypeError(f"expected A-B (two seeds, e.g. 0-24), got {text!r}") from None
  if not sep or lo < 0 or hi < lo:
    raise argparse.ArgumentTypeError(f"expected A-B with 0 <= A <= B, got {text!r}")
  return range(lo, hi + 1)


def parser() -> argparse.ArgumentParser:
  ap = make_parser("jaxpick-train", __doc__)
  ap.add_argument("--config", default="default.json",
                  help="JSON config file, or the name of a shipped one (configs/: default, "
                       "tiny, listwise, pick, first, easiness, order_class, source)")
  ap.add_argument("--workdir", default="runs/gat", help="output folder")
  ap.add_argument("--data", help="COCO instances for training (default: bundled train split)")
  ap.add_argument("--unripe", help="unripe detections of --data (default: none)")
  ap.add_argument("--val-data", help="COCO instances to report on (default: bundled val split)")
  ap.add_argument("--val-unripe", help="unripe detections of --val-data (default: none)")
  ap.add_argument("--ensemble", type=positive_int, default=5, metavar="N",
                  help="train N models (seeds seed..seed+N-1, each in WORKDIR/model_k) and order "
                       "by their mean score (1 = a single model in WORKDIR)")
  ap.add_argument("--sweep", metavar="A-B", type=_seed_range,
                  help="train single models for seeds A..B (into WORKDIR/seed_S) and report "
                       "mean/sd over seeds and ensembles of 5 consecutive seeds (sweep.json)")
  ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                  help="override a config field (JSON value), repeatable")
  return ap


def run(argv=None) -> dict:
  ap = parser()
  args = ap.parse_args(argv)
  from jaxpick.train import format_report, load_config, train_and_evaluate, train_ensemble
  over = list(args.set)
  for flag, key in ((args.data, "train_instances"), (args.unripe, "train_unripe"),
                    (args.val_data, "val_instances"), (args.val_unripe, "val_unripe")):
    if flag:
      over.append(f"{key}={json.dumps(flag)}")
  config = load_config(args.config, over)
  if args.sweep:
    from jaxpick.train import seed_sweep
    out = seed_sweep(config, args.workdir, args.sweep)
    for name in ("single", "pick_one", "ensemble"):
      if out[name]:
        print(name, {q: f"{v['mean']:.3f} +- {v['sd']:.3f}" for q, v in out[name].items()})
    for k, v in out["baselines"].items():
      print(k, {q: round(x, 3) for q, x in v.items() if not q.endswith("_sd")})
    print(f"wrote {pathlib.Path(args.workdir) / 'sweep.json'}")
    return out
  if args.ensemble > 1:
    report = train_ensemble(config, args.workdir, args.ensemble)
  else:
    report = train_and_evaluate(config, args.workdir)
  report.pop("params", None)
  print()
  print(format_report(report))
  print(f"report: {pathlib.Path(args.workdir) / 'report.json'}")
  return report


main = command(run, "jaxpick-train")


if __name__ == "__main__":
  import sys
  sys.exit(main())
