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
"""

from __future__ import annotations

import contextlib
import functools
import json
import logging
import math
import os
import re
import shutil
import tempfile
import zipfile
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field, fields, replace
from pathlib import Path, PurePosixPath, PureWindowsPath
from typing import TYPE_CHECKING, Any, Final

import numpy as np

from charanim._fs import swap_in_folder, sweep_partials
from charanim.errors import InputError
from charanim.skeleton import BONES, JOINTS

if TYPE_CHECKING:
    from charanim.animate import Animation
    from charanim.api import MotionLike

#: The format tag of a saved character folder (``manifest.json``'s ``"format"``).
FORMAT: Final[str] = "charanim.character/1"

#: The shape templates a character can be fitted with (paper §6, Fig. 3).
TEMPLATES: Final[tuple[str, ...]] = ("front", "half", "side")

#: File names inside a character folder.
MANIFEST: Final[str] = "manifest.json"
MESH_FILE: Final[str] = "mesh.npz"
BACKGROUND_FILE: Final[str] = "background.png"

#: Largest manifest accepted, in bytes, and largest total of the arrays in ``mesh.npz``
#: once decompressed: a hostile file is refused before it is read into memory.
MAX_MANIFEST_BYTES: Final[int] = 1 << 20
MAX_MESH_BYTES: Final[int] = 1 << 30

#: Tolerance on the rows of ``vertex_bone_weights`` summing to 1.
WEIGHT_TOLERANCE: Final[float] = 1e-6

_log = logging.getLogger(__name__)

_J = len(JOINTS)
_B = len(BONES)

# The function behind Character.animate, installed by charanim.api (which the package
# imports) with set_animator: animating needs the deformer and the renderer, which stand
# above this module and import it, so a character holds a reference to them, not an import.
_animate: Callable[..., Any] | None = None


def set_animator(function: Callable[..., Any]) -> None:
    """Install the function that :meth:`Character.animate` calls (``charanim.api`` does)."""
    global _animate
    _animate = function


# name -> (kind "f" float64 / "i" int64, shape with symbolic sizes V, T, K)
_MESH_ARRAYS: Final[dict[str, tuple[str, tuple[int | str, ...]]]] = {
    "rest_vertices": ("f", ("V", 2)),
    "start_vertices": ("f", ("V", 2)),
    "triangles": ("i", ("T", 3)),
    "triangle_layer": ("i", ("T",)),
    "joint_vertex": ("i", (_J,)),
    "bone_vertex": ("i", ("K",)),
    "bone_vertex_bone": ("i", ("K",)),
    "bone_vertex_t": ("f", ("K",)),
    "vertex_bone_weights": ("f", ("V", _B)),
    "inflation": ("f", ("V",)),
    "start_pose": ("f", (_J, 3)),
}
_DTYPES: Final[dict[str, np.dtype]] = {"f": np.dtype(np.float64), "i": np.dtype(np.int64)}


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
            ``in_place``, ``keep_heading``, ``align``, ``anchor``, ``transparent``,
            ``backend``, ``untangle``, ``projection``, ``up_axis``, ``mapping``: see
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


# -- checks -------------------------------------------------------------------------------


def _as_tuple(value: Any, name: str, source: str) -> tuple[Any, ...]:
    if isinstance(value, np.ndarray | str | bytes) or not isinstance(value, list | tuple):
        raise InputError(f"{source}: '{name}' must be a list or tuple")
    return tuple(value)


def _is_int(value: object) -> bool:
    return isinstance(value, int | np.integer) and not isinstance(value, bool | np.bool_)


def _is_number(value: object) -> bool:
    return (_is_int(value) or isinstance(value, float | np.floating)) and not isinstance(
        value, bool | np.bool_
    )


def _check_size(width: object, height: object, source: str) -> tuple[int, int]:
    from charanim.image import MAX_PIXELS

    for label, value in (("width", width), ("height", height)):
        if not _is_int(value) or int(value) < 1:  # type: ignore[call-overload]
            raise InputError(f"{source} {label} must be a positive integer, got {value!r}")
    w, h = int(width), int(height)  # type: ignore[call-overload]
    if w * h > MAX_PIXELS:
        raise InputError(f"{source} is {w}x{h}, over the limit of {MAX_PIXELS} pixels")
    return w, h


def _check_layer_names(names: object, source: str) -> int:
    names = _as_tuple(names, "layer_names", source)
    if not names:
        raise InputError(f"{source}: a character needs at least one layer")
    for i, n in enumerate(names):
        if not isinstance(n, str) or not n:
            raise InputError(f"{source}: layer {i} must have a non-empty name, got {n!r}")
    if len(set(names)) != len(names):
        raise InputError(f"{source}: layer names must be distinct, got {list(names)}")
    return len(names)


def _array(value: Any, name: str, kind: str, source: str, strict_dtype: bool) -> np.ndarray:
    arr = np.asarray(value)
    want = _DTYPES[kind]
    if strict_dtype:
        if arr.dtype != want:
            raise InputError(f"{source}: '{name}' must be {want}, got {arr.dtype}")
    elif kind == "i" and arr.size and arr.dtype.kind not in "iu":
        raise InputError(f"{source}: '{name}' must be an integer array, got {arr.dtype}")
    elif kind == "f" and arr.size and arr.dtype.kind not in "iuf":
        raise InputError(f"{source}: '{name}' must be a float array, got {arr.dtype}")
    return np.ascontiguousarray(arr, dtype=want)


def _shape_text(spec: tuple[int | str, ...]) -> str:
    return "(" + ", ".join(str(s) for s in spec) + ("," if len(spec) == 1 else "") + ")"


def _check_mesh(
    arrays: Mapping[str, Any], n_layers: int, source: str, *, strict_dtype: bool
) -> dict[str, np.ndarray]:
    """Check the mesh arrays together; returns them as canonical float64 / int64 arrays."""
    out: dict[str, np.ndarray] = {}
    sizes: dict[str, int] = {}
    for name, (kind, spec) in _MESH_ARRAYS.items():
        arr = _array(arrays[name], name, kind, source, strict_dtype)
        ok = arr.ndim == len(spec)
        new: dict[str, int] = {}
        for dim, want in zip(arr.shape, spec, strict=False):
            if not ok:
                break
            if isinstance(want, int):
                ok = dim == want
            elif want in sizes:
                ok = dim == sizes[want]
            else:
                new[want] = dim
        if ok:
            sizes.update(new)
        else:
            bound = ", ".join(f"{k}={v}" for k, v in sizes.items())
            raise InputError(
                f"{source}: '{name}' must have shape {_shape_text(spec)}"
                + (f" ({bound})" if bound else "")
                + f", got {arr.shape}"
            )
        if kind == "f" and not np.all(np.isfinite(arr)):
            raise InputError(f"{source}: '{name}' has NaN or infinite values")
        out[name] = arr
    V, T = sizes["V"], sizes["T"]
    if V < 3 or T < 1:
        raise InputError(f"{source}: the mesh needs at least 3 vertices and 1 triangle")
    for name in ("triangles", "joint_vertex", "bone_vertex"):
        _check_range(out[name], V, name, "vertex", f"{V} vertices", source)
    _check_range(
        out["triangle_layer"], n_layers, "triangle_layer", "layer", f"{n_layers} layers", source
    )
    _check_range(out["bone_vertex_bone"], _B, "bone_vertex_bone", "bone", f"{_B} bones", source)
    t = out["bone_vertex_t"]
    if t.size and (t.min() < 0.0 or t.max() > 1.0):
        raise InputError(
            f"{source}: 'bone_vertex_t' must lie in [0, 1], got {t.min():g}..{t.max():g}"
        )
    w = out["vertex_bone_weights"]
    if w.min() < -WEIGHT_TOLERANCE:
        row = int(np.argmin(w.min(axis=1)))
        raise InputError(f"{source}: 'vertex_bone_weights' has a negative weight (row {row})")
    err = np.abs(w.sum(axis=1) - 1.0)
    if err.max() > WEIGHT_TOLERANCE:
        row = int(np.argmax(err))
        raise InputError(
            f"{source}: rows of 'vertex_bone_weights' must sum to 1; row {row} sums to "
            f"{w[row].sum():.6g}"
        )
    if out["inflation"].min() < 0.0:
        raise InputError(f"{source}: 'inflation' must be >= 0, got {out['inflation'].min():g}")
    tri = out["triangles"]
    if np.any((tri[:, 0] == tri[:, 1]) | (tri[:, 1] == tri[:, 2]) | (tri[:, 0] == tri[:, 2])):
        raise InputError(f"{source}: 'triangles' has a triangle with a repeated vertex")
    p = out["rest_vertices"][tri]
    area = 0.5 * (
        (p[:, 1, 0] - p[:, 0, 0]) * (p[:, 2, 1] - p[:, 0, 1])
        - (p[:, 1, 1] - p[:, 0, 1]) * (p[:, 2, 0] - p[:, 0, 0])
    )
    if area.min() <= 0.0:
        i = int(np.argmin(area))
        raise InputError(
            f"{source}: triangle {i} of 'triangles' is not counter-clockwise in "
            f"'rest_vertices' (signed area {area[i]:.3g}); triangles must have positive area"
        )
    return out


def _check_range(arr: np.ndarray, n: int, name: str, what: str, have: str, source: str) -> None:
    if arr.size == 0:
        return
    lo, hi = int(arr.min()), int(arr.max())
    if lo < 0 or hi >= n:
        bad = lo if lo < 0 else hi
        raise InputError(
            f"{source}: '{name}' refers to {what} {bad}, out of range for {have} (0..{n - 1})"
        )


def _check_camera(K: Any, R: Any, C: Any, source: str) -> dict[str, np.ndarray]:
    out = {}
    for name, value, shape in (("K", K, (3, 3)), ("R", R, (3, 3)), ("C", C, (3,))):
        try:
            arr = np.array(value, dtype=np.float64)
        except (TypeError, ValueError):
            raise InputError(
                f"{source}: camera '{name}' must be a {shape} array of numbers"
            ) from None
        if arr.shape != shape:
            raise InputError(f"{source}: camera '{name}' must have shape {shape}, got {arr.shape}")
        if not np.all(np.isfinite(arr)):
            raise InputError(f"{source}: camera '{name}' has NaN or infinite values")
        out[name] = arr
    if not (out["K"][0, 0] > 0 and out["K"][1, 1] > 0) or not np.allclose(
        out["K"][2], [0.0, 0.0, 1.0]
    ):
        raise InputError(
            f"{source}: camera 'K' must be [[fx, s, px], [0, fy, py], [0, 0, 1]] with fx, fy > 0"
        )
    R = out["R"]
    if not np.allclose(R @ R.T, np.eye(3), atol=1e-6) or np.linalg.det(R) < 0:
        raise InputError(f"{source}: camera 'R' must be a rotation (orthonormal, det +1)")
    return out


def _check_texture(value: Any, size: tuple[int, int], source: str) -> np.ndarray:
    arr = np.asarray(value)
    if arr.dtype != np.uint8 or arr.ndim != 3 or arr.shape[2] != 4:
        raise InputError(
            f"{source}: must be an (H, W, 4) uint8 RGBA image, got {arr.dtype} {arr.shape}"
        )
    if (arr.shape[1], arr.shape[0]) != size:
        raise InputError(
            f"{source}: is {arr.shape[1]}x{arr.shape[0]} but the picture is {size[0]}x{size[1]}"
        )
    return np.ascontiguousarray(arr)


def _check_opaque(arr: np.ndarray, source: str) -> None:
    if arr[..., 3].min() != 255:
        raise InputError(f"{source}: the background must be opaque (alpha 255 everywhere)")


def _check_scalars(
    motion_name: object,
    start_frame: object,
    template: object,
    focal_factor: object,
    fit_rms_px: object,
    timings: object,
    source: str,
) -> dict[str, Any]:
    if not isinstance(motion_name, str):
        raise InputError(f"{source}: start pose 'motion' must be a string, got {motion_name!r}")
    if not _is_int(start_frame) or int(start_frame) < 0:  # type: ignore[call-overload]
        raise InputError(
            f"{source}: start pose 'frame' must be an integer >= 0, got {start_frame!r}"
        )
    if template not in TEMPLATES:
        raise InputError(
            f"{source}: 'template' must be one of {', '.join(TEMPLATES)}, got {template!r}"
        )
    opt: dict[str, float | None] = {}
    for name, value in (("focal_factor", focal_factor), ("fit_rms_px", fit_rms_px)):
        if value is not None and (not _is_number(value) or not math.isfinite(float(value))):  # type: ignore[arg-type]
            raise InputError(f"{source}: '{name}' must be a finite number, got {value!r}")
        opt[name] = None if value is None else float(value)  # type: ignore[arg-type]
    if not isinstance(timings, Mapping) or not all(
        isinstance(k, str) and _is_number(v) and math.isfinite(float(v)) for k, v in timings.items()
    ):
        raise InputError(f"{source}: 'timings' must map step names to seconds")
    return {
        "motion_name": motion_name,
        "start_frame": int(start_frame),  # type: ignore[call-overload]
        "template": template,
        "timings": {k: float(v) for k, v in timings.items()},
        **opt,
    }


# -- the folder ----------------------------------------------------------------------------


#: Names a saved character's files may have: what :func:`save_character` writes.
OWN_NAMES: Final = re.compile(r"manifest\.json|mesh\.npz|background\.png|layer_[0-9]+\.png")


def character_files(folder: str | os.PathLike[str]) -> list[Path]:
    """The files a saved character is made of: ``manifest.json`` and the files it names
    (or, when it cannot be read, every file whose name :func:`save_character` writes).

    Nothing is validated (:func:`load_character` does that); this is what a run reading
    the character must not write over, and what replacing it may remove.

    Returns
    -------
    list of Path
        Existing files directly inside ``folder``.
    """
    folder = Path(folder)
    names = {MANIFEST}
    try:
        with open(folder / MANIFEST, encoding="utf-8") as f:
            doc = json.loads(f.read(MAX_MANIFEST_BYTES + 1))
        named = [doc.get("mesh"), doc.get("background")]
        named += [layer.get("texture") for layer in doc.get("layers", [])]
        names.update(n for n in named if isinstance(n, str) and n and "/" not in n)
        names.discard(".")
        names.discard("..")
    except (OSError, UnicodeDecodeError, ValueError, AttributeError, TypeError, RecursionError):
        with contextlib.suppress(OSError):
            names.update(e.name for e in os.scandir(folder) if OWN_NAMES.fullmatch(e.name))
    return sorted(folder / n for n in names if (folder / n).is_file())


def is_character_folder(folder: str | os.PathLike[str]) -> bool:
    """Whether ``folder`` holds a charanim character (a ``manifest.json`` whose ``format``
    starts with ``charanim.character/``); nothing else is checked."""
    manifest = Path(folder) / MANIFEST
    try:
        if not manifest.is_file() or manifest.stat().st_size > MAX_MANIFEST_BYTES:
            return False
        doc = json.loads(manifest.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, ValueError, RecursionError):
        return False
    return isinstance(doc, dict) and str(doc.get("format", "")).startswith("charanim.character/")


def _manifest(c: Character) -> dict[str, Any]:
    camera: dict[str, Any] = {"K": c.K.tolist(), "R": c.R.tolist(), "C": c.C.tolist()}
    if c.focal_factor is not None:
        camera["focal_factor"] = c.focal_factor
    if c.fit_rms_px is not None:
        camera["rms_px"] = c.fit_rms_px
    from charanim import __version__

    return {
        "format": FORMAT,
        "picture": {"width": c.width, "height": c.height},
        "camera": camera,
        "start_pose": {"motion": c.motion_name, "frame": c.start_frame},
        "template": c.template,
        "layers": [
            {"name": name, "texture": f"layer_{i}.png"} for i, name in enumerate(c.layer_names)
        ],
        "background": BACKGROUND_FILE,
        "mesh": MESH_FILE,
        "preparation": {"charanim": __version__, "seconds": dict(c.timings)},
    }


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


def check_save_target(folder: str | os.PathLike[str], *, overwrite: bool = False) -> None:
    """Raise now if :func:`save_character` would refuse ``folder`` (so that a caller can
    fail before the slow preparation rather than after it).

    Raises
    ------
    InputError
        The parent folder is missing; ``folder`` is a file, a link, a folder that is not a
        charanim character (and not empty), or a character and ``overwrite`` is false.
    """
    _check_target(Path(folder), overwrite)


def _check_target(folder: Path, overwrite: bool) -> tuple[bool, bool]:
    """``(exists, is_a_character)`` for a folder that may be written; raises otherwise."""
    parent = folder.absolute().parent
    if not parent.is_dir():
        raise InputError(f"{folder}: the folder {parent} does not exist")
    existing = folder.exists() or folder.is_symlink()
    old_is_character = False
    if existing:
        if folder.is_symlink() or not folder.is_dir():
            raise InputError(f"{folder}: exists and is not a folder; not replacing it")
        old_is_character = is_character_folder(folder)
        if old_is_character and not overwrite:
            raise InputError(
                f"{folder}: a character is already saved there (pass overwrite=True, or "
                "--overwrite, to replace it)"
            )
        if old_is_character:
            _check_kept_files(folder)
        if not old_is_character and any(folder.iterdir()):
            raise InputError(
                f"{folder}: exists and is not a charanim character folder; refusing to "
                "replace it (choose another output folder)"
            )
    return existing, old_is_character


def _kept_files(folder: Path) -> list[Path]:
    """What a character folder holds beside the character's own files."""
    own = {p.name for p in character_files(folder)}
    return sorted(p for p in folder.iterdir() if p.name not in own)


