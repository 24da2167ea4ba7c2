#!/usr/bin/env python
"""``jaxpick-dataset``: see ``jaxpick/cli/dataset.py`` (or ``python scripts/make_dataset.py --help``)."""

import pathlib
import sys

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1]))

from jaxpick.cli.dataset import main  # noqa: E402

if __name__ == "__main__":
  sys.exit(main())
