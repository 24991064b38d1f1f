"""charanim: make the person in a single picture move with 3D motion-capture data.

An implementation of Hornung, Dekkers & Kobbelt, "Character Animation from 2D
Pictures and 3D Motion Data" (ACM TOG 26(1), 2007). The data flows one way::

    picture (+ 2D joints, or charanim.detect(picture) finds them) + BVH clip
      -> camera and start pose          (charanim.camera, paper §5)
      -> fitted layered mesh + textures (a saved character, paper §6)
      -> per-frame deformed meshes      (ASAP, paper §7)
      -> frames -> video

For scripts and notebooks (:mod:`charanim.api`, :mod:`charanim.scene`)::

    import charanim

    hero = charanim.prepare("photo.jpg")          # a Character (joints: photo.joints.json)
    anim = hero.animate("walk_cmu131_01")         # an Animation
    anim.save("walk.mp4")                         # .mp4 .webm .gif .png (sheet) or a folder

    scene = charanim.Scene(background="park.jpg")
    scene.add(hero, "jumping_jacks_cmu14", at=(300, 650), scale=0.8)
    scene.animate().save("park.mp4")
"""

from __future__ import annotations

import inspect as _inspect
import types as _types
from typing import TYPE_CHECKING
from typing import Any as _Any

from charanim import detect, errors
from charanim import prepare as _prepare_module
from charanim._core import __version__
from charanim.animate import Animation
from charanim.animate import animate as animate_frames
from charanim.api import load_or_prepare
from charanim.api import prepare as _prepare
from charanim.camera import CameraFit, fit_camera
from charanim.character import Character
from charanim.deform import Deformer
from charanim.detect import Detection
from charanim.errors import CharanimError, InputError
from charanim.joints import Joints2D, read_joints, write_joints
from charanim.mesh import Layer, LayeredMesh, triangulate, triangulate_layers
from charanim.motion import Motion, load_motion
from charanim.scene import Scene, SceneAnimation


class _PrepareModule(_types.ModuleType):
    """``charanim.prepare`` names both the module of the preparation pipeline
    (``charanim.prepare.prepare_character``, ``STEPS`` ...) and, called, the high-level
    :func:`charanim.api.prepare`: ``charanim.prepare("photo.jpg")``. One object serves both,
    so that neither ``import charanim.prepare`` nor ``charanim.prepare(...)`` changes
    meaning with the order of imports."""

    def __call__(self, *args: _Any, **kwargs: _Any) -> Character:
        return _prepare(*args, **kwargs)


_prepare_module.__class__ = _PrepareModule
_PrepareModule.__call__.__doc__ = _prepare.__doc__
_prepare_module.__signature__ = _inspect.signature(_prepare)  # type: ignore[attr-defined]
if TYPE_CHECKING:  # what a type checker should see: the function's signature
    from charanim.api import prepare as prepare
else:
    prepare = _prepare_module

__all__ = [
    "Animation",
    "CameraFit",
    "Character",
    "CharanimError",
    "Deformer",
    "Detection",
    "InputError",
    "Joints2D",
    "Layer",
    "LayeredMesh",
    "Motion",
    "Scene",
    "SceneAnimation",
    "__version__",
    "animate_frames",
    "batch",
    "detect",
    "errors",
    "fit_camera",
    "load_motion",
    "load_or_prepare",
    "prepare",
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


def __dir__() -> list[str]:
    # What ``dir(charanim)`` and completion show: the lazy ``batch`` too.
    return sorted(set(globals()) | {"batch"})
