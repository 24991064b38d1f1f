"""Several characters, each with its own clip and start time, on one background.

::

    scene = charanim.Scene(background="park.jpg")              # or a colour and a size
    scene.add(hero, "walk_cmu131_01", at=(200, 650), scale=0.6)
    scene.add("ad_char2", "wave_hello_fair", at=(700, 620), start=1.0)
    scene.animate(duration=4).save("park.mp4")

Each character is animated on its own (:func:`charanim.api.animate`, transparent, at its
scale) and its frames are laid over the background so that the point it stands on in its
picture -- the bottom centre of its start mesh ``T_o`` -- lands on ``at``. Before its
``start`` a character holds its first frame, after its clip ends its last.

Depth order: the scene is taken to be seen from above the ground, as in a picture of a
street, so a character whose feet are lower in the frame is nearer. In every frame the
characters are drawn by the height of their lower ankle in the scene, highest (farthest)
first; ties keep the order they were added in, later on top. A character walking towards
the camera thus passes in front of one standing behind it.
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from charanim.errors import InputError
from charanim.playback import Playback

if TYPE_CHECKING:
    from charanim.animate import Animation
    from charanim.character import Character
    from charanim.motion import Motion

__all__ = ["ANIMATE_OPTIONS", "Scene", "SceneAnimation", "parse_colour"]

#: The options of :func:`charanim.api.animate` that :meth:`Scene.add` passes on per
#: character (size, fps, transparency and backend are the scene's).
ANIMATE_OPTIONS = (
    "frames",
    "deformer",
    "blend_in",
    "in_place",
    "keep_heading",
    "align",
    "anchor",
    "untangle",
    "up_axis",
    "mapping",
)

#: Default output rate of a scene: at most this, or the fastest clip's rate if lower.
DEFAULT_FPS = 30.0


def parse_colour(value: Any) -> tuple[int, int, int, int] | None:
    """An RGBA colour from a name (``"white"``, ``"skyblue"``), ``"#rrggbb[aa]"`` or an
    ``(r, g, b[, a])`` of 0-255 integers; None when ``value`` is none of these."""
    if isinstance(value, str):
        from PIL import ImageColor

        try:
            rgb = ImageColor.getrgb(value.strip())
        except ValueError:
            return None
        return (*rgb, 255)[:4] if len(rgb) == 3 else tuple(rgb)  # type: ignore[return-value]
    if (
        isinstance(value, tuple | list)
        and len(value) in (3, 4)
        and all(
            isinstance(v, int | np.integer) and not isinstance(v, bool) and 0 <= v <= 255
            for v in value
        )
    ):
        c = [int(v) for v in value]
        return (c[0], c[1], c[2], c[3] if len(c) == 4 else 255)
    return None


def _size(size: Any) -> tuple[int, int] | None:
    from charanim.render import MAX_SIDE

    if size is None:
        return None
    if (
        not isinstance(size, tuple | list)
        or len(size) != 2
        or not all(isinstance(v, int | np.integer) and not isinstance(v, bool) for v in size)
    ):
        raise InputError(f"size must be (width, height) integers, got {size!r}")
    w, h = int(size[0]), int(size[1])
    if not (0 < w <= MAX_SIDE and 0 < h <= MAX_SIDE):
        raise InputError(f"size {w}x{h}: each side must be 1 to {MAX_SIDE} pixels")
    return (w, h)


def _background(value: Any, size: tuple[int, int] | None) -> NDArray[np.uint8]:
    """The background as an (H, W, 4) uint8 picture of the scene's size."""
    from charanim.character import Character

    picture: np.ndarray | None = None
    colour = None
    if value is None:
        colour = (0, 0, 0, 0)
    elif isinstance(value, Character):
        picture = np.asarray(value.background)
    elif isinstance(value, str | os.PathLike) and Path(value).is_file():
        from charanim.image import read_image

        picture = read_image(value)
    elif isinstance(value, str | tuple | list):
        colour = parse_colour(value)
        if colour is None:
            raise InputError(
                f"background {value!r} is neither a picture file nor a colour (a name such as "
                "'white', '#rrggbb' or (r, g, b) of 0-255 integers)"
            )
    elif isinstance(value, np.ndarray) or hasattr(value, "convert"):  # an array or PIL image
        arr = np.asarray(value.convert("RGBA") if hasattr(value, "convert") else value)
        if arr.dtype != np.uint8 or arr.ndim != 3 or arr.shape[2] not in (3, 4) or 0 in arr.shape:
            raise InputError(
                f"background: expected an (H, W, 3|4) uint8 array, got {arr.dtype} {arr.shape}"
            )
        picture = arr
    else:
        raise InputError(
            "background must be a picture (file, PIL image, array or a Character's), a colour "
            f"or None (transparent), got {type(value).__name__}"
        )
    if picture is None:
        if size is None:
            raise InputError("a colour background needs size=(width, height)")
        w, h = size
        return np.broadcast_to(np.array(colour, np.uint8), (h, w, 4)).copy()
    if picture.shape[2] == 3:
        picture = np.concatenate([picture, np.full((*picture.shape[:2], 1), 255, np.uint8)], 2)
    if size is not None and (picture.shape[1], picture.shape[0]) != size:
        from PIL import Image

        picture = np.asarray(Image.fromarray(picture).resize(size, Image.Resampling.BILINEAR))
    return np.ascontiguousarray(picture, dtype=np.uint8)


