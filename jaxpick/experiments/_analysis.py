"""The analysis a registered plan promises, computed from its run's plant lines.

A plan (:func:`jaxpick.experiments.write_plan`) fixes the plants, the runs, the metrics, the
comparisons and the correction before any test plant is harvested; its run
(:func:`jaxpick.experiments.run_plants` with ``plan=``) records the plan's digest in the output's
``.meta.json``. This module reads those lines back and computes what the plan says, and
nothing else (the reports layer, :mod:`jaxpick.reports.ladder`, formats and draws it):

- :func:`read_plan_lines`: the plant lines of a plan's run, refused unless the plan's hash
  holds, the plan is older than the output, the meta file records this plan's digest, the
  job's runs are the plan's, every line is a plan plant holding every run, and the plants
  form a prefix of the plan's seeds (the stopping rule: plants are submitted in seed order);
- :func:`comparison_family`: the paired comparisons of one baseline (every other run of a mode
  against the baseline of that mode; runs without a mode against its Pick-One run);
- :func:`ladder_analysis`: the ladder's figures (``benchmarks/plans/cluster_ladder.json``):
  per-run means with t-intervals, paired differences against each baseline, two-sided paired
  t-tests of yield with Holm's step-down over each baseline's family, the ordering headroom;
- :func:`first_pick_analysis`: the source's first-pick policy comparison
  (``benchmarks/plans/cluster_policies.json``): the success rate of each policy's first pick,
  paired differences of every pair, Holm over the pairs.
"""

from __future__ import annotations

import dataclasses
import itertools
import json
import pathlib

import numpy as np

from jaxpick.stats import holm, mean_ci, paired_difference, paired_t_test

REACH_HEADROOM = {"mean": 0.16, "lo": 0.10, "hi": 0.23, "n": 300,
                  "source": "docs/log/outcomes-rounds.md 7.2 (reach physics, plants 0..299)"}
"""The ordering headroom under the reach physics: expected-outcome oracle minus min-max
(Pick-One), yield per plant, mean and 95 % t-interval over 300 plants; what the ladder on
the cluster physics reports its own headroom beside."""

FAMILY_ALPHA = 0.05
"""The family-wise level of the plans' Holm corrections."""


@dataclasses.dataclass(frozen=True)
class PlanLines:
  """The plant lines of a registered plan's run, checked (:func:`read_plan_lines`).

  Attributes:
    plan: the plan (the ``"plan"`` of the file); digest: its SHA-256; written: when.
    path: the plant-lines file; plan_file: the plan file.
    plants: the plant seeds analysed, sorted (a prefix of the plan's seeds unless gaps were
      allowed).
    lines: the plant lines, in ``plants`` order.
    per_plant: ``{run: {plant: metrics}}`` over ``plants``.
    missing: plan seeds below the last plant analysed that have no line (empty for a prefix).
  """
  plan: dict
  digest: str
  written: str
  path: pathlib.Path
  plan_file: pathlib.Path
  plants: list
  lines: list
  per_plant: dict
  missing: list

  def plants_used(self) -> dict:
    """What the report states of the plants: first, last, count, planned, complete, prefix,
    missing."""
    p = self.plan["plants"]
    return {"first": self.plants[0], "last": self.plants[-1], "count": len(self.plants),
            "planned": int(p["count"]), "complete": len(self.plants) == int(p["count"]),
            "prefix": not self.missing, "missing": list(self.missing)}