def _check_kept_files(folder: Path) -> None:
    for path in _kept_files(folder):
        if OWN_NAMES.fullmatch(path.name):
            raise InputError(
                f"{path}: the saved character does not use it, but a new one may be saved "
                "under that name; move it out of the folder before replacing the character"
            )


def _discard_character(old: Path, new: Path) -> None:
    """Move what the user kept in the old character folder into the new one, then remove
    the old character's own files."""
    kept = _kept_files(old)
    for path in kept:
        target = new / path.name
        if target.exists() or target.is_symlink():
            break  # cannot happen after _check_kept_files; never replace anything
        try:
            os.rename(path, target)
        except OSError:
            break
    leftover = _kept_files(old)
    if leftover:
        # Nothing of the user's is removed: the old folder stays, hidden, beside the new one.
        _log.warning(
            "could not move %s into %s; the previous character folder is kept at %s",
            ", ".join(p.name for p in leftover),
            new,
            old,
        )
        return
    shutil.rmtree(old, ignore_errors=True)


def _write_folder(c: Character, out: Path) -> None:
    from charanim.image import write_png

    manifest = _manifest(c)
    for layer, tex in zip(manifest["layers"], c.textures, strict=True):
        write_png(out / layer["texture"], tex)
    write_png(out / BACKGROUND_FILE, c.background)
    with open(out / MESH_FILE, "wb") as f:
        np.savez_compressed(f, **{name: getattr(c, name) for name in _MESH_ARRAYS})
    # The manifest goes last: a folder with one is complete.
    (out / MANIFEST).write_text(_dumps(manifest), encoding="utf-8")


