"""The figure a shape template is built on (paper §6): the layers and bones of each template,
the body parts (capsules whose radii are fractions of the figure's height) and a layer's
outline traced from them, and the 2D skeleton made fit to build on (joints kept apart, bones
of one layer uncrossed, limbs spread from the body)."""

from __future__ import annotations

from typing import Final

import numpy as np
from numpy.typing import NDArray

from charanim.errors import GeometryError, InputError
from charanim.shapes.outline import _cross_pairs, segment_distance
from charanim.skeleton import BONES, INDEX, JOINTS

__all__ = [
    "BONE_INDEX",
    "FOOT_THICKNESS",
    "FRONT_LIMBS",
    "LAYERS",
    "PART_RADIUS",
    "TEMPLATES",
    "bone_radius",
    "figure_height",
    "layer_bones",
    "part_radii",
    "regularise",
    "spread_limbs",
    "uncross_bones",
]

F64 = NDArray[np.float64]
I64 = NDArray[np.int64]

#: The template names, in 45° steps from the front.
TEMPLATES: Final[tuple[str, ...]] = ("front", "half", "side")

#: Index of each (parent, child) bone in :data:`charanim.skeleton.BONES`.
BONE_INDEX: Final[dict[tuple[str, str], int]] = {b: i for i, b in enumerate(BONES)}

#: Radius of each body part as a fraction of the figure's height (see :func:`part_radii`).
#: ``torso`` is the half-width of the trunk, a band along pelvis-spine-neck cut flat at
#: both ends (the shoulder and hip bones are capsules of the upper-arm and thigh radii);
#: ``head`` is a disc at the head joint (at least 0.75 of the neck-head distance unless
#: measured); ``hand`` and ``foot`` are discs just beyond the wrists and ankles.
PART_RADIUS: Final[dict[str, float]] = {
    "torso": 0.075,
    "neck": 0.04,
    "head": 0.075,
    "upper_arm": 0.04,
    "forearm": 0.035,
    "hand": 0.04,
    "thigh": 0.06,
    "shin": 0.045,
    "foot": 0.045,
}

#: A foot seen from the side or half-profile (see ``toes`` of :func:`build_template`): a
#: capsule from the ankle towards the toe tip, this fraction of ``foot``'s radius thick.
FOOT_THICKNESS: Final[float] = 0.8

#: Layer names and bones per template, front to back; ``{s}`` is the side nearer the
#: camera (``l`` or ``r``), ``{b}`` the other one. The near shoulder and hip bones belong to
#: the body, the far ones to the back limbs (in a side view both hips project onto the
#: pelvis: their bones would overlap in one layer). A limb layer is stitched to the body at
#: the parent joint of its first bone: the near shoulder, the pelvis, the neck.
LAYERS: Final[dict[str, tuple[tuple[str, tuple[tuple[str, str], ...]], ...]]] = {
    "front": (("body", tuple(BONES)),),
    "half": (
        ("front_arm", (("{s}_shoulder", "{s}_elbow"), ("{s}_elbow", "{s}_wrist"))),
        (
            "body",
            (
                ("pelvis", "spine"),
                ("spine", "neck"),
                ("neck", "head"),
                ("neck", "{s}_shoulder"),
                ("pelvis", "{s}_hip"),
                ("{s}_hip", "{s}_knee"),
                ("{s}_knee", "{s}_ankle"),
            ),
        ),
        ("back_leg", (("pelvis", "{b}_hip"), ("{b}_hip", "{b}_knee"), ("{b}_knee", "{b}_ankle"))),
        (
            "back_arm",
            (("neck", "{b}_shoulder"), ("{b}_shoulder", "{b}_elbow"), ("{b}_elbow", "{b}_wrist")),
        ),
    ),
}
LAYERS["side"] = LAYERS["half"]  # type: ignore[index]

#: The limbs the ``front`` template can give a layer of their own, and their bones: each
#: is stitched to ``body`` at its root joint (the shoulder, the hip), like ``front_arm``.
FRONT_LIMBS: Final[dict[str, tuple[tuple[str, str], ...]]] = {
    f"{k}_{limb}": ((f"{k}_{a}", f"{k}_{b}"), (f"{k}_{b}", f"{k}_{c}"))
    for limb, (a, b, c) in (
        ("arm", ("shoulder", "elbow", "wrist")),
        ("leg", ("hip", "knee", "ankle")),
    )
    for k in "lr"
}

