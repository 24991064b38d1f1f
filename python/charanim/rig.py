"""Exporting an animated character as a rig for game engines.

:func:`export_rig` writes one JSON file, format ``charanim.rig/1``: the layered mesh
(triangles, the layer of each triangle, texture coordinates, one texture per layer)
and, per frame, the deformed vertex positions and the 2D joints::

    {"format": "charanim.rig/1",
     "fps": 24.0,
     "image": {"width": 640, "height": 480},
     "mesh": {"triangles": [[0, 1, 2], ...], "triangle_layer": [0, ...],
              "uvs": [[0.5, 0.25], ...],
              "layers": [{"name": "body", "texture": "body.png"}, ...]},
     "frames": [{"joints": {"head": [320.0, 80.5], ...},
                 "vertices": [[321.25, 100.0], ...]},
                ...]}

Positions (vertices, joints) are image pixels, x right and y down, rounded to 0.01 px
to keep files small. Draw the triangles without back-face culling: a deformed triangle may
turn over, and in the frames where the drawing is mirrored to keep the picture's side
(:mod:`charanim.animate.sides`) every triangle is wound the other way. Texture coordinates
are in [0, 1] of each layer's texture, u right and v down, rounded to 1e-6. Triangles
index ``uvs`` and each frame's ``vertices``; layers are listed bottom (drawn first) to top,
as in the saved character. Texture paths are stored as given (with ``/`` separators); give
them relative to the JSON's folder so that the rig can be moved.

The file is streamed: frames are consumed one at a time and written to a temporary
beside the output, which is renamed into place only when every frame was written, so an
error (or Ctrl-C) leaves nothing under the final name and keeps an existing file intact.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from itertools import zip_longest
from pathlib import Path
from typing import IO, Any

import numpy as np

from charanim._fs import partial_name, sweep_partials
from charanim.errors import InputError

#: The ``format`` string of the files :func:`export_rig` writes.
RIG_FORMAT = "charanim.rig/1"

_MISSING = object()


@dataclass(frozen=True)
class RigReport:
    """What :func:`export_rig` wrote: the file and the sizes of its contents."""

    path: Path
    n_frames: int
    n_vertices: int
    n_triangles: int
    n_layers: int
    joint_names: tuple[str, ...]


def _dump(obj: object) -> str:
    return json.dumps(obj, separators=(",", ":"), allow_nan=False)


def _points(arr: object, what: str, n: int | None, decimals: int) -> list[list[float]]:
    try:
        a = np.asarray(arr, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise InputError(f"{what}: expected an (N, 2) float array") from exc
    if a.ndim != 2 or a.shape[1] != 2 or (n is not None and a.shape[0] != n):
        want = "(N, 2)" if n is None else f"({n}, 2)"
        raise InputError(f"{what}: expected shape {want}, got {a.shape}")
    if not np.isfinite(a).all():
        raise InputError(f"{what}: holds NaN or infinite values")
    return np.round(a, decimals).tolist()


def _indices(arr: object, what: str, shape: tuple[int, ...], bound: int, bound_name: str) -> list:
    a = np.asarray(arr)
    if a.size and not np.issubdtype(a.dtype, np.integer):
        raise InputError(f"{what}: expected integers, got {a.dtype}")
    if a.shape != shape:
        want = "(" + ", ".join("T" if d < 0 else str(d) for d in shape) + ")"
        raise InputError(f"{what}: expected shape {want}, got {a.shape}")
    if a.size and (a.min() < 0 or a.max() >= bound):
        raise InputError(
            f"{what}: values must be in [0, {bound}) ({bound_name}), got [{a.min()}, {a.max()}]"
        )
    return a.astype(np.int64).tolist()


def _check_fps(fps: object) -> float:
    if isinstance(fps, bool) or not isinstance(fps, (int, float, np.integer, np.floating)):
        raise InputError(f"fps must be a number, got {type(fps).__name__} {fps!r}")
    if not math.isfinite(float(fps)) or float(fps) <= 0:
        raise InputError(f"fps must be a finite number > 0, got {fps!r}")
    return float(fps)


def export_rig(
    path: str | os.PathLike[str],
    *,
    triangles: np.ndarray,
    triangle_layer: np.ndarray,
    layer_textures: Sequence[str | os.PathLike[str]],
    uvs: np.ndarray,
    frames_vertices: Iterable[np.ndarray],
    frames_joints: Iterable[Mapping[str, Sequence[float]]],
    fps: float,
    image_size: tuple[int, int],
    layer_names: Sequence[str] | None = None,
) -> RigReport:
    """Write an animated layered mesh as one ``charanim.rig/1`` JSON file.

    Parameters
    ----------
    path : path-like
        The ``.json`` file to write (replaced atomically if it exists).
    triangles : (T, 3) int array
        Vertex indices of each triangle.
    triangle_layer : (T,) int array
        Layer of each triangle, indexing ``layer_textures``.
    layer_textures : list of L str or path-like
        Texture of each layer, bottom to top.
    uvs : (V, 2) float array
        Texture coordinates of each vertex, in [0, 1].
    frames_vertices : iterable of (V, 2) float arrays
        Deformed vertex positions of each frame, in image pixels.
    frames_joints : iterable of dict name -> (x, y)
        2D joints of each frame, in image pixels; the same names in every frame.
    fps : float
        Frames per second, > 0.
    image_size : (width, height)
        Size of the picture the pixel coordinates refer to.
    layer_names : list of L str, optional
        Names of the layers; by default each texture's file name without suffix.

    Returns
    -------
    RigReport

    Raises
    ------
    InputError
        Malformed or inconsistent arrays, NaN coordinates, frames_vertices and
        frames_joints of different lengths, zero frames, or an output folder that does
        not exist. Nothing is left under ``path`` when it raises.
    """
    p = Path(path)
    if not p.parent.is_dir():
        raise InputError(f"{p}: the output folder {p.parent} does not exist")
    if p.is_dir():
        raise InputError(f"{p}: is a folder; give a .json file name")
    fps_value = _check_fps(fps)
    try:
        width, height = (int(v) for v in image_size)
    except (TypeError, ValueError) as exc:
        raise InputError(
            f"image_size must be (width, height) integers, got {image_size!r}"
        ) from exc
    if width < 1 or height < 1:
        raise InputError(f"image_size must be at least 1x1, got {width}x{height}")

    textures = [Path(t).as_posix() if isinstance(t, os.PathLike) else t for t in layer_textures]
    if not textures or not all(isinstance(t, str) and t for t in textures):
        raise InputError("layer_textures: expected a non-empty list of texture paths")
    n_layers = len(textures)
    if layer_names is None:
        names = [Path(t).stem for t in textures]
    else:
        names = list(layer_names)
        if len(names) != n_layers or not all(isinstance(n, str) for n in names):
            raise InputError(f"layer_names: expected {n_layers} strings, one per layer texture")

    uv_list = _points(uvs, "uvs", None, 6)
    n_vertices = len(uv_list)
    if n_vertices < 3:
        raise InputError(f"uvs: a mesh needs at least 3 vertices, got {n_vertices}")
    tri_arr = np.asarray(triangles)
    n_tri = tri_arr.shape[0] if tri_arr.ndim >= 1 else 0
    tri_list = _indices(triangles, "triangles", (n_tri, 3), n_vertices, "the number of vertices")
    if n_tri == 0:
        raise InputError("triangles: the mesh has no triangles")
    layer_list = _indices(triangle_layer, "triangle_layer", (n_tri,), n_layers, "the layer count")

    header = {
        "format": RIG_FORMAT,
        "fps": fps_value,
        "image": {"width": width, "height": height},
        "mesh": {
            "triangles": tri_list,
            "triangle_layer": layer_list,
            "uvs": uv_list,
            "layers": [{"name": n, "texture": t} for n, t in zip(names, textures, strict=True)],
        },
    }

    sweep_partials(p)  # what a killed run of this output left behind
    tmp = partial_name(p)
    n_frames = 0
    joint_names: tuple[str, ...] = ()
    try:
        with open(tmp, "w", encoding="utf-8") as fp:
            head = _dump(header)
            fp.write(head[:-1] + ',"frames":[')
            pairs = zip_longest(frames_vertices, frames_joints, fillvalue=_MISSING)
            for i, (verts, joints) in enumerate(pairs):
                if verts is _MISSING or joints is _MISSING:
                    raise InputError(
                        f"frames_vertices and frames_joints have different lengths "
                        f"(one ends at frame {i})"
                    )
                names_i = _write_frame(fp, i, verts, joints, n_vertices, joint_names)  # type: ignore[arg-type]
                if i == 0:
                    joint_names = names_i
                n_frames += 1
            if n_frames == 0:
                raise InputError(f"{p}: no frames; nothing was written")
            fp.write("\n]}\n")
        os.replace(tmp, p)
    finally:
        tmp.unlink(missing_ok=True)
    return RigReport(p, n_frames, n_vertices, n_tri, n_layers, joint_names)


def animation_rig(path: str | os.PathLike[str], animation: Any) -> RigReport:
    """Write an :class:`~charanim.Animation` as a ``charanim.rig/1`` file with its textures.

    The layer textures are written beside the JSON as ``STEM.K_NAME.png`` (referred to by
    file name, so the rig and its textures move together); every frame is deformed (no
    drawing) and its vertices and projected joints written by :func:`export_rig`.

    Parameters
    ----------
    path : path-like
        The ``.json`` file.
    animation : Animation
        Its ``character``, ``fps`` and ``meshes()`` are used.

    Returns
    -------
    RigReport
    """
    from charanim.image import write_png
    from charanim.skeleton import JOINTS

    out = Path(path)
    if not out.parent.is_dir():
        raise InputError(f"{out}: the output folder {out.parent} does not exist")
    c = animation.character
    meshes = animation.meshes()
    textures = []
    for k, (name, tex) in enumerate(zip(c.layer_names, c.textures, strict=True)):
        tex_path = out.with_name(f"{out.stem}.{k}_{name}.png")
        sweep_partials(tex_path)  # what a killed run left beside it
        write_png(tex_path, tex)
        textures.append(tex_path.name)
    uvs = (np.asarray(c.rest_vertices) + 0.5) / np.array([c.width, c.height], dtype=np.float64)
    joints = (
        {name: meshes.joints[f, j].tolist() for j, name in enumerate(JOINTS)}
        for f in range(len(meshes.joints))
    )
    return export_rig(
        out,
        triangles=c.triangles,
        triangle_layer=c.triangle_layer,
        layer_textures=textures,
        uvs=np.clip(uvs, 0.0, 1.0),
        frames_vertices=iter(meshes.vertices),
        frames_joints=joints,
        fps=animation.fps,
        image_size=(c.width, c.height),
        layer_names=list(c.layer_names),
    )


def _write_frame(
    fp: IO[str],
    i: int,
    verts: np.ndarray,
    joints: Mapping[str, Sequence[float]],
    n_vertices: int,
    first_names: tuple[str, ...],
) -> tuple[str, ...]:
    if not isinstance(joints, Mapping):
        raise InputError(f"frame {i}: joints must be a dict name -> (x, y)")
    names = tuple(joints)
    if i > 0 and set(names) != set(first_names):
        diff = sorted(set(names) ^ set(first_names))
        raise InputError(f"frame {i}: joints differ from the first frame's ({', '.join(diff)})")
    xy = _points([joints[n] for n in names], f"frame {i} joints", len(names), 2) if names else []
    frame = {
        "joints": dict(zip(names, xy, strict=True)),
        "vertices": _points(verts, f"frame {i} vertices", n_vertices, 2),
    }
    fp.write(("\n" if i == 0 else ",\n") + _dump(frame))
    return names


def read_rig(path: str | os.PathLike[str]) -> dict:
    """Read a ``charanim.rig/1`` file back as a dict (for tests and tools).

    Raises
    ------
    InputError
        Not JSON, or not a ``charanim.rig/1`` file.
    """
    p = Path(path)
    try:
        with open(p, encoding="utf-8") as fp:
            data = json.load(fp)
    except (OSError, ValueError) as exc:
        raise InputError(f"{p}: not a readable JSON file: {exc}") from exc
    if not isinstance(data, dict) or data.get("format") != RIG_FORMAT:
        raise InputError(f"{p}: not a {RIG_FORMAT} file")
    return data


__all__ = ["RIG_FORMAT", "RigReport", "animation_rig", "export_rig", "read_rig"]
