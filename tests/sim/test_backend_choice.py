"""Issue 14: the execution backend choice, the MJX-only solver / collision settings, and the
simulator-call timers. All on CPU (MuJoCo C only; MJX models are built, not run)."""

import numpy as np
import pytest

from jaxpick import sim


def test_choose_backend_rule():
  # Explicit names pass through whatever the platform and size.
  for plat in ("cpu", "gpu", "tpu"):
    for n in (0, 1, sim.MJX_MIN_BATCH, 10 * sim.MJX_MIN_BATCH):
      for b in ("mjx", "mujoco", "warp"):
        assert sim.choose_backend(b, n, plat) == b
  # auto: MuJoCo C on CPU at every size, and on an accelerator below MJX_MIN_BATCH.
  for n in (1, sim.MJX_MIN_BATCH, 100_000):
    assert sim.choose_backend("auto", n, "cpu") == "mujoco"
  for plat in ("gpu", "tpu"):
    assert sim.choose_backend("auto", sim.MJX_MIN_BATCH - 1, plat) == "mujoco"
    # At and above it, the fastest measured of C and MJX-JAX (the shipped table): MJX-JAX.
    assert sim.choose_backend("auto", sim.MJX_MIN_BATCH, plat) == sim.explain_backend(
        sim.MJX_MIN_BATCH, plat, available=("mujoco", "mjx")).backend == "mjx"
  # The default platform is JAX's (the test suite runs on CPU).
  assert sim.choose_backend("auto", 10 * sim.MJX_MIN_BATCH) == "mujoco"
  with pytest.raises(ValueError, match="backend must be"):
    sim.choose_backend("pgs", 10, "gpu")
  with pytest.raises(ValueError, match="n_trajectories"):
    sim.choose_backend("auto", -1, "gpu")


def test_explain_backend_picks_the_fastest_measured_and_says_so():
  n1, n2 = sim.MJX_MIN_BATCH, 8 * sim.MJX_MIN_BATCH
  rates = {"mujoco": {n1: 4.0e5, n2: 4.0e5}, "mjx": {n1: 2.0e5, n2: 8.0e5},
           "warp": {n1: 6.0e5, n2: 6.0e5}}
  every = ("mujoco", "mjx", "warp")
  c = sim.explain_backend(n1, "gpu", available=every, rates=rates)
  assert c.backend == "warp" and "warp" in c.reason and c.rates["warp"] == 6.0e5
  c = sim.explain_backend(n2, "gpu", available=every, rates=rates)
  assert c.backend == "mjx" and c.rates["mjx"] == 8.0e5
  # Beyond the measured sizes the nearest measurement holds; between them log-linear.
  c = sim.explain_backend(10 * n2, "gpu", available=every, rates=rates)
  assert c.rates == {"mujoco": 4.0e5, "mjx": 8.0e5, "warp": 6.0e5}
  mid = int(round(np.sqrt(n1 * n2)))                      # halfway in log N
  c = sim.explain_backend(mid, "gpu", available=("mujoco", "mjx"), rates=rates)
  assert c.rates["mjx"] == pytest.approx(5.0e5, rel=1e-3) and c.backend == "mjx"
  # A backend that is not available is never chosen, however fast.
  c = sim.explain_backend(n1, "gpu", available=("mujoco", "mjx"), rates=rates)
  assert c.backend == "mujoco" and "warp" not in c.rates
  # A backend without measurements is not chosen either.
  c = sim.explain_backend(n1, "gpu", available=every, rates={"mujoco": {n1: 1.0}})
  assert c.backend == "mujoco" and set(c.rates) == {"mujoco"}
  # CPU and small batches: MuJoCo C, with the reason.
  c = sim.explain_backend(n2, "cpu", rates=rates)
  assert c.backend == "mujoco" and "CPU" in c.reason
  c = sim.explain_backend(n1 - 1, "gpu", rates=rates)
  assert c.backend == "mujoco" and "MJX_MIN_BATCH" in c.reason
  # The shipped table: every backend's entry is a positive rate at a positive size.
  for b, tab in sim.MEASURED_CONTACT_RATES.items():
    assert b in every and tab
    assert all(k > 0 and v > 0 for k, v in tab.items())
  # Without warp installed (the CPU test machine) the default choice never names it.
  if not sim.warp_available():
    assert sim.explain_backend(10 ** 6, "gpu").backend in ("mujoco", "mjx")


