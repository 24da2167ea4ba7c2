"""Protocols: a plan written and hashed before a run, the selection rule, the gap test.

- :func:`write_plan` / :func:`check_plan`: a pre-registered test plan (plants, metrics,
  comparisons, correction for several looks), written as JSON with its SHA-256 before any
  test plant runs; a run that names the plan (:func:`jaxpick.experiments.run_plants` through
  the commands' ``--plan``) checks the hash and that the plan is older than the run's output.
- :func:`select_candidate`: the selection rule of a protocol, fixed before the test.
- :func:`gap_test`: does a run close at least half of the yield gap between a baseline and
  an oracle (paired t-intervals, and a paired bootstrap of the fraction closed)?
- :func:`reproduced`: does a rerun of a run match it plant by plant?
"""

from __future__ import annotations

import datetime
import hashlib
import json
import pathlib
import time
from collections.abc import Sequence

import numpy as np

from jaxpick.stats import mean_ci, paired_bootstrap, ratio_of_means, summarize

PLAN_KEYS = ("title", "plants", "metrics", "comparisons", "correction")
"""What a plan must state: the test plants, the metrics, the comparisons (with the
criterion) and the correction for several looks."""


def _digest(plan: dict) -> str:
  return hashlib.sha256(json.dumps(plan, sort_keys=True).encode()).hexdigest()


def _write_hashed(path: pathlib.Path, key: str, body: dict) -> str:
  """Writes ``{key: body, "sha256": ..., "written": now}`` to ``path``; returns the digest."""
  digest = _digest(body)
  path.write_text(json.dumps({key: body, "sha256": digest,
                              "written": datetime.datetime.now(datetime.timezone.utc)
                              .isoformat(timespec="seconds")}, indent=1) + "\n")
  return digest


def _read_hashed(path: pathlib.Path, key: str, what: str, writer: str, missing: str) -> dict:
  """The document :func:`_write_hashed` wrote at ``path``, its hash checked.

  Raises:
    ValueError: no file (``missing`` says what to do), not such a document, or edited.
  """
  if not path.is_file():
    raise ValueError(f"{what} {path}: no such file ({missing})")
  try:
    doc = json.loads(path.read_text())
    body, digest = doc[key], doc["sha256"]
    doc["written"]
  except (json.JSONDecodeError, KeyError, TypeError) as e:
    raise ValueError(f"{what} {path}: not written by {writer} ({e})") from None
  if _digest(body) != digest:
    raise ValueError(f"{what} {path}: its contents do not match its SHA-256; it was edited "
                     "after it was written")
  return doc


def write_plan(path, plan: dict) -> str:
  """Writes the pre-registered ``plan`` to ``path`` with its SHA-256 and the time, and
  returns the digest. A plan already at ``path`` is never overwritten.

  Raises:
    ValueError: a key of :data:`PLAN_KEYS` is missing, or a plan exists at ``path``.
  """
  missing = [k for k in PLAN_KEYS if k not in plan]
  if missing:
    raise ValueError(f"write_plan: the plan does not state {missing}")
  path = pathlib.Path(path)
  if path.exists():
    raise ValueError(f"write_plan: {path} exists; a registered plan is never rewritten")
  path.parent.mkdir(parents=True, exist_ok=True)
  return _write_hashed(path, "plan", plan)


def check_plan(path, outputs: Sequence = ()) -> dict:
  """The plan at ``path``, checked: its hash matches its contents, and it was written before
  the first line of every existing file of ``outputs``.

  Raises:
    ValueError: no plan, a plan that was edited after it was written, or an output older
      than the plan.
  """
  path = pathlib.Path(path)
  doc = _read_hashed(path, "plan", "plan", "write_plan", "write it with write_plan before the run")
  written = datetime.datetime.fromisoformat(doc["written"])
  for out in outputs:
    out = pathlib.Path(out)
    if out.exists() and out.stat().st_size:
      first = datetime.datetime.fromtimestamp(out.stat().st_mtime, datetime.timezone.utc)
      meta = out.with_name(out.name + ".meta.json")
      if meta.exists():
        first = datetime.datetime.fromtimestamp(meta.stat().st_mtime, datetime.timezone.utc)
      if first < written:
        raise ValueError(f"plan {path}: written at {doc['written']}, after {out} was "
                         "started; a plan must come before its run")
  return doc