_TORSO = ("neck", "l_shoulder", "r_shoulder", "spine", "pelvis", "l_hip", "r_hip")
_BONE_PART = {
    "spine": "torso",
    "neck": "torso",
    "head": "neck",
    "shoulder": "upper_arm",
    "elbow": "upper_arm",
    "wrist": "forearm",
    "hip": "thigh",
    "knee": "thigh",
    "ankle": "shin",
}
_PARENT = np.array([INDEX[p] for p, _ in BONES])
_CHILD = np.array([INDEX[c] for _, c in BONES])
# Pixels per figure height when a layer's parts are rasterised to trace its outline.
_RASTER = 700.0


def layer_bones(
    template: str, foremost: str = "l", layers: tuple[str, ...] | None = None
) -> list[tuple[str, list[int]]]:
    """The layers of a template and the bones (indices into BONES) of each.

    Parameters
    ----------
    template : {"front", "half", "side"}
    foremost : {"l", "r"}
        The character's side nearer the camera (ignored by ``front``).
    layers : tuple of str, optional
        ``front`` only: its layers front to back, ``"body"`` and any of
        :data:`FRONT_LIMBS` (e.g. ``("l_arm", "r_arm", "body")``); each limb named has a
        layer of its own and ``body`` keeps every other bone. Default ``("body",)``.

    Returns
    -------
    list of (str, list of int)
        ``(layer name, bone indices)`` front to back; every bone is in exactly one layer.
    """
    if template not in TEMPLATES:
        raise InputError(f"template must be one of {TEMPLATES}, got {template!r}")
    if foremost not in ("l", "r"):
        raise InputError(f"foremost must be 'l' or 'r', got {foremost!r}")
    if layers is not None and tuple(layers) != ("body",):
        layers = tuple(layers)
        if template != "front":
            raise InputError(
                f"layers can be chosen for the 'front' template only, not {template!r}"
            )
        unknown = [n for n in layers if n != "body" and n not in FRONT_LIMBS]
        if unknown or layers.count("body") != 1 or len(set(layers)) != len(layers):
            raise InputError(
                f"layers must name 'body' once and distinct limbs of {list(FRONT_LIMBS)}, "
                f"got {list(layers)}"
            )
        own = {BONE_INDEX[b] for n in layers if n != "body" for b in FRONT_LIMBS[n]}
        body = [b for b in range(len(BONES)) if b not in own]
        return [
            (n, body if n == "body" else [BONE_INDEX[b] for b in FRONT_LIMBS[n]]) for n in layers
        ]
    back = "r" if foremost == "l" else "l"
    out = []
    for name, bones in LAYERS[template]:
        idx = [
            BONE_INDEX[(p.format(s=foremost, b=back), c.format(s=foremost, b=back))]
            for p, c in bones
        ]
        out.append((name, idx))
    return out


def figure_height(skeleton: F64) -> float:
    """Height of the figure a 2D skeleton stands for: the head-to-ankle chain length.

    Parameters
    ----------
    skeleton : (16, 2) float array
        Joints in :data:`charanim.skeleton.JOINTS` order.
    """
    s = skeleton

    def d(a: str, b: str) -> float:
        return float(np.linalg.norm(s[INDEX[a]] - s[INDEX[b]]))

    legs = [d(f"{k}_hip", f"{k}_knee") + d(f"{k}_knee", f"{k}_ankle") for k in "lr"]
    chain = d("pelvis", "spine") + d("spine", "neck") + 1.6 * d("neck", "head") + max(legs)
    extent = float(np.hypot(*(s.max(axis=0) - s.min(axis=0))))
    return max(chain, 0.5 * extent, 1e-6)


