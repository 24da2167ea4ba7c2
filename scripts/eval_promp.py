#!/usr/bin/env python
"""``jaxpick-promp``: see ``jaxpick/cli/promp.py`` (or ``python scripts/eval_promp.py --help``)."""

import sys

from jaxpick.cli.promp import main

if __name__ == "__main__":
  sys.exit(main())
