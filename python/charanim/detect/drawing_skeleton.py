"""Joints of a drawn figure from the medial axis of its mask.

The mask is cropped to the figure, scaled so its longer side is :data:`WORK_SIDE` pixels (every
length below is in those pixels, so the method does not depend on the picture's resolution),
smoothed a little and thinned to its medial axis (``skimage.morphology.skeletonize``), with the
distance to the background (the radius of the largest disc inside the figure) at each axis pixel.
Short side branches, the axis' answer to a bump of the outline, are pruned: a terminal branch
whose tip sticks out of its junction's disc by less than :data:`PRUNE_REL` of that disc's radius
(or :data:`PRUNE_ABS` pixels) is removed, a few rounds over.

The axis is then a graph (8-neighbour pixels, steps of 1 and sqrt 2) and the figure is read
from it with geodesic distances (``scipy.sparse.csgraph.dijkstra``) from its end points:

* the **feet** are the two lowest ends in the lower half of the figure;
* the **crotch** B is the median of the two feet and the end farthest from them, the node where
  the legs meet the trunk; the nodes whose way to the feet passes through B are the upper body;
* the **head** is the upper end whose way from B is the most upright (rise over length), ties
  going to the thicker branch; the **hands** the two other upper ends that stick out most, one on
  each side of the trunk where there is one on each side;
* each arm leaves the way to the head at a shoulder junction J; the shoulder is where the arm's
  way leaves J's disc, the wrist one end-radius in from the hand's end, the elbow halfway along
  the arm's way between them; the hips likewise where each leg's way leaves B's disc, the ankle
  one end-radius in from the foot's end and the knee halfway; the head is the centre of the
  largest disc on the head's way beyond the shoulders' discs (the blob above the trunk);
  ``pelvis`` is the hips' midpoint, ``neck`` the shoulders', ``spine`` halfway between them.

Left and right are the character's own, assuming it faces the viewer: its left hand is the one
on the viewer's right (larger x).
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import NDArray
from scipy import ndimage, sparse
from scipy.sparse import csgraph
from skimage.morphology import skeletonize

__all__ = ["WORK_SIDE", "SkeletonJoints", "skeleton_joints"]

F64 = NDArray[np.float64]

#: The longer side of the figure's crop the axis is computed on, in pixels.
WORK_SIDE = 256
#: A terminal branch is pruned when its tip sticks out of its junction's disc by less than
#: this fraction of the disc's radius ...
PRUNE_REL = 0.6
#: ... or by less than this many work pixels.
PRUNE_ABS = 10.0
#: Rounds of pruning (each may expose a junction's stub).
PRUNE_ROUNDS = 4
#: The shoulder is where the arm's way enters the trunk's discs shrunk to this fraction ...
LEAVE_ARM = 1.0
#: ... and the hip where the leg's way leaves this fraction of the crotch's disc.
LEAVE_LEG = 1.0
#: The trunk's way narrows at a neck where its radius falls below this fraction of both the
#: torso's and the head's.
NARROW = 0.7
#: A shoulder found lower than this fraction of the way from that neck down to the crotch is
#: an arm hanging beside the trunk ...
HUNG = 0.3
#: ... and its shoulder is put this fraction of that way below the neck.
SHOULDER_DROP = 0.12
#: A limb's way is bent (at an elbow, a knee, a turned foot) where it strays from its chord by
#: more than this fraction of the chord's length.
BEND = 0.15
#: The wrist and the ankle are this many limb radii in from the limb's tip (the outline beyond
#: the axis' end); the limb's radius is the median over the outer part of its way ...
END_IN = 1.0
#: ... this fraction of the way from its joint to its end.
OUTER = 0.3

_EIGHT = np.ones((3, 3), dtype=bool)
_PAD = 4  # work pixels of background around the crop


@dataclass(frozen=True)
class SkeletonJoints:
    """What the medial axis says.

    Attributes
    ----------
    joints : dict of str to (float, float)
        The 16 joints of :data:`charanim.skeleton.JOINTS`, picture pixels (x, y).
    confidence : dict of str to float
        Per joint, in [0, 1].
    score : float
        In [0, 1]: how much the axis looks like a figure's (two feet below, a head above the
        crotch, two hands).
    axis : (N, 2) float array
        The pruned axis' pixels, picture pixels (x, y), for pictures of the result.
    """

    joints: dict[str, tuple[float, float]]
    confidence: dict[str, float]
    score: float
    axis: F64


def _crop(mask: NDArray[np.bool_]) -> tuple[NDArray[np.bool_], float, int, int]:
    """The figure's crop scaled to WORK_SIDE, smoothed; with the scale and the crop's origin."""
    ys, xs = np.nonzero(mask)
    y0, y1, x0, x1 = ys.min(), ys.max() + 1, xs.min(), xs.max() + 1
    crop = mask[y0:y1, x0:x1].astype(np.float32)
    s = WORK_SIDE / max(y1 - y0, x1 - x0)
    size = (max(1, round((x1 - x0) * s)), max(1, round((y1 - y0) * s)))
    interp = cv2.INTER_AREA if s < 1 else cv2.INTER_LINEAR
    work = cv2.resize(crop, size, interpolation=interp)
    work = np.pad(work, _PAD)
    # The scale actually applied per axis differs from s by rounding; use the mean.
    s = 0.5 * (size[0] / (x1 - x0) + size[1] / (y1 - y0))
    # Below one half: a limb drawn as one thin stroke stays joined when downscaled.
    return work > 0.35, s, int(x0), int(y0)


def _degree(skel: NDArray[np.bool_]) -> NDArray[np.int64]:
    n = ndimage.convolve(skel.astype(np.int64), _EIGHT.astype(np.int64), mode="constant")
    return np.where(skel, n - 1, 0)


def _prune(skel: NDArray[np.bool_], dist: NDArray[np.float64]) -> NDArray[np.bool_]:
    skel = skel.copy()
    for _ in range(PRUNE_ROUNDS):
        deg = _degree(skel)
        junction = skel & (deg >= 3)
        if not junction.any():
            break
        ends = skel & (deg == 1)
        branches = skel & ~junction
        lab, n = ndimage.label(branches, structure=_EIGHT)
        if n == 0:
            break
        idx = np.arange(1, n + 1)
        n_ends = np.bincount(lab[ends], minlength=n + 1)
        length = np.bincount(lab[branches], minlength=n + 1).astype(np.float64)
        # The junction a branch hangs from: the deepest junction pixel next to it.
        near_j = ndimage.grey_dilation(np.where(junction, dist, 0.0), footprint=_EIGHT)
        r_junction = np.zeros(n + 1)
        r_junction[1:] = ndimage.maximum(np.where(branches, near_j, 0.0), lab, idx)
        r_end = np.zeros(n + 1)
        np.maximum.at(r_end, lab[ends], dist[ends])
        stick_out = length + r_end - r_junction
        spur = (n_ends == 1) & (stick_out < np.maximum(PRUNE_REL * r_junction, PRUNE_ABS))
        spur[0] = False
        if not spur.any():
            break
        # Thinning again removes the corners a junction's pixels leave (a clump of three
        # pixels has no end); a stub of one or two pixels goes in the next round.
        skel = skeletonize(skel & ~spur[lab])
    lab, n = ndimage.label(skel, structure=_EIGHT)
    if n > 1:
        skel = lab == (np.bincount(lab.ravel())[1:].argmax() + 1)
    return skel


def _graph(skel: NDArray[np.bool_]) -> tuple[NDArray[np.int64], sparse.csr_matrix]:
    """The axis' pixels (N, 2) as (y, x) and its 8-neighbour graph, weighted by step length."""
    yx = np.argwhere(skel)
    index = np.full(skel.shape, -1, dtype=np.int64)
    index[yx[:, 0], yx[:, 1]] = np.arange(len(yx))
    rows, cols, w = [], [], []
    h, wd = skel.shape
    for dy, dx in ((0, 1), (1, 0), (1, 1), (1, -1)):
        y2, x2 = yx[:, 0] + dy, yx[:, 1] + dx
        ok = (y2 < h) & (x2 >= 0) & (x2 < wd)
        j = np.full(len(yx), -1)
        j[ok] = index[y2[ok], x2[ok]]
        keep = j >= 0
        rows.append(np.nonzero(keep)[0])
        cols.append(j[keep])
        w.append(np.full(keep.sum(), np.hypot(dy, dx)))
    r, c, ww = np.concatenate(rows), np.concatenate(cols), np.concatenate(w)
    g = sparse.coo_matrix((ww, (r, c)), shape=(len(yx), len(yx))).tocsr()
    return yx, g + g.T


