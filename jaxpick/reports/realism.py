"""The realism table of the cluster physics (issue 24, ``docs/pipeline.md``).

Two halves:
- :func:`generator_statistics`: what the camera sees of generated plants (their generated
  pose, :func:`jaxpick.pipeline.observe` from the view pose of their ripe berries) against the
  real annotations: berries per scene, occlusion mix, spacing, unripe box sizes;
- :func:`plant_rates` (per plant) and :func:`benchmark_rates` (means): pick success, damage and loss
  rates from a benchmark folder's plant lines (``jaxpick-harvest --benchmark``), with 95 %
  t-intervals over plants.

Run ``python -m jaxpick.reports.realism [--plants 300] [--bench runs/bench_cluster]
[--run min_max/pick_one]``: prints the Markdown table.
"""

from __future__ import annotations

import argparse

import numpy as np

from jaxpick import pipeline, sim, stats


def _unripe_size_ratios(scenes) -> np.ndarray:
  out = []
  for s in scenes:
    sz = np.sqrt(s.boxes[:, 2] * s.boxes[:, 3])
    if s.ripe.any() and (~s.ripe).any():
      out.append(sz[~s.ripe] / np.median(sz[s.ripe]))
  return np.concatenate(out) if out else np.zeros(0)


def observed_scenes(config: sim.PlantConfig, seeds) -> list:
  """The camera's view of ``make_plant(seed, config)`` at its generated pose, per seed."""
  scenes = []
  for seed in seeds:
    p = sim.make_plant(int(seed), config)
    stems = np.stack([p.pivots, p.centres + np.array([0.0, 0.0, 1.0]) * p.radii[:, None]], 1)
    scene = sim.PlantScene(berries=p.centres, stems=stems,
                           leaves=np.stack([p.leaf_pivots, p.leaf_tips], 1), support=p.truss,
                           radii=p.radii)
    q = pipeline.view_configuration(scene.berries[p.ripe])
    scenes.append(pipeline.observe(scene, ripe=p.ripe, q_view=q).scene)
  return scenes


def generator_statistics(scenes) -> dict:
  """:func:`jaxpick.sim.scene_statistics` plus the unripe box-size quartiles (unripe box
  size over the scene's median ripe box size)."""
  st = sim.scene_statistics(scenes)
  r = _unripe_size_ratios(scenes)
  st["unripe_size_quartiles"] = (np.percentile(r, [25, 50, 75]).tolist() if len(r)
                                 else [float("nan")] * 3)
  return st


ATTEMPT_MODES = ("picked", "no feasible reach", "no grasp", "slipped before the calyx broke",
                 "detached, then slipped (dropped)", "held, not detached",
                 "not back at the view pose")
"""The outcomes an attempt of the cluster physics is counted under (:func:`plant_rates`)."""


def plant_rates(lines, run: str = "min_max/pick_one") -> dict:
  """Per-plant rates of one run over benchmark plant lines (those holding ``run``).

  Returns:
    ``{"plants" (seeds, in line order), "attempts" (total), "modes" (attempts by outcome,
    :data:`ATTEMPT_MODES`, from the cluster physics' flags), "success" ({plant: undamaged
    picks / attempts}, attempts without a feasible reach included; plants with no attempt
    left out), "picked" ({plant: picks / attempts}), "ripe_damage" ({plant: damaged ripe /
    ripe}), "loss" ({plant: lost berries / berries})}``.
  """
  lines = [ln for ln in lines if run in ln["runs"]]
  succ, picked, dmg, loss, n_att = {}, {}, {}, {}, 0
  modes = dict.fromkeys(ATTEMPT_MODES, 0)
  for ln in lines:
    p = int(ln["plant"])
    att = ln["picks"][run]
    n_att += len(att)
    for _, o in att:
      if o is None:
        modes["no feasible reach"] += 1
      elif o[0]:
        modes["picked"] += 1
      elif len(o) > 7:   # the cluster physics' grasped, detached, slipped, returned
        g, det, sl, ret = o[7:11]
        modes["no grasp" if not g else
              ("detached, then slipped (dropped)" if det else "slipped before the calyx broke")
              if sl else "held, not detached" if not det else "not back at the view pose"] += 1
    if att:
      ok = [a[1] is not None and a[1][0] == 1 and a[1][1] == 0 for a in att]
      pk = [a[1] is not None and a[1][0] == 1 for a in att]
      succ[p] = float(np.mean(ok))
      picked[p] = float(np.mean(pk))
    m = ln["runs"][run]
    dmg[p] = m["ripe_damaged"] / max(m["ripe"], 1)
    loss[p] = m["lost"] / max(m["ripe"] + m["unripe"], 1)
  return {"plants": [int(ln["plant"]) for ln in lines], "attempts": n_att, "modes": modes,
          "success": succ, "picked": picked, "ripe_damage": dmg, "loss": loss}


