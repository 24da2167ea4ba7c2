#!/usr/bin/env python
"""Trains the GAT scheduler (thin wrapper over ``jaxpick.train.train_and_evaluate``).

With no arguments it trains the default model (``configs/default.json``), an ensemble of 5
seeds, on the bundled real data into ``runs/gat`` (members in ``runs/gat/model_k``), choosing
each member's checkpoint on a holdout part of the training split and reporting the ensemble on
the validation split beside min-max, easiness and random.

Examples:
  python scripts/train_gat.py
  python scripts/train_gat.py --config configs/listwise.json --ensemble 1 --workdir runs/gat_pl
  python scripts/train_gat.py --set epochs=10 --set learning_rate=1e-3
  python scripts/train_gat.py --sweep 0-24 --workdir runs/gat_sweep   # docs/gat.md tables
  python scripts/train_gat.py --data my_train.json --unripe my_unripe.json \\
      --val-data my_val.json --val-unripe my_unripe.json
"""

import argparse
import json
import pathlib
import sys

ROOT = pathlib.Path(__file__).resolve().parents[1]


def main(argv=None):
  ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
  ap.add_argument("--config", default=str(ROOT / "configs" / "default.json"),
                  help="JSON config (default: configs/default.json)")
  ap.add_argument("--workdir", default="runs/gat", help="output folder (default: runs/gat)")
  ap.add_argument("--data", help="COCO instances for training (default: bundled train split)")
  ap.add_argument("--unripe", help="unripe detections of --data")
  ap.add_argument("--val-data", help="COCO instances to report on (default: bundled val split)")
  ap.add_argument("--val-unripe", help="unripe detections of --val-data")
  ap.add_argument("--ensemble", type=int, default=5, metavar="N",
                  help="train N models (seeds seed..seed+N-1, each in WORKDIR/model_k) and order "
                       "by their mean score (default 5; 1 = a single model in WORKDIR)")
  ap.add_argument("--sweep", metavar="A-B",
                  help="train single models for seeds A..B (into WORKDIR/seed_S) and report "
                       "mean/sd over seeds and ensembles of 5 consecutive seeds (sweep.json)")
  ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                  help="override a config field (JSON value), repeatable")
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
    a, b = (int(x) for x in args.sweep.split("-"))
    out = seed_sweep(config, args.workdir, range(a, b + 1))
    for name in ("single", "pick_one", "ensemble"):
      if out[name]:
        print(name, {q: f"{v['mean']:.3f} +- {v['sd']:.3f}" for q, v in out[name].items()})
    for k, v in out["baselines"].items():
      print(k, {q: round(x, 3) for q, x in v.items() if not q.endswith("_sd")})
    print(f"wrote {pathlib.Path(args.workdir) / 'sweep.json'}")
    return 0
  if args.ensemble > 1:
    report = train_ensemble(config, args.workdir, args.ensemble)
  else:
    report = train_and_evaluate(config, args.workdir)
  report.pop("params", None)
  print()
  print(format_report(report))
  print(f"report: {pathlib.Path(args.workdir) / 'report.json'}")
  return 0


if __name__ == "__main__":
  sys.exit(main())
