"""Reports of registered plans: the cluster ladder and the first-pick policy comparison.

The figures are computed by :mod:`jaxpick.experiments` (:func:`~jaxpick.experiments.
read_plan_lines` checks the run against its plan; :func:`~jaxpick.experiments.ladder_analysis`
and :func:`~jaxpick.experiments.first_pick_analysis` compute what the plan promises); this
module writes them: ``report.json``, a Markdown table and a forest plot.

- :func:`ladder_report`: ``ladder_report.json``, ``ladder_table.md``, ``ladder_forest.png``
  (paired yield differences against min-max with 95 % CIs, Pick-One and Pick-All);
- :func:`policies_report`: ``policies_report.json``, ``policies_table.md``,
  ``policies_forest.png`` (paired first-pick success differences).
"""

from __future__ import annotations

import json
import pathlib

import numpy as np

from jaxpick.reports import _plots


def _ci(c: dict, fmt: str = "{:+.2f}") -> str:
  return f"{fmt.format(c['mean'])} [{fmt.format(c['lo'])}, {fmt.format(c['hi'])}]"


def _p(p: float) -> str:
  return "<0.0001" if p < 1e-4 else f"{p:.4f}"


def _plants_line(pl: dict) -> str:
  s = (f"{pl['count']} of the plan's {pl['planned']} plants, seeds {pl['first']}..{pl['last']}"
       + (" (all)" if pl["complete"] else " (a prefix: the stopping rule)" if pl["prefix"]
          else f" (NOT a prefix: {len(pl['missing'])} missing below the last)"))
  return s


def format_ladder_table(rep: dict) -> str:
  """Markdown: the plan and plants, per run the means [95 % CI] of the plan's metrics and
  the paired differences against each baseline (yield with raw and Holm-adjusted p; ``*``:
  rejected by Holm at the family-wise level), and the ordering headroom."""
  ms = rep["metrics"]
  lines = [f"**{rep['plan']['title']}**", "",
           f"Plan `{rep['plan']['file']}`, SHA-256 `{rep['plan']['sha256']}` (registered "
           f"{rep['plan']['written']}), checked against the run's meta file.",
           f"{_plants_line(rep['plants'])}; per plant: mean [95 % t-interval].", "",
           "| run | " + " | ".join(ms) + " |", "|---|" + "---|" * len(ms)]
  for run, row in rep["runs"].items():
    lines.append(f"| {run} | " + " | ".join(_ci(row[m], "{:.2f}") for m in ms) + " |")
  for base, fam in rep["comparisons"].items():
    lines += ["", f"Paired differences against {base} (same mode; the oracles against "
              f"{base}/pick_one), run - {base}, 95 % t-intervals; yield: two-sided paired "
              f"t-test, Holm over the {fam['m']} yield comparisons at family-wise alpha "
              f"{fam['alpha']} (`*` rejected); damage and loss descriptive.", "",
              "| run | vs | " + " | ".join(f"{m} diff" for m in ms)
              + " | p | p (Holm) | Holm |", "|---|---|" + "---|" * (len(ms) + 3)]
    for run, r in fam["rows"].items():
      lines.append(f"| {run} | {r['vs']} | " + " | ".join(_ci(r[m]) for m in ms)
                   + f" | {_p(r['p'])} | {_p(r['p_holm'])} | "
                   + ("* reject" if r["reject"] else "keep") + " |")
    n_rej = sum(r["reject"] for r in fam["rows"].values())
    lines.append(f"\n{n_rej} of {fam['m']} yield comparisons against {base} rejected by Holm.")
  if "headroom" in rep:
    h, ref = rep["headroom"], rep["headroom"]["reach_physics"]
    lines += ["", f"Ordering headroom ({h['run']} - {h['baseline']}, yield per plant, reported "
              f"not tested): {_ci(h)} on {h['n']} plants here; the reach physics: "
              f"{_ci(ref)} on {ref['n']} plants ({ref['source']})."]
  return "\n".join(lines)


def plot_forest(rep: dict, path, *, baseline: str = "min_max") -> str:
  """The paired yield differences against ``baseline`` with 95 % CIs, one panel per mode
  (the oracles with Pick-One); filled: rejected by Holm."""
  plt = _plots.plt()
  rows = rep["comparisons"][baseline]["rows"]
  modes = [("pick_one", [r for r in rows if "/" not in r or r.endswith("/pick_one")]),
           ("pick_all", [r for r in rows if r.endswith("/pick_all")])]
  modes = [(m, rs) for m, rs in modes if rs]
  n_max = max(len(rs) for _, rs in modes)
  fig, axes = plt.subplots(1, len(modes), figsize=(6.5 * len(modes), 0.45 * n_max + 1.6),
                           squeeze=False)
  for ax, (mode, rs) in zip(axes[0], modes):
    for i, r in enumerate(rs):
      d = rows[r]["yield"]
      lo, hi = d["mean"] - d["lo"], d["hi"] - d["mean"]
      rej = rows[r]["reject"]
      ax.errorbar(d["mean"], i, xerr=np.nan_to_num([[lo], [hi]]), fmt="o",
                  mfc="tab:red" if rej else "white", color="tab:red" if rej else "tab:grey",
                  capsize=3)
    if mode == "pick_one" and "headroom" in rep:
      ref = rep["headroom"]["reach_physics"]
      ax.axvspan(ref["lo"], ref["hi"], color="tab:blue", alpha=0.12,
                 label=f"reach physics headroom {ref['mean']:+.2f} [{ref['lo']:.2f}, "
                       f"{ref['hi']:.2f}]")
      ax.legend(loc="lower right", fontsize=7)
    ax.axvline(0, color="k", lw=0.8)
    ax.set_yticks(range(len(rs)), [r.split("/")[0] for r in rs], fontsize=8)
    ax.set_ylim(n_max - 0.5, -0.5)   # one row height in both panels
    ax.set_xlabel(f"yield - {baseline}/{mode}, ripe berries per plant")
    ax.set_title(f"{mode}: paired difference, 95 % CI (red: Holm rejects)", fontsize=9)
  fig.suptitle(f"{rep['plan']['title']}: {rep['plants']['count']} plants", fontsize=9)
  return _plots.save(fig, path)


