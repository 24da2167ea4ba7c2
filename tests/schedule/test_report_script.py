"""jaxpick-heuristics (scripts/report_heuristics.py): real data by default, synthetic fallback
when absent."""

import pytest

from jaxpick._paths import DataNotFoundError


def _load():
  from jaxpick.cli import heuristics
  return heuristics


def test_falls_back_to_synthetic_scenes_and_says_so(tmp_path, monkeypatch, capsys):
  import jaxpick.data

  def absent(split, **kw):
    raise DataNotFoundError("no data here (test)")

  monkeypatch.setattr(jaxpick.data, "real_data_paths", absent)
  rep = _load().run(["--out", str(tmp_path), "--shuffles", "2", "--synthetic-scenes", "12"])
  err = capsys.readouterr()
  assert "SYNTHETIC" in err.err and "not the real validation figures" in err.err
  assert rep["split"] == "synthetic" and rep["n_scenes"] == 12
  assert "min-max" in err.out and (tmp_path / "heuristics.json").exists()


def test_reads_a_given_coco_file(tmp_path, capsys):
  from jaxpick.data import synthetic
  out = synthetic.write_dataset(tmp_path / "ds", 8, seed=3, images=False)
  rep = _load().run(["--data", out["train"], "--unripe", out["unripe"], "--out",
                      str(tmp_path / "rep"), "--shuffles", "2"])
  assert rep["n_scenes"] == 8 and rep["split"] == out["train"]
  assert "random order" in capsys.readouterr().out


def test_default_report_falls_back_too(tmp_path, monkeypatch):
  import jaxpick.data
  from jaxpick.reports.schedule import default_report

  monkeypatch.setattr(jaxpick.data, "real_data_paths",
                      lambda split, **kw: (_ for _ in ()).throw(DataNotFoundError("absent")))
  lines = []
  rep = default_report(tmp_path, n_shuffles=2, synthetic_scenes=12, log=lines.append)
  assert rep["split"] == "synthetic" and "SYNTHETIC" in lines[0] and "min-max" in lines[1]
