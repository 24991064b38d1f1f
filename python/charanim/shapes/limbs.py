"""Which limbs of a front view get a layer of their own, and in what order (issue 18).

The paper's front template is one layer. Where an arm lies over the trunk in the picture,
the trunk's triangles under it take the arm's pixels as their texture, and a copy of the
arm stays painted on the trunk when the arm rises; two bones of one layer crossing (arms
folded, hands on the hips) fold triangles. :func:`front_layers` gives such a limb a layer of
its own over the body (upper arm, forearm and hand; thigh, shin and foot), stitched to the
body at its shoulder or hip like the ``front_arm`` of the half template, so that the body's
texture under it is completed (:func:`charanim.textures.cut_layers`) and the two are drawn
in the order of their 3D depth in every frame (:func:`limb_behind_margin`,
:class:`charanim.animate.order.DepthOrder`).

A limb gets a layer when, with the picture's joints and the part radii, its capsules (the
outer half of the upper arm or thigh, the forearm or shin, the hand or foot) reach into the
trunk band, the head, the shoulder or hip bones, or another limb by at least
:data:`PENETRATION` of the limb's own radius; or, for an arm, when the silhouette has no
background between the arm and the trunk (a sleeve pressed against the shirt), looking
across the arm's side towards the trunk. The part radii are generous (a drawing's outline
and a garment's folds are inside them), so capsules that merely touch -- an arm held out to
the side, whose upper arm grazes the trunk's capsule near the shoulder while the picture
shows paper in the armpit -- are no overlap: such an arm is drawn beside the trunk, and a
layer of its own would only replace the drawn trunk under the shoulder by a completion. The
legs are split together, either both or neither, when one lies over the other (closer than
:data:`LEG_OVERLAP` of their summed radii: legs side by side touch) or over the trunk.
"""

from __future__ import annotations

from typing import Final

import numpy as np
from numpy.typing import NDArray

from charanim.errors import InputError
from charanim.shapes.templates import FRONT_LIMBS, PART_RADIUS, segment_distance
from charanim.skeleton import INDEX, JOINTS

__all__ = [
    "LEG_OVERLAP",
    "LIMB_LAYER_MODES",
    "PENETRATION",
    "TOUCH_SHARE",
    "front_layers",
    "limb_behind_margin",
    "limb_overlaps",
]

F64 = NDArray[np.float64]

#: What ``limb_layers`` accepts (:func:`front_layers`, :func:`charanim.shapes.fit_shape`):
#: ``"auto"`` decides per picture, ``"none"`` keeps the paper's one layer, ``"all"`` gives
#: every arm and leg a layer.
LIMB_LAYER_MODES: Final[tuple[str, ...]] = ("auto", "none", "all")

#: An arm touches the trunk (no background between them in the silhouette) when at least
#: this share of its probes have foreground all the way across the gap.
TOUCH_SHARE: Final[float] = 0.34

#: Two legs overlap (one is over the other, not just beside it) when their bones are closer
#: than this share of the sum of their radii.
LEG_OVERLAP: Final[float] = 0.6

#: A limb's probe overlaps another part when its capsule reaches into that part's by at
#: least this share of the limb's radius (``r_part + r_limb - distance >= PENETRATION *
#: r_limb``). On the bundled drawing ad_char1 (arms held out, paper in the armpits) the
#: upper arms graze the trunk's capsule by 0.13 and 0.08 of their radius; the arms hanging
#: against the trunk of the fidelity benchmark's front cases reach 0.8 to 3.1 into it, the
#: street man's sleeves over his shirt 1.6 and 2.0.
PENETRATION: Final[float] = 0.5

#: The gap test looks towards the trunk across an arm's side only: a probe whose way to the
#: trunk runs more along the arm than this cosine (an arm held out to the side, where that
#: way runs inside the arm to the shoulder) is no evidence of touching.
ACROSS_COS: Final[float] = 0.5

_ARM_T = np.array([0.5, 0.75, 1.0])  # along the upper arm or thigh
_FORE_T = np.array([0.25, 0.5, 0.75, 1.0])  # along the forearm or shin


def _band_hits(points: F64, chain: F64, half_width: F64) -> NDArray[np.bool_]:
    """Points within ``half_width[i]`` of the trunk band's axis ``chain`` (pelvis, spine,
    neck), between its flat ends (the band is cut square at the pelvis and the neck)."""
    a, b = chain[:-1], chain[1:]
    ab = b - a
    ll = np.maximum((ab**2).sum(axis=1), 1e-300)
    t = ((points[:, None] - a[None]) * ab[None]).sum(axis=2) / ll  # (N, S)
    q = a[None] + np.clip(t, 0, 1)[..., None] * ab[None]
    d = np.linalg.norm(points[:, None] - q, axis=2)
    within = (t >= 0) & (t <= 1)
    within[:, 0] |= t[:, 0] > 1  # the spine joint: between the two segments
    within[:, -1] |= t[:, -1] < 0
    return ((d < half_width[:, None]) & within).any(axis=1)