_NUMBERS = re.compile(r"\[\s+([-+0-9.eE,\s]*?)\s+\]")
_ROWS = re.compile(r"\[\s+(\[[^\[\]]*\](?:,\s*\[[^\[\]]*\])*)\s+\]")


def _dumps(doc: dict[str, Any]) -> str:
    """JSON with two-space indents and every vector or matrix of numbers on one line."""
    text = json.dumps(doc, indent=2)
    text = _NUMBERS.sub(lambda m: "[" + re.sub(r",\s+", ", ", m[1]) + "]", text)
    text = _ROWS.sub(lambda m: "[" + re.sub(r"\],\s+\[", "], [", m[1]) + "]", text)
    return text + "\n"


def _inside(folder: Path, rel: object, what: str, manifest: Path) -> Path:
    """The file ``rel`` names in the folder; refuses anything that leaves the folder."""
    if not isinstance(rel, str) or not rel:
        raise InputError(f"{manifest}: {what} must be a file name, got {rel!r}")
    pure = PurePosixPath(rel)
    if (
        pure.is_absolute()
        or PureWindowsPath(rel).is_absolute()
        or PureWindowsPath(rel).drive
        or "\\" in rel
        or ".." in pure.parts
    ):
        raise InputError(
            f"{manifest}: {what} {rel!r} is outside the character folder; it must name a "
            "file inside it"
        )
    path = folder / pure
    if not path.exists():
        raise InputError(f"{path}: missing (named by {what} in {manifest.name})")
    if not path.resolve().is_relative_to(folder.resolve()):
        raise InputError(
            f"{manifest}: {what} {rel!r} is a link to {path.resolve()}, outside the character "
            "folder"
        )
    if not path.is_file():
        raise InputError(f"{path}: not a file (named by {what} in {manifest.name})")
    return path


