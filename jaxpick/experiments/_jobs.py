"""Plant jobs: what one task of a plant run does, as a small, picklable, hashable spec.

A job is a frozen dataclass with ``run(plant) -> record`` (a JSON-able dict holding
``"plant"``) and ``describe() -> dict`` (what identifies the job's results: a rerun into the
same file must describe the same job). Its expensive parts (the ProMP library, a restored
checkpoint) are built once per worker process and cached there, keyed by the job's fields.

- :class:`HarvestJob`: every run of one benchmark plant (named schedulers in each mode, the
  oracles), the benchmark's plant line (:func:`jaxpick.pipeline.harvest_plant`);
- :class:`LabelJob`: the outcome labels of one generated plant
  (:func:`jaxpick.pipeline.label_plant`), the label file's line.
"""

from __future__ import annotations

import dataclasses
import functools
import pathlib
import time
from collections.abc import Sequence

import jax
import numpy as np

from jaxpick import pipeline, sim
from jaxpick.data import to_jsonable
from jaxpick.experiments._registry import (PlantContext, make_scheduler, parse_schedulers)


def resolve_demos(demos) -> str | None:
  """The demonstration file a job names: ``demos`` as an absolute path, or
  ``runs/demos/demos.npz`` when it exists, or None (every worker then generates the same set,
  :func:`jaxpick.sim.make_demos` with key 0). Resolved on the driver, so that workers started
  elsewhere read the same file.

  Raises:
    ValueError: ``demos`` is given and is not a file.
  """
  if demos is None:
    default = pathlib.Path("runs/demos/demos.npz")
    return str(default.resolve()) if default.is_file() else None
  p = pathlib.Path(demos)
  if not p.is_file():
    raise ValueError(f"demos: {demos} is not a file (a jaxpick-demos .npz)")
  return str(p.resolve())


@functools.lru_cache(maxsize=4)
def _library(demos: str | None):
  """``(ProMPLibrary, where)`` of a demonstration file, once per process."""
  d, where = sim.load_or_make_demos(demos)
  return pipeline.fit_library(d), where


def _camera() -> dict:
  """The camera a job's harvests observe through (the default :class:`jaxpick.sim.CameraParams`):
  part of its description, so that an output started under another default (the camera
  turned by 90 degrees before 2026-12-25) is not resumed under this one."""
  c = sim.CameraParams()
  return {"hand_T_cam": np.asarray(c.hand_T_cam).tolist(), "size": [c.width, c.height],
          "f": [c.fx, c.fy], "c": [c.cx, c.cy]}


@dataclasses.dataclass(frozen=True)
class HarvestJob:
  """Every run of one benchmark plant, with common random numbers across the runs.

  Attributes:
    schedulers: scheduler specs (:func:`jaxpick.experiments.parse_scheduler`), run in this
      order; ``oracle`` / ``noisy_oracle`` become the runs of those names.
    modes: harvest modes of the schedulers that run in them.
    cfg: the harvest settings (``cfg.physics``: the reach or the cluster physics).
    plant_config: the plant generator's settings; None: the one of ``cfg.physics``
      (:func:`jaxpick.pipeline.benchmark_sim`).
    seed: root seed; plant ``p`` is harvested with ``fold_in(key(seed), p)`` by every run.
    demos: the demonstration file (:func:`resolve_demos`), None: generated.
  """
  schedulers: tuple[str, ...]
  modes: tuple[str, ...] = ("pick_one", "pick_all")
  cfg: pipeline.BenchmarkConfig = pipeline.BenchmarkConfig()
  plant_config: sim.PlantConfig | None = None
  seed: int = 0
  demos: str | None = None
  tag = "plants"

  def __post_init__(self):
    object.__setattr__(self, "schedulers", tuple(self.schedulers))
    object.__setattr__(self, "modes", tuple(self.modes))
    bad = [m for m in self.modes if m not in ("pick_one", "pick_all")]
    if bad or not self.modes:
      raise ValueError(f"HarvestJob: modes must be pick_one and/or pick_all, got {self.modes}")
    if not self.schedulers:
      raise ValueError("HarvestJob: no scheduler given")
    parse_schedulers(self.schedulers)   # unknown names and bad arguments fail here

  def runs(self) -> list[str]:
    """The run names of one plant, in the order they run."""
    return [r for s in parse_schedulers(self.schedulers) for r in s.run_names(self.modes)]

  def describe(self) -> dict:
    return {"job": "harvest", "schedulers": list(self.schedulers), "modes": list(self.modes),
            "runs": self.runs(), "cfg": to_jsonable(dataclasses.asdict(self.cfg)),
            "plant_config": None if self.plant_config is None else
            to_jsonable(dataclasses.asdict(self.plant_config)),
            "seed": self.seed, "demos": self.demos, "camera": _camera()}

  def run(self, plant: int) -> dict:
    """The benchmark's plant line (:func:`jaxpick.pipeline.harvest_plant`) of ``plant``."""
    plant = int(plant)
    library, _ = _library(self.demos)
    ps = pipeline.benchmark_sim(plant, self.cfg, self.plant_config)
    key = jax.random.fold_in(jax.random.key(self.seed), plant)
    ctx = PlantContext(plant, ps, library, key, self.cfg)
    runs = {}
    for spec in parse_schedulers(self.schedulers):
      for run in spec.run_names(self.modes):
        mode = run.split("/")[1] if "/" in run else "pick_one"
        runs[run] = (make_scheduler(spec, ctx), mode)   # fresh per run: random restarts
    line = {"plant": plant, **pipeline.harvest_plant(ps, library, runs, key=key, cfg=self.cfg)}
    rollouts = {r: fn.rollouts for r, (fn, _) in runs.items() if hasattr(fn, "rollouts")}
    if rollouts:
      line["rollouts"] = rollouts
    return line