class _Axis:
    """Geodesic queries on the pruned axis (all distances in work pixels)."""

    def __init__(self, skel: NDArray[np.bool_], dist: NDArray[np.float64]) -> None:
        self.yx, self.g = _graph(skel)
        self.r = dist[self.yx[:, 0], self.yx[:, 1]]
        deg = np.diff(self.g.indptr)
        self.ends = np.nonzero(deg == 1)[0]
        self._cache: dict[int, F64] = {}

    def d(self, node: int) -> F64:
        """Geodesic distance from ``node`` to every node, (N,)."""
        if node not in self._cache:
            self._cache[node] = csgraph.dijkstra(self.g, indices=node)
        return self._cache[node]

    def prefetch(self, nodes: NDArray[np.int64]) -> None:
        todo = [int(n) for n in nodes if int(n) not in self._cache]
        if todo:
            for n, row in zip(todo, csgraph.dijkstra(self.g, indices=todo), strict=True):
                self._cache[n] = row

    def path(self, a: int, b: int) -> NDArray[np.int64]:
        """Nodes of the shortest way from a to b, ordered from a."""
        da, db = self.d(a), self.d(b)
        on = np.nonzero(np.abs(da + db - da[b]) < 1e-6)[0]
        return on[np.argsort(da[on], kind="stable")]

    def xy(self, node: int) -> F64:
        return self.yx[node, ::-1].astype(np.float64)