def _refuses(options, cases):
  """Each ``(field, value)`` in ``cases`` makes ``options(field=value)`` raise a ValueError
  that names the field."""
  for field, value in cases:
    with pytest.raises(ValueError, match=field):
      options(**{field: value})


def test_warp_options_are_checked():
  _refuses(sim.WarpOptions, [("solver", "pgs"), ("nconmax", 0), ("iterations", 0)])
  hash(sim.REFERENCE_WARP)


def test_mjx_options_are_checked():
  _refuses(sim.MjxOptions, [("solver", "pgs"), ("iterations", 0), ("max_contact_points", 0),
                            ("max_geom_pairs", -2)])
  hash(sim.TUNED_MJX)  # frozen: usable as a static argument / cache key


@pytest.fixture(scope="module")
def plant_sim(menagerie):
  del menagerie
  return sim.make_plant_sim(sim.make_plant(1))


def test_mjx_model_for_applies_only_the_options(plant_sim):
  import mujoco
  m0 = plant_sim.model
  ref = sim.mjx_model_for(plant_sim, sim.REFERENCE_MJX)
  opt = sim.MjxOptions(iterations=3, ls_iterations=5, solver="cg", max_geom_pairs=12,
                       max_contact_points=9, hand_only=True, stems=False)
  m = sim.mjx_model_for(plant_sim, opt)
  for mm in (ref, m):   # same structure: every index of the PlantSim holds
    for f in ("nq", "nv", "nbody", "ngeom", "nsite", "nsensor", "nu"):
      assert getattr(mm, f) == getattr(m0, f), f
  assert ref.opt.iterations == m0.opt.iterations and ref.opt.solver == m0.opt.solver
  np.testing.assert_array_equal(ref.geom_contype, m0.geom_contype)
  assert (m.opt.iterations, m.opt.ls_iterations) == (3, 5)
  assert m.opt.solver == mujoco.mjtSolver.mjSOL_CG
  num = {mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_NUMERIC, i): m.numeric_data[m.numeric_adr[i]]
         for i in range(m.nnumeric)}
  assert num == {"max_geom_pairs": 12, "max_contact_points": 9}
  body = [mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, b) for b in m.geom_bodyid]
  touching = {body[g] for g in range(m.ngeom) if m.geom_contype[g]}
  assert touching == {"hand"}                       # the two fingers are hand geoms
  touching0 = {body[g] for g in range(m0.ngeom) if m0.geom_contype[g]}
  assert touching0 == {"link5", "link6", "link7", "hand"}
  assert not m.geom_conaffinity[plant_sim.stem_geom].any()
  assert m0.geom_conaffinity[plant_sim.stem_geom].all()   # the C model is left alone
  assert m.geom_conaffinity[plant_sim.berry_geom].all()


def test_execute_auto_on_cpu_is_mujoco_c_and_times_the_call(plant_sim):
  st = sim.initial_state(plant_sim)
  q1 = sim.HOME_Q + np.array([0.1, 0.2, 0.0, 0.2, 0.0, -0.1, 0.0])
  s = np.linspace(0.0, 1.0, 12)[:, None]
  traj = (sim.HOME_Q[None] * (1 - s) + q1[None] * s)[None]
  tm = {}
  a = sim.execute(plant_sim, st, traj, backend="auto", timing=tm)
  assert tm["backend"] == "mujoco" and "CPU" in tm["backend_reason"]
  b = sim.execute(plant_sim, st, traj, backend="mujoco")
  np.testing.assert_array_equal(a.q_arm, b.q_arm)
  np.testing.assert_array_equal(a.force, b.force)
  assert 0.0 < tm["sim_s"] < 60.0
  tm2 = {}
  q, _ = sim.rollout_mujoco(traj, nthread=1, chunk=1, timing=tm2)
  assert q.shape == traj.shape and 0.0 < tm2["sim_s"] < 60.0
