"""Procedural strawberry-cluster scenes with a simulated human annotator.

A test and demo tool, not a replacement for the real data (whose images are not available).
Each scene: a poly-tunnel background, stems hanging from the top, ripe (red) and unripe
(green / white) berries at the stem ends, leaves in front of and behind the berries, and
apparent size as the depth cue (far clusters are smaller). Rendered to 1280 x 720 RGB with
Pillow. Labels in the real data's format:

- occlusion category of each ripe berry (``occluded`` when a leaf or a berry in front covers
  enough of it, ``occluding`` when it covers a berry behind it, both, or ``neither``);
- the human picking order from a *simulated annotator*: a stochastic sequential policy that
  prefers isolated, unoccluded, near (large) berries, and the right-hand side as the real
  annotators did (53% of real first picks are the rightmost berry). After each pick the
  occlusion by berries is recomputed without the picked one, so removing a berry can free
  another. Each scene draws its own annotator (weights and temperature): person-to-person
  noise.

Everything is host-side NumPy and deterministic given ``(seed, index)``: scene ``index`` of a
batch with ``seed`` uses ``numpy.random.default_rng(SeedSequence([seed, index]))`` and is named
``synth_<seed>_<index>.png``, so :func:`render_scene` can rebuild its pixels from the name.
Annotations alone are fast (see docs/data.md for the measured rate); rendering costs more.
"""

from __future__ import annotations

import dataclasses
import math
import os
import pathlib
import re

import numpy as np

from jaxpick.data.occlusion import (BERRY_OCCLUSION, LEAF_OCCLUSION, berry_cover,
                                    occlusion_codes)
from jaxpick.data.scene import NEITHER, Scene

# Images with k ripe berries in the real training split (k = 2..17), 750 images.
_REAL_RIPE_COUNTS = {2: 265, 3: 162, 4: 136, 5: 71, 6: 50, 7: 24, 8: 17, 9: 7, 10: 9, 11: 4,
                     13: 2, 16: 1, 17: 2}


@dataclasses.dataclass(frozen=True)
class SyntheticConfig:
  """Parameters of the generator (frozen, hashable). Defaults match the real train split.

  Attributes:
    width, height: image size.
    ripe_counts: ``((k, weight), ...)``: distribution of ripe berries per image.
    unripe_mean: mean number of unripe berries per image (negative binomial, dispersion 2).
    clusters_mean: mean number of extra clusters (1 + Poisson).
    leaves_mean: mean number of leaves (Poisson); each is in front of its cluster with
      probability ``leaf_front``.
    berry_width: median width in pixels of a ripe berry at depth 1.
    leaf_occlusion, berry_occlusion: fraction of a berry's box that must be covered (by leaves
      in front / by one berry in front) for it to be annotated occluded (resp. for the other
      one to be occluding).
    detector_ripe_rate: probability that the fake "detector" output (``unripe.json``) also
      fires on a ripe berry, as the real Detectron2 model does; the loader drops those.
    annotator_*: mean weights of the annotator's utility and the range of its temperature.
  """
  width: int = 1280
  height: int = 720
  ripe_counts: tuple = tuple(sorted(_REAL_RIPE_COUNTS.items()))
  unripe_mean: float = 6.6
  clusters_mean: float = 1.2
  leaves_mean: float = 8.5
  leaf_front: float = 0.5
  berry_width: float = 112.0
  leaf_occlusion: float = LEAF_OCCLUSION
  berry_occlusion: float = BERRY_OCCLUSION
  detector_ripe_rate: float = 0.08
  annotator_isolation: float = 0.4
  annotator_free: float = 2.8
  annotator_near: float = 0.3
  annotator_right: float = 3.5
  annotator_temperature: tuple = (0.8, 2.0)


DEFAULT_CONFIG = SyntheticConfig()
_NAME = re.compile(r"^synth_(\d+)_(\d+)\.png$")


