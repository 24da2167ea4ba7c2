"""Plan a validated Franka reach from one camera frame (the ``jaxpick-plan`` command).

  python scripts/plan_pick.py --detections det.json --image-id 12 --depth depth.png \
      --camera intrinsics.json --hand-eye hand_eye.json --joints "q1,...,q7" \
      --scheduler gat:runs/gat --out plan/

See ``docs/robot.md``; ``--help`` lists every option.
"""

from jaxpick.cli.plan import main

if __name__ == "__main__":
  raise SystemExit(main())
