"""Drawing scenes: boxes, ripeness, occlusion and order labels on an image (Pillow)."""

from __future__ import annotations

import numpy as np

from jaxpick.data.scene import OCCLUSION_NAMES, Scene

_OCC_SHORT = {0: "occ", 1: "occl-ing", 2: "occ/ing", 3: ""}


def draw_scene(scene: Scene, image: np.ndarray | None = None, *, ranks=None,
               show_occlusion: bool = True) -> np.ndarray:
  """Draws a scene's boxes and order labels.

  Ripe berries get a yellow box and their order label (``scene.order``, or ``ranks`` when
  given, e.g. a heuristic's), unripe berries a thin cyan box.

  Args:
    scene: the scene.
    image: ``(H, W, 3)`` uint8 background (default: grey).
    ranks: optional ``(n,)`` ranks to show instead of the human order.
    show_occlusion: append the occlusion category of occluded / occluding berries.

  Returns:
    ``(H, W, 3)`` uint8 copy with the annotations drawn.
  """
  from PIL import Image, ImageDraw, ImageFont

  if image is None:
    image = np.full((scene.height, scene.width, 3), 90, np.uint8)
  img = Image.fromarray(np.asarray(image, np.uint8).copy())
  d = ImageDraw.Draw(img)
  try:
    font = ImageFont.load_default(size=28)
  except TypeError:  # Pillow < 10.1
    font = ImageFont.load_default()
  labels = scene.order if ranks is None else np.asarray(ranks)
  for i in range(scene.n):
    x, y, w, h = (float(v) for v in scene.boxes[i])
    if not scene.ripe[i]:
      d.rectangle([x, y, x + w, y + h], outline=(0, 220, 255), width=2)
      continue
    d.rectangle([x, y, x + w, y + h], outline=(255, 230, 0), width=4)
    text = str(int(labels[i])) if labels[i] > 0 else "?"
    if show_occlusion and 0 <= scene.occlusion[i] < len(OCCLUSION_NAMES):
      extra = _OCC_SHORT[int(scene.occlusion[i])]
      text = f"{text} {extra}".strip()
    tb = d.textbbox((x + 4, y + 2), text, font=font)
    d.rectangle([tb[0] - 3, tb[1] - 2, tb[2] + 3, tb[3] + 2], fill=(0, 0, 0))
    d.text((x + 4, y + 2), text, fill=(255, 230, 0), font=font)
  return np.asarray(img, np.uint8)
