"""ProMP speed: jaxpick vs movement-primitives (dfki-ric) vs a plain NumPy loop, same process.

Runs unchanged on CPU and GPU. Prints the backend/device and a table; writes JSON to --out.

  .venv/bin/python benchmarks/bench_promp.py [--quick] [--out runs/bench/promp.json]

Workloads (issue 4, section 8):
  fit   1,000 demonstrations, 7 DoFs, 150-300 steps, B = 8, h = 0.07, lambda = 1e-12.
  dist  mean and full 56 x 56 covariance per target, 100 targets x 10 demos.
  kl    100,000 KLs between 56-dim Gaussians (pairs drawn from a pool of 1,000).
Timings are the best of ``--repeat`` runs after one warm-up (compilation excluded, reported
separately). Peers that would take minutes are timed on a subset and scaled linearly; the
JSON marks those with ``"extrapolated_from"``.
"""

import argparse
import json
import os
import platform
import sys
import time

import jax
import jax.numpy as jnp
import numpy as np

from jaxpick import promp

from _timing import best_of


def make_demos(rng, m, t_min=150, t_max=300, d=7):
  lengths = rng.integers(t_min, t_max + 1, m).astype(np.int32)
  w = rng.normal(size=(m, d, 8))
  q = np.zeros((m, t_max, d), np.float32)
  for i, n in enumerate(lengths):
    phi = promp.basis_matrix_np(phase=np.arange(n) / (n - 1))
    q[i, :n] = phi @ w[i].T + 1e-3 * rng.normal(size=(n, d))
    q[i, n:] = q[i, n - 1]
  return q, lengths


def numpy_fit_loop(q, lengths, ridge=1e-12):
  """The research group's way: per demo, w = (Phi^T Phi + lambda I)^-1 Phi^T q."""
  out = np.empty((len(q), q.shape[2], 8))
  for i, n in enumerate(lengths):
    phi = promp.basis_matrix_np(phase=np.arange(n) / (n - 1))
    out[i] = (np.linalg.inv(phi.T @ phi + ridge * np.eye(8)) @ phi.T @ q[i, :n]).T
  return out


MP_WIDTH = -1.0 / (8.0 * 8 ** 2 * np.log(0.7))
"""movement-primitives' basis variance h for 8 weights per DoF and its default overlap 0.7."""


def mp_fit_loop(q, lengths):
  """movement-primitives 0.9.1: ProMP(7, 8).weights(T, Y) per demo (its own basis width)."""
  from movement_primitives.promp import ProMP
  p = ProMP(n_dims=7, n_weights_per_dim=8)
  out = np.empty((len(q), 56))
  for i, n in enumerate(lengths):
    out[i] = p.weights(np.linspace(0, 1, n), q[i, :n].astype(np.float64))
  return out


def _finish(res, a):
  """Ratios to the NumPy loop (and, for the fit, to movement-primitives), the table, the JSON."""
  print("\n| task | implementation | time (ms) | numpy loop / this | movement-primitives / this |")
  print("|---|---|---:|---:|---:|")
  for task in ("fit", "dist", "kl"):
    rows = [r for r in res["rows"] if r["task"] == task]
    if not rows:
      continue
    base = [r["seconds"] for r in rows if r["impl"].startswith("numpy loop")][0]
    mp = [r["seconds"] for r in rows if r["impl"].startswith("movement-primitives")]
    for r in rows:
      r["speedup_vs_numpy_loop"] = base / r["seconds"]
      if mp:
        r["speedup_vs_movement_primitives"] = mp[0] / r["seconds"]
      ext = " (scaled)" if "extrapolated_from" in r else ""
      print(f"| {task} | {r['impl']}{ext} | {r['seconds'] * 1e3:.2f} | "
            f"{r['speedup_vs_numpy_loop']:.2f}x | "
            f"{r.get('speedup_vs_movement_primitives', float('nan')):.1f}x |")
  os.makedirs(os.path.dirname(os.path.abspath(a.out)), exist_ok=True)
  with open(a.out, "w") as f:
    json.dump(res, f, indent=1)
  print(f"\nwrote {a.out}")


