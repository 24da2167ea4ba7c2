"""Shared fixtures of the simulation tests."""

import pytest

from jaxpick import sim


@pytest.fixture(scope="session")
def menagerie():
  """The menagerie Panda folder; skips (saying where it looked) when it is absent."""
  try:
    return sim.menagerie_path()
  except sim.ModelNotFoundError as e:
    pytest.skip(f"menagerie Panda not available: {e}")