def _number(value: Any, name: str, *, positive: bool) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        v = float("nan")
    if isinstance(value, bool | str) or not np.isfinite(v) or (v <= 0 if positive else v < 0):
        need = "a positive number" if positive else "a number of seconds, zero or more"
        raise InputError(f"{name} must be {need}, got {value!r}")
    return v


@dataclass
class _Entry:
    character: Character
    motion: Motion
    at: tuple[float, float] | None
    scale: float
    start: float
    options: dict[str, Any] = field(default_factory=dict)


class Scene:
    """Characters on a background, each with its own clip, place, scale and start time.

    Parameters
    ----------
    background : picture, colour or None
        A picture file, PIL image, (H, W, 3|4) uint8 array or a Character (its completed
        background); a colour (``"white"``, ``"#88aacc"``, ``(r, g, b)``); or None for a
        transparent scene (save it as ``.webm``, ``.gif``, PNG frames or a sprite sheet).
    size : (width, height), optional
        The scene's size; default the background picture's (a picture of another size is
        resized). Needed with a colour.

    Raises
    ------
    InputError
        A background of none of these kinds, a missing picture, a bad size.
    """

    def __init__(self, background: Any = "white", size: tuple[int, int] | None = None) -> None:
        image = _background(background, _size(size))
        self.background: NDArray[np.uint8] = image
        self.size: tuple[int, int] = (image.shape[1], image.shape[0])
        self._entries: list[_Entry] = []
        #: ``fps`` and ``duration`` for :meth:`animate` when it is given none (from a file).
        self.defaults: dict[str, float] = {}

    @classmethod
    def from_file(cls, path: str | os.PathLike[str]) -> Scene:
        """A scene described by a YAML or JSON file (what ``charanim scene FILE`` reads).

        ::

            size: [640, 360]            # optional with a picture background
            background: white           # a colour, or a picture (relative to this file)
            fps: 30                     # optional
            duration: 3                 # optional, seconds
            characters:
              - character: ad_char1     # saved folder, picture, AnimatedDrawings folder or
                motion: jumping_jacks_cmu14   # bundled name; motion: a clip or a BVH file
                at: [160, 340]
                scale: 0.5
                start: 0.0
                frames: "0:90"          # ... and any option of Scene.add
                joints: hero.joints.json  # for a picture: its joints, mask, template, fov

        Paths are relative to the file's folder; a value that names no file there is taken
        as it is (a bundled name, a colour).

        Raises
        ------
        InputError
            An unreadable file, an unknown key (named with its place in the file), a value
            :class:`Scene` or :meth:`add` refuses.
        """
        return _scene_from_file(Path(path))

    def __len__(self) -> int:
        """Number of characters added."""
        return len(self._entries)

    def add(
        self,
        character: Any,
        motion: Any,
        *,
        at: tuple[float, float] | None = None,
        scale: float = 1.0,
        start: float = 0.0,
        **options: Any,
    ) -> Scene:
        """Add a character driven by a clip.

        Parameters
        ----------
        character : Character, path-like or str
            A prepared character, a saved character folder, or anything
            :func:`charanim.prepare` takes (prepared here, its start pose from ``motion``).
        motion : str, path-like or Motion
            A bundled clip's name, a BVH file or a loaded clip.
        at : (x, y), optional
            Scene pixel on which the character stands at the start: where the bottom centre
            of its start mesh goes. Default: the bottom centre of the scene (5 % up).
        scale : float
            Size of the character against its picture (0.5: half as tall).
        start : float
            Seconds into the scene at which its clip starts; it holds its first pose before.
        **options
            Per-character options of :func:`charanim.api.animate`: ``frames``, ``deformer``,
            ``blend_in``, ``in_place``, ``keep_heading``, ``align``, ``anchor``,
            ``untangle``, ``up_axis``, ``mapping``.

        Returns
        -------
        Scene
            This scene, so that calls chain.

        Raises
        ------
        InputError
            An unknown option, a bad place, scale or start, an unknown clip, a character
            that cannot be loaded or prepared.
        """
        from charanim.api import load_or_prepare
        from charanim.inputs import load_motion_arg

        unknown = sorted(set(options) - set(ANIMATE_OPTIONS))
        if unknown:
            raise InputError(
                f"Scene.add: unknown option(s) {', '.join(unknown)}; per character: "
                f"{', '.join(ANIMATE_OPTIONS)}"
            )
        place = None
        if at is not None:
            if not isinstance(at, tuple | list) or len(at) != 2:
                raise InputError(f"at must be (x, y) scene pixels, got {at!r}")
            place = (
                _number_any(at[0], "at[0]"),
                _number_any(at[1], "at[1]"),
            )
        s = _number(scale, "scale", positive=True)
        t0 = _number(start, "start", positive=False)
        clip_options = {k: options[k] for k in ("up_axis", "mapping") if k in options}
        clip = load_motion_arg(motion, **clip_options)
        char = load_or_prepare(character, clip, progress=False)
        rest = {k: v for k, v in options.items() if k not in clip_options}
        self._entries.append(_Entry(char, clip, place, s, t0, rest))
        return self

    def animate(
        self,
        *,
        fps: float | None = None,
        duration: float | None = None,
        backend: str = "auto",
    ) -> SceneAnimation:
        """The scene as an animation: every character animated, laid over the background.

        Parameters
        ----------
        fps : float, optional
            Output rate; default the fastest clip's, at most 30.
        duration : float, optional
            Seconds; default until the last clip ends.
        backend : {"auto", "gpu", "cpu", "reference"}
            The renderer of every character.

        Returns
        -------
        SceneAnimation
            ``len()``, iteration over (H, W, 4) uint8 frames, ``.save(path)``, and a looping
            video in Jupyter.

        Raises
        ------
        InputError
            No character added, bad fps or duration, or a character's animation options.
        """
        from charanim.animate import MAX_DEFAULT_FPS
        from charanim.api import animate

        if not self._entries:
            raise InputError(
                "the scene has no characters: add one with scene.add(character, motion)"
            )
        fps = self.defaults.get("fps") if fps is None else fps
        duration = self.defaults.get("duration") if duration is None else duration
        if fps is None:
            rate = min(DEFAULT_FPS, MAX_DEFAULT_FPS, max(e.motion.fps for e in self._entries))
        else:
            rate = _number(fps, "fps", positive=True)
        W, H = self.size
        parts = []
        for e in self._entries:
            c = e.character
            size = (max(1, round(c.width * e.scale)), max(1, round(c.height * e.scale)))
            anim = animate(
                c, e.motion, fps=rate, size=size, transparent=True, backend=backend, **e.options
            )
            parts.append(_Part.place(anim, e, (W, H)))
        if duration is None:
            n = max(p.start + p.animation.n_frames for p in parts)
        else:
            n = max(1, round(_number(duration, "duration", positive=True) * rate))
        return SceneAnimation(self.background, rate, n, parts)

    def __repr__(self) -> str:
        w, h = self.size
        return f"Scene({w}x{h}, {len(self._entries)} character(s))"


