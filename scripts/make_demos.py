#!/usr/bin/env python
"""``jaxpick-demos``: see ``jaxpick/cli/demos.py`` (or ``python scripts/make_demos.py --help``)."""

import pathlib
import sys

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1]))

from jaxpick.cli.demos import main  # noqa: E402

if __name__ == "__main__":
  sys.exit(main())
