#!/usr/bin/env python
"""``jaxpick-eval``: see ``jaxpick/cli/evaluate.py`` (or ``python scripts/eval_gat.py --help``)."""

import pathlib
import sys

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1]))

from jaxpick.cli.evaluate import main  # noqa: E402

if __name__ == "__main__":
  sys.exit(main())