def _read_manifest(folder: Path) -> tuple[Path, dict[str, Any]]:
    path = folder / MANIFEST
    if path.is_dir():
        raise InputError(f"{path}: a folder, not a file; the character's manifest is broken")
    if not path.is_file():
        raise InputError(f"{path}: missing; {folder} is not a charanim character folder")
    _inside(folder, MANIFEST, "the manifest", path)
    if path.stat().st_size > MAX_MANIFEST_BYTES:
        raise InputError(f"{path}: larger than {MAX_MANIFEST_BYTES} bytes")
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except UnicodeDecodeError:
        raise InputError(f"{path}: not UTF-8 text") from None
    except ValueError as exc:
        raise InputError(f"{path}: not valid JSON ({exc})") from None
    except RecursionError:
        raise InputError(f"{path}: nested too deeply to be a character's manifest") from None
    if not isinstance(doc, dict):
        raise InputError(f"{path}: must be a JSON object")
    fmt = doc.get("format")
    if fmt != FORMAT:
        if isinstance(fmt, str) and fmt.startswith("charanim.character/"):
            raise InputError(
                f"{path}: 'format' is {fmt!r}, a version this charanim cannot read (it reads "
                f"{FORMAT!r})"
            )
        raise InputError(f"{path}: 'format' must be {FORMAT!r}, got {fmt!r}")
    known = {
        "format",
        "picture",
        "camera",
        "start_pose",
        "template",
        "layers",
        "background",
        "mesh",
        "preparation",
    }
    unknown = sorted(set(doc) - known)
    if unknown:
        raise InputError(f"{path}: unknown key(s) {', '.join(map(repr, unknown))}")
    missing = sorted(known - {"preparation"} - set(doc))
    if missing:
        raise InputError(f"{path}: missing key(s) {', '.join(map(repr, missing))}")
    return path, doc


