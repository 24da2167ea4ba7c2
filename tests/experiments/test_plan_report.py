"""The report step of registered plans (experiments._analysis, reports.ladder), on SYNTHETIC
plant lines written by hand: no scheduler runs here, and the ladder's test plants are only
names of fake lines. Numbers against NumPy / SciPy, Holm's decisions against a literal
step-down, the prefix rule and the refusal of lines run under another plan."""

import json
import pathlib

import numpy as np
import pytest
from scipy import stats

from jaxpick import experiments
from jaxpick.reports import ladder

from tests.helpers import load_script

ROOT = pathlib.Path(__file__).resolve().parents[2]
PLAN = ROOT / "benchmarks" / "plans" / "cluster_ladder_v2.json"
METRICS = ("yield", "ripe_damaged", "lost")


def _fake_lines(runs, plants, *, seed=0, shift=None):
  """One fake plant line per plant: integer metrics drawn per run, ``shift[run]`` added to
  yield with probability |shift| (a real effect on some runs)."""
  rng = np.random.default_rng(seed)
  shift = shift or {}
  out = []
  for p in plants:
    n_ripe = int(rng.integers(1, 9))
    base = int(rng.integers(0, n_ripe + 1))
    runs_m = {}
    for r in runs:
      y = base + int(rng.integers(-1, 2))
      s = shift.get(r, 0.0)
      y += int(np.sign(s)) * int(rng.random() < abs(s))
      runs_m[r] = {"yield": max(y, 0), "ripe_damaged": int(rng.integers(0, 3)),
                   "lost": int(rng.integers(0, 2)), "attempts": 3}
    out.append({"plant": int(p), "n_ripe": n_ripe, "n_unripe": 2, "runs": runs_m,
                "picks": {r: [] for r in runs}, "seconds": 1.0})
  return out


def _write_run(folder, lines, plan_file, digest, runs):
  """What run_plants leaves behind: the lines and a meta file recording the plan digest."""
  folder.mkdir(parents=True, exist_ok=True)
  path = folder / "plants.jsonl"
  path.write_text("".join(json.dumps(r) + "\n" for r in lines))
  meta = {"describe": {"job": "harvest", "runs": list(runs)}, "key": "fake",
          **({"plans": {str(plan_file): digest}} if digest is not None else {})}
  (folder / "plants.jsonl.meta.json").write_text(json.dumps(meta))
  return path


def _holm_by_hand(p, alpha=0.05):
  m, reject = len(p), [False] * len(p)
  for rank, i in enumerate(sorted(range(m), key=lambda k: p[k])):
    if p[i] > alpha / (m - rank):
      break
    reject[i] = True
  return reject


@pytest.fixture(scope="module")
def ladder_run(tmp_path_factory):
  """Fake lines on the first 60 ladder seeds (nothing harvested) with three real effects."""
  doc = experiments.check_plan(PLAN)
  runs = doc["plan"]["runs"]
  plants = range(300_000, 300_060)
  shift = {"expected_oracle/pick_one": 0.9, "oracle": 0.95, "nearest/pick_one": 0.6,
           "random/pick_all": -0.7}
  lines = _fake_lines(runs, plants, shift=shift)
  folder = tmp_path_factory.mktemp("ladder")
  return _write_run(folder, lines, PLAN, doc["sha256"], runs), lines, doc


