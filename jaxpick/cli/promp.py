"""Evaluates ProMPs on the lab's real distributions and on (simulated) demonstrations.

Usage (``jaxpick-promp`` or ``python scripts/eval_promp.py``):
  jaxpick-promp [--data ../shared/data/franka_rtp_promp]
      [--demos runs/demos/demos.npz] [--out runs/promp] [--no-validate]

Writes ``<out>/report.json``, PNG plots and the resolved run config ``<out>/config.json`` (defaults:
``configs/promp.json``; ``--config FILE``, ``--set KEY=VALUE``); prints a summary. The work is done
by :func:`jaxpick.reports.promp.promp_report`.
"""

import pathlib

from jaxpick.cli._common import command, make_parser, nonnegative_int, positive_int
from jaxpick.cli._runconfig import config_parser, resolve, write_resolved

CONFIG = "promp.json"   # the run config: every option's default (configs/promp.json)


def _parser():
  ap = make_parser("jaxpick-promp", __doc__)
  ap.add_argument("--data", help="franka_rtp_promp folder (null: the bundled data)")
  ap.add_argument("--demos", help="demonstration .npz (null: runs/demos/demos.npz if it exists)")
  ap.add_argument("--out", help="output folder")
  ap.add_argument("--seed", type=nonnegative_int, help="root seed")
  ap.add_argument("--samples", type=positive_int, help="samples per target")
  ap.add_argument("--no-validate", action="store_true", help="skip the simulation check")
  return ap


def parser():
  return config_parser(_parser, CONFIG)


def run(argv=None) -> dict:
  a, ap, record = resolve(_parser, CONFIG, argv)
  if a.data is not None and not pathlib.Path(a.data).is_dir():
    ap.error(f"--data: {a.data} is not a folder (expected franka_rtp_promp/ with joint_space/)")
  if a.data is not None and not (pathlib.Path(a.data) / "joint_space").is_dir():
    ap.error(f"--data: {a.data} has no joint_space/ folder of ProMP files")
  if a.demos is not None and not pathlib.Path(a.demos).is_file():
    ap.error(f"--demos: {a.demos} is not a file (a jaxpick-demos .npz)")
  from jaxpick.reports.promp import format_promp_report, promp_report
  write_resolved(record, a.out)
  rep = promp_report(a.data, a.demos, a.out, seed=a.seed, num_samples=a.samples,
                     validate_fn=None if a.no_validate else "auto", progress=True)
  print(format_promp_report(rep))
  print(f"report: {a.out}/report.json")
  return rep


main = command(run, "jaxpick-promp")


if __name__ == "__main__":   # python -m jaxpick.cli.<command>
  raise SystemExit(main())
