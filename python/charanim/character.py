"""The character: everything animating needs, made once by ``prepare`` (paper §6).

A :class:`Character` is the hand-off between preparing (slow, once per picture) and
animating (fast, once per motion). Its arrays use these conventions:

* picture pixels, x right, y down, pixel centres at integers (the top-left pixel's
  centre is (0, 0)); the layer textures and the background have the picture's size;
* canonical joints in :data:`charanim.skeleton.JOINTS` order, bones in
  :data:`charanim.skeleton.BONES` order;
* the camera ``P = K R [I | -C]`` maps the clip's Y-up world to picture pixels.

Layers are numbered front to back *in the picture* (layer 0 is the foremost, e.g. the
near arm of a side view); during animation they are re-ordered by the depth of the
3D pose in every frame.

A character is saved as a folder (:func:`save_character`, :func:`load_character`; the
format is described in ``docs/character-format.md``)::

    CHARACTER/
      manifest.json     {"format": "charanim.character/1", picture size, camera, start
                        pose, template, layers, file names}
      mesh.npz          every array above (no pickles)
      layer_0.png ...   one straight-alpha RGBA texture per layer, picture-sized
      background.png    the completed background, opaque

Loading validates everything and needs none of the slow preparation steps, so a saved
character re-animates in seconds.

The checks of the fields are in :mod:`charanim.character_checks`, the folder's files in
:mod:`charanim.character_folder`; their public names are importable from here too.
"""

from __future__ import annotations

import functools
import os
import shutil
import tempfile
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field, fields, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from charanim._fs import swap_in_folder, sweep_partials
from charanim.character_checks import (
    _MESH_ARRAYS,
    TEMPLATES,
    _as_tuple,
    _check_camera,
    _check_layer_names,
    _check_mesh,
    _check_opaque,
    _check_scalars,
    _check_size,
    _check_texture,
)
from charanim.character_checks import WEIGHT_TOLERANCE as WEIGHT_TOLERANCE
from charanim.character_folder import (
    BACKGROUND_FILE,
    FORMAT,
    MANIFEST,
    MESH_FILE,
    _check_target,
    _discard_character,
    _field,
    _inside,
    _read_manifest,
    _read_mesh,
    _read_png,
    _write_folder,
    character_files,
    check_save_target,
    is_character_folder,
)
from charanim.character_folder import MAX_MANIFEST_BYTES as MAX_MANIFEST_BYTES
from charanim.character_folder import MAX_MESH_BYTES as MAX_MESH_BYTES
from charanim.character_folder import OWN_NAMES as OWN_NAMES
from charanim.errors import InputError

if TYPE_CHECKING:
    from charanim.animate import Animation
    from charanim.api import MotionLike


# The function behind Character.animate, installed by charanim.api (which the package
# imports) with set_animator: animating needs the deformer and the renderer, which stand
# above this module and import it, so a character holds a reference to them, not an import.
_animate: Callable[..., Any] | None = None


def set_animator(function: Callable[..., Any]) -> None:
    """Install the function that :meth:`Character.animate` calls (``charanim.api`` does)."""
    global _animate
    _animate = function


