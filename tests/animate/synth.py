"""Synthetic characters for the animation tests: a figure of textured strips, one per bone,
built on the projection of a real clip's frame (so T' = T_o and X_o is exact), and a
single-limb "character" for the foreshortening experiments of paper Fig. 5.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from charanim.camera.model import intrinsics, project, rotation
from charanim.character import Character
from charanim.data import motion_path
from charanim.motion import Motion, load_motion
from charanim.skeleton import BONES, INDEX, JOINTS

F64 = NDArray[np.float64]

#: Layers of the layered figure: the character's left arm in front, then the body, then
#: the right arm behind (a side-ish view's layers, paper Fig. 3c).
FRONT_ARM = {("l_shoulder", "l_elbow"), ("l_elbow", "l_wrist")}
BACK_ARM = {("r_shoulder", "r_elbow"), ("r_elbow", "r_wrist")}
HALF_WIDTH = {"spine": 14.0, "neck": 10.0, "head": 9.0}

_MOTIONS: dict[str, Motion] = {}


def clip(name: str) -> Motion:
    """A bundled clip, loaded once per test session."""
    if name not in _MOTIONS:
        _MOTIONS[name] = load_motion(motion_path(name))
    return _MOTIONS[name]


def look_at_camera(
    target: F64, height: float, width: int, px_height: int, *, yaw: float = 0.0, fill: float = 0.7
) -> tuple[F64, F64, F64]:
    """``K, R, C`` of an untilted, unrolled camera with yaw ``yaw`` that sees a figure of
    ``height`` world units around ``target`` as ``fill`` of the picture's height."""
    K = intrinsics(width, px_height)
    R = rotation(0.0, yaw, 0.0)
    distance = K[0, 0] * height / (fill * px_height)
    C = np.asarray(target, dtype=np.float64) - distance * R[2]
    return K, R, C


def _orient(vertices: F64, triangles: NDArray[np.int64]) -> NDArray[np.int64]:
    p = vertices[triangles]
    e1, e2 = p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]
    area = e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]
    out = triangles.copy()
    out[area < 0] = out[area < 0][:, [0, 2, 1]]
    return out


