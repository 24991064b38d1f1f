"""Prepare a character from one picture: the slow steps of paper §5-§6, run once.

:func:`prepare_character` runs, in order:

1. ``read``: the picture (and the mask, which must have the picture's size);
2. ``camera``: the camera and start pose X_o fitted to the 2D joints over the clip
   (:func:`charanim.camera.fit_camera`, §5); joints the user did not place are filled in
   from the re-projected start pose;
3. ``shape``: the shape template chosen, fitted by ARAP to the joints and snapped to the
   silhouette (mask, the picture's alpha, or GrabCut), giving T' and the start shape T_o
   (:func:`charanim.shapes.fit_shape`, §6);
4. ``layers``: each layer of T' rasterised into a coverage mask, front to back, with the
   renderer's own pixel rule (so a texture's edge is where animation draws it);
5. ``textures``: the picture cut into one texture per layer with alpha mattes, and the
   background completed where the character was (:func:`charanim.textures.cut_layers`);
6. ``assemble``: the :class:`~charanim.character.Character`, checked.

Each step is timed (``Character.timings``, also logged on the ``charanim.prepare``
logger); a progress bar on stderr follows the steps when it is a terminal. With
``debug_dir`` every intermediate result is also drawn as a picture.
"""

from __future__ import annotations

import logging
import os
import sys
import time
from collections.abc import Iterator, Mapping, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import Any, Final

import numpy as np

from charanim.character import TEMPLATES, Character
from charanim.errors import ImageError, InputError
from charanim.joints import MARGIN, Joints2D
from charanim.skeleton import JOINTS

log = logging.getLogger(__name__)

#: The steps of :func:`prepare_character`, in order (the keys of ``Character.timings``;
#: ``debug`` only with ``debug_dir``).
STEPS: Final[tuple[str, ...]] = ("read", "camera", "shape", "layers", "textures", "assemble")


class _Steps:
    """Times the steps and drives the progress bar."""

    def __init__(self, enabled: bool, total: int) -> None:
        self.timings: dict[str, float] = {}
        self.bar = None
        if enabled:  # tqdm is imported only to be shown
            from tqdm import tqdm

            self.bar = tqdm(
                total=total,
                desc="preparing",
                unit="step",
                file=sys.stderr,
                leave=False,
                bar_format="{desc}: {n_fmt}/{total_fmt}{postfix} [{elapsed}]",
            )

    @contextmanager
    def step(self, name: str) -> Iterator[None]:
        if self.bar is not None:
            self.bar.set_postfix_str(name, refresh=True)
        t0 = time.perf_counter()
        yield
        self.timings[name] = time.perf_counter() - t0
        log.info("prepare: %s took %.3f s", name, self.timings[name])
        if self.bar is not None:
            self.bar.update(1)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


def _picture(picture: Any) -> tuple[np.ndarray, str]:
    from charanim.image import read_image

    if isinstance(picture, str | os.PathLike):
        return read_image(picture), str(picture)
    arr = np.asarray(picture)
    if arr.dtype != np.uint8 or arr.ndim != 3 or arr.shape[2] not in (3, 4) or 0 in arr.shape:
        raise ImageError(
            f"picture: expected an (H, W, 3|4) uint8 array, got {arr.dtype} {arr.shape}"
        )
    from charanim.image import MAX_PIXELS

    if arr.shape[0] * arr.shape[1] > MAX_PIXELS:
        raise ImageError(f"picture: over the limit of {MAX_PIXELS} pixels")
    if arr.shape[2] == 3:
        arr = np.concatenate([arr, np.full((*arr.shape[:2], 1), 255, np.uint8)], axis=2)
    return np.ascontiguousarray(arr), "picture"