def _field(doc: Any, key: str, kind: type | tuple[type, ...], where: str, source: Path) -> Any:
    if not isinstance(doc, dict) or key not in doc:
        raise InputError(
            f"{source}: missing '{where}.{key}'" if where else f"{source}: missing '{key}'"
        )
    value = doc[key]
    if not isinstance(value, kind) or (
        isinstance(value, bool) and bool not in (kind if isinstance(kind, tuple) else (kind,))
    ):
        name = f"{where}.{key}" if where else key
        raise InputError(f"{source}: '{name}' has the wrong type ({type(value).__name__})")
    return value


def _npy_header(z: zipfile.ZipFile, info: zipfile.ZipInfo, path: Path) -> int:
    """Check one ``.npy`` member's header against the member's size, reading only the
    header; returns the bytes its array takes."""
    name = info.filename
    try:
        with z.open(info) as f:
            version = np.lib.format.read_magic(f)
            if version == (1, 0):
                shape, _, dtype = np.lib.format.read_array_header_1_0(f)
            elif version in ((2, 0), (3, 0)):
                shape, _, dtype = np.lib.format.read_array_header_2_0(f)
            else:
                raise ValueError(f"unknown .npy version {version}")
            header_bytes = f.tell()
    except (OSError, ValueError, EOFError, zipfile.BadZipFile) as exc:
        raise InputError(f"{path}: member {name!r} is not a .npy array ({exc})") from None
    if dtype.hasobject:
        raise InputError(f"{path}: member {name!r} holds Python objects, not numbers")
    n_bytes = math.prod(shape) * dtype.itemsize
    if n_bytes > MAX_MESH_BYTES:
        raise InputError(
            f"{path}: member {name!r} claims a {'x'.join(map(str, shape))} {dtype} array "
            f"({n_bytes} bytes), over the limit of {MAX_MESH_BYTES} bytes"
        )
    if header_bytes + n_bytes != info.file_size:
        raise InputError(
            f"{path}: member {name!r} claims a {'x'.join(map(str, shape))} {dtype} array "
            f"({n_bytes} bytes) but holds {info.file_size - header_bytes} (damaged file?)"
        )
    return n_bytes


