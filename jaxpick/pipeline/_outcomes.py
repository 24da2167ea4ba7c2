"""Outcome labels: what each candidate pick would do to a physical plant, at every step.

For a generated plant (:func:`jaxpick.sim.make_plant`, training seeds disjoint from the
benchmark's 0..99), :func:`label_plant` runs a Pick-One harvest exactly as the benchmark does
(:func:`jaxpick.pipeline.harvest_physical`: observe the plant at rest with the untried ripe
berries as ripe, target a noisy back-projected detection, plan the best-clearance ProMP
sample, execute in physics, contacts on). Before every pick it *rolls out every remaining
ripe candidate* the camera sees, ``num_samples`` times each (one detector-noise draw and one
set of ProMP samples per roll-out), all from the current plant state, and records per
candidate:

- ``clean``: the fraction of roll-outs that picked it undamaged;
- ``picked``, ``target_damaged``: fractions; ``feasible``: roll-outs with a valid reach;
- ``others_damaged``, ``others_lost``: mean number of *other* berries newly damaged / lost;
- ``ripe_harmed``: mean number of other *ripe* berries newly damaged or lost;
- ``disturbance``: mean displacement (m) of the other berries' rest centres, summed;
- ``samples``: the raw roll-outs ``[picked, target_damaged, others_damaged, others_lost,
  ripe_harmed, disturbance]``.

Together with each step's observation (the :class:`jaxpick.data.Scene` the robot saw: boxes,
ripeness, occlusion labels, depth), so a model trained on them uses observed inputs only; the
simulator's state is never written as an input.

**Physics** (``cfg.bench.physics``, :class:`jaxpick.pipeline.BenchmarkConfig`): with
``"reach"`` (a :class:`jaxpick.sim.PlantSim`) a roll-out is the reach, all of a step's
roll-outs in one batched :func:`jaxpick.sim.execute` call, scored by
:func:`jaxpick.sim.reach_outcome`; with ``"cluster"`` (a :class:`jaxpick.sim.ClusterSim`,
:func:`jaxpick.pipeline.benchmark_sim`) a roll-out is the whole pick the cluster benchmark
executes (:func:`jaxpick.sim.execute_pick`: reach, approach, hold, grasp, pull, return leg,
settle), each from the same current :class:`jaxpick.sim.ClusterState` (a pick never changes
the state it starts from). The label fields, keys and next states are the same for both.

**Advancing the plant** (the state distribution): with probability ``1 - explore`` the
candidate of the largest label value (:func:`candidate_value`: ``clean - ripe_harmed - 10
disturbance``, ties at random), otherwise a
uniformly random candidate; the plant then takes the outcome of that candidate's first
roll-out (the failure included: a tried berry is not tried again, as in the benchmark).
The greedy part makes states the good scheduler visits; the random part covers the states
after worse choices.

**On disk**: :class:`jaxpick.experiments.LabelJob` runs :func:`label_plant` as one task per
plant on a Dask cluster (:func:`jaxpick.experiments.run_plants`), one JSON line per plant in
``<out>/outcomes.jsonl`` (:data:`RECORD_VERSION`; field list in ``docs/outcomes.md``), written
once, resumable.
"""

from __future__ import annotations

import dataclasses

import jax
import numpy as np

from jaxpick import sim
from jaxpick.data import Scene
from jaxpick.data.outcomes import candidate_value, scene_to_dict
from jaxpick.pipeline._benchmark import BenchmarkConfig, _Physics, _target, plan_pick
from jaxpick.pipeline._observe import Observation, observe, view_configuration
from jaxpick.pipeline._reach import ProMPLibrary

TRAIN_SEEDS = 10_000
"""First training plant seed (the benchmark's held-out plants are seeds 0..99)."""
VALIDATION_SEEDS = 20_000
"""First validation plant seed (tuning: disjoint from training and from the benchmark)."""
SAMPLE_FIELDS = ("picked", "target_damaged", "others_damaged", "others_lost", "ripe_harmed",
                 "disturbance")


