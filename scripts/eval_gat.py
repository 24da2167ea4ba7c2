#!/usr/bin/env python
"""Evaluates a trained GAT checkpoint on a COCO (or VIA) data set; writes metrics.json + plots.

Example:
  python scripts/eval_gat.py --checkpoint runs/gat --data ../shared/data/strawberry_scheduling/instances_val.json \\
      --unripe ../shared/data/strawberry_scheduling/unripe.json --out runs/gat_eval
"""

import argparse
import json
import sys


def main(argv=None):
  ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
  ap.add_argument("--checkpoint", required=True,
                  help="training work dir (or its checkpoints/); an ensemble work dir "
                       "(model_0, model_1, ...) is evaluated as the ensemble")
  ap.add_argument("--data", required=True, help="COCO instances JSON (or VIA 2.x JSON)")
  ap.add_argument("--unripe", help="unripe detections (the real data's unripe.json)")
  ap.add_argument("--out", required=True, help="output folder")
  ap.add_argument("--format", choices=("coco", "via"), default="coco")
  ap.add_argument("--no-plots", action="store_true")
  args = ap.parse_args(argv)
  from jaxpick.data import load_coco, load_via
  from jaxpick.train import evaluate_checkpoint
  scenes = load_coco(args.data, args.unripe) if args.format == "coco" else load_via(args.data)
  out = evaluate_checkpoint(args.checkpoint, scenes, args.out, plots=not args.no_plots)
  keys = ("first_pick_accuracy", "precision", "recall", "diagonal", "kendall_tau")
  print(json.dumps({k: round(out[k], 4) for k in keys}))
  for name in ("min_max", "easiness", "random_shuffled"):
    print(name, json.dumps({k: round(out["baselines"][name][k], 4) for k in keys}))
  print(f"wrote {args.out}/metrics.json")
  return 0


if __name__ == "__main__":
  sys.exit(main())
