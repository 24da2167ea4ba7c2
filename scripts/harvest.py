#!/usr/bin/env python
"""``jaxpick-harvest``: see ``jaxpick/cli/harvest.py`` (or ``python scripts/harvest.py --help``)."""

import sys

from jaxpick.cli.harvest import main

if __name__ == "__main__":
  sys.exit(main())
