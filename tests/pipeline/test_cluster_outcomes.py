"""Candidate roll-outs on the cluster physics (issue 24): a roll-out is the whole pick the
cluster benchmark executes, so the expected-outcome oracle and the label generator run there."""

import json

import jax
import numpy as np
import pytest

from jaxpick import experiments, pipeline, sim
from jaxpick.experiments import _jobs
from jaxpick.pipeline import _outcomes

CFG = pipeline.BenchmarkConfig(num_samples=4, num_steps=90, approach_steps=20, hold_steps=3,
                               physics="cluster")
# Label and test seeds >= 10,000: never the benchmark's plants, never the ladder's 300,000..
SEED = next(s for s in range(10_000, 10_200)
            if sim.make_plant(s, sim.CLUSTER_PLANTS).ripe.sum() == 2
            and sim.make_plant(s, sim.CLUSTER_PLANTS).n_berries <= 4)


def _first_look(cs, state):
  scene3d = sim.cluster_scene(cs, state)
  q_view = pipeline.view_configuration(scene3d.berries[state.present & cs.plant.ripe])
  obs = pipeline.observe(scene3d, present=state.present, ripe=cs.plant.ripe, q_view=q_view)
  return scene3d, obs


def test_cluster_rollouts_are_the_benchmark_pick(library):
  """Roll-out k of a candidate is the cluster benchmark's pick: the same noisy target and
  ProMP sample, executed by execute_pick from the current state, give the same label row and
  the same next state; the state rolled out from is not changed."""
  cs = pipeline.benchmark_sim(SEED, CFG)
  state = sim.initial_cluster_state(cs)
  before = {f: np.copy(getattr(state, f)) for f in ("qpos", "rest", "attached", "present")}
  scene3d, obs = _first_look(cs, state)
  dets = np.flatnonzero(obs.scene.ripe)
  cfg = pipeline.OutcomeConfig(num_samples=2, explore=0.0, bench=CFG)
  key = jax.random.key(7)
  cands, new_states, n, n_phys = pipeline.rollout_candidates(cs, library, state, scene3d, obs,
                                                             dets, key=key, cfg=cfg)
  assert n == len(new_states) > 0
  assert n_phys == n * (CFG.executed_steps - 1) * cs.substeps
  for f, v in before.items():
    np.testing.assert_array_equal(getattr(state, f), v, err_msg=f)
  checked = 0
  for ci, c in enumerate(cands):
    for k in range(cfg.num_samples):
      k_det, k_reach = jax.random.split(_outcomes._sample_key(key, c["berry"], k))
      target = _outcomes._target(obs, c["det"], k_det, CFG, sim.CameraParams())
      full, _ = pipeline.plan_pick(library, target, obs.q_view, scene3d, state.present,
                                   c["berry"], key=k_reach, cfg=CFG)
      if not len(full):
        assert c["samples"][k] == [0.0] * 6 and (ci, k) not in new_states
        continue
      out, new = sim.execute_pick(cs, state, full[0], c["berry"], n_reach=CFG.num_steps)
      harmed = set(out.newly_damaged) | set(out.newly_lost)
      expect = [float(out.picked), float(out.target_damaged), len(out.newly_damaged),
                len(out.newly_lost), sum(1 for i in harmed if cs.plant.ripe[i]),
                float(np.delete(out.displacement, c["berry"]).sum())]
      assert c["samples"][k] == np.round(np.array(expect), 5).tolist()
      np.testing.assert_array_equal(new_states[(ci, k)].qpos, new.qpos)
      np.testing.assert_array_equal(new_states[(ci, k)].picked, new.picked)
      checked += 1
  assert checked >= 1
  with pytest.raises(ValueError, match="physics"):   # a cluster plant with reach settings
    pipeline.rollout_candidates(cs, library, state, scene3d, obs, dets, key=key,
                                cfg=pipeline.OutcomeConfig(num_samples=1))
  with pytest.raises(ValueError, match="MuJoCo C only"):
    pipeline.OutcomeConfig(backend="mjx", bench=CFG)


