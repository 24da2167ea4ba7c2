"""Schedulers by name: one registry for every command, runner and report.

A scheduler spec is a string ``[label=]name[:arg]``:

- ``min_max``, ``easiness``: the source's heuristics (geometric tie-break);
- ``rightmost``, ``class_rightmost``, ``largest``, ``lowest``, ``centre``: the leak-free
  one-line rules (:data:`jaxpick.schedule.RULES`);
- ``nearest``: the depth rule (nearest observed berry first);
- ``random``: a uniformly random order (its generator seeded with the plant's seed);
- ``leftmost``, ``annotator``: the source's first-pick policies "leftest" and "annotated"
  (``success_of_picking/different_scheduling_choices.py``; its "rightest" is ``rightmost``):
  the smallest left box edge first, and the simulated annotator of the synthetic scenes
  (:func:`jaxpick.data.synthetic.annotate_order`, one simulated person per plant) picking
  from the camera's view;
- ``gat:DIR``: a trained GAT work dir (static or sequential, ensemble or one model);
- ``outcome:DIR``: the outcome scorer (``jaxpick-outcomes train``);
- ``expected_oracle[:N]``: the expected-outcome oracle, the ordering ceiling (N roll-outs per
  candidate, default 4; privileged: it reads the true plant);
- ``oracle``: the benchmark's hindsight oracle (true targets, commits only an execution it
  has seen succeed); ``noisy_oracle``: the same with the schedulers' noisy view.

``label=`` names the run (``mygat=gat:runs/gat2``); without it the run is named by the
scheduler's name. A run's results are filed under ``<label>/<mode>``, except the two
benchmark oracles, whose runs are ``oracle`` and ``noisy_oracle`` (Pick-One only).

Adding a scheduler is one registration::

    from jaxpick import experiments

    @experiments.register("topmost", doc="smallest top edge first")
    def _topmost(ctx, arg):
      return lambda scene: np.flatnonzero(scene.ripe)[np.argsort(scene.boxes[scene.ripe, 1])]

after which ``--schedulers topmost`` works in every command that takes schedulers (in a
module the workers import: a registration made in ``__main__`` of a driver script reaches
Dask workers only when the script is importable; see ``docs/experiments.md``).
"""

from __future__ import annotations

import dataclasses
import functools
import pathlib
from collections.abc import Callable, Sequence

import numpy as np

ORACLE_RUNS = ("oracle", "noisy_oracle")
"""Schedulers that :func:`jaxpick.pipeline.harvest_physical` runs itself, by these names."""


@dataclasses.dataclass(frozen=True, eq=False)
class PlantContext:
  """What a scheduler factory may use for one plant of a run.

  Attributes:
    plant: the plant's seed (``jaxpick.sim.make_plant(plant)``).
    plant_sim: the compiled plant (:func:`jaxpick.sim.make_plant_sim`).
    library: the ProMP library of the harvest.
    key: the plant's key (the common random numbers of every run of this plant).
    cfg: the harvest's :class:`jaxpick.pipeline.BenchmarkConfig`.
  """
  plant: int
  plant_sim: object
  library: object
  key: object
  cfg: object


@dataclasses.dataclass(frozen=True)
class SchedulerEntry:
  """One registered scheduler.

  Attributes:
    name: its name in specs.
    make: ``(PlantContext, arg or None) -> scheduler`` (``scene -> ripe detections, best
      first``), or one of :data:`ORACLE_RUNS`.
    doc: one line for ``--help`` and the docs.
    arg: what the argument is (``"DIR"``), or None when it takes none.
    default: the argument when none is given (None with ``arg``: it is required).
    modes: the harvest modes it runs in.
    check: ``arg -> None``, raising ``ValueError`` for a bad argument before any plant runs.
  """
  name: str
  make: Callable
  doc: str
  arg: str | None = None
  default: str | None = None
  modes: tuple[str, ...] = ("pick_one", "pick_all")
  check: Callable[[str], None] | None = None


_REGISTRY: dict[str, SchedulerEntry] = {}


def register(name: str, *, doc: str, arg: str | None = None, default: str | None = None,
             modes: Sequence[str] = ("pick_one", "pick_all"),
             check: Callable[[str], None] | None = None):
  """Decorator: registers ``make(ctx, arg) -> scheduler`` under ``name`` (see the module
  docstring). Raises ``ValueError`` for a name taken or not a plain identifier."""
  if not name.isidentifier():
    raise ValueError(f"register: scheduler name {name!r} must be an identifier")

  def deco(make):
    if name in _REGISTRY:
      raise ValueError(f"register: a scheduler named {name!r} is registered already")
    _REGISTRY[name] = SchedulerEntry(name, make, doc, arg, default, tuple(modes), check)
    return make
  return deco


