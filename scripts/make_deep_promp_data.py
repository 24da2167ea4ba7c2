#!/usr/bin/env python
"""``jaxpick-deep-promp-data``: see ``jaxpick/cli/deep_promp_data.py`` (or
``python scripts/make_deep_promp_data.py --help``)."""

import sys

from jaxpick.cli.deep_promp_data import main

if __name__ == "__main__":
  sys.exit(main())