@pytest.mark.slow
def test_expected_oracle_harvests_a_cluster_plant(library, monkeypatch):
  """The expected-outcome oracle by name on the cluster physics: its first choice is the
  argmax of its own candidate roll-out means (label value, ties by the depth rule), the
  harvest executes that choice first, and the plant line has the cluster pick fields."""
  cfg = pipeline.OutcomeConfig(num_samples=2, explore=0.0, bench=CFG)
  cs = pipeline.benchmark_sim(SEED, CFG)
  key = jax.random.fold_in(jax.random.key(0), SEED)
  state = sim.initial_cluster_state(cs)
  scene3d, obs = _first_look(cs, state)
  oracle = pipeline.ExpectedOutcomeOracle(cs, library, key=key, cfg=cfg)
  order = oracle(obs.scene, obs=obs, scene3d=scene3d, state=state)
  dets = np.flatnonzero(obs.scene.ripe)
  assert sorted(order.tolist()) == dets.tolist()
  cands, _, n, _ = pipeline.rollout_candidates(cs, library, state, scene3d, obs, dets,
                                               key=jax.random.fold_in(key, 3_000_000), cfg=cfg)
  assert oracle.rollouts == n > 0
  value = {c["det"]: pipeline.candidate_value(c) for c in cands}
  best = [d for d in dets.tolist() if value[d] == max(value.values())]
  depth_first = [d for d in pipeline.nearest_scheduler()(obs.scene).tolist() if d in best]
  assert int(order[0]) == depth_first[0]

  monkeypatch.setattr(_jobs, "_library", lambda demos: (library, "fixture"))
  job = experiments.HarvestJob(("min_max", "expected_oracle:2"), ("pick_one",), CFG)
  line = job.run(SEED)
  assert list(line["runs"]) == ["min_max/pick_one", "expected_oracle/pick_one"]
  assert line["rollouts"]["expected_oracle/pick_one"] > 0
  picks = line["picks"]["expected_oracle/pick_one"]
  assert picks and picks[0][0] == int(obs.berry_index[order[0]])
  assert all(p[1] is None or len(p[1]) == 11 for p in picks)   # with grasped .. returned
  m = line["runs"]["expected_oracle/pick_one"]
  assert 0 <= m["yield"] <= m["ripe"] == 2


LABEL_FIELDS = {"version", "plant", "n_ripe", "n_unripe", "wall_seconds", "metrics", "labels",
                "rollouts", "physics_steps", "steps"}
CANDIDATE_FIELDS = {"det", "berry", "clean", "picked", "target_damaged", "others_damaged",
                    "others_lost", "ripe_harmed", "disturbance", "feasible", "samples"}


def test_cluster_label_job_writes_documented_lines_twice_the_same(library, tmp_path,
                                                                  monkeypatch):
  """LabelJob with physics="cluster" writes the label line of docs/outcomes.md (every field),
  on the cluster generator's plant; one seed twice gives the same line."""
  monkeypatch.setattr(_jobs, "_library", lambda demos: (library, "fixture"))
  job = experiments.LabelJob(pipeline.OutcomeConfig(num_samples=1, bench=CFG))
  assert job.describe()["plant_config"]["unripe_sizes"] is True   # sim.CLUSTER_PLANTS
  lines = []
  for name in ("a", "b"):
    path = tmp_path / name / "outcomes.jsonl"
    experiments.run_plants(job, [SEED], path, workers=0, progress=False)
    lines.append(json.loads(path.read_text()))
  a, b = ({k: v for k, v in x.items() if k != "wall_seconds"} for x in lines)
  assert a == b
  rec = lines[0]
  assert set(rec) == LABEL_FIELDS and rec["plant"] == SEED and rec["n_ripe"] == 2
  assert set(rec["metrics"]) == {"yield", "ripe_damaged", "lost"}
  assert rec["rollouts"] >= 1 and rec["labels"] == sum(len(s["candidates"])
                                                       for s in rec["steps"])
  assert rec["physics_steps"] == rec["rollouts"] * (CFG.executed_steps - 1) * CFG.cluster_substeps
  for s in rec["steps"]:
    assert {"t", "scene", "berry_index", "candidates", "chosen", "chosen_by"} <= set(s)
    for c in s["candidates"]:
      assert set(c) == CANDIDATE_FIELDS
      assert len(c["samples"]) == 1 and len(c["samples"][0]) == len(_outcomes.SAMPLE_FIELDS)
      assert 0.0 <= c["clean"] <= c["picked"] <= 1.0


def test_generate_command_takes_the_physics(tmp_path, capsys):
  """jaxpick-outcomes generate --physics cluster; MJX is refused there before any plant runs."""
  from jaxpick.cli import outcomes
  with pytest.raises(SystemExit) as e:
    outcomes.run(["generate", "--physics", "cluster", "--backend", "mjx", "--workers", "0",
                  "--out", str(tmp_path)])
  assert e.value.code == 2 and "MuJoCo C only" in capsys.readouterr().err
  assert not (tmp_path / "outcomes.jsonl").exists()
  args = outcomes.parser().parse_args(["generate", "--physics", "cluster"])
  assert args.physics == "cluster"
