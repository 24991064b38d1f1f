"""The editor's animation preview: prepare the character and animate a few seconds of the clip
in a worker thread (paper §6-§7), with a status the page polls.

Preparing takes seconds (the shape fit and the textures), so :class:`PreviewJob` runs in a
thread of its own and reports which step it is on; the page shows that and plays the result.
"""

from __future__ import annotations

import threading
import time
import traceback
from pathlib import Path
from typing import Any, Final

from charanim.errors import CharanimError
from charanim.joints import Joints2D

#: Seconds of the clip the preview shows (from the fitted start pose on).
SECONDS: Final[float] = 4.0

#: Seconds over which the preview eases in from the picture's pose when it cannot start at
#: the start pose (too near the clip's end).
BLEND_IN: Final[float] = 0.5

#: The preview's longer side in pixels (smaller pictures keep their size).
MAX_SIDE: Final[int] = 360

#: Frame rate of the preview (lower when the clip's own is lower).
FPS: Final[float] = 24.0

#: The steps a job goes through, in order, with what the page says about each.
STEPS: Final[dict[str, str]] = {
    "queued": "waiting to start",
    "prepare": "preparing the character (camera, shape, textures): this takes several seconds",
    "animate": "animating and encoding the preview",
    "done": "done",
    "error": "failed",
}


class PreviewJob:
    """One preview being made, or made.

    Parameters
    ----------
    number : int
        The job's number in the session (names its video).
    picture : Path
        The picture.
    joints : Joints2D
        The joints to prepare the character from.
    motion : Motion
        The clip (its start pose is fitted, and :data:`SECONDS` from there are shown).
    out_dir : Path
        Folder the video is written to (the session's private temporary folder).
    mask : Path, optional
        The character's mask.
    fov_deg : float, optional
        Fixed field of view for the camera fit.
    """

    def __init__(
        self,
        number: int,
        picture: Path,
        joints: Joints2D,
        motion: Any,
        out_dir: Path,
        *,
        mask: Path | None = None,
        fov_deg: float | None = None,
    ) -> None:
        self.number = number
        self.video = out_dir / f"preview_{number}.webm"
        self._picture, self._joints, self._motion = picture, joints, motion
        self._mask, self._fov = mask, fov_deg
        self._lock = threading.Lock()
        self._step = "queued"
        self._error: str | None = None
        self._started = time.monotonic()
        self._seconds: float | None = None
        self._report: dict[str, Any] = {}
        self._thread = threading.Thread(target=self._run, name=f"preview-{number}", daemon=True)

    def start(self) -> PreviewJob:
        """Start the worker thread; returns ``self``."""
        self._thread.start()
        return self

    def join(self, timeout: float | None = None) -> None:
        """Wait for the worker thread (tests and shutdown)."""
        self._thread.join(timeout)

    @property
    def running(self) -> bool:
        """Whether the job has not finished yet."""
        with self._lock:
            return self._step not in ("done", "error")

    def status(self) -> dict[str, Any]:
        """The job's state as JSON: ``number``, ``step``, ``message``, ``seconds`` (elapsed),
        ``error`` (or None) and, when done, ``video`` (its URL), ``frames``, ``size``, ``fps``."""
        with self._lock:
            seconds = self._seconds
            if seconds is None:
                seconds = time.monotonic() - self._started
            out: dict[str, Any] = {
                "number": self.number,
                "step": self._step,
                "message": STEPS[self._step] if self._error is None else self._error,
                "seconds": round(seconds, 2),
                "error": self._error,
                **self._report,
            }
        if out["step"] == "done":
            out["video"] = f"/api/preview/video?n={self.number}"
        return out

    def _set(self, step: str, **fields: Any) -> None:
        with self._lock:
            self._step = step
            for key, value in fields.items():
                setattr(self, key, value)
            if step in ("done", "error"):
                self._seconds = time.monotonic() - self._started

    def _run(self) -> None:
        from charanim.animate import animate
        from charanim.prepare import prepare_character
        from charanim.video import write_video

        try:
            self._set("prepare")
            options: dict[str, Any] = {"progress": False, "fov_deg": self._fov}
            if self._mask is not None:
                options["mask"] = self._mask
            character = prepare_character(self._picture, self._joints, self._motion, **options)
            self._set("animate")
            motion = self._motion
            n = max(1, min(motion.n_frames, round(SECONDS * motion.fps)))
            # From the fitted start pose on, so that the first frame is the picture itself;
            # near the clip's end the window slides back to keep its length, and the pose
            # eases in from the picture's instead.
            first = max(0, min(character.start_frame, motion.n_frames - n))
            blend = 0.0 if first == character.start_frame else BLEND_IN
            scale = min(1.0, MAX_SIDE / max(character.width, character.height))
            anim = animate(
                character,
                motion,
                frames=f"{first}:{first + n}",
                fps=min(FPS, motion.fps),
                size=scale,
                in_place=True,
                keep_heading=True,
                blend_in=blend,
            )
            report = write_video(self.video, anim, fps=anim.fps)
            self._set(
                "done",
                _report={
                    "frames": report.n_frames,
                    "size": list(report.size),
                    "fps": float(report.fps),
                },
            )
        except CharanimError as exc:
            self._set("error", _error=str(exc))
        except Exception as exc:  # a bug: say so in the page rather than hang the poll
            traceback.print_exc()
            self._set("error", _error=f"internal error: {type(exc).__name__}: {exc}")


__all__ = ["BLEND_IN", "FPS", "MAX_SIDE", "SECONDS", "STEPS", "PreviewJob"]
