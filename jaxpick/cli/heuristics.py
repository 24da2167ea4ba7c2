"""Heuristic report: min-max, easiness and random orders against the human picking order.

  jaxpick-heuristics (or python scripts/report_heuristics.py) [--data INSTANCES]
      [--unripe UNRIPE] [--out runs/heuristics]

Defaults to the bundled real validation split; when the real data is absent, falls back to
synthetic scenes (and says so).
"""

from __future__ import annotations

import sys
import time

from jaxpick._paths import DataNotFoundError
from jaxpick.cli._common import command, make_parser, nonnegative_int, positive_int


def parser():
  p = make_parser("jaxpick-heuristics", __doc__)
  p.add_argument("--data", help="COCO instances file (default: bundled instances_val.json)")
  p.add_argument("--unripe", help="unripe.json (default: the bundled one with --data unset)")
  p.add_argument("--out", default="runs/heuristics", help="output folder")
  p.add_argument("--shuffles", type=positive_int, default=100,
                 help="random tie-breaks to average over")
  p.add_argument("--seed", type=nonnegative_int, default=0, help="seed of the random orders")
  p.add_argument("--synthetic-scenes", type=positive_int, default=120,
                 help="scenes to generate when the real data is absent")
  p.add_argument("--variants", action="store_true",
                 help="also print how the figures move under other readings of the source "
                      "(distance branch, score clipping, same-berry rule); slow, float64 NumPy")
  return p


def run(argv=None) -> dict:
  p = parser()
  args = p.parse_args(argv)
  if args.unripe and not args.data:
    p.error("--unripe needs --data (the bundled split brings its own unripe.json)")

  from jaxpick import data
  from jaxpick.reports import schedule as report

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
  if args.variants:
    print("\n" + variants_table(scenes if args.data else None, args.shuffles))
  return rep


def _variant_metrics(scenes, dmode: str, clip: bool, n_shuffles: int):
  """min-max / easiness first-pick and diagonal under one reading, float64 NumPy loops."""
  import math

  import numpy as np

  from jaxpick.schedule import order_metrics, order_to_ranks

  group = {3: 0, 1: 1, 2: 2, 0: 3, -1: 0}

  def dist(a, b):
    ca, cb = a[:2] + a[2:] / 2, b[:2] + b[2:] / 2
    dx, dy = np.abs(cb - ca)
    hyp = math.hypot(dx, dy)
    if hyp == 0:
      return -(a[2] + b[2]) / 2
    c, s = dx / hyp, dy / hyp
    if dmode == "source":
      return hyp - (a[2] + b[2]) / 2 / (c if c > 0.5 else s)
    if dmode == "heights":
      return hyp - (a[2] + b[2]) / 2 / c if c > 0.5 else hyp - (a[3] + b[3]) / 2 / s
    half = lambda q: min(q[2] / 2 / c if c > 0 else math.inf, q[3] / 2 / s if s > 0 else math.inf)
    return hyp - half(a) - half(b)

  pre = []
  for sc in scenes:
    n = sc.n
    md = np.array([min((dist(sc.boxes[i], sc.boxes[j]) for j in range(n) if j != i),
                       default=math.inf) for i in range(n)])
    b = sc.boxes
    ix = np.clip(np.minimum(b[:, None, 0] + b[:, None, 2], b[None, :, 0] + b[None, :, 2])
                 - np.maximum(b[:, None, 0], b[None, :, 0]), 0, None)
    iy = np.clip(np.minimum(b[:, None, 1] + b[:, None, 3], b[None, :, 1] + b[None, :, 3])
                 - np.maximum(b[:, None, 1], b[None, :, 1]), 0, None)
    frac = ix * iy / (b[:, 2] * b[:, 3])[:, None]
    np.fill_diagonal(frac, 0)
    cov = frac.max(1)
    occ = np.where(np.isin(sc.occlusion, [0, 2]), np.where(cov > 0, 0.9 * (1 - cov), 0.7), 1.0)
    ds = md / math.hypot(sc.width, sc.height)
    ds = np.where(np.isinf(md), 1.0, np.clip(ds, 0, 1) if clip else ds)
    pre.append((md, ds * occ, np.array([group[int(o)] for o in sc.occlusion])))
  out = {}
  for name in ("min_max", "easiness"):
    fp, dg = [], []
    for k in range(n_shuffles):
      ranks = []
      for i, (sc, (md, ea, grp)) in enumerate(zip(scenes, pre)):
        r = np.flatnonzero(sc.ripe)
        r = r[np.random.default_rng([k, i]).permutation(len(r))]  # random tie-break
        keys = (-md[r], grp[r]) if name == "min_max" else (-ea[r],)
        ranks.append(order_to_ranks(r[np.lexsort(keys)], sc.n))
      m = order_metrics(ranks, [sc.order for sc in scenes])
      fp.append(m.first_pick_accuracy)
      dg.append(m.diagonal_fraction)
    out[name] = (float(np.mean(fp)), float(np.mean(dg)))
  return out


def variants_table(scenes=None, n_shuffles: int = 30) -> str:
  """Sensitivity of the val figures to choices the source leaves open."""
  from jaxpick import data

  n_shuffles = min(n_shuffles, 30)
  rows = []
  if scenes is None:
    inst, unripe = data.real_data_paths("val")
    load = lambda **kw: data.load_coco(inst, unripe, **kw)
  else:
    load = lambda **kw: scenes
  base = load()
  cases = [("jaxpick (source branch, clipped, IoU>=0.3 or centre<30px)", base, "source", True),
           ("  distance: heights in the vertical branch", base, "heights", True),
           ("  distance: exact box boundary along the line", base, "rect", True),
           ("  easiness: negative distances not clipped", base, "source", False)]
  if scenes is None:
    cases += [("  same-berry: centre < 30 px only (source)", load(match_iou=None), "source", True),
              ("  same-berry: any overlap", load(match_iou=1e-9, match_centre_px=None), "source",
               True)]
  lines = [f"Sensitivity (mean over {n_shuffles} random tie-breaks; float64 NumPy)",
           f"{'reading':<58}{'min-max fp':>11}{'diag':>7}{'easiness fp':>13}{'diag':>7}"]
  for label, sc, dmode, clip in cases:
    r = _variant_metrics(sc, dmode, clip, n_shuffles)
    rows.append(r)
    lines.append(f"{label:<58}{r['min_max'][0]:>11.3f}{r['min_max'][1]:>7.3f}"
                 f"{r['easiness'][0]:>13.3f}{r['easiness'][1]:>7.3f}")
  return "\n".join(lines)


main = command(run, "jaxpick-heuristics")


if __name__ == "__main__":   # python -m jaxpick.cli.<command>
  raise SystemExit(main())
