"""Contact-rich rollouts: tuned MJX-JAX against MuJoCo C ``mujoco.rollout``, one process.

The arm against a physical plant, contacts on (``jaxpick.sim.make_plant`` seed 5: 15 berries
on sprung peduncles, 8 leaves, a truss; nq = nv = 53; 6 arm capsules x 39 plant geoms = 234
candidate contacts, 53 joint limits): the oracle's batch of ``benchmarks/bench_oracle.py``,
C candidate berries x S goal-conditioned ProMP samples x T control steps (reach + grasp
approach + hold) x 8 physics substeps.

1. **Reference.** MuJoCo C (``jaxpick.sim.execute(backend="mujoco")``, float64, all host
   threads) on the batch; its outcomes (``jaxpick.sim.reach_outcome``) are the truth. Its time
   is the ``mujoco.rollout`` call alone (``timing["sim_s"]``) and the whole ``execute``.
2. **Sweep.** For each :class:`jaxpick.sim.MjxOptions` in ``SWEEP``: the MJX executor's time
   (the jitted call alone, until ready; compile apart) and its agreement with C on the same
   trajectories: picked / target-damaged / any-other-damaged outcome agreement, peak target
   touch force error (median, 95th percentile, max, N), arm angles and berry positions.
3. **Profile.** One physics step of the batch, split into MJX's stages (``fwd_position``
   without collision, ``collision``, ``make_constraint``, the rest of ``forward`` to
   ``fwd_acceleration``, ``solve``; called through MuJoCo's own ``mujoco.mjx._src`` modules),
   each jitted and vmapped on its own, at the C reference's final positions (at the grasp,
   in contact; velocities zero), for the reference and the chosen settings.
4. **Scaling.** The chosen settings (the fastest that keeps the agreement, ``--rule``) at
   N = 1,024 ... 32,768 (the batch tiled), against ``mujoco.rollout`` at ``--c-n``.

Writes ``--out`` after every stage, so a run cut off by its time limit keeps what it did.

  python benchmarks/bench_contacts.py --batch runs/oracle_batch.npz --out $OUT/contacts.json
  .venv/bin/python benchmarks/bench_contacts.py --save-batch runs/oracle_batch.npz   # CPU prep
  .venv/bin/python benchmarks/bench_contacts.py --quick --out runs/contacts_cpu.json  # smoke
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import pathlib
import platform
import time

import jax
import jax.numpy as jnp
import numpy as np

from jaxpick import sim

SWEEP = {
    "reference": sim.REFERENCE_MJX,
    "newton4": sim.MjxOptions(iterations=4, ls_iterations=8),
    "newton2": sim.MjxOptions(iterations=2, ls_iterations=4),
    "newton4_c16": sim.MjxOptions(iterations=4, ls_iterations=8, max_contact_points=16),
    "newton4_p16_c16": sim.MjxOptions(iterations=4, ls_iterations=8, max_geom_pairs=16,
                                      max_contact_points=16),
    "newton4_hand": sim.MjxOptions(iterations=4, ls_iterations=8, hand_only=True),
    "newton4_hand_c16": sim.MjxOptions(iterations=4, ls_iterations=8, hand_only=True,
                                       max_contact_points=16),
    "cg8_c16": sim.MjxOptions(iterations=8, ls_iterations=8, solver="cg",
                              max_contact_points=16),
}


def _write(path, rep):
  if path:
    pathlib.Path(path).parent.mkdir(parents=True, exist_ok=True)
    pathlib.Path(path).write_text(json.dumps(rep, indent=1, default=float))


def make_batch(n_cand, n_samp, reach_steps, plant_seed):
  import bench_oracle
  from jaxpick import pipeline
  saved = pathlib.Path("runs/demos/demos.npz")  # the demos the harvest report uses, if made
  if saved.is_file():
    demos, where = sim.load_demos(saved), str(saved)
  else:
    demos = sim.make_demos(key=jax.random.key(0))
    where = "generated (jaxpick.sim.make_demos, key 0)"
  library = pipeline.fit_library(demos)
  ps = sim.make_plant_sim(sim.make_plant(plant_seed))
  traj, owner, _ = bench_oracle.candidate_batch(ps, library, n_cand, n_samp, reach_steps, 0)
  return traj, owner, where


def outcomes(ps, st, trace, owner):
  """(N, 3) bool: picked, target damaged, any other berry newly damaged or lost."""
  out = []
  for r, b in enumerate(owner):
    o, _ = sim.reach_outcome(ps, st, trace, r, int(b))
    out.append((o.picked, o.target_damaged, bool(o.newly_damaged or o.newly_lost)))
  return np.array(out, bool)


def agreement(ps, trace, ref, owner, out, out_ref):
  n = len(owner)
  f = trace.force.max(1)[np.arange(n), owner]
  f_ref = ref.force.max(1)[np.arange(n), owner]
  df = np.abs(f - f_ref)
  contact = f_ref > 0.05
  return {
      "picked_agreement": float(np.mean(out[:, 0] == out_ref[:, 0])),
      "target_damaged_agreement": float(np.mean(out[:, 1] == out_ref[:, 1])),
      "other_damage_agreement": float(np.mean(out[:, 2] == out_ref[:, 2])),
      "all_outcomes_agreement": float(np.mean((out == out_ref).all(1))),
      "picked_rate": float(out[:, 0].mean()), "picked_rate_c": float(out_ref[:, 0].mean()),
      "peak_target_force_abs_err_median_N": float(np.median(df)),
      "peak_target_force_abs_err_p95_N": float(np.percentile(df, 95)),
      "peak_target_force_abs_err_max_N": float(df.max()),
      "peak_target_force_abs_err_median_in_contact_N":
          float(np.median(df[contact])) if contact.any() else None,
      "n_in_contact": int(contact.sum()),
      "max_abs_q_arm": float(np.abs(trace.q_arm - ref.q_arm).max()),
      "median_abs_q_arm_final": float(np.median(np.abs(trace.q_arm[:, -1] - ref.q_arm[:, -1]))),
      "max_berry_final_m": float(np.abs(trace.centres_final - ref.centres_final).max()),
  }


def time_mjx(fn, args, reps):
  t0 = time.perf_counter()
  jax.block_until_ready(fn(*args))
  first = time.perf_counter() - t0
  ts = []
  for _ in range(reps):
    t0 = time.perf_counter()
    jax.block_until_ready(fn(*args))
    ts.append(time.perf_counter() - t0)
  return first, min(ts)


def mjx_args(ps, st, traj):
  qs, gp, sp = _fields(ps, st)
  return tuple(jnp.asarray(x, jnp.float32) for x in (traj, qs, gp, sp, st.rest))


def _fields(ps, st):
  m = ps.model
  qs = m.qpos0.copy()
  qs[ps.plant_qadr] = st.rest
  return qs, m.geom_pos.copy(), m.site_pos.copy()


def profile(ps, options, qpos, qvel, ctrl, reps=5):
  """Seconds per batched call of each MJX stage at the states (B, nq), (B, nv), (B, nu)."""
  from mujoco.mjx._src import collision_driver, constraint, forward, sensor, smooth, solver
  mjx = sim.import_mjx()
  cfg = sim.mjx_numpy_config
  with cfg():
    mx = mjx.put_model(sim.mjx_model_for(ps, options))

  def make(q, v, u):
    with cfg():
      d = mjx.make_data(mx)
      return d.replace(qpos=q.astype(d.qpos.dtype), qvel=v.astype(d.qvel.dtype),
                       ctrl=u.astype(d.ctrl.dtype))

  def pos_nocoll(d):
    with cfg():
      for f in (smooth.kinematics, smooth.com_pos, smooth.camlight, smooth.tendon, smooth.crb,
                smooth.tendon_armature, smooth.factor_m):
        d = f(mx, d)
      return d

  def coll(d):
    with cfg():
      return collision_driver.collision(mx, d)

  def cons(d):
    with cfg():
      return smooth.transmission(mx, constraint.make_constraint(mx, d))

  def mid(d):
    with cfg():
      d = sensor.sensor_pos(mx, d)
      d = forward.fwd_velocity(mx, d)
      d = sensor.sensor_vel(mx, d)
      d = forward.fwd_actuation(mx, d)
      return forward.fwd_acceleration(mx, d)

  def solve(d):
    with cfg():
      return solver.solve(mx, d)

  def step(d):
    with cfg():
      return mjx.step(mx, d)

  vm = lambda f: jax.jit(jax.vmap(f))  # noqa: E731
  d0 = jax.block_until_ready(vm(make)(*(jnp.asarray(x, jnp.float32) for x in (qpos, qvel, ctrl))))
  stages = {}
  d1 = vm(pos_nocoll)(d0)
  d2 = vm(coll)(d1)
  d3 = vm(cons)(d2)
  d4 = vm(mid)(d3)
  for name, f, x in (("position_without_collision", pos_nocoll, d0), ("collision", coll, d1),
                     ("make_constraint", cons, d2), ("velocity_actuation_acceleration", mid, d3),
                     ("solve", solve, d4), ("whole_step", step, d0)):
    g = vm(f)
    jax.block_until_ready(g(x))
    ts = []
    for _ in range(reps):
      t0 = time.perf_counter()
      jax.block_until_ready(g(x))
      ts.append(time.perf_counter() - t0)
    stages[name] = min(ts)
  stages["ncon"] = int(d2._impl.contact.dist.shape[-1])
  stages["nefc"] = int(d3._impl.efc_J.shape[-2])
  stages["active_contacts_mean"] = float(jnp.mean(jnp.sum(d2._impl.contact.dist < 0, -1)))
  return stages


def choose(rows, ref_row, tol):
  """The fastest row whose outcome agreement with C is within ``tol`` of the reference MJX's
  on picked, target-damaged and other-damage outcomes, and whose median peak-force error in
  contact is at most twice the reference's (+ 0.01 N)."""
  ok = []
  for name, r in rows.items():
    a, b = r["agreement"], ref_row["agreement"]
    good = all(a[k] >= b[k] - tol for k in ("picked_agreement", "target_damaged_agreement",
                                             "other_damage_agreement"))
    fa, fb = (a["peak_target_force_abs_err_median_in_contact_N"],
              b["peak_target_force_abs_err_median_in_contact_N"])
    if fa is not None and fb is not None:
      good &= fa <= 2 * fb + 0.01
    r["meets_rule"] = bool(good)
    if good:
      ok.append((r["mjx_s"], name))
  return min(ok)[1] if ok else "reference"