def _probes(
    j: F64, k: str, limb: str, radii: dict[str, float], *, directions: bool = False
) -> tuple[F64, ...]:
    """Points along a limb away from its root, the limb's radius at each and, with
    ``directions``, the unit direction of the bone each lies on, ``(N, 2)``."""
    names = ("shoulder", "elbow", "wrist") if limb == "arm" else ("hip", "knee", "ankle")
    parts = ("upper_arm", "forearm", "hand") if limb == "arm" else ("thigh", "shin", "foot")
    a, b, c = (j[INDEX[f"{k}_{n}"]] for n in names)
    d = c - b
    tip = c + d / max(float(np.linalg.norm(d)), 1e-9) * radii[parts[2]]
    pts = np.vstack([a + _ARM_T[:, None] * (b - a), b + _FORE_T[:, None] * (c - b), tip[None]])
    r = np.array([radii[parts[0]]] * 3 + [radii[parts[1]]] * 4 + [radii[parts[2]]])
    if not directions:
        return pts, r
    bones = np.array([b - a, c - b])
    bones /= np.maximum(np.linalg.norm(bones, axis=1, keepdims=True), 1e-9)
    return pts, r, bones[[0] * 3 + [1] * 5]


def _limb_segments(j: F64, k: str, limb: str, radii: dict[str, float]) -> tuple[F64, F64, F64]:
    names = ("shoulder", "elbow", "wrist") if limb == "arm" else ("hip", "knee", "ankle")
    parts = ("upper_arm", "forearm") if limb == "arm" else ("thigh", "shin")
    p = np.array([j[INDEX[f"{k}_{n}"]] for n in names])
    return p[:-1], p[1:], np.array([radii[parts[0]], radii[parts[1]]])


def limb_overlaps(
    joints: F64, radii: dict[str, float], silhouette: NDArray | None = None
) -> dict[str, bool]:
    """Which limbs overlap the rest of the figure in the picture.

    Parameters
    ----------
    joints : (16, 2) float array
        The picture's joints (pixels, :data:`charanim.skeleton.JOINTS` order).
    radii : dict of str to float
        Part radii in pixels (:func:`charanim.shapes.templates.part_radii`).
    silhouette : (H, W) array, optional
        The character's silhouette (> 0.5 is the figure); with it, an arm whose gap to the
        trunk is foreground all the way across also counts.

    Returns
    -------
    dict of str to bool
        For every limb of :data:`~charanim.shapes.templates.FRONT_LIMBS`.
    """
    j = np.asarray(joints, dtype=np.float64)
    if j.shape != (len(JOINTS), 2) or not np.isfinite(j).all():
        raise InputError(f"joints must be a finite ({len(JOINTS)}, 2) array, got {j.shape}")
    chain = j[[INDEX["pelvis"], INDEX["spine"], INDEX["neck"]]]
    head = j[INDEX["head"]]
    out: dict[str, bool] = {}
    for k in "lr":
        o = "r" if k == "l" else "l"
        pts, r, along = _probes(j, k, "arm", radii, directions=True)
        reach = (1.0 - PENETRATION) * r  # how far the probe must be inside the other's radius
        hit = _band_hits(pts, chain, radii["torso"] + reach)
        hit |= np.linalg.norm(pts - head, axis=1) < radii["head"] + reach
        hip_r = np.full(2, radii["thigh"])
        others = [
            (j[[INDEX["neck"]]], j[[INDEX[f"{o}_shoulder"]]], np.array([radii["upper_arm"]])),
            (j[[INDEX["pelvis"]] * 2], j[[INDEX["l_hip"], INDEX["r_hip"]]], hip_r),
            _limb_segments(j, o, "arm", radii),
            _limb_segments(j, "l", "leg", radii),
            _limb_segments(j, "r", "leg", radii),
        ]
        for a, b, rs in others:
            hit |= (segment_distance(pts, a, b) < rs[None] + reach[:, None]).any(axis=1)
        touch = False
        if silhouette is not None and not hit.any():
            touch = _touches_trunk(pts[:-1], r[:-1], along[:-1], chain, radii["torso"], silhouette)
        out[f"{k}_arm"] = bool(hit.any() or touch)
    legs = False
    for k in "lr":
        o = "r" if k == "l" else "l"
        pts, r = _probes(j, k, "leg", radii)
        pts, r = pts[1:], r[1:]  # the top of the thigh always meets the other at the crotch
        hit = _band_hits(pts, chain, radii["torso"] + (1.0 - PENETRATION) * r)
        a, b, rs = _limb_segments(j, o, "leg", radii)
        # Legs side by side touch (feet together); one over the other overlaps by more.
        hit |= (segment_distance(pts, a, b) < LEG_OVERLAP * (rs[None] + r[:, None])).any(axis=1)
        legs |= bool(hit.any())
    out["l_leg"] = out["r_leg"] = legs
    return out


