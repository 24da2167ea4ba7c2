"""Pluggable patch embeddings of each berry's box crop (images are needed: synthetic scenes).

Two kinds, both from the image pixels inside each box:

- a fixed colour/texture descriptor (:func:`colour_descriptor`, no training): mean and
  standard deviation of R, G, B, an 8-bin hue histogram weighted by saturation, and the mean
  absolute horizontal/vertical intensity gradient (texture): 16 numbers per berry. Use it as
  the ``"patch"`` node feature (``scenes_to_graphs(..., patches=...)``).
- raw crops (:func:`box_crops`, (n, S, S, 3) in [0, 1]) for a small CNN encoder trained
  jointly with the GAT (``GATScheduler(hp, cnn_features=...)`` reads ``nodes["crops"]``).

The source used pretrained EfficientNet features, which cannot be downloaded here, and the
real photographs are not distributed; these are exercised on ``jaxpick.data.synthetic``.
"""

from __future__ import annotations

import numpy as np

DESCRIPTOR_DIM = 16


def box_crops(image: np.ndarray, boxes: np.ndarray, size: int = 16) -> np.ndarray:
  """(n, size, size, 3) float32 crops of COCO ``boxes`` from an (H, W, 3) uint8 image.

  Nearest-pixel sampling on a regular grid inside each box (clipped to the image).
  """
  img = np.asarray(image)
  if img.ndim != 3 or img.shape[2] != 3:
    raise ValueError(f"image must be (H, W, 3), got {img.shape}")
  h, w = img.shape[:2]
  b = np.asarray(boxes, np.float64).reshape(-1, 4)
  t = (np.arange(size) + 0.5) / size
  xs = np.clip((b[:, :1] + t[None] * b[:, 2:3]).astype(int), 0, w - 1)   # (n, S)
  ys = np.clip((b[:, 1:2] + t[None] * b[:, 3:4]).astype(int), 0, h - 1)
  crops = img[ys[:, :, None], xs[:, None, :]]                                # (n, S, S, 3)
  return (crops.astype(np.float32) / 255.0)


def colour_descriptor(image: np.ndarray, boxes: np.ndarray, size: int = 24) -> np.ndarray:
  """(n, 16) float32 colour/texture descriptor of each box crop (see the module docstring)."""
  c = box_crops(image, boxes, size).astype(np.float64)       # (n, S, S, 3)
  n = c.shape[0]
  flat = c.reshape(n, -1, 3)
  mean, std = flat.mean(1), flat.std(1)
  mx, mn = flat.max(2), flat.min(2)
  sat = np.where(mx > 0, (mx - mn) / np.maximum(mx, 1e-9), 0)
  r, g, bl = flat[..., 0], flat[..., 1], flat[..., 2]
  hue = (np.arctan2(np.sqrt(3) * (g - bl), 2 * r - g - bl) / (2 * np.pi)) % 1.0
  bins = np.minimum((hue * 8).astype(int), 7)
  hist = np.zeros((n, 8))
  for k in range(n):
    hist[k] = np.bincount(bins[k], weights=sat[k], minlength=8)
  hist /= np.maximum(hist.sum(1, keepdims=True), 1e-9)
  gray = c.mean(3)
  tex = np.stack([np.abs(np.diff(gray, axis=2)).mean((1, 2)),
                  np.abs(np.diff(gray, axis=1)).mean((1, 2))], 1)
  return np.concatenate([mean, std, hist, tex], 1).astype(np.float32)


def scene_patches(scenes, images, kind: str = "colour", size: int = 16) -> list[np.ndarray]:
  """Per scene: ``colour`` descriptors (n, 16) or raw ``crops`` (n, size, size, 3).

  Args:
    scenes: the scenes.
    images: one (H, W, 3) uint8 image per scene, or a function ``scene -> image``
      (e.g. ``jaxpick.data.synthetic.load_scene_image``).
    kind: ``"colour"`` or ``"crops"``.
  """
  if kind not in ("colour", "crops"):
    raise ValueError(f"kind must be 'colour' or 'crops', got {kind!r}")
  out = []
  for k, sc in enumerate(scenes):
    img = images(sc) if callable(images) else images[k]
    out.append(colour_descriptor(img, sc.boxes) if kind == "colour"
               else box_crops(img, sc.boxes, size))
  return out
