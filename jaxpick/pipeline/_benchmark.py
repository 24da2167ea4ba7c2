"""The physical harvest benchmark: schedulers on plants that move, bruise and lose berries.

Per pick: observe the plant at rest (:func:`jaxpick.pipeline.observe`, detector noise) ->
schedule -> target -> goal-conditioned ProMP samples validated for the arm (limits, speed,
torque, self and floor; :func:`jaxpick.pipeline.plan_reach`) -> a straight grasp approach from
the pre-grasp pose to the berry -> the sample chosen with the largest clearance to the plant
the robot believes in -> executed in physics against the real plant, contacts on
(:func:`jaxpick.sim.execute`) -> :func:`jaxpick.sim.reach_outcome` (picked, damaged, lost,
pushed berries stay moved).

* **Pick-One** re-observes the disturbed plant before every pick and re-schedules.
* A berry is tried once; with ``BenchmarkConfig.retries`` a missed one (still on the plant)
  may be tried again, when the scheduler puts it first (Pick-One) or after the rest of the
  first view's order (Pick-All).
* **Pick-All** observes and schedules once, and keeps the targets and the plant geometry of
  that first view: where the berries have moved since, its reaches aim at the old positions.
* **Oracle**: before each pick it plans a reach to every remaining ripe berry from the true
  plant (no detector noise), executes them all in one batch from the current state, and
  commits the one that picks its berry undamaged with the least disturbance of the others
  (damaged or lost neighbours first, then how far they were pushed). It stops when no
  candidate succeeds. An upper bound of a greedy kind.
* **Physics** (``BenchmarkConfig.physics``): ``"reach"`` (the above, the default of the
  library) or ``"cluster"`` (:class:`jaxpick.sim.ClusterSim`, issue 24: plant parts touch with
  friction, berries hang under gravity, and each pick is executed as reach, grasp, pull and
  return leg by :func:`jaxpick.sim.execute_pick`; the default of ``jaxpick-harvest
  --benchmark``). :func:`benchmark_sim` builds the plant for either.
* **Noisy oracle** (``"noisy_oracle"``, a diagnostic): the oracle with the schedulers'
  view, the detected ripe berries only and their noisy back-projected targets. Between the
  two oracles lies the value of exact targets; between it and the best scheduler, that of
  committing only an execution already seen to succeed.
"""

from __future__ import annotations

import copy
import dataclasses
import hashlib
import time
from collections.abc import Callable

import jax
import jax.numpy as jnp
import numpy as np

from jaxpick import sim
from jaxpick.stats import BENCHMARK_METRICS
from jaxpick.data.scene import Scene
from jaxpick.pipeline._observe import observe, view_configuration
from jaxpick.pipeline._reach import ProMPLibrary, plan_reach

Scheduler = Callable[[Scene], np.ndarray]
METRICS = BENCHMARK_METRICS
"""Per-harvest outcomes (``yield`` = ripe berries picked undamaged; :mod:`jaxpick.stats`)."""
PHYSICS = ("reach", "cluster")
"""The benchmark's two physics (:class:`BenchmarkConfig`)."""


