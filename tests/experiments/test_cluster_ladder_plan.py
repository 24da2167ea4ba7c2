"""The registered plans of the ladder on the cluster physics: v2
(benchmarks/plans/cluster_ladder_v2.json, the one that runs) and v1 (cluster_ladder.json,
superseded under the rolled camera). Their hashes hold, v2 states what docs/pipeline.md says
and differs from v1 only where it says, its runs are the job's, and no label job may use the
test plants."""

import pathlib

import pytest

from jaxpick import experiments, pipeline

from tests.helpers import load_script

ROOT = pathlib.Path(__file__).resolve().parents[2]
PLAN = ROOT / "benchmarks" / "plans" / "cluster_ladder_v2.json"
PLAN_V1 = ROOT / "benchmarks" / "plans" / "cluster_ladder.json"


def _script():
  return load_script("benchmarks/cluster_ladder.py")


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


def test_the_run_uses_only_the_frozen_rungs(tmp_path, monkeypatch):
  import json
  mod = _script()
  models = tmp_path / "ladder_models"
  monkeypatch.setattr(mod, "MODELS", models)
  monkeypatch.setattr(mod, "FROZEN", models / "frozen.json")
  out = tmp_path / "out" / "plants.jsonl"
  with pytest.raises(SystemExit, match="no such file"):
    mod._frozen_job(out)
  for name in ("gat", "outcome"):
    (tmp_path / name / "checkpoints").mkdir(parents=True)
    (tmp_path / name / "config.json").write_text("{}")
    (tmp_path / name / "checkpoints" / "w").write_bytes(name.encode())
    (tmp_path / name / "plots").mkdir()
    (tmp_path / name / "plots" / "curve.png").write_bytes(b"png")
  labels = tmp_path / "labels"
  labels.mkdir()
  (labels / "outcomes.jsonl").write_text(
      "".join(json.dumps({"plant": p}) + "\n" for p in (10_000, 10_001, 10_003)))
  (labels / "outcomes.jsonl.meta.json").write_text("{}")
  mod._freeze(str(tmp_path / "gat"), str(tmp_path / "outcome"), str(labels))
  doc = json.loads((models / "frozen.json").read_text())
  assert doc["frozen"]["info"]["labels"]["plants"] == 3
  assert doc["frozen"]["info"]["labels"]["prefix_end"] == 10_001
  assert "gat/plots/curve.png" not in doc["frozen"]["files"]   # plots are not frozen
  assert "labels/outcomes.jsonl.gz" in doc["frozen"]["files"]
  with pytest.raises(SystemExit, match="frozen once"):
    mod._freeze(str(tmp_path / "gat"), str(tmp_path / "outcome"), str(labels))
  monkeypatch.chdir(tmp_path)   # no runs/demos/demos.npz here
  job = mod._frozen_job(out)
  assert f"gat:{models / 'gat'}" in job.schedulers and \
      f"outcome:{models / 'outcome'}" in job.schedulers
  (models / "outcome" / "checkpoints" / "w").write_bytes(b"retrained")
  with pytest.raises(SystemExit, match="changed"):
    mod._frozen_job(out)


def test_plan_v1_is_refused_under_the_upright_camera(tmp_path):
  """Plan v1 records no camera (it was registered under the camera turned by 90 degrees):
  the run refuses it before any plant; a plan recording today's mount passes the check."""
  import numpy as np
  from jaxpick import sim
  mod = _script()
  with pytest.raises(SystemExit, match="camera"):
    mod._camera_check(PLAN_V1)
  mod._camera_check(PLAN)
  plan = dict(experiments.check_plan(PLAN_V1)["plan"])
  plan["camera"] = {"hand_T_cam": np.asarray(sim.CameraParams().hand_T_cam).tolist()}
  path = tmp_path / "v2.json"
  experiments.write_plan(path, plan)
  mod._camera_check(path)
  plan["camera"] = {"hand_T_cam": np.eye(4).tolist()}
  experiments.write_plan(tmp_path / "old.json", plan)
  with pytest.raises(SystemExit, match="camera"):
    mod._camera_check(tmp_path / "old.json")


def test_v2_is_v1_but_for_the_camera_the_scorer_and_the_deadline():
  """v2 keeps v1's plants, runs, physics, metrics, comparisons and correction; it records the
  upright camera and names v1 (with v1's digest) as superseded."""
  import numpy as np
  from jaxpick import sim
  v1, v2 = experiments.check_plan(PLAN_V1), experiments.check_plan(PLAN)
  assert v1["sha256"] == _script().PLAN_V1_SHA256 == v2["plan"]["supersedes"]["sha256"]
  a, b = v1["plan"], v2["plan"]
  for k in ("plants", "runs", "physics", "metrics", "comparisons", "correction",
            "common_random_numbers", "demonstrations", "where"):
    assert a[k] == b[k], k
  np.testing.assert_allclose(b["camera"]["hand_T_cam"], sim.CameraParams().hand_T_cam)
  assert not np.allclose(b["camera"]["hand_T_cam"][0][:3], [1.0, 0.0, 0.0])
  assert b["stopping"]["deadline"] > a["stopping"]["deadline"]
  assert v1["sha256"] in (ROOT / "docs" / "pipeline.md").read_text()


def test_an_output_started_under_the_old_camera_is_not_resumed(tmp_path):
  """A job's description records the default camera, so the lines of a run started under the
  camera of before 2026-12-25 (its description has no camera) are not extended."""
  import json
  from jaxpick.experiments import _runner
  job = experiments.HarvestJob(("min_max",), ("pick_one",),
                               pipeline.BenchmarkConfig(physics="cluster"))
  out = tmp_path / "plants.jsonl"
  out.write_text(json.dumps({"plant": 1}) + "\n")
  old = {k: v for k, v in json.loads(json.dumps(job.describe(), default=str)).items()
         if k != "camera"}
  out.with_name(out.name + ".meta.json").write_text(json.dumps({"describe": old}))
  with pytest.raises(ValueError, match="camera"):
    _runner._check_meta(out, job)
  assert job.describe()["camera"]["hand_T_cam"][0][:3] == [0.0, -1.0, 0.0]
  assert experiments.LabelJob().describe()["camera"] == job.describe()["camera"]