def _read_mesh(path: Path) -> dict[str, np.ndarray]:
    try:
        # Every member's header is checked against its size and the limit before any array
        # is read: np.load allocates what a header claims.
        with zipfile.ZipFile(path) as z:
            infos = z.infolist()
            total = sum(info.file_size for info in infos)
            if total > MAX_MESH_BYTES:
                raise InputError(f"{path}: the arrays take {total} bytes, over {MAX_MESH_BYTES}")
            for info in infos:
                if info.filename.endswith(".npy"):
                    _npy_header(z, info, path)
    except (OSError, zipfile.BadZipFile) as exc:
        raise InputError(f"{path}: not an .npz file ({exc})") from None
    try:
        with np.load(path, allow_pickle=False) as z:
            names = set(z.files)
            missing = sorted(set(_MESH_ARRAYS) - names)
            if missing:
                raise InputError(f"{path}: missing array(s) {', '.join(map(repr, missing))}")
            unknown = sorted(names - set(_MESH_ARRAYS))
            if unknown:
                raise InputError(f"{path}: unknown array(s) {', '.join(map(repr, unknown))}")
            return {name: z[name] for name in _MESH_ARRAYS}
    except InputError:
        raise
    except (OSError, ValueError, zipfile.BadZipFile, EOFError) as exc:
        raise InputError(f"{path}: cannot be read ({exc})") from None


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


def _read_png(
    path: Path,
    size: tuple[int, int],
    read_image: Any,
    image_error: type[Exception],
    *,
    alpha: bool = False,
) -> np.ndarray:
    from charanim.image import has_alpha, image_size

    try:
        # The size from the header first: a texture of the wrong size is refused undecoded.
        w, h = image_size(path)
        if (w, h) != size:
            raise InputError(f"{path}: is {w}x{h} but the picture is {size[0]}x{size[1]}")
        # A layer's alpha is where the layer is: without it the whole mesh would be drawn
        # opaque, background and all (a texture re-saved without transparency).
        if alpha and not has_alpha(path):
            raise InputError(
                f"{path}: a layer texture must have an alpha channel (RGBA PNG), this one has "
                "none (was it saved again without transparency?)"
            )
        img = read_image(path)
    except image_error as exc:
        raise InputError(str(exc)) from None
    return _check_texture(img, size, str(path))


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
