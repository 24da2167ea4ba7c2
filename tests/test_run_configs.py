"""Run configs of jaxpick-promp, -demos and -harvest: the shipped JSON holds every default,
flags and ``--set`` override it, bad values are one-line errors naming the source, and what
ran is written next to the outputs."""

import json

import pytest

from jaxpick.cli import _runconfig, demos, harvest, promp
from jaxpick.train import CONFIG_DIR, ConfigError

COMMANDS = [(promp, "promp.json"), (demos, "demos.json"), (harvest, "harvest.json")]


@pytest.mark.parametrize("module,name", COMMANDS)
def test_the_shipped_config_names_every_option_and_only_options(module, name):
  shipped = json.loads((CONFIG_DIR / name).read_text())
  shipped.pop("_comment")
  options = set(_runconfig._options(module.parser()))
  assert set(shipped) == options
  # the parser's defaults are the file's values (after each option's own type)
  args, _, record = _runconfig.resolve(module._parser, name, [])
  for k, v in shipped.items():
    assert record["values"][k] == v, k
  assert record["from_command_line"] == [] and record["set"] == []


def test_flags_then_set_override_and_are_recorded(tmp_path):
  argv = ["--samples", "4", "--set", "samples=8", "--set", 'modes=["pick_one"]',
          "--set", "pixel_noise=0.5", "--out", str(tmp_path)]
  a, _, record = _runconfig.resolve(harvest._parser, "harvest.json", argv)
  assert a.samples == 8 and a.modes == ["pick_one"] and a.pixel_noise == 0.5
  assert record["from_command_line"] == ["out", "samples"]
  path = _runconfig.write_resolved(record, tmp_path)
  assert json.loads(path.read_text())["values"]["samples"] == 8


def test_a_config_file_is_read_and_command_line_flags_win(tmp_path):
  cfg = tmp_path / "mine.json"
  cfg.write_text(json.dumps({"samples": 3, "seed": 7, "out": "elsewhere"}))
  a, _, _ = _runconfig.resolve(promp._parser, "promp.json",
                               ["--config", str(cfg), "--seed", "1"])
  assert (a.samples, a.seed, a.out) == (3, 1, "elsewhere")


@pytest.mark.parametrize("argv,needle", [
    (["--set", "samples=0"], "--set: samples=0: must be >= 1"),
    (["--set", "sampels=3"], "unknown config key 'sampels' (did you mean 'samples'?)"),
    (["--set", "modes=pick_some"], "modes=\"pick_some\": must be a non-empty list"),
    (["--set", 'modes=["pick_some"]'], "must be one of pick_one, pick_all"),
    (["--set", "dense=1"], "dense=1: must be true or false"),
    (["--set", "nothing"], "--set nothing: expected KEY=VALUE"),
])
def test_bad_values_are_one_line_errors_naming_the_source(argv, needle):
  with pytest.raises(ConfigError) as e:
    _runconfig.resolve(harvest._parser, "harvest.json", argv)
  assert needle in str(e.value) and "\n" not in str(e.value)


def test_a_bad_config_file_is_named(tmp_path):
  cfg = tmp_path / "bad.json"
  cfg.write_text(json.dumps({"t_min": "short"}))
  with pytest.raises(ConfigError, match=r"bad.json: t_min=\"short\": expected an integer"):
    _runconfig.resolve(demos._parser, "demos.json", ["--config", str(cfg)])
  cfg.write_text("{nope")
  with pytest.raises(ConfigError, match="bad.json: cannot read config"):
    _runconfig.resolve(demos._parser, "demos.json", ["--config", str(cfg)])
  with pytest.raises(ConfigError, match="config file not found"):
    _runconfig.resolve(demos._parser, "demos.json", ["--config", str(tmp_path / "none.json")])


@pytest.mark.slow   # 21 s from a cold cache: CI runs it with the slow tests
def test_the_command_writes_its_resolved_config(tmp_path, capsys):
  assert demos.main(["--out", str(tmp_path), "--per-target", "2", "--berries", "2",
                     "--set", "t_max=160"]) == 0
  saved = json.loads((tmp_path / "config.json").read_text())
  assert saved["values"]["per_target"] == 2 and saved["values"]["t_max"] == 160
  assert (tmp_path / "demos.npz").is_file()


def test_the_config_machinery_keeps_the_commands_light_to_import():
  """--help and bad-flag errors come before JAX is imported, for every command: the run
  configs live in the light jaxpick._config, not in jaxpick.train, and the commands import
  JAX and MuJoCo only when they run."""
  import subprocess
  import sys
  import pkgutil
  import jaxpick.cli
  mods = ", ".join(f"jaxpick.cli.{m.name}" for m in pkgutil.iter_modules(jaxpick.cli.__path__))
  assert "jaxpick.cli.validate" in mods and "jaxpick.cli.outcomes" in mods
  code = (f"import sys, {mods}; print(sorted(m for m in ('jax', 'flax', 'optax', 'mujoco') "
          "if m in sys.modules))")
  out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                       timeout=120, check=True).stdout.strip()
  assert out == "[]"
