"""Scenes, loaders (COCO, VIA) and the synthetic scene generator."""

from jaxpick.data.scene import (
    NEITHER, OCCLUDED, OCCLUDED_OCCLUDING, OCCLUDING, OCCLUSION_NAMES, UNKNOWN_OCCLUSION,
    DatasetError, Scene)

__all__ = [
    "Scene", "DatasetError", "OCCLUSION_NAMES", "OCCLUDED", "OCCLUDING", "OCCLUDED_OCCLUDING",
    "NEITHER", "UNKNOWN_OCCLUSION",
]