@dataclasses.dataclass(frozen=True)
class OutcomeConfig:
  """Settings of the label generator.

  Attributes:
    num_samples: roll-outs per candidate (detector noise and ProMP draws), each executed.
    explore: probability that the plant advances by a random candidate instead of the best.
    backend: ``"mujoco"`` (C ``mujoco.rollout``; with the cluster physics ``mj_step``) or
      ``"mjx"`` (one batched MJX call per step, the batch padded to a multiple of ``mjx_pad``
      so it compiles a few times per plant; the reach physics only).
    mjx_pad: MJX batch multiple.
    bench: the harvest settings (:class:`jaxpick.pipeline.BenchmarkConfig`, the benchmark's);
      ``bench.physics`` is the physics of the roll-outs (the module docstring).
  """
  num_samples: int = 4
  explore: float = 0.3
  backend: str = "mujoco"
  mjx_pad: int = 32
  bench: BenchmarkConfig = BenchmarkConfig()

  def __post_init__(self):
    if self.num_samples < 1:
      raise ValueError(f"OutcomeConfig: num_samples must be >= 1, got {self.num_samples}")
    if not 0.0 <= self.explore <= 1.0:
      raise ValueError(f"OutcomeConfig: explore must be in [0, 1], got {self.explore}")
    if self.backend not in ("mujoco", "mjx"):
      raise ValueError(f"OutcomeConfig: backend must be 'mujoco' or 'mjx', got "
                       f"{self.backend!r}")
    if self.backend == "mjx" and self.bench.physics == "cluster":
      raise ValueError("OutcomeConfig: the cluster physics runs in MuJoCo C only "
                       "(sim.execute_pick); use backend='mujoco'")


def _sample_key(step_key: jax.Array, berry: int, sample: int) -> jax.Array:
  """Key of roll-out ``sample`` of plant berry ``berry`` within one step."""
  return jax.random.fold_in(jax.random.fold_in(step_key, berry + 1), sample)


def _rollout_key(root: jax.Array, step: int, berry: int, sample: int) -> jax.Array:
  """Key of a label generator's roll-out: the step key is ``fold_in(root, step)``."""
  return _sample_key(jax.random.fold_in(root, step), berry, sample)


def rollout_candidates(plant_sim: sim.PlantSim | sim.ClusterSim, library: ProMPLibrary,
                       state: sim.PlantState | sim.ClusterState, scene3d: sim.PlantScene,
                       obs: Observation, dets: np.ndarray, *, key: jax.Array,
                       cfg: OutcomeConfig = OutcomeConfig(),
                       camera: sim.CameraParams = sim.CameraParams(),
                       mjx_fn=None) -> tuple[list[dict], dict, int, int]:
  """Rolls out every candidate detection ``dets`` of one step ``cfg.num_samples`` times from
  ``state``: the benchmark's pick (noisy target, best-clearance ProMP sample, contacts on)
  in the physics of ``cfg.bench.physics``: the reach, all in one :func:`jaxpick.sim.execute`
  batch, or the cluster pick (:func:`jaxpick.sim.execute_pick`: grasp, detach, return leg),
  one after another from copies of ``state``.

  Args:
    plant_sim, library: the compiled plant (a :class:`jaxpick.sim.PlantSim` for the reach
      physics, a :class:`jaxpick.sim.ClusterSim` for the cluster physics) and the ProMP
      library.
    state: the plant state every roll-out starts from.
    scene3d: that state's geometry (:func:`jaxpick.sim.plant_scene`), for the clearance.
    obs: the camera's view of it (:func:`jaxpick.pipeline.observe`).
    dets: (c,) detection indices of ``obs`` to roll out.
    key: the step's key; roll-out ``k`` of berry ``b`` uses ``fold_in(fold_in(key, b + 1),
      k)``.
    cfg: ``num_samples``, ``backend`` and the harvest settings ``bench``.
    camera: the camera; mjx_fn: the plant's MJX executor (``cfg.backend == "mjx"``).

  Returns:
    ``(candidates, new_states, rollouts, physics_steps)``: one label dict per detection (the
    fields of ``docs/outcomes.md``), ``{(candidate index, sample): plant state after it}``,
    and the executed counts.

  Raises:
    ValueError: ``plant_sim`` is not of the kind ``cfg.bench.physics`` names.
  """
  bc = cfg.bench
  phys = _Physics(plant_sim, bc)
  ripe = plant_sim.plant.ripe
  rows, owner = [], []          # owner: (candidate index, sample) of each executed row
  feasible = np.zeros((len(dets), cfg.num_samples), bool)
  for ci, det in enumerate(dets):
    berry = int(obs.berry_index[det])
    for k in range(cfg.num_samples):
      k_det, k_reach = jax.random.split(_sample_key(key, berry, k))
      target = _target(obs, int(det), k_det, bc, camera)
      full, _ = plan_pick(library, target, obs.q_view, scene3d, state.present, berry,
                          key=k_reach, cfg=bc)
      if len(full):
        rows.append(full[0])
        owner.append((ci, k))
        feasible[ci, k] = True
  outcomes = np.zeros((len(dets), cfg.num_samples, len(SAMPLE_FIELDS)))
  new_states: dict = {}
  n_phys = 0
  if rows:
    targets = [int(obs.berry_index[dets[ci]]) for ci, _ in owner]
    if phys.cluster:   # the whole pick, each from the same (unchanged) state
      results = phys.execute(state, rows, targets)
    else:
      traj = np.stack(rows)
      if cfg.backend == "mjx":
        pad = -len(traj) % cfg.mjx_pad
        traj = np.concatenate([traj, np.repeat(traj[:1], pad, 0)]) if pad else traj
      trace = sim.execute(plant_sim, state, traj, backend=cfg.backend, mjx_fn=mjx_fn)
      results = [sim.reach_outcome(plant_sim, state, trace, r, b, bc.pick)
                 for r, b in enumerate(targets)]
    n_phys = len(rows) * (bc.executed_steps - 1) * plant_sim.substeps
    for (ci, k), berry, (out, new) in zip(owner, targets, results):
      harmed = set(out.newly_damaged) | set(out.newly_lost)
      outcomes[ci, k] = [out.picked, out.target_damaged, len(out.newly_damaged),
                         len(out.newly_lost), sum(1 for i in harmed if ripe[i]),
                         float(np.delete(out.displacement, berry).sum())]
      new_states[(ci, k)] = new
  cands = []
  for ci, det in enumerate(dets):
    o = outcomes[ci]
    clean = o[:, 0] * (1 - o[:, 1])
    cands.append({"det": int(det), "berry": int(obs.berry_index[det]),
                  "clean": float(clean.mean()), "picked": float(o[:, 0].mean()),
                  "target_damaged": float(o[:, 1].mean()),
                  "others_damaged": float(o[:, 2].mean()), "others_lost": float(o[:, 3].mean()),
                  "ripe_harmed": float(o[:, 4].mean()), "disturbance": float(o[:, 5].mean()),
                  "feasible": float(feasible[ci].mean()),
                  "samples": np.round(o, 5).tolist()})
  return cands, new_states, len(rows), n_phys