def _tree_digests(root: pathlib.Path, folders: Sequence[str]) -> dict:
  out = {}
  for folder in folders:
    base = root / folder
    if not base.is_dir():
      raise ValueError(f"{base}: no such folder")
    for f in sorted(base.rglob("*")):
      if f.is_file():
        with open(f, "rb") as fh:
          out[f.relative_to(root).as_posix()] = hashlib.file_digest(fh, "sha256").hexdigest()
  return out


def freeze_files(manifest, folders: Sequence[str], info: dict) -> str:
  """Freezes trained models (or any files) that a registered run will use: writes
  ``manifest`` with the SHA-256 of every file under each of ``folders`` (paths relative to the
  manifest's folder), ``info`` (how they were made) and the time, hashed like a plan, and
  returns its digest. A manifest already at ``manifest`` is never rewritten.

  Raises:
    ValueError: the manifest exists, a folder is missing or holds no file.
  """
  manifest = pathlib.Path(manifest)
  if manifest.exists():
    raise ValueError(f"freeze_files: {manifest} exists; frozen files are never re-frozen")
  files = _tree_digests(manifest.parent, folders)
  empty = [f for f in folders if not any(k.startswith(f"{f}/") for k in files)]
  if empty:
    raise ValueError(f"freeze_files: {empty} hold no file")
  return _write_hashed(manifest, "frozen", {"info": info, "folders": list(folders),
                                            "files": files})


def check_frozen(manifest) -> dict:
  """The manifest written by :func:`freeze_files`, checked: its own hash, and every file
  under its folders with the digest it recorded, none missing and none added.

  Raises:
    ValueError: no manifest, an edited manifest, or a file changed, missing or added (named).
  """
  manifest = pathlib.Path(manifest)
  doc = _read_hashed(manifest, "frozen", "frozen files", "freeze_files",
                     "freeze them first")
  try:
    folders, files = doc["frozen"]["folders"], doc["frozen"]["files"]
  except (KeyError, TypeError) as e:
    raise ValueError(f"frozen files {manifest}: not written by freeze_files ({e})") from None
  now = _tree_digests(manifest.parent, folders)
  changed = sorted(k for k in files if k in now and now[k] != files[k])
  missing = sorted(set(files) - set(now))
  added = sorted(set(now) - set(files))
  if changed or missing or added:
    raise ValueError(f"frozen files {manifest}: changed {changed[:5]}, missing {missing[:5]}, "
                     f"added {added[:5]} since they were frozen at {doc['written']}")
  return doc


def run_plan(job, plan_file, path, time_limit: float | None = None, **runner):
  """Harvests a registered plan's plants (``plan["plants"]["first"]..["last"]``) with ``job``
  into ``path`` until the plan's deadline (``plan["stopping"]["deadline"]``), under the plan
  (:func:`jaxpick.experiments.run_plants` with ``plan=``: refused if it was edited or written
  after the output was started); ``runner``: the other arguments of ``run_plants``
  (``workers``, ``address``, ``desc``, ...). A rerun resumes.

  ``time_limit`` (seconds) pauses this call earlier: no plant is submitted after it (those in
  flight finish and are written), and a rerun goes on from there. It changes no result: the
  plan's stopping rule is its deadline, and the plants are still submitted in seed order.

  Returns:
    The run's :class:`jaxpick.experiments.RunSummary`.

  Raises:
    ValueError: the plan does not check (:func:`check_plan`).
  """
  from jaxpick.experiments._runner import run_plants
  plan = check_plan(plan_file)["plan"]
  deadline = datetime.datetime.fromisoformat(plan["stopping"]["deadline"]).timestamp()
  if time_limit is not None:
    if time_limit <= 0:
      raise ValueError(f"run_plan: time_limit {time_limit} s is not positive")
    deadline = min(deadline, time.time() + time_limit)
  plants = range(plan["plants"]["first"], plan["plants"]["last"] + 1)
  return run_plants(job, plants, path, deadline=deadline, plan=plan_file, **runner)