@dataclasses.dataclass(frozen=True)
class Layout:
  """Everything needed to label and render one scene (host arrays)."""
  boxes: np.ndarray        # (n, 4) COCO boxes of all berries (ripe first)
  ripe: np.ndarray         # (n,) bool
  depth: np.ndarray        # (n,) larger = farther
  colour: np.ndarray       # (n, 3) uint8
  anchors: np.ndarray      # (n, 2) stem tops
  leaves: np.ndarray       # (m, 6): cx, cy, a, b, angle, depth
  leaf_colour: np.ndarray  # (m, 3) uint8
  background: np.ndarray   # (3, 3) uint8 colours of the gradient / blotches
  detections: np.ndarray   # (k, 4) fake detector output: unripe boxes + some ripe ones


def _rng(seed: int, index: int) -> np.random.Generator:
  return np.random.default_rng(np.random.SeedSequence([int(seed), int(index)]))


def scene_name(seed: int, index: int) -> str:
  """File name of scene ``index`` of the batch with ``seed``."""
  return f"synth_{int(seed)}_{int(index):06d}.png"


def _layout(rng: np.random.Generator, cfg: SyntheticConfig) -> Layout:
  W, H = cfg.width, cfg.height
  ks = np.array([k for k, _ in cfg.ripe_counts])
  ps = np.array([w for _, w in cfg.ripe_counts], np.float64)
  n_r = int(rng.choice(ks, p=ps / ps.sum()))
  p_nb = 2.0 / (2.0 + cfg.unripe_mean)
  n_u = int(rng.negative_binomial(2, p_nb))
  n = n_r + n_u
  n_c = 1 + int(rng.poisson(cfg.clusters_mean))
  c_x = rng.uniform(0.08 * W, 0.92 * W, n_c)
  c_y = rng.uniform(-0.15 * H, 0.3 * H, n_c)
  c_depth = rng.uniform(0.75, 1.6, n_c)
  member = rng.integers(0, n_c, n)
  depth = c_depth[member] * np.exp(rng.normal(0, 0.06, n))
  scale = 1.0 / depth
  ripe = np.r_[np.ones(n_r, bool), np.zeros(n_u, bool)]
  w = cfg.berry_width * scale * np.exp(rng.normal(0, 0.22, n)) * np.where(ripe, 1.0, 0.72)
  h = w * rng.uniform(1.0, 1.2, n)
  length = rng.uniform(0.4, 1.0, n) * H * scale
  theta = rng.normal(0, 0.6, n)
  anchors = np.stack([c_x[member], c_y[member]], 1)
  cx = anchors[:, 0] + length * np.sin(theta)
  cy = anchors[:, 1] + length * np.cos(theta)
  cx = np.clip(cx, w / 2, W - w / 2)
  cy = np.clip(cy, h / 2 + 2, H - h / 2)
  boxes = np.stack([cx - w / 2, cy - h / 2, w, h], 1)
  # Clip to the image (berries at the border are cut, as in photographs) and round to pixels.
  x1 = np.clip(np.round(boxes[:, 0]), 0, W - 4)
  y1 = np.clip(np.round(boxes[:, 1]), 0, H - 4)
  x2 = np.clip(np.round(boxes[:, 0] + boxes[:, 2]), x1 + 4, W)
  y2 = np.clip(np.round(boxes[:, 1] + boxes[:, 3]), y1 + 4, H)
  boxes = np.stack([x1, y1, x2 - x1, y2 - y1], 1)
  # An unripe berry that the loaders' same-berry rule would merge with a ripe one is removed,
  # so that a written and re-loaded scene is the generated one.
  from jaxpick.data.coco import same_berry
  keep = ripe.copy()
  keep[~ripe] = ~same_berry(boxes[~ripe], boxes[ripe])
  boxes, ripe, depth, anchors = boxes[keep], ripe[keep], depth[keep], anchors[keep]
  n = len(boxes)
  red = np.stack([rng.integers(170, 235, n), rng.integers(10, 45, n), rng.integers(20, 55, n)], 1)
  white = rng.random(n) < 0.35
  green = np.where(white[:, None],
                   np.stack([rng.integers(200, 235, n), rng.integers(215, 240, n),
                             rng.integers(170, 205, n)], 1),
                   np.stack([rng.integers(110, 170, n), rng.integers(175, 215, n),
                             rng.integers(70, 110, n)], 1))
  colour = np.where(ripe[:, None], red, green).astype(np.uint8)
  m = int(rng.poisson(cfg.leaves_mean))
  l_c = rng.integers(0, n_c, m)
  lx = c_x[l_c] + rng.normal(0, 0.18 * W, m)
  ly = c_y[l_c] + rng.uniform(0.15, 0.8, m) * H
  la = rng.uniform(70, 170, m) / c_depth[l_c]
  lb = la * rng.uniform(0.35, 0.6, m)
  lang = rng.uniform(0, np.pi, m)
  front = rng.random(m) < cfg.leaf_front
  ldepth = c_depth[l_c] + np.where(front, -0.12, 0.12)
  leaves = np.stack([lx, ly, la, lb, lang, ldepth], 1)
  leaf_colour = np.stack([rng.integers(30, 80, m), rng.integers(100, 160, m),
                          rng.integers(25, 60, m)], 1).astype(np.uint8)
  background = np.stack([rng.integers(20, 60, 3), rng.integers(50, 100, 3),
                         rng.integers(20, 50, 3)], 1).astype(np.uint8)
  dup = ripe & (rng.random(n) < cfg.detector_ripe_rate)
  jitter = rng.normal(0, 3, (int(dup.sum()), 4))
  detections = np.concatenate([boxes[~ripe], boxes[dup] + jitter])
  detections[:, 2:] = np.maximum(detections[:, 2:], 2)
  detections = detections[rng.permutation(len(detections))]
  return Layout(boxes, ripe, depth, colour, anchors, leaves.reshape(-1, 6), leaf_colour,
                background, detections)


