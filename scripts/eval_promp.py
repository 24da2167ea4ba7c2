"""Evaluates ProMPs on the lab's real distributions and on (simulated) demonstrations.

Usage:
  .venv/bin/python scripts/eval_promp.py [--data ../shared/data/franka_rtp_promp]
      [--demos runs/demos/demos.npz] [--out runs/promp] [--no-validate]

Writes ``<out>/report.json`` and PNG plots; prints a summary. The work is done by
:func:`jaxpick.promp.report.promp_report`.
"""

import argparse
import json

from jaxpick.promp.report import promp_report


def main(argv=None):
  ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
  ap.add_argument("--data", default=None, help="franka_rtp_promp folder (default: bundled)")
  ap.add_argument("--demos", default=None, help="demonstration .npz (default: "
                  "runs/demos/demos.npz if it exists)")
  ap.add_argument("--out", default="runs/promp")
  ap.add_argument("--seed", type=int, default=0)
  ap.add_argument("--samples", type=int, default=64, help="samples per target")
  ap.add_argument("--no-validate", action="store_true", help="skip the simulation check")
  a = ap.parse_args(argv)
  rep = promp_report(a.data, a.demos, a.out, seed=a.seed, num_samples=a.samples,
                     validate_fn=None if a.no_validate else "auto")
  lab = rep["lab_joint_space"]
  print(f"backend {rep['backend']} ({rep['device']}), {rep['seconds']:.1f} s")
  print(f"lab joint-space files: {lab['num_sound']} sound, {lab['num_corrupt']} corrupt "
        f"{sorted(lab['corrupt'], key=int)}")
  for k in ("start_pose", "end_pose"):
    print(f"  {k} mean: " + " ".join(f"{v:+.2f}" for v in lab[k]["mean"]))
  print(f"  samples inside the joint limits: {lab['fraction_samples_within_joint_limits']:.3f}"
        f" (per joint {[round(v, 3) for v in lab['fraction_samples_within_joint_limits_per_joint']]})")
  for part in ("lab_resampled", "sim_demos"):
    if part not in rep:
      continue
    r = rep[part]
    c, k = r["coupling"], r["conditioning"]
    print(f"{part}: {r['num_demos']} demos, {r['num_targets']} targets")
    print(f"  reconstruction RMSE mean {r['reconstruction_rmse_rad']['mean']:.2e} rad, "
          f"max {r['reconstruction_rmse_rad']['max']:.2e}")
    print(f"  KL(LOO || full) weight space median {r['loo_kl_full']['median']:.3f}, "
          f"trajectory steps median {r['loo_kl_full_trajectory_steps']['median']:.3f}")
    print(f"  coupling: KL(full || per-DoF) median {c['kl_full_vs_per_dof']['median']:.3f}; "
          f"held-out log-lik gain median {c['heldout_loglik_gain_full_minus_per_dof']['median']:.2f}"
          f"; nearest-demo RMSE of samples full {c['sample_nearest_demo_rmse_full']['mean']:.4f}"
          f" vs per-DoF {c['sample_nearest_demo_rmse_per_dof']['mean']:.4f} rad")
    print(f"  conditioning on the held-out final pose: end error max "
          f"{k['final_config_error_max_rad']['max']:.2e} rad; held-out RMSE "
          f"{k['heldout_rmse_conditioned_rad']['mean']:.4f} (conditioned) vs "
          f"{k['heldout_rmse_unconditioned_rad']['mean']:.4f} rad")
    if "validation" in r:
      v = r["validation"]
      print(f"  validation: success of samples {v['success_rate_samples']:.3f}, mean "
            f"trajectory {v['success_rate_mean_trajectory']:.3f}")
  print(f"validation hook: {rep['validation_hook']}")
  print(f"report: {a.out}/report.json")
  return rep


if __name__ == "__main__":
  main()
