"""Box geometry of the source method: box-to-box distance and overlap fraction.

All functions take COCO boxes ``[x, y, w, h]`` (pixels, (x, y) the top-left corner, y down) as
the last axis and broadcast over leading axes. They are pure ``jax.numpy`` (jit-able,
vmappable) and accept NumPy arrays too.
"""

from __future__ import annotations

import jax.numpy as jnp

from jaxpick.types import Array, ArrayLike

# cos(alpha) at which the source switches from the horizontal to the vertical form.
_COS_SWITCH = 0.5


def box_centres(boxes: ArrayLike) -> Array:
  """Centres ``(x + w/2, y + h/2)`` of ``(..., 4)`` COCO boxes, shape ``(..., 2)``."""
  boxes = jnp.asarray(boxes)
  return boxes[..., :2] + boxes[..., 2:] / 2


def box_distance(a: ArrayLike, b: ArrayLike) -> Array:
  """Distance between two boxes along the line joining their centres (the source's rule).

  With centre offsets ``X = |xc_b - xc_a|``, ``Y = |yc_b - yc_a|``, hypotenuse
  ``H = sqrt(X^2 + Y^2)`` and ``cos(alpha) = X / H``:

  .. math::  D = H - \\frac{w_a/2}{\\cos\\alpha} - \\frac{w_b/2}{\\cos\\alpha}
             \\quad (\\cos\\alpha > 1/2),

  i.e. the centre distance minus the half-widths projected on the joining line. Like the
  source (``utils/edges.py``), when the line is steeper than 60 degrees (``cos(alpha) <= 1/2``,
  where ``(w/2)/cos`` would exceed the full width) the half-widths are divided by
  ``sin(alpha) = Y / H`` instead; the source uses the widths in both branches, and so do we.

  Degenerate cases, chosen so that nothing is NaN or infinite (the source divides by zero):

  - vertically aligned centres (``X = 0``): ``cos = 0``, the ``sin`` branch with ``sin = 1``,
    ``D = Y - (w_a + w_b)/2``;
  - coincident centres (``H = 0``): ``D = -(w_a + w_b)/2``, the limit of the vertical case.

  The formula is written ``H - (w_a + w_b) / 2 / c`` so that ``box_distance(a, b)`` and
  ``box_distance(b, a)`` are bitwise equal (ties between mutual nearest neighbours are exact).
  ``D <= H`` always; ``D < 0`` for overlapping boxes.

  Args:
    a, b: ``(..., 4)`` COCO boxes, broadcast against each other.

  Returns:
    ``(...)`` distances in pixels, dtype of the inputs.

  References:
    C. Bigi et al., strawberry picking order prediction (2023), ``utils/edges.py:min_str_dist``.
  """
  a = jnp.asarray(a)
  b = jnp.asarray(b)
  d = box_centres(b) - box_centres(a)
  dx = jnp.abs(d[..., 0])
  dy = jnp.abs(d[..., 1])
  hyp2 = dx * dx + dy * dy
  nonzero = hyp2 > 0
  # The double where keeps gradients finite at coincident centres (d sqrt(0) is infinite).
  safe_hyp = jnp.sqrt(jnp.where(nonzero, hyp2, 1))
  hyp = jnp.where(nonzero, safe_hyp, 0)
  cos = jnp.where(nonzero, dx / safe_hyp, 0)
  sin = jnp.where(nonzero, dy / safe_hyp, 1)
  proj = jnp.where(cos > _COS_SWITCH, cos, sin)
  half = (a[..., 2] + b[..., 2]) / 2
  return hyp - half / proj


def pairwise_box_distance(boxes: ArrayLike) -> Array:
  """``(n, n)`` matrix of :func:`box_distance` between all pairs of ``(n, 4)`` boxes."""
  boxes = jnp.asarray(boxes)
  return box_distance(boxes[:, None, :], boxes[None, :, :])


def intersection_area(a: ArrayLike, b: ArrayLike) -> Array:
  """Area of the intersection of two ``(..., 4)`` COCO boxes (0 when disjoint)."""
  a = jnp.asarray(a)
  b = jnp.asarray(b)
  ix = jnp.minimum(a[..., 0] + a[..., 2], b[..., 0] + b[..., 2]) - jnp.maximum(a[..., 0], b[..., 0])
  iy = jnp.minimum(a[..., 1] + a[..., 3], b[..., 1] + b[..., 3]) - jnp.maximum(a[..., 1], b[..., 1])
  return jnp.maximum(ix, 0) * jnp.maximum(iy, 0)


def overlap_fraction(a: ArrayLike, b: ArrayLike) -> Array:
  """Fraction of box ``a``'s own area covered by box ``b``: ``|a & b| / |a|``, in [0, 1].

  Not symmetric. A box of zero area gives 0 (nothing of it can be covered).
  """
  a = jnp.asarray(a)
  area = a[..., 2] * a[..., 3]
  inter = intersection_area(a, b)
  return jnp.where(area > 0, inter / jnp.where(area > 0, area, 1), 0)


def pairwise_overlap_fraction(boxes: ArrayLike) -> Array:
  """``(n, n)`` matrix ``F[i, j]`` = fraction of box i covered by box j."""
  boxes = jnp.asarray(boxes)
  return overlap_fraction(boxes[:, None, :], boxes[None, :, :])