def _leave(axis: _Axis, way: NDArray[np.int64], centre: int, radius: float) -> int:
    """The first node of ``way`` (ordered away from ``centre``) outside the disc."""
    out = np.linalg.norm(axis.yx[way] - axis.yx[centre], axis=1) >= radius
    return int(way[np.argmax(out)]) if out.any() else int(way[-1])


def _back(axis: _Axis, way: NDArray[np.int64], end: int, length: float) -> int:
    """The node of ``way`` (ordered towards ``end``) ``length`` along the way in from ``end``."""
    de = axis.d(end)[way]
    inside = np.nonzero(de >= length)[0]
    return int(way[inside[-1]]) if inside.size else int(way[0])


def _end_joint(axis: _Axis, way: NDArray[np.int64], end: int) -> int:
    """The wrist or ankle on ``way`` (ordered towards ``end``): END_IN limb radii in from the
    tip, which lies the end's radius beyond the axis' end."""
    de = axis.d(end)[way]
    outer = way[de <= OUTER * de.max()]
    limb_r = float(np.median(axis.r[outer])) if outer.size else float(axis.r[end])
    return _back(axis, way, end, max(END_IN * limb_r - axis.r[end], 0.0))


def _corner(axis: _Axis, a: int, b: int, min_bend: float) -> int | None:
    """The node of the way a -> b farthest from the chord ab, if it is farther than
    ``min_bend`` times the chord's length (a bent limb); else None."""
    way = axis.path(a, b)
    pa, pb = axis.yx[a].astype(np.float64), axis.yx[b].astype(np.float64)
    chord = pb - pa
    length = float(np.hypot(*chord))
    if length < 1.0 or way.size < 3:
        return None
    rel = axis.yx[way] - pa
    off = np.abs(rel[:, 0] * chord[1] - rel[:, 1] * chord[0]) / length
    k = int(np.argmax(off))
    return int(way[k]) if off[k] > min_bend * length else None