def part_radii(skeleton: F64, widths: dict[str, float] | None = None) -> dict[str, float]:
    """The radius in pixels of each part for this skeleton.

    Parameters
    ----------
    skeleton : (16, 2) float array
    widths : dict of str to float, optional
        Radii as fractions of the figure height, overriding :data:`PART_RADIUS` (e.g.
        measured on the character's silhouette). Without an override the head is at least
        0.75 of the neck-head distance.
    """
    h = figure_height(skeleton)
    frac = dict(PART_RADIUS)
    if widths:
        unknown = set(widths) - set(PART_RADIUS)
        if unknown:
            raise InputError(f"widths: unknown parts {sorted(unknown)}; parts: {list(PART_RADIUS)}")
        frac.update(widths)
    r = {k: v * h for k, v in frac.items()}
    if not widths or "head" not in widths:
        neck_head = float(np.linalg.norm(skeleton[INDEX["head"]] - skeleton[INDEX["neck"]]))
        r["head"] = max(r["head"], 0.75 * neck_head)
    return r


def bone_radius(bone: int, radii: dict[str, float]) -> float:
    """Radius of the capsule around bone ``bone`` (an index into BONES)."""
    child = BONES[bone][1]
    return radii[_BONE_PART[child.split("_")[-1]]]


def regularise(skeleton: F64, min_distance: float, iterations: int = 30) -> F64:
    """Push joints closer than ``min_distance`` apart (a side view puts both hips on the
    pelvis), so the template built on the skeleton has no degenerate triangles.

    Parameters
    ----------
    skeleton : (16, 2) float array
    min_distance : float

    Returns
    -------
    (16, 2) float array
    """
    s = np.array(skeleton, dtype=np.float64)
    # A fixed, side-dependent direction breaks exact ties (l to +x, r to -x).
    side = np.array(
        [1.0 if n.startswith("l_") else -1.0 if n.startswith("r_") else 0.0 for n in JOINTS]
    )
    tie = np.stack([side, 0.3 * np.arange(len(JOINTS)) / len(JOINTS)], axis=1)
    for _ in range(iterations):
        d = s[:, None] - s[None]
        dist = np.linalg.norm(d, axis=2)
        close = (dist < min_distance) & ~np.eye(len(s), dtype=bool)
        if not close.any():
            break
        dirs = np.where(
            dist[..., None] > 1e-9,
            d / np.maximum(dist, 1e-12)[..., None],
            (tie[:, None] - tie[None]),
        )
        norm = np.linalg.norm(dirs, axis=2, keepdims=True)
        dirs = dirs / np.maximum(norm, 1e-12)
        # Turn each push by 15° (antisymmetric, so pairs still move apart): joints that lie
        # exactly on one line (a side view's spine, neck and shoulders) leave it.
        c, s_ = np.cos(np.radians(15.0)), np.sin(np.radians(15.0))
        dirs = np.stack(
            [c * dirs[..., 0] - s_ * dirs[..., 1], s_ * dirs[..., 0] + c * dirs[..., 1]], -1
        )
        push = np.where(close, 0.5 * (min_distance - dist) + 1e-3 * min_distance, 0.0)
        s = s + (push[..., None] * dirs).sum(axis=1)
    return s


def _capsule_mask(img: NDArray[np.uint8], a: F64, b: F64, r: float) -> None:
    """Draw a filled capsule (in raster pixels, 1/16 subpixel) into ``img``."""
    import cv2  # here, not at the top: animating a prepared character never loads OpenCV

    pa = np.round(a * 16).astype(np.int64)
    pb = np.round(b * 16).astype(np.int64)
    thick = max(1, round(2 * r))
    cv2.line(img, (int(pa[0]), int(pa[1])), (int(pb[0]), int(pb[1])), 255, thick, cv2.LINE_8, 4)
    for p in (pa, pb):
        cv2.circle(img, (int(p[0]), int(p[1])), max(1, round(r * 16)), 255, -1, cv2.LINE_8, 4)


