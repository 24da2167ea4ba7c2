"""Helpers shared by tests in several folders (``tests/`` is not a package: import them as
``from tests.helpers import ...``, the repository root being on ``sys.path``)."""

import importlib.util
import pathlib
import types

ROOT = pathlib.Path(__file__).resolve().parents[1]


def load_script(relative_path: str) -> types.ModuleType:
  """A fresh module executed from a script that is not importable (``scripts/``, ``benchmarks/``).

  Every call loads the file again, so attributes a test changes on one module never reach the
  next; the module is not put in ``sys.modules``.

  Args:
    relative_path: the script's path from the repository root, e.g.
      ``"benchmarks/cluster_ladder.py"``; the module is named after its stem.

  Returns:
    The executed module.
  """
  path = ROOT / relative_path
  spec = importlib.util.spec_from_file_location(path.stem, path)
  mod = importlib.util.module_from_spec(spec)
  spec.loader.exec_module(mod)
  return mod