@dataclasses.dataclass(frozen=True)
class BenchmarkConfig:
  """Settings of a physical harvest.

  Attributes:
    num_samples: ProMP samples per reach (the conditioned mean is row 0 besides).
    num_steps: control steps of the reach to the pre-grasp pose (30 Hz).
    approach_steps, hold_steps: the grasp approach (pre-grasp -> berry centre, minimum-jerk in
      joint space) and a hold at the end.
    pixel_noise, depth_noise: detector noise (px, m) of the schedulers' observations.
    pick: thresholds of the pick model.
    oracle_samples: ProMP samples per candidate the oracle executes (best clearance first).
    backend: ``"mujoco"``, ``"mjx"`` or ``"auto"`` (:func:`jaxpick.sim.choose_backend`: MJX
      on an accelerator for batches of at least ``sim.MJX_MIN_BATCH``, else MuJoCo C).
    clearance_cap: m; clearances above it count as equal when choosing a sample (then the
      closest to the goal wins).
    physics: ``"reach"`` (:mod:`jaxpick.sim` ``PlantSim``: a reach into a gravity-compensated
      plant whose parts do not touch each other; the physics of every figure before issue 24)
      or ``"cluster"`` (:class:`jaxpick.sim.ClusterSim`: contacts between plant parts with
      friction, gravity on the berries, grasp, detach, pull and the return leg). The plant
      given to :func:`harvest_physical` must be of that kind (:func:`benchmark_sim`).
      ``jaxpick-harvest --benchmark`` defaults to ``"cluster"``; the library keeps
      ``"reach"`` so that the committed results and the tests that pin them are unchanged.
    cluster: the cluster mechanics (:class:`jaxpick.sim.ClusterParams`), used with
      ``physics="cluster"``; its ``bruise_force`` replaces ``pick.bruise_force`` there.
    cluster_substeps: physics steps per 30 Hz control step of the cluster physics (8: 1/240
      s; 16 halves the timestep, the timestep check of ``docs/pipeline.md``).
    retries: how many more times a scheduler's harvest may try a berry it missed (not
      picked, still on the plant; a reach with no feasible plan counts as a try), as a
      robot that sees its gripper come back empty would. A bruised berry that was not picked
      may be tried again too: the camera cannot see a bruise. 0, the benchmark's protocol,
      never tries a berry twice.
  """
  num_samples: int = 8
  num_steps: int = 150
  approach_steps: int = 30
  hold_steps: int = 5
  pixel_noise: float = 2.0
  depth_noise: float = 0.005
  pick: sim.PickModel = sim.PickModel()
  oracle_samples: int = 1
  backend: str = "auto"
  clearance_cap: float = 0.01
  retries: int = 0
  physics: str = "reach"
  cluster: sim.ClusterParams = sim.ClusterParams()
  cluster_substeps: int = sim.DEFAULT_SUBSTEPS

  def __post_init__(self):
    if isinstance(self.cluster_substeps, bool) or not isinstance(self.cluster_substeps, int) \
        or self.cluster_substeps < 1:
      raise ValueError(f"BenchmarkConfig: cluster_substeps must be an integer >= 1, got "
                       f"{self.cluster_substeps!r}")
    if self.physics not in PHYSICS:
      raise ValueError(f"BenchmarkConfig: physics must be one of {PHYSICS}, got "
                       f"{self.physics!r}")
    if isinstance(self.retries, bool) or not isinstance(self.retries, int) or self.retries < 0:
      raise ValueError(f"BenchmarkConfig: retries must be an integer >= 0, got "
                       f"{self.retries!r}")

  @property
  def total_steps(self) -> int:
    return self.num_steps + self.approach_steps + self.hold_steps

  @property
  def executed_steps(self) -> int:
    """Control steps one executed pick simulates: the planned ones; with the cluster physics
    also closing, the pull, the return leg (the reach reversed) and the settle."""
    if self.physics == "cluster":
      c = self.cluster
      return self.total_steps + c.close_steps + c.pull_steps + self.num_steps + c.settle_steps
    return self.total_steps


@dataclasses.dataclass(frozen=True)
class PickAttempt:
  """One attempted pick of a physical harvest (``outcome`` None: no feasible reach)."""
  round: int
  berry: int
  target_error: float
  clearance: float
  outcome: sim.ReachOutcome | None


@dataclasses.dataclass(frozen=True, eq=False)
class PhysHarvest:
  """One harvest of one plant. ``metrics``: :data:`METRICS`; ``state``: the plant at the end."""
  mode: str
  attempts: list
  state: sim.PlantState
  metrics: dict
  trajectories: np.ndarray