def ladder_report(lines_path, plan_file, out_dir, *, allow_gaps: bool = False,
                  plots: bool = True) -> dict:
  """Checks the run in ``lines_path`` against the plan at ``plan_file``
  (:func:`jaxpick.experiments.read_plan_lines`), computes the plan's figures
  (:func:`jaxpick.experiments.ladder_analysis`) and writes ``ladder_report.json``,
  ``ladder_table.md`` and ``ladder_forest.png`` into ``out_dir``.

  Returns:
    The report dict (with ``table`` and ``plots``).

  Raises:
    ValueError: lines that are not a run of this plan (see ``read_plan_lines``).
  """
  from jaxpick import experiments
  return _write_report("ladder", experiments.ladder_analysis, format_ladder_table, plot_forest,
                       lines_path, plan_file, out_dir, allow_gaps=allow_gaps, plots=plots)


def _write_report(name, analyse, table, plot, lines_path, plan_file, out_dir, *,
                  allow_gaps: bool, plots: bool) -> dict:
  """A registered plan's report: its lines read and checked
  (:func:`jaxpick.experiments.read_plan_lines`), ``analyse``-d, written as
  ``<name>_report.json``, ``<name>_table.md`` (``table``) and ``<name>_forest.png`` (``plot``)."""
  from jaxpick import experiments
  rep = analyse(experiments.read_plan_lines(lines_path, plan_file, allow_gaps=allow_gaps))
  rep["lines"] = str(lines_path)
  rep["table"] = table(rep)
  out = pathlib.Path(out_dir)
  out.mkdir(parents=True, exist_ok=True)
  rep["plots"] = [plot(rep, out / f"{name}_forest.png")] if plots else []
  (out / f"{name}_table.md").write_text(rep["table"] + "\n")
  (out / f"{name}_report.json").write_text(json.dumps(rep, indent=1))
  return rep


def format_policies_table(rep: dict) -> str:
  """Markdown: each first-pick policy's success rate and Pick-One yield, and the paired
  success differences of every pair with raw and Holm-adjusted p."""
  lines = [f"**{rep['plan']['title']}**", "",
           f"Plan `{rep['plan']['file']}`, SHA-256 `{rep['plan']['sha256']}` (registered "
           f"{rep['plan']['written']}), checked against the run's meta file.",
           f"{_plants_line(rep['plants'])}; {rep['plants_with_a_first_pick']} with a first "
           "pick; mean [95 % t-interval].", "",
           "| policy | first-pick success | Pick-One yield (descriptive) |", "|---|---|---|"]
  for run, row in rep["runs"].items():
    lines.append(f"| {run} | {_ci(row['success'], '{:.3f}')} | {_ci(row['yield'], '{:.2f}')} |")
  lines += ["", f"Paired success differences, two-sided paired t-tests, Holm over the "
            f"{rep['m']} pairs at family-wise alpha {rep['alpha']} (`*` rejected).", "",
            "| pair | success diff | same first berry | p | p (Holm) | Holm |",
            "|---|---|---|---|---|---|"]
  for name, r in rep["pairs"].items():
    lines.append(f"| {name} | {_ci(r['success'], '{:+.3f}')} | "
                 f"{100 * rep['same_first_pick'][name]:.0f} % | {_p(r['p'])} | "
                 f"{_p(r['p_holm'])} | " + ("* reject" if r["reject"] else "keep") + " |")
  return "\n".join(lines)


def plot_policies(rep: dict, path) -> str:
  """The paired first-pick success differences of every pair with 95 % CIs."""
  plt = _plots.plt()
  names = list(rep["pairs"])
  fig, ax = plt.subplots(figsize=(6.5, 0.45 * len(names) + 1.6))
  for i, n in enumerate(names):
    d, rej = rep["pairs"][n]["success"], rep["pairs"][n]["reject"]
    ax.errorbar(d["mean"], i, xerr=np.nan_to_num([[d["mean"] - d["lo"]], [d["hi"] - d["mean"]]]),
                fmt="o", mfc="tab:red" if rej else "white",
                color="tab:red" if rej else "tab:grey", capsize=3)
  ax.axvline(0, color="k", lw=0.8)
  ax.set_yticks(range(len(names)), [n.replace("/pick_one", "") for n in names], fontsize=8)
  ax.invert_yaxis()
  ax.set_xlabel("first-pick success difference (a - b), paired, 95 % CI (red: Holm rejects)")
  ax.set_title(f"the source's first-pick policies, cluster physics: "
               f"{rep['plants_with_a_first_pick']} plants", fontsize=9)
  return _plots.save(fig, path)


def policies_report(lines_path, plan_file, out_dir, *, allow_gaps: bool = False,
                    plots: bool = True) -> dict:
  """As :func:`ladder_report` for the first-pick policy comparison
  (:func:`jaxpick.experiments.first_pick_analysis`): ``policies_report.json``,
  ``policies_table.md``, ``policies_forest.png``."""
  from jaxpick import experiments
  return _write_report("policies", experiments.first_pick_analysis, format_policies_table,
                       plot_policies, lines_path, plan_file, out_dir, allow_gaps=allow_gaps,
                       plots=plots)


__all__ = ["ladder_report", "format_ladder_table", "plot_forest", "policies_report",
           "format_policies_table", "plot_policies"]