def read_plan_lines(path, plan_file, *, allow_gaps: bool = False) -> PlanLines:
  """The plant lines in ``path`` of the run of the plan at ``plan_file``, checked.

  Args:
    path: the JSON-lines file :func:`jaxpick.experiments.run_plants` wrote (its meta file,
      ``<path>.meta.json``, beside it).
    plan_file: the registered plan.
    allow_gaps: analyse plants that are not a prefix of the plan's seeds (a plant that failed
      after its retries and was not rerun); the gaps are reported. Default: refused.

  Raises:
    ValueError: the plan's hash does not hold or the plan came after the output
      (:func:`jaxpick.experiments.check_plan`); no meta file, or one that does not record
      this plan's digest; a job whose runs are not the plan's; no line; a line of a plant
      outside the plan's seeds or without one of the plan's runs; plants that are not a
      prefix (unless ``allow_gaps``).
  """
  from jaxpick.experiments._protocol import check_plan
  from jaxpick.experiments._runner import read_plants
  path, plan_file = pathlib.Path(path), pathlib.Path(plan_file)
  doc = check_plan(plan_file, outputs=[path])
  plan, digest = doc["plan"], doc["sha256"]
  meta_file = path.with_name(path.name + ".meta.json")
  if not meta_file.is_file():
    raise ValueError(f"{path}: no {meta_file.name}, so nothing records which plan it ran "
                     "under; a report needs the run's meta file")
  meta = json.loads(meta_file.read_text())
  recorded = sorted(set((meta.get("plans") or {}).values()))
  if digest not in recorded:
    raise ValueError(f"{path}: its meta file records the plan digest(s) {recorded or 'none'}, "
                     f"not {digest} of {plan_file}; these lines were not run under this plan")
  runs = list(plan.get("runs", []))
  job_runs = meta.get("describe", {}).get("runs")
  if runs and job_runs is not None and list(job_runs) != runs:
    raise ValueError(f"{path}: the job's runs {job_runs} are not the plan's {runs}")
  lines = read_plants(path)
  if not lines:
    raise ValueError(f"{path}: no plant line")
  first, last = int(plan["plants"]["first"]), int(plan["plants"]["last"])
  plants = [int(r["plant"]) for r in lines]
  outside = [p for p in plants if not first <= p <= last]
  if outside:
    raise ValueError(f"{path}: plants {outside[:5]} are not the plan's seeds {first}..{last}")
  for r in lines:
    lacking = [x for x in runs if x not in r.get("runs", {})]
    if lacking:
      raise ValueError(f"{path}: plant {r['plant']} has no run {lacking[:3]}")
  missing = sorted(set(range(first, plants[-1] + 1)) - set(plants))
  if missing and not allow_gaps:
    raise ValueError(f"{path}: the plants are not a prefix of the plan's seeds: {len(missing)} "
                     f"below {plants[-1]} have no line (e.g. {missing[:5]}); the stopping rule "
                     "promises a prefix: rerun the plan to finish them (allow_gaps reports "
                     "them instead)")
  per_plant = {run: {int(r["plant"]): r["runs"][run] for r in lines}
               for run in (runs or sorted({k for r in lines for k in r["runs"]}))}
  return PlanLines(plan, digest, doc["written"], path, plan_file, plants, lines, per_plant,
                   missing)


def _mode(run: str) -> str:
  return run.split("/")[1] if "/" in run else "pick_one"


def comparison_family(runs, baseline: str) -> list[tuple[str, str]]:
  """``[(run, baseline run)]``: every run of ``runs`` against ``<baseline>/<its mode>``
  (runs without a mode, the hindsight oracle, against ``<baseline>/pick_one``), in the order
  of ``runs``, the baseline itself left out."""
  out = []
  for run in runs:
    base = f"{baseline}/{_mode(run)}"
    if base in runs and run != base:
      out.append((run, base))
  return out


def _values(per_plant, run, plants, metric):
  return np.array([per_plant[run][p][metric] for p in plants], np.float64)


def ladder_analysis(lines: PlanLines, *, level: float = 0.95,
                    alpha: float = FAMILY_ALPHA,
                    headroom: tuple[str, str] = ("expected_oracle/pick_one", "min_max/pick_one")
                    ) -> dict:
  """The ladder plan's figures from its checked plant lines (:func:`read_plan_lines`).

  For the plants of ``lines`` (all runs of each plant share its key: common random numbers):

  - ``runs``: ``{run: {metric: mean_ci}}`` for each of the plan's per-plant metrics;
  - ``comparisons``: ``{baseline: {"alpha", "m", "rows": {run: {"vs": baseline run,
    metric: paired_difference (run - baseline), "p": two-sided paired t-test of yield,
    "p_holm": Holm-adjusted p over this baseline's family, "reject": bool}}}}`` for each of
    the plan's baselines (:func:`comparison_family`);
  - ``headroom``: the paired yield difference ``headroom[0] - headroom[1]`` beside
    :data:`REACH_HEADROOM` (reported, not tested);
  - ``plants`` (:meth:`PlanLines.plants_used`) and ``plan`` (file, digest, written, title).

  Args:
    level: the confidence level of every interval (the plan's 95 %).
    alpha: the family-wise level of Holm's procedure (the plan's 0.05).
  """
  plan, per, plants = lines.plan, lines.per_plant, lines.plants
  metrics = list(plan["metrics"]["per_plant"])
  runs = list(per)
  out = {"plan": {"file": str(lines.plan_file), "sha256": lines.digest,
                  "written": lines.written, "title": plan.get("title")},
         "plants": lines.plants_used(), "metrics": metrics, "level": level,
         "runs": {r: {m: mean_ci(_values(per, r, plants, m), level) for m in metrics}
                  for r in runs},
         "comparisons": {}}
  for b in plan["comparisons"]["baselines"]:
    fam = comparison_family(runs, b)
    rows = {}
    for run, base in fam:
      row = {"vs": base}
      for m in metrics:
        row[m] = paired_difference(_values(per, run, plants, m),
                                   _values(per, base, plants, m), level)
      row["p"] = paired_t_test(_values(per, run, plants, "yield"),
                               _values(per, base, plants, "yield"))
      rows[run] = row
    h = holm([rows[r]["p"] for r, _ in fam], alpha)
    for (run, _), adj, rej in zip(fam, h["adjusted"], h["reject"]):
      rows[run]["p_holm"], rows[run]["reject"] = adj, rej
    out["comparisons"][b] = {"alpha": alpha, "m": len(fam), "rows": rows}
  a, b = headroom
  if a in per and b in per:
    out["headroom"] = {"run": a, "baseline": b,
                       **paired_difference(_values(per, a, plants, "yield"),
                                           _values(per, b, plants, "yield"), level),
                       "reach_physics": dict(REACH_HEADROOM)}
  return out


