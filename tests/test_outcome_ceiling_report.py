"""benchmarks/outcome_ceiling.py report: the runs are compared on the plants they share, each
paired per plant against min-max and the oracle, and min-max is checked against earlier runs."""

import json

import pytest

from tests.helpers import load_script


def _script():
  return load_script("benchmarks/outcome_ceiling.py")


def _m(y, d=0):
  return {"yield": y, "ripe_damaged": d, "unripe_damaged": 0, "lost": 0, "ripe": 6}


def _write(path, lines):
  path.parent.mkdir(parents=True, exist_ok=True)
  path.write_text("".join(json.dumps(x) + "\n" for x in lines))


def test_ceiling_report_pairs_on_shared_plants(tmp_path):
  old, new = tmp_path / "old", tmp_path / "new"
  # earlier runs: min-max 1, oracle 3, a model 2 (+1 on even plants), on plants 0..9
  _write(old / "runs_0of1.jsonl", [
      {"plant": p, "runs": {"min_max/pick_one": _m(1), "oracle": _m(3),
                            "outcome/pick_one": _m(2 + (p % 2 == 0))}} for p in range(10)])
  # the ceiling on plants 0..7 only; min-max again, different on plant 3
  _write(new / "runs_0of2.jsonl", [
      {"plant": p, "runs": {"expected_oracle/pick_one": _m(3, 1),
                            "min_max/pick_one": _m(1 + (p == 3))}} for p in range(8)])
  assert _script().main(["report", "--out", str(new), "--with", str(old)]) == 0
  rep = json.loads((new / "ceiling.json").read_text())
  assert rep["min_max_check"] == {"plants": 8, "identical": 7}
  ceil, model = rep["runs"]["expected_oracle/pick_one"], rep["runs"]["outcome/pick_one"]
  assert ceil["plants"] == model["plants"] == 8          # the plants every run has
  assert ceil["gain"]["mean"] == pytest.approx(2.0)      # the earlier min-max is the baseline
  assert ceil["fraction_closed"] == pytest.approx(1.0)
  assert ceil["ripe_damage_diff"]["mean"] == pytest.approx(1.0)
  assert model["gain"]["mean"] == pytest.approx(1.5)     # plants 0..7: four even ones
  assert model["excess"]["mean"] == pytest.approx(0.5)
  md = (new / "ceiling.md").read_text()
  assert "expected_oracle/pick_one | 8 |" in md and "7 of 8 plants" in md
  assert (new / "ladder.png").stat().st_size > 1000
  # the rungs: min-max -> model (1.5) -> ceiling (2.0) -> oracle (2.0), paired
  steps = {(r["from"], r["to"]): r["diff"]["mean"] for r in rep["rungs"]}
  assert steps == pytest.approx({("min_max/pick_one", "outcome/pick_one"): 1.5,
                                 ("outcome/pick_one", "expected_oracle/pick_one"): 0.5,
                                 ("expected_oracle/pick_one", "oracle"): 0.0})


def test_ceiling_report_refuses_a_run_in_two_folders(tmp_path):
  """The same run name in --out and --with (say, one with retries and one without) would
  hide one of them when merged: refused, naming the run."""
  old, new = tmp_path / "old", tmp_path / "new"
  line = {"plant": 0, "runs": {"min_max/pick_one": _m(1), "oracle": _m(3),
                               "nearest/pick_one": _m(2)}}
  _write(old / "runs_0of1.jsonl", [line])
  _write(new / "runs_0of1.jsonl", [line])
  with pytest.raises(SystemExit, match="nearest/pick_one"):
    _script().main(["report", "--out", str(new), "--with", str(old)])
  with pytest.raises(SystemExit, match="disjoint"):   # pooling the same plant twice
    _script().main(["report", "--out", str(new), "--with", str(old), "--pool"])
  more = tmp_path / "more"
  _write(more / "runs_0of1.jsonl", [{**line, "plant": 1}])
  assert _script().main(["report", "--out", str(more), "--with", str(old), "--pool"]) == 0
  assert json.loads((more / "ceiling.json").read_text())["plants"] == [0, 1]
  # renamed (another setting's runs), both stay: each paired with the earlier min-max
  assert _script().main(["report", "--out", str(new), "--with", str(old), "--rename", "+r1"]) == 0
  rep = json.loads((new / "ceiling.json").read_text())
  assert {"nearest/pick_one", "nearest+r1/pick_one", "min_max+r1/pick_one"} <= set(rep["runs"])
  assert rep["runs"]["nearest+r1/pick_one"]["gain"]["mean"] == pytest.approx(1.0)
  assert rep["min_max_check"]["plants"] == 0
  with pytest.raises(SystemExit, match="no plant lines"):
    _script().main(["report", "--out", str(tmp_path / "empty"), "--with", str(old)])