def benchmark_sim(seed: int, cfg: BenchmarkConfig = BenchmarkConfig(),
                  plant_config: sim.PlantConfig | None = None):
  """The compiled benchmark plant ``seed`` for ``cfg.physics``: a :class:`jaxpick.sim.PlantSim`
  (``"reach"``) or a :class:`jaxpick.sim.ClusterSim` (``"cluster"``, with ``cfg.cluster``).

  ``plant_config`` None: :data:`jaxpick.sim.CLUSTER_PLANTS` for the cluster physics (the
  generator matched to the real occlusion mix and berry sizes), ``PlantConfig()`` for the
  reach physics (today's benchmark plants).
  """
  if cfg.physics == "cluster":
    pc = sim.CLUSTER_PLANTS if plant_config is None else plant_config
    return sim.make_cluster_sim(sim.make_plant(int(seed), pc), cfg.cluster,
                                substeps=cfg.cluster_substeps)
  return sim.make_plant_sim(sim.make_plant(int(seed), plant_config or sim.PlantConfig()))


class _Physics:
  """The four operations the harvest loop needs, for either physics."""

  def __init__(self, plant_sim, cfg: BenchmarkConfig, mjx_fn=None):
    self.sim, self.cfg, self.mjx_fn = plant_sim, cfg, mjx_fn
    self.cluster = isinstance(plant_sim, sim.ClusterSim)
    if self.cluster != (cfg.physics == "cluster"):
      raise ValueError(f"cfg.physics is {cfg.physics!r} but the plant is a "
                       f"{type(plant_sim).__name__} (build it with pipeline.benchmark_sim)")

  def initial(self):
    return (sim.initial_cluster_state(self.sim) if self.cluster
            else sim.initial_state(self.sim))

  def scene(self, state):
    return (sim.cluster_scene(self.sim, state) if self.cluster
            else sim.plant_scene(self.sim, state))

  def centres(self, state):
    return (sim.berry_centres(self.sim, state) if self.cluster
            else sim.rest_geometry(self.sim, state)["centres"])

  def execute(self, state, rows, targets):
    """``[(outcome, new state)]``, one per row of ``rows`` (k, T, 7), each from ``state``."""
    if self.cluster:
      return [sim.execute_pick(self.sim, state, r, int(t), n_reach=self.cfg.num_steps)
              for r, t in zip(rows, targets)]
    trace = sim.execute(self.sim, state, np.asarray(rows), backend=self.cfg.backend,
                        mjx_fn=self.mjx_fn)
    return [sim.reach_outcome(self.sim, state, trace, i, int(t), self.cfg.pick)
            for i, t in enumerate(targets)]


def _digest(*parts) -> bytes:
  """A digest of arrays, numbers and dataclasses of them: equal digests, equal bytes."""
  h = hashlib.blake2b(digest_size=20)

  def feed(x):
    if dataclasses.is_dataclass(x):
      for f in dataclasses.fields(x):
        h.update(f.name.encode())
        feed(getattr(x, f.name))
    elif x is None:
      h.update(b"\0none")
    else:
      a = np.ascontiguousarray(x)
      h.update(f"{a.dtype.str}{a.shape}".encode())
      h.update(a.tobytes())
  for x in parts:
    feed(x)
  return h.digest()