class ExpectedOutcomeOracle:
  """A privileged scheduler: the ceiling of any scheduler that predicts outcome labels.

  Before every pick of a Pick-One harvest (:func:`jaxpick.pipeline.harvest_physical`) it rolls
  out every ripe detection ``cfg.num_samples`` times from the *true* plant state with
  :func:`rollout_candidates` (the label generator's roll-outs: detector noise and ProMP
  draws, keys ``fold_in(key, 3_000_000 + step)``, independent of the harvest's own draws) and
  orders the detections by the label value (:func:`jaxpick.data.outcomes.candidate_value`),
  ties by the depth rule. The harvest then executes the first as for any scheduler: with the
  scheduler's detector noise and its own ProMP draw, so the outcome is not known in advance.
  ``cfg.bench`` must be the harvest's own :class:`jaxpick.pipeline.BenchmarkConfig` (noise,
  samples, physics), so that the roll-outs are the pick the harvest will make (with the
  cluster physics the whole pick of :func:`jaxpick.sim.execute_pick`).

  A scorer that predicted every label exactly would choose as this does, up to ties (the
  outcome scorer breaks its ties by box position). It is greedy in a one-step value, so it
  bounds such scorers, not every possible order. Unlike the
  benchmark's oracle (:func:`jaxpick.pipeline.harvest_physical` with ``"oracle"``), it sees
  no exact target and does not know which execution will succeed. It reads the simulator
  state, so it is a measuring stick, never a scheduler for a robot.
  """

  privileged = True

  def __init__(self, plant_sim: sim.PlantSim, library: ProMPLibrary, *, key: jax.Array,
               cfg: OutcomeConfig = OutcomeConfig(explore=0.0),
               camera: sim.CameraParams = sim.CameraParams()):
    self._args = (plant_sim, library)
    self._key, self._cfg, self._camera = key, cfg, camera
    self._step = 0
    self.rollouts = 0

  def __call__(self, scene: Scene, *, obs: Observation, scene3d: sim.PlantScene,
               state: sim.PlantState) -> np.ndarray:
    """The ripe detections of ``obs`` (whose ``scene`` is ``scene``), best first."""
    from jaxpick.schedule import nearest_order
    scene = obs.scene
    dets = np.flatnonzero(scene.ripe)
    if dets.size == 0:
      return dets.astype(np.int64)
    cands, _, n, _ = rollout_candidates(
        *self._args, state, scene3d, obs, dets,
        key=jax.random.fold_in(self._key, 3_000_000 + self._step), cfg=self._cfg,
        camera=self._camera)
    self._step += 1
    self.rollouts += n
    value = np.array([candidate_value(c) for c in cands])
    rank = np.empty(len(scene.ripe), np.int64)
    rank[np.asarray(nearest_order(scene), np.int64)] = np.arange(int(scene.ripe.sum()))
    return dets[np.lexsort((rank[dets], -value))]


