"""Reports of the outcome-trained scheduler (issue 17): the benchmark table and the test of
the acceptance criterion, the label data set's statistics, and a plot.

Core functions return data (:func:`jaxpick.pipeline.merge_plant_runs`,
:func:`jaxpick.pipeline.summarize`, :func:`jaxpick.train.label_metrics`); this module turns
them into JSON, Markdown and PNG.
"""

from __future__ import annotations

import json
import pathlib
from collections.abc import Sequence

import numpy as np


def gap_test(per_plant: dict, run: str = "outcome/pick_one", base: str = "min_max/pick_one",
             oracle: str = "oracle") -> dict:
  """The acceptance test: does ``run`` close at least half of the yield gap between ``base``
  and ``oracle``? Over the plants all three share:

  - ``gain``: mean and 95 % t-CI of ``run - base`` (paired);
  - ``gap``: the same of ``oracle - base``;
  - ``excess``: of ``(run - base) - (oracle - base) / 2`` per plant; the criterion holds when
    its CI lies above 0 (``passes``), i.e. the gain exceeds half the gap with 95 % confidence;
  - ``fraction_closed``: gain / gap (point estimates); ``passes_point``: the mean gain is at
    least half the mean gap and the mean ripe damage is not higher;
  - ``ripe_damage_diff``: paired ``run - base`` of ripe berries damaged (must be <= 0).
  """
  from jaxpick.pipeline import mean_ci
  plants = sorted(set(per_plant[run]) & set(per_plant[base]) & set(per_plant[oracle]))
  y = lambda r: np.array([per_plant[r][p]["yield"] for p in plants], np.float64)  # noqa: E731
  d = lambda r: np.array([per_plant[r][p]["ripe_damaged"] for p in plants], np.float64)  # noqa
  gain, gap = y(run) - y(base), y(oracle) - y(base)
  out = {"plants": len(plants), "gain": mean_ci(gain), "gap": mean_ci(gap),
         "excess": mean_ci(gain - gap / 2), "ripe_damage_diff": mean_ci(d(run) - d(base))}
  out["fraction_closed"] = (out["gain"]["mean"] / out["gap"]["mean"]
                            if out["gap"]["mean"] else float("nan"))
  # Percentile bootstrap over plants (paired resampling, fixed seed) of the ratio of means.
  rng = np.random.default_rng(0)
  idx = rng.integers(0, len(plants), (10_000, len(plants)))
  num, den = gain[idx].mean(1), gap[idx].mean(1)
  ratio = np.where(den > 0, num / np.where(den > 0, den, 1.0), np.nan)
  out["fraction_closed_ci"] = np.nanpercentile(ratio, [2.5, 97.5]).tolist()
  no_worse = out["ripe_damage_diff"]["mean"] <= 0
  out["passes"] = bool(out["excess"]["lo"] > 0 and no_worse)
  out["passes_point"] = bool(out["gain"]["mean"] >= out["gap"]["mean"] / 2 and no_worse)
  return out


def format_table(summary: dict, test: dict | None) -> str:
  """Markdown: per run yield, ripe damaged, unripe damaged, lost (mean [95 % CI] per plant),
  and the paired yield difference against min-max Pick-One."""
  def ci(c):
    return f"{c['mean']:.2f} [{c['lo']:.2f}, {c['hi']:.2f}]"
  lines = ["| run | yield | ripe damaged | unripe damaged | lost | yield - min-max |",
           "|---|---|---|---|---|---|"]
  for run in sorted(summary, key=lambda r: (r == "oracle", r)):
    row = summary[run]
    diff = row.get("diff_vs_min_max", {}).get("yield")
    lines.append(f"| {run} | {ci(row['yield'])} | {ci(row['ripe_damaged'])} | "
                 f"{ci(row['unripe_damaged'])} | {ci(row['lost'])} | "
                 f"{ci(diff) + (' *' if diff['significant'] else '') if diff else 'baseline'} |")
  if test is not None:
    lines += ["", f"{test['plants']} plants. Gain of the outcome scheduler over min-max: "
              f"{ci(test['gain'])}; oracle gap {ci(test['gap'])}; fraction closed "
              f"{test['fraction_closed']:.2f} [{test['fraction_closed_ci'][0]:.2f}, "
              f"{test['fraction_closed_ci'][1]:.2f}] (bootstrap); gain - gap/2: {ci(test['excess'])}; ripe damage "
              f"vs min-max {ci(test['ripe_damage_diff'])}. Mean gain >= half the mean gap, damage "
              f"not higher: {'yes' if test['passes_point'] else 'no'}; with 95 % confidence "
              f"(gain - gap/2 CI above 0): {'yes' if test['passes'] else 'no'}."]
  return "\n".join(lines)


