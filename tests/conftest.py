"""Test configuration in the equinox manner: strict promotion, explicit keys, fast profiles."""

import os

import jax
import pytest
from hypothesis import HealthCheck, settings

jax.config.update("jax_numpy_dtype_promotion", "strict")
jax.config.update("jax_numpy_rank_promotion", "raise")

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
