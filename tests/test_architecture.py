"""Architecture rules that a reviewer would check by hand: enforced by parsing the imports."""

import ast
import pathlib

ROOT = pathlib.Path(__file__).resolve().parents[1] / "jaxpick"


def _imports(path):
  for node in ast.walk(ast.parse(path.read_text())):
    if isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("jaxpick"):
      yield node.lineno, node.module, [a.name for a in node.names]
    elif isinstance(node, ast.Import):
      for a in node.names:
        if a.name.startswith("jaxpick"):
          yield node.lineno, a.name, []


def test_no_private_module_import_crosses_a_package_boundary():
  """``jaxpick.<pkg>._mod`` (or ``from jaxpick.<pkg> import _mod``) only inside ``<pkg>``."""
  bad = []
  for f in ROOT.rglob("*.py"):
    rel = f.relative_to(ROOT).parts
    own = rel[0] if len(rel) > 1 else None
    for line, module, names in _imports(f):
      parts = module.split(".")
      if len(parts) < 2 or parts[1] == own:
        continue
      private_module = len(parts) > 2 and parts[2].startswith("_") and not parts[2].startswith("__")
      private_name = len(parts) == 2 and any(n.startswith("_") for n in names)
      if private_module or private_name:
        bad.append(f"{f.relative_to(ROOT.parent)}:{line} {module} {names}")
  assert not bad, "private imports across packages:\n" + "\n".join(bad)
