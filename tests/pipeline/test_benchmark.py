"""The physical harvest benchmark: harvests, the oracle, the statistics, the report."""

import dataclasses
import json

import jax
import numpy as np
import pytest
from scipy import stats

from jaxpick import experiments, pipeline, sim, stats as jstats
from jaxpick.reports import benchmark as bench_report

pytestmark = pytest.mark.xdist_group("reach_benchmark")   # its fixtures built once, on one worker


CFG = pipeline.BenchmarkConfig(num_samples=4, num_steps=90, approach_steps=20, hold_steps=3)


@pytest.fixture(scope="module")
def plant_sim():
  seed = next(s for s in range(50) if sim.make_plant(s).ripe.sum() == 3)
  return sim.make_plant_sim(sim.make_plant(seed))


def _outcomes(h):
  return [(a.berry, None if a.outcome is None else
           (a.outcome.picked, a.outcome.target_damaged, a.outcome.newly_damaged,
            a.outcome.newly_lost, round(a.outcome.tcp_error, 12))) for a in h.attempts]


def test_two_runs_with_one_seed_give_identical_outcomes(library, plant_sim):
  mm = pipeline.heuristic_scheduler("min_max")
  a = pipeline.harvest_physical(plant_sim, library, mm, key=jax.random.key(4), cfg=CFG)
  b = pipeline.harvest_physical(plant_sim, library, mm, key=jax.random.key(4), cfg=CFG)
  assert _outcomes(a) == _outcomes(b)
  assert {k: v for k, v in a.metrics.items() if k != "wall_seconds"} == \
      {k: v for k, v in b.metrics.items() if k != "wall_seconds"}
  np.testing.assert_array_equal(a.state.rest, b.state.rest)
  np.testing.assert_array_equal(a.trajectories, b.trajectories)
  m = a.metrics
  assert m["attempts"] == len(a.attempts) <= m["ripe"] == plant_sim.plant.ripe.sum()
  assert 0 <= m["yield"] <= m["ripe"]
  assert m["yield"] == int((a.state.picked & ~a.state.damaged & plant_sim.plant.ripe).sum())
  assert m["sim_seconds"] == pytest.approx(
      sum(x.outcome is not None for x in a.attempts) * (CFG.total_steps - 1) / 30)


def test_modes_and_the_oracle(library, plant_sim):
  order = []

  def reverse(scene):
    order.append(scene.n_ripe)
    return np.flatnonzero(scene.ripe)[::-1]

  one = pipeline.harvest_physical(plant_sim, library, reverse, key=jax.random.key(1), cfg=CFG,
                                  mode="pick_one")
  calls_one = len(order)
  order.clear()
  pipeline.harvest_physical(plant_sim, library, reverse, key=jax.random.key(1), cfg=CFG,
                            mode="pick_all")
  assert len(order) == 1 and calls_one == len(one.attempts)   # Pick-All schedules once
  orc = pipeline.harvest_physical(plant_sim, library, "oracle", key=jax.random.key(1), cfg=CFG)
  assert orc.mode == "oracle"
  assert all(a.outcome.picked for a in orc.attempts)           # it commits only successes
  assert orc.metrics["lost"] == 0 or orc.metrics["yield"] >= 1
  assert all(a.target_error == 0.0 for a in orc.attempts)      # exact targets
  noisy = pipeline.harvest_physical(plant_sim, library, "noisy_oracle", key=jax.random.key(1),
                                    cfg=CFG)
  assert noisy.mode == "noisy_oracle" and noisy.attempts
  assert all(a.outcome.picked for a in noisy.attempts)
  err = np.array([a.target_error for a in noisy.attempts])
  assert (err > 0).all() and (err < 0.03).all()                # the detector's few mm
  with pytest.raises(ValueError, match="mode"):
    pipeline.harvest_physical(plant_sim, library, reverse, key=jax.random.key(1), mode="all")
  with pytest.raises(ValueError, match="ripe"):
    pipeline.harvest_physical(plant_sim, library, lambda s: np.arange(s.n),
                              key=jax.random.key(1), cfg=CFG)


