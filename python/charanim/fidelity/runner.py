"""Run the real pipeline on ground-truth scenes: one :class:`Case` -> one :class:`CaseResult`
(both in :mod:`charanim.fidelity.case`, importable from here too).

Every case goes through the commands a user types, in-process through
:func:`charanim.cli.main`, on files written to a scratch folder::

    charanim fit picture.png --joints joints.json --motion CLIP.bvh --json
    charanim prepare picture.png --joints joints.json --mask mask.png --motion CLIP.bvh -o char/
    charanim animate char/ --motion CLIP.bvh -o asap/ --frames S:E:STEP --transparent \
        --deformer asap          (and again with --deformer arap)

with ``--in-place`` (the pelvis pinned horizontally where it is in the start frame), as in
the truth (:mod:`charanim.fidelity.scene`): the walks would leave a 320-pixel picture within
the 2 seconds otherwise, and the IoU would measure what is left in the picture. Cases with
``in_place=False`` run ``animate`` with its default root motion -- the travel kept while the
figure stays in view, else a camera that follows it (:mod:`charanim.animate.framing`) --
and the truth follows the same rule with the truth camera (then ``anchor`` leaves the clip
where it is, since the frames start at the character's start frame). The PNG folder's frame
``k`` is clip frame ``S + k STEP``. Each frame's alpha (threshold 0.5) is compared with the
exact silhouette, and so is the do-nothing baseline
(:func:`~charanim.fidelity.metrics.rigid_baseline`, moved with the pelvis projected by the
**truth** camera, which favours it).
"""

from __future__ import annotations

import contextlib
import io
import json
import tempfile
import time
from collections.abc import Callable, Iterable, Sequence
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from charanim.errors import InputError
from charanim.fidelity.case import Case, CaseResult
from charanim.fidelity.metrics import (
    CameraError,
    camera_error,
    coverage,
    frame_iou,
    label_picture,
    missed_by_group,
    part_accuracy,
    rigid_baseline,
)
from charanim.fidelity.scene import ARM_POSES, Scene, View, make_scene
from charanim.motion import Motion, load_motion
from charanim.skeleton import JOINTS

F64 = NDArray[np.float64]

#: Where the benchmark's clips live: the shared data of the workspace, else the bundled ones.
SHARED_MOTIONS = Path(__file__).resolve().parents[3].parent / "shared" / "data" / "motions"

#: What is compared per frame, in the order tables and plots show it.
METHODS = ("baseline", "arap", "asap")


def motions_dir() -> Path:
    """``../shared/data/motions`` beside the repository, or the bundled clips without it."""
    if SHARED_MOTIONS.is_dir():
        return SHARED_MOTIONS
    from charanim.data import MOTIONS_DIR

    return Path(MOTIONS_DIR)


_MOTIONS: dict[str, Motion] = {}


def load_clip(clip: str) -> Motion:
    """A clip by stem (in :func:`motions_dir`) or path, loaded once per process."""
    if clip not in _MOTIONS:
        path = Path(clip)
        if not path.suffix:
            path = motions_dir() / f"{clip}.bvh"
        if not path.is_file():
            raise InputError(f"no clip {clip!r} (looked for {path})")
        _MOTIONS[clip] = load_motion(path)
    return _MOTIONS[clip]


def clip_path(clip: str) -> Path:
    """The BVH file of a clip name or path."""
    path = Path(clip)
    return path if path.suffix else motions_dir() / f"{clip}.bvh"


def cli(args: Sequence[str | Path]) -> tuple[int, str, str]:
    """Run ``charanim ARGS`` in-process; returns the exit status, stdout and stderr."""
    from charanim.cli import main

    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main([str(a) for a in args])
    return code, out.getvalue(), err.getvalue()


#: The joints a picture with posed arms (``Case.picture_pose`` other than ``clip``) marks
#: inactive: the clip has no frame with these arms, so the camera is fitted to the trunk,
#: head and legs (paper §5), and the arms keep the picture's positions.
POSED_INACTIVE = ("l_elbow", "l_wrist", "r_elbow", "r_wrist")