# Points sampled inside each box to estimate leaf coverage (a 6 x 6 grid).
_GRID = (np.arange(6) + 0.5) / 6


def _leaf_cover(lay: Layout) -> np.ndarray:
  """Fraction of each berry's box covered by leaves in front of it (grid estimate)."""
  n = len(lay.boxes)
  if len(lay.leaves) == 0 or n == 0:
    return np.zeros(n)
  b = lay.boxes
  gx = b[:, None, None, 0] + _GRID[None, :, None] * b[:, None, None, 2]
  gy = b[:, None, None, 1] + _GRID[None, None, :] * b[:, None, None, 3]
  gx = np.broadcast_to(gx, (n, 6, 6)).reshape(n, 36)
  gy = np.broadcast_to(gy, (n, 6, 6)).reshape(n, 36)
  cx, cy, a, bb, ang, ld = lay.leaves.T
  dx = gx[:, :, None] - cx
  dy = gy[:, :, None] - cy
  c, s = np.cos(ang), np.sin(ang)
  u = (dx * c + dy * s) / a
  v = (-dx * s + dy * c) / bb
  inside = (u * u + v * v <= 1) & (ld[None, None, :] < lay.depth[:, None, None])
  return inside.any(axis=2).mean(axis=1)


def _occlusion_labels(lay: Layout, cfg: SyntheticConfig, leaf: np.ndarray) -> np.ndarray:
  return occlusion_codes(berry_cover(lay.boxes, lay.depth), leaf, lay.ripe,
                         leaf_occlusion=cfg.leaf_occlusion, berry_occlusion=cfg.berry_occlusion)


@dataclasses.dataclass(frozen=True)
class Annotator:
  """One simulated person of :func:`annotate_order`: the weights of its utility and its
  temperature (:func:`draw_annotator`)."""
  isolation: float
  free: float
  near: float
  right: float
  temperature: float


