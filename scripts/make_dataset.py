#!/usr/bin/env python
"""``jaxpick-dataset``: see ``jaxpick/cli/dataset.py`` (or
``python scripts/make_dataset.py --help``)."""

import sys

from jaxpick.cli.dataset import main

if __name__ == "__main__":
  sys.exit(main())