def first_pick(line: dict, run: str) -> dict | None:
  """The first pick of ``run`` in a plant line (its ``picks``): ``{"berry", "planned",
  "success", "picked", "target_damaged", "others_damaged", "others_lost"}``, or None when the
  run made no attempt (no ripe detection in the first view). ``success``: the berry picked
  and not damaged; an attempt with no feasible plan is a failure. ``others_*``: berries other
  than the target damaged or lost by the pick (the line's ``newly_damaged``, ``newly_lost``)."""
  picks = line.get("picks", {}).get(run) or []
  if not picks:
    return None
  berry, o = picks[0]
  if o is None:
    return {"berry": int(berry), "planned": False, "success": 0, "picked": 0,
            "target_damaged": 0, "others_damaged": 0, "others_lost": 0}
  picked, dmg = int(o[0]), int(o[1])
  return {"berry": int(berry), "planned": True, "success": int(picked and not dmg),
          "picked": picked, "target_damaged": dmg,
          "others_damaged": int(o[4]), "others_lost": int(o[5])}


def first_pick_analysis(lines: PlanLines, *, level: float = 0.95,
                        alpha: float = FAMILY_ALPHA) -> dict:
  """The first-pick policy comparison (``benchmarks/plans/cluster_policies.json``).

  Over the plants where every run made a first attempt (all runs of a plant see the same
  first view, so a plant without a ripe detection has none in any run):

  - ``runs``: ``{run: {"success": mean_ci of the 0/1 first-pick success, "yield":
    mean_ci of the Pick-One yield (descriptive)}}``;
  - ``pairs``: ``{"a - b": {"a", "b", "success": paired_difference, "p": two-sided paired
    t-test of success, "p_holm", "reject"}}`` for the plan's ``comparisons.pairs`` (default:
    every pair of runs in the plan's order), Holm over all the pairs;
  - ``same_first_pick``: for each pair, the fraction of plants where both chose the same berry;
  - ``plants``, ``plants_with_a_first_pick``, ``plan``.
  """
  plan, plants = lines.plan, lines.plants
  runs = list(lines.per_plant)
  by_line = {int(r["plant"]): r for r in lines.lines}
  fp = {run: {p: first_pick(by_line[p], run) for p in plants} for run in runs}
  used = [p for p in plants if all(fp[r][p] is not None for r in runs)]
  if len(used) < 2:
    raise ValueError("first_pick_analysis: fewer than two plants with a first pick")
  succ = {r: np.array([fp[r][p]["success"] for p in used], np.float64) for r in runs}
  out = {"plan": {"file": str(lines.plan_file), "sha256": lines.digest,
                  "written": lines.written, "title": plan.get("title")},
         "plants": lines.plants_used(), "plants_with_a_first_pick": len(used), "level": level,
         "runs": {r: {"success": mean_ci(succ[r], level),
                      "yield": mean_ci(_values(lines.per_plant, r, used, "yield"), level)}
                  for r in runs},
         "pairs": {}, "same_first_pick": {}}
  named = plan.get("comparisons", {}).get("pairs")
  pairs = ([tuple(x.split(" - ")) for x in named] if named
           else list(itertools.combinations(runs, 2)))
  unknown = [x for pr in pairs for x in pr if x not in runs]
  if unknown:
    raise ValueError(f"first_pick_analysis: the plan's pairs name runs {unknown} it has not")
  for a, b in pairs:
    name = f"{a} - {b}"
    out["pairs"][name] = {"a": a, "b": b,
                          "success": paired_difference(succ[a], succ[b], level),
                          "p": paired_t_test(succ[a], succ[b])}
    out["same_first_pick"][name] = float(np.mean([fp[a][p]["berry"] == fp[b][p]["berry"]
                                                  for p in used]))
  h = holm([out["pairs"][f"{a} - {b}"]["p"] for a, b in pairs], alpha)
  for (a, b), adj, rej in zip(pairs, h["adjusted"], h["reject"]):
    out["pairs"][f"{a} - {b}"].update(p_holm=adj, reject=rej)
  out["alpha"], out["m"] = alpha, len(pairs)
  return out