def strip_figure(
    motion: Motion,
    frame: int = 0,
    *,
    size: tuple[int, int] = (240, 320),
    yaw: float | None = None,
    layered: bool = True,
    inflate: bool = True,
    segments: int = 4,
    limb_half_width: float = 6.0,
) -> Character:
    """A character made of one textured strip per bone around the projected frame
    ``frame`` of ``motion``; joint vertices are shared between the strips meeting there.

    The camera is untilted and unrolled; ``yaw=None`` turns it to face the figure.
    Each strip has ``segments`` sections along the bone and 5 vertices across; its centre
    vertex at ``t = 0.5`` is a bone handle. Vertices belong to their bone (weight 1), joint
    vertices equally to every bone that meets there. Inflation is the elliptic profile
    ``half_width * sqrt(1 - s^2)`` across the strip (zero on the outline).
    """
    width, height = size
    X_o = np.asarray(motion.positions[frame], dtype=np.float64)
    if yaw is None:  # face the figure: forward = (l_hip - r_hip) x up
        forward = np.cross(X_o[INDEX["l_hip"]] - X_o[INDEX["r_hip"]], [0.0, 1.0, 0.0])
        yaw = float(np.arctan2(forward[0], forward[2]))
    K, R, C = look_at_camera(X_o[INDEX["pelvis"]], motion.height(), width, height, yaw=yaw)
    P = K @ R @ np.hstack([np.eye(3), -C[:, None]])
    x = project(P, X_o)

    verts: list[F64] = [x]  # the 16 joint vertices first
    owner: list[F64] = [np.full(len(JOINTS), -1.0)]
    alpha: list[F64] = [np.zeros(len(JOINTS))]
    tris: list[NDArray[np.int64]] = []
    tri_layer: list[NDArray[np.int64]] = []
    bone_vertex, bone_vertex_bone = [], []
    n = len(JOINTS)
    across = np.array([-1.0, -0.5, 0.0, 0.5, 1.0])
    for k, (parent, child) in enumerate(BONES):
        a, b = x[INDEX[parent]], x[INDEX[child]]
        d = b - a
        normal = np.array([-d[1], d[0]]) / np.linalg.norm(d)
        hw = HALF_WIDTH.get(child, limb_half_width)
        t = np.linspace(0.0, 1.0, segments + 1)
        grid = a + t[:, None, None] * d + (across * hw)[None, :, None] * normal
        index = np.arange(grid.shape[0] * grid.shape[1]).reshape(grid.shape[:2]) + n
        # The centre vertices at the ends are the joints themselves.
        keep = np.ones(grid.shape[:2], bool)
        keep[0, 2] = keep[-1, 2] = False
        index[keep] = np.arange(keep.sum()) + n
        index[0, 2], index[-1, 2] = INDEX[parent], INDEX[child]
        verts.append(grid[keep])
        owner.append(np.full(keep.sum(), float(k)))
        prof = np.broadcast_to(hw * np.sqrt(1.0 - across**2), grid.shape[:2])
        alpha.append(prof[keep] if inflate else np.zeros(keep.sum()))
        q = index[:-1, :-1], index[:-1, 1:], index[1:, 1:], index[1:, :-1]
        quads = np.stack([np.stack([q[0], q[1], q[2]], -1), np.stack([q[0], q[2], q[3]], -1)])
        tris.append(quads.reshape(-1, 3))
        if not layered:
            layer = 0
        else:
            layer = 0 if (parent, child) in FRONT_ARM else 2 if (parent, child) in BACK_ARM else 1
        tri_layer.append(np.full(len(tris[-1]), layer))
        bone_vertex.append(int(index[segments // 2, 2]))
        bone_vertex_bone.append(k)
        n += int(keep.sum())

    V = np.concatenate(verts)
    T = _orient(V, np.concatenate(tris).astype(np.int64))
    owner_all = np.concatenate(owner)
    W = np.zeros((len(V), len(BONES)))
    strip = owner_all >= 0
    W[np.flatnonzero(strip), owner_all[strip].astype(np.int64)] = 1.0
    for j, name in enumerate(JOINTS):
        touching = [k for k, bone in enumerate(BONES) if name in bone]
        W[j, touching] = 1.0 / len(touching)
    n_layers = 3 if layered else 1
    names = ("front_arm", "body", "back_arm") if layered else ("body",)
    textures = tuple(_texture(width, height, k) for k in range(n_layers))
    yy, xx = np.mgrid[0:height, 0:width]
    background = np.stack(
        [xx * 255 // max(width - 1, 1), yy * 255 // max(height - 1, 1), np.full_like(xx, 90)],
        axis=-1,
    ).astype(np.uint8)
    background = np.concatenate([background, np.full((height, width, 1), 255, np.uint8)], -1)
    return Character(
        width=width,
        height=height,
        K=K,
        R=R,
        C=C,
        start_pose=X_o,
        motion_name=motion.name,
        start_frame=frame,
        template="front",
        rest_vertices=V.copy(),
        start_vertices=V,
        triangles=T,
        triangle_layer=np.concatenate(tri_layer).astype(np.int64),
        layer_names=names,
        joint_vertex=np.arange(len(JOINTS), dtype=np.int64),
        bone_vertex=np.array(bone_vertex, dtype=np.int64),
        bone_vertex_bone=np.array(bone_vertex_bone, dtype=np.int64),
        bone_vertex_t=_bone_parameter(X_o, R, C, (segments // 2) / segments),
        vertex_bone_weights=W,
        inflation=np.concatenate(alpha),
        textures=textures,
        background=background,
    )


def _bone_parameter(X: F64, R: F64, C: F64, tau: float) -> F64:
    """The 3D parameter ``s`` along each bone whose projection lies at the fraction ``tau``
    of the projected bone (perspective: ``tau = s z_c / ((1 - s) z_p + s z_c)``)."""
    z = (X - C) @ R[2]
    zp = z[[INDEX[p] for p, _ in BONES]]
    zc = z[[INDEX[c] for _, c in BONES]]
    return tau * zp / ((1.0 - tau) * zc + tau * zp)


def _texture(width: int, height: int, k: int) -> NDArray[np.uint8]:
    """An opaque checkerboard, one colour per layer."""
    yy, xx = np.mgrid[0:height, 0:width]
    check = ((xx // 6 + yy // 6) % 2).astype(np.uint8)
    colours = np.array([[230, 60, 40], [40, 160, 230], [60, 200, 80]], dtype=np.uint8)
    rgb = colours[k % 3] // 2 + check[..., None] * (colours[k % 3] // 2)
    return np.concatenate([rgb, np.full((height, width, 1), 255, np.uint8)], axis=-1)


def limb_character(
    *,
    length_px: float = 120.0,
    half_width_px: float = 15.0,
    distance: float = 50.0,
    inflate: bool = False,
    segments: int = 12,
    rows: int = 4,
    size: tuple[int, int] = (400, 300),
) -> tuple[Character, F64]:
    """One forearm (``l_elbow -> l_wrist``) as a rectangle grid in the picture plane.

    The camera sits at the origin looking down world ``-Z``; the forearm lies along ``+X``
    at depth ``distance``, centred in the picture. The other 14 joints are placed off to the
    side and their joint vertices are left unreferenced (the deformer returns them at their
    handles). Handles: the two joints and the centre vertices at t = 1/4, 1/2, 3/4.

    Returns the character and the ``(rows + 1, segments + 1)`` grid of vertex indices
    (row 0 and row ``rows`` are the outline, the middle row is the bone).
    """
    width, height = size
    K = intrinsics(width, height)
    R = rotation(0.0, 0.0, 0.0)
    C = np.zeros(3)
    scale = distance / K[0, 0]  # world units per pixel at the limb's depth
    L = length_px * scale
    X_o = np.zeros((len(JOINTS), 3))
    X_o[:, 2] = -distance
    X_o[:, 0] = -3 * L  # all off to the side ...
    X_o[:, 1] = np.linspace(-L, L, len(JOINTS))  # ... and apart, so no bone has zero length
    X_o[INDEX["l_elbow"]] = [-L / 2, 0.0, -distance]
    X_o[INDEX["l_wrist"]] = [L / 2, 0.0, -distance]
    P = K @ R @ np.hstack([np.eye(3), -C[:, None]])
    joints2d = project(P, X_o)
    e, w = joints2d[INDEX["l_elbow"]], joints2d[INDEX["l_wrist"]]
    t = np.linspace(0.0, 1.0, segments + 1)
    s = np.linspace(-1.0, 1.0, rows + 1)
    grid = e + t[None, :, None] * (w - e) + (s * half_width_px)[:, None, None] * np.array([0, 1])
    n = len(JOINTS)
    index = np.arange(grid.shape[0] * grid.shape[1]).reshape(grid.shape[:2]) + n
    mid = rows // 2
    keep = np.ones(grid.shape[:2], bool)
    keep[mid, 0] = keep[mid, -1] = False
    index[keep] = np.arange(keep.sum()) + n
    index[mid, 0], index[mid, -1] = INDEX["l_elbow"], INDEX["l_wrist"]
    V = np.concatenate([joints2d, grid[keep]])
    q = index[:-1, :-1], index[:-1, 1:], index[1:, 1:], index[1:, :-1]
    T = np.concatenate([np.stack([q[0], q[1], q[2]], -1), np.stack([q[0], q[2], q[3]], -1)])
    T = _orient(V, T.reshape(-1, 3).astype(np.int64))
    k = next(i for i, bone in enumerate(BONES) if bone == ("l_elbow", "l_wrist"))
    W = np.zeros((len(V), len(BONES)))
    W[:, k] = 1.0
    alpha = np.zeros(len(V))
    if inflate:
        prof = np.broadcast_to(half_width_px * np.sqrt(1 - s**2)[:, None], grid.shape[:2])
        alpha[n:] = prof[keep]
    quarter = [index[mid, segments // 4], index[mid, segments // 2], index[mid, 3 * segments // 4]]
    tex = _texture(width, height, 0)
    char = Character(
        width=width,
        height=height,
        K=K,
        R=R,
        C=C,
        start_pose=X_o,
        motion_name="limb",
        start_frame=0,
        template="front",
        rest_vertices=V.copy(),
        start_vertices=V,
        triangles=T,
        triangle_layer=np.zeros(len(T), dtype=np.int64),
        layer_names=("limb",),
        joint_vertex=np.arange(len(JOINTS), dtype=np.int64),
        bone_vertex=np.array(quarter, dtype=np.int64),
        bone_vertex_bone=np.full(3, k, dtype=np.int64),
        bone_vertex_t=np.array([0.25, 0.5, 0.75]),
        vertex_bone_weights=W,
        inflation=alpha,
        textures=(tex,),
        background=np.zeros((height, width, 4), np.uint8) + 255,
    )
    return char, index
