"""The d-PMP network: a CNN encoder over the eye-in-hand image with the target as a box channel,
and a head that outputs a ProMP weight distribution with the joints coupled.

Input of one (view, target) sample, (H, W, C + 1) (:func:`view_inputs`, :func:`box_masks`):

- RGB, ``rgb / 255 - 0.5`` (3 channels);
- depth, ``(min(depth, 1.5 m) - 0.6) / 0.3`` (1);
- geometry (3, :data:`GEOMETRY`): ``"points"``, the base-frame point of every pixel,
  ``p = t + depth R K^-1 [u, v, 1]^T`` with ``base_T_cam = [R | t]`` at the view's joint
  angles, standardised (``(p - (0.6, 0, 0.5)) / 0.2``); ``"rays"``, the ray ``R K^-1 [u, v, 1]``
  only; ``"none"``, no geometry channels. This is the calibrated camera the robot has at run
  time (:func:`jaxpick.sim.box_to_target` uses the same), computed from the depth image and
  the view's joint angles; nothing else about the target is given;
- the target's box as a channel: the fraction of each pixel covered by the box (so boxes of a
  few pixels keep their sub-pixel position).

The encoder (:class:`ImageEncoder`) average-pools the input by ``input_pool`` (2 by default:
128 x 72), then applies a stack of 3 x 3 stride-2 convolutions (ReLU). Its
output for a sample is the box-weighted mean of every level's feature map (the box mask
area-pooled to each level), the box-weighted mean of the input channels, and the global mean
of the last level (context): a box-attention pooling, the crop of the target without a crop.
The head is :class:`jaxpick.promp.deep.DeepProMP` (an MLP) on that vector: mean (K), a
low-rank factor F (K x r) and log variances s (K), K = 7 x 8, and

  ``Sigma = F F^T + diag(exp(s))`` (joint-coupled) or
  ``Sigma = M o (F F^T) + diag(exp(s))``, ``M = kron(I_7, 1_{8x8})`` (the per-DoF variant).

Both are positive definite (the Hadamard product of two PSD matrices is PSD: Schur).

References:
  The source's d-PMP (image -> ProMP weight distribution, trained with a Gaussian KL);
  Liu et al. (2018), "An intriguing failing of convolutional neural networks and the
  CoordConv solution" (coordinate channels).
"""

from __future__ import annotations

from collections.abc import Sequence

import flax.linen as nn
import jax
import jax.numpy as jnp
import numpy as np

from jaxpick.promp import DEFAULT_NUM_BASIS, WeightDistribution, block_mask
from jaxpick.promp.deep import DeepProMP

GEOMETRY = ("points", "rays", "none")
DEPTH_CLIP = 1.5
POINT_CENTRE = np.array([0.6, 0.0, 0.5])
POINT_SCALE = 0.2


def num_input_channels(geometry: str) -> int:
  """Channels of :func:`view_inputs` (the box channel not counted)."""
  return 4 if geometry == "none" else 7


def view_inputs(image, depth, cam_pose, intrinsics, geometry: str = "points") -> np.ndarray:
  """(H, W, C) float32 network input of one view (see the module docstring), on the host.

  Args:
    image: (H, W, 3) uint8; depth: (H, W) m; cam_pose: (4, 4) ``base_T_cam``;
    intrinsics: (3, 3) K.
    geometry: one of :data:`GEOMETRY`.

  Raises:
    ValueError: an unknown ``geometry`` or mismatched shapes.
  """
  if geometry not in GEOMETRY:
    raise ValueError(f"view_inputs: geometry must be one of {GEOMETRY}, got {geometry!r}")
  img = np.asarray(image)
  d = np.asarray(depth, np.float64)
  if img.ndim != 3 or img.shape[2] != 3 or d.shape != img.shape[:2]:
    raise ValueError(f"view_inputs: image (H, W, 3) and depth (H, W) expected, got {img.shape} "
                     f"and {d.shape}")
  h, w = d.shape
  rgb = img.astype(np.float64) / 255.0 - 0.5
  dc = np.minimum(d, DEPTH_CLIP)
  chans = [rgb, ((dc - 0.6) / 0.3)[..., None]]
  if geometry != "none":
    t = np.asarray(cam_pose, np.float64)
    u, v = np.meshgrid(np.arange(w) + 0.5, np.arange(h) + 0.5)
    pix = np.stack([u, v, np.ones_like(u)], -1)
    ray = pix @ np.linalg.inv(np.asarray(intrinsics, np.float64)).T @ t[:3, :3].T  # (H, W, 3)
    if geometry == "rays":
      chans.append(ray)
    else:
      p = t[:3, 3] + dc[..., None] * ray
      chans.append(np.clip((p - POINT_CENTRE) / POINT_SCALE, -5.0, 5.0))
  return np.concatenate(chans, -1).astype(np.float32)