@dataclass(frozen=True, eq=False)
class Character:
    """A prepared, re-animatable character.

    Attributes
    ----------
    width, height : int
        Size of the picture in pixels.
    K, R : (3, 3) float arrays
        Intrinsics and world-to-camera rotation of the fitted camera (paper §5).
    C : (3,) float array
        Camera centre in the world.
    start_pose : (J, 3) float array
        The start pose X_o: canonical joints of the best-matching clip frame, world units.
    motion_name : str
        Name of the clip the start pose came from (a reference, not needed to animate).
    start_frame : int
        Index of X_o in that clip.
    template : str
        ``"front"``, ``"half"`` or ``"side"``: the shape template that was fitted.
    rest_vertices : (V, 2) float array
        T': the template aligned to the picture (snapped to the silhouette). These are also
        the texture coordinates, in picture pixels, of every layer.
    start_vertices : (V, 2) float array
        T_o: T' mapped by ARAP onto the projected start pose P X_o; animation deforms this.
    triangles : (T, 3) int64 array
        Counter-clockwise in the (x, y) coordinates given (positive signed area).
    triangle_layer : (T,) int64 array
        Layer of each triangle, 0 = foremost in the picture.
    layer_names : tuple of str
        One name per layer (``"body"``, ``"front_arm"``, ...).
    joint_vertex : (J,) int64 array
        The vertex that sits on each canonical joint (handles of the deformation).
    bone_vertex : (K,) int64 array
        Extra handle vertices placed along bones so limbs stay rigid (paper §6).
    bone_vertex_bone : (K,) int64 array
        Bone index (into BONES) of each extra handle vertex.
    bone_vertex_t : (K,) float array
        Position of each extra handle along its bone, 0 at the parent joint, 1 at the child.
    vertex_bone_weights : (V, B) float array
        Blend weights of each vertex over the B bones; rows sum to 1. Triangles near a
        joint blend the local frames of its bones (paper §7).
    inflation : (V,) float array
        The inflation weight alpha of paper §7: zero on the outline, growing towards the
        bone, in picture pixels.
    textures : tuple of (H, W, 4) uint8 arrays
        One straight-alpha RGBA texture per layer, picture-sized.
    background : (H, W, 4) uint8 array
        The picture with the character removed (image completion), opaque.
    focal_factor : float or None
        The camera fit's focal factor f (paper §5), for reference.
    fit_rms_px : float or None
        RMS reprojection error of the camera fit in pixels, for reference.
    timings : dict of str to float
        Seconds spent in each preparation step (empty when unknown), for reference.
    """

    width: int
    height: int
    K: np.ndarray
    R: np.ndarray
    C: np.ndarray
    start_pose: np.ndarray
    motion_name: str
    start_frame: int
    template: str
    rest_vertices: np.ndarray
    start_vertices: np.ndarray
    triangles: np.ndarray
    triangle_layer: np.ndarray
    layer_names: tuple[str, ...]
    joint_vertex: np.ndarray
    bone_vertex: np.ndarray
    bone_vertex_bone: np.ndarray
    bone_vertex_t: np.ndarray
    vertex_bone_weights: np.ndarray
    inflation: np.ndarray
    textures: tuple[np.ndarray, ...]
    background: np.ndarray
    focal_factor: float | None = None
    fit_rms_px: float | None = None
    timings: Mapping[str, float] = field(default_factory=dict)

    @property
    def P(self) -> np.ndarray:
        """(3, 4) float array: the camera matrix K R [I | -C]."""
        return self.K @ self.R @ np.hstack([np.eye(3), -self.C.reshape(3, 1)])

    @property
    def n_layers(self) -> int:
        """Number of layers."""
        return len(self.layer_names)

    @property
    def handle_indices(self) -> np.ndarray:
        """(H,) int64 array: the joint vertices followed by the bone vertices."""
        return np.concatenate([self.joint_vertex, self.bone_vertex]).astype(np.int64)

    def validated(self, source: str = "Character") -> Character:
        """Check every field and return a copy with canonical dtypes.

        Arrays become C-contiguous float64 / int64 (textures uint8); integer arrays must
        already hold integers. The checks are those of :func:`load_character`: shapes,
        finite values, index ranges, weights summing to 1, counter-clockwise triangles,
        picture-sized textures and an opaque background.

        Parameters
        ----------
        source : str
            What to call the character in error messages.

        Raises
        ------
        InputError
            Naming ``source`` and the field that is wrong.
        """
        width, height = _check_size(self.width, self.height, f"{source}: picture")
        n_layers = _check_layer_names(self.layer_names, source)
        given = {name: getattr(self, name) for name in _MESH_ARRAYS}
        arrays: dict[str, Any] = _check_mesh(given, n_layers, source, strict_dtype=False)
        camera: dict[str, Any] = _check_camera(self.K, self.R, self.C, source)
        textures = tuple(
            _check_texture(t, (width, height), f"{source}: textures[{i}]")
            for i, t in enumerate(_as_tuple(self.textures, "textures", source))
        )
        if len(textures) != n_layers:
            raise InputError(
                f"{source}: {len(textures)} textures for {n_layers} layers; give one per layer"
            )
        background = _check_texture(self.background, (width, height), f"{source}: background")
        _check_opaque(background, f"{source}: background")
        scalars = _check_scalars(
            self.motion_name,
            self.start_frame,
            self.template,
            self.focal_factor,
            self.fit_rms_px,
            self.timings,
            source,
        )
        return replace(
            self,
            width=width,
            height=height,
            layer_names=tuple(self.layer_names),
            textures=textures,
            background=background,
            **camera,
            **arrays,
            **scalars,
        )

    def save(self, folder: str | os.PathLike[str], *, overwrite: bool = False) -> Path:
        """Save as a character folder (:func:`save_character`; the format:
        ``docs/character-format.md``), loaded back by :meth:`load`.

        Parameters
        ----------
        folder : path-like
            The folder to create; its parent must exist. It is written beside it and renamed
            into place whole, so it never holds half a character.
        overwrite : bool
            Replace a character already saved there. An empty folder is always replaced;
            anything else that is not a character folder never is.

        Returns
        -------
        Path
            ``folder``.

        Raises
        ------
        InputError
            An invalid character, a missing parent folder, or a ``folder`` that may not be
            replaced.
        """
        return save_character(self, folder, overwrite=overwrite)

    @classmethod
    def load(cls, folder: str | os.PathLike[str]) -> Character:
        """Load a character folder written by :meth:`save` (:func:`load_character`).

        Parameters
        ----------
        folder : path-like
            A folder written by :meth:`save`; none of the slow preparation steps runs again.

        Returns
        -------
        Character
            Checked as it is read: every array's shape, dtype and range.

        Raises
        ------
        InputError
            A missing or unreadable file, an unknown format version, a malformed manifest, an
            array of the wrong shape or dtype; the message names the file and the field.
        """
        return load_character(folder)

    def animate(self, motion: MotionLike, **options: Any) -> Animation:
        """Animate with a clip (paper §7): :func:`charanim.api.animate` on this character.

        Parameters
        ----------
        motion : str, path-like or Motion
            A bundled clip's name (``charanim data``), a BVH file or a loaded clip.
        **options
            ``frames``, ``fps``, ``size``, ``deformer`` (``"asap"``), ``blend_in``,
            ``in_place``, ``root_motion``, ``keep_heading``, ``align``, ``anchor``,
            ``transparent``, ``backend``, ``untangle``, ``feet``, ``projection``, ``up_axis``,
            ``mapping``: see
            :func:`charanim.api.animate`.

        Returns
        -------
        Animation
            ``len()`` frames, iterated as (H, W, 4) uint8 arrays; ``save(path)``, ``rig()``,
            an inline video in Jupyter.

        Raises
        ------
        InputError
            An unknown clip, bad frames, fps or size (the messages of ``charanim animate``).
        """
        if _animate is None:  # pragma: no cover - importing charanim imports charanim.api
            raise RuntimeError("charanim.api was not imported")
        return _animate(self, motion, **options)