def _limb(axis: _Axis, root: int, end: int) -> tuple[int, int, int]:
    """Middle and end joints of a limb (elbow and wrist, knee and ankle) from its root joint
    (shoulder, hip) and its end on the axis. The end joint is the limb's turn near its end where
    it has one (a foot drawn sideways, a hand bent up), else END_IN limb radii in from the tip;
    the middle joint is the limb's bend where it has one, else halfway."""
    way = axis.path(root, end)
    mid = _halfway(axis, root, end)
    tip = _corner(axis, mid, end, BEND)
    if tip is None:
        tip = _end_joint(axis, way, end)
    middle = _corner(axis, root, tip, BEND)
    if middle is None:
        middle = _halfway(axis, root, tip)
    return root, middle, tip


def _narrowing(axis: _Axis, trunk: NDArray[np.int64]) -> int | None:
    """The neck as the trunk's way shows it (ordered from the crotch): the lowest node of the
    narrowing between the torso's widest disc and the head's, or None if the way does not
    narrow there to less than NARROW of both."""
    r = axis.r[trunk]
    n = len(trunk)
    if n < 5:
        return None
    k1 = int(np.argmax(r[: max(1, int(0.6 * n))]))
    if k1 >= n - 2:
        return None
    # The head's disc: the node that rises most above the lowest radius below it.
    rise = r[k1:] - np.minimum.accumulate(r[k1:])
    k2 = k1 + int(np.argmax(rise))
    if k2 <= k1 + 1:
        return None
    seg = r[k1 : k2 + 1]
    low = float(seg.min())
    if low > NARROW * min(r[k1], r[k2]):
        return None
    k = k1 + int(np.argmax(seg <= low + 0.2 * (r[k1] - low)))
    return int(trunk[k])


def _hung_shoulder(
    axis: _Axis, trunk: NDArray[np.int64], neck: int, found: F64, crotch: int
) -> F64:
    """A hanging arm's shoulder: SHOULDER_DROP of the neck-to-crotch height below the neck,
    at the trunk's edge (LEAVE_ARM of its radius there) on the arm's side."""
    n_xy, c_xy = axis.xy(neck), axis.xy(crotch)
    target = n_xy + SHOULDER_DROP * (c_xy - n_xy)
    k = int(np.argmin(np.linalg.norm(axis.yx[trunk][:, ::-1] - target, axis=1)))
    at = axis.xy(int(trunk[k]))
    down = (c_xy - n_xy) / max(float(np.linalg.norm(c_xy - n_xy)), 1e-9)
    across = np.array([-down[1], down[0]])
    if np.dot(found - at, across) < 0:
        across = -across
    return at + LEAVE_ARM * axis.r[int(trunk[k])] * across


def _halfway(axis: _Axis, a: int, b: int) -> int:
    way = axis.path(a, b)
    da = axis.d(a)[way]
    return int(way[np.argmin(np.abs(da - 0.5 * da[-1]))])


