"""The output's view of the picture: zoomed out where the motion takes the figure past the
picture's borders, so the whole figure stays in the frame (beyond the paper, whose output
is the picture's frame).

A tight drawing (the AnimatedDrawings drawings fill their pictures) cannot raise its arms
or kick a leg without reaching past the border: with the picture's frame, 20 % of the frames
sampled over every bundled character and clip cut a hand, a foot or the head off. The view
(:data:`FRAMINGS`):

``fit`` (default)
    Where, over the frames shown, the figure would reach more than :data:`FIT_TOLERANCE` of
    the picture's size past a border, the output shows a larger window of the picture's
    plane: the smallest one with the picture's aspect that holds the picture and the figure
    in every frame with a :data:`FIT_MARGIN` (zoomed out at most to :data:`MIN_FIT_SCALE`).
    The window is the same in every frame (no pumping); the picture's background is extended
    beyond its borders as the follow camera's is
    (:func:`~charanim.animate.framing.extended_background`). A figure that the picture cuts
    (a photo cut at the knees: a joint placed outside the picture) keeps
    the picture's frame: zooming out would show the cut.
``picture``
    The picture's frame, as the paper (and scenes, which place characters themselves).

The figure's extent per frame is estimated from its projected bones, each widened by how far
the figure's opaque pixels reach from that bone in the start pose, and checked against the
deformed meshes of a few frames (:func:`animation_window`): the whole clip is not deformed
twice.
"""

from __future__ import annotations

from typing import Final

import numpy as np
from numpy.typing import ArrayLike, NDArray

from charanim.errors import InputError
from charanim.skeleton import BONES, INDEX

F64 = NDArray[np.float64]

__all__ = [
    "CHECKED_FRAMES",
    "FIRST_FRAMING",
    "FIT_MARGIN",
    "FIT_TOLERANCE",
    "FRAMINGS",
    "MIN_FIT_SCALE",
    "animation_window",
    "bone_reach",
    "character_reach",
    "figure_boxes",
    "fit_view",
]

#: The framings ``animate(framing=...)`` and ``--framing`` take.
FRAMINGS: Final[tuple[str, ...]] = ("fit", "picture")
#: The default framing.
FIRST_FRAMING: Final[str] = "fit"
#: The view zooms out only where the figure would reach past a border by more than this
#: share of the picture's longer side ...
FIT_TOLERANCE: Final[float] = 0.01
#: ... and then leaves this share of the window's longer side around the figure.
FIT_MARGIN: Final[float] = 0.02
#: The view zooms out at most to this scale (a figure that would need more is cut).
MIN_FIT_SCALE: Final[float] = 0.5

_PARENT = np.array([INDEX[a] for a, _ in BONES])
_CHILD = np.array([INDEX[b] for _, b in BONES])


def _segment_distance(points: F64, a: F64, b: F64) -> F64:
    ab = b - a
    t = np.clip(((points - a) * ab).sum(axis=-1) / np.maximum((ab * ab).sum(axis=-1), 1e-12), 0, 1)
    return np.linalg.norm(points - (a + t[..., None] * ab), axis=-1)


def bone_reach(
    vertices: ArrayLike,
    opaque: ArrayLike,
    vertex_bone_weights: ArrayLike,
    joints: ArrayLike,
) -> F64:
    """How far the figure reaches from each bone, picture pixels.

    Parameters
    ----------
    vertices : (V, 2) float array
        The start mesh ``T_o``.
    opaque : (V,) bool array
        Vertices where the figure is drawn (texture alpha at the vertex's uv).
    vertex_bone_weights : (V, B) float array
    joints : (J, 2) float array
        The start pose's joints projected to the picture.

    Returns
    -------
    (B,) float array
        Per bone, the largest distance from the bone's segment of the opaque vertices it
        carries most (0 for a bone that carries none).
    """
    v = np.asarray(vertices, dtype=np.float64)
    w = np.asarray(vertex_bone_weights, dtype=np.float64)
    j = np.asarray(joints, dtype=np.float64)
    keep = np.asarray(opaque, dtype=bool)
    if v.ndim != 2 or v.shape[1] != 2 or w.shape != (len(v), len(BONES)) or keep.shape != (len(v),):
        raise InputError(
            f"vertices (V, 2), opaque (V,) and weights (V, {len(BONES)}) must agree, got "
            f"{v.shape}, {keep.shape}, {w.shape}"
        )
    bone = np.argmax(w, axis=1)
    d = _segment_distance(v, j[_PARENT[bone]], j[_CHILD[bone]])
    reach = np.zeros(len(BONES))
    np.maximum.at(reach, bone[keep], d[keep])
    return reach