def write_inputs(
    scene: Scene, folder: Path, joints: F64, inactive: Sequence[str] = ()
) -> tuple[Path, Path, Path]:
    """The picture, mask and joints files a user would hand to ``charanim`` (``inactive``:
    the joints the camera fit is to ignore)."""
    from charanim.image import write_png
    from charanim.joints import Joints2D, write_joints

    w, h = scene.view.size
    picture, mask, jfile = folder / "picture.png", folder / "mask.png", folder / "joints.json"
    write_png(picture, scene.picture)
    write_png(mask, np.repeat(scene.mask[..., None], 3, axis=2).astype(np.uint8) * 255)
    placed = {n: (float(x), float(y)) for n, (x, y) in zip(JOINTS, joints, strict=True)}
    write_joints(jfile, Joints2D(w, h, placed, frozenset(inactive)), overwrite=True)
    return picture, mask, jfile


def noisy_joints(scene: Scene, noise: float, seed: int) -> tuple[F64, float]:
    """The exact joints plus Gaussian noise of ``noise`` x the figure's pixel height."""
    rng = np.random.default_rng(seed)
    fig_px = float(np.ptp(scene.joints[:, 1]))
    delta = rng.normal(size=scene.joints.shape) * noise * fig_px
    return scene.joints + delta, float(np.sqrt(np.mean(np.sum(delta**2, axis=1))))


def read_frames(folder: Path) -> NDArray[np.uint8]:
    """The ``frame_*.png`` of an animate output folder, in order, as (N, H, W, 4)."""
    from charanim.image import read_image

    files = sorted(folder.glob("frame_*.png"))
    return np.stack([read_image(f) for f in files]) if files else np.zeros((0, 1, 1, 4), np.uint8)


def run_case(
    case: Case,
    *,
    workdir: str | Path | None = None,
    deformers: Iterable[str] = ("asap", "arap"),
    scene: Scene | None = None,
    backend: str = "auto",
    parts: bool = False,
) -> CaseResult:
    """Make the case's scene, run ``charanim fit``, ``prepare`` and ``animate`` on it and
    compare every frame with the truth.

    Parameters
    ----------
    case : Case
    workdir : path, optional
        Keep the files there (``picture.png``, ``mask.png``, ``joints.json``, ``char/``,
        ``asap/``, ``arap/``); by default a temporary folder, removed afterwards.
    deformers : iterable of {"asap", "arap"}
    scene : Scene, optional
        A ready scene (tests pass a tampered one); by default :func:`make_scene` of the case.
    backend : {"auto", "gpu", "cpu", "reference"}
        The renderer ``charanim animate`` uses.
    parts : bool
        Also measure the part-label accuracy: the picture with every body part painted a
        flat colour (:func:`~charanim.fidelity.metrics.label_picture`) is prepared with the
        same joints, mask and camera and animated with every deformer, and each frame is
        compared with the truth's labels (``parts.png``, ``parts_char/``,
        ``parts_<deformer>/``).
    """
    t0 = time.perf_counter()
    motion = load_clip(case.clip)
    frames = case.frames(motion)
    if scene is None:
        scene = make_scene(
            motion,
            frames,
            case.view,
            in_place=case.in_place,
            root_motion=case.root_motion,
            picture_pose=case.picture_pose,
            keep_heading=case.keep_heading,
        )
    joints, noise_px = noisy_joints(scene, case.noise, case.seed)
    ious: dict[str, F64] = {}
    accuracy: dict[str, F64] = {}
    misses: dict[str, dict[str, F64]] = {}
    cam: CameraError | None = None
    error: str | None = None
    with contextlib.ExitStack() as stack:
        if workdir is None:
            folder = Path(stack.enter_context(tempfile.TemporaryDirectory(prefix="fidelity-")))
        else:
            folder = Path(workdir)
            folder.mkdir(parents=True, exist_ok=True)
        inactive = POSED_INACTIVE if case.picture_pose != "clip" else ()
        picture, mask, jfile = write_inputs(scene, folder, joints, inactive)
        clip = clip_path(case.clip)
        base = rigid_baseline(scene.mask, scene.camera.P, scene.poses)
        ious["baseline"] = frame_iou(base, scene.silhouettes)
        misses["baseline"] = missed_by_group(base, scene.labels, scene.part_names)
        code, out, err = cli(["fit", picture, "--joints", jfile, "--motion", clip, "--json"])
        if code != 0:
            error = f"fit: {err.strip()}"
        else:
            fit = json.loads(out)
            cam = camera_error(
                fit, motion.positions, scene.start_frame, scene.camera, motion.height()
            )
            spec = f"{int(frames[0])}:{int(frames[-1]) + 1}:{int(frames[1] - frames[0])}"

            def prepare(pic: Path, char: Path) -> str | None:
                code, _, err = cli(
                    [
                        *("prepare", pic, "--joints", jfile, "--mask", mask),
                        *("--motion", clip, "-o", char, "--no-progress", "--overwrite"),
                        *("--limb-layers", case.limb_layers),
                    ]
                )
                return None if code == 0 else f"prepare: {err.strip()}"

            def run_animate(char: Path, out_dir: Path, d: str) -> str | None:
                code, _, err = cli(
                    [
                        *("animate", char, "--motion", clip, "-o", f"{out_dir}/"),
                        *("--frames", spec, "--transparent", "--deformer", d),
                        *("--backend", backend, "-q"),
                        # The truth turns with the clip (or keeps facing, as --keep-heading
                        # does), every joint projected: so must this.
                        *(("--keep-heading",) if case.keep_heading else ("--no-keep-heading",)),
                        *("--projection", "plain"),
                        *("--framing", "picture"),  # the truth is drawn in the picture's frame
                        *(("--in-place",) if case.in_place else ()),
                        *(() if case.feet is None else ("--feet" if case.feet else "--no-feet",)),
                        *(
                            ()
                            if case.swap_sides is None
                            else ("--swap-sides" if case.swap_sides else "--no-swap-sides",)
                        ),
                        *(
                            ("--root-motion", "keep")
                            if not case.in_place and case.root_motion == "keep"
                            else ()
                        ),
                    ]
                )
                return None if code == 0 else f"animate --deformer {d}: {err.strip()}"

            char = folder / "char"
            error = prepare(picture, char)
            if parts and error is None:
                from charanim.image import write_png

                labelled = folder / "parts.png"
                write_png(labelled, label_picture(scene.labels[0], scene.part_names, scene.picture))
                error = prepare(labelled, folder / "parts_char")
                for d in deformers if error is None else ():
                    error = run_animate(folder / "parts_char", folder / f"parts_{d}", d)
                    if error is not None:
                        break
                    drawn = read_frames(folder / f"parts_{d}")
                    if drawn.shape[:3] != scene.labels.shape:
                        error = f"animate --deformer {d}: {drawn.shape[:3]} frames (parts)"
                        break
                    accuracy[d] = part_accuracy(drawn, scene.labels, scene.part_names)
            for d in deformers if error is None else ():
                out_dir = folder / d
                error = run_animate(char, out_dir, d)
                if error is not None:
                    break
                rendered = coverage(read_frames(out_dir))
                if rendered.shape != scene.silhouettes.shape:
                    error = f"animate --deformer {d}: {rendered.shape} frames, wanted " + str(
                        scene.silhouettes.shape
                    )
                    break
                ious[d] = frame_iou(rendered, scene.silhouettes)
                misses[d] = missed_by_group(rendered, scene.labels, scene.part_names)
    return CaseResult(
        case=case,
        frames=scene.frames,
        iou=ious,
        missed=misses,
        camera=cam,
        joint_noise_px=noise_px,
        error=error,
        seconds=time.perf_counter() - t0,
        parts=accuracy,
    )


