"""Scenes, loaders (COCO, VIA) and the synthetic scene generator.

Public API::

  Scene, DatasetError, DatasetWarning, OCCLUSION_NAMES (+ code constants)
  load_coco(instances_path, unripe_path=None, *, shuffle_seed=0, min_ripe=2, ...)
  save_coco(scenes, path, *, unripe_path=None)
  load_unripe(path), same_berry(detections, ripe_boxes), scene_permutation(name, n, seed)
  pad_scenes(scenes, n_max=None) -> PaddedScenes, unpad_ranks(ranks, scenes)
  load_via(path, *, image_size=(1280, 720), ...), scenes_to_via(scenes)
  real_data_paths(split) / load_real(split): the bundled real data set
  draw_scene(scene, image=None): boxes and order labels drawn with Pillow
  near_duplicate_groups(scenes, threshold=40), has_twin(scenes, reference), twin_pairs, are_twins
  jaxpick.data.synthetic: generate_scene, generate_scenes, write_dataset, load_scene_image
"""

from jaxpick.data import synthetic
from jaxpick.data._checks import (DatasetWarning, append_json_line, done_records, read_json,
                                  read_json_lines, read_npz, to_jsonable)
from jaxpick.data.batch import PaddedScenes, pad_scenes, unpad_ranks
from jaxpick.data.coco import (
    MATCH_CENTRE_PX, MATCH_IOU, SHUFFLE_SEED, load_coco, load_unripe, same_berry, save_coco,
    scene_permutation)
from jaxpick.data.duplicates import (DUPLICATE_PX, are_twins, has_twin, near_duplicate_groups,
                                     twin_pairs)
from jaxpick.data.occlusion import BERRY_OCCLUSION, LEAF_OCCLUSION, berry_cover, occlusion_codes
from jaxpick.data.real import load_real, real_data_paths
from jaxpick.data.render import draw_scene
from jaxpick.data.scene import (
    NEITHER, OCCLUDED, OCCLUDED_OCCLUDING, OCCLUDING, OCCLUSION_NAMES, UNKNOWN_OCCLUSION,
    DatasetError, Scene)
from jaxpick.data.via import load_via, scenes_to_via

__all__ = [
    "Scene", "DatasetError", "DatasetWarning", "read_json", "read_json_lines", "append_json_line",
    "done_records", "read_npz", "to_jsonable", "OCCLUSION_NAMES", "OCCLUDED", "OCCLUDING",
    "OCCLUDED_OCCLUDING", "NEITHER", "UNKNOWN_OCCLUSION",
    "load_coco", "save_coco", "load_unripe", "same_berry", "scene_permutation", "SHUFFLE_SEED",
    "MATCH_IOU", "MATCH_CENTRE_PX",
    "PaddedScenes", "pad_scenes", "unpad_ranks",
    "DUPLICATE_PX", "are_twins", "has_twin", "near_duplicate_groups", "twin_pairs",
    "BERRY_OCCLUSION", "LEAF_OCCLUSION", "berry_cover", "occlusion_codes",
    "load_real", "real_data_paths", "load_via", "scenes_to_via", "draw_scene", "synthetic",
]
