"""charanim for scripts and notebooks: a picture in, an animation out, in three calls::

    import charanim

    hero = charanim.prepare("photo.jpg")             # joints from photo.joints.json
    hero.save("hero/")                               # ... and later charanim.Character.load
    anim = hero.animate("walk_cmu131_01", frames="0:240")
    anim.save("walk.mp4")                            # or .webm .gif .png (sheet) or a folder
    anim                                             # in Jupyter: a looping video

:func:`prepare` takes what the ``charanim prepare`` command takes (a picture file, an
AnimatedDrawings folder or a bundled character's name), and also a PIL image or an array;
:func:`animate` (``Character.animate``) what ``charanim animate`` takes. Both resolve their
inputs by the rules of :mod:`charanim.inputs`, as the commands do, and raise the same
:class:`~charanim.errors.InputError` messages for the same mistakes.
"""

from __future__ import annotations

import logging
import os
from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal, TypeGuard

import numpy as np

from charanim.errors import ImageError, InputError

_log = logging.getLogger(__name__)

if TYPE_CHECKING:
    from PIL import Image

    from charanim.animate import Animation
    from charanim.character import Character
    from charanim.joints import Joints2D
    from charanim.motion import Motion

    #: A picture: a file, an AnimatedDrawings folder, a bundled name, a PIL image or pixels.
    PictureLike = str | os.PathLike[str] | np.ndarray | Image.Image
    #: 2D joints: a file, a dict of joint name -> (x, y) (or a whole document), a Joints2D.
    JointsLike = str | os.PathLike[str] | Mapping[str, Any] | Joints2D
    #: A clip: a bundled clip's name, a BVH file or a loaded Motion.
    MotionLike = str | os.PathLike[str] | Motion
    #: A mask: a file, a PIL image or an (H, W) array.
    MaskLike = str | os.PathLike[str] | np.ndarray | Image.Image

__all__ = ["PreparedInputs", "animate", "load_or_prepare", "prepare", "resolve_inputs"]


class PreparedInputs:
    """A picture argument resolved: the picture, and the joints and mask that go with it.

    Attributes
    ----------
    picture : Path or (H, W, 4) uint8 array
    size : (width, height)
    name : str
        What error messages call the picture.
    joints : Joints2D or None
        Found beside the picture, in its AnimatedDrawings folder or bundled with it.
    mask : Path or None
        Its AnimatedDrawings or bundled ``mask.png``.
    """

    def __init__(
        self,
        picture: Path | np.ndarray,
        size: tuple[int, int],
        name: str,
        joints: Joints2D | None,
        mask: Path | None,
    ) -> None:
        self.picture, self.size, self.name = picture, size, name
        self.joints, self.mask = joints, mask


def _array_picture(value: Any) -> np.ndarray:
    arr = np.asarray(value)
    if arr.dtype != np.uint8 or arr.ndim != 3 or arr.shape[2] not in (3, 4) or 0 in arr.shape:
        raise ImageError(
            f"picture: expected an (H, W, 3|4) uint8 array, got {arr.dtype} {arr.shape}"
        )
    if arr.shape[2] == 3:
        arr = np.concatenate([arr, np.full((*arr.shape[:2], 1), 255, np.uint8)], axis=2)
    return np.ascontiguousarray(arr)


def _is_pil(value: Any) -> TypeGuard[Image.Image]:
    try:
        from PIL import Image
    except ImportError:  # pragma: no cover - Pillow is a dependency
        return False
    return isinstance(value, Image.Image)


