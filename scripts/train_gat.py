#!/usr/bin/env python
"""Trains the GAT scheduler (thin wrapper over ``jaxpick.train.train_and_evaluate``).

With no arguments it trains the default model (``configs/default.json``): the sequential
(next-pick) GAT, an ensemble of members trained together, on all of the bundled train + val
scenes, into ``runs/gat``. ``--cv K`` runs grouped K-fold cross-validation instead (folds keep
near-duplicate scenes together) and prints the table with the baselines (rules, min-max with
and without unripe berries, easiness, random, the LightGBM ranker where installed).

Static (one-shot) configs (``configs/static.json``, ``configs/listwise.json``, ...) train an
ensemble of separate runs (members in ``WORKDIR/model_k``) with early stopping on a holdout of
the training split and report on the validation split.

Examples:
  python scripts/train_gat.py
  python scripts/train_gat.py --cv 10 --workdir runs/gat_cv
  python scripts/train_gat.py --config configs/static.json --workdir runs/gat_static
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
  ap.add_argument("--ensemble", type=int, default=None, metavar="N",
                  help="N models: for a sequential config the members trained together "
                       "(default: the config's members); for a static config N runs (seeds "
                       "seed..seed+N-1, each in WORKDIR/model_k) ordered by their mean score "
                       "(default 5; 1 = a single model in WORKDIR)")
  ap.add_argument("--cv", type=int, metavar="K",
                  help="grouped K-fold cross-validation of a sequential config over train + val "
                       "(near-duplicate scenes never span folds), with the baselines; writes "
                       "WORKDIR/cv.json")
  ap.add_argument("--ablate", action="store_true",
                  help="with --cv: the ablation table of docs/gat.md (jaxpick.train.ABLATIONS), "
                       "written to WORKDIR/ablations.json")
  ap.add_argument("--beam", type=int, metavar="W",
                  help="beam width of the sequential decoder (default: the config's)")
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
  if config.sequential:
    return _sequential(config, args)
  if args.cv:
    ap.error("--cv needs a sequential config (sequential=true), e.g. the default")
  if args.ensemble is None:
    args.ensemble = 5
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


def _sequential(config, args):
  from jaxpick.train import cross_validate, format_cv, train_sequential_run
  if args.ensemble is not None:
    config = config.replace(members=args.ensemble)
  if args.beam is not None:
    config = config.replace(beam_width=args.beam)
  workdir = pathlib.Path(args.workdir)
  if args.ablate:
    from jaxpick.train import ablation_table
    if not args.cv:
      raise SystemExit("train_gat.py: --ablate needs --cv K")
    table = ablation_table(config, k=args.cv, progress=lambda m: print(m, flush=True))
    workdir.mkdir(parents=True, exist_ok=True)
    (workdir / "ablations.json").write_text(json.dumps(table))
    print(format_cv(table["_first"]))
    print(f"wrote {workdir / 'ablations.json'}")
    return 0
  if args.cv:
    report = cross_validate(config, k=args.cv, progress=lambda m: print(m, flush=True))
    workdir.mkdir(parents=True, exist_ok=True)
    (workdir / "cv.json").write_text(json.dumps({"config": config.to_dict(), **report}))
    print()
    print(format_cv(report))
    print(f"wrote {workdir / 'cv.json'}")
    return 0
  report = train_sequential_run(config, workdir, progress=print)
  print(f"trained {config.members} member(s) on {report['train_scenes']} scenes in "
        f"{report['train_seconds']:.0f} s")
  if report["val"] is None:
    print(report["note"])
  else:
    from jaxpick.train import format_split
    print(format_split(report["val"]))
  print(f"report: {workdir / 'report.json'}")
  return 0


if __name__ == "__main__":
  sys.exit(main())