def _mask(mask: Any, size: tuple[int, int]) -> np.ndarray | None:
    from charanim.image import read_mask

    if mask is None:
        return None
    if isinstance(mask, str | os.PathLike):
        return read_mask(mask, size=size)
    arr = np.asarray(mask)
    if arr.ndim == 3 and arr.shape[2] == 1:
        arr = arr[..., 0]
    if arr.ndim != 2:
        raise ImageError(f"mask: expected an (H, W) array, got shape {arr.shape}")
    if (arr.shape[1], arr.shape[0]) != size:
        raise ImageError(
            f"mask: is {arr.shape[1]}x{arr.shape[0]} but the picture is {size[0]}x{size[1]}"
        )
    if arr.dtype == np.uint8:
        return arr.astype(np.float32) / 255.0
    if arr.dtype == bool:
        return arr.astype(np.float32)
    if arr.dtype.kind != "f" or not np.all(np.isfinite(arr)) or arr.min() < 0 or arr.max() > 1:
        raise ImageError("mask: a float mask must hold finite values in [0, 1]")
    return arr.astype(np.float32)


def complete_joints(joints: Joints2D, reprojected: Mapping[str, tuple[float, float]]) -> Joints2D:
    """Fill in the canonical joints the user did not place from the re-projected start pose.

    Placed joints, inactive or not, keep their positions. A filled-in joint far outside the
    picture is pulled in to the border :data:`charanim.joints.MARGIN` allows.

    Parameters
    ----------
    joints : Joints2D
    reprojected : dict of str to (float, float)
        ``CameraFit.reprojected``: every joint of X_o projected by the fitted camera.

    Returns
    -------
    Joints2D
        Every name of :data:`charanim.skeleton.JOINTS` placed.
    """
    w, h = joints.width, joints.height
    placed = dict(joints.joints)
    for name in JOINTS:
        if name not in placed:
            if name not in reprojected:
                raise InputError(f"joint {name!r} is neither placed nor re-projected")
            x, y = reprojected[name]
            placed[name] = (
                float(np.clip(x, -MARGIN * w, (1 + MARGIN) * w)),
                float(np.clip(y, -MARGIN * h, (1 + MARGIN) * h)),
            )
    return Joints2D(w, h, placed, joints.inactive)


def _body_parts(shape: Any, size_hw: tuple[int, int]) -> list[np.ndarray | None]:
    """The layered front template's part maps for :func:`~charanim.textures.cut_layers`:
    the body layer's (its trunk and the limbs it keeps), None for the limb layers."""
    names = list(shape.layer_names)
    keep = [n for n in names if n != "body"]
    body = nearest_parts(shape.joints, size_hw, without=keep)
    return [body if n == "body" else None for n in names]


def nearest_parts(joints: Any, shape: tuple[int, int], without: Sequence[str] = ()) -> np.ndarray:
    """For every pixel, the body part whose bones are nearest: 0 the trunk and head, then
    each limb of :data:`charanim.shapes.templates.FRONT_LIMBS` in its order (1..4).

    Parameters
    ----------
    joints : (16, 2) float array
        Picture pixels in :data:`charanim.skeleton.JOINTS` order.
    shape : (H, W)
    without : sequence of str
        Limbs left out (their layers are others): no pixel is theirs.

    Returns
    -------
    (H, W) int64 array
    """
    import cv2
    from scipy import ndimage

    from charanim.shapes.templates import FRONT_LIMBS
    from charanim.skeleton import BONES, INDEX

    j = np.asarray(joints, dtype=np.float64)
    limb_bones = [set(b) for b in FRONT_LIMBS.values()]
    groups = [[b for b in BONES if not any(b in lb for lb in limb_bones)]]
    groups += [[] if k in without else list(b) for k, b in FRONT_LIMBS.items()]
    dist = np.empty((len(groups), *shape), dtype=np.float64)
    for g, bones in enumerate(groups):
        lines = np.zeros(shape, np.uint8)
        for a, b in bones:
            p, q = (tuple(int(v) for v in np.rint(j[INDEX[n]])) for n in (a, b))
            cv2.line(lines, p, q, 1, 1)
        dist[g] = ndimage.distance_transform_edt(lines == 0) if lines.any() else np.inf
    return np.argmin(dist, axis=0).astype(np.int64)