def scheduler_names() -> list[str]:
  """Every registered name, sorted."""
  return sorted(_REGISTRY)


def scheduler_help() -> str:
  """One line per registered scheduler, for ``--help``."""
  rows = []
  for n in scheduler_names():
    e = _REGISTRY[n]
    sig = n if e.arg is None else (f"{n}:{e.arg}" if e.default is None
                                   else f"{n}[:{e.arg}]")
    rows.append(f"  {sig:<24} {e.doc}")
  return "\n".join(rows)


@dataclasses.dataclass(frozen=True)
class SchedulerSpec:
  """A parsed scheduler spec: the run ``label``, the registered ``name`` and its ``arg``."""
  label: str
  name: str
  arg: str | None

  @property
  def entry(self) -> SchedulerEntry:
    return _REGISTRY[self.name]

  def run_names(self, modes: Sequence[str]) -> list[str]:
    """The run names of this scheduler in ``modes`` (those it runs in)."""
    if self.name in ORACLE_RUNS:
      return [self.label]
    return [f"{self.label}/{m}" for m in modes if m in self.entry.modes]

  def __str__(self):
    body = self.name if self.arg is None else f"{self.name}:{self.arg}"
    return body if self.label == self.name else f"{self.label}={body}"


def parse_scheduler(spec: str) -> SchedulerSpec:
  """Parses and checks ``[label=]name[:arg]``.

  Raises:
    ValueError: an unknown name (the message lists the known ones), an argument given to a
      scheduler that takes none, a missing required argument, a bad label, or a bad argument
      (a work dir that does not exist).
  """
  if not isinstance(spec, str) or not spec.strip():
    raise ValueError(f"scheduler {spec!r}: expected [label=]name[:arg]")
  label, eq, body = spec.strip().partition("=")
  if not eq:
    label, body = "", label
  name, colon, arg = body.partition(":")
  if name not in _REGISTRY:
    raise ValueError(f"scheduler {spec!r}: unknown name {name!r}; known: "
                     f"{', '.join(scheduler_names())}")
  e = _REGISTRY[name]
  if colon and e.arg is None:
    raise ValueError(f"scheduler {spec!r}: {name} takes no argument")
  if colon and not arg:
    raise ValueError(f"scheduler {spec!r}: empty argument after ':'")
  if not colon:
    if e.arg is not None and e.default is None:
      raise ValueError(f"scheduler {spec!r}: {name} needs an argument, {name}:{e.arg}")
    arg = e.default
  label = label or name
  if not all(c.isalnum() or c in "_-.+:" for c in label) or not label[0].isalpha():
    raise ValueError(f"scheduler {spec!r}: label {label!r} must be a name (a letter, then "
                     "letters, digits, '_', '-', '.', '+', ':'; no '/')")
  if e.check is not None and arg is not None:
    e.check(arg)
  return SchedulerSpec(label, name, arg)


def parse_schedulers(specs: Sequence[str]) -> list[SchedulerSpec]:
  """:func:`parse_scheduler` of each, refusing two runs of one label."""
  out = [parse_scheduler(s) for s in specs]
  labels = [s.label for s in out]
  dup = sorted({x for x in labels if labels.count(x) > 1})
  if dup:
    raise ValueError(f"schedulers: the label(s) {dup} are given twice; name one of each "
                     "pair with label=spec")
  return out


def make_scheduler(spec: SchedulerSpec | str, ctx: PlantContext):
  """The scheduler of ``spec`` for one plant (a fresh object per plant and run)."""
  spec = parse_scheduler(spec) if isinstance(spec, str) else spec
  return spec.entry.make(ctx, spec.arg)


# --- the registrations ---------------------------------------------------------------------


def _workdir(what: str):
  def check(arg: str) -> None:
    if not pathlib.Path(arg).is_dir():
      raise ValueError(f"scheduler {what}:{arg}: {arg} is not a folder (a {what} work dir)")
  return check


def _heuristic(name):
  def make(ctx, arg):
    from jaxpick.pipeline import heuristic_scheduler
    return heuristic_scheduler(name)
  return make


register("min_max", doc="min-max: the most isolated non-occluded berry first (the source)")(
    _heuristic("min_max"))
register("easiness", doc="easiness score: distance score x occlusion score (the source)")(
    _heuristic("easiness"))


def _rule(rule):
  def make(ctx, arg):
    from jaxpick.schedule import rule_order
    return lambda scene: np.asarray(rule_order(scene, rule), np.int64)
  return make


