"""Pre-registered plans: written once, hashed, checked before a run."""

import json
import os
import time

import pytest

from jaxpick import experiments

from .toyjobs import Toy

PLAN = {"title": "t", "plants": [0, 1, 2], "metrics": ["yield"],
        "comparisons": ["a - b > 0"], "correction": "none (one look)"}


def test_a_plan_is_hashed_never_rewritten_and_checked(tmp_path):
  path = tmp_path / "plan.json"
  digest = experiments.write_plan(path, PLAN)
  assert experiments.check_plan(path)["sha256"] == digest
  with pytest.raises(ValueError, match="never rewritten"):
    experiments.write_plan(path, PLAN)
  with pytest.raises(ValueError, match="does not state"):
    experiments.write_plan(tmp_path / "p2.json", {"title": "t"})
  doc = json.loads(path.read_text())
  doc["plan"]["plants"] = [0, 1]                      # edited after registration
  path.write_text(json.dumps(doc))
  with pytest.raises(ValueError, match="edited after it was written"):
    experiments.check_plan(path)
  with pytest.raises(ValueError, match="no such file"):
    experiments.check_plan(tmp_path / "none.json")


def test_a_run_names_its_plan_and_a_late_plan_is_refused(tmp_path):
  plan = tmp_path / "plan.json"
  experiments.write_plan(plan, PLAN)
  out = tmp_path / "run" / "toy.jsonl"
  experiments.run_plants(Toy(), [0, 1], out, workers=0, plan=plan, progress=False)
  meta = json.loads((tmp_path / "run" / "toy.jsonl.meta.json").read_text())
  assert meta["plans"][str(plan)] == experiments.check_plan(plan)["sha256"]
  late_out = tmp_path / "late" / "toy.jsonl"        # a run started before its plan
  experiments.run_plants(Toy(), [0], late_out, workers=0, progress=False)
  past = time.time() - 3600
  os.utime(tmp_path / "late" / "toy.jsonl.meta.json", (past, past))
  late = tmp_path / "late_plan.json"
  experiments.write_plan(late, PLAN)
  with pytest.raises(ValueError, match="a plan must come before its run"):
    experiments.run_plants(Toy(), [0, 1], late_out, workers=0, plan=late)


def test_run_plan_harvests_the_plans_plants_under_it(tmp_path):
  plan = tmp_path / "plan.json"
  experiments.write_plan(plan, {**PLAN, "plants": {"first": 5, "last": 8, "count": 4},
                                "stopping": {"deadline": "2999-01-01T00:00:00+00:00"}})
  out = tmp_path / "runs.jsonl"
  s = experiments.run_plan(Toy(), plan, out, workers=0, progress=False)
  assert s.written == 4
  assert sorted(json.loads(x)["plant"] for x in out.read_text().splitlines()) == [5, 6, 7, 8]
  meta = json.loads(out.with_name(out.name + ".meta.json").read_text())
  assert meta["plans"][str(plan)] == experiments.check_plan(plan)["sha256"]


def test_run_plan_time_limit_pauses_and_a_rerun_resumes(tmp_path):
  plan = tmp_path / "plan.json"
  experiments.write_plan(plan, {**PLAN, "plants": {"first": 5, "last": 8, "count": 4},
                                "stopping": {"deadline": "2999-01-01T00:00:00+00:00"}})
  out = tmp_path / "runs.jsonl"
  s = experiments.run_plan(Toy(), plan, out, time_limit=1e-9, workers=0, progress=False)
  assert (s.written, s.skipped) == (0, 4)
  s = experiments.run_plan(Toy(), plan, out, workers=0, progress=False)
  assert (s.written, s.done_before) == (4, 0)
  with pytest.raises(ValueError, match="time_limit"):
    experiments.run_plan(Toy(), plan, out, time_limit=0, workers=0, progress=False)


def test_frozen_files_are_checked_file_by_file(tmp_path):
  (tmp_path / "models" / "a" / "ckpt").mkdir(parents=True)
  (tmp_path / "models" / "a" / "ckpt" / "w.bin").write_bytes(b"\x00\x01")
  (tmp_path / "models" / "b").mkdir()
  (tmp_path / "models" / "b" / "config.json").write_text("{}")
  manifest = tmp_path / "models.json"
  digest = experiments.freeze_files(manifest, ["models/a", "models/b"], {"how": "toy"})
  doc = experiments.check_frozen(manifest)
  assert doc["sha256"] == digest and set(doc["frozen"]["files"]) == \
      {"models/a/ckpt/w.bin", "models/b/config.json"}
  with pytest.raises(ValueError, match="never re-frozen"):
    experiments.freeze_files(manifest, ["models/a"], {})
  (tmp_path / "models" / "a" / "ckpt" / "w.bin").write_bytes(b"\x00\x02")
  with pytest.raises(ValueError, match=r"changed \['models/a/ckpt/w.bin'\]"):
    experiments.check_frozen(manifest)
  (tmp_path / "models" / "a" / "ckpt" / "w.bin").write_bytes(b"\x00\x01")
  (tmp_path / "models" / "b" / "extra.txt").write_text("x")
  with pytest.raises(ValueError, match=r"added \['models/b/extra.txt'\]"):
    experiments.check_frozen(manifest)
  (tmp_path / "models" / "b" / "extra.txt").unlink()
  (tmp_path / "models" / "b" / "config.json").unlink()
  with pytest.raises(ValueError, match=r"missing \['models/b/config.json'\]"):
    experiments.check_frozen(manifest)
  with pytest.raises(ValueError, match="hold no file"):
    (tmp_path / "m2").mkdir()
    experiments.freeze_files(tmp_path / "m2.json", ["m2"], {})
  doc = json.loads(manifest.read_text())
  doc["frozen"]["info"]["how"] = "edited"
  manifest.write_text(json.dumps(doc))
  with pytest.raises(ValueError, match="SHA-256"):
    experiments.check_frozen(manifest)
