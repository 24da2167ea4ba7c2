"""A two-view figure of a simulated cluster, the arm's capsules and the demonstrations."""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np

from jaxpick import sim
from jaxpick.reports import _plots


def plot_cluster(demos: dict, cluster_id: int, path: str, every: int = 10) -> None:
  """Side (x-z) and top (x-y) views of cluster ``cluster_id``: plant, the arm's capsules at home
  and at one goal, tcp paths of every ``every``-th demonstration and all pre-grasp goals."""
  plt = _plots.plt()
  sc = sim.make_cluster(cluster_id)
  geom = sim.geometry_for(sim.scene_xml(sc))

  def segments(q):
    xpos, xmat = (np.asarray(a) for a in sim.body_poses(jnp.asarray(q, jnp.float32)))
    b = geom.arm_body
    return (xpos[b] + np.einsum("nij,nj->ni", xmat[b], geom.arm_p0),
            xpos[b] + np.einsum("nij,nj->ni", xmat[b], geom.arm_p1), geom.arm_r)

  sel = np.flatnonzero(demos["cluster_id"] == cluster_id)
  fig, axes = plt.subplots(1, 2, figsize=(12, 5.2))
  for ax, (i, j, lab) in zip(axes, [(0, 2, ("x (m)", "z (m)")), (0, 1, ("x (m)", "y (m)"))]):
    goal_q = demos["q"][sel[0], demos["length"][sel[0]] - 1]
    for q, col in ((sim.HOME_Q, "0.6"), (goal_q, "tab:blue")):
      for p0, p1, r in zip(*segments(q)):
        ax.plot([p0[i], p1[i]], [p0[j], p1[j]], "-", color=col, lw=r * 250, alpha=0.35,
                solid_capstyle="round")
    for s in sc.support:
      ax.plot(s[:, i], s[:, j], "-", color="saddlebrown", lw=4)
    for s in sc.stems:
      ax.plot(s[:, i], s[:, j], "-", color="green", lw=1)
    for s in sc.leaves:
      ax.plot(s[:, i], s[:, j], "-", color="darkgreen", lw=8, alpha=0.5, solid_capstyle="round")
    ax.scatter(sc.berries[:, i], sc.berries[:, j], s=60, color="crimson", zorder=3,
               label="berries")
    for k in sel[::every]:
      x = demos["x"][k, :demos["length"][k]]
      ax.plot(x[:, i], x[:, j], "-", lw=0.8, color="tab:orange", alpha=0.8)
    ax.scatter(demos["goal_pos"][sel, i], demos["goal_pos"][sel, j], s=6, color="k", zorder=4,
               label="pre-grasp goals")
    ax.set_xlabel(lab[0])
    ax.set_ylabel(lab[1])
    ax.set_aspect("equal")
    ax.grid(alpha=0.3)
  axes[0].set_title(f"cluster {cluster_id}, side view: arm capsules at home (grey), "
                    "at a goal (blue)")
  axes[1].set_title(f"top view: tcp paths of every {every}th demonstration (orange)")
  axes[0].legend(loc="lower left", fontsize=8)
  _plots.save(fig, path, dpi=110)