def layer_coverage(shape: Any, size: tuple[int, int]) -> list[np.ndarray]:
    """Rasterise each layer of T' into a coverage mask, front to back (layer 0 first).

    Drawn by the renderer's CPU rasteriser (pixel centres inside a triangle, top-left rule),
    so a pixel belongs to a layer exactly when animation would draw it at rest.

    Parameters
    ----------
    shape : FittedShape
        ``rest_vertices (V, 2)``, ``triangles (T, 3)``, ``triangle_layer (T,)`` and
        ``layer_names`` are used.
    size : (width, height)

    Returns
    -------
    list of (H, W) float32 arrays
        1 inside the layer, 0 outside.
    """
    from charanim.render import Renderer

    verts = np.ascontiguousarray(shape.rest_vertices, dtype=np.float64)
    tris = np.asarray(shape.triangles, dtype=np.int64)
    layer = np.asarray(shape.triangle_layer, dtype=np.int64)
    white = np.full((1, 1, 4), 255, np.uint8)
    renderer = Renderer(size[0], size[1], [white], transparent=True, backend="cpu")
    uvs = np.zeros_like(verts)
    out = []
    for i in range(len(shape.layer_names)):
        frame = renderer.render([(verts, uvs, tris[layer == i])])
        out.append(frame[..., 3].astype(np.float32) / 255.0)
    return out


