"""Architecture rules that a reviewer would check by hand: enforced by parsing the imports.

- Private stays private: ``jaxpick.<pkg>._mod`` (or a ``_name`` from any module of ``<pkg>``)
  is imported only inside ``<pkg>``. The top-level helpers ``jaxpick._paths``,
  ``jaxpick._progress`` and ``jaxpick._config`` belong to the whole library.
- Reports sit on top: only ``jaxpick.reports`` imports matplotlib, and nothing below the
  command layer (``jaxpick.cli``) imports ``jaxpick.reports``.
- Scripts stay thin: no ``sys.path`` edits.
"""

import ast
import pathlib

ROOT = pathlib.Path(__file__).resolve().parents[1] / "jaxpick"
REPO = ROOT.parent


def _imports(path):
  for node in ast.walk(ast.parse(path.read_text())):
    if isinstance(node, ast.ImportFrom) and node.module:
      yield node.lineno, node.module, [a.name for a in node.names]
    elif isinstance(node, ast.Import):
      for a in node.names:
        yield node.lineno, a.name, []


def _package(f):
  rel = f.relative_to(ROOT).parts
  return rel[0] if len(rel) > 1 else None


def test_no_private_module_import_crosses_a_package_boundary():
  bad = []
  files = [*ROOT.rglob("*.py"), *(REPO / "scripts").glob("*.py"),
           *(REPO / "benchmarks").glob("*.py")]
  for f in files:
    own = _package(f) if f.is_relative_to(ROOT) else None
    for line, module, names in _imports(f):
      parts = module.split(".")
      if parts[0] != "jaxpick" or len(parts) < 2 or parts[1] == own:
        continue
      if parts[1] in ("_paths", "_progress", "_config"):
        continue
      private_module = any(p.startswith("_") and not p.startswith("__") for p in parts[1:])
      private_name = any(n.startswith("_") and not n.startswith("__") for n in names)
      if private_module or private_name:
        bad.append(f"{f.relative_to(REPO)}:{line} {module} {names}")
  assert not bad, "private imports across packages:\n" + "\n".join(bad)


def test_reports_sit_on_top():
  bad = []
  for f in ROOT.rglob("*.py"):
    own = _package(f)
    for line, module, names in _imports(f):
      if module.split(".")[0] == "matplotlib" and own != "reports":
        bad.append(f"{f.relative_to(REPO)}:{line} imports matplotlib")
      reports = module.startswith("jaxpick.reports") or (
          module == "jaxpick" and "reports" in names)
      if reports and own not in ("reports", "cli"):
        bad.append(f"{f.relative_to(REPO)}:{line} imports {module} {names}")
  assert not bad, "the core imports a report or matplotlib:\n" + "\n".join(bad)


def test_the_rules_above_catch_what_they_should(tmp_path):
  """The checks are not vacuous: a planted violation is found by the same parser."""
  f = tmp_path / "x.py"
  f.write_text("from jaxpick.data.synthetic import _berry_cover\nimport matplotlib.pyplot\n")
  found = list(_imports(f))
  assert (1, "jaxpick.data.synthetic", ["_berry_cover"]) in found
  assert (2, "matplotlib.pyplot", []) in found


def test_scripts_do_not_edit_sys_path():
  bad = [f.name for d in ("scripts", "benchmarks") for f in (REPO / d).glob("*.py")
         if "sys.path.insert" in f.read_text() or "sys.path.append" in f.read_text()]
  assert not bad, f"scripts editing sys.path: {bad}"


def test_no_attribute_reaches_into_a_private_module():
  """``sim._model.X`` from outside ``sim`` is the same leak as importing ``jaxpick.sim._model``."""
  import re
  pkgs = {p.name for p in ROOT.iterdir() if (p / "__init__.py").exists()}
  pat = re.compile(r"\b(" + "|".join(sorted(pkgs)) + r")\._[a-z]\w*")
  bad = []
  for f in list(ROOT.rglob("*.py")) + list((REPO / "scripts").glob("*.py")) + list(
      (REPO / "benchmarks").glob("*.py")):
    own = _package(f) if f.is_relative_to(ROOT) else None
    for i, line in enumerate(f.read_text().splitlines(), 1):
      code = line.split("#")[0]
      for m in pat.finditer(code):
        if m.group(1) != own and not code.lstrip().startswith(("from", "import")):
          bad.append(f"{f.relative_to(REPO)}:{i} {m.group(0)}")
  assert not bad, "private attributes used across packages:\n" + "\n".join(bad)


def _package_graph():
  """``{package: {packages it imports}}`` over every import, lazy ones included."""
  graph = {}
  for f in ROOT.rglob("*.py"):
    own = _package(f)
    if own is None:
      continue
    for _, module, names in _imports(f):
      parts = module.split(".")
      if parts[0] != "jaxpick":
        continue
      targets = [parts[1]] if len(parts) > 1 else names
      for t in targets:
        if t != own and (ROOT / t / "__init__.py").exists():
          graph.setdefault(own, set()).add(t)
  return graph


def test_packages_form_layers():
  """No import cycle between packages (lazy imports count): the layers of
  docs/architecture.md, with data at the bottom and reports / cli on top."""
  graph = _package_graph()
  state, order = {}, []

  def visit(p, path):
    if state.get(p) == "done":
      return
    assert state.get(p) != "open", "import cycle between packages: " + " -> ".join(path + [p])
    state[p] = "open"
    for q in sorted(graph.get(p, ())):
      visit(q, path + [p])
    state[p] = "done"
    order.append(p)
  for p in sorted(graph):
    visit(p, [])
  assert not graph.get("data", set()) - set(), f"data imports {graph.get('data')}"
  for low in ("promp", "sim", "schedule"):
    assert not graph.get(low, set()) - {"data"}, f"{low} imports {graph[low]}"
  for pkg, deps in graph.items():
    if pkg not in ("cli",):
      assert "cli" not in deps, pkg
