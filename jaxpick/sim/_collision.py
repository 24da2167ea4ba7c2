"""Collision detection between the Panda's capsules and the plant, the floor and itself.

Every collision geom of the derived model is a capsule or a sphere (a capsule of zero length),
plus the floor plane, so a contact test is the distance between two segments minus the radii
(the same quantity MuJoCo reports as ``contact.dist`` for capsule/sphere pairs; the test
``tests/sim/test_collision.py`` checks it against ``mujoco.mj_collision``).

Pairs checked (static, precomputed as index arrays):

- *plant*: the links from ``link3`` outwards, the hand and both fingers against every berry,
  stem, leaf and support geom;
- *floor*: the same arm geoms against the plane z = 0;
- *self*: the hand and fingers against ``link0``-``link2``, ``link7`` against ``link0``-``link2``
  and ``link6`` against ``link0``-``link1`` (pairs of non-adjacent links that can meet).
"""

from __future__ import annotations

import dataclasses
import functools

import jax
import jax.numpy as jnp
import numpy as np

from jaxpick.sim import _kinematics as K

DISTAL = ("link3", "link4", "link5", "link6", "link7", "hand")
SELF_PAIRS = (("hand", "link0"), ("hand", "link1"), ("hand", "link2"),
              ("link7", "link0"), ("link7", "link1"), ("link7", "link2"),
              ("link6", "link0"), ("link6", "link1"))
KINDS = ("berry", "stem", "leaf", "support")


@dataclasses.dataclass(frozen=True, eq=False)
class Geometry:
  """Capsules of the arm (in body frames) and of the plant (world frame), and the pairs.

  Attributes:
    arm_body: (na,) chain body index of each arm capsule.
    arm_p0, arm_p1: (na, 3) segment ends in the body frame; arm_r: (na,) radii.
    arm_names: geom names.
    env_p0, env_p1: (ne, 3) plant segments (world); env_r: (ne,); env_kind: (ne,) index into
      :data:`KINDS`; env_names.
    plant_pairs: (npp, 2) (arm index, env index); self_pairs: (nsp, 2) arm indices;
    floor_geoms: (nf,) arm indices tested against the floor.
  """
  arm_body: np.ndarray
  arm_p0: np.ndarray
  arm_p1: np.ndarray
  arm_r: np.ndarray
  arm_names: tuple[str, ...]
  env_p0: np.ndarray
  env_p1: np.ndarray
  env_r: np.ndarray
  env_kind: np.ndarray
  env_names: tuple[str, ...]
  plant_pairs: np.ndarray
  self_pairs: np.ndarray
  floor_geoms: np.ndarray


def _segment(m, g):
  """Segment ends (in the geom's parent frame) and radius of a capsule or sphere geom."""
  import mujoco
  r = K._model._quat_to_mat(m.geom_quat[g])
  c = m.geom_pos[g]
  if m.geom_type[g] == mujoco.mjtGeom.mjGEOM_SPHERE:
    return c.copy(), c.copy(), float(m.geom_size[g, 0])
  if m.geom_type[g] == mujoco.mjtGeom.mjGEOM_CAPSULE:
    h = m.geom_size[g, 1] * r[:, 2]
    return c - h, c + h, float(m.geom_size[g, 0])
  raise ValueError(f"jaxpick.sim: geom {mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, g)} is "
                   "neither a capsule nor a sphere")


def geometry_from_model(m) -> Geometry:
  """Reads the collision capsules of a derived model (arm + optional plant)."""
  import mujoco
  chain = K.chain_from_model(m)
  arm, env = [], []
  for g in range(m.ngeom):
    name = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, g) or f"geom{g}"
    if m.geom_type[g] == mujoco.mjtGeom.mjGEOM_PLANE:
      continue
    body = m.geom_bodyid[g]
    p0, p1, r = _segment(m, g)
    if body == 0:
      kind = name.split("_")[0]
      if kind not in KINDS:
        raise ValueError(f"jaxpick.sim: world geom {name!r} is not a plant part {KINDS}")
      env.append((name, p0, p1, r, KINDS.index(kind)))
    else:
      arm.append((name, body - 1, p0, p1, r))
  arm_names = tuple(a[0] for a in arm)
  body_of = [chain.names[a[1]] for a in arm]
  distal = [i for i, b in enumerate(body_of) if b in DISTAL]
  plant_pairs = np.array([(i, j) for i in distal for j in range(len(env))], np.int32).reshape(-1, 2)
  self_pairs = np.array([(i, j) for a, b in SELF_PAIRS for i, bi in enumerate(body_of) if bi == a
                         for j, bj in enumerate(body_of) if bj == b], np.int32).reshape(-1, 2)
  z3 = np.zeros((0, 3))
  return Geometry(
      arm_body=np.array([a[1] for a in arm], np.int32),
      arm_p0=np.array([a[2] for a in arm]), arm_p1=np.array([a[3] for a in arm]),
      arm_r=np.array([a[4] for a in arm]), arm_names=arm_names,
      env_p0=np.array([e[1] for e in env]) if env else z3,
      env_p1=np.array([e[2] for e in env]) if env else z3,
      env_r=np.array([e[3] for e in env]), env_kind=np.array([e[4] for e in env], np.int32),
      env_names=tuple(e[0] for e in env), plant_pairs=plant_pairs, self_pairs=self_pairs,
      floor_geoms=np.array(distal, np.int32))


