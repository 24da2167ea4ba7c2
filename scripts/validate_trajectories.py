#!/usr/bin/env python
"""``jaxpick-validate``: see ``jaxpick/cli/validate.py`` (or
``python scripts/validate_trajectories.py --help``)."""

import sys

from jaxpick.cli.validate import main

if __name__ == "__main__":
  sys.exit(main())