LADDER_TEST_PLANTS = range(300_000, 301_200)
"""The test plants of the registered ladder on the cluster physics
(``benchmarks/plans/cluster_ladder_v2.json``, and v1 before it): never labelled."""
POLICY_TEST_PLANTS = range(302_000, 303_000)
"""The plants of the registered first-pick policy comparison
(``benchmarks/plans/cluster_policies.json``): never labelled."""


@dataclasses.dataclass(frozen=True)
class LabelJob:
  """The outcome labels of one generated plant (:func:`jaxpick.pipeline.label_plant`), in the
  physics of ``cfg.bench.physics`` (the plant built by :func:`jaxpick.pipeline.benchmark_sim`).

  Attributes:
    cfg: the label generator's settings; plant_config, seed, demos: as :class:`HarvestJob`
      (``plant_config`` None: the generator of ``cfg.bench.physics``, ``PlantConfig()`` for
      the reach physics, :data:`jaxpick.sim.CLUSTER_PLANTS` for the cluster physics; the
      resolved one is what ``describe()`` names).
  """
  cfg: pipeline.OutcomeConfig = pipeline.OutcomeConfig()
  plant_config: sim.PlantConfig | None = None
  seed: int = 0
  demos: str | None = None
  tag = "outcomes"

  def resolved_plant_config(self) -> sim.PlantConfig:
    """The plant generator's settings of this job (``plant_config`` resolved)."""
    if self.plant_config is not None:
      return self.plant_config
    return sim.CLUSTER_PLANTS if self.cfg.bench.physics == "cluster" else sim.PlantConfig()

  def describe(self) -> dict:
    from jaxpick.data.outcomes import RECORD_VERSION
    return {"job": "label", "version": RECORD_VERSION,
            "cfg": to_jsonable(dataclasses.asdict(self.cfg)),
            "plant_config": to_jsonable(dataclasses.asdict(self.resolved_plant_config())),
            "seed": self.seed, "demos": self.demos, "camera": _camera()}

  def check_plants(self, plants: Sequence[int]) -> None:
    held = [int(p) for p in plants if int(p) < 100]
    if held:
      raise ValueError(f"LabelJob: plants {held[:5]} are the benchmark's held-out seeds 0..99; "
                       "label disjoint seeds (e.g. OUTCOME_TRAIN_SEEDS + i)")
    ladder = [int(p) for p in plants if int(p) in LADDER_TEST_PLANTS]
    if ladder:
      raise ValueError(f"LabelJob: plants {ladder[:5]} are the registered cluster ladder's test "
                       "plants 300,000..301,199 (benchmarks/plans/cluster_ladder_v2.json); label "
                       "disjoint seeds")
    policy = [int(p) for p in plants if int(p) in POLICY_TEST_PLANTS]
    if policy:
      raise ValueError(f"LabelJob: plants {policy[:5]} are the registered first-pick policy "
                       "comparison's plants 302,000..302,999 "
                       "(benchmarks/plans/cluster_policies.json); label disjoint seeds")

  def run(self, plant: int) -> dict:
    """The label file's line of ``plant`` (``docs/outcomes.md``)."""
    from jaxpick.data.outcomes import RECORD_VERSION
    plant = int(plant)
    self.check_plants([plant])
    library, _ = _library(self.demos)
    t0 = time.perf_counter()
    ps = pipeline.benchmark_sim(plant, self.cfg.bench, self.resolved_plant_config())
    rec = pipeline.label_plant(ps, library, key=jax.random.fold_in(jax.random.key(self.seed),
                                                                   plant), cfg=self.cfg)
    return {"version": RECORD_VERSION, "plant": plant, "n_ripe": int(ps.plant.ripe.sum()),
            "n_unripe": int((~ps.plant.ripe).sum()),
            "wall_seconds": round(time.perf_counter() - t0, 3), **rec}


BENCHMARK_SCHEDULERS = ("random", "min_max", "easiness")
"""The benchmark's default schedulers (with ``gat:DIR`` when a trained GAT is given, and the
hindsight oracle)."""
BENCHMARK_MODES = ("pick_one", "pick_all")
DEFAULT_PLANTS = 100
"""The benchmark's plants: seeds 0..99."""
DENSE_PLANTS = sim.PlantConfig(area_per_berry=0.002, max_ripe=10, max_unripe=12)
"""The dense setting: 57 % of the default patch area per berry, larger clusters allowed
(counts still drawn from the real histograms, capped at 10 ripe and 12 unripe)."""


def benchmark_job(schedulers: Sequence[str] = BENCHMARK_SCHEDULERS, *,
                  modes: Sequence[str] = BENCHMARK_MODES, oracle: bool = True,
                  gat_checkpoint=None, cfg: pipeline.BenchmarkConfig = pipeline.BenchmarkConfig(),
                  plant_config: sim.PlantConfig | None = None, seed: int = 0,
                  demos=None) -> HarvestJob:
  """The physical benchmark's job: ``schedulers`` (specs) in ``modes``, ``gat:<checkpoint>``
  when one is given, and the hindsight oracle unless ``oracle`` is False; the demonstrations
  resolved here (:func:`resolve_demos`)."""
  specs = list(schedulers)
  if gat_checkpoint is not None:
    specs.append(f"gat:{gat_checkpoint}")
  if oracle and "oracle" not in [s.name for s in parse_schedulers(specs)]:
    specs.append("oracle")
  return HarvestJob(tuple(specs), tuple(modes), cfg, plant_config, seed, resolve_demos(demos))