class PlantMemo:
  """An exact memo of the picks one plant's runs plan and execute, shared by its runs.

  Under common random numbers two runs of a plant that reach the same plant state and plan
  the same pick with the same key get the same trajectories, and executing the same
  trajectory from the same state gives the same outcome (:func:`jaxpick.sim.execute_pick` is
  deterministic: a fresh ``MjData`` from the state each time). So the first run computes
  them and the others reuse a copy: every outcome is what it would be without the memo, bit
  for bit, only sooner (a run's ``wall_seconds`` counts only what it computed itself). The
  keys are digests of every input (the plant state's and the believed scene's arrays, the
  target, the view pose, the berry and the PRNG key's data); nothing is evicted, since a
  plant's picks are a few hundred at most. ``hits`` / ``misses`` count the reuse.
  """

  def __init__(self, plant_sim, library, cfg: "BenchmarkConfig"):
    self.plant_sim, self.library, self.cfg = plant_sim, library, cfg
    self._plans: dict = {}
    self._picks: dict = {}
    self.hits = self.misses = 0

  def _get(self, table, key, compute):
    if key in table:
      self.hits += 1
    else:
      self.misses += 1
      table[key] = compute()
    return copy.deepcopy(table[key])

  def check(self, plant_sim, library, cfg) -> None:
    if plant_sim is not self.plant_sim or library is not self.library or cfg != self.cfg:
      raise ValueError("PlantMemo: made for another plant, library or configuration")

  def plan(self, target, q_start, believed, present, berry, *, key, top=1):
    """:func:`plan_pick` with this memo's library and configuration, memoised."""
    k = _digest(target, q_start, believed, present, berry, jax.random.key_data(key), top)
    return self._get(self._plans, k, lambda: plan_pick(
        self.library, target, q_start, believed, present, berry, key=key, cfg=self.cfg,
        top=top))

  def execute(self, phys, state, rows, targets):
    """``phys.execute``, memoised per row with the cluster physics (the reach physics runs
    its rows as one batch, as without a memo)."""
    if not phys.cluster:
      return phys.execute(state, rows, targets)
    out = []
    for r, t in zip(rows, targets):
      k = _digest(state, r, int(t))
      out.append(self._get(self._picks, k, lambda r=r, t=t: phys.execute(state, [r], [t])[0]))
    return out


def random_scheduler(seed: int) -> Scheduler:
  """Ripe berries in a uniformly random order (NumPy generator seeded once per scheduler)."""
  rng = np.random.default_rng(seed)
  return lambda scene: rng.permutation(np.flatnonzero(scene.ripe)).astype(np.int64)


_approach_ik = jax.jit(lambda g, q, a: sim.goal_configuration(g, q, a))


def _target(obs, det, key, cfg: BenchmarkConfig, camera: sim.CameraParams) -> np.ndarray:
  """Back-projected noisy detection ``det`` (as :func:`jaxpick.pipeline.harvest`)."""
  k_px, k_d = jax.random.split(key)
  box = np.array(obs.scene.boxes[det], np.float64)
  box[:2] += cfg.pixel_noise * np.asarray(jax.random.normal(k_px, (2,)), np.float64)
  surface = obs.depth[det] - sim.PlantScene.berry_radius
  surface += cfg.depth_noise * float(jax.random.normal(k_d, ()))
  return np.asarray(sim.box_to_target(jnp.asarray(box, jnp.float32),
                                      jnp.asarray(surface, jnp.float32),
                                      jnp.asarray(obs.cam_pose, jnp.float32), camera,
                                      radius=float(sim.PlantScene.berry_radius)), np.float64)


def plan_pick(library: ProMPLibrary, target, q_start, believed: sim.PlantScene, present,
              berry: int, *, key: jax.Array, cfg: BenchmarkConfig, top: int = 1):
  """Reach + grasp approach trajectories to ``target`` (3,), best first.

  Returns:
    ``(trajectories (k, T, 7), clearances (k,))`` of the ``top`` feasible candidates
    (arm-valid reach), ranked by clearance to ``believed`` (capped at ``cfg.clearance_cap``)
    and then by final distance; k = 0 when no sample is feasible.
  """
  plan = plan_reach(library, target, q_start=q_start, key=key, plant=None,
                    num_samples=cfg.num_samples, num_steps=cfg.num_steps)
  trajs = plan.trajectories.astype(np.float64)
  q_grasp, _ = _approach_ik(jnp.asarray(target[None], jnp.float32),
                            jnp.asarray(plan.q_goal[None], jnp.float32),
                            jnp.asarray(plan.approach[None], jnp.float32))
  q_grasp = np.asarray(q_grasp[0], np.float64)
  s = np.asarray(sim.min_jerk(jnp.linspace(0.0, 1.0, cfg.approach_steps + 1)[1:]), np.float64)
  end = trajs[:, -1]
  app = end[:, None] + s[None, :, None] * (q_grasp - end)[:, None]
  hold = np.repeat(app[:, -1:], cfg.hold_steps, 1)
  full = np.concatenate([trajs, app, hold], 1)
  ok = np.asarray(plan.result["success"], bool) & np.isfinite(full).all((1, 2))
  ok[0] = False  # the conditioned mean is not a sample
  if not ok.any():
    return np.zeros((0,) + full.shape[1:]), np.zeros(0)
  cand = np.flatnonzero(ok)
  clr = sim.plant_clearance(full[cand], believed, exclude=[berry], present=present)
  score = np.minimum(clr, cfg.clearance_cap)
  order = np.lexsort((plan.result["final_distance"][cand], -score))[:top]
  return full[cand[order]], clr[order]


