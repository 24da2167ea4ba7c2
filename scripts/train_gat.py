#!/usr/bin/env python
"""``jaxpick-train``: see ``jaxpick/cli/train.py`` (or ``python scripts/train_gat.py --help``)."""

import sys

from jaxpick.cli.train import main

if __name__ == "__main__":
  sys.exit(main())
