"""What every animation offers once its frames can be made: saving by suffix and showing.

:class:`Playback` is the part that :class:`charanim.Animation` (one character) and
:class:`charanim.scene.SceneAnimation` (several) share. A subclass provides ``fps``,
``size``, ``transparent``, ``__len__`` and ``__iter__`` over ``(H, W, 4)`` uint8 frames;
:class:`Playback` adds:

* :meth:`~Playback.save`: ``.mp4``, ``.webm``, ``.gif``, ``.png`` (a sprite sheet) or a
  folder of PNG frames, picked by the path's suffix (:func:`charanim.video.write_video`),
  with a progress bar;
* :meth:`~Playback.to_array`: every frame in one ``(F, H, W, 4)`` array;
* :meth:`~Playback.to_html` and the Jupyter hooks ``_repr_html_`` / ``_repr_mimebundle_``:
  an inline looping ``<video>`` (H.264 MP4, or VP9 WebM with alpha when transparent),
  embedded as base64 so that a saved notebook keeps it.
"""

from __future__ import annotations

import base64
import math
import os
import tempfile
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from charanim.errors import InputError

if TYPE_CHECKING:
    from charanim.video import WriteReport

#: Largest video, in bytes, that a notebook display embeds; a longer one shows a note that
#: says to :meth:`Playback.save` it instead (a notebook carries its outputs in its file).
MAX_EMBED_BYTES = 50 * 1024 * 1024

__all__ = ["MAX_EMBED_BYTES", "Playback", "default_grid"]


def default_grid(n_frames: int) -> tuple[int, None]:
    """The sprite sheet grid :meth:`Playback.save` uses for a ``.png`` without one:
    ``ceil(sqrt(n))`` columns, as many rows as the frames need (a near-square sheet)."""
    return (max(1, math.ceil(math.sqrt(max(n_frames, 1)))), None)


