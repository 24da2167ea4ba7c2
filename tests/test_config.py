"""The one config mechanism (jaxpick/_config.py): every shipped config loads through it, and
every reader (training, outcome scorer, d-PMP, the commands' run configs) applies ``--set`` and
raises the one :class:`ConfigError` in one line naming the file or ``--set``, key and value."""

import dataclasses
import json

import pytest

from jaxpick._config import CONFIG_DIR, ConfigError, OptimConfig
from jaxpick.cli import _runconfig, demos, harvest, promp
from jaxpick.dpmp import image_train
from jaxpick.models import GATHyperparams
from jaxpick.train import OutcomeTrainConfig, TrainConfig, load_config, load_outcome_config

RUN_COMMANDS = {m.CONFIG: m for m in (promp, demos, harvest)}


def _run_config(shipped):
  def load(path, overrides=()):
    argv = ["--config", str(path)] + [a for o in overrides for a in ("--set", o)]
    return vars(_runconfig.resolve(RUN_COMMANDS[shipped]._parser, shipped, argv)[0])
  return load


# reader, a key it knows, a close misspelling, a good value and a bad one
READERS = {
    "train": (load_config, "hidden", "hiden", 8, 0),
    "outcome": (load_outcome_config, "epochs", "epoch", 7, 0),
    "d-PMP": (image_train.load_config, "rank", "rnk", 3, 0),
    "promp run config": (_run_config("promp.json"), "samples", "sampels", 4, 0),
}


def _reader_of(name):
  if name.startswith("deep_promp"):
    return image_train.load_config
  if name.startswith("outcome"):
    return load_outcome_config
  return _run_config(name) if name in RUN_COMMANDS else load_config


def test_every_shipped_config_loads():
  names = sorted(p.name for p in CONFIG_DIR.glob("*.json"))
  assert len(names) >= 10 and "default.json" in names
  for name in names:
    _reader_of(name)(CONFIG_DIR / name)


def _get(cfg, key):
  return cfg[key] if isinstance(cfg, dict) else getattr(cfg, key)


@pytest.mark.parametrize("kind", sorted(READERS))
def test_set_overrides_the_file(kind, tmp_path):
  load, key, _, good, _ = READERS[kind]
  p = tmp_path / "c.json"
  p.write_text(json.dumps({key: good + 1}))
  assert _get(load(p), key) == good + 1
  assert _get(load(p, [f"{key}={good}"]), key) == good


@pytest.mark.parametrize("kind", sorted(READERS))
def test_one_error_type_naming_file_key_and_value(kind, tmp_path):
  load, key, typo, good, bad = READERS[kind]
  p = tmp_path / "c.json"
  cases = [({typo: good}, [], f"{p}: unknown config key {typo!r} (did you mean {key!r}?)"),
           ({key: bad}, [], f"{p}: {key}={bad}: must be"),
           ({}, [f"{key}={bad}"], f"--set: {key}={bad}: must be"),
           ({}, [f"{typo}={good}"], f"--set: unknown config key {typo!r}"),
           ({}, ["nothing"], "--set nothing: expected KEY=VALUE")]
  for d, overrides, needle in cases:
    p.write_text(json.dumps(d))
    with pytest.raises(ConfigError) as e:
      load(p, overrides)
    assert type(e.value) is ConfigError and needle in str(e.value), str(e.value)
    assert "\n" not in str(e.value)
  assert image_train.ConfigError is ConfigError   # the old name, kept


@pytest.mark.parametrize("cls", [GATHyperparams, TrainConfig, OutcomeTrainConfig,
                                 image_train.DeepProMPConfig])
def test_every_field_has_a_spec_and_the_defaults_pass_it(cls):
  assert set(cls.specs()) == {f.name for f in dataclasses.fields(cls)}
  assert cls.from_dict(cls().to_dict()) == cls()
  with pytest.raises(ConfigError, match=f"^{cls.__name__}: hidden="):
    cls(hidden=0)


def test_the_optimiser_fields_are_defined_once():
  optim = {f.name for f in dataclasses.fields(OptimConfig)}
  assert {"learning_rate", "weight_decay", "warmup_steps", "grad_clip"} <= optim
  for cls in (TrainConfig, OutcomeTrainConfig, image_train.DeepProMPConfig):
    assert issubclass(cls, OptimConfig)
    assert all(cls.specs()[k] is OptimConfig.specs()[k] for k in optim)
  assert image_train.DeepProMPConfig().grad_clip == 10.0   # its own default, the shared spec
  with pytest.raises(ConfigError, match="DeepProMPConfig: grad_clip=-1"):
    image_train.DeepProMPConfig(grad_clip=-1)


def test_cross_field_checks_name_the_source():
  with pytest.raises(ConfigError, match=r"^--set: num_layers=1: must be an integer in \[2, 32\]"):
    load_config("tiny.json", ["num_layers=1"])
  assert load_config("tiny.json", ["num_layers=1", "sequential=true"]).num_layers == 1