def draw_annotator(rng: np.random.Generator, config: SyntheticConfig = DEFAULT_CONFIG
                   ) -> Annotator:
  """A simulated person: the mean weights of ``config`` with person-to-person noise
  (log-normal, sigma 0.35; the right-hand preference normal, 60 %), a temperature uniform
  in ``config.annotator_temperature``. Five draws from ``rng``, in this order."""
  iso = config.annotator_isolation * math.exp(rng.normal(0, 0.35))
  free = config.annotator_free * math.exp(rng.normal(0, 0.35))
  near = config.annotator_near * math.exp(rng.normal(0, 0.35))
  right = config.annotator_right * rng.normal(1.0, 0.6)
  return Annotator(iso, free, near, right, float(rng.uniform(*config.annotator_temperature)))


def annotate_order(boxes, ripe, depth, leaf_cover, annotator: Annotator, *,
                   rng: np.random.Generator, width: int) -> np.ndarray:
  """The simulated annotator's picking order of one image: a stochastic sequential policy.

  At each step it picks a ripe berry still present with probability
  ``softmax(u / temperature)``, ``u = w_iso iso + w_free free + w_near near + w_right right``:
  ``iso`` = tanh(gap to the nearest berry still present / 150 px), ``free`` = 1 - leaf cover
  - the largest cover by one berry in front (clipped), ``near`` = the standardised log box
  area (apparent size), ``right`` = the box centre's x / ``width`` - 0.5. The picked berry is
  removed, so the cover it cast is gone at the next step.

  Args:
    boxes: (n, 4) COCO boxes, pixels; ripe: (n,) bool; depth: (n,) larger = farther;
    leaf_cover: (n,) fraction of each box covered by leaves in front.
    annotator: the person (:func:`draw_annotator`); rng: its choices; width: image width.

  Returns:
    (n,) int64 order labels: 1 = first pick, 0 for unripe berries.
  """
  b, depth, leaf = np.asarray(boxes), np.asarray(depth), np.asarray(leaf_cover)
  ripe = np.asarray(ripe, bool)
  n = len(b)
  c = b[:, :2] + b[:, 2:] / 2
  dxy = np.abs(c[None, :, :] - c[:, None, :])
  hyp = np.hypot(dxy[..., 0], dxy[..., 1])
  with np.errstate(invalid="ignore", divide="ignore"):
    cos = np.where(hyp > 0, dxy[..., 0] / hyp, 0.0)
    sin = np.where(hyp > 0, dxy[..., 1] / hyp, 1.0)
  proj = np.where(cos > 0.5, cos, sin)
  dist = hyp - (b[:, None, 2] + b[None, :, 2]) / 2 / proj
  np.fill_diagonal(dist, np.inf)
  order = np.zeros(n, np.int64)
  if not ripe.any():
    return order
  a = annotator
  near = np.log(b[:, 2] * b[:, 3])
  near = (near - near[ripe].mean()) / 0.6
  right = c[:, 0] / width - 0.5
  present = np.ones(n, bool)
  for step in range(1, int(ripe.sum()) + 1):
    cover = berry_cover(b, depth, present).max(axis=1)
    free = 1.0 - np.clip(leaf + cover, 0, 1)
    md = np.where(present[None, :], dist, np.inf).min(axis=1)
    iso = np.tanh(np.where(np.isinf(md), 300.0, md) / 150.0)
    u = a.isolation * iso + a.free * free + a.near * near + a.right * right
    cand = present & ripe
    logits = np.where(cand, u / a.temperature, -np.inf)
    p = np.exp(logits - logits[cand].max())
    p /= p.sum()
    i = int(rng.choice(n, p=p))
    order[i] = step
    present[i] = False
  return order


