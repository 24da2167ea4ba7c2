"""Benchmark: heuristic schedulers (batched JAX vs per-scene vs NumPy), synthetic scenes, loader.

  python benchmarks/bench_schedule.py [--quick] [--out results.json]

Runs unchanged on CPU and GPU. Speeds are reported as ratios against a peer measured in the
same process: the batched ``jit(vmap(...))`` heuristics against a plain float64 NumPy loop
(the way the source computes them) and against jaxpick's own per-scene functions.
"""

from __future__ import annotations

import argparse
import io
import json
import math
import platform
import time

import jax
import numpy as np

from _timing import best_of


def _best(fn, repeat: int) -> float:
  """Best wall time of ``fn()`` over ``repeat`` runs (after one warm-up call)."""
  return best_of(fn, repeat, warmup=True)


def numpy_min_max(scene) -> np.ndarray:
  """Peer: min-max in float64 NumPy, one scene (vectorised over pairs, no JAX)."""
  b = scene.boxes
  c = b[:, :2] + b[:, 2:] / 2
  d = np.abs(c[None] - c[:, None])
  hyp = np.hypot(d[..., 0], d[..., 1])
  with np.errstate(invalid="ignore", divide="ignore"):
    cos = np.where(hyp > 0, d[..., 0] / hyp, 0)
    sin = np.where(hyp > 0, d[..., 1] / hyp, 1)
  dist = hyp - (b[:, None, 2] + b[None, :, 2]) / 2 / np.where(cos > 0.5, cos, sin)
  np.fill_diagonal(dist, np.inf)
  md = dist.min(1)
  group = np.array([3, 1, 2, 0, 0])[scene.occlusion]
  r = np.flatnonzero(scene.ripe)
  x, y, w, h = b[r].T
  return r[np.lexsort((r, y, x, -(w * h), -(y + h), -md[r], group[r]))]


def main(argv=None) -> dict:
  p = argparse.ArgumentParser(description=__doc__)
  p.add_argument("--quick", action="store_true", help="small sizes, few repeats")
  p.add_argument("--out", default=None, help="write the results as JSON here")
  args = p.parse_args(argv)

  from jaxpick.data import pad_scenes, synthetic
  from jaxpick.data.real import real_data_paths
  from jaxpick.data.coco import load_coco
  from jaxpick.schedule import easiness_ranks, min_max_order, min_max_ranks

  dev = jax.devices()[0]
  info = {"backend": jax.default_backend(), "device": str(dev.device_kind),
          "jax": jax.__version__, "python": platform.python_version(),
          "quick": bool(args.quick)}
  print(f"backend {info['backend']}, device {info['device']}, jax {info['jax']}")
  repeat = 2 if args.quick else 5
  n_scenes = 256 if args.quick else 4096
  results = []

  scenes = [s for s in synthetic.generate_scenes(n_scenes, seed=0) if s.n <= 32]
  pad = pad_scenes(scenes, 32)

  both = jax.jit(jax.vmap(lambda b, r, o, m, d: (min_max_ranks(b, r, o, m),
                                                 easiness_ranks(b, r, o, m, diag=d))))
  dev_args = [jax.device_put(a) for a in (pad.boxes, pad.ripe, pad.occlusion, pad.mask, pad.diag)]
  t0 = time.perf_counter()
  jax.block_until_ready(both(*dev_args))
  compile_s = time.perf_counter() - t0
  t_batched = _best(lambda: jax.block_until_ready(both(*dev_args)), repeat)
  mm_only = jax.jit(jax.vmap(min_max_ranks))
  jax.block_until_ready(mm_only(*dev_args[:4]))
  t_batched_mm = _best(lambda: jax.block_until_ready(mm_only(*dev_args[:4])), repeat)
  sub = scenes[: min(len(scenes), 256)]
  t_numpy = _best(lambda: [numpy_min_max(s) for s in sub], repeat) * len(scenes) / len(sub)
  sub2 = scenes[: min(len(scenes), 128)]
  t_plain = _best(lambda: [min_max_order(s) for s in sub2], repeat) * len(scenes) / len(sub2)
  # Agreement check (the benchmark is meaningless if the peers disagree).
  mm = np.asarray(mm_only(*dev_args[:4]))
  agree = np.mean([np.array_equal(np.argsort(np.where(mm[k, :s.n] > 0, mm[k, :s.n], 99))[:s.n_ripe],
                                  numpy_min_max(s)) for k, s in enumerate(sub)])
  n = len(scenes)
  results += [
      {"name": "min-max, batched jit(vmap) (padded to 32)", "scenes_per_s": n / t_batched_mm,
       "ratio_vs_numpy": t_numpy / t_batched_mm},
      {"name": "min-max + easiness, batched jit(vmap)", "scenes_per_s": n / t_batched,
       "ratio_vs_numpy": t_numpy / t_batched},
      {"name": "min-max, per-scene min_max_order loop", "scenes_per_s": n / t_plain,
       "ratio_vs_numpy": t_numpy / t_plain},
      {"name": "min-max, float64 NumPy loop (peer)", "scenes_per_s": n / t_numpy,
       "ratio_vs_numpy": 1.0},
  ]
  info["batched_compile_s"] = compile_s
  info["batched_vs_numpy_order_agreement"] = float(agree)
  info["n_scenes"] = n

  # Synthetic scenes: annotations only vs rendered + PNG-encoded.
  n_syn = 200 if args.quick else 2000
  t_ann = _best(lambda: synthetic.generate_scenes(n_syn, seed=1), 1 if args.quick else 2)
  n_img = 10 if args.quick else 60

  def render_png():
    from PIL import Image
    for i in range(n_img):
      _, lay = synthetic.generate_layout(2, i)
      Image.fromarray(synthetic.render_layout(lay)).save(io.BytesIO(), format="png",
                                                        compress_level=1)

  t_img = _best(render_png, 1)
  results += [
      {"name": "synthetic scenes, annotations only", "scenes_per_min": 60 * n_syn / t_ann,
       "ratio_vs_rendered": (n_syn / t_ann) / (n_img / t_img)},
      {"name": "synthetic scenes, rendered + PNG (in memory)", "scenes_per_min": 60 * n_img / t_img,
       "ratio_vs_rendered": 1.0},
  ]

  paths = real_data_paths("train", required=False)
  if paths is not None:
    t_load = _best(lambda: load_coco(*paths), 1 if args.quick else 3)
    results.append({"name": "load_coco(instances_train.json, unripe.json), 750 scenes",
                    "seconds": t_load})

  print(f"\n{'benchmark':<50}{'rate':>16}{'ratio':>10}")
  for r in results:
    if "scenes_per_s" in r:
      print(f"{r['name']:<50}{r['scenes_per_s']:>12.0f}/s {r['ratio_vs_numpy']:>9.2f}x")
    elif "scenes_per_min" in r:
      print(f"{r['name']:<50}{r['scenes_per_min']:>10.0f}/min {r['ratio_vs_rendered']:>9.1f}x")
    else:
      print(f"{r['name']:<50}{r['seconds']:>14.3f} s")
  print(f"(ratios: against the float64 NumPy loop, or against rendering; batched compile "
        f"{compile_s:.2f} s; batched/NumPy order agreement {agree:.3f}; {n} scenes)")
  out = {"info": info, "results": results}
  if args.out:
    with open(args.out, "w", encoding="utf-8") as f:
      json.dump(out, f, indent=1)
  return out


if __name__ == "__main__":
  main()
