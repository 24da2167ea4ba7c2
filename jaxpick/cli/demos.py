"""Writes the synthetic reach-to-pick demonstrations (5 clusters x 20 berries x 10 demos).

  jaxpick-demos (or python scripts/make_demos.py) --out runs/demos

writes ``runs/demos/demos.npz`` and the resolved run config ``runs/demos/config.json`` (defaults:
``configs/demos.json``; ``--config FILE``, ``--set KEY=VALUE``) (format: ``jaxpick.sim.make_demos``;
load with ``jaxpick.sim.load_demos``).
"""

import pathlib
import time

from jaxpick.cli._common import command, make_parser, nonnegative_int, positive_int
from jaxpick.cli._runconfig import config_parser, resolve, write_resolved

CONFIG = "demos.json"   # the run config: every option's default (configs/demos.json)


def _parser():
  ap = make_parser("jaxpick-demos", __doc__)
  ap.add_argument("--out", help="output folder")
  ap.add_argument("--seed", type=nonnegative_int, help="root seed")
  ap.add_argument("--per-target", type=positive_int, help="demonstrations per target berry")
  ap.add_argument("--berries", type=positive_int, help="berries per cluster")
  ap.add_argument("--t-min", type=positive_int, help="shortest demo, steps")
  ap.add_argument("--t-max", type=positive_int, help="longest demo, steps")
  ap.add_argument("--figure", help="also draw cluster 0 and its demonstrations to this .png")
  return ap


def parser():
  return config_parser(_parser, CONFIG)


def run(argv=None) -> dict:
  args, ap, record = resolve(_parser, CONFIG, argv)
  if not 2 <= args.t_min <= args.t_max:
    ap.error(f"need 2 <= --t-min <= --t-max, got {args.t_min} and {args.t_max}")
  import jax
  import numpy as np

  from jaxpick import sim
  t0 = time.perf_counter()
  demos = sim.make_demos(key=jax.random.key(args.seed), n_per_target=args.per_target,
                         n_berries=args.berries, t_min=args.t_min, t_max=args.t_max)
  res = demos["ik_residual"]
  path = sim.save_demos(pathlib.Path(args.out) / "demos.npz", demos)
  write_resolved(record, args.out)
  print(f"wrote {path}: {len(demos['q'])} demonstrations, T_max {demos['q'].shape[1]}, "
        f"lengths {demos['length'].min()}-{demos['length'].max()}, "
        f"IK residual max {res.max() * 1e3:.2g} mm (median {np.median(res) * 1e3:.2g} mm), "
        f"{time.perf_counter() - t0:.1f} s")
  if args.figure:
    from jaxpick.reports.sim import plot_cluster
    plot_cluster(demos, 0, args.figure)
    print(f"wrote {args.figure}")
  return demos


main = command(run, "jaxpick-demos")


if __name__ == "__main__":   # python -m jaxpick.cli.<command>
  raise SystemExit(main())
