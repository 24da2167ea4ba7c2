"""Writes the synthetic reach-to-pick demonstrations (5 clusters x 20 berries x 10 demos).

  .venv/bin/python scripts/make_demos.py --out runs/demos

writes ``runs/demos/demos.npz`` (format: ``jaxpick.sim._demos``; load with
``jaxpick.sim.load_demos``).
"""

import argparse
import pathlib
import time

import jax
import numpy as np

from jaxpick import sim


def main():
  ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
  ap.add_argument("--out", default="runs/demos", help="output folder")
  ap.add_argument("--seed", type=int, default=0)
  ap.add_argument("--per-target", type=int, default=10)
  ap.add_argument("--berries", type=int, default=20)
  ap.add_argument("--t-min", type=int, default=150)
  ap.add_argument("--t-max", type=int, default=300)
  ap.add_argument("--figure", help="also draw cluster 0 and its demonstrations to this .png")
  args = ap.parse_args()
  t0 = time.perf_counter()
  demos = sim.make_demos(key=jax.random.key(args.seed), n_per_target=args.per_target,
                         n_berries=args.berries, t_min=args.t_min, t_max=args.t_max)
  res = demos["ik_residual"]
  path = sim.save_demos(pathlib.Path(args.out) / "demos.npz", demos)
  print(f"wrote {path}: {len(demos['q'])} demonstrations, T_max {demos['q'].shape[1]}, "
        f"lengths {demos['length'].min()}-{demos['length'].max()}, "
        f"IK residual max {res.max() * 1e3:.2g} mm (median {np.median(res) * 1e3:.2g} mm), "
        f"{time.perf_counter() - t0:.1f} s")
  if args.figure:
    from jaxpick.sim._plot import plot_cluster
    plot_cluster(demos, 0, args.figure)
    print(f"wrote {args.figure}")


if __name__ == "__main__":
  main()