def outcome_benchmark_report(dirs: Sequence, out_dir) -> dict:
  """Merges the plant lines of ``dirs``, summarises (:func:`jaxpick.pipeline.summarize`,
  paired against min-max in the same mode), runs :func:`gap_test` when the outcome,
  min-max and oracle runs are all there, and writes ``outcome_report.json`` and
  ``outcome_table.md`` into ``out_dir``."""
  from jaxpick.pipeline import merge_plant_runs, summarize
  per = merge_plant_runs(*dirs)
  if not per:
    raise ValueError(f"outcome_benchmark_report: no plant lines in {list(map(str, dirs))}")
  summary = summarize(per)
  test = (gap_test(per) if {"outcome/pick_one", "min_max/pick_one", "oracle"} <= set(per)
          else None)
  rep = {"runs": sorted(per), "plants": {r: len(v) for r, v in per.items()},
         "summary": summary, "gap_test": test}
  rep["table"] = format_table(summary, test)
  out = pathlib.Path(out_dir)
  out.mkdir(parents=True, exist_ok=True)
  (out / "outcome_report.json").write_text(json.dumps(rep, indent=1))
  (out / "outcome_table.md").write_text(rep["table"] + "\n")
  return rep


def dataset_statistics(records: Sequence[dict]) -> dict:
  """Counts of an outcome data set (:func:`jaxpick.pipeline.load_outcomes`): plants, steps,
  steps with a choice (>= 2 candidates), labels, roll-outs, physics steps, mean clean
  probability, and how often the candidates of one step disagree on being clean."""
  steps = [s for r in records for s in r["steps"]]
  cands = [c for s in steps for c in s["candidates"]]
  multi = [s for s in steps if len(s["candidates"]) >= 2]
  mixed = [s for s in multi if len({round(c["clean"], 6) for c in s["candidates"]}) > 1]
  return {"plants": len(records), "steps": len(steps), "choice_steps": len(multi),
          "choice_steps_with_differing_clean": len(mixed), "labels": len(cands),
          "rollouts": int(sum(r["rollouts"] for r in records)),
          "physics_steps": int(sum(r["physics_steps"] for r in records)),
          "wall_seconds_summed": float(sum(r["wall_seconds"] for r in records)),
          "mean_clean": float(np.mean([c["clean"] for c in cands])) if cands else float("nan"),
          "mean_ripe_harmed": float(np.mean([c["ripe_harmed"] for c in cands])) if cands
          else float("nan"),
          "greedy_steps": sum(s["chosen_by"] == "greedy" for s in steps)}


def plot_label_values(metrics: dict, path) -> str:
  """Bar chart of the validation label value per step of each chooser (model, min-max,
  random, best candidate), mean +- SE (``label_metrics``'s ``value_*``)."""
  import matplotlib
  matplotlib.use("Agg")
  import matplotlib.pyplot as plt
  names = ["random", "min_max", "model", "best"]
  m = [metrics[f"value_{n}"][0] for n in names]
  se = [metrics[f"value_{n}"][1] for n in names]
  fig, ax = plt.subplots(figsize=(5, 3))
  ax.bar(names, m, yerr=se, color=["0.6", "tab:blue", "tab:red", "tab:purple"], capsize=4)
  ax.set_ylabel("label value of the choice")
  ax.set_title(f"validation plants, {metrics['steps']} steps with a choice (mean +- SE)",
               fontsize=8)
  fig.tight_layout()
  fig.savefig(path, dpi=120)
  plt.close(fig)
  return str(path)
