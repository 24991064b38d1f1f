"""Animate a prepared character with a 3D motion clip (paper §7).

:func:`animate` picks the poses (:mod:`~charanim.animate.clip`), and returns an
:class:`Animation` that deforms ``T_o`` frame by frame with ASAP -- perspectively corrected
target triangles ``f'`` (:mod:`~charanim.animate.targets`) fitted by the prefactored
:class:`~charanim.Deformer` -- and draws the layers in the depth order of the 3D pose
(:mod:`~charanim.animate.order`)::

    from charanim.animate import animate
    for frame in animate(character, load_motion("walk.bvh"), blend_in=0.5):
        ...  # (H, W, 4) uint8 RGBA
"""

from __future__ import annotations

import logging
from dataclasses import replace
from typing import Literal

import numpy as np

from charanim.animate.clip import (
    MAX_DEFAULT_FPS,
    FrameRange,
    align_to_pose,
    heading,
    parse_frames,
    pin_root,
    resample,
)
from charanim.animate.clip import blend_in as _blend_in
from charanim.animate.clip import keep_heading as _keep_heading
from charanim.animate.feet import foot_references as _foot_references
from charanim.animate.feet import foot_turns as _foot_turns
from charanim.animate.frames import DEFORMERS, Animation, AnimationMeshes
from charanim.animate.framing import (
    ROOT_MOTIONS,
    background_views,
    choose_root_motion,
    follow_offsets,
)
from charanim.animate.order import DepthOrder
from charanim.animate.sides import plan_sides
from charanim.animate.targets import TargetBuilder, bone_frames
from charanim.animate.twist import PROJECTIONS, check_projection, twisted_poses
from charanim.animate.view import FRAMINGS, animation_window
from charanim.character import Character
from charanim.errors import InputError
from charanim.motion import Motion
from charanim.render import BACKENDS, MAX_SIDE
from charanim.skeleton import INDEX, JOINTS

_log = logging.getLogger(__name__)

#: The projection of a front character when none is given (``projection=None``).
DEFAULT_PROJECTION = "twisted"

#: A clip that turns a front-template character by more than this (degrees) has its
#: heading kept by default (``keep_heading=None``), with a note.
TURN_WARNING_DEG = 45.0

__all__ = [
    "DEFAULT_PROJECTION",
    "DEFORMERS",
    "MAX_DEFAULT_FPS",
    "PROJECTIONS",
    "ROOT_MOTIONS",
    "TURN_WARNING_DEG",
    "Animation",
    "AnimationMeshes",
    "DepthOrder",
    "FrameRange",
    "TargetBuilder",
    "animate",
    "bone_frames",
    "output_size",
    "parse_frames",
]


def output_size(
    size: tuple[int, int] | float | str | None, width: int, height: int
) -> tuple[int, int]:
    """The output size for a picture of ``width x height``.

    Parameters
    ----------
    size : None, (w, h), a positive scale, or ``"WxH"`` / ``"0.5"`` text
        ``None`` keeps the picture's size; a scale multiplies both sides (rounded, at least
        1 pixel). A ``(w, h)`` of another aspect ratio stretches the picture.
    """
    if size is None:
        return (width, height)
    if isinstance(size, str):
        text = size.strip().lower()
        parts = text.split("x")
        try:
            if len(parts) == 2:
                size = (int(parts[0]), int(parts[1]))
            elif len(parts) == 1:
                size = float(parts[0])
            else:
                raise ValueError
        except ValueError:
            raise InputError(
                f"size {text!r} is neither WIDTHxHEIGHT (e.g. 1280x720) nor a scale (e.g. 0.5)"
            ) from None
    if isinstance(size, tuple | list):
        if len(size) != 2 or not all(
            isinstance(v, int | np.integer) and not isinstance(v, bool) for v in size
        ):
            raise InputError(f"size must be (width, height) integers, got {size!r}")
        w, h = int(size[0]), int(size[1])
    elif isinstance(size, int | float | np.number) and not isinstance(size, bool):
        s = float(size)
        if not (np.isfinite(s) and s > 0):
            raise InputError(f"size scale must be positive, got {s:g}")
        w, h = max(1, round(width * s)), max(1, round(height * s))
    else:
        raise InputError(f"size must be (width, height), a scale or None, got {size!r}")
    if w <= 0 or h <= 0:
        raise InputError(f"size must be positive, got {w}x{h}")
    if max(w, h) > MAX_SIDE:
        raise InputError(f"size {w}x{h} is more than {MAX_SIDE} pixels a side")
    return (w, h)


