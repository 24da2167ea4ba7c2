"""Test configuration in the equinox manner: strict promotion, explicit keys, fast profiles."""

import os
import pathlib

import jax
import pytest
from hypothesis import HealthCheck, settings

jax.config.update("jax_numpy_dtype_promotion", "strict")
jax.config.update("jax_numpy_rank_promotion", "raise")

# One persistent compilation cache for the session's pytest-xdist workers and the commands the
# tests start (they inherit the variable): many modules compile the same planner and
# simulation programs, and a program one process compiled (in over a second, JAX's default
# threshold) is loaded by the others. A clean clone starts with it empty.
_JAX_CACHE = os.environ.setdefault(
    "JAX_COMPILATION_CACHE_DIR",
    str(pathlib.Path(__file__).resolve().parents[1] / ".pytest_cache" / "jax"))
jax.config.update("jax_compilation_cache_dir", _JAX_CACHE)

settings.register_profile(
    "dev", max_examples=25, deadline=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])
settings.register_profile(
    "ci", max_examples=40, deadline=None, derandomize=True,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])
settings.load_profile("ci" if os.environ.get("CI") else os.environ.get("HYPOTHESIS_PROFILE", "dev"))


@pytest.fixture
def key():
  return jax.random.key(0)


@pytest.fixture(params=["eager", "jit"])
def maybe_jit(request):
  """Runs a function eagerly or under jax.jit (jraph's tests do both)."""
  if request.param == "jit":
    return jax.jit
  return lambda f, **kw: f


# ------------------------------------------------------------------------ skipped tests
# With the data folder present every skip is reported in one line with its reason, and with
# JAXPICK_REQUIRE_DATA=1 (set by .ci/run) a skip that blames the data fails the run: a test
# that silently stops checking the real files is a hole in CI. Skips for an optional package
# (torch, torch_geometric, OpenCV) or a missing OpenGL stay skips.

import re

_DATA_SKIP = re.compile(r"data|menagerie", re.IGNORECASE)
_SKIPS: list[tuple[str, str]] = []


def _skip_reason(report) -> str:
  lr = report.longrepr
  text = lr[2] if isinstance(lr, tuple) and len(lr) == 3 else str(lr)
  return " ".join(str(text).removeprefix("Skipped: ").split())


def data_dependent_skip(reason: str) -> bool:
  """Whether a skip's reason blames the data folder (the real files or the Panda model)."""
  return bool(_DATA_SKIP.search(reason))


def pytest_runtest_logreport(report):
  if report.skipped and not hasattr(report, "wasxfail"):
    _SKIPS.append((report.nodeid, _skip_reason(report)))


def _data_present() -> bool:
  from jaxpick._paths import data_root
  try:
    return data_root(required=False) is not None
  except Exception:  # noqa: BLE001 - a mistyped $JAXPICK_DATA is reported by its own test
    return False


def _data_skips() -> list[tuple[str, str]]:
  return [s for s in _SKIPS if data_dependent_skip(s[1])]


def pytest_terminal_summary(terminalreporter, exitstatus, config):
  del exitstatus, config
  if not _SKIPS or not _data_present():
    return
  parts = "; ".join(f"{nodeid} ({reason})" for nodeid, reason in _SKIPS)
  terminalreporter.write_line(f"jaxpick: {len(_SKIPS)} skipped with the data folder present "
                              f"({len(_data_skips())} blaming the data): {parts}")


def pytest_sessionfinish(session, exitstatus):
  if (os.environ.get("JAXPICK_REQUIRE_DATA") == "1" and _data_skips() and _data_present()
      and not hasattr(session.config, "workerinput")):
    session.exitstatus = pytest.ExitCode.TESTS_FAILED