def resolve_inputs(picture: PictureLike) -> PreparedInputs:
    """Resolve a picture argument as ``charanim prepare PICTURE`` does.

    Parameters
    ----------
    picture : path-like, str, PIL image or (H, W, 3|4) uint8 array
        A picture file; an AnimatedDrawings folder (``texture.png``, ``mask.png``,
        ``char_cfg.yaml``); a bundled character's name (``charanim data``); or pixels.

    Returns
    -------
    PreparedInputs

    Raises
    ------
    InputError
        A value of another type, a missing or unreadable picture, a prepared character
        folder (which is loaded, not prepared), a folder of neither kind.
    """
    from charanim import data
    from charanim.adimport import is_ad_folder, read_ad_folder
    from charanim.character import Character, is_character_folder

    if isinstance(picture, Character):
        raise InputError("picture is already a prepared Character: call its .animate(motion)")
    if _is_pil(picture):
        arr = _array_picture(np.asarray(picture.convert("RGBA")))
        return PreparedInputs(arr, (arr.shape[1], arr.shape[0]), "the PIL image", None, None)
    if isinstance(picture, np.ndarray):
        arr = _array_picture(picture)
        return PreparedInputs(arr, (arr.shape[1], arr.shape[0]), "the picture array", None, None)
    if not isinstance(picture, str | os.PathLike):
        raise InputError(
            "picture must be a file, a folder, a bundled character's name, a PIL image or an "
            f"(H, W, 3|4) uint8 array, got {type(picture).__name__}"
        )
    from charanim.image import image_size
    from charanim.inputs import joints_path, picture_path

    name = str(picture)
    path = Path(picture)
    folder = None
    if path.is_dir():
        if is_character_folder(path):
            raise InputError(
                f"{name} is a prepared character: load it with charanim.Character.load({name!r})"
            )
        if not is_ad_folder(path):
            raise InputError(
                f"{name} is a folder but neither a saved character (manifest.json) nor an "
                "AnimatedDrawings folder (texture.png, mask.png, char_cfg.yaml)"
            )
        folder = path
    elif not path.exists() and name in data.characters():
        bundled = data.character_dir(name)
        folder = bundled if is_ad_folder(bundled) else None
    if folder is not None:
        ad = read_ad_folder(folder)
        return PreparedInputs(ad.picture, image_size(ad.picture), name, ad.joints, ad.mask)
    file = picture_path(picture)
    if not file.is_file():
        raise InputError(f"no picture at {name}")
    size = image_size(file)  # a broken picture is reported before the joints
    joints = None
    mask = None
    if file != path:  # a bundled photo: its joints and mask are bundled with it
        from charanim.joints import read_joints

        joints = read_joints(joints_path(picture, None))
        guess = data.character_dir(name) / "mask.png"
        mask = guess if guess.is_file() else None
    else:
        try:
            found = joints_path(picture, None)
        except InputError:
            found = None
        if found is not None:
            from charanim.joints import read_joints

            joints = read_joints(found)
    return PreparedInputs(file, size, name, joints, mask)


def _joints(value: Any, inputs: PreparedInputs) -> Joints2D:
    from charanim.joints import Joints2D, joints_from_char_cfg, read_joints
    from charanim.joints.animated_drawings import is_char_cfg

    if value is None:
        if inputs.joints is not None:
            return inputs.joints
        raise AssertionError("joints=None without a joints file is detected, not read")
    if isinstance(value, Joints2D):
        return value
    if isinstance(value, str | os.PathLike):
        return read_joints(value)
    if isinstance(value, Mapping):
        w, h = inputs.size
        if "format" in value or "joints" in value:
            return Joints2D.from_json(dict(value), source="joints")
        if is_char_cfg(value):
            return joints_from_char_cfg(value, source="joints")
        return Joints2D(w, h, {str(k): v for k, v in value.items()})
    raise InputError(
        "joints must be a file, a dict of joint name -> (x, y), a Joints2D or None, got "
        f"{type(value).__name__}"
    )