def prepare_character(
    picture: str | os.PathLike[str] | np.ndarray,
    joints: Joints2D | str | os.PathLike[str],
    motion: Any,
    *,
    mask: str | os.PathLike[str] | np.ndarray | None = None,
    template: str | None = None,
    limb_layers: str = "auto",
    fov_deg: float | None = None,
    progress: bool = True,
    debug_dir: str | os.PathLike[str] | None = None,
) -> Character:
    """Prepare the character in a picture for animation (paper §5-§6).

    Parameters
    ----------
    picture : path-like or (H, W, 3|4) uint8 array
        The picture (see :func:`charanim.image.read_image` for what is refused).
    joints : Joints2D or path-like
        The 2D joints placed on it (a file is read with :func:`charanim.joints.read_joints`);
        their picture size must be the picture's.
    motion : Motion or path-like
        The clip the start pose is taken from (a file is read with
        :func:`charanim.motion.load_motion`).
    mask : path-like or (H, W) array, optional
        The character's silhouette (grey or alpha; non-zero = figure), the picture's size.
        Without it the picture's alpha is used when it has any transparency, else GrabCut.
    template : {"front", "half", "side"}, optional
        Force a shape template; by default it is chosen from the camera and the start pose.
    limb_layers : {"auto", "none", "all"}
        ``front`` template: which arms and legs get a layer of their own over the body
        (:func:`charanim.shapes.limbs.front_layers`).
    fov_deg : float, optional
        Fix the camera's field of view (degrees) instead of fitting the focal factor.
    progress : bool
        Show a progress bar on stderr (only when stderr is a terminal).
    debug_dir : path-like, optional
        Write pictures of every step there: ``fit.png`` (joints and fitted pose),
        ``silhouette.png``, ``mesh.png`` (the fitted mesh T' over the picture),
        ``start_mesh.png`` (the start shape T_o), ``coverage.png`` (the layers),
        ``layer_<i>.png`` (each texture over a checkerboard) and ``background.png``.

    Returns
    -------
    Character
        Validated; ``timings`` holds the seconds of each of :data:`STEPS`.

    Raises
    ------
    InputError
        A missing, empty, corrupt or oversized picture or mask
        (:class:`~charanim.errors.ImageError`), a mask or joints of another size, a bad
        option, or a clip or joints file that cannot be read.
    """
    if template is not None and template not in TEMPLATES:
        raise InputError(f"template must be one of {', '.join(TEMPLATES)}, got {template!r}")
    debug = None if debug_dir is None else Path(debug_dir)
    if debug is not None and debug.exists() and not debug.is_dir():
        raise InputError(f"{debug}: the debug folder is a file")
    enabled = bool(progress) and sys.stderr.isatty()
    steps = _Steps(enabled, len(STEPS) + (debug is not None))
    try:
        with steps.step("read"):
            image, source = _picture(picture)
            size = (image.shape[1], image.shape[0])
            silhouette_mask = _mask(mask, size)
            joints = _joints(joints, size, source)
            motion = _motion(motion)
        with steps.step("camera"):
            from charanim.camera import fit_camera

            fit = fit_camera(joints, motion, size, fov_deg=fov_deg)
            if not fit.converged:
                log.warning("the camera fit did not converge (%.1f px RMS)", fit.rms_px)
            if fit.swap_suspected:
                log.warning(
                    "the joints fit much better with left and right swapped (%.1f px vs %.1f "
                    "px): were they labelled from the viewer's side? Left and right are the "
                    "character's own.",
                    fit.swapped_rms_px,
                    fit.rms_px,
                )
            start_pose = np.array(motion.positions[fit.start_frame], dtype=np.float64)
            full = complete_joints(joints, fit.reprojected)
        with steps.step("shape"):
            from charanim.shapes import fit_shape

            shape = fit_shape(
                image,
                full,
                fit,
                start_pose,
                mask=silhouette_mask,
                template=template,
                limb_layers=limb_layers,
            )
        with steps.step("layers"):
            coverage = layer_coverage(shape, size)
        with steps.step("textures"):
            from charanim.shapes.silhouette import GRABCUT_UNCERTAINTY
            from charanim.shapes.templates import figure_height
            from charanim.textures import cut_layers

            # The layered front template guesses its body's outline under the limbs.
            layered = shape.template == "front" and len(shape.layer_names) > 1
            # A segmentation may miss parts of the figure: complete the background beyond.
            unsure = 0.0
            if shape.silhouette_source == "grabcut":
                unsure = GRABCUT_UNCERTAINTY * figure_height(shape.joints)
            textures, background = cut_layers(
                image,
                coverage,
                # The background seen through the figure is no layer's colour.
                np.where(shape.see_through, np.float32(0.0), shape.silhouette),
                trim_hidden=layered,
                uncertainty_px=unsure,
                parts=_body_parts(shape, (size[1], size[0])) if layered else None,
                by_colour=layered,
            )
            background = np.array(background, dtype=np.uint8)
            background[..., 3] = 255
        with steps.step("assemble"):
            character = Character(
                width=size[0],
                height=size[1],
                K=fit.K,
                R=fit.R,
                C=fit.C,
                start_pose=start_pose,
                motion_name=str(motion.name),
                start_frame=int(fit.start_frame),
                template=_template_name(shape.template),
                rest_vertices=shape.rest_vertices,
                start_vertices=shape.start_vertices,
                triangles=shape.triangles,
                triangle_layer=shape.triangle_layer,
                layer_names=tuple(shape.layer_names),
                joint_vertex=shape.joint_vertex,
                bone_vertex=shape.bone_vertex,
                bone_vertex_bone=shape.bone_vertex_bone,
                bone_vertex_t=shape.bone_vertex_t,
                vertex_bone_weights=shape.vertex_bone_weights,
                inflation=shape.inflation,
                textures=tuple(np.asarray(t, dtype=np.uint8) for t in textures),
                background=background,
                focal_factor=float(fit.focal_factor),
                fit_rms_px=float(fit.rms_px),
            ).validated("prepared character")
        if debug is not None:
            with steps.step("debug"):
                write_debug(debug, image, full, fit, shape, coverage, character)
    finally:
        steps.close()
    # Timings go into the character last, so the ``assemble`` step is counted too.
    return Character(**{**character.__dict__, "timings": dict(steps.timings)})


def _joints(joints: Any, size: tuple[int, int], source: str) -> Joints2D:
    if isinstance(joints, str | os.PathLike):
        from charanim.joints import read_joints

        joints = read_joints(joints)
    if not isinstance(joints, Joints2D):
        raise InputError(f"joints must be a Joints2D or a file, got {type(joints).__name__}")
    if (joints.width, joints.height) != size:
        raise InputError(
            f"the joints were placed on a {joints.width}x{joints.height} picture but {source} "
            f"is {size[0]}x{size[1]}"
        )
    return joints