#: A joint may come no nearer to the camera than this fraction of the start pose's distance:
#: nearer, perspective blows the picture up without bound (and behind the camera it flips).
NEAR_FRACTION = 0.2


def _check_in_front(X: np.ndarray, character: Character, source: np.ndarray, pinned: bool) -> None:
    """Refuse poses that reach the camera (a walk towards it, passing it), naming the frame."""
    R, C = np.asarray(character.R, float), np.asarray(character.C, float)
    depth = (X - C) @ R[2]
    start = float(np.min((np.asarray(character.start_pose, float) - C) @ R[2]))
    near = NEAR_FRACTION * start
    nearest = depth.min(axis=1)
    if nearest.min() < near:
        k = int(np.argmax(nearest < near))
        hint = (
            "choose --frames before it"
            if pinned
            else "let the view follow it (--root-motion follow, the default), pin it with "
            "--in-place, or choose --frames before it"
        )
        raise InputError(
            f"at clip frame {source[k]:.0f} the motion brings the character within "
            f"{max(nearest[k], 0.0) / start:.0%} of the camera's distance at the start "
            f"(the clip walks towards or past the camera): {hint}"
        )


def _positive(value: object) -> bool:
    try:
        v = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        return False
    return bool(np.isfinite(v) and v > 0) and not isinstance(value, bool | str)


def _same_clip(character: Character, motion: Motion) -> bool:
    """Whether the clip is the one the character's start pose was taken from."""
    f = int(character.start_frame)
    if character.motion_name != motion.name or not (0 <= f < motion.n_frames):
        return False
    X_o = np.asarray(character.start_pose)
    scale = float(np.ptp(X_o, axis=0).max()) or 1.0
    return bool(np.allclose(motion.positions[f], X_o, rtol=0.0, atol=1e-6 * scale))


def _clip_foot_turns(
    character: Character, motion: Motion, sel: FrameRange
) -> tuple[np.ndarray, np.ndarray] | None:
    """The selected frames' :func:`~charanim.animate.feet.foot_turns` (``(N, 2, 3)``),
    against the start frame's feet where the start pose is a frame of this clip, with those
    reference feet (``(2, 3)``); or None where the clip has no toe joints (the feet then
    turn with the heading alone)."""
    if not all(f"{s}_toe" in motion.extras for s in ("l", "r")):
        return None
    toes = np.stack([motion.extras["l_toe"], motion.extras["r_toe"]], axis=1)
    if not np.isfinite(toes).all():
        return None
    ref = int(character.start_frame) if _same_clip(character, motion) else None
    turns = _foot_turns(motion.positions, toes, ref)[sel.indices]
    return turns, _foot_references(motion.positions, toes, ref)


def _blend_turns(turns: np.ndarray, n_blend: int) -> np.ndarray:
    """Ease the feet's turns in from zero (the picture's flat feet) over ``n_blend`` frames
    with the smoothstep of :func:`~charanim.animate.clip.blend_in`."""
    out = turns.copy()
    n = min(int(n_blend), len(out))
    u = np.arange(n) / max(n, 1)
    out[:n] *= (u * u * (3.0 - 2.0 * u))[:, None, None]
    return out