#: The clips of the full grid (every clip in ``../shared/data/motions``).
GRID_CLIPS = (
    "jumping_jacks_cmu14",
    "walk_cmu131_01",
    "wave_hello_fair",
    "dab_fair",
    "jump_fair",
    "zombie_walk_fair",
    "dance_rokoko_jesse",
)
#: Camera yaws around the figure: front, half profile, the character's left side, back.
GRID_YAWS = (0.0, 45.0, 90.0, 180.0)


def grid(clips: Sequence[str] = GRID_CLIPS, *, focus: Sequence[str] | None = None) -> list[Case]:
    """The full grid.

    Every clip is seen from every yaw of :data:`GRID_YAWS` with the default view (pitch 10°,
    20° horizontal field of view, exact joints, pelvis pinned), and again with its root
    motion; the ``focus`` clips (default the first two) are also seen from every yaw with one
    factor changed at a time: pitch -10° and 30°, a 45° field of view, and joint noise of 1 %
    and 2.5 % of the figure's height. Every clip is also seen from the front with the
    picture's arms posed otherwise (:data:`~charanim.fidelity.scene.ARM_POSES`: hanging
    against the trunk, crossed, hands on the hips), the pictures a layered front template
    is for.
    """
    focus = list(clips[:2] if focus is None else focus)
    cases = [Case(c, View(yaw_deg=y)) for c in clips for y in GRID_YAWS]
    cases += [Case(c, View(yaw_deg=0.0), picture_pose=p) for c in clips for p in ARM_POSES]
    cases += [Case(c, View(yaw_deg=y), in_place=False) for c in clips for y in GRID_YAWS]
    for c in focus:
        for y in GRID_YAWS:
            cases += [Case(c, View(yaw_deg=y, pitch_deg=p)) for p in (-10.0, 30.0)]
            cases.append(Case(c, View(yaw_deg=y, fov_deg=45.0)))
            cases += [Case(c, View(yaw_deg=y), noise=n, seed=1) for n in (0.01, 0.025)]
    return cases