def _metrics(plant: sim.PhysPlant, state: sim.PlantState, n_exec: int, cfg: BenchmarkConfig,
             attempts: int, wall: float) -> dict:
  ripe = plant.ripe
  return {"yield": int((state.picked & ~state.damaged & ripe).sum()),
          "ripe_damaged": int((state.damaged & ripe).sum()),
          "unripe_damaged": int((state.damaged & ~ripe).sum()),
          "lost": int(state.lost.sum()), "attempts": int(attempts),
          "sim_seconds": float(n_exec * (cfg.executed_steps - 1) / 30.0),
          "wall_seconds": float(wall), "ripe": int(ripe.sum()), "unripe": int((~ripe).sum())}


def harvest_physical(plant_sim: sim.PlantSim, library: ProMPLibrary, scheduler, *, key: jax.Array,
                     mode: str = "pick_one", cfg: BenchmarkConfig = BenchmarkConfig(),
                     camera: sim.CameraParams = sim.CameraParams(), mjx_fn=None,
                     memo: PlantMemo | None = None) -> PhysHarvest:
  """Harvests one physical plant with a scheduler (``mode`` ``"pick_one"`` / ``"pick_all"``)
  or the oracle (``scheduler="oracle"`` or ``"noisy_oracle"``). See the module docstring.

  A scheduler is ``scene -> ripe detections, best first``. One with a true ``privileged``
  attribute (a measuring stick such as :class:`jaxpick.pipeline.ExpectedOutcomeOracle`) is
  called as ``scheduler(scene, obs=Observation, scene3d=PlantScene, state=PlantState)``: it
  also sees the true plant. One with a true ``observes`` attribute (the simulated annotator,
  which looks at the leaves in the image) is called as ``scheduler(scene, obs=Observation)``:
  the camera's whole view (leaf cover too), nothing of the true plant.

  With ``cfg.backend="mjx"`` the reaches run in MJX through ``mjx_fn``
  (:func:`jaxpick.sim.make_mjx_executor` of this plant, built here when None; it compiles per
  batch shape, so the oracle's shrinking batches compile again). MuJoCo C is the default and
  far faster on CPU (``docs/pipeline.md``).

  ``memo`` (a :class:`PlantMemo` of this plant, library and ``cfg``) shares the planned and
  executed picks between the runs of one plant: the outcomes are the same, bit for bit.

  Raises:
    ValueError: unknown mode, a scheduler returning indices that are not ripe detections, or
      a memo made for another plant, library or configuration.
  """
  if cfg.backend == "mjx" and mjx_fn is None and cfg.physics == "reach":
    mjx_fn = sim.make_mjx_executor(plant_sim)   # one executor per harvest, not per reach
  phys = _Physics(plant_sim, cfg, mjx_fn)
  if memo is None:
    memo = PlantMemo(plant_sim, library, cfg)   # this harvest's own: nothing shared
  else:
    memo.check(plant_sim, library, cfg)
  if scheduler in ("oracle", "noisy_oracle"):
    return _harvest_oracle(plant_sim, library, key=key, cfg=cfg, phys=phys,
                           noisy=scheduler == "noisy_oracle", camera=camera, memo=memo)
  if mode not in ("pick_one", "pick_all"):
    raise ValueError(f"harvest_physical: mode must be 'pick_one' or 'pick_all', got {mode!r}")
  t0 = time.perf_counter()
  plant = plant_sim.plant
  ripe = plant.ripe
  home = np.asarray(sim.HOME_Q, np.float64)
  state = phys.initial()
  tries = np.zeros(plant.n_berries, np.int64)

  def spent():   # berries the harvest will not try again (the camera labels them unripe)
    return tries > cfg.retries

  def look(state):
    scene = phys.scene(state)
    left = state.present & ripe & ~spent()
    q_view = view_configuration(scene.berries[left if left.any() else state.present], home)
    return scene, observe(scene, present=state.present, ripe=ripe & ~spent(), q_view=q_view,
                          camera=camera)

  def order_of(obs, scene, state):
    if getattr(scheduler, "privileged", False):  # an upper bound that sees the true plant
      order = scheduler(obs.scene, obs=obs, scene3d=scene, state=state)
    elif getattr(scheduler, "observes", False):  # the whole camera view, not the plant
      order = scheduler(obs.scene, obs=obs)
    else:
      order = scheduler(obs.scene)
    order = np.asarray(order, np.int64).reshape(-1)
    if not set(order.tolist()) <= set(np.flatnonzero(obs.scene.ripe).tolist()):
      raise ValueError(f"harvest_physical: the scheduler returned {order.tolist()}, not all "
                       "ripe detections of the scene")
    return list(order)

  scene, obs = look(state)
  queue = order_of(obs, scene, state)
  first_targets = {}
  if mode == "pick_all":  # the first view's targets, kept for the whole harvest
    for r, det in enumerate(queue):
      k = jax.random.fold_in(jax.random.fold_in(key, 10_000 + r), 0)
      first_targets[int(det)] = _target(obs, det, k, cfg, camera)
  attempts, trajs, n_exec = [], [], 0
  for attempt in range(int(ripe.sum()) * (1 + cfg.retries)):
    if not (state.present & ripe & ~spent()).any():
      break   # nothing left to try (with retries the loop bound is not the last pick)
    if mode == "pick_one" and attempt > 0:
      scene, obs = look(state)
      queue = order_of(obs, scene, state)
    while queue and (spent()[obs.berry_index[queue[0]]]
                     or not state.present[obs.berry_index[queue[0]]]):
      queue.pop(0)
    if not queue:
      break
    det = int(queue.pop(0))
    berry = int(obs.berry_index[det])
    k_det, k_reach = jax.random.split(jax.random.fold_in(key, attempt))
    target = first_targets[det] if mode == "pick_all" else _target(obs, det, k_det, cfg, camera)
    full, clr = memo.plan(target, obs.q_view, scene, state.present, berry, key=k_reach)
    tries[berry] += 1
    err = float(np.linalg.norm(target - phys.centres(state)[berry]))
    if len(full) == 0:
      attempts.append(PickAttempt(attempt, berry, err, float("nan"), None))
    else:
      (out, state), = memo.execute(phys, state, full[:1], [berry])
      n_exec += 1
      attempts.append(PickAttempt(attempt, berry, err, float(clr[0]), out))
      trajs.append(full[0])
    if mode == "pick_all" and state.present[berry] and not spent()[berry]:
      queue.append(det)   # a miss, tried again after the rest of the first view's order
  return PhysHarvest(mode=mode, attempts=attempts, state=state,
                     metrics=_metrics(plant, state, n_exec, cfg, len(attempts),
                                      time.perf_counter() - t0),
                     trajectories=np.array(trajs).reshape(-1, cfg.total_steps, 7))


