"""The cluster physics' parameter study (``benchmarks/cluster_sensitivity.py``): per variant
of :class:`jaxpick.sim.ClusterParams` the pick rates of one run, and their paired differences
against the default variant.

- :func:`sensitivity_analysis`: per variant the mean and 95 % t-interval over plants of the
  realism table's success (undamaged picks / attempts, :func:`jaxpick.reports.realism.
  plant_rates`), yield, ripe damaged and lost per plant, the attempts by outcome, and the paired
  difference of each against the baseline variant (:func:`jaxpick.stats.paired_difference`),
  on the plants every variant has (common random numbers: same plants, same keys);
- :func:`format_table` (Markdown), :func:`plot_sensitivity` (success and its paired
  difference against each constant's value, 95 % CIs), :func:`sensitivity_report` (reads
  ``<out>/<variant>/plants.jsonl``, writes ``sensitivity.json``, ``sensitivity_table.md``, the
  PNG).
"""

from __future__ import annotations

import json
import pathlib

import numpy as np

from jaxpick import stats
from jaxpick.reports import _plots
from jaxpick.reports.realism import plant_rates

METRICS = ("success", "yield", "ripe_damaged", "lost")
"""Per-plant metrics of the study: success (undamaged picks / attempts, over the plants with
an attempt), yield (ripe berries picked undamaged), ripe damaged, lost (berries per plant)."""


def _per_plant(lines, run: str) -> dict:
  r = plant_rates(lines, run)
  out = {"success": r["success"], "modes": r["modes"], "attempts": r["attempts"]}
  for m in ("yield", "ripe_damaged", "lost"):
    out[m] = {int(ln["plant"]): float(ln["runs"][run][m]) for ln in lines if run in ln["runs"]}
  return out


def sensitivity_analysis(lines: dict, variants: dict, *, baseline: str = "default",
                         run: str = "min_max/pick_one") -> dict:
  """Per-variant rates and paired differences against ``baseline``.

  Args:
    lines: ``{variant: plant lines}`` (:func:`jaxpick.experiments.read_plants`).
    variants: ``{variant: (constant or None, value or None)}``, the baseline's ``(None,
      None)``; the order is the table's.
    baseline, run: the reference variant; the run of the plant lines.

  Returns:
    ``{"run", "baseline", "plants": {"count", "first", "last", "seeds"}, "variants": {name:
    {"constant", "value", "attempts", "modes", metric: mean_ci, "diff": {metric:
    paired_difference}}}}``, over the plants every variant has (success: over those with an
    attempt in both variants of a pair).

  Raises:
    ValueError: a variant without lines, or no plant common to all.
  """
  missing = [v for v in variants if not lines.get(v)]
  if missing or baseline not in variants:
    raise ValueError(f"sensitivity_analysis: no plant lines for {missing or [baseline]}")
  common = set.intersection(*({int(ln["plant"]) for ln in lines[v] if run in ln["runs"]}
                              for v in variants))
  if not common:
    raise ValueError("sensitivity_analysis: no plant is in every variant")
  seeds = sorted(common)
  per = {v: _per_plant([ln for ln in lines[v] if int(ln["plant"]) in common], run)
         for v in variants}
  out = {"run": run, "baseline": baseline,
         "plants": {"count": len(seeds), "first": seeds[0], "last": seeds[-1], "seeds": seeds},
         "variants": {}}
  for v, (constant, value) in variants.items():
    row = {"constant": constant, "value": value, "attempts": per[v]["attempts"],
           "modes": per[v]["modes"], "diff": {}}
    for m in METRICS:
      row[m] = stats.mean_ci([per[v][m][p] for p in seeds if p in per[v][m]])
      both = [p for p in seeds if p in per[v][m] and p in per[baseline][m]]
      if v != baseline:
        row["diff"][m] = {**stats.paired_difference([per[v][m][p] for p in both],
                                                     [per[baseline][m][p] for p in both]),
                          "plants": len(both)}
    out["variants"][v] = row
  return out


def _ci(c: dict, fmt: str = "{:.2f}") -> str:
  return f"{fmt.format(c['mean'])} [{fmt.format(c['lo'])}, {fmt.format(c['hi'])}]"


_SHORT = {"picked": "picked", "no feasible reach": "no reach", "no grasp": "no grasp",
          "slipped before the calyx broke": "slip before detach",
          "detached, then slipped (dropped)": "dropped", "held, not detached": "not detached",
          "not back at the view pose": "not returned"}


