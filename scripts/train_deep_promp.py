#!/usr/bin/env python
"""``jaxpick-train-deep-promp``: see ``jaxpick/cli/train_deep_promp.py`` (or
``python scripts/train_deep_promp.py --help``)."""

import sys

from jaxpick.cli.train_deep_promp import main

if __name__ == "__main__":
  sys.exit(main())