def skeleton_joints(mask: NDArray[np.bool_]) -> SkeletonJoints | None:
    """Read the 16 joints off a figure mask's medial axis.

    Parameters
    ----------
    mask : (H, W) bool array
        The figure (one piece).

    Returns
    -------
    SkeletonJoints or None
        None where the axis has fewer than three ends (a blob, a line): no limbs to read.
    """
    if not mask.any():
        return None
    work, s, ox, oy = _crop(mask)
    dist = ndimage.distance_transform_edt(work)
    skel = _prune(skeletonize(work), dist)
    axis = _Axis(skel, dist)
    ends = axis.ends
    if len(ends) < 3:
        return None
    axis.prefetch(ends)
    ey = axis.yx[ends, 0].astype(np.float64)
    top, bottom = axis.yx[:, 0].min(), axis.yx[:, 0].max()
    mid = 0.5 * (top + bottom)

    # Feet: the two lowest ends of the lower half.
    order = np.argsort(-ey, kind="stable")
    low = [int(ends[i]) for i in order if ey[i] > mid]
    feet = low[:2]
    conf_legs = 1.0 if len(feet) == 2 else 0.4
    if not feet:
        feet = [int(ends[order[0]])]
        conf_legs = 0.2
    # The crotch: the median of the feet and the end farthest from them.
    d_feet = sum(axis.d(f) for f in feet)
    far = int(ends[np.argmax(d_feet[ends])])
    if len(feet) == 1:  # legs drawn as one: the crotch is halfway up the leg's way
        crotch = _halfway(axis, feet[0], far)
    else:
        crotch = int(np.argmin(d_feet + axis.d(far)))
    d_b = axis.d(crotch)
    upper = [int(e) for e in ends if int(e) not in feet and d_b[e] > 0]
    if not upper:
        return None
    by = float(axis.yx[crotch, 0])

    # Head: the most upright way up from the crotch (rise over length), the thicker if close.
    up = np.array([(by - axis.yx[e, 0]) / max(d_b[e], 1.0) for e in upper])
    thick = np.array(
        [axis.r[axis.path(e, crotch)[: max(2, int(0.5 * d_b[e]))]].max() for e in upper]
    )
    head_score = up + 0.25 * thick / max(thick.max(), 1e-9)
    head_end = upper[int(np.argmax(head_score))]
    trunk = axis.path(crotch, head_end)
    on_trunk = np.zeros(len(axis.r), dtype=bool)
    on_trunk[trunk] = True

    # Hands: the other ends that stick out most from the trunk, one on each side if possible.
    rest = [e for e in upper if e != head_end]
    hands: list[int] = []
    arm_ways: dict[int, NDArray[np.int64]] = {}
    if rest:
        sticks = []
        for e in rest:
            way = axis.path(e, head_end)
            way = way[: int(np.argmax(on_trunk[way])) + 1]  # from the hand to the trunk
            arm_ways[e] = way
            sticks.append(axis.d(e)[way[-1]] + axis.r[e] - axis.r[way[-1]])
        trunk_dir = axis.xy(head_end) - axis.xy(crotch)
        rel = np.array([axis.xy(e) - axis.xy(crotch) for e in rest])
        side = trunk_dir[0] * rel[:, 1] - trunk_dir[1] * rel[:, 0]  # > 0: the viewer's left
        sticks_a = np.array(sticks)
        for pick in (side > 0, side <= 0):
            if pick.any():
                hands.append(rest[int(np.argmax(np.where(pick, sticks_a, -np.inf)))])
        if len(hands) == 1 and len(rest) > 1:
            others = [i for i, e in enumerate(rest) if e != hands[0]]
            hands.append(rest[max(others, key=lambda i: sticks[i])])
    conf_arms = 1.0 if len(hands) == 2 else (0.5 if hands else 0.15)

    joints: dict[str, F64] = {}
    conf: dict[str, float] = {}

    # Legs: the hip where the leg's way leaves the crotch's disc.
    leg_pts = []
    for f in feet:
        way = axis.path(crotch, f)
        hip = _leave(axis, way, crotch, LEAVE_LEG * axis.r[crotch])
        leg_pts.append([axis.xy(n) for n in _limb(axis, hip, f)])
    if len(leg_pts) == 1:  # one leg drawn: both legs on it, half a hip width apart
        off = np.array([LEAVE_LEG * axis.r[crotch] * 0.5, 0.0])
        leg_pts = [[q + off for q in leg_pts[0]], [q - off for q in leg_pts[0]]]
    leg_pts.sort(key=lambda p: -p[2][0])  # the character's left foot: larger x
    for side_name, pts in zip(("l", "r"), leg_pts, strict=True):
        for name, q in zip(("hip", "knee", "ankle"), pts, strict=True):
            joints[f"{side_name}_{name}"] = q
            conf[f"{side_name}_{name}"] = conf_legs
    joints["pelvis"] = 0.5 * (joints["l_hip"] + joints["r_hip"])
    conf["pelvis"] = max(conf_legs, 0.5)

    # Arms: the shoulder where the arm's way enters the trunk (the union of the trunk way's
    # discs, scaled by LEAVE_ARM).
    trunk_xy = axis.yx[trunk].astype(np.float64)
    # An arm hanging beside the trunk joins the trunk's axis low, at the armpit; its shoulder
    # is then put at the top of the trunk, below the neck the trunk's narrowing shows.
    neck_r = _narrowing(axis, trunk)
    low_shoulder = np.inf
    if neck_r is not None:
        low_shoulder = axis.yx[neck_r, 0] + HUNG * (axis.yx[crotch, 0] - axis.yx[neck_r, 0])
    arm_pts = []
    for e in hands:
        way = arm_ways[e]
        gap = np.linalg.norm(axis.yx[way][:, None, :] - trunk_xy[None], axis=2)
        inside = (gap - LEAVE_ARM * axis.r[trunk][None]).min(axis=1) <= 0
        k = int(np.argmax(inside)) if inside.any() else len(way) - 1
        shoulder = int(way[max(k - 1, 0)])
        pts = [axis.xy(n) for n in _limb(axis, shoulder, e)]
        if neck_r is not None and pts[0][1] > low_shoulder:
            pts[0] = _hung_shoulder(axis, trunk, neck_r, pts[0], crotch)
        arm_pts.append(pts)
    if len(arm_pts) == 2:
        neck_xy = 0.5 * (arm_pts[0][0] + arm_pts[1][0])
    elif arm_pts:
        neck_xy = axis.xy(int(arm_ways[hands[0]][-1]))
    else:  # no arm found: the neck 0.7 up the trunk's way
        neck_xy = axis.xy(int(trunk[np.argmin(np.abs(d_b[trunk] - 0.7 * d_b[head_end]))]))
    top_j = int(trunk[np.argmin(np.linalg.norm(trunk_xy[:, ::-1] - neck_xy, axis=1))])
    if len(arm_pts) < 2:
        half = np.array([0.5 * axis.r[top_j], 0.0])
        missing = [[neck_xy + sgn * half] * 3 for sgn in (1.0, -1.0)]
        if arm_pts:  # the missing arm on the other side of the found one
            arm_pts.append(missing[1] if arm_pts[0][2][0] > neck_xy[0] else missing[0])
        else:
            arm_pts = missing
    order_lr = sorted(range(2), key=lambda i: -arm_pts[i][2][0])
    arm_conf = [conf_arms, conf_arms]
    if len(hands) == 1:
        arm_conf = [0.7, 0.15]  # index 0: the found arm
    for side_name, i in zip(("l", "r"), order_lr, strict=True):
        for name, q in zip(("shoulder", "elbow", "wrist"), arm_pts[i], strict=True):
            joints[f"{side_name}_{name}"] = q
            conf[f"{side_name}_{name}"] = arm_conf[i]
    joints["neck"] = neck_xy
    conf["neck"] = max(conf_arms, 0.5)
    joints["spine"] = 0.5 * (joints["neck"] + joints["pelvis"])
    conf["spine"] = min(conf["neck"], conf["pelvis"])

    # Head: the largest disc on the trunk's way beyond the neck's disc (the blob on top).
    beyond = trunk[d_b[trunk] > d_b[top_j] + 0.5 * axis.r[top_j]]
    if beyond.size:
        head = int(beyond[np.argmax(axis.r[beyond])])
        conf["head"] = 1.0
    else:
        head = _halfway(axis, top_j, head_end)
        conf["head"] = 0.5
    joints["head"] = axis.xy(head)

    # Figure-likeness: feet, arms and a head above the crotch.
    head_up = float(by - axis.yx[head, 0]) / max(bottom - top, 1)
    score = float(
        np.clip(
            (0.35 * (len(feet) == 2) + 0.15 * (len(feet) == 1))
            + 0.15 * len(hands)
            + 0.35 * np.clip(head_up / 0.25, 0.0, 1.0),
            0.0,
            1.0,
        )
    )

    def to_picture(q: F64) -> tuple[float, float]:
        return (
            float((q[0] - _PAD + 0.5) / s - 0.5 + ox),
            float((q[1] - _PAD + 0.5) / s - 0.5 + oy),
        )

    axis_xy = (axis.yx[:, ::-1] - _PAD + 0.5) / s - 0.5 + np.array([ox, oy])
    from charanim.skeleton import JOINTS

    return SkeletonJoints(
        joints={n: to_picture(joints[n]) for n in JOINTS},
        confidence={n: float(np.clip(conf[n], 0.0, 1.0)) for n in JOINTS},
        score=score,
        axis=axis_xy,
    )
