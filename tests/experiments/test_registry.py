"""Schedulers by name: parsing, errors, registration, and every registered scheduler on a
small physical plant."""

import dataclasses

import jax
import numpy as np
import pytest

from jaxpick import experiments, pipeline, schedule, sim
from jaxpick.data import Scene

CFG = pipeline.BenchmarkConfig(num_samples=4, num_steps=90, approach_steps=20, hold_steps=3)
SMALL = sim.PlantConfig(max_ripe=3, max_unripe=2)


def test_parse_names_labels_and_arguments(tmp_path):
  s = experiments.parse_scheduler("min_max")
  assert (s.label, s.name, s.arg) == ("min_max", "min_max", None)
  assert s.run_names(["pick_one", "pick_all"]) == ["min_max/pick_one", "min_max/pick_all"]
  s = experiments.parse_scheduler(f"mine=gat:{tmp_path}")
  assert (s.label, s.name, s.arg) == ("mine", "gat", str(tmp_path)) and str(s) == \
      f"mine=gat:{tmp_path}"
  assert experiments.parse_scheduler("expected_oracle").arg == "4"
  assert experiments.parse_scheduler("expected_oracle").run_names(["pick_one", "pick_all"]) == \
      ["expected_oracle/pick_one"]
  assert experiments.parse_scheduler("oracle").run_names(["pick_all"]) == ["oracle"]
  assert experiments.parse_scheduler("outcome:a=nearest").label == "outcome:a"


@pytest.mark.parametrize("spec,match", [
    ("foo", "unknown name 'foo'; known: .*class_rightmost"), ("min_max:2", "takes no argument"),
    ("gat", "needs an argument"), ("gat:/no/such/dir", "is not a folder"),
    ("expected_oracle:0", "roll-outs >= 1"), ("expected_oracle:x", "roll-outs"),
    ("a/b=min_max", "label"), ("", "expected"), ("gat:", "empty argument")])
def test_bad_specs_name_the_spec(spec, match):
  with pytest.raises(ValueError, match=match):
    experiments.parse_scheduler(spec)


def test_two_runs_of_one_label_are_refused():
  with pytest.raises(ValueError, match="given twice"):
    experiments.parse_schedulers(["min_max", "min_max"])
  assert [s.label for s in experiments.parse_schedulers(["min_max", "b=min_max"])] == \
      ["min_max", "b"]


def test_register_adds_a_scheduler_every_command_can_name(monkeypatch):
  from jaxpick.experiments import _registry
  monkeypatch.setattr(_registry, "_REGISTRY", dict(_registry._REGISTRY))

  @experiments.register("topmost", doc="smallest top edge first")
  def _topmost(ctx, arg):
    return lambda scene: np.flatnonzero(scene.ripe)[np.argsort(scene.boxes[scene.ripe, 1])]

  assert "topmost" in experiments.scheduler_names()
  assert "smallest top edge first" in experiments.scheduler_help()
  fn = experiments.make_scheduler("topmost", None)
  scene = Scene(file_name="s", width=100, height=100,
                boxes=np.array([[0, 50, 5, 5], [0, 10, 5, 5], [0, 30, 5, 5]], np.float32),
                ripe=np.ones(3, bool), occlusion=np.zeros(3, np.int64), order=np.zeros(3, int))
  assert fn(scene).tolist() == [1, 2, 0]
  with pytest.raises(ValueError, match="registered already"):
    experiments.register("topmost", doc="again")(_topmost)
  with pytest.raises(ValueError, match="identifier"):
    experiments.register("left most", doc="x")


def test_rules_by_name_are_the_schedule_rules():
  rng = np.random.default_rng(0)
  scene = Scene(file_name="s", width=640, height=480,
                boxes=np.column_stack([rng.uniform(0, 500, (6, 2)),
                                       rng.uniform(20, 60, (6, 2))]).astype(np.float32),
                ripe=np.array([1, 1, 0, 1, 1, 1], bool), occlusion=rng.integers(0, 4, 6),
                order=np.zeros(6, int), depth=rng.uniform(0.2, 0.5, 6))
  for rule in schedule.RULES:
    got = experiments.make_scheduler(rule, None)(scene)
    np.testing.assert_array_equal(got, schedule.rule_order(scene, rule))
  np.testing.assert_array_equal(experiments.make_scheduler("nearest", None)(scene),
                                schedule.nearest_order(scene))


def _every_spec(extra=()):
  names = [n for n in experiments.scheduler_names() if n not in ("gat", "outcome")]
  return tuple(f"expected_oracle:1" if n == "expected_oracle" else n for n in names) + \
      tuple(extra)


def _check_line(line, specs, plant_sim):
  runs = [r for s in experiments.parse_schedulers(specs) for r in s.run_names(["pick_one"])]
  assert list(line["runs"]) == runs
  for run, m in line["runs"].items():
    assert 0 <= m["yield"] <= m["ripe"] == int(plant_sim.plant.ripe.sum()), run
    assert m["attempts"] >= 0


