#!/usr/bin/env python
"""``jaxpick-demos``: see ``jaxpick/cli/demos.py`` (or ``python scripts/make_demos.py --help``)."""

import sys

from jaxpick.cli.demos import main

if __name__ == "__main__":
  sys.exit(main())