def main(argv=None):
  ap = argparse.ArgumentParser()
  ap.add_argument("--quick", action="store_true", help="small sizes (smoke test)")
  ap.add_argument("--out", default="runs/bench/promp.json")
  ap.add_argument("--repeat", type=int, default=5)
  ap.add_argument("--mp-imitate-targets", type=int, default=1,
                  help="targets timed with movement-primitives' EM imitate (slow)")
  ap.add_argument("--tasks", nargs="*", default=["fit", "dist", "kl"],
                  help="workloads to run (fit, dist, kl)")
  a = ap.parse_args(argv)
  m, n_targets, n_kl = (100, 10, 10_000) if a.quick else (1000, 100, 100_000)
  rng = np.random.default_rng(0)
  dev = jax.devices()[0]
  print(f"backend {jax.default_backend()} device {dev} ({getattr(dev, 'device_kind', '')}), "
        f"jax {jax.__version__}, {os.cpu_count()} CPUs")
  res = {"backend": jax.default_backend(), "device": str(dev),
         "device_kind": getattr(dev, "device_kind", ""), "jax": jax.__version__,
         "python": platform.python_version(), "cpus": os.cpu_count(), "quick": a.quick,
         "rows": []}

  def row(task, impl, seconds, n, **kw):
    r = {"task": task, "impl": impl, "seconds": seconds, "n": n, **kw}
    res["rows"].append(r)
    print(f"  {task:5s} {impl:38s} {seconds * 1e3:10.2f} ms" +
          (f"  (scaled from {kw['extrapolated_from']})" if "extrapolated_from" in kw else ""),
          flush=True)

  # --- fit -------------------------------------------------------------------------------
  q, lengths = make_demos(rng, m)
  qj, lj = jnp.asarray(q), jnp.asarray(lengths)
  for method in ("masked", "resample"):
    f = jax.jit(lambda q, n, method=method: promp.fit_weights(q, n, method=method))
    t = time.perf_counter()
    f(qj, lj).block_until_ready()
    comp = time.perf_counter() - t
    row("fit", f"jaxpick fit_weights({method})", best_of(
        lambda: f(qj, lj).block_until_ready(), a.repeat), m, first_call_s=comp)
  row("fit", "numpy loop (inv normal eq.)", best_of(lambda: numpy_fit_loop(q, lengths), 2), m)
  try:
    import movement_primitives  # noqa: F401
    row("fit", "movement-primitives ProMP.weights loop",
        best_of(lambda: mp_fit_loop(q, lengths), 2), m)
    have_mp = True
    # Like for like (issue 14): jaxpick's exact masked fit with movement-primitives' basis
    # (the same normalised RBFs, centres linspace(0, 1, 8), h from overlap 0.7), same ridge.
    for method in ("masked", "resample"):
      f = jax.jit(lambda q, n, method=method: promp.fit_weights(q, n, method=method,
                                                                 width=MP_WIDTH))
      t = time.perf_counter()
      w_j = np.asarray(f(qj, lj).block_until_ready())
      comp = time.perf_counter() - t
      w_mp = mp_fit_loop(q[:50], lengths[:50]).reshape(50, 7, 8)
      err = float(np.abs(w_j[:50] - w_mp).max() / (1.0 + np.abs(w_mp).max()))
      row("fit", f"jaxpick fit_weights({method}), mp basis", best_of(
          lambda: f(qj, lj).block_until_ready(), a.repeat), m, first_call_s=comp,
          max_rel_weight_diff_vs_mp=err, like_for_like=True)
  except ImportError:
    print("  movement-primitives not installed: pip install --no-deps movement-primitives==0.9.1")
    have_mp = False

  if "dist" not in a.tasks and "kl" not in a.tasks:
    return _finish(res, a)
  # --- dist ------------------------------------------------------------------------------
  w = np.asarray(promp.fit_weights(qj[: n_targets * 10], lj[: n_targets * 10]))
  wg = jnp.asarray(w.reshape(n_targets, 10, 7, 8))
  fd = jax.jit(jax.vmap(lambda x: promp.fit_weight_distribution(x, shrinkage=0.0, jitter=0.0)))
  fs = jax.jit(jax.vmap(promp.fit_weight_distribution))
  for name, f in (("jaxpick vmap (sample cov)", fd), ("jaxpick vmap (shrinkage)", fs)):
    t = time.perf_counter()
    jax.block_until_ready(f(wg))
    comp = time.perf_counter() - t
    row("dist", name, best_of(lambda: jax.block_until_ready(f(wg)), a.repeat), n_targets,
        first_call_s=comp)
  wn = w.reshape(n_targets, 10, 56)
  row("dist", "numpy loop (mean, np.cov)", best_of(
      lambda: [(x.mean(0), np.cov(x.T)) for x in wn], a.repeat), n_targets)
  if have_mp and a.mp_imitate_targets > 0:
    from movement_primitives.promp import ProMP
    k = a.mp_imitate_targets
    def imitate():
      for g in range(k):
        idx = np.arange(g * 10, g * 10 + 10)
        nmin = int(lengths[idx].min())  # imitate needs equal lengths: crop to the shortest
        ts = np.tile(np.linspace(0, 1, nmin), (10, 1))
        ProMP(n_dims=7, n_weights_per_dim=8).imitate(ts, q[idx, :nmin].astype(np.float64))
    sec = best_of(imitate, 1)
    row("dist", "movement-primitives ProMP.imitate (EM)", sec * n_targets / k, n_targets,
        extrapolated_from=f"{k} target(s), {sec:.2f} s")

  # --- kl --------------------------------------------------------------------------------
  pool = 1000
  a_ = rng.normal(size=(pool, 56, 56)).astype(np.float32) / np.sqrt(56)
  covs = jnp.asarray(a_ @ np.swapaxes(a_, 1, 2) + 0.1 * np.eye(56, dtype=np.float32))
  means = jnp.asarray(rng.normal(size=(pool, 56)).astype(np.float32))
  ip = jnp.asarray(rng.integers(0, pool, n_kl))
  iq = jnp.asarray(rng.integers(0, pool, n_kl))
  chunk = min(n_kl, 10_000)

  # Chunks of 10k pairs from a host loop: a lax.map over chunks with batched Cholesky hung
  # on XLA:CPU (jaxlib 0.10.2) here, see docs/promp.md.
  @jax.jit
  def kl_chunk(means, covs, p, qq):
    return promp.gaussian_kl(means[p], covs[p], means[qq], covs[qq])

  def kl_all(means, covs, ip, iq):
    return jnp.concatenate([kl_chunk(means, covs, ip[s:s + chunk], iq[s:s + chunk])
                            for s in range(0, n_kl, chunk)])

  @jax.jit
  def pool_chol(covs):
    return jnp.linalg.cholesky(covs)

  @jax.jit
  def kl_chol_chunk(means, chol, p, qq):
    return promp.gaussian_kl_cholesky(means[p], chol[p], means[qq], chol[qq])

  def kl_chol_pool(means, covs, ip, iq):
    chol = pool_chol(covs)  # factor each pool member once
    return jnp.concatenate([kl_chol_chunk(means, chol, ip[s:s + chunk], iq[s:s + chunk])
                            for s in range(0, n_kl, chunk)])

  var = jnp.diagonal(covs, axis1=1, axis2=2)
  kl_diag = jax.jit(lambda m, v, ip, iq: promp.gaussian_kl_diag(m[ip], v[ip], m[iq], v[iq]))
  for name, f, args in (("jaxpick gaussian_kl", kl_all, (means, covs, ip, iq)),
                        ("jaxpick gaussian_kl_cholesky (pool)", kl_chol_pool,
                         (means, covs, ip, iq)),
                        ("jaxpick gaussian_kl_diag", kl_diag, (means, var, ip, iq))):
    t = time.perf_counter()
    jax.block_until_ready(f(*args))
    comp = time.perf_counter() - t
    row("kl", name, best_of(lambda: jax.block_until_ready(f(*args)), a.repeat), n_kl,
        first_call_s=comp)
  mn, cn, ipn, iqn = (np.asarray(x, np.float64) for x in (means, covs, ip, iq))
  ipn, iqn = ipn.astype(int), iqn.astype(int)
  sub = min(n_kl, 2000)
  def np_loop():
    out = np.empty(sub)
    for j in range(sub):
      p, qq = ipn[j], iqn[j]
      sqi = np.linalg.inv(cn[qq])
      dd = mn[qq] - mn[p]
      out[j] = 0.5 * (np.trace(sqi @ cn[p]) + dd @ sqi @ dd - 56
                      + np.linalg.slogdet(cn[qq])[1] - np.linalg.slogdet(cn[p])[1])
    return out
  sec = best_of(np_loop, 2)
  row("kl", "numpy loop (inv, slogdet, float64)", sec * n_kl / sub, n_kl,
      extrapolated_from=f"{sub} pairs, {sec:.3f} s")
  # Agreement check of the numbers being timed.
  ref = np_loop()
  got = np.asarray(kl_all(means, covs, ip, iq))[:sub]
  res["kl_max_err_vs_numpy64_rel_1p"] = float(np.max(np.abs(got - ref) / (1 + np.abs(ref))))

  _finish(res, a)


if __name__ == "__main__":
  main(sys.argv[1:])