def figure_boxes(joints: ArrayLike, reach: ArrayLike, slack: ArrayLike | None = None) -> F64:
    """Per frame, the box ``(x0, y0, x1, y1)`` holding every bone widened by its reach.

    Parameters
    ----------
    joints : (F, J, 2) float array
        Projected joints per frame (picture pixels); non-finite frames give NaN boxes.
    reach : (B,) float array
    slack : (4,) float array, optional
        Taken off the box's ``(left, top, right, bottom)`` sides (:func:`character_reach`).

    Returns
    -------
    (F, 4) float array
    """
    j = np.asarray(joints, dtype=np.float64)
    r = np.asarray(reach, dtype=np.float64)
    ends = np.stack([j[:, _PARENT], j[:, _CHILD]], axis=2)  # (F, B, 2, 2)
    lo = ends.min(axis=2) - r[None, :, None]
    hi = ends.max(axis=2) + r[None, :, None]
    with np.errstate(invalid="ignore"):
        box = np.concatenate([lo.min(axis=1), hi.max(axis=1)], axis=1)
    if slack is not None:
        box += np.array([1, 1, -1, -1]) * np.asarray(slack, dtype=np.float64)
    return box


def character_reach(character) -> tuple[F64, F64, NDArray[np.bool_], bool]:
    """:func:`bone_reach` of a character's start mesh, its correction, and whether its
    picture cuts it.

    A vertex is opaque where any layer's texture has alpha >= 128 at its uv. The widened
    bones overstate the figure where a part's reach is one-sided (a foot reaching forward
    from the ankle, not down): ``slack`` is, per side, how far :func:`figure_boxes` of the
    start pose lies beyond the opaque vertices of ``T_o``, taken off every frame's box. The
    figure is cut where one of its joints on the picture (the template's, ``T'``) lies
    outside it.

    Returns
    -------
    reach : (B,) float array
    slack : (4,) float array
        ``(left, top, right, bottom)``, pixels, >= 0.
    opaque : (V,) bool array
    cut : bool
    """
    from charanim.animate.framing import _camera_coords, _pixels

    c = character
    alpha = np.max([np.asarray(t)[..., 3] for t in c.textures], axis=0)
    uv = np.rint(np.asarray(c.rest_vertices, dtype=np.float64)).astype(np.int64)
    uv[:, 0] = np.clip(uv[:, 0], 0, alpha.shape[1] - 1)
    uv[:, 1] = np.clip(uv[:, 1], 0, alpha.shape[0] - 1)
    opaque = alpha[uv[:, 1], uv[:, 0]] >= 128
    R, C = np.asarray(c.R, np.float64), np.asarray(c.C, np.float64)
    joints = _pixels(_camera_coords(np.asarray(c.start_pose, np.float64), R, C), np.asarray(c.K))
    start = np.asarray(c.start_vertices, np.float64)
    reach = bone_reach(start, opaque, c.vertex_bone_weights, joints)
    slack = np.zeros(4)
    if opaque.any():
        box = figure_boxes(joints[None], reach)[0]
        seen = start[opaque]
        actual = np.concatenate([seen.min(axis=0), seen.max(axis=0)])
        slack = np.maximum(np.array([1, 1, -1, -1]) * (actual - box), 0.0)
    # A drawing cropped tight touches the borders with a hand or a foot, but every joint is
    # inside; a photo cut at the knees has its ankles' projections outside.
    w, h = c.width, c.height
    placed = np.asarray(c.rest_vertices, np.float64)[np.asarray(c.joint_vertex)]
    inside = (placed >= -0.5) & (placed <= np.array([w - 0.5, h - 0.5]))
    cut = not bool(inside.all())
    return reach, slack, opaque, cut