def label_plant(plant_sim: sim.PlantSim, library: ProMPLibrary, *, key: jax.Array,
                cfg: OutcomeConfig = OutcomeConfig(),
                camera: sim.CameraParams = sim.CameraParams(), mjx_fn=None) -> dict:
  """Labels every step of one harvest of ``plant_sim`` (see the module docstring).

  Args:
    plant_sim: the compiled plant, of the kind ``cfg.bench.physics`` names
      (:func:`jaxpick.pipeline.benchmark_sim`).
    library: the ProMP library.
    key: the plant's key (roll-out ``k`` of candidate berry ``b`` at step ``t`` uses
      ``fold_in(fold_in(fold_in(key, t), b + 1), k)``; the policy's draws ``fold_in(key, 10**6
      + t)``).
    cfg: generator settings.
    camera: the camera.
    mjx_fn: the plant's MJX executor (``cfg.backend == "mjx"``; built when None).

  Returns:
    ``{"steps": [step record], "metrics": {...}, "labels": int, "rollouts": int,
    "physics_steps": int}``; a step record is ``{"t", "scene", "berry_index", "candidates":
    [{"det", "berry", "clean", ...}], "chosen": det, "chosen_by": "greedy" | "random"}``.
  """
  plant = plant_sim.plant
  ripe = plant.ripe
  home = np.asarray(sim.HOME_Q, np.float64)
  phys = _Physics(plant_sim, cfg.bench)
  state = phys.initial()
  tried = np.zeros(plant.n_berries, bool)
  if cfg.backend == "mjx" and mjx_fn is None:
    mjx_fn = sim.make_mjx_executor(plant_sim)
  steps, n_roll, n_phys = [], 0, 0
  for t in range(int(ripe.sum())):
    scene3d = phys.scene(state)
    left = state.present & ripe & ~tried
    if not left.any():
      break
    q_view = view_configuration(scene3d.berries[left], home)
    obs = observe(scene3d, present=state.present, ripe=ripe & ~tried, q_view=q_view,
                  camera=camera)
    dets = np.flatnonzero(obs.scene.ripe)
    if dets.size == 0:
      break
    cands, new_states, n_r, n_p = rollout_candidates(
        plant_sim, library, state, scene3d, obs, dets, key=jax.random.fold_in(key, t),
        cfg=cfg, camera=camera, mjx_fn=mjx_fn)
    n_roll += n_r
    n_phys += n_p
    pk = jax.random.fold_in(key, 10**6 + t)
    u, tie = (np.asarray(x) for x in (jax.random.uniform(jax.random.fold_in(pk, 0)),
                                      jax.random.uniform(jax.random.fold_in(pk, 1),
                                                         (len(dets),))))
    if float(u) < cfg.explore:
      ci, how = int(np.floor(tie[0] * len(dets))) % len(dets), "random"
    else:
      v = np.array([candidate_value(c) for c in cands])
      best = np.flatnonzero(v == v.max())
      ci, how = int(best[np.argmax(tie[best])]), "greedy"
    berry = int(obs.berry_index[dets[ci]])
    tried[berry] = True
    if (ci, 0) in new_states:
      state = new_states[(ci, 0)]
    steps.append({"t": t, "scene": scene_to_dict(obs.scene),
                  "berry_index": obs.berry_index.astype(int).tolist(), "candidates": cands,
                  "chosen": int(dets[ci]), "chosen_by": how})
  metrics = {"yield": int((state.picked & ~state.damaged & ripe).sum()),
             "ripe_damaged": int((state.damaged & ripe).sum()), "lost": int(state.lost.sum())}
  return {"steps": steps, "metrics": metrics, "labels": sum(len(s["candidates"]) for s in steps),
          "rollouts": n_roll, "physics_steps": n_phys}


def nearest_scheduler():
  """Ripe berries by increasing observed depth (:func:`jaxpick.schedule.nearest_order`): the
  depth rule the outcome scorer is compared with (``docs/outcomes.md``)."""
  from jaxpick.schedule import nearest_order
  return nearest_order