def animate(
    character: Character,
    motion: Motion,
    *,
    frames: str | slice | tuple[int, ...] | None = None,
    fps: float | Literal["clip"] | None = None,
    size: tuple[int, int] | float | str | None = None,
    deformer: str = "asap",
    blend_in: float = 0.0,
    in_place: bool = False,
    root_motion: str | None = None,
    keep_heading: bool | None = None,
    align: bool | None = None,
    anchor: bool = True,
    transparent: bool = False,
    backend: str = "auto",
    untangle: bool = True,
    feet: bool | None = None,
    projection: str | None = None,
    framing: str = "fit",
    swap_sides: bool | None = None,
) -> Animation:
    """Animate ``character`` with ``motion`` (paper §7).

    Parameters
    ----------
    character : Character
        The prepared character (camera, ``X_o``, ``T_o``, layers, textures).
    motion : Motion
        The clip; its canonical joints drive the handles.
    frames : "START:STOP[:STEP]", slice or None
        Clip frames to use (0-based, STOP exclusive); default all.
    fps : float, "clip" or None
        Output frame rate. ``None``: the selection's own rate (clip fps / STEP) capped at
        :data:`MAX_DEFAULT_FPS` (a 120-fps CMU clip plays at 30). ``"clip"``: exactly the
        selected frames, output frame ``k`` = clip frame ``START + k STEP``. A number
        resamples by linear interpolation of joint positions
        (:func:`~charanim.animate.clip.resample`).
    size : (width, height), scale or None
        Output size; default the picture's.
    deformer : {"asap", "arap"}
        ``"asap"`` fits the perspectively corrected triangles ``f'`` (§7); ``"arap"`` the
        rest triangles of ``T_o`` (the comparison of Fig. 5).
    blend_in : float
        Seconds over which the pose eases from the picture's ``X_o`` into the clip
        (:func:`~charanim.animate.clip.blend_in`); 0 starts on the clip's first frame.
    in_place : bool
        The same as ``root_motion="in-place"``.
    root_motion : {"keep", "follow", "in-place"} or None
        What becomes of the clip's travel (:mod:`~charanim.animate.framing`): ``"keep"``
        it (the paper); ``"follow"`` it with a virtual camera (the figure keeps its place
        and size, the background -- the picture extended beyond its borders -- pans and
        zooms); ``"in-place"``: pin the pelvis horizontally at its position in the first
        frame (with ``anchor``, the picture's). ``None`` (default): keep while the figure
        stays in view and near its start depth, else follow, with a note in
        :attr:`Animation.notes` (:func:`~charanim.animate.framing.choose_root_motion`).
    keep_heading : bool or None
        Keep the figure facing as in the picture's start pose ``X_o``: the clip's slow
        turns about the vertical are taken out (:func:`~charanim.animate.clip.keep_heading`),
        so a walk in circles stays on the side the picture shows. ``None`` (default): on
        when the character has the single-layer front template and the clip turns it by
        more than :data:`TURN_WARNING_DEG` (a front drawing has no side to turn to: its
        arms would be drawn across its body), with a note; off otherwise.
    align : bool or None
        Move the clip onto ``X_o`` (yaw, scale and translation of its first selected frame,
        :func:`~charanim.animate.clip.align_to_pose`). ``None``: only when the clip is not
        the one the start pose was taken from.
    anchor : bool
        Start where the picture is: move the clip horizontally so that its first selected
        frame's pelvis stands under ``X_o``'s (no move when the selection starts at the start
        frame of the same clip). False leaves the clip where it is in the camera's world
        (for comparisons with a ground-truth projection of the clip).
    transparent : bool
        Frames without the background, alpha = coverage.
    backend : {"auto", "gpu", "cpu", "reference"}
    untangle : bool
        Mend the triangles that the deformer turns over where handles crowd (a crease, a
        foreshortened limb) by local vertex moves (:class:`~charanim.deform.Untangler`);
        default on, off shows the raw least-squares solution.
    feet : bool or None
        Drawn feet ride foot frames at the ankles instead of the shins, each held by a
        handle at its toe (:class:`~charanim.animate.targets.TargetBuilder`): turned by
        the clip's foot where it has toe joints (:mod:`~charanim.animate.feet`: the heel
        rises, the foot swings back, turns out), else flat and turning with the body's
        heading. ``None`` (default): on for half and side characters, whose drawn feet are
        seen in profile, off for front ones (on the fidelity grid: +0.01 to +0.04 IoU from
        45° and the side, -0.006 to +0.002 from the front and the back; docs/fidelity.md).
    projection : {"plain", "twisted"} or None
        ``"plain"``: every joint projected with the fitted camera (the paper).
        ``"twisted"``: AnimatedDrawings' twisted perspective for a front character -- arms
        that reach towards or away from the camera (the zombie walk's) are swung about the
        vertical through the shoulders out to their own sides, at full length instead of
        foreshortened over the trunk or the face, while the trunk and legs keep facing the
        viewer (:func:`~charanim.animate.twist.twisted_poses`), with a note. ``None``
        (default): :data:`DEFAULT_PROJECTION` for a front character, ``"plain"`` for half
        and side ones.
    framing : {"fit", "picture"}
        ``"fit"`` (default): where the motion takes the figure past the picture's borders
        (a tight drawing raising its arms), the output zooms out, the same in every frame,
        to show the whole figure over the picture's background extended beyond its borders,
        with a note (:mod:`~charanim.animate.view`). ``"picture"``: the picture's frame.
    swap_sides : bool or None
        Where the clip shows the figure's other side (its chest pointing the other way on
        the picture, or its other shoulder nearer the camera), deform the drawing to the
        pose with left and right exchanged, or mirrored in the vertical plane through the
        camera and the pelvis and reflected back on the picture, or both
        (:mod:`~charanim.animate.sides`), so that it keeps the picture's side instead of
        turning inside out. ``None`` (default) and True: on, with a note where it happens;
        False: the paper's plain pose.

    Returns
    -------
    Animation
        Iterable of ``(H, W, 4)`` uint8 frames, with ``fps``, ``n_frames`` and ``meshes()``.

    Raises
    ------
    InputError
        Bad frames, fps, size, deformer, blend-in, backend, framing or projection (``"twisted"``
        on a character without the front template); a clip without finite positions for
        every canonical joint.
    """
    if projection is not None:
        check_projection(projection)
        if projection == "twisted" and character.template != "front":
            raise InputError(
                f"projection 'twisted' needs a front-template character, this one is "
                f"{character.template!r} (its limbs are drawn side-on already)"
            )
    if deformer not in DEFORMERS:
        raise InputError(f"deformer must be one of {', '.join(DEFORMERS)}, got {deformer!r}")
    if framing not in FRAMINGS:
        raise InputError(f"framing must be one of {', '.join(FRAMINGS)}, got {framing!r}")
    if root_motion is not None and root_motion not in ROOT_MOTIONS:
        raise InputError(
            f"root_motion must be one of {', '.join(ROOT_MOTIONS)} or None, got {root_motion!r}"
        )
    if in_place and root_motion not in (None, "in-place"):
        raise InputError(f"in_place=True contradicts root_motion={root_motion!r}")
    mode = "in-place" if in_place else root_motion
    if backend not in BACKENDS:
        raise InputError(f"backend must be one of {BACKENDS}, got {backend!r}")
    blend = float(blend_in)
    if not (np.isfinite(blend) and blend >= 0):
        raise InputError(f"blend_in must be a non-negative number of seconds, got {blend_in!r}")
    if fps is not None and fps != "clip" and not _positive(fps):
        raise InputError(f"fps must be positive, got {fps!r}")
    out_size = output_size(size, character.width, character.height)
    sel = parse_frames(frames, motion.n_frames)

    X = np.asarray(motion.positions, dtype=np.float64)[sel.indices]
    bad = ~np.isfinite(X).all(axis=(0, 2))
    if bad.any():
        raise InputError(
            f"clip {motion.name} has no position for joint {JOINTS[int(np.argmax(bad))]} "
            "(check its skeleton mapping)"
        )
    rate = motion.fps / sel.step
    if fps == "clip":
        out_fps = rate
    elif fps is None:
        out_fps = min(rate, MAX_DEFAULT_FPS)
    else:
        out_fps = float(fps)

    if align or (align is None and not _same_clip(character, motion)):
        X = align_to_pose(X, character.start_pose)
    if anchor:
        shift = character.start_pose[INDEX["pelvis"]] - X[0, INDEX["pelvis"]]
        shift[1] = 0.0  # horizontally: the clip keeps its own height above the floor
        X = X + shift
    notes: list[str] = []
    if keep_heading is None:
        turn = np.degrees(np.ptp(np.unwrap(heading(X))))
        keep_heading = bool(character.template == "front" and turn > TURN_WARNING_DEG)
        if keep_heading:
            notes.append(
                f"clip {motion.name} turns the figure by {turn:.0f} degrees, which a front "
                "drawing cannot show: it keeps facing as in the picture (--no-keep-heading "
                "to turn it)"
            )
    if keep_heading:
        X = _keep_heading(X, rate, facing=float(heading(character.start_pose[None])[0]))
    if projection is None:
        projection = DEFAULT_PROJECTION if character.template == "front" else "plain"
    if projection == "twisted":
        X, turned = twisted_poses(X, rate)
        if turned:
            notes.append(
                f"the {' and '.join(turned)} of clip {motion.name} reach towards or away "
                "from the camera: drawn swung out to the sides, the trunk facing the viewer "
                "(twisted perspective; --projection plain to project them as they are)"
            )
    if mode == "in-place":
        X = pin_root(X)
    source = sel.start + sel.step * np.arange(len(X), dtype=np.float64)
    if feet is None:
        feet = character.template != "front"
    clip_feet = _clip_foot_turns(character, motion, sel) if feet else None
    turns, references = (None, None) if clip_feet is None else clip_feet
    if not np.isclose(out_fps, rate, rtol=1e-9, atol=0.0):
        X = resample(X, rate, out_fps)
        turns = None if turns is None else resample(turns, rate, out_fps)
        source = resample(source[:, None, None], rate, out_fps)[:, 0, 0]
    K, R, C = (np.asarray(v, dtype=np.float64) for v in (character.K, character.R, character.C))
    offsets = None
    if mode is None:
        start_depth = float((character.start_pose[INDEX["pelvis"]] - C) @ R[2])
        plan = choose_root_motion(
            X,
            K,
            R,
            C,
            (character.width, character.height),
            out_fps,
            start_depth=start_depth,
            source_frames=source,
        )
        mode = plan.mode
        if plan.mode == "follow":
            offsets = plan.offsets
        if plan.note:
            notes.append(plan.note)
    elif mode == "follow":
        offsets = follow_offsets(X, out_fps)
    view = None
    if offsets is not None:
        view = background_views(X[0, INDEX["pelvis"]], offsets, K, R, C)
        X = X - offsets[:, None, :]
    if blend > 0:
        n_blend = round(blend * out_fps)
        X = _blend_in(X, character.start_pose, n_blend)
        if turns is not None:  # from the picture's flat feet into the clip's, as the poses
            turns = _blend_turns(turns, n_blend)
    sides = None
    if swap_sides is None or swap_sides:
        sides = replace(plan_sides(X, character.start_pose, C), foot_references=references)
        if sides.any:
            turned = int((sides.exchanged | sides.mirrored).sum())
            notes.append(
                f"in {turned} of {len(X)} frames clip {motion.name} shows the figure's other "
                "side, which the picture does not: drawn there mirrored or with left and "
                "right exchanged, keeping the picture's side (--no-swap-sides follows the "
                "clip)"
            )
    for note in notes:
        _log.info("%s", note)
    _check_in_front(X, character, source, mode != "keep")
    anim = Animation(
        character,
        X,
        out_fps,
        out_size,
        deformer=deformer,
        transparent=transparent,
        backend=backend,
        source_frames=source,
        untangle=untangle,
        background_view=view,
        notes=notes,
        feet=feet,
        foot_turns=turns,
        sides=sides,
    )
    anim.root_motion = mode
    anim.projection = projection
    fit = animation_window(anim) if framing == "fit" else None
    if fit is not None:
        # The window applies to the figure and, after the follow camera's view, to the
        # background.
        base = np.tile(np.eye(2, 3), (len(X), 1, 1)) if view is None else view
        anim.background_view = fit[None, :, :2] @ base
        anim.background_view[:, :, 2] += fit[:, 2]
        anim.view = fit
        note = (
            f"the motion takes the figure past the picture's borders: the view zooms out to "
            f"{fit[0, 0]:.0%} to show all of it (--framing picture keeps the picture's frame)"
        )
        anim.notes.append(note)
        _log.info("%s", note)
    return anim
