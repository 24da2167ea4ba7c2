"""Heuristic report: min-max, easiness and random orders against the human picking order.

  python scripts/report_heuristics.py [--data INSTANCES] [--unripe UNRIPE] [--out runs/heuristics]

Defaults to the bundled real validation split; when the real data is absent, falls back to
synthetic scenes (and says so).
"""

from __future__ import annotations

import argparse
import sys
import time

from jaxpick._paths import DataNotFoundError


def main(argv=None) -> dict:
  p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
  p.add_argument("--data", help="COCO instances file (default: bundled instances_val.json)")
  p.add_argument("--unripe", help="unripe.json (default: the bundled one with --data unset)")
  p.add_argument("--out", default="runs/heuristics", help="output folder")
  p.add_argument("--shuffles", type=int, default=100, help="random tie-breaks to average over")
  p.add_argument("--seed", type=int, default=0)
  p.add_argument("--synthetic-scenes", type=int, default=120,
                 help="scenes to generate when the real data is absent")
  args = p.parse_args(argv)

  from jaxpick import data
  from jaxpick.schedule import report

  t0 = time.perf_counter()
  if args.data:
    scenes = data.load_coco(args.data, args.unripe)
    name = args.data
  else:
    try:
      inst, unripe = data.real_data_paths("val")
      scenes = data.load_coco(inst, args.unripe or unripe)
      name = "val"
    except DataNotFoundError as e:
      from jaxpick.data import synthetic
      print(f"NOTE: the real data set is absent ({e}).\n"
            f"Falling back to {args.synthetic_scenes} SYNTHETIC scenes: the figures below are "
            "not the real validation figures.", file=sys.stderr)
      scenes = synthetic.generate_scenes(args.synthetic_scenes, seed=args.seed)
      name = "synthetic"
  rep = report.heuristic_report(scenes, args.out, n_shuffles=args.shuffles, seed=args.seed,
                                split_name=name)
  print(report.format_report(rep))
  print(f"\nwrote {', '.join(rep['files'])} ({time.perf_counter() - t0:.1f} s)")
  return rep


if __name__ == "__main__":
  main()
