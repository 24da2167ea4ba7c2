"""Contact-rich reaches at equal N: MuJoCo Warp, tuned MJX-JAX and MuJoCo C, one process.

The issue-14 batch (``bench_contacts.py --save-batch``: 20 candidates x 64 goal-conditioned
ProMP samples = 1,280 reaches of 200 control steps x 8 physics substeps against plant 5,
contacts on), and the same batch tiled to each ``--n`` (8,192 = 6.4 copies). For every
backend and N: one untimed warm-up call (compilation, thread pools), then the best of the same
``--reps`` timed calls.

- **C as the project uses it**: ``sim.execute(backend="mujoco")``'s ``mujoco.rollout`` call
  alone (``timing["sim_s"]``): it returns the full state and sensor data of every physics step,
  allocated inside the call. **C preallocated**: the same call into output arrays allocated
  and touched before the timer starts. Both on all host threads, one persistent thread pool.
- **MJX-JAX**: ``sim.make_mjx_executor`` (``TUNED_MJX``): the jitted call until ready.
- **MuJoCo Warp**: ``sim.make_warp_executor`` for each ``--warp`` setting: ``sim_s`` (the
  replayed CUDA graphs alone) and ``call_s`` (with the control upload and the download).

Outcome agreement with C (``bench_contacts.agreement``) is computed on the first 1,280
trajectories (the distinct ones). Writes ``--out`` after every stage; stages that would start
after ``--budget-s`` are skipped and say so.

  python benchmarks/bench_warp.py --batch runs/oracle_batch.npz --out $OUT/warp.json
  .venv/bin/python benchmarks/bench_warp.py --batch runs/oracle_batch.npz --limit 4 20 \
      --n 4 8 --reps 1 --out runs/warp_cpu.json          # CPU smoke (Warp's CPU device)
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import pathlib
import platform
import time

import jax
import numpy as np

import bench_contacts
from jaxpick import sim

WARP = {
    "reference": sim.WarpOptions(),
    "newton4": sim.WarpOptions(iterations=4, ls_iterations=8),
    "newton10": sim.WarpOptions(iterations=10, ls_iterations=10),
}


def _write(path, rep):
  if path:
    pathlib.Path(path).parent.mkdir(parents=True, exist_ok=True)
    pathlib.Path(path).write_text(json.dumps(rep, indent=1, default=float))


def c_times(ps, st, traj, reps, ro, nthread, warm_up=True):
  """Best-of-``reps`` seconds of the ``rollout`` call, as ``sim.execute`` makes it (outputs
  allocated by the call) and into preallocated, touched outputs; after one warm-up call of
  this batch when ``warm_up`` (else the thread pool ``ro`` is already warm from an earlier
  batch)."""
  import mujoco
  m = ps.model
  n = len(traj)
  state0, ctrl = sim.rollout_inputs(ps, st, traj)
  nstate = state0.shape[1]
  datas = [mujoco.MjData(m) for _ in range(min(nthread, n))]
  out = {}
  if warm_up:
    ro.rollout(m, datas, state0, ctrl)
  ts = []
  for _ in range(reps):
    t0 = time.perf_counter()
    res = ro.rollout(m, datas, state0, ctrl)
    ts.append(time.perf_counter() - t0)
    del res
  out["as_used_s"] = min(ts)
  out["as_used_all_s"] = ts
  nstep = ctrl.shape[1]
  st_buf = np.zeros((n, nstep, nstate))
  sd_buf = np.zeros((n, nstep, m.nsensordata))
  st_buf.fill(1.0)
  sd_buf.fill(1.0)                                        # touch every page before timing
  ts = []
  for _ in range(reps):
    t0 = time.perf_counter()
    ro.rollout(m, datas, state0, ctrl, state=st_buf, sensordata=sd_buf)
    ts.append(time.perf_counter() - t0)
  out["preallocated_s"] = min(ts)
  out["preallocated_all_s"] = ts
  out["output_gb"] = (st_buf.nbytes + sd_buf.nbytes) / 1e9
  del st_buf, sd_buf
  return out


def main(argv=None):
  ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
  ap.add_argument("--batch", required=True, help="npz from bench_contacts.py --save-batch")
  ap.add_argument("--n", type=int, nargs="+", default=[1280, 8192])
  ap.add_argument("--reps", type=int, default=2, help="timed calls at the smallest N")
  ap.add_argument("--reps-large", type=int, default=None,
                  help="timed calls at the larger N (default: --reps), the same for every "
                       "backend")
  ap.add_argument("--warp", nargs="*", default=["newton4"], choices=list(WARP),
                  help="Warp settings run at the smallest N, in this order")
  ap.add_argument("--warp-large", default=None,
                  help="the Warp setting run at the larger N (default: the fastest of --warp "
                       "whose picked, target-damage and other-damage agreement with C are "
                       "each >= --min-agreement, else the most agreeing)")
  ap.add_argument("--min-agreement", type=float, default=0.98)
  ap.add_argument("--warp-extra", nargs="*", default=["reference"], choices=list(WARP),
                  help="Warp settings run at the smallest N last, if the budget allows")
  ap.add_argument("--no-mjx", action="store_true")
  ap.add_argument("--budget-s", type=float, default=1e9)
  ap.add_argument("--limit", type=int, nargs=2, metavar=("N", "T"))
  ap.add_argument("--out", default=None)
  a = ap.parse_args(argv)
  t_start = time.perf_counter()
  left = lambda: a.budget_s - (time.perf_counter() - t_start)  # noqa: E731
  reps_at = lambda nn: (a.reps if nn == min(a.n) or a.reps_large is None  # noqa: E731
                        else a.reps_large)
  z = np.load(a.batch)
  traj0, owner = z["traj"].astype(np.float64), z["owner"]
  if a.limit:
    traj0, owner = traj0[:a.limit[0], :a.limit[1]], owner[:a.limit[0]]
  ps = sim.make_plant_sim(sim.make_plant(int(z["plant"])))
  st = sim.initial_state(ps)
  n0, t, _ = traj0.shape
  per_traj = (t - 1) * ps.substeps
  nthread = sim.host_threads()
  rep = {"device": str(jax.devices()[0]), "device_kind": jax.devices()[0].device_kind,
         "backend": jax.default_backend(), "jax": jax.__version__, "host": platform.node(),
         "cpu_threads": nthread, "batch_trajectories": n0, "steps": t,
         "substeps": ps.substeps, "physics_steps_per_trajectory": per_traj, "reps": a.reps,
         "reps_large": a.reps_large, "n": a.n, "c": {}, "warp": {}, "mjx": {}, "skipped": []}
  try:
    import warp as wp
    rep["warp_version"] = wp.__version__
  except ImportError:
    rep["warp_version"] = None
  print(f"{rep['device_kind']} ({rep['backend']}), {nthread} host threads; batch {n0} x {t} "
        f"steps x {ps.substeps} substeps; N = {a.n}, reps {a.reps}", flush=True)
  qs, gp, sp, _ = sim.executor_args(ps, st)
  ref_c = sim.execute(ps, st, traj0, backend="mujoco")
  out_c = bench_contacts.outcomes(ps, st, ref_c, owner)
  rep["c_picked_rate"] = float(out_c[:, 0].mean())
  from mujoco import rollout as mj_rollout
  ro = mj_rollout.Rollout(nthread=nthread)

  def batch(nn):
    return traj0[np.arange(nn) % n0]

  def c_stage(nn):
    if str(nn) in rep["c"]:
      return
    if left() < 30:
      rep["skipped"].append(f"c N={nn}")
      return
    r = c_times(ps, st, batch(nn), reps_at(nn), ro, nthread, warm_up=not rep["c"])
    r["reps"] = reps_at(nn)
    r["warm_up_call"] = not rep["c"]
    r["as_used_steps_per_s"] = nn * per_traj / r["as_used_s"]
    r["preallocated_steps_per_s"] = nn * per_traj / r["preallocated_s"]
    rep["c"][str(nn)] = r
    print(f"C N={nn}: as used {r['as_used_s']:.3f} s ({r['as_used_steps_per_s']:.3g}/s), "
          f"preallocated {r['preallocated_s']:.3f} s ({r['preallocated_steps_per_s']:.3g}/s), "
          f"outputs {r['output_gb']:.1f} GB", flush=True)
    _write(a.out, rep)

  def ratios(row, nn):
    c = rep["c"].get(str(nn))
    if c:
      for k in ("as_used", "preallocated"):
        row[f"over_c_{k}"] = c[f"{k}_s"] / row["best_s"]

  def warp_stage(name, nn):
    if left() < 60:
      rep["skipped"].append(f"warp {name} N={nn}")
      return
    fn = warp_fns.get(name)
    if fn is None:
      fn = warp_fns[name] = sim.make_warp_executor(ps, WARP[name], capture=capture[0],
                                                           log_compiles=True)
    tr = batch(nn)
    tm = {}
    t0 = time.perf_counter()
    try:
      res = fn(tr, qs, gp, sp, st.rest, timing=tm)
    except Exception as e:                                # noqa: BLE001 (reported, run goes on)
      rep.setdefault("errors", []).append(f"warp {name} N={nn} capture={capture[0]}: "
                                          f"{type(e).__name__}: {e}")
      print(rep["errors"][-1], flush=True)
      _write(a.out, rep)
      if not capture[0]:
        return
      capture[0] = False                                  # once: plain launches instead
      warp_fns.clear()
      return warp_stage(name, nn)
    first = time.perf_counter() - t0
    ts, calls = [], []
    for _ in range(reps_at(nn)):
      tm = {}
      res = fn(tr, qs, gp, sp, st.rest, timing=tm)
      ts.append(tm["sim_s"])
      calls.append(tm["call_s"])
    row = {"options": dataclasses.asdict(WARP[name]), "captured": capture[0],
           "reps": reps_at(nn),
           "first_call_s": first,
           "best_s": min(ts), "all_s": ts, "best_call_s": min(calls),
           "steps_per_s": nn * per_traj / min(ts),
           "peak_contacts": tm["peak_contacts"], "peak_rows": tm["peak_rows"]}
    ratios(row, nn)
    if nn >= n0:
      out = tuple(x[:n0] for x in res)
      tr_ = sim.trace_from_executor(ps, out)
      row["agreement"] = bench_contacts.agreement(
          ps, tr_, ref_c, owner, bench_contacts.outcomes(ps, st, tr_, owner), out_c)
    rep["warp"].setdefault(name, {})[str(nn)] = row
    agr = row.get("agreement", {}).get("picked_agreement")
    print(f"warp {name} N={nn}: {row['best_s']:.3f} s ({row['steps_per_s']:.3g}/s; "
          f"call {row['best_call_s']:.3f} s) first {first:.1f} s; x C as used "
          f"{row.get('over_c_as_used', float('nan')):.2f}, prealloc "
          f"{row.get('over_c_preallocated', float('nan')):.2f}; picked agr {agr}; peak "
          f"contacts {row['peak_contacts']}, rows {row['peak_rows']}", flush=True)
    _write(a.out, rep)

  def mjx_stage(nn):
    if left() < 100:
      rep["skipped"].append(f"mjx N={nn}")
      return
    tr = batch(nn)
    args = bench_contacts.mjx_args(ps, st, tr)
    try:
      first, best = bench_contacts.time_mjx(mjx_fn, args, reps_at(nn))
    except Exception as e:                                # noqa: BLE001 (reported, run goes on)
      rep.setdefault("errors", []).append(f"mjx N={nn}: {type(e).__name__}: {e}")
      print(rep["errors"][-1], flush=True)
      _write(a.out, rep)
      return
    row = {"options": dataclasses.asdict(sim.TUNED_MJX), "reps": reps_at(nn),
           "first_call_s": first,
           "best_s": best, "steps_per_s": nn * per_traj / best}
    ratios(row, nn)
    if nn >= n0:
      res = jax.block_until_ready(mjx_fn(*args))
      out = tuple(np.asarray(x)[:n0] for x in res)
      tr_ = sim.trace_from_executor(ps, out)
      row["agreement"] = bench_contacts.agreement(
          ps, tr_, ref_c, owner, bench_contacts.outcomes(ps, st, tr_, owner), out_c)
    rep["mjx"][str(nn)] = row
    print(f"mjx tuned N={nn}: {best:.3f} s ({row['steps_per_s']:.3g}/s) first {first:.1f} s; "
          f"x C as used {row.get('over_c_as_used', float('nan')):.2f}, prealloc "
          f"{row.get('over_c_preallocated', float('nan')):.2f}; picked agr "
          f"{row.get('agreement', {}).get('picked_agreement')}", flush=True)
    _write(a.out, rep)

  warp_fns = {}
  capture = [True]
  small, large = min(a.n), [nn for nn in a.n if nn != min(a.n)]
  c_stage(small)
  if rep["warp_version"]:
    for name in a.warp:
      warp_stage(name, small)
    keys = ("picked_agreement", "target_damaged_agreement", "other_damage_agreement")
    ok, score = {}, {}
    for name in a.warp:
      row = rep["warp"].get(name, {}).get(str(small))
      if row and "agreement" in row:
        score[name] = min(row["agreement"][k] for k in keys)
        if score[name] >= a.min_agreement:
          ok[name] = row["best_s"]
    chosen = a.warp_large or (min(ok, key=ok.get) if ok else
                              (max(score, key=score.get) if score else None))
    rep["warp_chosen"] = chosen
    for nn in large:
      c_stage(nn)
      if chosen:
        warp_stage(chosen, nn)
  else:
    rep["skipped"].append("warp: not installed")
  if not a.no_mjx:
    mjx_fn = sim.make_mjx_executor(ps)
    for nn in a.n:
      c_stage(nn)
      mjx_stage(nn)
  if rep["warp_version"]:
    for name in a.warp_extra:
      if name not in rep["warp"]:
        warp_stage(name, small)
  ro.close()
  rep["wall_s"] = time.perf_counter() - t_start
  _write(a.out, rep)
  print("skipped: " + (", ".join(rep["skipped"]) or "none"), flush=True)
  return rep


if __name__ == "__main__":
  main()
