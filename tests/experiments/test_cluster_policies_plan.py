"""The registered first-pick policy comparison (benchmarks/plans/cluster_policies.json): its
hash, plants and runs (the job's), label jobs refusing its plants, and its report on
SYNTHETIC plant lines (no scheduler runs here) against NumPy / SciPy and a literal Holm."""

import json
import pathlib

import numpy as np
import pytest
from scipy import stats

from jaxpick import experiments, pipeline
from jaxpick.reports import ladder

from tests.helpers import load_script

ROOT = pathlib.Path(__file__).resolve().parents[2]
PLAN = ROOT / "benchmarks" / "plans" / "cluster_policies.json"
LADDER = ROOT / "benchmarks" / "plans" / "cluster_ladder.json"


def _script():
  return load_script("benchmarks/cluster_policies.py")


def test_the_registered_plan_holds_and_names_the_runs(tmp_path, monkeypatch):
  doc = experiments.check_plan(PLAN)
  plan = doc["plan"]
  assert set(experiments.PLAN_KEYS) <= set(plan)
  first, last = plan["plants"]["first"], plan["plants"]["last"]
  assert (first, last, plan["plants"]["count"]) == (302_000, 302_999, 1_000)
  ladder_plan = experiments.check_plan(LADDER)
  lp = ladder_plan["plan"]["plants"]
  assert last < lp["first"] or first > lp["last"]                # disjoint from the ladder
  assert plan["addendum_to"]["sha256"] == ladder_plan["sha256"]
  assert "Holm" in plan["correction"] and len(plan["comparisons"]["pairs"]) == 6
  assert plan["physics"] == {**ladder_plan["plan"]["physics"], "note": plan["physics"]["note"]}
  mod = _script()
  monkeypatch.chdir(tmp_path)   # the run refuses a folder holding runs/demos/demos.npz
  job = mod._job()
  assert plan["runs"] == mod.RUNS == job.runs() == [
      "annotator/pick_one", "leftmost/pick_one", "rightmost/pick_one", "random/pick_one"]
  assert job.cfg == pipeline.BenchmarkConfig(physics="cluster") and job.seed == 0
  assert job.plant_config is None and job.demos is None
  assert doc["sha256"] in (ROOT / "docs" / "pipeline.md").read_text()
  with pytest.raises(ValueError, match="never rewritten"):
    experiments.write_plan(PLAN, plan)


def test_label_jobs_refuse_the_policy_plants(tmp_path):
  with pytest.raises(ValueError, match="first-pick policy"):
    experiments.run_plants(experiments.LabelJob(), [10_000, 302_500], tmp_path / "o.jsonl",
                           workers=0)
  assert not (tmp_path / "o.jsonl").exists()


def _pick(rng, berry, p_success):
  """A fake first pick: [berry, [picked, damaged, forces, newly damaged, lost, disp, ...]]."""
  if rng.random() < 0.05:
    return [berry, None]                              # no feasible reach: a failure
  ok = rng.random() < p_success
  dmg = int(not ok and rng.random() < 0.3)
  return [berry, [int(ok or dmg), dmg, 1.0, 0.5, int(rng.integers(0, 2)), 0, 0.01, 1, 1, 0, 1]]


def _lines(runs, plants, rates, seed=0):
  rng = np.random.default_rng(seed)
  out = []
  for p in plants:
    empty = rng.random() < 0.1                         # no ripe detection in the first view
    berries = rng.integers(0, 4, len(runs))
    picks = {r: [] if empty else [_pick(rng, int(b), rates[r])] + [[1, None]]
             for r, b in zip(runs, berries)}
    out.append({"plant": int(p), "n_ripe": 3, "n_unripe": 1,
                "runs": {r: {"yield": int(rng.integers(0, 4)), "ripe_damaged": 0, "lost": 0}
                         for r in runs}, "picks": picks, "seconds": 1.0})
  return out


def _write(folder, lines, digest, runs):
  folder.mkdir(parents=True)
  path = folder / "plants.jsonl"
  path.write_text("".join(json.dumps(r) + "\n" for r in lines))
  (folder / "plants.jsonl.meta.json").write_text(json.dumps(
      {"describe": {"runs": runs}, "plans": {str(PLAN): digest}}))
  return path


def test_the_policy_report_on_synthetic_lines(tmp_path):
  doc = experiments.check_plan(PLAN)
  runs = doc["plan"]["runs"]
  rates = dict(zip(runs, (0.8, 0.45, 0.5, 0.55)))
  lines = _lines(runs, range(302_000, 302_120), rates)
  path = _write(tmp_path / "run", lines, doc["sha256"], runs)
  rep = ladder.policies_report(path, PLAN, tmp_path / "out")
  used = [ln for ln in lines if ln["picks"][runs[0]]]
  assert rep["plants_with_a_first_pick"] == len(used) < 120
  assert rep["plants"]["count"] == 120 and rep["plants"]["prefix"]

  def success(ln, r):
    o = ln["picks"][r][0][1]
    return 0.0 if o is None else float(o[0] == 1 and o[1] == 0)
  s = {r: np.array([success(ln, r) for ln in used]) for r in runs}
  for r in runs:
    x = s[r]
    lo, hi = stats.t.interval(0.95, len(x) - 1, loc=x.mean(), scale=stats.sem(x))
    c = rep["runs"][r]["success"]
    assert (c["mean"], c["lo"], c["hi"]) == pytest.approx((x.mean(), lo, hi))
  names = doc["plan"]["comparisons"]["pairs"]
  assert list(rep["pairs"]) == names and rep["m"] == 6
  ps = []
  for n in names:
    a, b = n.split(" - ")
    d = s[a] - s[b]
    assert rep["pairs"][n]["success"]["mean"] == pytest.approx(d.mean())
    assert rep["pairs"][n]["p"] == pytest.approx(stats.ttest_rel(s[a], s[b]).pvalue)
    ps.append(rep["pairs"][n]["p"])
    same = np.mean([ln["picks"][a][0][0] == ln["picks"][b][0][0] for ln in used])
    assert rep["same_first_pick"][n] == pytest.approx(same)
  reject, m = [False] * 6, 6
  for rank, i in enumerate(sorted(range(6), key=lambda k: ps[k])):
    if ps[i] > 0.05 / (m - rank):
      break
    reject[i] = True
  assert [rep["pairs"][n]["reject"] for n in names] == reject
  assert rep["pairs"]["annotator/pick_one - leftmost/pick_one"]["reject"]
  assert {p.name for p in (tmp_path / "out").iterdir()} == {
      "policies_report.json", "policies_table.md", "policies_forest.png"}
  assert doc["sha256"] in (tmp_path / "out" / "policies_table.md").read_text()
  # lines run under another plan (the ladder's digest) are refused
  other = _write(tmp_path / "other", lines, experiments.check_plan(LADDER)["sha256"], runs)
  with pytest.raises(ValueError, match="not run under this plan"):
    ladder.policies_report(other, PLAN, tmp_path / "o2")


def test_the_run_refuses_a_folder_whose_demonstrations_would_replace_the_plans(tmp_path,
                                                                              monkeypatch):
  monkeypatch.chdir(tmp_path)
  (tmp_path / "runs" / "demos").mkdir(parents=True)
  (tmp_path / "runs" / "demos" / "demos.npz").write_bytes(b"")
  with pytest.raises(SystemExit, match="demos.npz exists"):
    _script()._job()
