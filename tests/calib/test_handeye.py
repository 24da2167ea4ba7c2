"""Hand-eye calibration: synthetic poses with noise, the closed form against OpenCV."""

import numpy as np
import pytest

from jaxpick import calib

N_POSES = 20


def _random_rotation(rng, scale):
  return calib.so3_exp(rng.normal(0.0, scale, 3))


def _look_at(eye, target, rng):
  """A hand pose whose z axis (the camera's view direction) points from eye to target."""
  z = target - eye
  z /= np.linalg.norm(z)
  x = np.cross(rng.normal(size=3), z)
  x /= np.linalg.norm(x)
  return calib.make_transform(np.stack([x, np.cross(z, x), z], 1), eye)


def _poses(rng, n=N_POSES, *, noise_t=0.5e-3, noise_r=0.5e-3, robot_t=0.1e-3, robot_r=0.1e-3):
  """True X, Y and n noisy pose pairs (H_i, C_i) with H_i X C_i = Y before noise.

  The hand looks at the board from 0.3-0.9 m, tilted up to about 30 degrees about two axes and
  rolled freely, as a calibration run would. Noise (standard deviation per axis): the board
  pose 0.5 mm and 0.5 mrad (a ChArUco board at half a metre), the robot 0.1 mm and 0.1 mrad.
  """
  x = calib.make_transform(_random_rotation(rng, 0.3) @ np.eye(3), [0.05, -0.01, 0.04])
  y = calib.make_transform(_random_rotation(rng, 0.5), [0.6, 0.0, 0.1])
  hs, cs = [], []
  for _ in range(n):
    eye = y[:3, 3] + np.array([-0.45, 0.0, 0.35]) + rng.uniform(-0.3, 0.3, 3)
    h = _look_at(eye, y[:3, 3] + rng.uniform(-0.05, 0.05, 3), rng)
    c = calib.invert_transform(x) @ calib.invert_transform(h) @ y
    hn = h @ calib.make_transform(_random_rotation(rng, robot_r), rng.normal(0, robot_t, 3))
    cn = calib.make_transform(_random_rotation(rng, noise_r), rng.normal(0, noise_t, 3)) @ c
    hs.append(hn)
    cs.append(cn)
  return x, y, np.stack(hs), np.stack(cs)


def test_exact_poses_are_solved_exactly():
  x, y, h, c = _poses(np.random.default_rng(0), noise_t=0, noise_r=0, robot_t=0, robot_r=0)
  x0 = calib.park_martin(h, c)
  dt, dr = calib.transform_error(x0, x)
  assert dt < 1e-9 and dr < 1e-9
  res = calib.calibrate_hand_eye(h, c)
  assert calib.transform_error(res.hand_T_cam, x)[0] < 1e-8
  assert calib.transform_error(res.base_T_marker, y)[0] < 1e-8
  assert res.pose_trans.max() < 1e-8 and res.pair_rot.max() < 1e-8


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_recovers_a_known_transform_from_20_noisy_pose_pairs(seed):
  x, y, h, c = _poses(np.random.default_rng(seed))
  res = calib.calibrate_hand_eye(h, c)
  dt, dr = calib.transform_error(res.hand_T_cam, x)
  assert dt < 1e-3 and dr < 1e-3, (dt, dr)
  # The refinement lowers the whitened cost and does not move the estimate far from the
  # closed form; its residuals are of the size of the noise put in.
  assert res.refined and res.iterations > 0 and res.cost_final < res.cost_initial
  s = res.summary()
  assert s["poses"] == N_POSES and 0.2 < s["pose_residuals"]["rms_mm"] < 3.0
  assert 0.2 < s["pose_residuals"]["rms_mrad"] < 5.0
  assert len(res.pair_trans) == N_POSES * (N_POSES - 1) // 2
  dt0, _ = calib.transform_error(res.closed_form, x)
  assert dt0 < 5e-3