def _touches_trunk(
    pts: F64,
    r: F64,
    along: F64,
    chain: F64,
    torso: float,
    silhouette: NDArray,
    samples: int = 6,
) -> bool:
    """Whether the silhouette is foreground all across the gap between enough of an arm's
    probes and the trunk band (the arm pressed against the body, or a wide garment).

    ``along`` (N, 2) is the unit direction of each probe's bone: a probe whose way to the
    trunk runs along its bone (cosine above :data:`ACROSS_COS`) looks through the arm
    itself, not across a gap, and counts as not touching."""
    sil = np.asarray(silhouette) > 0.5
    hgt, wid = sil.shape
    a, b = chain[0], chain[-1]
    ab = b - a
    t = np.clip(((pts - a) @ ab) / max(float(ab @ ab), 1e-300), 0.0, 1.0)
    q = a + t[:, None] * ab
    v = q - pts
    dist = np.linalg.norm(v, axis=1)
    u = v / np.maximum(dist, 1e-9)[:, None]
    across = np.abs((u * along).sum(axis=1)) <= ACROSS_COS
    start, stop = r, dist - torso
    s = np.linspace(0.0, 1.0, samples)
    along = start[:, None] + s[None] * np.maximum(stop - start, 0.0)[:, None]
    xy = np.round(pts[:, None] + along[..., None] * u[:, None]).astype(np.int64)
    ok = (xy[..., 0] >= 0) & (xy[..., 0] < wid) & (xy[..., 1] >= 0) & (xy[..., 1] < hgt)
    fg = np.zeros(ok.shape, dtype=bool)
    fg[ok] = sil[xy[ok][:, 1], xy[ok][:, 0]]
    return bool((fg.all(axis=1) & across).mean() >= TOUCH_SHARE)


def limb_behind_margin(pose: F64) -> float:
    """How much deeper than the body a limb must be to be drawn behind it, world units.

    The trunk's half-thickness, :data:`~charanim.shapes.templates.PART_RADIUS` ``torso``
    of the 3D figure's height (the head-to-ankle chain, as
    :func:`~charanim.shapes.templates.figure_height` measures it in 2D): a limb over the
    trunk in the picture lies in front of it or behind it by at least that much, and one
    nearer (an arm at the side) is beside the trunk, where the picture's order (limb in
    front) is kept.

    Parameters
    ----------
    pose : (16, 3) float array
        A 3D pose (e.g. the start pose X_o).
    """
    p = np.asarray(pose, dtype=np.float64)
    if p.shape != (len(JOINTS), 3) or not np.isfinite(p).all():
        raise InputError(f"pose must be a finite ({len(JOINTS)}, 3) array, got {p.shape}")

    def d(a: str, b: str) -> float:
        return float(np.linalg.norm(p[INDEX[a]] - p[INDEX[b]]))

    legs = max(d(f"{k}_hip", f"{k}_knee") + d(f"{k}_knee", f"{k}_ankle") for k in "lr")
    chain = d("pelvis", "spine") + d("spine", "neck") + 1.6 * d("neck", "head") + legs
    return PART_RADIUS["torso"] * chain


def front_layers(
    joints: F64,
    radii: dict[str, float],
    *,
    silhouette: NDArray | None = None,
    depth: F64 | None = None,
    mode: str = "auto",
) -> tuple[str, ...]:
    """The layers of the ``front`` template for a picture, front to back.

    Parameters
    ----------
    joints : (16, 2) float array
        The picture's joints, pixels.
    radii : dict of str to float
        Part radii in pixels.
    silhouette : (H, W) array, optional
        The character's silhouette (see :func:`limb_overlaps`).
    depth : (16,) float array, optional
        Camera-space depth of every joint of the start pose X_o: the limbs are ordered
        nearest first (which forearm of folded arms is on top). Without it arms come
        before legs. Every limb is in front of the body: where a limb overlaps the trunk in
        the picture and its joints could be placed, it is the limb that is seen.
    mode : str
        One of :data:`LIMB_LAYER_MODES`.

    Returns
    -------
    tuple of str
        ``"body"`` and the limbs of :data:`~charanim.shapes.templates.FRONT_LIMBS` with a
        layer of their own (``("body",)``: the paper's one layer).
    """
    if mode not in LIMB_LAYER_MODES:
        raise InputError(f"limb_layers must be one of {', '.join(LIMB_LAYER_MODES)}, got {mode!r}")
    if mode == "none":
        return ("body",)
    if mode == "all":
        own = list(FRONT_LIMBS)
    else:
        hits = limb_overlaps(joints, radii, silhouette)
        own = [n for n in FRONT_LIMBS if hits[n]]
    if not own:
        return ("body",)
    rank = {n: i for i, n in enumerate(FRONT_LIMBS)}
    if depth is None:
        return (*sorted(own, key=rank.__getitem__), "body")
    z = np.asarray(depth, dtype=np.float64)
    if z.shape != (len(JOINTS),) or not np.isfinite(z).all():
        raise InputError(f"depth must be a finite ({len(JOINTS)},) array, got {z.shape}")

    def limb_depth(n: str) -> float:
        names = {b for bone in FRONT_LIMBS[n] for b in bone}
        return float(z[[INDEX[b] for b in names]].mean())

    return (*sorted(own, key=limb_depth), "body")
