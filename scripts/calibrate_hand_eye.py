"""Eye-in-hand calibration from recorded pose pairs: writes the hand-eye file jaxpick-plan reads.

  python scripts/calibrate_hand_eye.py --poses poses.json --out hand_eye.json

The poses file format is in ``jaxpick.robot.load_pose_pairs`` (joint angles, base_T_hand or
franka_ros O_T_EE; board poses as 4 x 4 or OpenCV rvec/tvec). Prints the residuals.
"""

import argparse
import json
import sys

from jaxpick import calib, robot
from jaxpick.data import DatasetError


def main(argv=None) -> int:
  p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
  p.add_argument("--poses", required=True)
  p.add_argument("--out", required=True)
  p.add_argument("--sigma-trans", type=float, default=calib.DEFAULT_SIGMA_TRANS,
                 help="board pose translation noise, m (weighs the refinement)")
  p.add_argument("--sigma-rot", type=float, default=calib.DEFAULT_SIGMA_ROT,
                 help="board pose rotation noise, rad")
  p.add_argument("--no-refine", action="store_true", help="the Park-Martin closed form only")
  a = p.parse_args(argv)
  try:
    h, c = robot.load_pose_pairs(a.poses)
    res = calib.calibrate_hand_eye(h, c, refine=not a.no_refine, sigma_trans=a.sigma_trans,
                                   sigma_rot=a.sigma_rot)
  except (DatasetError, ValueError) as e:
    print(f"calibrate_hand_eye: error: {e}", file=sys.stderr)
    return 1
  s = res.summary()
  robot.save_hand_eye(a.out, res.hand_T_cam, extra={
      "base_T_marker": res.base_T_marker.tolist(), "residuals": s, "poses_file": a.poses})
  print(json.dumps(s, indent=1))
  print(f"wrote {a.out}")
  return 0


if __name__ == "__main__":
  raise SystemExit(main())