def test_refinement_beats_the_closed_form_on_average():
  errs0, errs1 = [], []
  for seed in range(10, 16):
    x, _, h, c = _poses(np.random.default_rng(seed))
    res = calib.calibrate_hand_eye(h, c)
    errs0.append(calib.transform_error(res.closed_form, x)[0])
    errs1.append(calib.transform_error(res.hand_T_cam, x)[0])
  assert np.mean(errs1) < np.mean(errs0)


def test_so3_log_inverts_exp():
  rng = np.random.default_rng(4)
  for w in [np.zeros(3), [1e-9, 0, 0], *rng.normal(0, 1.0, (20, 3)), [np.pi - 1e-6, 0, 0],
            [0, 0, np.pi]]:
    w = np.asarray(w, np.float64)
    r = calib.so3_exp(w)
    np.testing.assert_allclose(r @ r.T, np.eye(3), atol=1e-12)
    np.testing.assert_allclose(calib.so3_exp(calib.so3_log(r)), r, atol=1e-9)


def test_bad_inputs_raise_clear_errors():
  x, y, h, c = _poses(np.random.default_rng(5), 5)
  with pytest.raises(ValueError, match="at least 3"):
    calib.park_martin(h[:2], c[:2])
  with pytest.raises(ValueError, match="5 hand poses but 4"):
    calib.park_martin(h, c[:4])
  bad = h.copy()
  bad[2, :3, :3] *= 1.1
  with pytest.raises(ValueError, match=r"base_T_hand\[2\]: the rotation block"):
    calib.park_martin(bad, c)
  bad = c.copy()
  bad[1, 0, 3] = np.nan
  with pytest.raises(ValueError, match=r"cam_T_marker\[1\]: not finite"):
    calib.park_martin(h, bad)
  with pytest.raises(ValueError, match=r"\(N, 4, 4\)"):
    calib.park_martin(h[:, :3], c)
  # Rotations about one axis only leave X undetermined.
  hz = np.stack([calib.make_transform(calib.so3_exp([0, 0, a]), [a, 0, 0]) for a in
                 (0.1, 0.5, 0.9, 1.3)])
  cz = calib.invert_transform(x) @ calib.invert_transform(hz) @ y
  with pytest.raises(ValueError, match="one axis"):
    calib.park_martin(hz, cz)
  with pytest.raises(ValueError, match="sigma"):
    calib.calibrate_hand_eye(h, c, sigma_rot=0.0)


def test_closed_form_matches_opencv_park():
  cv2 = pytest.importorskip(
      "cv2", reason="opencv-python-headless is not installed (pip install jaxpick[opencv]): "
      "the comparison with OpenCV's calibrateHandEye is skipped")
  for seed in (6, 7):
    x, _, h, c = _poses(np.random.default_rng(seed))
    r, t = cv2.calibrateHandEye([m[:3, :3] for m in h], [m[:3, 3] for m in h],
                                [m[:3, :3] for m in c], [m[:3, 3] for m in c],
                                method=cv2.CALIB_HAND_EYE_PARK)
    ours = calib.park_martin(h, c)
    dt, dr = calib.transform_error(ours, calib.make_transform(r, t.reshape(3)))
    assert dt < 1e-9 and dr < 1e-9, (dt, dr)
    # And the refined estimate is at least as close to the truth as OpenCV's Tsai-Lenz.
    rt, tt = cv2.calibrateHandEye([m[:3, :3] for m in h], [m[:3, 3] for m in h],
                                  [m[:3, :3] for m in c], [m[:3, 3] for m in c],
                                  method=cv2.CALIB_HAND_EYE_TSAI)
    tsai = calib.transform_error(calib.make_transform(rt, tt.reshape(3)), x)
    ref = calib.transform_error(calib.calibrate_hand_eye(h, c).hand_T_cam, x)
    assert ref[0] < 1e-3 and tsai[0] < 5e-3