def box_masks(boxes: jax.Array, height: int, width: int) -> jax.Array:
  """(N, H, W) fraction of each pixel covered by each COCO box ``[x, y, w, h]`` (N, 4)."""
  boxes = jnp.asarray(boxes)
  dt = boxes.dtype

  def cover(lo, size, n):
    edge = jnp.arange(n, dtype=dt)
    hi = lo + size
    return jnp.clip(jnp.minimum(hi[:, None], edge[None] + 1) - jnp.maximum(lo[:, None],
                                                                          edge[None]), 0.0, 1.0)

  cx = cover(boxes[:, 0], boxes[:, 2], width)
  cy = cover(boxes[:, 1], boxes[:, 3], height)
  return cy[:, :, None] * cx[:, None, :]


def _avg_pool(x, f: int):
  """``f x f`` average pooling, stride f, zero padding at the end (flax's ``avg_pool`` with
  ``padding="SAME"``, written out because that one breaks strict dtype promotion)."""
  n, h, w, c = x.shape
  ph, pw = (-h) % f, (-w) % f
  x = jnp.pad(x, ((0, 0), (0, ph), (0, pw), (0, 0)))
  return x.reshape(n, (h + ph) // f, f, (w + pw) // f, f, c).mean(axis=(2, 4))


def _masked_mean(h, m):
  num = jnp.einsum("nhwc,nhw->nc", h, m)
  den = jnp.maximum(jnp.sum(m, axis=(1, 2)), jnp.asarray(1e-6, m.dtype))
  return num / den[:, None]


class ImageEncoder(nn.Module):
  """Image + box channel ``(N, H, W, C)``, ``(N, H, W)`` -> target features ``(N, E)``.

  ``E = C + sum(channels) + channels[-1]`` (:meth:`feature_dim`).

  Attributes:
    channels: widths of the 3 x 3 stride-2 convolutions.
    input_pool: the image and the box mask are average-pooled by this factor before the
      convolutions (the box-weighted mean of the input channels is taken at full resolution).
  """
  channels: Sequence[int] = (8, 16, 32, 32)
  input_pool: int = 1

  def feature_dim(self, in_channels: int) -> int:
    return in_channels + sum(self.channels) + self.channels[-1]

  @nn.compact
  def __call__(self, x: jax.Array, mask: jax.Array) -> jax.Array:
    h = jnp.concatenate([x, mask[..., None].astype(x.dtype)], -1)
    feats = [_masked_mean(x, mask)]
    m = mask[..., None]
    if self.input_pool > 1:
      h = _avg_pool(h, self.input_pool)
      m = _avg_pool(m, self.input_pool)
    for i, c in enumerate(self.channels):
      h = nn.relu(nn.Conv(c, (3, 3), strides=(2, 2), padding="SAME", name=f"conv_{i}")(h))
      m = _avg_pool(m, 2)
      feats.append(_masked_mean(h, m[..., 0]))
    feats.append(jnp.mean(h, axis=(1, 2)))
    return jnp.concatenate(feats, -1)


class ImageDeepProMP(nn.Module):
  """The d-PMP: :class:`ImageEncoder`, then a :class:`DeepProMP` head.

  ``__call__(x (N, H, W, C), mask (N, H, W))`` returns ``(mean (N, K), factor (N, K, r),
  log_var (N, K))``; :func:`to_distribution` makes the covariance.

  Attributes:
    channels: encoder widths; hidden: head widths; rank: r; num_dofs, num_basis: 7 x 8.
    per_dof: the per-DoF (block-diagonal) variant (used by :func:`to_distribution`).
  """
  channels: Sequence[int] = (8, 16, 32, 32)
  input_pool: int = 1
  hidden: Sequence[int] = (128, 128)
  rank: int = 8
  num_dofs: int = 7
  num_basis: int = DEFAULT_NUM_BASIS
  per_dof: bool = False

  def setup(self):
    self.encoder = ImageEncoder(tuple(self.channels), self.input_pool)
    self.head = DeepProMP(num_dofs=self.num_dofs, num_basis=self.num_basis, rank=self.rank,
                          hidden=tuple(self.hidden))

  def __call__(self, x, mask):
    return self.head(self.encoder(x, mask))

  def features(self, x, mask):
    """The encoder's target features (N, E) (the patch embeddings)."""
    return self.encoder(x, mask)


def to_distribution(outputs, *, per_dof: bool = False,
                    num_basis: int = DEFAULT_NUM_BASIS) -> WeightDistribution:
  """The weight distribution of an :class:`ImageDeepProMP` output (see the module docstring)."""
  mean, factor, log_var = outputs
  k = log_var.shape[-1]
  low = jnp.einsum("...ir,...jr->...ij", factor, factor)
  lead = (1,) * (log_var.ndim - 1)
  if per_dof:
    low = low * block_mask(k // num_basis, num_basis, low.dtype).reshape(lead + (k, k))
  eye = jnp.eye(k, dtype=log_var.dtype).reshape(lead + (k, k))
  return WeightDistribution(mean, low + jnp.exp(log_var)[..., None] * eye)