def test_retries_try_a_missed_berry_again(library, plant_sim, monkeypatch):
  """With retries=1 a berry whose first reach missed (the plant unchanged) is scheduled and
  tried once more; with 0, the benchmark's protocol, never. Pick-All re-queues the miss."""
  real = pipeline._benchmark.sim.reach_outcome
  seen = []

  def first_misses(ps, state, trace, row, berry, pick):
    out, new = real(ps, state, trace, row, berry, pick)
    seen.append(berry)
    if seen.count(berry) == 1:   # a miss that leaves the plant as it was
      return dataclasses.replace(out, picked=False, target_damaged=False, newly_damaged=(),
                                 newly_lost=()), state
    return out, new

  monkeypatch.setattr(pipeline._benchmark.sim, "reach_outcome", first_misses)
  mm = pipeline.heuristic_scheduler("min_max")
  for mode in ("pick_one", "pick_all"):
    seen.clear()
    h0 = pipeline.harvest_physical(plant_sim, library, mm, key=jax.random.key(2), cfg=CFG,
                                   mode=mode)
    tried = [a.berry for a in h0.attempts if a.outcome is not None]
    assert h0.metrics["yield"] == 0 and len(tried) == len(set(tried)) >= 1
    seen.clear()
    h1 = pipeline.harvest_physical(plant_sim, library, mm, key=jax.random.key(2), mode=mode,
                                   cfg=dataclasses.replace(CFG, retries=1))
    tried1 = [a.berry for a in h1.attempts if a.outcome is not None]
    assert all(tried1.count(b) == 2 for b in set(tried1)), (mode, tried1)
    if mode == "pick_all":   # the misses come again after the whole first order
      n = len(set(tried1))
      assert tried1[:n] == tried1[n:]
    assert h1.metrics["attempts"] == len(h1.attempts) <= 2 * plant_sim.plant.ripe.sum()
    assert h1.metrics["yield"] >= 1
  with pytest.raises(ValueError, match="retries"):
    pipeline.BenchmarkConfig(retries=-1)


def test_mean_ci_and_paired_differences_against_scipy():
  rng = np.random.default_rng(0)
  x = rng.normal(2.0, 1.0, 30)
  c = jstats.mean_ci(x)
  lo, hi = stats.t.interval(0.95, 29, loc=x.mean(), scale=stats.sem(x))
  assert c["mean"] == pytest.approx(x.mean()) and c["lo"] == pytest.approx(lo)
  assert c["hi"] == pytest.approx(hi) and c["n"] == 30
  base = {p: {m: 1.0 for m in pipeline.BENCHMARK_METRICS} for p in range(30)}
  better = {p: {**base[p], "yield": 1.0 + (1.0 if p % 3 else 0.0)} for p in range(30)}
  same = {p: dict(base[p]) for p in range(30)}
  s = jstats.summarize({"min_max/pick_one": base, "x/pick_one": better,
                          "y/pick_one": same, "oracle": better})
  d = s["x/pick_one"]["diff_vs_min_max"]["yield"]
  assert d["significant"] and d["mean"] == pytest.approx(20 / 30)
  assert not s["y/pick_one"]["diff_vs_min_max"]["yield"]["significant"]
  assert s["oracle"]["diff_vs_min_max"]["baseline"] == "min_max/pick_one"
  assert "diff_vs_min_max" not in s["min_max/pick_one"]


def test_benchmark_report_from_plant_lines(tmp_path):
  rng = np.random.default_rng(1)
  with (tmp_path / "plants_0of1.jsonl").open("w") as f:
    for p in range(12):
      runs = {r: {m: float(rng.integers(0, 4)) for m in pipeline.BENCHMARK_METRICS}
              for r in ("min_max/pick_one", "random/pick_one", "oracle")}
      f.write(json.dumps({"plant": p, "n_ripe": 3, "n_unripe": 2, "runs": runs, "picks": {},
                          "seconds": 1.0}) + "\n")
  rep = bench_report.benchmark_report(tmp_path)
  assert rep["n_plants"] == 12 and rep["ripe_total"] == 36
  assert (tmp_path / "report.json").is_file() and (tmp_path / "table.md").is_file()
  assert all(pathlib_exists(p) for p in rep["plots"])
  assert "oracle" in rep["table"] and "random/pick_one" in rep["oracle_vs"]
  with pytest.raises(ValueError, match="no plants"):
    bench_report.benchmark_report(tmp_path / "empty")


def pathlib_exists(p):
  import pathlib
  return pathlib.Path(p).is_file()


@pytest.mark.slow
def test_run_benchmark_writes_and_resumes(demos, tmp_path, monkeypatch):
  monkeypatch.setattr(sim, "make_plant", _small_plant(sim.make_plant))
  path = sim.save_demos(tmp_path / "demos.npz", demos)
  job = experiments.benchmark_job(("min_max",), modes=("pick_one",), oracle=False, demos=path,
                                  cfg=CFG)
  out = tmp_path / "b" / "plants.jsonl"
  s = experiments.run_plants(job, [0, 1], out, workers=0, progress=False)
  lines = out.read_text().splitlines()
  assert sorted(json.loads(x)["plant"] for x in lines) == [0, 1] and s.written == 2
  s = experiments.run_plants(job, [0, 1], out, workers=0)   # resumes: nothing added
  assert out.read_text().splitlines() == lines and s.written == 0 and s.done_before == 2
  assert bench_report.benchmark_report(tmp_path / "b", plots=False)["n_plants"] == 2


def _small_plant(make):
  def fn(seed, config=sim.PlantConfig()):
    return make(seed, dataclasses.replace(config, max_ripe=2, max_unripe=1))
  return fn