def _detected(inputs: PreparedInputs) -> tuple[Joints2D, np.ndarray | None]:
    """The joints :func:`charanim.detect` finds in a picture without a joints file, and the
    silhouette (H, W) uint8 that seeds the shape fit. For a file, they are written beside
    it as ``NAME.joints.json`` (:func:`charanim.detect.resolve.resolve_joints`: never over an
    existing file), where ``charanim edit`` and the next run find them.

    Raises
    ------
    InputError
        Nobody found (the message names ``charanim edit``).
    """
    from charanim.detect.resolve import MASK_THRESHOLD, resolve_joints

    if isinstance(inputs.picture, Path):
        resolved = resolve_joints(inputs.name, None, inputs.picture, warn=_log.warning)
        _log.info("%s", resolved.origin)
        return resolved.joints, resolved.mask
    from charanim.detect import detect

    try:
        d = detect(inputs.picture)
    except InputError as exc:
        raise InputError(
            f"no joints given for {inputs.name} (pass joints=) and detecting them failed: {exc}"
        ) from None
    for line in d.warnings:
        _log.warning("%s", line)
    mask = np.where(d.mask >= MASK_THRESHOLD, 255, 0).astype(np.uint8)
    return d.joints, mask if mask.any() else None


def _mask(value: Any) -> Any:
    if _is_pil(value):
        return np.asarray(value.convert("L"))
    if value is None or isinstance(value, str | os.PathLike | np.ndarray):
        return value
    raise InputError(
        f"mask must be a file, a PIL image or an (H, W) array, got {type(value).__name__}"
    )


def prepare(
    picture: PictureLike,
    joints: JointsLike | None = None,
    *,
    motion: MotionLike | None = None,
    mask: MaskLike | None = None,
    template: str | None = None,
    fov: float | None = None,
    progress: bool = True,
    debug_dir: str | os.PathLike[str] | None = None,
) -> Character:
    """Prepare the character in a picture for animation (paper §5-§6): fit the camera and
    the start pose, fit the shape template, cut the layer textures, complete the background.

    Parameters
    ----------
    picture : path-like, str, PIL image or (H, W, 3|4) uint8 array
        A picture file, an AnimatedDrawings folder, a bundled character's name
        (``charanim data`` lists them) or the pixels themselves.
    joints : path-like, dict, Joints2D or None
        The 2D joints placed on the picture: a file (``charanim.joints/1`` JSON, an
        AnimatedDrawings ``char_cfg.yaml``, COCO keypoints), a dict of joint name -> (x, y)
        in pixels (or a whole ``charanim.joints/1`` document), or a
        :class:`~charanim.joints.Joints2D`. None: ``NAME.joints.json`` or ``joints.json``
        beside the picture, the folder's ``char_cfg.yaml``, or the bundled character's; else
        :func:`charanim.detect` finds them (and, for a file, writes them beside it as
        ``NAME.joints.json`` for ``charanim edit``), its silhouette seeding the mask.
    motion : str, path-like or Motion, optional
        The clip the start pose is chosen from (default
        :data:`charanim.data.DEFAULT_MOTION`); any clip can animate the character later.
    mask : path-like, PIL image or (H, W) array, optional
        The character's silhouette (non-zero = figure). Default: the folder's or bundled
        ``mask.png``, else the picture's alpha, else GrabCut.
    template : {"front", "half", "side"}, optional
        Force a shape template; by default chosen from the camera and the start pose.
    fov : float, optional
        Fix the camera's horizontal field of view (degrees) instead of fitting it.
    progress : bool
        A progress bar on stderr (when it is a terminal).
    debug_dir : path-like, optional
        Write a picture of every step there.

    Returns
    -------
    Character
        Save it with ``.save(folder)``, animate it with ``.animate(motion)``.

    Raises
    ------
    InputError
        A bad picture, mask or joints argument (the message names it); no joints found
        (the message names ``charanim edit``); an unknown motion; joints or a mask of
        another size than the picture.
    """
    from charanim import data
    from charanim.inputs import load_motion_arg
    from charanim.prepare import prepare_character

    inputs = resolve_inputs(picture)
    seed = None
    if joints is None and inputs.joints is None:
        placed, seed = _detected(inputs)
    else:
        placed = _joints(joints, inputs)
    clip = load_motion_arg(data.DEFAULT_MOTION if motion is None else motion)
    given_mask = _mask(mask)
    if given_mask is None:
        given_mask = inputs.mask if inputs.mask is not None else seed
    return prepare_character(
        inputs.picture,
        placed,
        clip,
        mask=given_mask,
        template=template,
        fov_deg=fov,
        progress=progress,
        debug_dir=debug_dir,
    )


