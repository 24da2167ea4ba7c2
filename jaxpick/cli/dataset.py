"""Writes a synthetic strawberry-cluster data set in the real data's format.

  jaxpick-dataset (or python scripts/make_dataset.py) --out DIR --scenes 2000 [--seed 0]
                                 [--val-fraction 0.15] [--no-images]

DIR/images/synth_<seed>_<i>.png (1280 x 720 RGB), DIR/instances_train.json (and
instances_val.json), DIR/unripe.json (fake detector output, ripe duplicates included like the
real file). Load it back with ``jaxpick.data.load_coco(DIR/"instances_train.json",
DIR/"unripe.json", image_dir=DIR/"images")``.
"""

from __future__ import annotations

import time

from jaxpick.cli._common import command, fraction, make_parser, nonnegative_int, positive_int


def parser():
  p = make_parser("jaxpick-dataset", __doc__)
  p.add_argument("--out", required=True, help="output folder")
  p.add_argument("--scenes", type=positive_int, default=2000, help="scenes to generate")
  p.add_argument("--seed", type=nonnegative_int, default=0, help="generator seed")
  p.add_argument("--val-fraction", type=fraction, default=0.0,
                 help="fraction of scenes written to instances_val.json")
  p.add_argument("--no-images", action="store_true", help="annotations only (fast)")
  return p


def run(argv=None) -> dict:
  args = parser().parse_args(argv)

  from jaxpick.data import synthetic

  t0 = time.perf_counter()
  out = synthetic.write_dataset(args.out, args.scenes, seed=args.seed,
                                val_fraction=args.val_fraction, images=not args.no_images,
                                progress=True)
  dt = time.perf_counter() - t0
  print(f"wrote {out['n_train']} train + {out['n_val']} val scenes to {args.out} in {dt:.1f} s "
        f"({60 * args.scenes / dt:.0f} scenes/min{'' if args.no_images else ', with images'})")
  for k in ("train", "val", "unripe", "images"):
    if out[k]:
      print(f"  {k}: {out[k]}")
  return out


main = command(run, "jaxpick-dataset")


if __name__ == "__main__":   # python -m jaxpick.cli.<command>
  raise SystemExit(main())
