"""The registered plan of the ladder on the cluster physics (benchmarks/plans/cluster_ladder.json):
its hash holds, it states what docs/pipeline.md says, its runs are the job's, and no label job
may use its test plants."""

import importlib.util
import pathlib

import pytest

from jaxpick import experiments, pipeline

ROOT = pathlib.Path(__file__).resolve().parents[2]
PLAN = ROOT / "benchmarks" / "plans" / "cluster_ladder.json"


def _script():
  spec = importlib.util.spec_from_file_location("cluster_ladder",
                                                ROOT / "benchmarks" / "cluster_ladder.py")
  mod = importlib.util.module_from_spec(spec)
  spec.loader.exec_module(mod)
  return mod


def test_the_registered_plan_holds_and_names_the_runs(tmp_path, monkeypatch):
  doc = experiments.check_plan(PLAN)
  plan = doc["plan"]
  assert set(experiments.PLAN_KEYS) <= set(plan)
  assert (plan["plants"]["first"], plan["plants"]["last"], plan["plants"]["count"]) == \
      (300_000, 301_199, 1_200)
  assert plan["metrics"]["per_plant"] == ["yield", "ripe_damaged", "lost"]
  assert plan["comparisons"]["baselines"] == ["min_max", "nearest"]
  assert "Holm" in plan["correction"] and plan["stopping"]["deadline"]
  assert plan["physics"]["benchmark_config"]["physics"] == "cluster"
  mod = _script()
  assert plan["runs"] == mod.RUNS and len(mod.RUNS) == 24
  assert doc["sha256"] in (ROOT / "docs" / "pipeline.md").read_text()
  # The job the run builds has exactly the plan's runs (trained rungs: any folders here).
  (tmp_path / "gat").mkdir()
  (tmp_path / "outcome").mkdir()
  monkeypatch.chdir(tmp_path)   # no runs/demos/demos.npz here (a main job's would be refused)
  job = mod._job(str(tmp_path / "gat"), str(tmp_path / "outcome"))
  assert job.runs() == plan["runs"] and job.cfg == pipeline.BenchmarkConfig(physics="cluster")
  assert job.seed == 0 and job.plant_config is None and job.demos is None


def test_label_jobs_refuse_the_ladder_plants(tmp_path):
  with pytest.raises(ValueError, match="cluster ladder"):
    experiments.run_plants(experiments.LabelJob(), [10_000, 300_123], tmp_path / "o.jsonl",
                           workers=0)
  assert not (tmp_path / "o.jsonl").exists()
