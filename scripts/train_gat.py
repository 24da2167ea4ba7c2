#!/usr/bin/env python
"""``jaxpick-train``: see ``jaxpick/cli/train.py`` (or ``python scripts/train_gat.py --help``)."""

import pathlib
import sys

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1]))

from jaxpick.cli.train import main  # noqa: E402

if __name__ == "__main__":
  sys.exit(main())