#: The keys of a scene file, and of each of its characters (besides ANIMATE_OPTIONS).
SCENE_KEYS = ("size", "background", "fps", "duration", "characters")
CHARACTER_KEYS = (
    "character",
    "motion",
    "at",
    "scale",
    "start",
    "joints",
    "mask",
    "template",
    "fov",
)
#: Character keys whose values are paths relative to the scene file.
_PATH_KEYS = ("character", "motion", "joints", "mask")


def _beside(folder: Path, value: Any) -> Any:
    if isinstance(value, str) and value and (folder / value).exists():
        return str(folder / value)
    return value


def _scene_from_file(path: Path) -> Scene:
    import yaml

    from charanim.api import load_or_prepare
    from charanim.inputs import load_motion_arg

    try:
        text = path.read_text(encoding="utf-8-sig")
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"{path}: cannot read the scene file ({exc})") from None
    try:
        doc = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise InputError(f"{path}: not valid YAML or JSON ({exc})") from None
    if not isinstance(doc, dict):
        raise InputError(f"{path}: a scene file holds a mapping with {', '.join(SCENE_KEYS)}")
    unknown = sorted(set(map(str, doc)) - set(SCENE_KEYS))
    if unknown:
        raise InputError(
            f"{path}: unknown key(s) {', '.join(unknown)}; a scene has {', '.join(SCENE_KEYS)}"
        )
    chars = doc.get("characters")
    if not isinstance(chars, list) or not chars:
        raise InputError(f"{path}: 'characters' must be a non-empty list")
    folder = path.parent
    size = doc.get("size")
    try:
        scene = Scene(_beside(folder, doc.get("background", "white")), size)
    except InputError as exc:
        raise InputError(f"{path}: {exc}") from None
    for key in ("fps", "duration"):
        if doc.get(key) is not None:
            scene.defaults[key] = _number(doc[key], f"{path}: {key}", positive=True)
    allowed = set(CHARACTER_KEYS) | set(ANIMATE_OPTIONS)
    for i, entry in enumerate(chars):
        where = f"{path}: characters[{i}]"
        if not isinstance(entry, dict):
            raise InputError(f"{where}: expected a mapping with character, motion, at ...")
        unknown = sorted(set(map(str, entry)) - allowed)
        if unknown:
            raise InputError(
                f"{where}: unknown key(s) {', '.join(unknown)}; allowed: "
                f"{', '.join(sorted(allowed))}"
            )
        for key in ("character", "motion"):
            if key not in entry:
                raise InputError(f"{where}: '{key}' is missing")
        e = {k: (_beside(folder, v) if k in _PATH_KEYS else v) for k, v in entry.items()}
        try:
            clip = load_motion_arg(
                e.pop("motion"), **{k: e.pop(k) for k in ("up_axis", "mapping") if k in e}
            )
            prep = {k: e.pop(k) for k in ("joints", "mask", "template", "fov") if k in e}
            char = load_or_prepare(e.pop("character"), clip, progress=False, **prep)
            at = e.pop("at", None)
            scene.add(char, clip, at=tuple(at) if isinstance(at, list) else at, **e)
        except InputError as exc:
            raise InputError(f"{where}: {exc}") from None
    return scene