class Playback:
    """Saving and showing, for anything that yields ``(H, W, 4)`` uint8 frames.

    Subclasses set ``fps`` (float), ``size`` ((width, height)) and ``transparent`` (bool),
    and implement ``__len__`` and ``__iter__``.
    """

    fps: float
    size: tuple[int, int]
    transparent: bool

    def __len__(self) -> int:  # pragma: no cover - every subclass defines it
        """The number of frames, ``F``.

        Returns
        -------
        int
        """
        raise NotImplementedError

    def __iter__(self) -> Iterator[NDArray[np.uint8]]:  # pragma: no cover
        """The frames, made one at a time as they are read (a clip is never held whole).

        Yields
        ------
        (H, W, 4) uint8 array
            Straight-alpha RGBA, ``(W, H) = size``; alpha 255 unless ``transparent``.
        """
        raise NotImplementedError

    def save(
        self,
        path: str | os.PathLike[str],
        *,
        sprite_sheet: tuple[int, int | None] | None = None,
        preset: str | None = None,
        overwrite: bool = True,
        progress: bool | Callable[[int], object] = True,
    ) -> WriteReport:
        """Write every frame to ``path``; its suffix picks the format.

        Parameters
        ----------
        path : path-like
            ``.mp4`` (H.264), ``.webm`` (VP9, with alpha when transparent), ``.gif``,
            ``.png`` (a sprite sheet) or a folder (no suffix, or a trailing ``/``) of
            ``frame_000000.png`` ... (see :mod:`charanim.video`).
        sprite_sheet : (cols, rows), optional
            Grid of a ``.png`` sheet; ``rows=None`` grows to fit. Default for a ``.png``:
            :func:`default_grid`.
        preset : str, optional
            ``.mp4`` only: the x264 preset (:data:`charanim.video.H264_PRESETS`).
        overwrite : bool
            Replace an existing output once the new one is complete (default); False raises.
        progress : bool or callable
            True: a progress bar (tqdm, in a notebook its widget); a callable is called with
            the number of frames written after each frame; False: nothing.

        Returns
        -------
        WriteReport
            ``path``, ``n_frames``, ``size`` and the format's notes.

        Raises
        ------
        InputError
            An unknown suffix, a transparent animation to ``.mp4`` (H.264 has no alpha), a
            missing output folder, a bad option; nothing is left half-written.
        """
        from charanim.video import write_video

        p = Path(path)
        if isinstance(path, str) and path.endswith(("/", "\\")):
            target: str | Path = path  # the trailing slash says "a folder of frames"
        else:
            target = p
        options: dict[str, Any] = {"overwrite": overwrite}
        if p.suffix.lower() == ".png":
            options["sprite_sheet"] = (
                default_grid(len(self)) if sprite_sheet is None else sprite_sheet
            )
        elif sprite_sheet is not None:
            raise InputError(f"{p}: sprite_sheet needs a .png output")
        if preset is not None:
            options["preset"] = preset
        return write_video(
            target, self, fps=self.fps, transparent=self.transparent, progress=progress, **options
        )

    def to_array(self) -> NDArray[np.uint8]:
        """Every frame, in order.

        Returns
        -------
        (F, H, W, 4) uint8 array
            Straight-alpha RGBA (alpha 255 unless transparent).
        """
        return np.stack(list(self))

    # -- notebooks --------------------------------------------------------------------

    def _video_bytes(self, kind: str) -> bytes:
        with tempfile.TemporaryDirectory(prefix="charanim-show-") as tmp:
            out = Path(tmp) / f"animation.{kind}"
            self.save(out, progress=False)
            return out.read_bytes()

    def to_html(self, *, format: str | None = None) -> str:
        """An HTML ``<video>`` that plays the animation inline, looping, with the video
        embedded as base64 (what Jupyter shows for an animation).

        Parameters
        ----------
        format : {"mp4", "webm"}, optional
            Default ``"mp4"`` (H.264, which every browser plays), or ``"webm"`` (VP9 with
            alpha) when the animation is transparent.

        Returns
        -------
        str
            One ``<video autoplay loop muted playsinline controls>`` element, or a short
            note when the video is larger than :data:`MAX_EMBED_BYTES`.
        """
        kind = format or ("webm" if self.transparent else "mp4")
        if kind not in ("mp4", "webm"):
            raise InputError(f"format must be 'mp4' or 'webm', got {format!r}")
        cache: dict[str, str] = self.__dict__.setdefault("_html_cache", {})
        if kind not in cache:
            video = self._video_bytes(kind)
            if len(video) > MAX_EMBED_BYTES:
                cache[kind] = (
                    f"<p>{_escape(repr(self))}: the {kind} is {len(video) / 2**20:.0f} MB, "
                    "too large to embed in a notebook; save() it and open the file</p>"
                )
            else:
                w, h = self.size
                data = base64.b64encode(video).decode("ascii")
                cache[kind] = (
                    f'<video width="{w}" height="{h}" autoplay loop muted playsinline controls>'
                    f'<source type="video/{kind}" src="data:video/{kind};base64,{data}">'
                    f"{_escape(repr(self))}</video>"
                )
        return cache[kind]

    def _repr_html_(self) -> str:
        """Jupyter's HTML view: :meth:`to_html`, an inline looping video.

        Returns
        -------
        str
        """
        return self.to_html()

    def _repr_mimebundle_(
        self, include: Any = None, exclude: Any = None, **kwargs: Any
    ) -> dict[str, str]:
        """IPython's display hook: the inline video and, for plain-text front ends, the repr.

        Parameters
        ----------
        include, exclude : optional
            The MIME types the front end asks for or refuses (IPython's protocol; both
            types are always given, the front end picks).
        **kwargs
            Ignored, as the protocol allows.

        Returns
        -------
        dict of str to str
            ``{"text/html": ..., "text/plain": ...}``.
        """
        return {"text/html": self.to_html(), "text/plain": repr(self)}


def _escape(text: str) -> str:
    return text.replace("&", "&amp;").replace("<", "&lt;").replace(">", "&gt;")
