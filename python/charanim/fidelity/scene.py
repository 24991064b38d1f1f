"""Ground-truth scenes: a clip's inflated body seen through a known camera.

:func:`make_scene` poses the :class:`~charanim.fidelity.body.Body` by a real clip and ray
casts it (:mod:`charanim.fidelity.raycast`) through a :class:`TruthCamera` into

* the input picture of the start frame: Lambert-shaded parts in their own colours with a
  solid checker texture, over a patterned background (so matting and completion have
  something to do), its exact mask, and the exact 2D joints (the start pose projected with
  :func:`charanim.camera.project`);
* the exact silhouette of every later frame the benchmark checks.

Root motion: by default the truth pins the pelvis horizontally at its place in the start
frame (the clip's horizontal travel is taken out of every joint, its height kept) -- the
convention of ``charanim animate --in-place``, which the benchmark runs with; with
``in_place=False`` it shows the clip as it is, travel included, as ``charanim animate``
without ``--in-place`` does (whose ``anchor`` leaves the clip where it is when the frames
start at the character's start frame).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from charanim.camera.model import base_focal, camera_matrices, rotation
from charanim.camera.model import project as project_points
from charanim.errors import InputError
from charanim.fidelity.body import Body, body_from_pose
from charanim.fidelity.raycast import cast_image, part_labels
from charanim.motion import Motion
from charanim.skeleton import INDEX

F64 = NDArray[np.float64]

#: Direction towards the light in the camera frame (x right, y down, z forward): from above,
#: to the left and behind the camera.
LIGHT_CAMERA = np.array([-0.45, -0.65, -1.0]) / np.linalg.norm([-0.45, -0.65, -1.0])
#: Ambient share of the Lambert shading.
AMBIENT = 0.32
#: Cell of the solid checker texture, as a fraction of the figure height.
CHECKER = 0.045


@dataclass(frozen=True)
class View:
    """Where the truth camera stands, relative to the figure's start pose.

    Attributes
    ----------
    yaw_deg : float
        Around the figure from its front: 0 front, 90 the character's left side, 180 back.
    pitch_deg : float
        Tilt; positive looks down at the figure from above.
    fov_deg : float
        Horizontal field of view (the camera model's ``φ`` at ``f = 1``).
    fill : float
        The figure height's share of the picture height at the start frame.
    size : (int, int)
        Picture ``(width, height)``.
    """

    yaw_deg: float = 0.0
    pitch_deg: float = 10.0
    fov_deg: float = 20.0
    fill: float = 0.7
    size: tuple[int, int] = (320, 400)

    def __post_init__(self) -> None:
        w, h = self.size
        if not (16 <= w <= 4096 and 16 <= h <= 4096):
            raise InputError(f"view size must be 16..4096 pixels a side, got {w}x{h}")
        if not (1.0 <= self.fov_deg <= 150.0):
            raise InputError(f"view fov must be 1..150 degrees, got {self.fov_deg:g}")
        if not (0.05 <= self.fill <= 1.5):
            raise InputError(f"view fill must be 0.05..1.5, got {self.fill:g}")
        if not abs(self.pitch_deg) < 80.0:
            raise InputError(f"view pitch must be within +-80 degrees, got {self.pitch_deg:g}")


@dataclass(frozen=True, eq=False)
class TruthCamera:
    """The camera a scene is rendered with, in the pipeline's model (:mod:`charanim.camera`).

    Attributes
    ----------
    K, R : (3, 3) float arrays
    C : (3,) float array
    P : (3, 4) float array
        ``K R [I | -C]``.
    alpha, beta, gamma : float
        The Euler angles of ``R`` (radians; ``gamma`` = 0).
    fov_deg : float
        Horizontal field of view.
    distance : float
        From ``C`` to the start pose's centre (world units).
    """

    K: F64
    R: F64
    C: F64
    P: F64
    alpha: float
    beta: float
    gamma: float
    fov_deg: float
    distance: float


def facing_yaw(pose: F64) -> float:
    """The yaw ``β`` of a camera that sees ``pose (16, 3)`` from the front (radians).

    The figure's forward is ``(l - r) x up`` over the hips and shoulders; a camera with yaw
    ``β`` looks along ``(-sin β, 0, -cos β)`` (:mod:`charanim.camera.model`).
    """
    side = pose[INDEX["l_hip"]] - pose[INDEX["r_hip"]]
    side = side + pose[INDEX["l_shoulder"]] - pose[INDEX["r_shoulder"]]
    forward = np.cross(side, [0.0, 1.0, 0.0])
    return float(np.arctan2(forward[0], forward[2]))


def truth_camera(pose: F64, height: float, view: View) -> TruthCamera:
    """The camera of ``view`` for a start pose: aimed at the pose's centre, unrolled, at the
    distance where a figure ``height`` tall fills ``view.fill`` of the picture's height."""
    w, h = view.size
    alpha = float(np.radians(view.pitch_deg))
    beta = facing_yaw(pose) + float(np.radians(view.yaw_deg))
    centre = 0.5 * (pose.min(axis=0) + pose.max(axis=0))
    distance = float(base_focal(w, view.fov_deg) * height / (view.fill * h))
    # Back from the centre along the viewing direction (R's third row, in the world).
    C = centre - distance * rotation(alpha, beta, 0.0)[2]
    # The fit's own parameters (f, α, β, γ, C) and builder, so truth and fit share one model.
    K, R, C, P = camera_matrices([1.0, alpha, beta, 0.0, *C], w, h, view.fov_deg)
    return TruthCamera(
        K=K,
        R=R,
        C=C,
        P=P,
        alpha=alpha,
        beta=beta,
        gamma=0.0,
        fov_deg=float(view.fov_deg),
        distance=distance,
    )


def travel(motion: Motion, frames: NDArray[np.int64]) -> F64:
    """(N, 3) float array: the pelvis's horizontal displacement from ``frames[0]`` (y = 0)."""
    pelvis = np.asarray(motion.positions[frames, INDEX["pelvis"]], dtype=np.float64)
    shift = pelvis - pelvis[0]
    shift[:, 1] = 0.0
    return shift


def pose_body(motion: Motion, frame: int, shift: F64 | None = None) -> Body:
    """The inflated body of clip frame ``frame``, moved by ``shift (3,)`` (default none)."""
    d = np.zeros(3) if shift is None else np.asarray(shift, dtype=np.float64)
    extras = {k: v[frame] + d for k, v in motion.extras.items()}
    return body_from_pose(motion.positions[frame] + d, motion.height(), extras)


#: Arm poses a picture can show instead of the clip's (:func:`pose_arms`): per side, the
#: directions of the upper arm and of the forearm in the body's frame ``(out, up, forward)``
#: (``out`` away from the body on that side), scaled to the bone lengths. ``arms_in``: both
#: arms hanging against the trunk, a little in front of it; ``arms_crossed``: the forearms
#: folded across the chest, the left over the right; ``hands_on_hips``: elbows out, the
#: hands on the hips.
ARM_POSES: dict[str, dict[str, tuple[tuple[float, float, float], tuple[float, float, float]]]] = {
    "arms_in": {
        s: (
            (-np.tan(np.radians(10.0)), -1.0, np.tan(np.radians(12.0))),
            (-np.tan(np.radians(20.0)), -1.0, np.tan(np.radians(14.0))),
        )
        for s in "lr"
    },
    "arms_crossed": {
        "l": ((0.05, -1.0, 0.6), (-1.0, 0.12, 0.3)),
        "r": ((0.05, -1.0, 0.45), (-1.0, 0.0, 0.12)),
    },
    "hands_on_hips": {s: ((0.6, -1.0, -0.15), (-1.3, -0.9, 0.25)) for s in "lr"},
}

#: The picture poses :func:`make_scene` can show: the clip's start frame (``clip``), or that
#: frame with the arms of :data:`ARM_POSES`.
PICTURE_POSES = ("clip", *ARM_POSES)


def pose_arms(pose: ArrayLike, name: str) -> F64:
    """The pose with both arms put as :data:`ARM_POSES` ``[name]`` says, bone lengths kept.

    Each elbow turns about its shoulder, each wrist about its elbow; the rest of the body
    stays. In a front view ``arms_in`` lays the arms over the sides of the chest and the
    abdomen, ``arms_crossed`` and ``hands_on_hips`` the forearms across the trunk (the
    pictures a layered front template is for: issue 18).

    Parameters
    ----------
    pose : (16, 3) float array
        Y up.
    name : str
        A key of :data:`ARM_POSES`.

    Returns
    -------
    (16, 3) float array

    Raises
    ------
    InputError
        An unknown ``name``.
    """
    if name not in ARM_POSES:
        raise InputError(f"arm pose must be one of {tuple(ARM_POSES)}, got {name!r}")
    X = np.array(pose, dtype=np.float64)
    up = np.array([0.0, 1.0, 0.0])
    left = X[INDEX["l_shoulder"]] - X[INDEX["r_shoulder"]]
    left[1] = 0.0
    left /= max(float(np.linalg.norm(left)), 1e-12)
    forward = np.cross(left, up)  # a body facing +Z has its left towards +X
    for k, out in (("l", left), ("r", -left)):
        frame = np.stack([out, up, forward])  # (3, 3): rows out, up, forward
        sh, el, wr = (INDEX[f"{k}_{n}"] for n in ("shoulder", "elbow", "wrist"))
        lengths = np.linalg.norm(X[[el, wr]] - X[[sh, el]], axis=1)  # before either moves
        for j, base, d, length in zip((el, wr), (sh, el), ARM_POSES[name][k], lengths, strict=True):
            v = np.asarray(d, dtype=np.float64) @ frame
            X[j] = X[base] + float(length) * v / np.linalg.norm(v)
    return X


def arms_against_body(pose: ArrayLike) -> F64:
    """The pose with both arms hanging down against the trunk (``pose_arms(pose, "arms_in")``).

    Parameters
    ----------
    pose : (16, 3) float array
        Y up.

    Returns
    -------
    (16, 3) float array
    """
    return pose_arms(pose, "arms_in")


def _background(width: int, height: int) -> F64:
    """(H, W, 3) float: a soft gradient with faint diagonal bands (not the body's colours)."""
    yy, xx = np.mgrid[0:height, 0:width].astype(np.float64)
    v = yy / max(height - 1, 1)
    base = np.stack([0.78 - 0.18 * v, 0.80 - 0.10 * v, 0.70 + 0.05 * v], axis=-1)
    bands = 0.04 * np.sin((xx + 0.6 * yy) * (2 * np.pi / 37.0))
    return base + bands[..., None]


def render_picture(body: Body, camera: TruthCamera, size: tuple[int, int]):
    """Ray cast and shade ``body``.

    Returns
    -------
    picture : (H, W, 3) uint8 array
        Lambert shading of every part's colour times a solid checker, over the background.
    labels : (H, W) int8 array
        The part each pixel centre's ray hits first, -1 where it misses (the exact
        silhouette is ``labels >= 0``).
    """
    w, h = size
    hits = cast_image(body, camera.K, camera.R, camera.C, w, h)
    hit = hits.part >= 0
    light = LIGHT_CAMERA @ camera.R  # to world
    lambert = np.clip(hits.normal[hit] @ light, 0.0, 1.0)
    cell = CHECKER * body.height
    cells = np.floor(hits.point[hit] / cell).astype(np.int64).sum(axis=1)
    texture = np.where(cells % 2 == 0, 1.0, 0.8)
    rgb = _background(w, h).reshape(-1, 3)
    rgb[hit] = (
        body.colours()[hits.part[hit]] * ((AMBIENT + (1.0 - AMBIENT) * lambert) * texture)[:, None]
    )
    picture = np.clip(rgb * 255.0 + 0.5, 0, 255).astype(np.uint8).reshape(h, w, 3)
    return picture, hits.part.astype(np.int8).reshape(h, w)


@dataclass(frozen=True, eq=False)
class Scene:
    """One ground-truth case: the input of the pipeline and the truth to check it against.

    Attributes
    ----------
    motion : Motion
        The clip.
    view : View
    camera : TruthCamera
    start_frame : int
        The clip frame the picture shows.
    frames : (N,) int array
        The clip frames checked (``frames[0] == start_frame``).
    picture : (H, W, 3) uint8 array
    mask : (H, W) bool array
        The picture's exact silhouette (= ``silhouettes[0]``).
    joints : (16, 2) float array
        The start pose's exact 2D joints, :data:`charanim.skeleton.JOINTS` order.
    poses : (N, 16, 3) float array
        The poses shown (the clip's, pinned when ``in_place``).
    labels : (N, H, W) int8 array
        The part (index into ``part_names``) every pixel centre's ray hits first, -1 where
        it misses.
    part_names : tuple of str
        The parts of the body (:mod:`charanim.fidelity.body`), in label order.
    in_place : bool
        Whether the pelvis is pinned horizontally.
    root_motion : {"keep", "follow", "in-place"}
        What became of the clip's travel (``follow``: the truth's camera follows the figure
        as ``charanim animate``'s default does, :mod:`charanim.animate.framing`).
    """

    motion: Motion
    view: View
    camera: TruthCamera
    start_frame: int
    frames: NDArray[np.int64]
    picture: NDArray[np.uint8]
    mask: NDArray[np.bool_]
    joints: F64
    poses: F64
    labels: NDArray[np.int8]
    part_names: tuple[str, ...]
    in_place: bool
    root_motion: str = "keep"

    @property
    def silhouettes(self) -> NDArray[np.bool_]:
        """(N, H, W) bool array: the exact silhouette of every frame of ``frames``."""
        return self.labels >= 0


def _facing(motion: Motion, idx: NDArray[np.int64]) -> Motion:
    """``motion`` with frames ``idx`` (the start frame first) turned to keep the start
    frame's heading, as ``animate`` does at their rate; its other frames as they are."""
    from dataclasses import replace

    from charanim.animate.clip import heading, keep_heading

    names = sorted(motion.extras)
    X = np.asarray(motion.positions[idx], dtype=np.float64)
    both = np.concatenate([X, *(motion.extras[k][idx][:, None] for k in names)], axis=1)
    fps = motion.fps / float(idx[1] - idx[0])
    turned = keep_heading(both, fps, facing=float(heading(X[:1])[0]))
    positions = np.array(motion.positions)
    positions[idx] = turned[:, : X.shape[1]]
    extras = {}
    for i, k in enumerate(names):
        extras[k] = np.array(motion.extras[k])
        extras[k][idx] = turned[:, X.shape[1] + i]
    return replace(motion, positions=positions, extras=extras)


def make_scene(
    motion: Motion,
    frames: NDArray[np.int64] | list[int],
    view: View,
    *,
    in_place: bool = True,
    root_motion: str = "keep",
    picture_pose: str = "clip",
    keep_heading: bool = False,
) -> Scene:
    """The ground truth of ``motion`` over clip ``frames`` (the first is the picture's).

    Parameters
    ----------
    motion : Motion
    frames : (N,) int array
        Clip frame numbers, the start frame first.
    view : View
    in_place : bool
        Pin the pelvis horizontally where it is in the start frame (``--in-place``).
    root_motion : {"keep", "default"}
        Without ``in_place``: ``"keep"`` the clip's travel, or follow the rule of
        ``charanim animate``'s default (:func:`charanim.animate.framing.choose_root_motion`,
        applied with the truth camera to the frames' own rate): keep the travel while the
        figure stays in view, else a camera that follows it.
    picture_pose : str
        One of :data:`PICTURE_POSES`: what the picture (and its joints, mask and labels)
        shows; the frames after it are the clip's.
    keep_heading : bool
        The truth of ``charanim animate --keep-heading``: the frames turned about their
        pelvis as :func:`charanim.animate.clip.keep_heading` turns them at the frames' own
        rate, facing as the start frame (the body's extra joints, toes and crown, with
        them).

    Raises
    ------
    InputError
        Frames outside the clip, or a pose that reaches the truth camera.
    """
    idx = np.asarray(frames, dtype=np.int64).reshape(-1)
    if len(idx) == 0 or idx.min() < 0 or idx.max() >= motion.n_frames:
        raise InputError(
            f"frames must lie in 0..{motion.n_frames - 1} of {motion.name}, got {idx.tolist()}"
        )
    start = int(idx[0])
    # The picture shows the clip's start frame (the camera is fitted on it); with
    # keep_heading the frames shown are turned, as animate turns them.
    shown = _facing(motion, idx) if keep_heading and len(idx) > 1 else motion
    pose = np.asarray(motion.positions[start], dtype=np.float64)
    camera = truth_camera(pose, motion.height(), view)
    if root_motion not in ("keep", "default"):
        raise InputError(f"root_motion must be 'keep' or 'default', got {root_motion!r}")
    shift = -travel(motion, idx) if in_place else np.zeros((len(idx), 3))
    mode = "in-place" if in_place else "keep"
    if not in_place and root_motion == "default" and len(idx) > 1:
        from charanim.animate.framing import choose_root_motion

        fps = motion.fps / float(idx[1] - idx[0])
        plan = choose_root_motion(
            shown.positions[idx], camera.K, camera.R, camera.C, view.size, fps
        )
        shift, mode = -plan.offsets, plan.mode
    poses = np.asarray(shown.positions[idx], dtype=np.float64) + shift[:, None, :]
    depth = (poses - camera.C) @ camera.R[2]
    if depth.min() < 0.25 * camera.distance:
        k = int(np.argmax(depth.min(axis=1) < 0.25 * camera.distance))
        raise InputError(
            f"{motion.name} frame {int(idx[k])} comes within a quarter of the truth camera's "
            "distance: choose other frames or a narrower field of view"
        )
    if picture_pose not in PICTURE_POSES:
        raise InputError(f"picture_pose must be one of {PICTURE_POSES}, got {picture_pose!r}")
    w, h = view.size
    body = pose_body(motion, start)
    if picture_pose != "clip":
        pose = pose_arms(pose, picture_pose)
        extras = {k: v[start] for k, v in motion.extras.items() if not k.endswith("_hand")}
        body = body_from_pose(pose, motion.height(), extras)
    picture, labels0 = render_picture(body, camera, view.size)
    labels = [labels0] + [
        part_labels(pose_body(shown, int(f), d), camera.K, camera.R, camera.C, w, h)
        for f, d in zip(idx[1:], shift[1:], strict=True)
    ]
    return Scene(
        motion=motion,
        view=view,
        camera=camera,
        start_frame=start,
        frames=idx,
        picture=picture,
        mask=labels0 >= 0,
        joints=project_points(camera.P, pose),
        poses=poses,
        labels=np.stack(labels),
        part_names=body.names,
        in_place=bool(in_place),
        root_motion=mode,
    )


__all__ = [
    "ARM_POSES",
    "PICTURE_POSES",
    "Scene",
    "TruthCamera",
    "View",
    "arms_against_body",
    "facing_yaw",
    "make_scene",
    "pose_arms",
    "pose_body",
    "render_picture",
    "travel",
    "truth_camera",
]
