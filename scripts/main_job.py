#!/usr/bin/env python
"""``jaxpick-demo``: see ``jaxpick/cli/demo.py`` (or ``python scripts/main_job.py --help``)."""

import sys

from jaxpick.cli.demo import main

if __name__ == "__main__":
  sys.exit(main())