def harvest_plant(plant_sim: sim.PlantSim, library: ProMPLibrary, runs: dict, *,
                  key: jax.Array, cfg: BenchmarkConfig = BenchmarkConfig(),
                  share: bool = True) -> dict:
  """Harvests one plant once per run, all with the same key (common random numbers), and
  returns the benchmark's plant line without its ``"plant"``: ``{"n_ripe", "n_unripe", "runs": {run:
  metrics}, "picks": {run: [[berry, None | [picked, target_damaged, target_force,
  max_other_force, newly_damaged, newly_lost, displacement of the others (m), and with the
  cluster physics also grasped, detached, slipped, returned]]]},
  "seconds"}``.

  Args:
    runs: ``{run name: (scheduler or "oracle", mode)}``, in the order to run them.
    share: the runs share their identical picks (:class:`PlantMemo`: the same line, bit for
      bit, sooner; a run's ``wall_seconds`` then counts only the picks it computed first);
      False: every run computes all of its own.
  """
  t0 = time.perf_counter()
  metrics, picks = {}, {}
  memo = PlantMemo(plant_sim, library, cfg) if share else None
  for run, (fn, mode) in runs.items():
    h = harvest_physical(plant_sim, library, fn, key=key, mode=mode, cfg=cfg, memo=memo)
    metrics[run] = h.metrics
    picks[run] = [[a.berry, None if a.outcome is None else
                   [int(a.outcome.picked), int(a.outcome.target_damaged),
                    round(a.outcome.target_force, 3), round(a.outcome.max_other_force, 3),
                    len(a.outcome.newly_damaged), len(a.outcome.newly_lost),
                    round(float(np.delete(a.outcome.displacement, a.outcome.target).sum()), 4)]
                   + ([int(a.outcome.grasped), int(a.outcome.detached), int(a.outcome.slipped),
                       int(a.outcome.returned)] if isinstance(a.outcome, sim.PickOutcome)
                      else [])]
                  for a in h.attempts]
  ripe = plant_sim.plant.ripe
  return {"n_ripe": int(ripe.sum()), "n_unripe": int((~ripe).sum()), "runs": metrics,
          "picks": picks, "seconds": round(time.perf_counter() - t0, 2)}