def _layer_outline(
    skeleton: F64,
    bones: list[int],
    radii: dict[str, float],
    spacing: float,
    toes: dict[str, F64] | None = None,
) -> F64:
    """The traced, resampled outline ``(N, 2)`` of the union of a layer's parts; ``toes``
    (see :func:`build_template`) adds a foot from each ankle it names."""
    import cv2  # here, not at the top: animating a prepared character never loads OpenCV

    h = figure_height(skeleton)
    scale = _RASTER / h
    pad = 0.3 * h
    lo = skeleton.min(axis=0) - pad
    size = np.ceil((skeleton.max(axis=0) + pad - lo) * scale).astype(int) + 1
    img = np.zeros((int(size[1]), int(size[0])), dtype=np.uint8)

    def px(p: F64) -> F64:
        return (p - lo) * scale

    joints = {BONES[b][0] for b in bones} | {BONES[b][1] for b in bones}
    torso = [INDEX[n] for n in _TORSO if n in joints]
    trunk = len(torso) >= 3 and ("spine", "neck") in [BONES[b] for b in bones]
    if trunk:
        # The torso: capsules along the spine chain with the torso radius (the belly's
        # width), and along the shoulder and hip bones with the radius of the limbs they
        # carry (no convex hull: it would fill the armpits).
        for p, c, part in (
            ("neck", "l_shoulder", "upper_arm"),
            ("neck", "r_shoulder", "upper_arm"),
            ("pelvis", "l_hip", "thigh"),
            ("pelvis", "r_hip", "thigh"),
        ):
            _capsule_mask(img, px(skeleton[INDEX[p]]), px(skeleton[INDEX[c]]), radii[part] * scale)
        # The trunk: a band of the torso radius either side of pelvis-spine-neck, cut flat
        # at the neck and the pelvis (round caps there would swallow the neck and crotch).
        chain = px(skeleton[[INDEX[n] for n in ("pelvis", "spine", "neck")]])
        axis = chain[2] - chain[0]
        axis = axis / max(float(np.linalg.norm(axis)), 1e-9)
        side = np.array([-axis[1], axis[0]]) * radii["torso"] * scale
        band = np.vstack([chain + side, (chain - side)[::-1]])
        cv2.fillPoly(img, [np.round(band * 16).astype(np.int32)], 255, cv2.LINE_8, 4)
    for b in bones:
        p, c = BONES[b]
        if trunk and c in _TORSO:
            continue  # drawn with the trunk above
        a, e = px(skeleton[INDEX[p]]), px(skeleton[INDEX[c]])
        r = bone_radius(b, radii) * scale
        if c == "head":
            _capsule_mask(img, a, e, radii["neck"] * scale)
            _capsule_mask(img, e, e, radii["head"] * scale)
        else:
            _capsule_mask(img, a, e, r)
        if c.endswith("wrist") or c.endswith("ankle"):
            part = "hand" if c.endswith("wrist") else "foot"
            d = e - a
            d = d / max(float(np.linalg.norm(d)), 1e-9)
            _capsule_mask(img, e, e + d * radii[part] * scale, radii[part] * scale)
            toe = None if toes is None else toes.get(c)
            if toe is not None and part == "foot":
                r = FOOT_THICKNESS * radii["foot"] * scale
                _capsule_mask(img, e, e + np.asarray(toe, np.float64) * scale, r)
    contours, _ = cv2.findContours(img, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    if not contours:
        raise GeometryError("template layer is empty (the skeleton is degenerate)")
    c = max(contours, key=cv2.contourArea)[:, 0, :].astype(np.float64)
    # Simplify the pixel staircase to a polygon (the caller puts points back along its
    # long edges at the template's spacing, see densify_ring).
    eps = max(0.75, 0.15 * spacing * scale)
    ring = cv2.approxPolyDP(c.astype(np.float32).reshape(-1, 1, 2), eps, True)[:, 0]
    ring = ring.astype(np.float64)
    return ring / scale + lo


def _layer_crossings(sk: F64, layers: list[tuple[str, list[int]]]) -> list[tuple[int, int]]:
    """Pairs of bones (indices into BONES) of one layer that cross at interior points."""
    out = []
    for _, bones in layers:
        b = np.asarray(bones, dtype=np.int64)
        a, c = sk[_PARENT[b]], sk[_CHILD[b]]
        hit = np.triu(_cross_pairs(a, c, a, c), 1)
        out += [(int(b[i]), int(b[j])) for i, j in zip(*np.nonzero(hit), strict=True)]
    return out


def uncross_bones(
    skeleton: F64, layers: list[tuple[str, list[int]]], r_min: float, rounds: int = 8
) -> F64:
    """Joints nudged so that no two bones of one layer cross beside a joint.

    In a side view the near thigh passes over the pelvis, a back forearm over the back
    shoulder, a hand over the crotch: two bones of one layer cross within a limb's width
    of one of their joints. A layer cannot be triangulated with its bones crossing, and no
    mesh maps two uncrossed bones that close together onto crossed ones without folding, so
    the joint nearest the other bone's line is moved across it, ``r_min / 4`` beyond, when
    that is at most ``r_min`` (less than the limb's own half-width: the joint stays on the
    limb in the picture) and the layers cross less after it. Bones crossing far from their
    joints (an arm over the trunk) are left crossed.

    Parameters
    ----------
    skeleton : (16, 2) float array
    layers : list of (str, list of int)
        Layers and their bones (:func:`layer_bones`).
    r_min : float
        The thinnest limb radius in pixels.
    rounds : int

    Returns
    -------
    (16, 2) float array
        ``skeleton`` itself when no bones cross.
    """
    sk = np.asarray(skeleton, dtype=np.float64)
    crossings = _layer_crossings(sk, layers)
    margin = 0.25 * r_min
    for _ in range(rounds):
        if not crossings:
            break
        best = None
        for i, j in crossings:
            for moved, line in ((i, j), (j, i)):
                c = sk[_PARENT[line]]
                u = sk[_CHILD[line]] - c
                n = np.array([-u[1], u[0]]) / max(float(np.linalg.norm(u)), 1e-12)
                for e, f in ((_PARENT[moved], _CHILD[moved]), (_CHILD[moved], _PARENT[moved])):
                    se, sf = float((sk[e] - c) @ n), float((sk[f] - c) @ n)
                    step = abs(se) + margin
                    if step > r_min or (best is not None and step >= best[0]):
                        continue
                    trial = sk.copy()
                    trial[e] = sk[e] + (np.sign(sf) * margin - se) * n
                    after = _layer_crossings(trial, layers)
                    if len(after) < len(crossings):
                        best = (step, trial, after)
        if best is None:
            break
        _, sk, crossings = best
    return sk


def spread_limbs(
    skeleton: F64,
    widths: dict[str, float] | None = None,
    margin: float = 1.0,
    keep: tuple[str, ...] = (),
) -> F64:
    """The skeleton with its limbs apart from the body: the rest pose of the ``front`` template.

    The paper's generic templates have the limbs apart (Fig. 3a: arms abducted, legs
    apart), so a layer's outline runs *between* an arm and the trunk and the
    triangulation never joins them; the ARAP fit T -> D then moves the limbs onto the
    user's joints, where they may overlap the trunk within the one layer. Each arm is
    turned about its shoulder away from the body, its elbow straightened as it goes,
    until its capsules clear the trunk band, the head and the legs by ``margin`` of the
    arm's radius; each leg is turned about its hip until the two legs clear each other. A limb
    already clear is left as it is.

    Parameters
    ----------
    skeleton : (16, 2) float array
        Joints in :data:`charanim.skeleton.JOINTS` order, picture pixels.
    widths : dict of str to float, optional
        Part radii as fractions of the figure height (see :func:`part_radii`).
    margin : float
        Clearance as a fraction of the limb radius.
    keep : tuple of str
        Limbs of :data:`FRONT_LIMBS` left where they are (those with a layer of their own:
        nothing of the body's layer lies between them and the trunk). The legs are turned
        together, so naming either leg keeps both.

    Returns
    -------
    (16, 2) float array
    """
    sk = np.array(skeleton, dtype=np.float64)
    radii = part_radii(sk, widths)
    trunk_a = sk[[INDEX["pelvis"], INDEX["spine"]]]
    trunk_b = sk[[INDEX["spine"], INDEX["neck"]]]
    head = sk[INDEX["head"]]
    # A hand in front of the crotch or a knee raised to the side: the arm clears the
    # legs too (the one layer cannot hold a forearm crossing a thigh).
    legs_a = sk[[INDEX[f"{k}_{n}"] for k in "lr" for n in ("hip", "knee")]]
    legs_b = sk[[INDEX[f"{k}_{n}"] for k in "lr" for n in ("knee", "ankle")]]
    axis = sk[INDEX["neck"]] - sk[INDEX["pelvis"]]
    axis = axis / max(float(np.linalg.norm(axis)), 1e-9)
    steps = np.linspace(0.0, 1.0, 25)

    def rot(v: F64, ang: F64) -> F64:
        c, s = np.cos(ang), np.sin(ang)
        return np.stack([c * v[0] - s * v[1], s * v[0] + c * v[1]], axis=-1)

    def angle(v: F64) -> float:
        return float(np.arctan2(v[1], v[0]))

    def wrap(a: float) -> float:
        return float((a + np.pi) % (2 * np.pi) - np.pi)

    for k in "lr":
        if f"{k}_arm" in keep:
            continue
        sh, el, wr = (INDEX[f"{k}_{n}"] for n in ("shoulder", "elbow", "wrist"))
        up, fore = sk[el] - sk[sh], sk[wr] - sk[el]
        l_up, l_fore = float(np.linalg.norm(up)), float(np.linalg.norm(fore))
        out = sk[sh] - sk[INDEX["neck"]]
        out = out - (out @ axis) * axis  # away from the body, across the trunk's axis
        if np.linalg.norm(out) < 1e-9:
            continue
        # Aim 30 degrees below the shoulder line: far enough out, not above the head.
        down = -axis
        aim = out / np.linalg.norm(out) * np.cos(np.radians(30)) + down * np.sin(np.radians(30))
        a0, a1 = angle(up), angle(aim)
        bend0 = wrap(angle(fore) - a0)
        ang = a0 + steps * wrap(a1 - a0)
        bend = bend0 * (1 - steps)
        elbow = sk[sh] + l_up * rot(np.array([1.0, 0.0]), ang)
        wrist = elbow + l_fore * rot(np.array([1.0, 0.0]), ang + bend)
        r = radii["upper_arm"]
        # The arm away from the shoulder: its outer half of the upper arm and the forearm.
        probe = np.concatenate(
            [sk[sh] + 0.5 * (elbow - sk[sh]), elbow, 0.5 * (elbow + wrist), wrist], axis=0
        ).reshape(4, len(steps), 2)
        d_trunk = segment_distance(probe.reshape(-1, 2), trunk_a, trunk_b).min(axis=1)
        d_head = np.linalg.norm(probe.reshape(-1, 2) - head, axis=1)
        d_legs = segment_distance(probe.reshape(-1, 2), legs_a, legs_b).min(axis=1)
        clear = (
            (d_trunk > radii["torso"] + (1 + margin) * r)
            & (d_head > radii["head"] + (1 + margin) * r)
            & (d_legs > radii["thigh"] + (1 + margin) * r)
        )
        shoulder = np.broadcast_to(sk[sh], elbow.shape)
        crosses = _cross_pairs(shoulder, elbow, legs_a, legs_b).any(axis=1)
        crosses |= _cross_pairs(elbow, wrist, legs_a, legs_b).any(axis=1)
        ok = clear.reshape(4, len(steps)).all(axis=0) & ~crosses
        i = int(np.argmax(ok)) if ok.any() else len(steps) - 1
        sk[el], sk[wr] = elbow[i], wrist[i]
    if "l_leg" in keep or "r_leg" in keep:
        return sk
    # Legs: turn each about its hip, away from the other, until the two clear each other.
    hips = [INDEX["l_hip"], INDEX["r_hip"]]
    r_leg = radii["thigh"]
    legs = {}
    for k in "lr":
        hp, kn, an = (INDEX[f"{k}_{n}"] for n in ("hip", "knee", "ankle"))
        out = sk[hp] - sk[INDEX["pelvis"]]
        sign = 1.0 if (out[0] * axis[1] - out[1] * axis[0]) > 0 else -1.0
        legs[k] = (hp, kn, an, sign)
    for deg in np.arange(0.0, 31.0, 2.0):
        pts = {}
        for k, (hp, kn, an, sign) in legs.items():
            ang = sign * np.radians(deg)
            pts[k] = (
                sk[hp] + rot(sk[kn] - sk[hp], np.array(ang)),
                sk[hp] + rot(sk[an] - sk[hp], np.array(ang)),
            )
        lk, la = pts["l"]
        rk, ra = pts["r"]
        d = segment_distance(np.stack([lk, la, 0.5 * (lk + la)]), np.stack([rk]), np.stack([ra]))
        mid_l = sk[hips[0]] + 0.6 * (lk - sk[hips[0]])
        mid_r = sk[hips[1]] + 0.6 * (rk - sk[hips[1]])
        d2 = np.linalg.norm(mid_l - mid_r)
        if d.min() > (2 + margin) * radii["shin"] and d2 > (2 + margin) * 0.8 * r_leg:
            break
    for k, (_, kn, an, _) in legs.items():
        sk[kn], sk[an] = pts[k]
    return sk
