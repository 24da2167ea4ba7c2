#!/usr/bin/env python
"""``jaxpick-demo``: see ``jaxpick/cli/demo.py`` (or ``python scripts/main_job.py --help``)."""

import pathlib
import sys

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1]))

from jaxpick.cli.demo import main  # noqa: E402

if __name__ == "__main__":
  sys.exit(main())
