"""Evaluates ProMPs on the lab's real distributions and on (simulated) demonstrations.

Usage:
  .venv/bin/python scripts/eval_promp.py [--data ../shared/data/franka_rtp_promp]
      [--demos runs/demos/demos.npz] [--out runs/promp] [--no-validate]

Writes ``<out>/report.json`` and PNG plots; prints a summary. The work is done by
:func:`jaxpick.promp.report.promp_report`.
"""

import argparse
import json

from jaxpick.promp.report import format_promp_report, promp_report


def main(argv=None):
  ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
  ap.add_argument("--data", default=None, help="franka_rtp_promp folder (default: bundled)")
  ap.add_argument("--demos", default=None, help="demonstration .npz (default: "
                  "runs/demos/demos.npz if it exists)")
  ap.add_argument("--out", default="runs/promp")
  ap.add_argument("--seed", type=int, default=0)
  ap.add_argument("--samples", type=int, default=64, help="samples per target")
  ap.add_argument("--no-validate", action="store_true", help="skip the simulation check")
  a = ap.parse_args(argv)
  rep = promp_report(a.data, a.demos, a.out, seed=a.seed, num_samples=a.samples,
                     validate_fn=None if a.no_validate else "auto")
  print(format_promp_report(rep))
  print(f"report: {a.out}/report.json")
  return rep


if __name__ == "__main__":
  main()