def _annotate(lay: Layout, cfg: SyntheticConfig, leaf: np.ndarray,
              rng: np.random.Generator) -> np.ndarray:
  """The simulated annotator of a generated scene (each scene draws its own person)."""
  return annotate_order(lay.boxes, lay.ripe, lay.depth, leaf, draw_annotator(rng, cfg),
                        rng=rng, width=cfg.width)


def generate_layout(seed: int, index: int = 0, config: SyntheticConfig = DEFAULT_CONFIG):
  """``(Scene, Layout)`` of scene ``index`` of the batch with ``seed`` (no rendering)."""
  rng = _rng(seed, index)
  lay = _layout(rng, config)
  leaf = _leaf_cover(lay)
  occ = _occlusion_labels(lay, config, leaf)
  order = _annotate(lay, config, leaf, rng)
  n = len(lay.boxes)
  scene = Scene(file_name=scene_name(seed, index), width=config.width, height=config.height,
                boxes=lay.boxes, ripe=lay.ripe, occlusion=occ, order=order,
                image_id=int(index), ann_ids=np.arange(n))
  # List the berries in a random order (never ripe-first or in picking order).
  perm = rng.permutation(n)
  return scene.permute(perm), lay


def generate_scene(seed, config: SyntheticConfig = DEFAULT_CONFIG, *, index: int = 0,
                   render: bool = True):
  """One synthetic scene and (optionally) its image.

  Args:
    seed: an int, or a JAX PRNG key (its first 32 random bits are used).
    config: :class:`SyntheticConfig`.
    index: position in a batch (scenes of one seed differ by index).
    render: also draw the image (slower).

  Returns:
    ``(scene, image)`` with ``image`` a ``(height, width, 3)`` uint8 array, or None.

  Example:
    >>> scene, image = generate_scene(0)
    >>> image.shape, scene.has_order
    ((720, 1280, 3), True)
  """
  if not isinstance(seed, (int, np.integer)):
    import jax
    seed = int(jax.random.bits(seed, dtype=np.uint32))
  scene, lay = generate_layout(int(seed), index, config)
  return scene, (render_layout(lay, config) if render else None)


def generate_scenes(n: int, *, seed: int = 0, start: int = 0,
                    config: SyntheticConfig = DEFAULT_CONFIG) -> list[Scene]:
  """``n`` labelled scenes (annotations only, fast): indices ``start .. start + n - 1``."""
  return [generate_layout(seed, i, config)[0] for i in range(start, start + n)]


# ----------------------------------------------------------------------------- rendering

def _ellipse_polygon(cx, cy, a, b, ang, k=18):
  t = np.linspace(0, 2 * np.pi, k, endpoint=False)
  # A leaf: pointed ends (|sin| shape) rather than a plain ellipse.
  r = b * np.abs(np.sin(t)) ** 0.8
  x = a * np.cos(t)
  c, s = math.cos(ang), math.sin(ang)
  return [(float(cx + xi * c - yi * s), float(cy + xi * s + yi * c))
          for xi, yi in zip(x, r * np.sign(np.sin(t)))]


