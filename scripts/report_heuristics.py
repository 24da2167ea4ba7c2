#!/usr/bin/env python
"""``jaxpick-heuristics``: see ``jaxpick/cli/heuristics.py`` (or ``python scripts/report_heuristics.py --help``)."""

import pathlib
import sys

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1]))

from jaxpick.cli.heuristics import main  # noqa: E402

if __name__ == "__main__":
  sys.exit(main())