def fit_view(boxes: ArrayLike, size: tuple[int, int], *, cut: bool = False) -> F64 | None:
    """The window that shows the figure whole, as a similarity of picture pixels.

    Parameters
    ----------
    boxes : (F, 4) float array
        The figure's box per frame (:func:`figure_boxes`), picture pixels.
    size : (width, height)
        The picture's size.
    cut : bool
        The picture cuts the figure at a border: keep the picture's frame.

    Returns
    -------
    (2, 3) float array or None
        ``V``: a picture pixel ``u`` is shown at ``V[:, :2] @ u + V[:, 2]`` of a
        picture-sized output (``V[0, 0] = V[1, 1] = s <= 1``); None where the picture's frame
        shows the figure whole (within :data:`FIT_TOLERANCE`) or ``cut``.
    """
    w, h = float(size[0]), float(size[1])
    b = np.asarray(boxes, dtype=np.float64)
    b = b[np.isfinite(b).all(axis=1)]
    if cut or len(b) == 0:
        return None
    # Pixel centres run 0 .. w - 1; the picture's edges are half a pixel beyond.
    x0, y0 = min(-0.5, b[:, 0].min()), min(-0.5, b[:, 1].min())
    x1, y1 = max(w - 0.5, b[:, 2].max()), max(h - 0.5, b[:, 3].max())
    past = max(-0.5 - x0, -0.5 - y0, x1 - (w - 0.5), y1 - (h - 0.5))
    if past <= FIT_TOLERANCE * max(w, h):
        return None
    aspect = w / h
    bw, bh = x1 - x0, y1 - y0
    win_w = max(bw, bh * aspect) / (1.0 - 2.0 * FIT_MARGIN)
    s = max(w / win_w, MIN_FIT_SCALE)
    win_w, win_h = w / s, h / s
    left = 0.5 * (x0 + x1) - 0.5 * win_w  # centred on the figure and the picture
    top = 0.5 * (y0 + y1) - 0.5 * win_h
    # u -> s (u - left) - 0.5 takes the window's left edge to the output's (-0.5) and its
    # right edge, left + w / s, to w - 0.5; the same for rows.
    V = np.zeros((2, 3))
    V[0, 0] = V[1, 1] = s
    V[0, 2] = -s * left - 0.5
    V[1, 2] = -s * top - 0.5
    return V


#: Frames whose mesh :func:`animation_window` deforms to check the estimated extent: this
#: many spread evenly, and as many again at the estimate's extremes.
CHECKED_FRAMES: Final[int] = 16


def animation_window(animation) -> F64 | None:
    """:func:`fit_view` of an :class:`~charanim.animate.frames.Animation`'s frames.

    The extent of every frame is estimated from its projected bones
    (:func:`figure_boxes`); :data:`CHECKED_FRAMES` frames spread over the clip and those at
    the estimate's extremes on each side are deformed, and their opaque vertices' boxes
    correct the estimate per side (by the most it fell short or overshot on them).
    """
    c = animation.character
    reach, slack, opaque, cut = character_reach(c)
    if cut or not opaque.any():
        return None
    n = animation.n_frames
    joints = animation.handle_targets(animation.poses)[:, : len(INDEX)]
    est = figure_boxes(joints, reach, slack)
    finite = np.isfinite(est).all(axis=1)
    if not finite.any():
        return None
    sign = np.array([-1.0, -1.0, 1.0, 1.0])  # how far out each side lies
    out = np.where(finite[:, None], est * sign, -np.inf)
    k = max(1, CHECKED_FRAMES // 4)
    picked = [np.linspace(0, n - 1, min(n, CHECKED_FRAMES)).round().astype(int)]
    picked += [np.argsort(-out[:, side])[:k] for side in range(4)]
    frames = np.unique(np.concatenate(picked))
    frames = frames[finite[frames]]
    exact = np.empty((len(frames), 4))
    for i, f in enumerate(frames.tolist()):
        v = animation.deform(f, f + 1)[0][0][opaque]
        exact[i] = np.concatenate([v.min(axis=0), v.max(axis=0)])
    shortfall = ((exact - est[frames]) * sign).max(axis=0)  # > 0: the estimate fell short
    boxes = np.vstack([est[finite] + shortfall * sign, exact])
    return fit_view(boxes, (c.width, c.height))
