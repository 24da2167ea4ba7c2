"""The API reference (``make docs``) builds: every module imports under pdoc, pdoc raises no
warning, and every Sphinx-style cross reference in a docstring names something."""

import pytest

from tests.helpers import load_script


def _builder():
  return load_script("scripts/build_api_docs.py")


def test_references_resolve_relative_to_their_module():
  b = _builder()
  assert b.resolves("train_and_evaluate", "jaxpick.train")
  assert b.resolves("jaxpick.schedule.min_max_order", "jaxpick.data")
  assert b.resolves(".deep_promp_data", "jaxpick.cli")        # relative, from the package
  assert b.resolves("~jaxpick.sim.Thresholds", "jaxpick.sim")
  assert not b.resolves("jaxpick.pipeline.bench_report.run_benchmark", "jaxpick.pipeline")
  assert not b.resolves("no_such_function", "jaxpick.train")


def test_the_api_reference_has_no_problems(capsys):
  pytest.importorskip("pdoc", reason="pdoc is not installed (pip install 'jaxpick[docs]')")
  rc = _builder().main(["--check"])
  err = capsys.readouterr().err
  assert rc == 0, err[-3000:]


@pytest.mark.slow   # renders every page: about 40 s on 2 loaded cores
def test_the_api_reference_builds(tmp_path, capsys):
  pytest.importorskip("pdoc", reason="pdoc is not installed (pip install 'jaxpick[docs]')")
  rc = _builder().main(["--out", str(tmp_path / "api")])
  err = capsys.readouterr().err
  assert rc == 0, err[-3000:]
  html = (tmp_path / "api" / "jaxpick" / "train.html").read_text()
  assert "train_and_evaluate" in html
  assert (tmp_path / "api" / "index.html").is_file()
