"""The checks of a character's fields, shared by :meth:`Character.validated
<charanim.character.Character.validated>` and :func:`~charanim.character.load_character`:
the mesh arrays' shapes, dtypes and ranges (weights summing to 1, counter-clockwise
triangles), the camera, the picture-sized textures and the opaque background, the scalars.
Each raises :class:`~charanim.errors.InputError` naming the character and the field."""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any, Final

import numpy as np

from charanim.errors import InputError
from charanim.skeleton import BONES, JOINTS

#: The shape templates a character can be fitted with (paper §6, Fig. 3).
TEMPLATES: Final[tuple[str, ...]] = ("front", "half", "side")

#: Tolerance on the rows of ``vertex_bone_weights`` summing to 1.
WEIGHT_TOLERANCE: Final[float] = 1e-6

_J = len(JOINTS)
_B = len(BONES)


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