def main(argv=None):
  ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
  ap.add_argument("--batch", help="npz from --save-batch (else built here)")
  ap.add_argument("--save-batch", help="build the oracle batch, save it, exit")
  ap.add_argument("--candidates", type=int, default=20)
  ap.add_argument("--samples", type=int, default=64)
  ap.add_argument("--reach-steps", type=int, default=165)
  ap.add_argument("--plant", type=int, default=5)
  ap.add_argument("--configs", nargs="*", default=list(SWEEP))  # all entries of SWEEP
  ap.add_argument("--reps", type=int, default=2)
  ap.add_argument("--scale-n", type=int, nargs="*", default=[1024, 8192, 32768])
  ap.add_argument("--c-n", type=int, nargs="*", default=[1024, 8192])
  ap.add_argument("--profile-n", type=int, default=8192)
  ap.add_argument("--rule", type=float, default=0.01, help="agreement tolerance")
  ap.add_argument("--use", help="skip the choice: scale this sweep entry")
  ap.add_argument("--budget-s", type=float, default=1e9, help="stop starting stages after")
  ap.add_argument("--limit", type=int, nargs=2, metavar=("N", "T"),
                  help="use only the first N trajectories and T steps of the batch (smoke)")
  ap.add_argument("--quick", action="store_true")
  ap.add_argument("--out", default=None)
  a = ap.parse_args(argv)
  t_start = time.perf_counter()
  left = lambda: a.budget_s - (time.perf_counter() - t_start)  # noqa: E731
  if a.quick:
    a.candidates, a.samples, a.reach_steps, a.reps = 2, 2, 90, 1
    a.scale_n, a.c_n, a.profile_n = [8], [8], 8
  if a.save_batch:
    traj, owner, where = make_batch(a.candidates, a.samples, a.reach_steps, a.plant)
    pathlib.Path(a.save_batch).parent.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(a.save_batch, traj=traj.astype(np.float32), owner=owner,
                        plant=a.plant, demos=where)
    print(f"wrote {a.save_batch}: {traj.shape}")
    return None
  if a.batch:
    z = np.load(a.batch)
    traj, owner, where = z["traj"].astype(np.float64), z["owner"], str(z["demos"])
    a.plant = int(z["plant"])
  else:
    traj, owner, where = make_batch(a.candidates, a.samples, a.reach_steps, a.plant)
  if a.limit:
    traj, owner = traj[:a.limit[0], :a.limit[1]], owner[:a.limit[0]]
  ps = sim.make_plant_sim(sim.make_plant(a.plant))
  st = sim.initial_state(ps)
  n, t, _ = traj.shape
  per_traj = (t - 1) * ps.substeps
  rep = {"device": str(jax.devices()[0]), "device_kind": jax.devices()[0].device_kind,
         "backend": jax.default_backend(), "jax": jax.__version__, "host": platform.node(),
         "cpu_threads": sim.host_threads(), "n_trajectories": n, "steps": t,
         "substeps": ps.substeps, "physics_steps": n * per_traj, "plant_seed": a.plant,
         "nq": int(ps.model.nq), "demos": where, "sweep": {}, "scaling": []}
  print(f"{rep['device_kind']} ({rep['backend']}), {rep['cpu_threads']} host threads; batch "
        f"{n} x {t} steps x {ps.substeps} substeps = {n * per_traj:.3g} physics steps", flush=True)
  # 1. MuJoCo C reference.
  tm = {}
  t0 = time.perf_counter()
  ref = sim.execute(ps, st, traj, backend="mujoco", timing=tm)
  rep["c"] = {"execute_s": time.perf_counter() - t0, "rollout_call_s": tm["sim_s"],
              "rollout_steps_per_s": n * per_traj / tm["sim_s"],
              "execute_steps_per_s": n * per_traj / (time.perf_counter() - t0)}
  out_ref = outcomes(ps, st, ref, owner)
  rep["c"]["picked_rate"] = float(out_ref[:, 0].mean())
  rep["c"]["target_damaged_rate"] = float(out_ref[:, 1].mean())
  print(f"C: rollout call {tm['sim_s']:.3f} s ({rep['c']['rollout_steps_per_s']:.3g} steps/s), "
        f"execute {rep['c']['execute_s']:.3f} s; picked {out_ref[:, 0].mean():.3f}", flush=True)
  _write(a.out, rep)
  # 2. Sweep.
  args = mjx_args(ps, st, traj)
  for name in a.configs:
    if left() < 60:
      print(f"budget: skipping {name}", flush=True)
      continue
    opt = SWEEP[name]
    fn = sim.make_mjx_executor(ps, opt)
    first, best = time_mjx(fn, args, a.reps)
    tr = sim.execute(ps, st, traj, backend="mjx", mjx_fn=fn)
    agr = agreement(ps, tr, ref, owner, outcomes(ps, st, tr, owner), out_ref)
    row = {"options": dataclasses.asdict(opt), "mjx_first_call_s": first, "mjx_s": best,
           "mjx_steps_per_s": n * per_traj / best,
           "mjx_over_c_rollout": tm["sim_s"] / best, "agreement": agr}
    rep["sweep"][name] = row
    print(f"{name:>18}: {best:.3f} s ({row['mjx_steps_per_s']:.3g} steps/s, "
          f"{row['mjx_over_c_rollout']:.2f}x C) first {first:.1f} s; picked agr "
          f"{agr['picked_agreement']:.3f}, dmg {agr['target_damaged_agreement']:.3f}, other "
          f"{agr['other_damage_agreement']:.3f}, |dF| med "
          f"{agr['peak_target_force_abs_err_median_N']:.2e} p95 "
          f"{agr['peak_target_force_abs_err_p95_N']:.2e} N", flush=True)
    _write(a.out, rep)
  if "reference" in rep["sweep"]:
    chosen = a.use or choose(rep["sweep"], rep["sweep"]["reference"], a.rule)
  else:
    chosen = a.use or a.configs[-1]
  rep["chosen"] = chosen
  print(f"chosen: {chosen}", flush=True)
  _write(a.out, rep)
  # 3. Profile one step at contact-phase states of the C reference (tiled to profile_n).
  if left() > 90:
    k = np.arange(a.profile_n) % n
    # qpos / qvel at the last control step (in contact for grasping reaches): from a C rerun
    qfin = ref.q_final[k]
    qv = np.zeros((len(k), ps.model.nv))
    u = traj[k, -1]
    rep["profile"] = {"N": int(a.profile_n),
                      "states": "C final positions (grasp, contact), velocities zero"}
    for name in dict.fromkeys(("reference", chosen)):
      if left() < 60:
        break
      rep["profile"][name] = profile(ps, SWEEP[name], qfin, qv, u)
      print(f"profile {name}: " + ", ".join(f"{k_}={v * 1e3:.2f} ms" if isinstance(v, float)
                                            and k_ != "active_contacts_mean" else f"{k_}={v}"
                                            for k_, v in rep["profile"][name].items()),
            flush=True)
      _write(a.out, rep)
  # 4. Scaling of the chosen settings.
  fn = sim.make_mjx_executor(ps, SWEEP[chosen])
  for nn in a.scale_n:
    if left() < 60:
      print(f"budget: skipping N = {nn}", flush=True)
      break
    k = np.arange(nn) % n
    row = {"N": nn, "physics_steps": nn * per_traj}
    first, best = time_mjx(fn, mjx_args(ps, st, traj[k]), 1)
    row.update(mjx_first_call_s=first, mjx_s=best, mjx_steps_per_s=nn * per_traj / best)
    if nn in a.c_n and left() > 60:
      tmc, tot = 0.0, 0.0
      for s0 in range(0, nn, 1024):
        tm2 = {}
        t0 = time.perf_counter()
        sim.execute(ps, st, traj[k[s0:s0 + 1024]], backend="mujoco", timing=tm2)
        tot += time.perf_counter() - t0
        tmc += tm2["sim_s"]
      row.update(c_rollout_call_s=tmc, c_execute_s=tot, c_steps_per_s=nn * per_traj / tmc,
                 mjx_over_c=tmc / best)
    rep["scaling"].append(row)
    print(json.dumps(row), flush=True)
    _write(a.out, rep)
  rep["wall_s"] = time.perf_counter() - t_start
  _write(a.out, rep)
  return rep


if __name__ == "__main__":
  main()