def _number_any(value: Any, name: str) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        v = float("nan")
    if isinstance(value, bool | str) or not np.isfinite(v):
        raise InputError(f"{name} must be a finite number, got {value!r}")
    return v


@dataclass
class _Part:
    """One character of a scene animation, placed."""

    animation: Animation
    offset: tuple[int, int]
    start: int
    #: (F,) scene y of the lower ankle in each of the animation's frames.
    feet_y: NDArray[np.float64]

    @classmethod
    def place(cls, anim: Animation, entry: _Entry, scene_size: tuple[int, int]) -> _Part:
        from charanim.skeleton import INDEX

        c = anim.character
        sx, sy = (float(v) for v in anim.scale)
        start_mesh = np.asarray(c.start_vertices, dtype=np.float64)
        foot = np.array(
            [0.5 * (start_mesh[:, 0].min() + start_mesh[:, 0].max()), start_mesh[:, 1].max()]
        )
        # Output pixel of a picture point p: (p + 0.5) * scale - 0.5 (Animation's mapping).
        foot_out = (foot + 0.5) * np.array([sx, sy]) - 0.5
        W, H = scene_size
        at = entry.at if entry.at is not None else (W / 2, 0.95 * H)
        offset = (round(at[0] - foot_out[0]), round(at[1] - foot_out[1]))
        P = np.asarray(c.P, dtype=np.float64)
        X = anim.poses
        h = X @ P[:, :3].T + P[:, 3]
        y = h[..., 1] / h[..., 2]
        ankles = np.maximum(y[:, INDEX["l_ankle"]], y[:, INDEX["r_ankle"]])
        feet_y = (ankles + 0.5) * sy - 0.5 + offset[1]
        return cls(anim, offset, round(entry.start * anim.fps), feet_y)