def save_character(
    character: Character, folder: str | os.PathLike[str], *, overwrite: bool = False
) -> Path:
    """Save a character as a folder (format: ``docs/character-format.md``).

    Everything is written into a temporary folder beside ``folder`` and renamed into place
    at the end, so ``folder`` holds either the old character or the whole new one, and
    nothing is left behind on failure.

    Parameters
    ----------
    character : Character
        Checked first, as :meth:`Character.validated`.
    folder : path-like
        The character folder to create. Its parent must exist.
    overwrite : bool
        Replace a character already saved at ``folder``. Only the old character's own
        files (:func:`character_files`) are replaced: anything else the folder holds (the
        user's notes, renders) is kept, moved into the new folder. An empty folder is always
        replaced; anything else that is not a charanim character folder never is.

    Returns
    -------
    Path
        ``folder``.

    Raises
    ------
    InputError
        An invalid character, a missing parent folder, or a ``folder`` that may not be
        replaced.
    """
    if not isinstance(character, Character):
        raise InputError(f"save_character needs a Character, got {type(character).__name__}")
    c = character.validated()
    folder = Path(folder)
    existing, old_is_character = _check_target(folder, overwrite)
    parent = folder.absolute().parent
    sweep_partials(parent / folder.name)  # what a killed save to this folder left behind
    tmp = Path(
        tempfile.mkdtemp(dir=parent, prefix=f".{folder.name}.partial-{os.getpid()}.", suffix=".tmp")
    )
    try:
        os.chmod(tmp, 0o755)
        _write_folder(c, tmp)
        if existing and old_is_character:
            swap_in_folder(tmp, folder, functools.partial(_discard_character, new=folder))
        elif existing:
            swap_in_folder(tmp, folder, Path.rmdir)  # an empty folder
        else:
            os.rename(tmp, folder)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return folder