def test_ladder_report_numbers_against_numpy_and_scipy(ladder_run, tmp_path):
  path, lines, doc = ladder_run
  rep = ladder.ladder_report(path, PLAN, tmp_path)
  runs = doc["plan"]["runs"]
  assert rep["plan"]["sha256"] == doc["sha256"] and list(rep["runs"]) == runs
  assert rep["plants"] == {"first": 300_000, "last": 300_059, "count": 60, "planned": 1_200,
                           "complete": False, "prefix": True, "missing": []}
  v = {r: {m: np.array([ln["runs"][r][m] for ln in lines], np.float64) for m in METRICS}
       for r in runs}
  for r in runs:
    for m in METRICS:
      x = v[r][m]
      lo, hi = stats.t.interval(0.95, len(x) - 1, loc=x.mean(), scale=stats.sem(x))
      c = rep["runs"][r][m]
      assert (c["mean"], c["lo"], c["hi"]) == pytest.approx((x.mean(), lo, hi))
  for base in ("min_max", "nearest"):
    fam = rep["comparisons"][base]
    assert fam["m"] == 22 == len(fam["rows"])        # the plan's "22 for each baseline"
    assert f"{base}/pick_one" not in fam["rows"] and f"{base}/pick_all" not in fam["rows"]
    assert fam["rows"]["oracle"]["vs"] == f"{base}/pick_one"
    assert fam["rows"]["expected_oracle/pick_one"]["vs"] == f"{base}/pick_one"
    ps = []
    for r, row in fam["rows"].items():
      mode = r.split("/")[1] if "/" in r else "pick_one"
      assert row["vs"] == f"{base}/{mode}"
      for m in METRICS:
        d = v[r][m] - v[row["vs"]][m]
        if d.std() > 0:
          lo, hi = stats.t.interval(0.95, len(d) - 1, loc=d.mean(), scale=stats.sem(d))
          assert (row[m]["mean"], row[m]["lo"], row[m]["hi"]) == pytest.approx(
              (d.mean(), lo, hi))
      ref = stats.ttest_rel(v[r]["yield"], v[row["vs"]]["yield"]).pvalue
      assert row["p"] == pytest.approx(1.0 if np.isnan(ref) else ref)
      ps.append(row["p"])
    # Holm's decisions: the literal step-down; adjusted p = max over ranks of (m-j+1) p_(j)
    assert [row["reject"] for row in fam["rows"].values()] == _holm_by_hand(ps)
    srt = np.sort(ps)
    adj = np.minimum(1, np.maximum.accumulate((22 - np.arange(22)) * srt))
    assert sorted(row["p_holm"] for row in fam["rows"].values()) == pytest.approx(adj)
  # the strong effects are found against min-max; nothing is found that p alone would not
  mm = rep["comparisons"]["min_max"]["rows"]
  assert mm["expected_oracle/pick_one"]["reject"] and mm["oracle"]["reject"]
  assert all(r["p"] <= 0.05 for r in mm.values() if r["reject"])
  h = rep["headroom"]
  d = v["expected_oracle/pick_one"]["yield"] - v["min_max/pick_one"]["yield"]
  assert h["mean"] == pytest.approx(d.mean()) and h["n"] == 60
  assert h["reach_physics"]["mean"] == 0.16 and (h["reach_physics"]["lo"],
                                                 h["reach_physics"]["hi"]) == (0.10, 0.23)
  # the files the plan's report promises
  saved = json.loads((tmp_path / "ladder_report.json").read_text())
  assert saved["comparisons"]["min_max"]["rows"]["oracle"]["reject"] == mm["oracle"]["reject"]
  table = (tmp_path / "ladder_table.md").read_text()
  assert doc["sha256"] in table and "a prefix" in table and "+0.16 [+0.10, +0.23]" in table
  assert table.count("| oracle |") == 3         # its means, and once against each baseline
  png = tmp_path / "ladder_forest.png"
  assert rep["plots"] == [str(png)] and png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_the_report_refuses_lines_of_another_plan(ladder_run, tmp_path):
  _, lines, doc = ladder_run
  runs = doc["plan"]["runs"]
  wrong = _write_run(tmp_path / "wrong", lines, PLAN, "0" * 64, runs)
  with pytest.raises(ValueError, match="not run under this plan"):
    ladder.ladder_report(wrong, PLAN, tmp_path / "o1")
  none = _write_run(tmp_path / "none", lines, PLAN, None, runs)
  with pytest.raises(ValueError, match="records the plan digest"):
    ladder.ladder_report(none, PLAN, tmp_path / "o2")
  nometa = tmp_path / "nometa"
  nometa.mkdir()
  (nometa / "plants.jsonl").write_text(json.dumps(lines[0]) + "\n")
  with pytest.raises(ValueError, match="meta"):
    ladder.ladder_report(nometa / "plants.jsonl", PLAN, tmp_path / "o3")
  other = _write_run(tmp_path / "runs", lines, PLAN, doc["sha256"], runs[:-1])
  with pytest.raises(ValueError, match="not the plan's"):
    ladder.ladder_report(other, PLAN, tmp_path / "o4")
  assert not any((tmp_path / f"o{i}").exists() for i in range(1, 5))


