#!/usr/bin/env python
"""``jaxpick-outcomes``: see ``jaxpick/cli/outcomes.py`` (or
``python scripts/outcomes.py --help``)."""

import sys

from jaxpick.cli.outcomes import main

if __name__ == "__main__":
  sys.exit(main())
