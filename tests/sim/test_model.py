"""Model search and the derived MJX-friendly Panda."""

import mujoco
import numpy as np
import pytest
from hypothesis import given, strategies as st
from hypothesis.extra import numpy as hnp

from jaxpick import sim
from jaxpick.sim import _model


def test_search_explicit_env_and_error(menagerie, tmp_path, monkeypatch):
  assert sim.menagerie_path(menagerie) == menagerie
  assert sim.menagerie_path(menagerie.parent) == menagerie  # a menagerie root works too
  monkeypatch.setenv(_model.ENV_VAR, str(menagerie.parent))
  assert sim.menagerie_path() == menagerie
  with pytest.raises(sim.ModelNotFoundError, match="explicit path"):
    sim.menagerie_path(tmp_path)


def test_error_lists_every_place(tmp_path, monkeypatch):
  monkeypatch.setenv(_model.ENV_VAR, str(tmp_path / "nope"))
  monkeypatch.setenv("MENAGERIE_ROOT", str(tmp_path / "cache"))
  monkeypatch.setattr(_model._paths, "data_root", lambda required=False: tmp_path / "data")
  with pytest.raises(sim.ModelNotFoundError) as e:
    sim.menagerie_path()
  msg = str(e.value)
  for where in ("nope", "cache", str(tmp_path / "data" / "mujoco_menagerie"), _model.ENV_VAR):
    assert where in msg


def test_derived_model(menagerie):
  m = mujoco.MjModel.from_xml_path(str(sim.model_path()))
  assert (m.nq, m.nv, m.nu, m.nmesh) == (7, 7, 7, 0)
  assert np.all(m.geom_type[1:] == int(mujoco.mjtGeom.mjGEOM_CAPSULE))
  assert m.opt.integrator == mujoco.mjtIntegrator.mjINT_IMPLICITFAST
  assert m.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_CONTACT
  assert not m.actuator_forcelimited.any()
  assert mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, sim.EE_NAME) >= 0
  # Same inertias and joint ranges as the menagerie model.
  full = mujoco.MjModel.from_xml_path(str(menagerie / "panda.xml"))
  np.testing.assert_allclose(m.jnt_range, full.jnt_range[:7])
  for b in ("link1", "link4", "link7"):
    np.testing.assert_allclose(m.body(b).mass, full.body(b).mass)
    np.testing.assert_allclose(m.body(b).pos, full.body(b).pos)


def test_capsules_contain_link_meshes(menagerie):
  """Every collision-mesh vertex of every link lies inside that link's capsule."""
  full = mujoco.MjModel.from_xml_path(str(menagerie / "panda.xml"))
  caps = _model._fitted_capsules(str(menagerie / "panda.xml"))
  for g in range(full.ngeom):
    if full.geom_type[g] != mujoco.mjtGeom.mjGEOM_MESH or full.geom_group[g] != 3:
      continue
    body = full.body(full.geom_bodyid[g]).name
    if body not in caps:
      continue
    mid = full.geom_dataid[g]
    v = full.mesh_vert[full.mesh_vertadr[mid]:full.mesh_vertadr[mid] + full.mesh_vertnum[mid]]
    v = v @ _model._quat_to_mat(full.geom_quat[g]).T + full.geom_pos[g]
    p0, p1, r = caps[body][0]
    d = p1 - p0
    s = np.clip((v - p0) @ d / max(d @ d, 1e-12), 0, 1)
    dist = np.linalg.norm(v - (p0 + s[:, None] * d), axis=1)
    assert dist.max() <= r + 1e-9, body


@given(hnp.arrays(np.float64, st.tuples(st.integers(2, 40), st.just(3)),
                  elements=st.floats(-1, 1)))
def test_fit_capsule_contains_points(points):
  p0, p1, r = _model.fit_capsule(points)
  d = p1 - p0
  s = np.clip((points - p0) @ d / max(d @ d, 1e-12), 0, 1)
  assert np.linalg.norm(points - (p0 + s[:, None] * d), axis=1).max() <= r + 1e-9


def test_make_cluster_density_options():
  base = sim.make_cluster(2)
  np.testing.assert_array_equal(base.berries, sim.make_cluster(2, min_spacing=0.035,
                                                               depth_range=0.02).berries)
  dense = sim.make_cluster(2, min_spacing=0.031, depth_range=0.06, spread=0.6, front_leaves=3)
  d = np.linalg.norm(dense.berries[:, None] - dense.berries[None], axis=-1)
  assert d[~np.eye(20, dtype=bool)].min() > 0.031
  assert np.ptp(dense.berries[:, 0]) > np.ptp(base.berries[:, 0])  # deeper
  assert np.ptp(dense.berries[:, 1]) < np.ptp(base.berries[:, 1])  # narrower
  assert len(dense.leaves) == len(base.leaves) + 3
  assert np.all(dense.leaves[-3:, :, 0].max(1) < dense.berries[:, 0].min())  # in front
  with pytest.raises(ValueError, match="min_spacing"):
    sim.make_cluster(0, min_spacing=0.02)
  with pytest.raises(ValueError, match="could not place"):
    sim.make_cluster(0, n_berries=200, spread=0.3)
