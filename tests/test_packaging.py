"""The installed package: a wheel built with ``pip wheel .`` and installed into a fresh venv
finds its shipped configs and, through ``$JAXPICK_DATA``, its data; its console commands run.

The venv reuses the already installed dependencies (a ``.pth`` file naming this interpreter's
site-packages) instead of downloading them; jaxpick itself comes only from the wheel.
"""

import os
import pathlib
import subprocess
import sys
import sysconfig

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]


def _run(cmd, **kw):
  return subprocess.run(cmd, capture_output=True, text=True, timeout=900, **kw)


@pytest.fixture(scope="module")
def venv(tmp_path_factory):
  tmp = tmp_path_factory.mktemp("wheel")
  r = _run([sys.executable, "-m", "pip", "wheel", str(ROOT), "--no-deps", "-q", "-w",
            str(tmp / "dist")])
  if r.returncode != 0:   # no index reachable for the build backend: build without isolation
    r = _run([sys.executable, "-m", "pip", "wheel", str(ROOT), "--no-deps",
              "--no-build-isolation", "-q", "-w", str(tmp / "dist")])
  if r.returncode != 0:
    pytest.skip(f"cannot build the wheel here (no build backend): {r.stderr[-500:]}")
  wheel, = (tmp / "dist").glob("jaxpick-*.whl")
  env_dir = tmp / "venv"
  r = _run([sys.executable, "-m", "venv", "--without-pip", str(env_dir)])
  assert r.returncode == 0, r.stderr
  py = env_dir / "bin" / "python"
  r = _run([sys.executable, "-m", "pip", "--python", str(py), "install", "--no-deps", "-q",
            str(wheel)])
  assert r.returncode == 0, r.stderr
  site = _run([str(py), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"])
  (pathlib.Path(site.stdout.strip()) / "_jaxpick_test_deps.pth").write_text(
      sysconfig.get_paths()["purelib"] + "\n")
  return env_dir, tmp


def _env(**extra):
  env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "JAXPICK_DATA")}
  env.update(JAX_PLATFORMS="cpu", **extra)
  return env


@pytest.mark.slow
def test_wheel_ships_configs_and_console_commands(venv):
  env_dir, tmp = venv
  py = env_dir / "bin" / "python"
  code = ("import jaxpick, json; from jaxpick.train import load_config, CONFIG_DIR; "
          "c = load_config('default.json'); t = load_config('tiny.json'); "
          "print(json.dumps([jaxpick.__file__, str(CONFIG_DIR), c.hidden, t.hidden, "
          "load_config() == c]))")
  r = _run([str(py), "-c", code], cwd=tmp, env=_env())
  assert r.returncode == 0, r.stderr
  import json
  file, cdir, hidden, tiny_hidden, same = json.loads(r.stdout)
  assert file.startswith(str(env_dir)) and cdir.startswith(str(env_dir))
  want = [json.loads((ROOT / "configs" / f).read_text())["hidden"]
          for f in ("default.json", "tiny.json")]
  assert (hidden, tiny_hidden, same) == (*want, True)   # the shipped files, not copies
  for cmd in ("jaxpick-train", "jaxpick-eval", "jaxpick-harvest", "jaxpick-promp",
              "jaxpick-heuristics", "jaxpick-demo"):
    r = _run([str(env_dir / "bin" / cmd), "--help"], cwd=tmp, env=_env())
    assert r.returncode == 0 and "default" in r.stdout and "--debug" in r.stdout, (cmd, r.stderr)
  r = _run([str(env_dir / "bin" / "jaxpick-train"), "--set", "hidden=0"], cwd=tmp, env=_env())
  assert r.returncode == 1 and r.stderr.strip().splitlines() == [
      "jaxpick-train: error: --set: hidden=0: must be an integer in [1, 4096]"]
  r = _run([str(env_dir / "bin" / "jaxpick-heuristics")], cwd=tmp,
           env=_env(JAXPICK_DATA=str(tmp / "typo")))
  assert r.returncode == 1 and "$JAXPICK_DATA=" in r.stderr and "Traceback" not in r.stderr


@pytest.mark.slow
def test_installed_commands_find_the_data_through_jaxpick_data(venv):
  from jaxpick._paths import data_root
  data = data_root(required=False)
  if data is None or not (data / "strawberry_scheduling").is_dir():
    pytest.skip("the real data (../shared/data) is absent")
  env_dir, tmp = venv
  env = _env(JAXPICK_DATA=str(data))
  r = _run([str(env_dir / "bin" / "jaxpick-heuristics"), "--shuffles", "2", "--out",
            str(tmp / "heur")], cwd=tmp, env=env)
  assert r.returncode == 0, r.stderr[-2000:]
  assert "SYNTHETIC" not in r.stderr and (tmp / "heur" / "heuristics.json").is_file()
  r = _run([str(env_dir / "bin" / "jaxpick-train"), "--config", "tiny.json", "--ensemble", "1",
            "--set", "epochs=1", "--set", "plots=false", "--workdir", str(tmp / "gat")],
           cwd=tmp, env=env)
  assert r.returncode == 0, r.stderr[-2000:]
  assert (tmp / "gat" / "report.json").is_file() and "validation split" in r.stdout
