#!/usr/bin/env python
"""``jaxpick-validate``: see ``jaxpick/cli/validate.py`` (or ``python scripts/validate_trajectories.py --help``)."""

import pathlib
import sys

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1]))

from jaxpick.cli.validate import main  # noqa: E402

if __name__ == "__main__":
  sys.exit(main())
