"""Shared fixtures of the pipeline tests: one small demonstration set and its ProMP library
for the whole session (fitting and the reach compilations are the expensive part)."""

import jax
import pytest

from jaxpick import pipeline, sim

N_BERRIES = 4


@pytest.fixture(scope="session")
def demos():
  try:
    sim.menagerie_path()
  except sim.ModelNotFoundError as e:
    pytest.skip(f"menagerie Panda not available: {e}")
  return sim.make_demos(key=jax.random.key(0), n_per_target=4, n_berries=N_BERRIES, t_min=60,
                        t_max=90)


@pytest.fixture(scope="session")
def library(demos):
  return pipeline.fit_library(demos)