def segment_distance(p0, p1, q0, q1):
  """Distance between segments [p0, p1] and [q0, q1] (..., 3), exact, degenerate-safe.

  References:
    Ericson (2005), "Real-Time Collision Detection", section 5.1.9.
  """
  d1, d2, r = p1 - p0, q1 - q0, p0 - q0
  a = jnp.sum(d1 * d1, -1)
  e = jnp.sum(d2 * d2, -1)
  f = jnp.sum(d2 * r, -1)
  c = jnp.sum(d1 * r, -1)
  b = jnp.sum(d1 * d2, -1)
  eps = jnp.asarray(1e-12, a.dtype)
  a_ok, e_ok = a > eps, e > eps
  sa, se = jnp.where(a_ok, a, 1.0), jnp.where(e_ok, e, 1.0)
  denom = a * e - b * b
  # General case (both segments proper), then clamp t and recompute s.
  s_gen = jnp.where(denom > eps * a * e, jnp.clip((b * f - c * e) / jnp.where(
      denom > eps * a * e, denom, 1.0), 0.0, 1.0), 0.0)
  t_gen = (b * s_gen + f) / se
  s_gen = jnp.where(t_gen < 0.0, jnp.clip(-c / sa, 0.0, 1.0),
                    jnp.where(t_gen > 1.0, jnp.clip((b - c) / sa, 0.0, 1.0), s_gen))
  t_gen = jnp.clip(t_gen, 0.0, 1.0)
  # Degenerate cases: a point against a segment, or two points.
  s = jnp.where(a_ok, jnp.where(e_ok, s_gen, jnp.clip(-c / sa, 0.0, 1.0)), 0.0)
  t = jnp.where(e_ok, jnp.where(a_ok, t_gen, jnp.clip(f / se, 0.0, 1.0)), 0.0)
  diff = (p0 + s[..., None] * d1) - (q0 + t[..., None] * d2)
  return jnp.sqrt(jnp.sum(diff * diff, -1))


def clearances(q: jax.Array, geom: Geometry) -> dict[str, jax.Array]:
  """Signed surface distances for one configuration q (7,).

  Returns:
    dict with ``plant`` (npp,), ``self`` (nsp,) and ``floor`` (nf,) distances in metres
    (negative: penetration).
  """
  dt = q.dtype
  xpos, xmat = K.body_poses(q)
  rb = xmat[geom.arm_body]
  pb = xpos[geom.arm_body]
  a0 = pb + jnp.einsum("nij,nj->ni", rb, jnp.asarray(geom.arm_p0, dt))
  a1 = pb + jnp.einsum("nij,nj->ni", rb, jnp.asarray(geom.arm_p1, dt))
  ar = jnp.asarray(geom.arm_r, dt)
  out = {}
  if len(geom.plant_pairs):
    i, j = geom.plant_pairs[:, 0], geom.plant_pairs[:, 1]
    e0, e1 = jnp.asarray(geom.env_p0, dt), jnp.asarray(geom.env_p1, dt)
    out["plant"] = (segment_distance(a0[i], a1[i], e0[j], e1[j]) - ar[i]
                    - jnp.asarray(geom.env_r, dt)[j])
  else:
    out["plant"] = jnp.zeros((0,), dt)
  i, j = geom.self_pairs[:, 0], geom.self_pairs[:, 1]
  out["self"] = segment_distance(a0[i], a1[i], a0[j], a1[j]) - ar[i] - ar[j]
  f = geom.floor_geoms
  out["floor"] = jnp.minimum(a0[f, 2], a1[f, 2]) - ar[f]
  return out


@functools.lru_cache(maxsize=8)
def geometry_for(scene_xml_text: str) -> Geometry:
  from jaxpick.sim import _model
  return geometry_from_model(_model.load_model(scene_xml_text))
