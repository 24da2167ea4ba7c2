"""Evaluates a trained GAT checkpoint on a COCO (or VIA) data set; writes metrics.json + plots.

Example (``jaxpick-eval`` or ``python scripts/eval_gat.py``):
  jaxpick-eval --checkpoint runs/gat \\
      --data ../shared/data/strawberry_scheduling/instances_val.json \\
      --unripe ../shared/data/strawberry_scheduling/unripe.json --out runs/gat_eval
"""

import json

from jaxpick.cli._common import command, make_parser


def parser():
  ap = make_parser("jaxpick-eval", __doc__)
  ap.add_argument("--checkpoint", required=True,
                  help="training work dir (or its checkpoints/); an ensemble work dir "
                       "(model_0, model_1, ...) is evaluated as the ensemble")
  ap.add_argument("--data", required=True, help="COCO instances JSON (or VIA 2.x JSON)")
  ap.add_argument("--unripe", help="unripe detections (the real data's unripe.json)")
  ap.add_argument("--out", required=True, help="output folder")
  ap.add_argument("--format", choices=("coco", "via"), default="coco",
                  help="annotation format of --data")
  ap.add_argument("--no-plots", action="store_true", help="write metrics.json only")
  return ap


def run(argv=None) -> dict:
  args = parser().parse_args(argv)
  if args.format == "via" and args.unripe:
    raise ValueError("--unripe applies to COCO data only (VIA files mark unripe regions "
                     "themselves)")
  import pathlib

  from jaxpick.train import CheckpointError
  if not pathlib.Path(args.checkpoint).exists():   # before the data is read
    raise CheckpointError(f"{args.checkpoint}: no such checkpoint file or folder")
  from jaxpick.data import load_coco, load_via
  from jaxpick.train import evaluate_checkpoint, read_config
  scenes = load_coco(args.data, args.unripe) if args.format == "coco" else load_via(args.data)
  if read_config(args.checkpoint).get("sequential"):
    return _sequential(args, scenes)
  from jaxpick.reports.train import write_evaluation
  out = evaluate_checkpoint(args.checkpoint, scenes)
  write_evaluation(out, args.out, plots=not args.no_plots)
  keys = ("first_pick_accuracy", "precision", "recall", "diagonal", "kendall_tau")
  print(json.dumps({k: round(out[k], 4) for k in keys}))
  for name in ("min_max", "easiness", "random_shuffled"):
    print(name, json.dumps({k: round(out["baselines"][name][k], 4) for k in keys}))
  print(f"wrote {args.out}/metrics.json")
  return out


def _sequential(args, scenes) -> dict:
  """A sequential run: all scenes and the clean ones (no near-duplicate among the scenes the
  run was trained on), beside the baselines; the plots of
  :func:`jaxpick.reports.train.write_sequential_plots` (on all scenes) unless --no-plots."""
  import pathlib

  from jaxpick.train import (evaluate_sequential, format_split, restore_sequential,
                             training_scenes)
  config, params = restore_sequential(args.checkpoint)
  out = evaluate_sequential(config, params, scenes, training_scenes(config))
  ranks = out.pop("ranks")
  d = pathlib.Path(args.out)
  d.mkdir(parents=True, exist_ok=True)
  (d / "metrics.json").write_text(json.dumps(out, indent=1))
  if not args.no_plots:
    from jaxpick.reports.train import record_plots, write_sequential_plots
    out["plots"] = write_sequential_plots(d, split=pathlib.Path(args.data).name,
                                          methods=out["all"], scenes=scenes, gat_ranks=ranks)
    record_plots(d / "metrics.json", out["plots"])
  print(format_split(out))
  print(f"wrote {d / 'metrics.json'}" + ("" if args.no_plots else " and its plots"))
  return out


main = command(run, "jaxpick-eval")


if __name__ == "__main__":   # python -m jaxpick.cli.<command>
  raise SystemExit(main())
