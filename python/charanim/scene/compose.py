"""Laying the characters of a scene over its background, frame by frame, farther first.

Depth order: the scene is taken to be seen from above the ground, as in a picture of a
street, so a character whose feet are lower in the frame is nearer. In every frame the
characters are drawn by the height of their lower ankle in the scene, highest (farthest)
first; ties keep the order they were added in, later on top. A character walking towards
the camera thus passes in front of one standing behind it.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from charanim.playback import Playback

if TYPE_CHECKING:
    from charanim.animate import Animation

__all__ = ["Placed", "SceneAnimation", "over"]


@dataclass
class Placed:
    """One character of a scene animation, placed."""

    animation: Animation
    offset: tuple[int, int]
    start: int
    #: (F,) scene y of the lower ankle in each of the animation's frames.
    feet_y: NDArray[np.float64]

    @classmethod
    def place(
        cls,
        anim: Animation,
        at: tuple[float, float] | None,
        start: float,
        scene_size: tuple[int, int],
    ) -> Placed:
        """Place ``anim`` so that the bottom centre of its start mesh lands on ``at`` (default:
        the scene's bottom centre, 5 % up), starting ``start`` seconds in."""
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
        at = at if at is not None else (W / 2, 0.95 * H)
        offset = (round(at[0] - foot_out[0]), round(at[1] - foot_out[1]))
        P = np.asarray(c.P, dtype=np.float64)
        X = anim.poses
        h = X @ P[:, :3].T + P[:, 3]
        y = h[..., 1] / h[..., 2]
        ankles = np.maximum(y[:, INDEX["l_ankle"]], y[:, INDEX["r_ankle"]])
        feet_y = (ankles + 0.5) * sy - 0.5 + offset[1]
        return cls(anim, offset, round(start * anim.fps), feet_y)


def over(dst: NDArray[np.float32], src: NDArray[np.uint8], offset: tuple[int, int]) -> None:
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
        self, background: NDArray[np.uint8], fps: float, n_frames: int, parts: list[Placed]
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
        """Which frame of each character's animation output frame ``k`` shows: before its
        start time a character holds its first frame, after its clip ends its last.

        Parameters
        ----------
        k : int
            An output frame, ``0 <= k < len(self)``.

        Returns
        -------
        list of int
            One frame index per character, in the order added.
        """
        return [int(np.clip(k - p.start, 0, p.animation.n_frames - 1)) for p in self._parts]

    def depth_order(self, k: int) -> list[int]:
        """The characters in drawing order at output frame ``k``, farthest first (see the
        module's docs): by the scene height of their lower ankle, ties in the order added.

        Parameters
        ----------
        k : int
            An output frame, ``0 <= k < len(self)``.

        Returns
        -------
        list of int
            Indices of the characters (in the order added), the one drawn first first.
        """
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
                over(out, frame, self._parts[j].offset)
            yield np.clip(out + 0.5, 0, 255).astype(np.uint8)

    def __repr__(self) -> str:
        w, h = self.size
        return (
            f"SceneAnimation({len(self._parts)} character(s), {self.n_frames} frames at "
            f"{self.fps:g} fps, {w}x{h})"
        )
