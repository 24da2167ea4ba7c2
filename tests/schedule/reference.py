"""Float64 references written the slow way (Python loops), shared by the schedule tests."""

import math


def ref_distance(a, b):
  """The source's rule in float64 Python (utils/edges.py), with the documented degenerate cases."""
  xa, ya = a[0] + a[2] / 2, a[1] + a[3] / 2
  xb, yb = b[0] + b[2] / 2, b[1] + b[3] / 2
  hyp = math.hypot(xb - xa, yb - ya)
  if hyp == 0:
    return -(a[2] + b[2]) / 2
  cos = abs(xb - xa) / hyp
  if cos > 0.5:
    return hyp - a[2] / 2 / cos - b[2] / 2 / cos
  sin = abs(yb - ya) / hyp
  return hyp - a[2] / 2 / sin - b[2] / 2 / sin


def ref_overlap(a, b):
  ix = max(0.0, min(a[0] + a[2], b[0] + b[2]) - max(a[0], b[0]))
  iy = max(0.0, min(a[1] + a[3], b[1] + b[3]) - max(a[1], b[1]))
  return ix * iy / (a[2] * a[3])
