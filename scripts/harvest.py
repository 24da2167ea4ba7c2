#!/usr/bin/env python
"""``jaxpick-harvest``: see ``jaxpick/cli/harvest.py`` (or ``python scripts/harvest.py --help``)."""

import pathlib
import sys

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1]))

from jaxpick.cli.harvest import main  # noqa: E402

if __name__ == "__main__":
  sys.exit(main())
