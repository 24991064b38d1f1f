"""charanim: make the person in a single picture move with 3D motion-capture data.

An implementation of Hornung, Dekkers & Kobbelt, "Character Animation from 2D
Pictures and 3D Motion Data" (ACM TOG 26(1), 2007). The data flows one way::

    picture + 2D joints + BVH clip
      -> camera and start pose          (charanim.camera, paper §5)
      -> fitted layered mesh + textures (a saved character, paper §6)
      -> per-frame deformed meshes      (ASAP, paper §7)
      -> frames -> video
"""

from __future__ import annotations

from charanim import errors
from charanim._core import __version__
from charanim.animate import Animation
from charanim.animate import animate as animate_frames
from charanim.camera import CameraFit, fit_camera
from charanim.deform import Deformer
from charanim.errors import CharanimError
from charanim.joints import Joints2D, read_joints, write_joints
from charanim.mesh import Layer, LayeredMesh, triangulate, triangulate_layers
from charanim.motion import load_motion

__all__ = [
    "Animation",
    "CameraFit",
    "CharanimError",
    "Deformer",
    "Joints2D",
    "Layer",
    "LayeredMesh",
    "__version__",
    "animate_frames",
    "batch",
    "errors",
    "fit_camera",
    "load_motion",
    "read_joints",
    "triangulate",
    "triangulate_layers",
    "write_joints",
]


def __getattr__(name: str) -> object:
    # charanim.batch (a callable module: charanim.batch(jobs, out)) is imported on first use.
    if name == "batch":
        import charanim.batch

        return charanim.batch
    raise AttributeError(f"module 'charanim' has no attribute {name!r}")
