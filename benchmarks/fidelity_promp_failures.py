"""Why task-space samples fail validation: the failing samples of two targets of
benchmarks/fidelity_promp.py (cluster 2, berries 4 and 5; same demos, keys and settings).

  python benchmarks/fidelity_promp_failures.py

Prints per failing sample: collisions and clearances, joint-limit excursion, peak joint
velocity (rad/s), acceleration, torque ratio, tracking error and final distance.
"""
import jax, numpy as np
from jaxpick import pipeline, sim
demos = sim.make_demos(key=jax.random.fold_in(jax.random.key(0), 0), n_per_target=5, n_berries=8)
lib = pipeline.fit_library(demos, space="task")
th = sim.Thresholds()
print(th)
for c, b in [(2, 4), (2, 5)]:
  plant = sim.make_cluster(c, 8)
  qv = pipeline.view_configuration(plant.berries)
  key = jax.random.fold_in(jax.random.fold_in(jax.random.key(0), 1), c * 1000 + b)
  plan = pipeline.plan_reach_task(lib, plant.berries[b], q_start=qv, key=key, plant=plant,
                                  num_samples=16, backend="mujoco")
  r = plan.result
  bad = ~r["success"]
  print(c, b, "fail", bad.sum(), "collision", r["collision"][bad].sum(),
        "minclr plant", np.round(r["min_clearance_plant"][bad], 4),
        "self", np.round(r["min_clearance_self"][bad], 4),
        "floor", np.round(r["min_clearance_floor"][bad],4))
  print(" jl", np.round(r["joint_limit_violation"][bad], 4),
        "vel", np.round(r["peak_velocity"][bad].max(1), 2),
        "acc", np.round(r["peak_acceleration"][bad].max(1), 1),
        "torque", np.round(r["peak_torque_ratio"][bad], 2),
        "track", np.round(r["tracking_error"][bad], 3),
        "fd", np.round(r["final_distance"][bad], 4))
