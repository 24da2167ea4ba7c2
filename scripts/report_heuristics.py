#!/usr/bin/env python
"""``jaxpick-heuristics``: see ``jaxpick/cli/heuristics.py`` (or
``python scripts/report_heuristics.py --help``)."""

import sys

from jaxpick.cli.heuristics import main

if __name__ == "__main__":
  sys.exit(main())
