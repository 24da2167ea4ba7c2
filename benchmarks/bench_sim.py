"""Panda rollouts and validation: MJX against MuJoCo C ``mujoco.rollout`` in one process.

For each N the same N trajectories (T = 150 control steps at 30 Hz, from home to random
postures around the reach posture, minimum-jerk timing) are rolled out by

- MJX: ``jit(vmap(scan(scan(mjx.step))))`` (float32), the batch sharded over all visible
  devices (one device: plain), and
- MuJoCo C: ``mujoco.rollout`` over all CPU threads of this process (float64), timed as the
  ``rollout`` calls alone (``c_steps_per_s``, the ratio's peer) and as the whole
  ``jaxpick.sim.rollout_mujoco`` with its Python setup (``c_steps_per_s_with_setup``),

with ``substeps`` physics steps per control step (default 8: timestep 1/240 s), so
``N * (T - 1) * substeps`` physics steps per rollout. Reported: physics steps per second, the
MJX / C ratio, compile time separately, and full ``jaxpick.sim.validate`` throughput
(rollout + metrics + collision checks) in validated trajectories per second.

  .venv/bin/python benchmarks/bench_sim.py --quick --out runs/bench_sim_cpu.json   # CPU
  python benchmarks/bench_sim.py --out runs/bench_sim_gpu.json                     # GPU
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time

import jax
import jax.numpy as jnp
import numpy as np

from jax.sharding import NamedSharding, PartitionSpec

from jaxpick import sim


def make_trajectories(n: int, t: int, seed: int = 0) -> np.ndarray:
  """(n, t, 7) float32 minimum-jerk trajectories from home to random reach postures."""
  rng = np.random.default_rng(seed)
  lo, hi = sim.joint_limits()
  goal = np.clip(sim.REACH_POSTURE + rng.normal(0, 0.1, (n, 7)), lo + 0.02, hi - 0.02)
  s = np.asarray(sim.min_jerk(jnp.linspace(0.0, 1.0, t)))[None, :, None]
  home = sim.HOME_Q[None, None]
  return ((1 - s) * home + s * goal[:, None]).astype(np.float32)


def _time(fn, reps):
  out = []
  for _ in range(reps):
    t0 = time.perf_counter()
    jax.block_until_ready(fn())
    out.append(time.perf_counter() - t0)
  return float(np.median(out)), out


def main():
  ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
  ap.add_argument("--quick", action="store_true", help="small N for a CPU run")
  ap.add_argument("--n", type=int, nargs="*", help="batch sizes (default 64 1024 8192)")
  ap.add_argument("--t", type=int, default=150, help="control steps per trajectory")
  ap.add_argument("--substeps", type=int, default=sim.DEFAULT_SUBSTEPS)
  ap.add_argument("--reps", type=int, default=3)
  ap.add_argument("--skip-c-above", type=int, default=1 << 30,
                  help="skip mujoco.rollout for N above this (it is linear in N)")
  ap.add_argument("--out", default="runs/bench_sim.json")
  args = ap.parse_args()
  ns = args.n or ([16, 64] if args.quick else [64, 1024, 8192])
  reps = 2 if args.quick else args.reps
  dev = jax.devices()[0]
  nthread = sim.host_threads()
  info = {"backend": jax.default_backend(), "device": str(dev.device_kind),
          "n_devices": len(jax.devices()), "cpu_threads": nthread, "host": platform.node(),
          "T": args.t, "substeps": args.substeps,
          "timestep_s": sim.CONTROL_DT / args.substeps, "control_dt_s": sim.CONTROL_DT,
          "jax": jax.__version__}
  import mujoco
  info["mujoco"] = mujoco.__version__
  print(f"backend {info['backend']} device {info['device']} x{info['n_devices']}, "
        f"{nthread} CPU threads for mujoco.rollout; T = {args.t}, substeps {args.substeps} "
        f"(timestep {info['timestep_s'] * 1e3:.3f} ms)")
  # The MJX rollout alone, batch sharded over all visible devices as in validate.
  sh = NamedSharding(sim.batch_mesh(), PartitionSpec("batch"))
  roll = sim.cpu_safe_jit(sim.make_mjx_rollout("", args.substeps),
                                  in_shardings=sh, out_shardings=sh)
  rows = []
  for n in ns:
    traj = make_trajectories(n, args.t)
    targets = np.asarray(sim.forward_kinematics(jnp.asarray(traj[:, -1])))
    steps = n * (args.t - 1) * args.substeps
    if n % len(jax.devices()):
      raise SystemExit(f"N = {n} must be a multiple of the {len(jax.devices())} devices")
    x = jax.device_put(traj, sh)
    t0 = time.perf_counter()
    q_m, _ = jax.block_until_ready(roll(x))
    first = time.perf_counter() - t0
    mjx_s, _ = _time(lambda: roll(x), reps)
    row = {"N": n, "physics_steps": steps, "mjx_first_call_s": first,
           "mjx_compile_s": max(first - mjx_s, 0.0), "mjx_s": mjx_s,
           "mjx_steps_per_s": steps / mjx_s}
    if n <= args.skip_c_above:
      calls = []

      def c_roll():
        tm = {}
        out = sim.rollout_mujoco(traj, "", args.substeps, nthread=nthread, timing=tm)
        calls.append(tm["sim_s"])
        return out

      c_s, _ = _time(c_roll, reps)
      c_call_s = float(np.median(calls))   # the mujoco.rollout calls alone (issue 14)
      q_c, _ = sim.rollout_mujoco(traj, "", args.substeps, nthread=nthread)
      row.update(c_s=c_s, c_steps_per_s_with_setup=steps / c_s, c_rollout_call_s=c_call_s,
                 c_steps_per_s=steps / c_call_s, mjx_over_c=c_call_s / mjx_s,
                 mjx_over_c_with_setup=c_s / mjx_s,
                 max_abs_q_diff=float(np.abs(np.asarray(q_m) - q_c).max()))
    # Full validation (rollout + metrics) with the default backend and the MuJoCo C one.
    scene = sim.make_cluster(0)
    t0 = time.perf_counter()
    jax.block_until_ready(sim.validate(traj, targets, scene=scene, backend="mjx"))
    row["validate_mjx_first_call_s"] = time.perf_counter() - t0
    v_s, _ = _time(lambda: sim.validate(traj, targets, scene=scene, backend="mjx"), reps)
    row.update(validate_mjx_s=v_s, validate_mjx_traj_per_s=n / v_s)
    if n <= args.skip_c_above:
      jax.block_until_ready(sim.validate(traj, targets, scene=scene, backend="mujoco"))
      vc_s, _ = _time(lambda: sim.validate(traj, targets, scene=scene, backend="mujoco"), reps)
      row.update(validate_c_s=vc_s, validate_c_traj_per_s=n / vc_s)
    rows.append(row)
    print(json.dumps(row))
  print(f"\n{'N':>6} {'MJX steps/s':>12} {'C steps/s':>12} {'MJX/C':>7} {'compile s':>9} "
        f"{'val MJX traj/s':>14} {'val C traj/s':>12} {'|dq| max':>9}")
  for r in rows:
    print(f"{r['N']:>6} {r['mjx_steps_per_s']:>12.3g} "
          f"{r.get('c_steps_per_s', float('nan')):>12.3g} "
          f"{r.get('mjx_over_c', float('nan')):>7.2f} {r['mjx_compile_s']:>9.1f} "
          f"{r['validate_mjx_traj_per_s']:>14.3g} "
          f"{r.get('validate_c_traj_per_s', float('nan')):>12.3g} "
          f"{r.get('max_abs_q_diff', float('nan')):>9.1e}")
  os.makedirs(os.path.dirname(os.path.abspath(args.out)), exist_ok=True)
  with open(args.out, "w") as f:
    json.dump({"info": info, "rows": rows}, f, indent=2)
  print(f"wrote {args.out}")


if __name__ == "__main__":
  main()