def load_or_prepare(
    value: Character | PictureLike, motion: MotionLike | None = None, **options: Any
) -> Character:
    """A :class:`~charanim.Character` from whatever names one: itself, a saved character
    folder (loaded), or anything :func:`prepare` takes (prepared with ``motion``).

    Parameters
    ----------
    value : Character, path-like, str, PIL image or (H, W, 3|4) uint8 array
    motion : str, path-like or Motion, optional
        The clip a picture's start pose is chosen from.
    **options
        ``joints``, ``mask``, ``template``, ``fov``, ``progress`` of :func:`prepare`.

    Returns
    -------
    Character
        ``value`` itself, the loaded folder, or the prepared picture.

    Raises
    ------
    InputError
        As :func:`prepare` and :meth:`Character.load <charanim.Character.load>` do.
    """
    from charanim import data
    from charanim.character import Character, is_character_folder, load_character

    options = dict(options)
    progress = options.pop("progress", True)  # a bar is no option of a loaded character
    if isinstance(value, Character):
        if options:
            raise InputError(
                f"{', '.join(sorted(options))}: a prepared Character takes no preparation options"
            )
        return value
    if isinstance(value, str | os.PathLike):
        if is_character_folder(value):
            if options:
                raise InputError(
                    f"{value} is a prepared character: {', '.join(sorted(options))} do not apply"
                )
            return load_character(value)
        if not Path(value).exists() and str(value) not in data.characters():
            raise InputError(f"no character or picture at {value}")
    return prepare(value, motion=motion, progress=progress, **options)


def animate(
    character: Character,
    motion: MotionLike,
    *,
    frames: str | slice | None = None,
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
    up_axis: str | None = None,
    mapping: str | os.PathLike[str] | Mapping[str, Any] | None = None,
) -> Animation:
    """Animate a prepared character with a clip (paper §7): ``character.animate(...)``.

    Parameters
    ----------
    character : Character
    motion : str, path-like or Motion
        A bundled clip's name (``charanim data``), a BVH file or a loaded clip.
    frames : "START:STOP[:STEP]" or slice, optional
        Clip frames (0-based, STOP exclusive); default all.
    fps : float or "clip", optional
        Output rate; default the clip's, at most 30. ``"clip"``: every selected frame.
    size : (width, height), scale or "WxH", optional
        Output size; default the picture's.
    deformer : {"asap", "arap"}
    blend_in, in_place, root_motion, keep_heading, align, anchor, transparent, backend
    untangle, feet, projection, framing, swap_sides
        As :func:`charanim.animate.animate` (``charanim animate``'s flags of those names).
    up_axis, mapping
        For a clip read from a file (:func:`charanim.motion.load_motion`).

    Returns
    -------
    Animation
        ``len()``, iteration over (H, W, 4) uint8 frames, ``.save(path)``, ``.rig(path)``,
        and a looping video in Jupyter.

    Raises
    ------
    InputError
        Not a Character; an unknown motion; bad frames, fps, size or other options.
    """
    from charanim.animate import animate as animate_poses
    from charanim.character import Character
    from charanim.inputs import load_motion_arg

    if not isinstance(character, Character):
        raise InputError(
            f"character must be a Character (charanim.prepare or charanim.Character.load), got "
            f"{type(character).__name__}"
        )
    clip: Motion = load_motion_arg(motion, up_axis=up_axis, mapping=mapping)
    return animate_poses(
        character,
        clip,
        frames=frames,
        fps=fps,
        size=size,
        deformer=deformer,
        blend_in=blend_in,
        in_place=in_place,
        root_motion=root_motion,
        keep_heading=keep_heading,
        align=align,
        anchor=anchor,
        transparent=transparent,
        backend=backend,
        untangle=untangle,
        feet=feet,
        projection=projection,
        framing=framing,
        swap_sides=swap_sides,
    )


def _install() -> None:
    from charanim.character import set_animator

    set_animator(animate)


_install()