def format_table(rep: dict) -> str:
  """Markdown: per variant the means [95 % CI] and the paired differences against the
  baseline, then the attempts by outcome."""
  b = rep["baseline"]
  pl = rep["plants"]
  head = (f"{pl['count']} plants (seeds {pl['first']}..{pl['last']}), `{rep['run']}`; mean "
          f"[95 % CI] over plants; Δ: paired difference against `{b}` (same plants, same keys)")
  out = [head, "",
         "| variant | success: undamaged picks / attempts | Δ success | yield / plant | Δ yield "
         "| ripe damaged / plant | Δ ripe damaged | lost / plant | Δ lost |",
         "|---|---|---|---|---|---|---|---|---|"]
  for v, r in rep["variants"].items():
    cells = [f"`{v}`"]
    for m, f, fd in (("success", "{:.3f}", "{:+.3f}"), ("yield", "{:.2f}", "{:+.2f}"),
                     ("ripe_damaged", "{:.2f}", "{:+.2f}"), ("lost", "{:.2f}", "{:+.2f}")):
      cells.append(_ci(r[m], f))
      d = r["diff"].get(m)
      cells.append("" if d is None else _ci(d, fd) + (" *" if d["significant"] else ""))
    out.append("| " + " | ".join(cells) + " |")
  out += ["", "\\* the 95 % interval of the paired difference excludes 0 (no correction for "
          "the 10 comparisons per metric).", "",
          "| variant | attempts | " + " | ".join(_SHORT.values()) + " |",
          "|---|---|" + "---|" * len(_SHORT)]
  for v, r in rep["variants"].items():
    out.append(f"| `{v}` | {r['attempts']} | "
               + " | ".join(str(r["modes"][k]) for k in _SHORT) + " |")
  return "\n".join(out)


def plot_sensitivity(rep: dict, path, *, defaults: dict) -> str:
  """Top row: success against each constant's value (95 % CIs, the default filled); bottom
  row: the paired difference against the default with its 95 % CI."""
  plt = _plots.plt()
  rows = rep["variants"]
  base = rows[rep["baseline"]]
  constants = list(defaults)
  fig, axes = plt.subplots(2, len(constants), figsize=(2.6 * len(constants), 5.0),
                           sharey="row", squeeze=False)
  for j, c in enumerate(constants):
    pts = sorted([(r["value"], r) for r in rows.values() if r["constant"] == c]
                 + [(float(defaults[c]), base)], key=lambda t: t[0])
    xs = [x for x, _ in pts]
    for i, key in enumerate(("level", "diff")):
      ax = axes[i, j]
      ys, lo, hi = [], [], []
      for x, r in pts:
        d = r["success"] if key == "level" else (r["diff"]["success"] if r is not base else
                                                  {"mean": 0.0, "lo": 0.0, "hi": 0.0})
        ys.append(d["mean"])
        lo.append(d["mean"] - d["lo"])
        hi.append(d["hi"] - d["mean"])
      ax.plot(xs, ys, "-", color="tab:grey", lw=0.8)
      ax.errorbar(xs, ys, yerr=np.nan_to_num([lo, hi]), fmt="none", ecolor="tab:blue",
                  capsize=3)
      for x, y, (_, r) in zip(xs, ys, pts):
        ax.plot(x, y, "o", color="tab:blue", mfc="tab:blue" if r is base else "white")
      if key == "diff":
        ax.axhline(0, color="k", lw=0.8)
        ax.set_xlabel(c.replace("_", " "), fontsize=8)
      ax.set_xticks(xs, [f"{x:g}" for x in xs], fontsize=7)
      ax.tick_params(axis="y", labelsize=7)
  axes[0, 0].set_ylabel("success (undamaged picks / attempts)", fontsize=8)
  axes[1, 0].set_ylabel("paired Δ success vs default", fontsize=8)
  pl = rep["plants"]
  fig.suptitle(f"Cluster physics, min-max Pick-One: one constant at a time, {pl['count']} "
               f"plants ({pl['first']}..{pl['last']}), 95 % CIs; filled: the default",
               fontsize=9)
  return _plots.save(fig, path)


def sensitivity_report(out_dir, variants: dict, *, baseline: str = "default",
                       run: str = "min_max/pick_one", results_dir=None, png=None,
                       defaults: dict | None = None) -> dict:
  """Reads ``<out_dir>/<variant>/plants.jsonl`` for every variant and writes
  ``sensitivity.json`` and ``sensitivity_table.md`` into ``results_dir`` (default
  ``out_dir``), and the plot to ``png`` (needs ``defaults``: ``{constant: default value}``).

  Returns:
    The :func:`sensitivity_analysis` dict.
  """
  from jaxpick.experiments import read_plants
  out_dir = pathlib.Path(out_dir)
  lines = {v: read_plants(out_dir / v / "plants.jsonl")
           if (out_dir / v / "plants.jsonl").is_file() else [] for v in variants}
  rep = sensitivity_analysis(lines, variants, baseline=baseline, run=run)
  res = pathlib.Path(results_dir or out_dir)
  res.mkdir(parents=True, exist_ok=True)
  (res / "sensitivity.json").write_text(json.dumps(rep, indent=1) + "\n")
  (res / "sensitivity_table.md").write_text(format_table(rep) + "\n")
  if png is not None and defaults is not None:
    plot_sensitivity(rep, png, defaults=defaults)
  return rep