def _over(dst: NDArray[np.float32], src: NDArray[np.uint8], offset: tuple[int, int]) -> None:
    """Lay the straight-alpha ``src`` over the straight-alpha float ``dst`` (both RGBA,
    0-255) in place, ``src``'s top-left corner at ``offset``, clipped to ``dst``."""
    H, W = dst.shape[:2]
    h, w = src.shape[:2]
    x, y = offset
    x0, y0 = max(0, x), max(0, y)
    x1, y1 = min(W, x + w), min(H, y + h)
    if x0 >= x1 or y0 >= y1:
        return
    s = src[y0 - y : y1 - y, x0 - x : x1 - x].astype(np.float32)
    d = dst[y0:y1, x0:x1]
    a = s[..., 3:4] / 255.0
    da = d[..., 3:4] / 255.0
    out_a = a + da * (1.0 - a)
    rgb = s[..., :3] * a + d[..., :3] * da * (1.0 - a)
    d[..., :3] = np.divide(rgb, out_a, out=np.zeros_like(rgb), where=out_a > 0)
    d[..., 3:4] = out_a * 255.0


class SceneAnimation(Playback):
    """The frames of a :class:`Scene`; made by :meth:`Scene.animate`.

    Attributes
    ----------
    fps : float
    size : (width, height)
    transparent : bool
        Whether the background has any transparency (then frames carry alpha).
    animations : list of Animation
        Each character's own animation (transparent, at its scale), in the order added.
    offsets : list of (x, y)
        Scene pixel of the top-left corner of each character's frames.
    """

    def __init__(
        self, background: NDArray[np.uint8], fps: float, n_frames: int, parts: list[_Part]
    ) -> None:
        self._background = background
        self.fps = float(fps)
        self.size = (background.shape[1], background.shape[0])
        self.transparent = bool((background[..., 3] < 255).any())
        self.n_frames = int(n_frames)
        self._parts = parts
        self.animations = [p.animation for p in parts]
        self.offsets = [p.offset for p in parts]

    def __len__(self) -> int:
        return self.n_frames

    @property
    def duration(self) -> float:
        """Length in seconds."""
        return self.n_frames / self.fps

    def frame_index(self, k: int) -> list[int]:
        """Which frame of each character's animation output frame ``k`` shows."""
        return [int(np.clip(k - p.start, 0, p.animation.n_frames - 1)) for p in self._parts]

    def depth_order(self, k: int) -> list[int]:
        """The characters in drawing order at output frame ``k``, farthest first (see the
        module's docs): by the scene height of their lower ankle, ties in the order added."""
        idx = self.frame_index(k)
        feet = [float(p.feet_y[i]) for p, i in zip(self._parts, idx, strict=True)]
        return sorted(range(len(self._parts)), key=lambda j: (feet[j], j))

    def __iter__(self) -> Iterator[NDArray[np.uint8]]:
        streams = [iter(p.animation) for p in self._parts]
        shown: list[NDArray[np.uint8] | None] = [None] * len(streams)
        made = [-1] * len(streams)
        base = self._background.astype(np.float32)
        for k in range(self.n_frames):
            idx = self.frame_index(k)
            for j, want in enumerate(idx):
                while made[j] < want:  # each character's frames are made once, in order
                    shown[j] = next(streams[j])
                    made[j] += 1
            out = base.copy()
            for j in self.depth_order(k):
                frame = shown[j]
                assert frame is not None
                _over(out, frame, self._parts[j].offset)
            yield np.clip(out + 0.5, 0, 255).astype(np.uint8)

    def __repr__(self) -> str:
        w, h = self.size
        return (
            f"SceneAnimation({len(self._parts)} character(s), {self.n_frames} frames at "
            f"{self.fps:g} fps, {w}x{h})"
        )
