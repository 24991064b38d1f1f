"""The :class:`Scene`: characters, each with its clip, place, scale and start, on a
background; :meth:`Scene.animate` makes the :class:`~charanim.scene.compose.SceneAnimation`."""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from charanim.errors import InputError
from charanim.scene.background import check_size, scene_background
from charanim.scene.compose import Placed, SceneAnimation

if TYPE_CHECKING:
    from charanim.character import Character
    from charanim.motion import Motion

__all__ = ["ANIMATE_OPTIONS", "DEFAULT_FPS", "Scene"]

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


def _number(value: Any, name: str, *, positive: bool) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        v = float("nan")
    if isinstance(value, bool | str) or not np.isfinite(v) or (v <= 0 if positive else v < 0):
        need = "a positive number" if positive else "a number of seconds, zero or more"
        raise InputError(f"{name} must be {need}, got {value!r}")
    return v


def _number_any(value: Any, name: str) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        v = float("nan")
    if isinstance(value, bool | str) or not np.isfinite(v):
        raise InputError(f"{name} must be a finite number, got {value!r}")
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
        image = scene_background(background, check_size(size))
        self.background: NDArray[np.uint8] = image
        self.size: tuple[int, int] = (image.shape[1], image.shape[0])
        self._entries: list[_Entry] = []
        #: ``fps`` and ``duration`` for :meth:`animate` when it is given none (from a file).
        self.defaults: dict[str, float] = {}

    @classmethod
    def from_file(cls, path: str | os.PathLike[str]) -> Scene:
        """A scene described by a YAML or JSON file: what ``charanim scene FILE`` reads
        (the format: :mod:`charanim.scene.file`).

        Parameters
        ----------
        path : path-like
            A YAML (or JSON) file; the pictures and clips it names are found relative to its
            folder.

        Returns
        -------
        Scene
            With every character added, and the file's ``fps`` and ``duration`` in
            :attr:`defaults`.

        Raises
        ------
        InputError
            An unreadable file, an unknown key (named with its place in the file), a value
            :class:`Scene` or :meth:`add` refuses.
        """
        from charanim.api import load_or_prepare
        from charanim.inputs import load_motion_arg
        from charanim.scene.file import read_scene_file

        spec = read_scene_file(path, ANIMATE_OPTIONS)
        try:
            scene = cls(spec.background, spec.size)
        except InputError as exc:
            raise InputError(f"{spec.path}: {exc}") from None
        for key in ("fps", "duration"):
            value = getattr(spec, key)
            if value is not None:
                scene.defaults[key] = _number(value, f"{spec.path}: {key}", positive=True)
        for where, entry in spec.characters:
            e = dict(entry)
            try:
                loading = {k: e.pop(k) for k in ("up_axis", "mapping") if k in e}
                clip = load_motion_arg(e.pop("motion"), **loading)
                preparing = {k: e.pop(k) for k in ("joints", "mask", "template", "fov") if k in e}
                char = load_or_prepare(e.pop("character"), clip, progress=False, **preparing)
                at = e.pop("at", None)
                scene.add(char, clip, at=tuple(at) if isinstance(at, list) else at, **e)
            except InputError as exc:
                raise InputError(f"{where}: {exc}") from None
        return scene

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
                c,
                e.motion,
                fps=rate,
                size=size,
                transparent=True,
                backend=backend,
                framing="picture",  # the scene places the figure by its picture's frame
                **e.options,
            )
            parts.append(Placed.place(anim, e.at, e.start, (W, H)))
        if duration is None:
            n = max(p.start + p.animation.n_frames for p in parts)
        else:
            n = max(1, round(_number(duration, "duration", positive=True) * rate))
        return SceneAnimation(self.background, rate, n, parts)

    def __repr__(self) -> str:
        w, h = self.size
        return f"Scene({w}x{h}, {len(self._entries)} character(s))"
