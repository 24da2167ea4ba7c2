"""Tests of the lab JSON reader/writer and of corrupt-entry detection."""

import json

import jax.numpy as jnp
import numpy as np
import pytest

from jaxpick import promp
from jaxpick._paths import data_path
from jaxpick.data import DatasetWarning


def _real_folder(space="joint"):
  folder = data_path("franka_rtp_promp", f"{space}_space", required=False)
  if folder is None:
    pytest.skip("../shared/data/franka_rtp_promp is absent: real-data ProMP tests skipped "
                "(set $JAXPICK_DATA to the data folder)")
  return folder


def _sound_entries(rng, d=7):
  """A plausible joint-space file: mean trajectories inside the joint range."""
  phi = promp.basis_matrix_np()
  mid = 0.5 * (promp.PANDA_Q_MIN + promp.PANDA_Q_MAX)
  mean = np.linalg.lstsq(phi, np.tile(mid, (100, 1)) + 0.1 * np.sin(np.linspace(0, 3, 100))
                         [:, None], rcond=None)[0].T
  v = rng.normal(size=(d, 8))
  v /= np.linalg.norm(v, axis=1, keepdims=True)
  return promp.to_lab_entries(mean, rng.uniform(1, 10, d), v)


def test_round_trip(tmp_path):
  rng = np.random.default_rng(0)
  entries = _sound_entries(rng)
  rec = promp.parse_entries(entries)
  path = promp.write_lab_promp(tmp_path / "joint_space" / "3.json", rec.mean, rec.s1, rec.v1)
  back = promp.read_lab_promp(path)
  assert back.name == "3" and back.space == "joint"
  np.testing.assert_array_equal(back.mean, rec.mean)
  np.testing.assert_array_equal(back.s1, rec.s1)
  np.testing.assert_array_equal(back.v1, rec.v1)
  assert json.loads(path.read_text()) == entries


def test_distribution_round_trip_through_lab_format():
  rng = np.random.default_rng(1)
  rec = promp.parse_entries(_sound_entries(rng))
  dist = rec.distribution(jnp.float32)
  assert dist.mean.shape == (56,) and dist.cov.shape == (56, 56)
  mean, s1, v1 = promp.lab_format_from_distribution(dist, 7)
  np.testing.assert_allclose(mean, rec.mean, rtol=1e-6)
  np.testing.assert_allclose(s1, rec.s1, rtol=1e-5)
  np.testing.assert_allclose(np.abs((v1 * rec.v1).sum(1)), 1.0, rtol=1e-5)  # up to sign


@pytest.mark.parametrize("mutate,msg", [
    (lambda e: e[2]["mean_vector"].__setitem__(3, float("nan")),
     "DoF 3: mean_vector has non-finite"),
    (lambda e: e[0]["covariance_vector"].__setitem__(0, float("inf")),
     "DoF 1: covariance_vector has non-finite"),
    (lambda e: e[4]["mean_vector"].pop(), "DoF 5: mean_vector has 7 values"),
    (lambda e: e[1]["covariance_vector"].pop(), "DoF 2: covariance_vector has 8 values"),
    (lambda e: e.pop(), "6 entries, expected 7"),
    (lambda e: e[0].pop("mean_vector"), "DoF 1: not a dict"),
    (lambda e: e[6]["covariance_vector"].__setitem__(0, -2.0), "DoF 7: negative singular value"),
    (lambda e: [x.__setitem__("mean_vector", list(e[0]["mean_vector"])) for x in e], "identical"),
    (lambda e: e[3].__setitem__("mean_vector", [x + 2.0 for x in e[3]["mean_vector"]]),
     "DoF 4: mean trajectory"),
])
def test_corrupt_entries_are_reported(tmp_path, mutate, msg):
  rng = np.random.default_rng(2)
  entries = _sound_entries(rng)
  assert promp.check_entries(entries) == []
  mutate(entries)
  path = tmp_path / "bad.json"
  path.write_text(json.dumps(entries))
  with pytest.raises(promp.CorruptProMPError, match=msg) as info:
    promp.read_lab_promp(path, space="joint")
  assert str(path) in str(info.value)


def test_invalid_json_and_non_list(tmp_path):
  (tmp_path / "a.json").write_text("[{")
  with pytest.raises(promp.CorruptProMPError, match="invalid JSON"):
    promp.read_lab_promp(tmp_path / "a.json")
  (tmp_path / "b.json").write_text("{}")
  with pytest.raises(promp.CorruptProMPError, match="expected a list"):
    promp.read_lab_promp(tmp_path / "b.json")


def test_task_space_has_no_joint_range_check():
  rng = np.random.default_rng(3)
  entries = _sound_entries(rng)
  entries[3]["mean_vector"] = [x + 2.0 for x in entries[3]["mean_vector"]]
  assert promp.check_entries(entries, space="task") == []


def test_writer_refuses_non_finite(tmp_path):
  with pytest.raises(ValueError, match="non-finite"):
    promp.write_lab_promp(tmp_path / "x.json", np.full((7, 8), np.nan), np.ones(7),
                          np.ones((7, 8)))


def test_real_joint_files_corrupt_ones_are_reported():
  folder = _real_folder("joint")
  files = sorted(folder.glob("*.json"))
  assert len(files) == 100
  # Independent check of the known corruption: all seven mean vectors equal.
  identical = set()
  for f in files:
    means = np.array([e["mean_vector"] for e in json.loads(f.read_text())])
    if np.all(means == means[0]):
      identical.add(f.stem)
  with pytest.warns(DatasetWarning, match="skipped 5 of 100 ProMP files"):
    s = promp.load_lab_promps(folder, space="joint")
  assert s.num_files == 100
  assert set(s.corrupt) == identical and len(identical) == 5
  assert all(any("identical" in p for p in s.corrupt[k]) for k in identical)
  # The sound files start at the robot's home pose (README) and stay in the joint range.
  mean, _, _ = s.stacked()
  phi = promp.basis_matrix_np()
  traj = np.einsum("tb,fdb->ftd", phi, mean)
  home = np.array([-0.09, -1.60, 0.02, -3.07, -0.04, 2.90, 0.87])
  assert np.abs(traj[:, 0] - home).max() < 0.1
  assert np.all(traj >= promp.PANDA_Q_MIN - promp.DEFAULT_LIMIT_MARGIN)
  assert np.all(traj <= promp.PANDA_Q_MAX + promp.DEFAULT_LIMIT_MARGIN)


def test_real_task_files_load():
  s = promp.load_lab_promps(_real_folder("task"), space="task")
  assert s.num_files == 95
  for rec in s.sound:
    assert rec.mean.shape == (7, 8) and np.all(np.isfinite(rec.mean))