_RULE_DOCS = {"rightmost": "largest right box edge first (people pick right to left)",
              "class_rightmost": "best occlusion class, then the rightmost",
              "largest": "largest box first", "lowest": "lowest box in the image first",
              "centre": "box centre closest to the image centre first"}
for _r, _d in _RULE_DOCS.items():
  register(_r, doc=f"rule: {_d}")(_rule(_r))


@register("nearest", doc="the depth rule: nearest observed berry first")
def _nearest(ctx, arg):
  from jaxpick.schedule import nearest_order
  return nearest_order


@register("leftmost", doc="smallest left box edge first (the source's 'leftest' first pick)")
def _leftmost(ctx, arg):
  from jaxpick.schedule import leftmost_order
  return leftmost_order


ANNOTATOR_STREAM = 24
"""The second entry of the annotator scheduler's seed, ``SeedSequence([plant, 24])``: its
person and its choices are a stream of their own, apart from ``random``'s."""


class AnnotatorScheduler:
  """The simulated annotator of the synthetic scenes (:mod:`jaxpick.data.synthetic`) as a
  scheduler: one person per plant (:func:`~jaxpick.data.synthetic.draw_annotator`), whose
  sequential stochastic order (:func:`~jaxpick.data.synthetic.annotate_order`) is taken on
  the camera's view: the detections' boxes, ripeness and depths and the leaf cover of each
  box (``observes``: the harvest passes the :class:`jaxpick.pipeline.Observation`; nothing of
  the true plant). Each call (each view of a Pick-One harvest) draws the person's choices
  again from its generator, seeded by the plant (``SeedSequence([plant,``
  :data:`ANNOTATOR_STREAM` ``])``).
  """
  observes = True

  def __init__(self, plant: int):
    from jaxpick.data import synthetic
    self._rng = np.random.default_rng(np.random.SeedSequence([int(plant), ANNOTATOR_STREAM]))
    self.person = synthetic.draw_annotator(self._rng)

  def __call__(self, scene, *, obs=None):
    from jaxpick.data import synthetic
    if obs is None:
      raise ValueError("annotator: needs the camera's observation (its leaf cover); call it "
                       "as scheduler(scene, obs=Observation)")
    order = synthetic.annotate_order(scene.boxes, scene.ripe, obs.depth, obs.leaf_cover,
                                     self.person, rng=self._rng, width=scene.width)
    r = np.flatnonzero(scene.ripe)
    return r[np.argsort(order[r], kind="stable")].astype(np.int64)


register("annotator", doc="the simulated annotator (one person per plant) on the camera's view "
         "(the source's 'annotated' first pick)")(lambda ctx, arg: AnnotatorScheduler(ctx.plant))


@register("random", doc="uniformly random order (generator seeded with the plant seed)")
def _random(ctx, arg):
  from jaxpick.pipeline import random_scheduler
  return random_scheduler(int(ctx.plant))


@functools.lru_cache(maxsize=8)
def _gat(path: str):
  from jaxpick.pipeline import gat_scheduler
  return gat_scheduler(path)


@functools.lru_cache(maxsize=8)
def _outcome(path: str):
  from jaxpick.train import outcome_scheduler
  return outcome_scheduler(path)


register("gat", doc="a trained GAT work dir (jaxpick-train; static or sequential)", arg="DIR",
         check=_workdir("gat"))(lambda ctx, arg: _gat(str(pathlib.Path(arg).resolve())))
register("outcome", doc="the outcome scorer (jaxpick-outcomes train)", arg="DIR",
         check=_workdir("outcome"))(
    lambda ctx, arg: _outcome(str(pathlib.Path(arg).resolve())))


def _rollouts(arg: str) -> None:
  if not arg.isdigit() or int(arg) < 1:
    raise ValueError(f"scheduler expected_oracle:{arg}: expected a number of roll-outs >= 1")


@register("expected_oracle", arg="N", default="4", modes=("pick_one",), check=_rollouts,
          doc="the ordering ceiling: knows every candidate's expected outcome (privileged)")
def _expected(ctx, arg):
  from jaxpick.pipeline import ExpectedOutcomeOracle, OutcomeConfig
  cfg = OutcomeConfig(num_samples=int(arg), explore=0.0, bench=ctx.cfg)
  return ExpectedOutcomeOracle(ctx.plant_sim, ctx.library, key=ctx.key, cfg=cfg)


register("oracle", modes=("pick_one",),
         doc="the hindsight oracle: true targets, commits only a pick seen to succeed")(
    lambda ctx, arg: "oracle")
register("noisy_oracle", modes=("pick_one",),
         doc="the hindsight oracle with the schedulers' noisy detections")(
    lambda ctx, arg: "noisy_oracle")
