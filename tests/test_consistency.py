"""Facts that two subpackages state independently must agree."""

import numpy as np
import pytest

from jaxpick import promp, sim


def test_joint_limits_agree_between_promp_and_the_panda_model():
  # promp keeps the datasheet limits (no MuJoCo import); sim reads them from the MJCF.
  try:
    lo, hi = sim.joint_limits()
  except sim.ModelNotFoundError as e:  # pragma: no cover - data absent
    pytest.skip(f"menagerie Panda not found: {e}")
  np.testing.assert_allclose(lo, promp.PANDA_Q_MIN, atol=1e-6)
  np.testing.assert_allclose(hi, promp.PANDA_Q_MAX, atol=1e-6)


def test_home_pose_is_inside_the_limits_within_a_centiradian():
  # The research group's home pose sits on joint 4's lower limit (data README).
  q = np.asarray(sim.HOME_Q)
  assert np.all(q >= promp.PANDA_Q_MIN - 0.01) and np.all(q <= promp.PANDA_Q_MAX + 0.01)