def load_character(folder: str | os.PathLike[str]) -> Character:
    """Load and validate a character folder saved by :func:`save_character`.

    Only the manifest, the arrays of ``mesh.npz`` and the PNG textures are read: none of
    the slow preparation steps runs again.

    Parameters
    ----------
    folder : path-like

    Returns
    -------
    Character

    Raises
    ------
    InputError
        A missing or unreadable file, an unknown format version, a malformed manifest, a
        file named outside the folder (``..``, an absolute path, a link leading out), an
        array of the wrong shape or dtype, an index out of range, a NaN, weights that do
        not sum to 1, or a texture whose size is not the picture's; the message names the
        file and the field.
    """
    from charanim.errors import ImageError
    from charanim.image import read_image

    folder = Path(folder)
    if not folder.is_dir():
        raise InputError(f"{folder}: no such character folder")
    mpath, doc = _read_manifest(folder)
    picture = _field(doc, "picture", dict, "", mpath)
    size = _check_size(
        _field(picture, "width", int, "picture", mpath),
        _field(picture, "height", int, "picture", mpath),
        f"{mpath}: picture",
    )
    camera = _field(doc, "camera", dict, "", mpath)
    unknown = sorted(set(camera) - {"K", "R", "C", "focal_factor", "rms_px"})
    if unknown:
        raise InputError(f"{mpath}: unknown key(s) in 'camera': {', '.join(map(repr, unknown))}")
    cam: dict[str, Any] = _check_camera(
        _field(camera, "K", list, "camera", mpath),
        _field(camera, "R", list, "camera", mpath),
        _field(camera, "C", list, "camera", mpath),
        str(mpath),
    )
    start = _field(doc, "start_pose", dict, "", mpath)
    layers = _field(doc, "layers", list, "", mpath)
    names: list[str] = []
    textures: list[np.ndarray] = []
    for i, layer in enumerate(layers):
        where = f"layers[{i}]"
        if not isinstance(layer, dict) or set(layer) != {"name", "texture"}:
            raise InputError(f'{mpath}: \'{where}\' must be {{"name": ..., "texture": ...}}')
        names.append(_field(layer, "name", str, where, mpath))
        tex_path = _inside(folder, layer["texture"], f"'{where}.texture'", mpath)
        textures.append(_read_png(tex_path, size, read_image, ImageError, alpha=True))
    _check_layer_names(names, str(mpath))
    bg_path = _inside(folder, doc["background"], "'background'", mpath)
    background = _read_png(bg_path, size, read_image, ImageError)
    _check_opaque(background, str(bg_path))
    mesh_path = _inside(folder, doc["mesh"], "'mesh'", mpath)
    arrays: dict[str, Any] = _check_mesh(
        _read_mesh(mesh_path), len(names), str(mesh_path), strict_dtype=True
    )
    prep = doc.get("preparation", {})
    timings = prep.get("seconds", {}) if isinstance(prep, dict) else None
    scalars = _check_scalars(
        _field(start, "motion", str, "start_pose", mpath),
        _field(start, "frame", int, "start_pose", mpath),
        doc["template"],
        camera.get("focal_factor"),
        camera.get("rms_px"),
        timings,
        str(mpath),
    )
    return Character(
        width=size[0],
        height=size[1],
        layer_names=tuple(names),
        textures=tuple(textures),
        background=background,
        **cam,
        **arrays,
        **scalars,
    )


__all__ = [
    "BACKGROUND_FILE",
    "FORMAT",
    "MANIFEST",
    "MESH_FILE",
    "TEMPLATES",
    "Character",
    "character_files",
    "check_save_target",
    "is_character_folder",
    "load_character",
    "save_character",
    "set_animator",
]

# Every field of Character is either a mesh array or handled above; keep them in step.
assert set(_MESH_ARRAYS) <= {f.name for f in fields(Character)}