def benchmark_rates(out_dir, run: str = "min_max/pick_one") -> dict:
  """Per-plant rates of one benchmark run, means and 95 % t-intervals over plants.

  Returns:
    ``{"plants", "attempts", "modes" (attempts by outcome, from the cluster physics' flags),
    "success" (undamaged picks / attempts, attempts without a
    feasible reach included), "picked" (picks / attempts), "ripe_damage" (damaged ripe /
    ripe), "loss" (lost berries / berries)}``; each rate a :func:`jaxpick.stats.mean_ci`
    of :func:`plant_rates`.
  """
  from jaxpick.reports.benchmark import load_plants
  r = plant_rates(load_plants(out_dir), run)
  return {"plants": len(r["plants"]), "attempts": r["attempts"], "modes": r["modes"],
          **{k: stats.mean_ci(list(r[k].values()))
             for k in ("success", "picked", "ripe_damage", "loss")}}


def _fmt(v, k=3):
  return " / ".join(f"{x:.{k}f}" for x in v)


def _ci(d):
  return f"{d['mean']:.3f} [{d['lo']:.3f}, {d['hi']:.3f}]"


def realism_table(real: dict, generated: dict, before: dict, rates: dict | None,
                  n_plants: int) -> str:
  """The Markdown table of ``docs/pipeline.md``."""
  rows = [("scenes / plants", f"{real['scenes']}", f"{generated['scenes']}",
           f"{before['scenes']}"),
          ("ripe per scene, mean", f"{real['ripe_mean']:.2f}", f"{generated['ripe_mean']:.2f}",
           f"{before['ripe_mean']:.2f}"),
          ("unripe per scene, mean", f"{real['unripe_mean']:.2f}",
           f"{generated['unripe_mean']:.2f}", f"{before['unripe_mean']:.2f}"),
          ("occlusion of ripe: occluded / occluding / both / neither",
           _fmt(real["occlusion_fraction"]), _fmt(generated["occlusion_fraction"]),
           _fmt(before["occlusion_fraction"])),
          ("nearest-neighbour spacing / ripe box, quartiles", _fmt(real["spacing_quartiles"], 2),
           _fmt(generated["spacing_quartiles"], 2), _fmt(before["spacing_quartiles"], 2)),
          ("unripe box / median ripe box, quartiles", _fmt(real["unripe_size_quartiles"], 2),
           _fmt(generated["unripe_size_quartiles"], 2),
           _fmt(before["unripe_size_quartiles"], 2))]
  out = ["| statistic | real annotations (train + val) | `CLUSTER_PLANTS` | `PlantConfig()` "
         "(reach benchmark) |", "|---|---|---|---|"]
  out += [f"| {a} | {b} | {c} | {d} |" for a, b, c, d in rows]
  if rates is not None:
    out += ["", "| pick outcome (min-max, Pick-One) | cluster physics "
            f"({rates['plants']} plants, {rates['attempts']} attempts; mean [95 % CI] over "
            "plants) | published field figure |", "|---|---|---|",
            f"| success: undamaged picks / attempts | {_ci(rates['success'])} | 62.4 % "
            "whole-process success in clusters, with active obstacle separation (push and "
            "drag-push), 'Murano' (Xiong, Ge, From 2021, Comput. Electron. Agric. 191:106508) |",
            f"| picked / attempts (damaged or not) | {_ci(rates['picked'])} | |",
            f"| ripe berries damaged / ripe | {_ci(rates['ripe_damage'])} | (no cited figure) |",
            f"| berries lost / berries | {_ci(rates['loss'])} | (no cited figure) |",
            "| attempts by outcome | " + ", ".join(f"{k} {v}" for k, v in rates["modes"].items())
            + " | |"]
  del n_plants
  return "\n".join(out)


def main(argv=None) -> int:
  ap = argparse.ArgumentParser(prog="python -m jaxpick.reports.realism",
                               description=__doc__.split("\n\n")[0])
  ap.add_argument("--plants", type=int, default=300, help="generated plants (seeds 0..N-1)")
  ap.add_argument("--bench", help="a cluster-physics benchmark folder (plant lines)")
  ap.add_argument("--run", default="min_max/pick_one", help="the run whose rates are shown")
  a = ap.parse_args(argv)
  from jaxpick.data import load_real
  real = generator_statistics(load_real("train") + load_real("val"))
  gen = generator_statistics(observed_scenes(sim.CLUSTER_PLANTS, range(a.plants)))
  old = generator_statistics(observed_scenes(sim.PlantConfig(), range(a.plants)))
  rates = benchmark_rates(a.bench, a.run) if a.bench else None
  print(realism_table(real, gen, old, rates, a.plants))
  return 0


if __name__ == "__main__":
  raise SystemExit(main())