def test_the_prefix_rule_and_plants_outside_the_plan(ladder_run, tmp_path):
  _, lines, doc = ladder_run
  runs, digest = doc["plan"]["runs"], doc["sha256"]
  gap = _write_run(tmp_path / "gap", [ln for ln in lines if ln["plant"] != 300_007], PLAN,
                   digest, runs)
  with pytest.raises(ValueError, match="not a prefix"):
    experiments.read_plan_lines(gap, PLAN)
  rep = ladder.ladder_report(gap, PLAN, tmp_path / "g", allow_gaps=True, plots=False)
  assert rep["plants"]["missing"] == [300_007] and not rep["plants"]["prefix"]
  assert rep["plants"]["count"] == 59 and "NOT a prefix" in rep["table"]
  late = _write_run(tmp_path / "late", lines[1:], PLAN, digest, runs)   # 300,000 missing
  with pytest.raises(ValueError, match="not a prefix"):
    experiments.read_plan_lines(late, PLAN)
  out = _write_run(tmp_path / "out", lines + [dict(lines[0], plant=301_200)], PLAN, digest,
                   runs)
  with pytest.raises(ValueError, match="not the plan's seeds"):
    experiments.read_plan_lines(out, PLAN)
  short = dict(lines[3], runs={k: v for k, v in lines[3]["runs"].items() if k != "oracle"})
  bad = _write_run(tmp_path / "bad", lines[:3] + [short], PLAN, digest, runs)
  with pytest.raises(ValueError, match="has no run"):
    experiments.read_plan_lines(bad, PLAN)


def test_the_script_reports_and_harvests_nothing(ladder_run, tmp_path, capsys):
  path, _, _ = ladder_run
  mod = load_script("benchmarks/cluster_ladder.py")
  mod.main(["report", "--lines", str(path), "--out", str(tmp_path)])
  assert "Holm" in capsys.readouterr().out
  assert {p.name for p in tmp_path.iterdir()} == {"ladder_report.json", "ladder_table.md",
                                                  "ladder_forest.png"}


def test_a_small_plan_holm_decides_by_hand(tmp_path):
  """A three-run plan: the yield p-values, their Holm adjustment and decisions by hand."""
  plan = {"title": "toy", "plants": {"first": 5, "last": 44, "count": 40},
          "runs": ["min_max/pick_one", "a/pick_one", "b/pick_one", "c/pick_one"],
          "metrics": {"per_plant": list(METRICS)},
          "comparisons": {"baselines": ["min_max"]}, "correction": "Holm"}
  pf = tmp_path / "plan.json"
  digest = experiments.write_plan(pf, plan)
  lines = _fake_lines(plan["runs"], range(5, 45), seed=3,
                      shift={"a/pick_one": 1.0, "b/pick_one": 0.25})
  path = _write_run(tmp_path / "run", lines, pf, digest, plan["runs"])
  rep = experiments.ladder_analysis(experiments.read_plan_lines(path, pf))
  rows = rep["comparisons"]["min_max"]["rows"]
  y = {r: np.array([ln["runs"][r]["yield"] for ln in lines], float) for r in plan["runs"]}
  p = {r: stats.ttest_rel(y[r], y["min_max/pick_one"]).pvalue for r in rows}
  order = sorted(p, key=p.get)
  adj, run_max = {}, 0.0
  for k, r in enumerate(order):
    run_max = max(run_max, min(1.0, (3 - k) * p[r]))
    adj[r] = run_max
  for r in rows:
    assert rows[r]["p"] == pytest.approx(p[r]) and rows[r]["p_holm"] == pytest.approx(adj[r])
    assert rows[r]["reject"] == (adj[r] <= 0.05)
  assert rows["a/pick_one"]["reject"]
  assert "headroom" not in rep       # no expected-outcome oracle in this plan