def render_layout(lay: Layout, config: SyntheticConfig = DEFAULT_CONFIG) -> np.ndarray:
  """Draws a layout with Pillow: ``(height, width, 3)`` uint8."""
  from PIL import Image, ImageDraw

  W, H = config.width, config.height
  bg = lay.background.astype(np.float32)
  # Smooth background: a coarse random field upsampled (foliage far away), seeded by layout.
  rs = np.random.default_rng(int(lay.background.sum()) + len(lay.boxes))
  coarse = rs.random((9, 16, 1)).astype(np.float32)
  field = coarse * bg[0] + (1 - coarse) * bg[1]
  img = Image.fromarray(field.astype(np.uint8)).resize((W, H), Image.BILINEAR)
  d = ImageDraw.Draw(img)
  items = [(float(l[5]), "leaf", k) for k, l in enumerate(lay.leaves)]
  items += [(float(z), "berry", k) for k, z in enumerate(lay.depth)]
  for k in range(len(lay.boxes)):  # stems behind everything at their depth
    x, y, w, h = lay.boxes[k]
    d.line([tuple(lay.anchors[k]), (x + w / 2, y + 0.1 * h)], fill=(70, 110, 40),
           width=max(2, int(4 / lay.depth[k])))
  for _, kind, k in sorted(items, key=lambda t: -t[0]):
    if kind == "leaf":
      cx, cy, a, b, ang, _ = lay.leaves[k]
      d.polygon(_ellipse_polygon(cx, cy, a, b, ang), fill=tuple(int(v) for v in lay.leaf_colour[k]))
      continue
    x, y, w, h = (float(v) for v in lay.boxes[k])
    col = tuple(int(v) for v in lay.colour[k])
    # Berry: a rounded cone (wide top, narrow tip), a highlight and a green calyx.
    body = [(x + 0.02 * w, y + 0.25 * h), (x + 0.2 * w, y + 0.05 * h), (x + 0.8 * w, y + 0.05 * h),
            (x + 0.98 * w, y + 0.25 * h), (x + 0.85 * w, y + 0.7 * h), (x + 0.5 * w, y + h),
            (x + 0.15 * w, y + 0.7 * h)]
    d.polygon(body, fill=col)
    d.ellipse([x + 0.05 * w, y + 0.08 * h, x + 0.95 * w, y + 0.7 * h], fill=col)
    d.ellipse([x + 0.25 * w, y + 0.2 * h, x + 0.4 * w, y + 0.35 * h],
              fill=tuple(min(255, int(v) + 60) for v in col))
    d.polygon([(x + 0.3 * w, y), (x + 0.5 * w, y + 0.15 * h), (x + 0.7 * w, y)],
              fill=(50, 120, 40))
  return np.asarray(img, np.uint8)


def render_scene(scene: Scene, config: SyntheticConfig = DEFAULT_CONFIG) -> np.ndarray:
  """Pixels of a synthetic scene, rebuilt from its file name ``synth_<seed>_<index>.png``.

  Raises:
    ValueError: if the name is not a synthetic scene's.
  """
  m = _NAME.match(pathlib.Path(scene.file_name).name)
  if m is None:
    raise ValueError(f"{scene.file_name!r} is not a synthetic scene name "
                     "(synth_<seed>_<index>.png)")
  _, lay = generate_layout(int(m.group(1)), int(m.group(2)), config)
  return render_layout(lay, config)


def load_scene_image(scene: Scene, config: SyntheticConfig = DEFAULT_CONFIG) -> np.ndarray:
  """The image of a scene: ``scene.image_path`` if it exists, else re-rendered if synthetic.

  Returns:
    ``(height, width, 3)`` uint8.

  Raises:
    FileNotFoundError: a real scene whose image is not available (the real photographs are
      not distributed).
  """
  if scene.image_path is not None and os.path.exists(scene.image_path):
    from PIL import Image
    with Image.open(scene.image_path) as im:
      return np.asarray(im.convert("RGB"), np.uint8)
  if _NAME.match(pathlib.Path(scene.file_name).name):
    return render_scene(scene, config)
  raise FileNotFoundError(f"no image for scene {scene.file_name!r} (image_path="
                          f"{scene.image_path!r}); the real photographs are not available")


