#!/usr/bin/env python
"""``jaxpick-deep-promp``: see ``jaxpick/cli/deep_promp.py`` (or ``python scripts/eval_deep_promp.py --help``)."""

import pathlib
import sys

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1]))

from jaxpick.cli.deep_promp import main  # noqa: E402

if __name__ == "__main__":
  sys.exit(main())
