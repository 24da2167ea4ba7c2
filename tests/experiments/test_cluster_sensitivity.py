"""The cluster physics' parameter study (benchmarks/cluster_sensitivity.py): its variants are
valid ClusterParams that differ from the defaults in one constant each, it refuses the
registered plans' plants, and its analysis on SYNTHETIC plant lines matches NumPy / SciPy
(nothing is harvested here)."""

import dataclasses

import numpy as np
import pytest
from scipy import stats

from jaxpick import sim
from jaxpick.reports import sensitivity

from tests.helpers import load_script


def _script():
  return load_script("benchmarks/cluster_sensitivity.py")


def test_variants_change_one_constant_each_and_keep_the_defaults():
  mod = _script()
  vs = mod.variants()
  base = sim.ClusterParams()
  assert vs[mod.BASELINE] == (None, None, base)
  assert len(vs) == 1 + sum(len(v) for v in mod.STUDY.values())
  for name, (constant, value, params) in vs.items():
    assert isinstance(params, sim.ClusterParams)
    changed = {f.name for f in dataclasses.fields(base)
               if getattr(params, f.name) != getattr(base, f.name)}
    if name == mod.BASELINE:
      assert changed == set()
    else:
      assert changed == {constant} and getattr(params, constant) == value
      assert value != getattr(base, constant)
    job = mod.job(params)
    assert job.cfg.physics == "cluster" and job.cfg.cluster == params
    assert job.runs() == [mod.RUN] and job.seed == 0
  # the study never moves a default (no tuning)
  assert (base.detach_force, base.grip_friction, base.friction, base.stiffness,
          base.berry_density) == (2.0, 1.2, 0.5, 0.05, 1000.0)


def test_refuses_the_registered_plans_plants():
  mod = _script()
  assert mod.check_plants(range(mod.FIRST, mod.FIRST + 3)) == [303_000, 303_001, 303_002]
  for p in (300_000, 301_199, 302_000, 302_999):
    with pytest.raises(ValueError, match="registered"):
      mod.check_plants([303_000, p])


def _line(plant, outcomes, ripe=3, lost=0):
  """A plant line of min-max Pick-One whose attempts have ``outcomes`` (picked, damaged)."""
  picks = [[i, None if o is None else [o[0], o[1], 0, 0, 0, 0, 0, 1, o[0], 0, 1]]
           for i, o in enumerate(outcomes)]
  y = sum(1 for o in outcomes if o is not None and o[0] and not o[1])
  dmg = sum(1 for o in outcomes if o is not None and o[1])
  return {"plant": plant, "picks": {"min_max/pick_one": picks},
          "runs": {"min_max/pick_one": {"yield": y, "ripe_damaged": dmg, "unripe_damaged": 0,
                                        "lost": lost, "attempts": len(outcomes), "ripe": ripe,
                                        "unripe": 2}}}


def test_analysis_pairs_the_plants_and_matches_scipy():
  rng = np.random.default_rng(0)
  plants = list(range(303_000, 303_012))
  lines = {}
  for v in ("default", "x=1"):
    lines[v] = [_line(p, [tuple(int(b) for b in rng.random(2) < (0.5, 0.2)) for _ in range(3)])
                for p in plants]
  lines["x=1"].append(_line(303_020, [(1, 0)]))          # not in the baseline: left out
  rep = sensitivity.sensitivity_analysis(lines, {"default": (None, None), "x=1": ("x", 1.0)})
  assert rep["plants"]["count"] == 12
  succ = {v: [np.mean([o[1][0] == 1 and o[1][1] == 0 for o in ln["picks"]["min_max/pick_one"]])
              for ln in lines[v][:12]] for v in lines}
  d = np.subtract(succ["x=1"], succ["default"])
  got = rep["variants"]["x=1"]["diff"]["success"]
  assert got["mean"] == pytest.approx(d.mean())
  half = stats.t.ppf(0.975, len(d) - 1) * d.std(ddof=1) / np.sqrt(len(d))
  assert got["hi"] - got["mean"] == pytest.approx(half)
  assert rep["variants"]["default"]["success"]["mean"] == pytest.approx(np.mean(succ["default"]))
  assert "x=1" in sensitivity.format_table(rep)
