"""The public import surface of jaxpick.sim."""

import jaxpick
from jaxpick import sim


def test_public_names():
  for name in sim.__all__:
    assert hasattr(sim, name), name
  assert jaxpick.sim is sim
  assert sim.EE_NAME == "tcp"
  assert sim.HOME_Q.shape == (7,)