def test_every_registered_scheduler_harvests_a_small_plant(demos, tmp_path):
  """Every registered scheduler but the two that need a trained model (tested below, slow)
  runs one Pick-One harvest of a small plant through the job a plant run executes."""
  path = sim.save_demos(tmp_path / "demos.npz", demos)
  specs = _every_spec()
  job = experiments.HarvestJob(specs, ("pick_one",), CFG, SMALL, demos=str(path))
  seed = next(s for s in range(50) if sim.make_plant(s, SMALL).ripe.sum() == 3)
  line = job.run(seed)
  _check_line(line, specs, sim.make_plant_sim(sim.make_plant(seed, SMALL)))
  assert line["rollouts"]["expected_oracle/pick_one"] > 0


@pytest.mark.slow
def test_learned_schedulers_by_name_harvest_a_small_plant(demos, tmp_path):
  from jaxpick.train import (OutcomeTrainConfig, load_config, train_and_evaluate,
                             train_outcome_run)
  from jaxpick.data import synthetic
  scenes = synthetic.generate_scenes(12, seed=0)
  cfg = load_config("tiny.json", ["epochs=1"])
  train_and_evaluate(cfg, tmp_path / "gat", train_scenes=scenes[:8], val_scenes=scenes[8:])
  labels = tmp_path / "labels"
  path = sim.save_demos(tmp_path / "demos.npz", demos)
  seed = next(s for s in range(50) if sim.make_plant(s, SMALL).ripe.sum() == 3)
  label_job = experiments.LabelJob(pipeline.OutcomeConfig(num_samples=1, bench=CFG), SMALL,
                                   demos=str(path))
  experiments.run_plants(label_job, [10_000, 10_001], labels / "outcomes.jsonl", workers=0,
                         progress=False)
  tiny = OutcomeTrainConfig(hidden=4, heads=2, num_layers=1, epochs=1, batch_size=4, members=1,
                            warmup_steps=1, dropout=0.0)
  train_outcome_run(tiny, labels, tmp_path / "outcome")
  specs = (f"gat:{tmp_path / 'gat'}", f"outcome:{tmp_path / 'outcome'}")
  line = experiments.HarvestJob(specs, ("pick_one",), CFG, SMALL, demos=str(path)).run(seed)
  _check_line(line, specs, sim.make_plant_sim(sim.make_plant(seed, SMALL)))


def test_the_oracles_need_the_physical_plant():
  assert experiments.make_scheduler("oracle", None) == "oracle"
  ctx = experiments.PlantContext(0, None, None, jax.random.key(0), CFG)
  assert experiments.make_scheduler("noisy_oracle", ctx) == "noisy_oracle"
  assert dataclasses.is_dataclass(ctx)


def test_the_source_first_pick_policies_by_name():
  """leftmost (the source's "leftest") and annotator (its "annotated" first pick: the
  synthetic scenes' simulated annotator on the camera's view)."""
  import types
  from jaxpick.data import synthetic
  boxes = np.array([[300, 100, 40, 40], [20, 300, 40, 40], [20, 100, 40, 40],
                    [900, 400, 40, 40], [600, 200, 40, 40]], np.float32)
  scene = Scene(file_name="s", width=1280, height=720, boxes=boxes,
                ripe=np.array([1, 1, 1, 0, 1], bool), occlusion=np.array([3, 3, 3, -1, 3]),
                order=np.zeros(5, int), depth=np.full(5, 0.3))
  assert experiments.make_scheduler("leftmost", None)(scene).tolist() == [2, 1, 0, 4]
  assert schedule.leftmost_order(scene).tolist() == [2, 1, 0, 4]
  ctx = experiments.PlantContext(7, None, None, jax.random.key(0), CFG)
  ann = experiments.make_scheduler("annotator", ctx)
  assert ann.observes and not getattr(ann, "privileged", False)
  obs = types.SimpleNamespace(depth=scene.depth, leaf_cover=np.zeros(5))
  first = ann(scene, obs=obs)
  assert sorted(first.tolist()) == [0, 1, 2, 4]            # every ripe detection, once
  again = experiments.make_scheduler("annotator", ctx)(scene, obs=obs)
  assert again.tolist() == first.tolist()                  # one person and stream per plant
  with pytest.raises(ValueError, match="observation"):
    ann(scene)
  # The person prefers free, right-hand berries: with the right-hand one under leaves, the
  # free one on its left is first far more often, over many plants (people).
  leafy = types.SimpleNamespace(depth=scene.depth, leaf_cover=np.array([0, 0, 0, 0, 0.95]))
  firsts = [experiments.make_scheduler(
      "annotator", experiments.PlantContext(p, None, None, None, CFG))(scene, obs=leafy)[0]
      for p in range(200)]
  assert np.mean(np.array(firsts) == 0) > np.mean(np.array(firsts) == 4)
  free = [experiments.make_scheduler(
      "annotator", experiments.PlantContext(p, None, None, None, CFG))(scene, obs=obs)[0]
      for p in range(200)]
  assert np.bincount(free).argmax() == 4                   # the rightmost, free: most often
  # The scheduler is the generator's annotator: the same person and choices give the
  # same order as annotate_order on those inputs.
  rng = np.random.default_rng(np.random.SeedSequence([7, experiments._registry.ANNOTATOR_STREAM]))
  person = synthetic.draw_annotator(rng)
  labels = synthetic.annotate_order(boxes, scene.ripe, scene.depth, np.zeros(5), person,
                                    rng=rng, width=1280)
  r = np.flatnonzero(scene.ripe)
  assert r[np.argsort(labels[r])].tolist() == first.tolist()