def gap_test(per_plant: dict, run: str = "outcome/pick_one", base: str = "min_max/pick_one",
             oracle: str = "oracle", level: float = 0.95) -> dict:
  """The acceptance test: does ``run`` close at least half of the yield gap between ``base``
  and ``oracle``? Over the plants all three share:

  - ``gain``: mean and t-CI (at ``level``) of ``run - base`` (paired);
  - ``gap``: the same of ``oracle - base``;
  - ``excess``: of ``(run - base) - (oracle - base) / 2`` per plant; the criterion holds when
    its CI lies above 0 (``passes``), i.e. the gain exceeds half the gap with ``level``
    confidence;
  - ``fraction_closed``: gain / gap (point estimates), and ``fraction_closed_ci``: the paired
    percentile bootstrap of that ratio over plants (:func:`jaxpick.stats.paired_bootstrap`,
    10,000 resamples, seed 0);
  - ``passes_point``: the mean gain is at least half the mean gap and the mean ripe damage
    is not higher;
  - ``ripe_damage_diff``: paired ``run - base`` of ripe berries damaged (must be <= 0).

  ``level`` is the confidence of every interval (0.95; higher for a corrected test of a
  hypothesis looked at more than once, :func:`jaxpick.stats.corrected_level`).
  """
  plants = sorted(set(per_plant[run]) & set(per_plant[base]) & set(per_plant[oracle]))
  y = lambda r: np.array([per_plant[r][p]["yield"] for p in plants], np.float64)  # noqa: E731
  d = lambda r: np.array([per_plant[r][p]["ripe_damaged"] for p in plants], np.float64)  # noqa
  gain, gap = y(run) - y(base), y(oracle) - y(base)
  out = {"plants": len(plants), "level": level, "gain": mean_ci(gain, level),
         "gap": mean_ci(gap, level), "excess": mean_ci(gain - gap / 2, level),
         "ripe_damage_diff": mean_ci(d(run) - d(base), level)}
  out["fraction_closed"] = (out["gain"]["mean"] / out["gap"]["mean"]
                            if out["gap"]["mean"] else float("nan"))
  out["fraction_closed_ci"] = list(paired_bootstrap(ratio_of_means, gain, gap, level=level))
  no_worse = out["ripe_damage_diff"]["mean"] <= 0
  out["passes"] = bool(out["excess"]["lo"] > 0 and no_worse)
  out["passes_point"] = bool(out["gain"]["mean"] >= out["gap"]["mean"] / 2 and no_worse)
  return out


SELECTION_RULE = "largest mean validation yield; ties: fewer ripe damaged, then name"


REPRODUCED = ("yield", "ripe_damaged", "unripe_damaged", "lost")
"""The metrics a rerun of a run must match on a plant to count as reproducing it."""


def reproduced(old: dict, new: dict) -> tuple[list, list]:
  """``(plants both runs have, those of them where every :data:`REPRODUCED` metric is
  equal)``; ``old``, ``new``: ``{plant: metrics}`` of the same run, e.g. min-max run again
  on the same keys."""
  both = sorted(set(old) & set(new))
  return both, [p for p in both if all(new[p][k] == old[p][k] for k in REPRODUCED)]


def select_candidate(per_plant: dict, names: Sequence[str], *, base: str = "min_max/pick_one"
                     ) -> dict:
  """The selection rule of the outcome protocol (``benchmarks/outcome_protocol.py``), fixed
  before any test plant is harvested: over the validation plants that every candidate run
  ``outcome:<name>/pick_one`` and ``base`` share, the candidate of the largest mean yield,
  ties broken by fewer ripe berries damaged, then by name.

  Returns:
    ``{"rule", "chosen", "validation_plants", "validation": {run: {"yield", "ripe_damaged",
    "lost": mean_ci, "diff_vs_min_max": mean_ci of the paired yield difference}}}``.

  Raises:
    ValueError: a candidate or the baseline has no runs, or no plant is shared by all.
  """
  runs = [f"outcome:{n}/pick_one" for n in names]
  missing = [r for r in runs + [base] if r not in per_plant]
  if not names or missing:
    raise ValueError(f"select_candidate: no validation harvests of {missing or 'any candidate'}")
  common = sorted(set.intersection(*(set(per_plant[r]) for r in runs + [base])))
  if not common:
    raise ValueError("select_candidate: no validation plant was harvested by every candidate")
  summ = summarize({r: {p: v[p] for p in common} for r, v in per_plant.items()
                    if set(common) <= set(v)})
  chosen = min(names, key=lambda n: (-summ[f"outcome:{n}/pick_one"]["yield"]["mean"],
                                     summ[f"outcome:{n}/pick_one"]["ripe_damaged"]["mean"], n))
  return {"rule": SELECTION_RULE, "chosen": chosen, "validation_plants": common,
          "validation": {r: {**{m: summ[r][m] for m in ("yield", "ripe_damaged", "lost")},
                             "diff_vs_min_max": summ[r].get("diff_vs_min_max", {}).get("yield")}
                         for r in summ}}