def write_dataset(out_dir, n_scenes: int, *, seed: int = 0, val_fraction: float = 0.0,
                  images: bool = True, config: SyntheticConfig = DEFAULT_CONFIG,
                  progress: bool = False) -> dict:
  """Writes a synthetic data set in the real data's layout.

  ``out_dir/images/synth_<seed>_<i>.png`` (with ``images``), ``out_dir/instances_train.json``
  (and ``instances_val.json`` for the last ``val_fraction`` of the scenes) and
  ``out_dir/unripe.json`` (the fake detector: unripe berries plus a few ripe ones, as the real
  file; :func:`jaxpick.data.load_coco` drops those).

  Returns:
    ``{"train": path, "val": path or None, "unripe": path, "images": folder or None,
    "n_train", "n_val"}``.
  """
  import json

  from PIL import Image

  from jaxpick.data.coco import save_coco

  out = pathlib.Path(out_dir)
  img_dir = out / "images"
  if images:
    img_dir.mkdir(parents=True, exist_ok=True)
  scenes, dets = [], []
  from jaxpick._progress import progress as _progress
  bar = _progress(total=n_scenes, desc="scenes", unit="scene", enabled=progress,
                  min_interval=5.0)
  for i in range(n_scenes):
    scene, lay = generate_layout(seed, i, config)
    if images:
      path = img_dir / scene.file_name
      Image.fromarray(render_layout(lay, config)).save(path, compress_level=1)
      scene = dataclasses.replace(scene, image_path=os.fspath(path))
    scenes.append(scene)
    dets.append({"file_name": scene.file_name,
                 "bboxes": [[float(x), float(y), float(x + w), float(y + h)]
                            for x, y, w, h in lay.detections]})
    bar.update(1)
  bar.close()
  n_val = int(round(val_fraction * n_scenes))
  n_train = n_scenes - n_val
  save_coco(scenes[:n_train], out / "instances_train.json")
  val_path = None
  if n_val:
    val_path = out / "instances_val.json"
    save_coco(scenes[n_train:], val_path)
  with open(out / "unripe.json", "w", encoding="utf-8") as f:
    json.dump(dets, f)
  return {"train": os.fspath(out / "instances_train.json"),
          "val": None if val_path is None else os.fspath(val_path),
          "unripe": os.fspath(out / "unripe.json"),
          "images": os.fspath(img_dir) if images else None,
          "n_train": n_train, "n_val": n_val}


def label_statistics(scenes) -> dict:
  """Label statistics of a list of scenes (to compare synthetic and real data).

  Returns:
    ``{"scenes", "ripe_per_image", "unripe_per_image", "images_with_2_ripe",
    "occlusion": {name: fraction}, "order_label_counts": {label: count per 750 images},
    "first_pick": {"unoccluded", "rightmost", "largest", "lowest"}}``.
  """
  from jaxpick.data.scene import OCCLUSION_NAMES

  scenes = list(scenes)
  occ = np.concatenate([s.occlusion[s.ripe] for s in scenes])
  labels = np.concatenate([s.order[s.ripe] for s in scenes])
  firsts = [(s.boxes[s.order == 1][0], s.boxes[s.ripe], int(s.occlusion[s.order == 1][0]))
            for s in scenes if s.has_order]
  k, c = np.unique(labels[labels > 0], return_counts=True)
  scale = 750 / len(scenes)
  return {
      "scenes": len(scenes),
      "ripe_per_image": float(np.mean([s.n_ripe for s in scenes])),
      "unripe_per_image": float(np.mean([s.n - s.n_ripe for s in scenes])),
      "images_with_2_ripe": float(np.mean([s.n_ripe == 2 for s in scenes])),
      "occlusion": {n: float(np.mean(occ == i)) for i, n in enumerate(OCCLUSION_NAMES)},
      "order_label_counts": {int(a): round(float(b) * scale, 1) for a, b in zip(k, c)},
      "first_pick": {
          "unoccluded": float(np.mean([o == NEITHER for _, _, o in firsts])),
          "rightmost": float(np.mean([b[0] == a[:, 0].max() for b, a, _ in firsts])),
          "largest": float(np.mean([b[2] * b[3] == (a[:, 2] * a[:, 3]).max()
                                    for b, a, _ in firsts])),
          "lowest": float(np.mean([b[1] + b[3] == (a[:, 1] + a[:, 3]).max()
                                   for b, a, _ in firsts])),
      },
  }