def _motion(motion: Any) -> Any:
    if isinstance(motion, str | os.PathLike):
        from charanim.motion import load_motion

        return load_motion(motion)
    if not hasattr(motion, "positions") or not hasattr(motion, "name"):
        raise InputError(f"motion must be a Motion or a BVH file, got {type(motion).__name__}")
    return motion


def _template_name(template: Any) -> str:
    name = template if isinstance(template, str) else getattr(template, "name", template)
    return str(name)


def checkerboard(height: int, width: int, cell: int = 16) -> np.ndarray:
    """(H, W, 3) uint8 light grey checkerboard, the backdrop transparent pixels are shown on."""
    yy, xx = np.mgrid[:height, :width]
    dark = ((yy // cell + xx // cell) % 2).astype(bool)
    out = np.full((height, width, 3), 235, np.uint8)
    out[dark] = 200
    return out


def over_checkerboard(rgba: np.ndarray) -> np.ndarray:
    """(H, W, 3) uint8: a straight-alpha RGBA picture composited over :func:`checkerboard`."""
    h, w = rgba.shape[:2]
    a = rgba[..., 3:4].astype(np.float32) / 255.0
    out = rgba[..., :3].astype(np.float32) * a + checkerboard(h, w).astype(np.float32) * (1 - a)
    return np.clip(out + 0.5, 0, 255).astype(np.uint8)


def write_debug(
    folder: Path,
    picture: np.ndarray,
    joints: Joints2D,
    fit: Any,
    shape: Any,
    coverage: list[np.ndarray],
    character: Character,
) -> list[Path]:
    """Write the debug pictures of :func:`prepare_character` into ``folder``.

    Returns
    -------
    list of Path
        The files written.
    """
    from charanim.image import write_png
    from charanim.overlay import fit_overlay

    folder.mkdir(parents=True, exist_ok=True)
    pictures: dict[str, np.ndarray] = {"fit.png": fit_overlay(picture, joints, fit)}
    try:
        from charanim.shapes import draw_mesh

        pictures["mesh.png"] = np.asarray(draw_mesh(picture, shape), dtype=np.uint8)
        start = draw_mesh(picture, shape, vertices="start")
        pictures["start_mesh.png"] = np.asarray(start, dtype=np.uint8)
    except ImportError:  # pragma: no cover - draw_mesh is part of charanim.shapes
        pass
    sil = (np.clip(np.asarray(shape.silhouette, dtype=np.float32), 0, 1) * 255).astype(np.uint8)
    pictures["silhouette.png"] = np.repeat(sil[..., None], 3, axis=2)
    pictures["coverage.png"] = _coverage_picture(coverage)
    for i, tex in enumerate(character.textures):
        pictures[f"layer_{i}.png"] = over_checkerboard(tex)
    pictures["background.png"] = character.background
    written = []
    for name, img in pictures.items():
        write_png(folder / name, np.ascontiguousarray(img))
        written.append(folder / name)
    return written


_LAYER_COLOURS: Final = np.array(
    [[230, 80, 60], [60, 160, 230], [90, 200, 90], [230, 190, 50], [180, 90, 220]], np.float32
)


def _coverage_picture(coverage: list[np.ndarray]) -> np.ndarray:
    """Every layer's coverage in its own colour, back layers drawn first."""
    h, w = coverage[0].shape
    out = np.full((h, w, 3), 255.0, np.float32)
    for i in reversed(range(len(coverage))):
        a = coverage[i][..., None]
        out = _LAYER_COLOURS[i % len(_LAYER_COLOURS)] * a + out * (1 - a)
    return out.astype(np.uint8)


__all__ = [
    "STEPS",
    "checkerboard",
    "complete_joints",
    "layer_coverage",
    "nearest_parts",
    "over_checkerboard",
    "prepare_character",
    "write_debug",
]