def _harvest_oracle(plant_sim, library, *, key, cfg: BenchmarkConfig, phys: _Physics,
                    noisy: bool = False,
                    camera: sim.CameraParams = sim.CameraParams(),
                    memo: PlantMemo) -> PhysHarvest:
  t0 = time.perf_counter()
  plant = plant_sim.plant
  home = np.asarray(sim.HOME_Q, np.float64)
  state = phys.initial()
  attempts, trajs = [], []
  for attempt in range(int(plant.ripe.sum())):
    cands = np.flatnonzero(state.present & plant.ripe)
    if cands.size == 0:
      break
    scene = phys.scene(state)
    q_view = view_configuration(scene.berries[cands], home)
    if noisy:   # the schedulers' view: detected berries only, noisy back-projected targets
      obs = observe(scene, present=state.present, ripe=state.present & plant.ripe,
                    q_view=q_view, camera=camera)
      det_of = {int(b): d for d, b in enumerate(obs.berry_index) if obs.scene.ripe[d]}
      cands = np.array([c for c in cands if int(c) in det_of], np.int64)
    rows, owner, clrs, errs = [], [], [], {}
    for c in cands:
      k = jax.random.fold_in(jax.random.fold_in(key, attempt), int(c) + 1)
      target = scene.berries[c]
      if noisy:
        k_det, k = jax.random.split(k)
        target = _target(obs, det_of[int(c)], k_det, cfg, camera)
      errs[int(c)] = float(np.linalg.norm(np.asarray(target) - scene.berries[c]))
      full, clr = memo.plan(target, q_view, scene, state.present, int(c), key=k,
                            top=cfg.oracle_samples)
      rows.extend(full)
      owner.extend([int(c)] * len(full))
      clrs.extend(clr.tolist())
    if not rows:
      break
    best, best_key = None, None
    for r, (c, (out, new)) in enumerate(zip(owner, memo.execute(phys, state, np.stack(rows),
                                                                 owner))):
      if not out.picked:
        continue
      rank = (out.target_damaged, out.disturbance)
      if best is None or rank < best_key:
        best, best_key = (r, out, new), rank
    if best is None:
      break
    r, out, state = best
    attempts.append(PickAttempt(attempt, out.target, errs[out.target], float(clrs[r]), out))
    trajs.append(rows[r])
  return PhysHarvest(mode="noisy_oracle" if noisy else "oracle", attempts=attempts, state=state,
                     metrics=_metrics(plant, state, len(attempts), cfg, len(attempts),
                                      time.perf_counter() - t0),
                     trajectories=np.array(trajs).reshape(-1, cfg.total_steps, 7))
