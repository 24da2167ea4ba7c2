#!/usr/bin/env python
"""``jaxpick-eval``: see ``jaxpick/cli/evaluate.py`` (or ``python scripts/eval_gat.py --help``)."""

import sys

from jaxpick.cli.evaluate import main

if __name__ == "__main__":
  sys.exit(main())