#: The part-label subset: the arm-raising clips, seen from the front (issue 18).
PART_CLIPS = ("jumping_jacks_cmu14", "wave_hello_fair", "dab_fair")


def arms_down_start(clip: str, n_frames: int = 10, seconds: float = 2.0, steps: int = 41) -> float:
    """The :class:`Case` ``start`` whose picture has the arms down and whose frames raise
    them most: of ``steps`` even fractions, the one with the smallest mean height of the
    wrists above the pelvis in the first frame less the highest wrist over the frames (the
    clip's up axis is +Y)."""
    motion = load_clip(clip)
    wrists = [JOINTS.index("l_wrist"), JOINTS.index("r_wrist")]
    pelvis = JOINTS.index("pelvis")
    best, best_score = 0.3, np.inf
    for start in np.linspace(0.0, 1.0, steps):
        case = Case(clip, n_frames=n_frames, seconds=seconds, start=float(start))
        X = motion.positions[case.frames(motion)]
        h = X[:, wrists, 1] - X[:, [pelvis], 1]  # (N, 2)
        score = float(h[0].mean() - h.max())
        if score < best_score - 1e-9:
            best, best_score = float(start), score
    return round(best, 3)


def part_cases(clips: Sequence[str] = PART_CLIPS, picture_pose: str = "arms_in") -> list[Case]:
    """The part-label subset: every clip from the front (default view), from the start
    that raises the arms most (:func:`arms_down_start`), with the layered front template
    (``limb_layers="auto"``) and with the paper's one layer (``"none"``).

    ``picture_pose`` is what the picture shows (:class:`Case`): by default the start frame
    with the arms hanging against the trunk, where one layer paints them on it (their
    elbows and wrists inactive for the camera fit: :data:`POSED_INACTIVE`).
    """
    out = []
    for clip in clips:
        start = arms_down_start(clip)
        out += [
            Case(clip, View(yaw_deg=0.0), start=start, limb_layers=m, picture_pose=picture_pose)
            for m in ("auto", "none")
        ]
    return out


def run_grid(
    cases: Sequence[Case],
    *,
    progress: bool = True,
    keep: str | Path | None = None,
    on_result: Callable[[CaseResult], None] | None = None,
    backend: str = "auto",
    parts: bool = False,
) -> list[CaseResult]:
    """Run every case, with a progress bar on stderr.

    Parameters
    ----------
    cases : sequence of Case
    progress : bool
    keep : path, optional
        Keep every case's files in a subfolder named after it.
    on_result : callable, optional
        Called with each result as it comes (e.g. to save partial results).
    backend : {"auto", "gpu", "cpu", "reference"}
    parts : bool
        Also measure the part-label accuracy (:func:`run_case`).
    """
    import sys

    from tqdm import tqdm

    results = []
    bar = tqdm(cases, desc="fidelity", unit="case", file=sys.stderr, disable=not progress)
    for case in bar:
        bar.set_postfix_str(case.label)
        workdir = None if keep is None else Path(keep) / case.label.replace(" ", "_")
        try:
            result = run_case(case, workdir=workdir, backend=backend, parts=parts)
        except InputError as exc:  # the truth itself cannot be made (e.g. a pose at the camera)
            motion = load_clip(case.clip)
            frames = case.frames(motion)
            result = CaseResult(case, frames, {}, {}, None, 0.0, error=f"scene: {exc}")
        results.append(result)
        if on_result is not None:
            on_result(result)
    return results


__all__ = [
    "GRID_CLIPS",
    "GRID_YAWS",
    "METHODS",
    "PART_CLIPS",
    "POSED_INACTIVE",
    "Case",
    "CaseResult",
    "arms_down_start",
    "cli",
    "clip_path",
    "grid",
    "load_clip",
    "motions_dir",
    "noisy_joints",
    "part_cases",
    "read_frames",
    "run_case",
    "run_grid",
    "write_inputs",
]
