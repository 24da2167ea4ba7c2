"""Run-time latency of one pick: a ``Scene`` -> schedule -> condition -> validate.

On a robot the scheduler and the reach planner run once per pick, so what counts there is the
latency of one call, not a batch's throughput. :func:`make_gat_ranker` compiles the GAT's
forward pass once for a fixed padded budget (any scene up to ``max_nodes`` berries reuses it);
:func:`plan_first_pick` runs the whole chain for one scene and reports each stage's wall time:

1. **schedule**: the scene's graph (host), the GAT forward (one jitted call), the ripe berries
   ordered by score;
2. **condition**: the first berry's pre-grasp goal, IK, the nearest library ProMP conditioned
   on the start and the goal, ``num_samples`` samples (:func:`jaxpick.pipeline.plan_reach`);
3. **validate**: the samples and the conditioned mean tracked in physics
   (:func:`jaxpick.sim.validate`, MuJoCo C on CPU) and checked; the best valid one is kept.

Every jitted piece compiles on the first call; later calls with the same shapes reuse it.
``benchmarks/bench_latency.py`` times it on one core.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable

import jax
import numpy as np

from jaxpick.data.scene import Scene
from jaxpick.pipeline._reach import DEFAULT_STEPS, ProMPLibrary, ReachPlan, plan_reach

Ranker = Callable[[Scene], np.ndarray]


@dataclasses.dataclass(frozen=True, eq=False)
class PickPlan:
  """One pick planned from a scene.

  Attributes:
    order: the ripe detections, best first (the scheduler's output).
    target: the detection planned for (``order[0]``).
    plan: the validated reach (:class:`jaxpick.pipeline.ReachPlan`).
    timings: seconds per stage: ``graph_s`` (building the padded graph on the host),
      ``gat_s`` (the jitted forward, until ready), ``schedule_s`` (the whole scheduler call),
      ``condition_s`` (goal, IK, conditioning and sampling), ``validate_s`` (physics and
      checks), ``total_s``.
  """
  order: np.ndarray
  target: int
  plan: ReachPlan
  timings: dict


def make_gat_ranker(params, config, *, max_nodes: int = 32) -> Ranker:
  """A scheduler ``scene -> ripe detections, best first`` from GAT parameters.

  Args:
    params: the GAT's parameters (e.g. :func:`jaxpick.train.restore_params`, or a fresh
      :func:`jaxpick.train.init_state`'s for timing).
    config: its :class:`jaxpick.train.TrainConfig` (model and graph settings).
    max_nodes: the largest scene it will be given; fixes the padded budget, so one
      compilation serves every scene.

  The returned callable takes an optional ``timing`` dict (``graph_s``, ``gat_s``) and has
  ``accepts_timing = True``, which :func:`plan_first_pick` looks for.

  Raises:
    ValueError (when called): a scene with more than ``max_nodes`` detections.
  """
  from jaxpick.graphs import Budget, pad_batch, scenes_to_graphs, to_device
  from jaxpick.train import eval_step
  model, lcfg, gcfg = config.model(), config.loss_config(), config.graph_config()
  budget = Budget(n_node=max_nodes + 1, n_edge=max_nodes * max_nodes, n_graph=2)

  def rank(scene: Scene, timing: dict | None = None) -> np.ndarray:
    ripe = np.flatnonzero(scene.ripe)
    if scene.n > max_nodes:
      raise ValueError(f"make_gat_ranker: {scene.n} detections in {scene.file_name!r}, more "
                       f"than max_nodes={max_nodes}")
    t0 = time.perf_counter()
    g = to_device(pad_batch(scenes_to_graphs([scene], gcfg, seed=None), budget))
    g = jax.block_until_ready(g)
    t1 = time.perf_counter()
    _, s, _ = eval_step(params, g, model=model, loss_config=lcfg)
    s = np.asarray(jax.block_until_ready(s))[:scene.n]
    t2 = time.perf_counter()
    if timing is not None:
      timing.update(graph_s=t1 - t0, gat_s=t2 - t1)
    return ripe[np.argsort(-s[ripe], kind="stable")]

  rank.accepts_timing = True
  return rank


def make_sequential_ranker(params, config, *, max_nodes: int = 32) -> Ranker:
  """The sequential (next-pick) GAT's first pick in one forward pass.

  Greedy decoding (:func:`jaxpick.train.decode`, ``width=1``) picks first the ripe berry with
  the highest mean member score in the step-0 graph (nothing picked yet). This ranker scores
  that one graph (:func:`jaxpick.train.static_ranks`) and orders the ripe detections by it:
  ``order[0]`` is greedy decoding's first pick (tested), the rest is the step-0 order, not the
  decoded one. That is all a Pick-One harvester needs, since it schedules again after every
  pick; the full decode costs one forward pass per ripe berry.

  Args:
    params: the members' parameters stacked on a leading axis
      (:func:`jaxpick.train.restore_sequential`).
    config: the run's :class:`jaxpick.train.TrainConfig` (``sequential=True``).
    max_nodes: scenes are padded to this many slots (one compilation).

  Raises:
    ValueError: a config that is not sequential (now), or a scene with more than
      ``max_nodes`` detections (when called).
  """
  from jaxpick.graphs import step_scenes
  from jaxpick.train import static_ranks
  if not config.sequential:
    raise ValueError("make_sequential_ranker: the config is not a sequential run's "
                     "(sequential=false); use make_gat_ranker")
  model, scfg = config.step_model(), config.step_config()

  def rank(scene: Scene, timing: dict | None = None) -> np.ndarray:
    if scene.n > max_nodes:
      raise ValueError(f"make_sequential_ranker: {scene.n} detections in "
                       f"{scene.file_name!r}, more than max_nodes={max_nodes}")
    t0 = time.perf_counter()
    arr = step_scenes([scene], max_nodes)
    t1 = time.perf_counter()
    r = np.asarray(static_ranks(params, arr, model=model, config=scfg)[0])
    t2 = time.perf_counter()
    if timing is not None:
      timing.update(graph_s=t1 - t0, gat_s=t2 - t1)
    ripe = np.flatnonzero(r > 0)
    return ripe[np.argsort(r[ripe], kind="stable")]

  rank.accepts_timing = True
  return rank


def plan_first_pick(scene: Scene, berries, library: ProMPLibrary, ranker: Ranker, *, q_start,
                    key: jax.Array, num_samples: int = 16, num_steps: int = DEFAULT_STEPS,
                    plant=None, backend: str = "auto", validation: str = "physics") -> PickPlan:
  """Schedules ``scene`` and plans a validated reach to its first berry, timing each stage.

  Args:
    scene: the detections (:class:`jaxpick.data.Scene`).
    berries: (n, 3) each detection's berry centre in the robot base frame, m (e.g. from
      :func:`jaxpick.sim.box_to_target`; :attr:`jaxpick.pipeline.Observation` holds both).
    library: the ProMPs; ranker: a scheduler (:func:`make_gat_ranker`, or any
      ``Scene -> order`` callable, e.g. :func:`jaxpick.pipeline.heuristic_scheduler`).
    q_start: (7,) the arm's configuration; key: PRNG key of the samples.
    num_samples: ProMP samples validated (the conditioned mean is validated too).
    num_steps: control steps of the reach (30 Hz).
    plant, backend, validation: as in :func:`jaxpick.pipeline.plan_reach` (``"physics"``
      tracks the samples in simulation; ``"kinematic"`` checks the references only).

  Returns:
    A :class:`PickPlan`.

  Raises:
    ValueError: a scene without ripe detections, or ``berries`` not (n, 3).
  """
  berries = np.asarray(berries, np.float64)
  if berries.shape != (scene.n, 3):
    raise ValueError(f"plan_first_pick: berries must be ({scene.n}, 3) for "
                     f"{scene.file_name!r}, got {berries.shape}")
  if not np.any(scene.ripe):
    raise ValueError(f"plan_first_pick: no ripe detection in {scene.file_name!r}")
  timings: dict = {}
  t0 = time.perf_counter()
  if getattr(ranker, "accepts_timing", False):
    order = np.asarray(ranker(scene, timings), np.int64)
  else:  # a plain Scene -> order scheduler
    order = np.asarray(ranker(scene), np.int64)
  t1 = time.perf_counter()
  target = int(order[0])
  stage: dict = {}
  plan = plan_reach(library, berries[target], q_start=q_start, key=key, plant=plant,
                    num_samples=num_samples, num_steps=num_steps, backend=backend, timing=stage,
                    validation=validation)
  t2 = time.perf_counter()
  timings.update(schedule_s=t1 - t0, condition_s=stage["condition_s"],
                 validate_s=stage["validate_s"], total_s=t2 - t0)
  return PickPlan(order=order, target=target, plan=plan, timings=timings)
