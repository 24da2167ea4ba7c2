#!/usr/bin/env python
"""``jaxpick-deep-promp``: see ``jaxpick/cli/deep_promp.py`` (or
``python scripts/eval_deep_promp.py --help``)."""

import sys

from jaxpick.cli.deep_promp import main

if __name__ == "__main__":
  sys.exit(main())
