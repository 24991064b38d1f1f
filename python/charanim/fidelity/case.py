"""What the fidelity benchmark runs and what it gives back: a :class:`Case` (a clip, a truth
view, the joint noise, which frames, in place or with root motion, the picture's pose and
the limb layers) and its :class:`CaseResult` (per method, the silhouette IoU and the missed
shares of every frame, the camera's error, the part-label accuracy), saved as JSON.
:func:`~charanim.fidelity.runner.run_case` turns one into the other."""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from charanim.errors import InputError
from charanim.fidelity.metrics import CameraError
from charanim.fidelity.scene import View
from charanim.motion import Motion

F64 = NDArray[np.float64]

__all__ = ["Case", "CaseResult"]


@dataclass(frozen=True)
class Case:
    """One benchmark case: a clip, a view and the joint noise.

    Attributes
    ----------
    clip : str
        A clip's file stem in :func:`motions_dir` (or a path to a BVH file).
    view : View
        The truth camera.
    noise : float
        Standard deviation of the Gaussian noise added to each 2D joint coordinate, as a
        fraction of the figure's height in the picture.
    n_frames : int
        Frames checked, the start frame included.
    seconds : float
        Clip time they span (the STEP is chosen from it and the clip's rate).
    start : float
        Where the start frame sits in the clip, as a fraction of the frames before the
        last start that leaves room for the span.
    seed : int
        Seeds the joint noise.
    in_place : bool
        Run ``animate --in-place`` and pin the truth's pelvis likewise (default); False runs
        the default root motion in both (kept while in view, else followed).
    root_motion : {"default", "keep"}
        Without ``in_place``: the default rule, or the travel kept in both
        (``animate --root-motion keep``; e.g. to see ASAP follow a figure that grows).
    limb_layers : {"auto", "none", "all"}
        ``prepare --limb-layers``: which limbs of a front view get layers of their own.
    picture_pose : {"clip", "arms_in"}
        What the picture shows (:func:`~charanim.fidelity.scene.make_scene`): the start
        frame, or it with the arms hanging against the trunk.
    feet : bool or None
        ``animate --feet`` (True) or ``--no-feet`` (False); None: the command's default.
    keep_heading : bool
        ``animate --keep-heading``, and the truth is the clip with its heading removed the
        same way (:func:`~charanim.fidelity.scene.make_scene`); default ``--no-keep-heading``
        and the clip as it turns.
    swap_sides : bool or None
        ``animate --swap-sides`` (True) or ``--no-swap-sides`` (False); None: the command's
        default (:mod:`charanim.animate.sides`).
    """

    clip: str
    view: View = field(default_factory=View)
    noise: float = 0.0
    n_frames: int = 10
    seconds: float = 2.0
    start: float = 0.3
    seed: int = 0
    in_place: bool = True
    root_motion: str = "default"
    limb_layers: str = "auto"
    picture_pose: str = "clip"
    feet: bool | None = None
    keep_heading: bool = False
    swap_sides: bool | None = None

    @property
    def label(self) -> str:
        """A short name: ``clip yaw/pitch/fov noise`` (and ``root`` with root motion, the
        start unless 0.3, ``layers=X`` unless ``auto``)."""
        v = self.view
        name = f"{Path(self.clip).stem} y{v.yaw_deg:g} p{v.pitch_deg:g} f{v.fov_deg:g}"
        kept = " keep" if self.root_motion == "keep" else ""
        name += f" n{self.noise:g}" + ("" if self.in_place else " root" + kept)
        name += "" if self.start == 0.3 else f" s{self.start:.3g}"
        name += "" if self.picture_pose == "clip" else f" {self.picture_pose}"
        name += "" if self.feet is None else (" feet" if self.feet else " no-feet")
        name += " facing" if self.keep_heading else ""
        name += "" if self.swap_sides is None else (" swap" if self.swap_sides else " no-swap")
        return name + ("" if self.limb_layers == "auto" else f" layers={self.limb_layers}")

    def frames(self, motion: Motion) -> NDArray[np.int64]:
        """The clip frames this case checks (``START + k STEP``)."""
        if self.n_frames < 2:
            raise InputError(f"a case needs at least 2 frames, got {self.n_frames}")
        step = max(1, round(self.seconds * motion.fps / (self.n_frames - 1)))
        span = step * (self.n_frames - 1)
        if span >= motion.n_frames:
            step = max(1, (motion.n_frames - 1) // (self.n_frames - 1))
            span = step * (self.n_frames - 1)
        last = motion.n_frames - 1 - span
        if last < 0:
            raise InputError(f"{motion.name} has too few frames for {self.n_frames} frames")
        first = round(float(np.clip(self.start, 0.0, 1.0)) * last)
        return first + step * np.arange(self.n_frames, dtype=np.int64)


@dataclass
class CaseResult:
    """What one case measured.

    Attributes
    ----------
    case : Case
    frames : (N,) int array
        The clip frames compared.
    iou : dict of str to (N,) float array
        Per method of :data:`METHODS`, the silhouette IoU of every frame (frame 0 is the
        picture's own pose; NaN where the truth has left the picture).
    missed : dict of str to dict of str to (N,) float array
        Per method, :func:`~charanim.fidelity.metrics.missed_by_group`: the share of the true
        silhouette missed in every part group, and the extra share.
    camera : CameraError or None
    joint_noise_px : float
        RMS length of the noise vectors added to the 2D joints.
    error : str or None
        Why a command refused the case (then ``iou`` holds what was measured).
    seconds : float
        Wall time of the case (scene, commands, comparison).
    parts : dict of str to (N,) float array
        With ``run_case(parts=True)``, per deformer, the part-label accuracy of every frame
        (:func:`~charanim.fidelity.metrics.part_accuracy`); empty otherwise.
    """

    case: Case
    frames: NDArray[np.int64]
    iou: dict[str, F64]
    missed: dict[str, dict[str, F64]]
    camera: CameraError | None
    joint_noise_px: float
    error: str | None = None
    seconds: float = 0.0
    parts: dict[str, F64] = field(default_factory=dict)

    def mean_parts(self, method: str, *, skip_first: bool = True) -> float:
        """Mean part-label accuracy of ``method`` over the frames (as :meth:`mean_iou`)."""
        v = self.parts.get(method)
        if v is None or len(v) == 0:
            return float("nan")
        v = v[1:] if skip_first and len(v) > 1 else v
        return float(np.nanmean(v)) if np.isfinite(v).any() else float("nan")

    def mean_iou(self, method: str, *, skip_first: bool = True) -> float:
        """Mean IoU of ``method`` over the frames (without the picture's own by default),
        leaving out frames whose truth has left the picture."""
        v = self.iou.get(method)
        if v is None or len(v) == 0:
            return float("nan")
        v = v[1:] if skip_first and len(v) > 1 else v
        return float(np.nanmean(v)) if np.isfinite(v).any() else float("nan")

    def to_json(self) -> dict:
        """A JSON-serialisable dict."""
        return {
            "case": {**asdict(self.case), "label": self.case.label},
            "frames": self.frames.tolist(),
            "iou": {k: _json_floats(v) for k, v in self.iou.items()},
            "missed": {
                m: {g: _json_floats(v) for g, v in d.items()} for m, d in self.missed.items()
            },
            "camera": None if self.camera is None else asdict(self.camera),
            "joint_noise_px": self.joint_noise_px,
            "error": self.error,
            "seconds": self.seconds,
            "parts": {k: _json_floats(v) for k, v in self.parts.items()},
        }


def _json_floats(v: F64) -> list[float | None]:
    """Rounded floats for JSON, None for NaN (read back as NaN by ``np.asarray``)."""
    return [None if not np.isfinite(x) else round(float(x), 5) for x in v]
