"""The perspectively corrected target triangles ``f'`` of ASAP (paper §7, Fig. 6).

Every bone gets a local frame in every pose; a vertex of the start shape ``T_o`` is lifted
to 3D once (in the start pose ``X_o``), expressed in its bones' frames, carried to the
frame of pose ``X_t`` and projected back with ``P``. The triangles of the projected
vertices are the targets the deformer fits (:meth:`charanim.Deformer.solve_many`).

Conventions (documented choices are marked *choice*, departures from the paper
*deviation*):

* Bone ``b = X_i - X_j`` with ``X_j`` the **parent** and ``X_i`` the **child** joint of
  :data:`charanim.skeleton.BONES`, so ``b`` points parent -> child and the frame's origin
  is the child joint ``X_i``, as the paper writes it.
* Frame (paper §7): ``l_x = (C - X_i) x b``, ``l_y = b``, ``l_z`` perpendicular to both.
  *Choice*: every axis has one length, ``L = s [x̂, ŷ, ẑ]`` with ``x̂, ŷ, ẑ`` orthonormal,
  so ``L`` is a similarity: a bone that comes nearer grows its triangles on screen in both
  directions, a bone that turns towards the camera foreshortens them through the
  projection. The paper's ``l_z = l_x x l_y`` points *away* from the camera; *choice*:
  ``ẑ`` is flipped to point **towards** the camera (``ẑ · (C - X_i) >= 0``), so a positive
  inflation bulges towards the viewer.
* Proportions (*deviation*): the scale ``s`` of a bone's frame in pose ``X_t`` is its
  length in ``X_o`` times the pose's overall size against ``X_o`` (the ratio of the sums
  of all bone lengths), not the bone's own ``|b_t|``. A clip's skeleton is rigid, so a
  bone's length changes only when the clip comes from another skeleton than the start
  pose's (CMU's neck-head bone is 0.77 of FAIR's, its spine-neck 0.62): with ``|b_t|`` the
  drawn head shrank by a quarter and the torso by a third, which is no perspective effect.
  A pose scaled as a whole still scales its targets.
* Unprojection: the ray from ``C`` through the pixel ``v`` of ``T_o`` is cut with the
  plane through ``X_i,o`` spanned by ``l_x, l_y`` of the start pose. *Deviation*: where
  that plane is steep -- the bone points towards the camera in ``X_o`` and the plane
  nearly contains the viewing rays -- small pixel offsets become large depth offsets, which
  later frames turn into large screen offsets. The plane's normal ``ẑ`` is therefore turned
  towards the camera (about ``x̂``) until its angle with the direction to the camera is at
  most :data:`MAX_TILT` (60°); the local coordinates are still taken in ``L_o``, so the
  lifted points simply lie on a plane through the bone that is tilted off it. Bones up to
  60° off the image plane keep the paper's plane. The camera depth is also clamped to
  the bone's depth range widened by one bone length (a ray nearly parallel to the plane,
  or one meeting it behind the camera, takes the bone's mid depth).
* Inflation (§7, Fig. 6a): ``alpha`` is given in picture pixels and converted to world
  units by ``depth / focal`` at the unprojected point. *Clamp at use time*: the shapes'
  ``alpha`` is a round cross-section (``alpha = w``, the limb's half-width, at the bone);
  it is multiplied by :data:`INFLATION_SCALE` (0.5: an ellipse half as deep as it is wide,
  as bodies are) and capped at :data:`INFLATION_CAP` bone lengths. A full round bulge of a
  drawn torso (125 px on ``ad_char1``, more than the bones that carry it) slid its middle
  sideways by ``alpha sin(turn)`` against its flat outline whenever the bone turned, and
  folded 15 % of the inflated targets. *Choice* (``inflate="ray"``, default): the vertex
  comes ``alpha`` nearer the camera along its own viewing ray, so the start pose reproduces
  ``T_o`` exactly with inflation too, and the offset does not grow on steep planes (the
  former "``alpha`` in front of the plane" grew it by ``1 / cos`` of the plane's tilt);
  ``inflate="normal"`` adds ``alpha ẑ`` as the paper writes it (the vertex then projects a
  little off ``v`` by parallax).
* Blending (§7, triangles near a joint): a vertex with several bones is lifted, carried
  and averaged in 3D with ``vertex_bone_weights`` (rows sum to 1); this is done per
  *vertex*, and triangle corners are gathered afterwards, since corners share vertices.
* Feet (*beyond the paper*, ``feet=True``): the 16-joint skeleton ends at the ankle, so
  the shin's frame carried a drawn foot rigidly -- it pitched with every swing of the shin
  and kept the picture's heading while the clip turned. With ``feet``, the vertices of a
  shin's layer at and below the ankle (:func:`foot_weights`, a ramp of :data:`FOOT_RAMP`
  shin lengths above it) ride a *foot frame* instead: the ankle as origin, turned about the
  vertical by the body's change of heading since the start pose
  (:func:`~charanim.animate.clip.heading`, hips and shoulders) and scaled like the pose. The
  foot stays flat in a stride and turns with the clip. Where the clip has toe joints, the
  foot frame is also turned by the clip's foot against the foot the picture shows
  (``foot_turns`` of :meth:`TargetBuilder.lift`, :mod:`charanim.animate.feet`): it pitches
  with the heel and turns out with the toe. The deformer fits every target triangle up to a
  rotation, so the turned targets alone do not turn a drawn foot that no handle holds (they
  only reshape it, and a wedge opens at the ankle): :meth:`TargetBuilder.foot_tips` names a
  vertex at each drawn toe that :class:`~charanim.animate.frames.Animation` makes a handle.
* Degenerate frames: a bone pointing at the camera has ``(C - X_i) x b ≈ 0``; its ``x̂``
  falls back to the camera's y axis (then x axis) crossed with ``b``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from charanim.animate.clip import heading as _heading
from charanim.animate.feet import rotation_matrices
from charanim.animate.guard import GUARD_SCALE, guard_choice, guard_targets
from charanim.errors import InputError
from charanim.skeleton import BONES, INDEX, JOINTS

F64 = NDArray[np.float64]

#: Parent and child joint index of every bone, (B,) each.
BONE_PARENT = np.array([INDEX[p] for p, _ in BONES], dtype=np.int64)
BONE_CHILD = np.array([INDEX[c] for _, c in BONES], dtype=np.int64)

_PARALLEL = 1e-6  # |sin| below which a cross product is taken as degenerate
_MARGIN = 1.0  # depth clamp beyond the bone ends, in bone lengths

#: The foot frame's share ramps from 0 to 1 over this many shin lengths above the ankle
#: (along the shin, start pose; :func:`foot_weights`).
FOOT_RAMP = 0.2

#: Largest angle, in degrees, between an unprojection plane's normal and the direction from
#: the bone to the camera (90 is the paper's plane through ``l_x, l_y``; see the module doc).
MAX_TILT = 60.0
#: Factor on the shapes' inflation ``alpha`` (their round cross-section, ``alpha = w`` at the
#: bone): 0.5 makes it an ellipse half as deep as it is wide.
INFLATION_SCALE = 0.5
#: Largest inflation offset, in bone lengths.
INFLATION_CAP = 0.5

__all__ = [
    "BONE_CHILD",
    "BONE_PARENT",
    "FOOT_RAMP",
    "GUARD_SCALE",
    "INFLATION_CAP",
    "INFLATION_SCALE",
    "MAX_TILT",
    "TargetBuilder",
    "bone_frames",
    "foot_weights",
    "guard_choice",
    "guard_targets",
]


def _tilted_normal(z: F64, to_cam: F64, max_tilt: float) -> F64:
    """The unit normal ``z`` (perpendicular to the bone, towards the camera) turned towards
    ``to_cam`` until the angle between them is at most ``max_tilt`` degrees."""
    d = to_cam / np.linalg.norm(to_cam)
    cos = float(np.clip(z @ d, -1.0, 1.0))
    cap = np.radians(max_tilt)
    if np.arccos(cos) <= cap:
        return z
    u = z - cos * d
    norm = float(np.linalg.norm(u))
    if norm <= _PARALLEL:  # z already along d
        return z
    return np.cos(cap) * d + np.sin(cap) * (u / norm)


def bone_frames(
    poses: ArrayLike, C: ArrayLike, R: ArrayLike, lengths: ArrayLike | None = None
) -> tuple[F64, F64]:
    """Local frames of every bone in every pose (paper §7).

    Parameters
    ----------
    poses : (F, J, 3) float array
        Canonical joints per frame, world units.
    C : (3,) float array
        Camera centre.
    R : (3, 3) float array
        World-to-camera rotation (its rows give the fallback directions).
    lengths : (F, B) float array, optional
        The frames' scale; default the bones' own lengths ``|b|``.

    Returns
    -------
    frames : (F, B, 3, 3) float array
        Columns ``l_x, l_y, l_z``, each of the same length (``|b|`` or ``lengths``):
        ``l_y`` along ``b``, ``l_x`` along ``(C - X_i) x b`` and ``l_z`` towards the camera.
    origins : (F, B, 3) float array
        The child joints ``X_i``.
    """
    X = np.asarray(poses, dtype=np.float64)
    C = np.asarray(C, dtype=np.float64).reshape(3)
    R = np.asarray(R, dtype=np.float64).reshape(3, 3)
    origin = X[:, BONE_CHILD]
    b = origin - X[:, BONE_PARENT]  # (F, B, 3), parent -> child
    length = np.linalg.norm(b, axis=-1, keepdims=True)
    if (length <= 0).any():
        f, k = np.argwhere(length[..., 0] <= 0)[0]
        p, c = BONES[k]
        raise InputError(f"pose {f}: bone {p}-{c} has zero length")
    y = b / length
    to_cam = C - origin
    x = np.cross(to_cam / np.linalg.norm(to_cam, axis=-1, keepdims=True), y)
    # A bone pointing at the camera: any perpendicular will do, the camera's y axis is stable.
    for fallback in (R[1], R[0]):
        bad = np.linalg.norm(x, axis=-1, keepdims=True) <= _PARALLEL
        if not bad.any():
            break
        x = np.where(bad, np.cross(np.broadcast_to(fallback, y.shape), y), x)
    x /= np.linalg.norm(x, axis=-1, keepdims=True)
    z = np.cross(x, y)  # the paper's l_x × l_y, which faces away from the camera ...
    z = np.where((np.einsum("fbk,fbk->fb", z, to_cam) < 0)[..., None], -z, z)  # ... flipped
    if lengths is not None:
        length = np.asarray(lengths, dtype=np.float64).reshape(length.shape)
    frames = np.stack([x, y, z], axis=-1) * length[..., None]
    return frames, origin


def _yaw_matrices(theta: F64) -> F64:
    """``(F, 3, 3)`` turns about +Y by ``theta`` (radians), ``(x, z) -> (c x + s z, -s x +
    c z)``: the turn that increases :func:`~charanim.animate.clip.heading` by ``theta``."""
    c, s = np.cos(theta), np.sin(theta)
    out = np.zeros((len(theta), 3, 3))
    out[:, 0, 0] = out[:, 2, 2] = c
    out[:, 0, 2] = s
    out[:, 2, 0] = -s
    out[:, 1, 1] = 1.0
    return out


def foot_weights(points: ArrayLike, start_pose: ArrayLike, side: str) -> F64:
    """The share of the foot frame in carrying each point of a shin (see the module doc).

    Parameters
    ----------
    points : (N, 3) float array
        Lifted start positions of the shin's vertices.
    start_pose : (J, 3) float array
    side : {"l", "r"}

    Returns
    -------
    (N,) float array
        0 from :data:`FOOT_RAMP` shin lengths above the ankle up, 1 at the ankle's height
        along the shin and below it (smoothstep between).
    """
    X = np.asarray(start_pose, dtype=np.float64)
    knee, ankle = X[INDEX[f"{side}_knee"]], X[INDEX[f"{side}_ankle"]]
    shin = ankle - knee
    length = float(np.linalg.norm(shin))
    beyond = (np.asarray(points, dtype=np.float64) - ankle) @ (shin / length)
    u = np.clip(1.0 + beyond / (FOOT_RAMP * length), 0.0, 1.0)
    return u * u * (3.0 - 2.0 * u)


@dataclass(frozen=True, eq=False)
class _BoneLift:
    bone: int
    vertices: NDArray[np.int64]  # (n,) vertices the bone moves
    weights: F64  # (n,) their weights
    local: F64  # (n, 3) their lifted start position in the bone's start frame
    flat: F64  # (n, 3) the same without inflation


class TargetBuilder:
    """Lift ``T_o`` into the bones' frames once, then carry it to any pose (paper §7).

    Parameters
    ----------
    start_vertices : (V, 2) float array
        ``T_o``, picture pixels.
    start_pose : (J, 3) float array
        ``X_o``, the pose ``T_o`` shows.
    K, R : (3, 3) float arrays
        Camera intrinsics and world-to-camera rotation.
    C : (3,) float array
        Camera centre.
    vertex_bone_weights : (V, B) float array
        Rows sum to 1.
    inflation : (V,) float array, optional
        ``alpha`` in picture pixels (default zero: flat templates).
    inflate : {"ray", "normal"}
        How the inflation offset is applied (see the module docstring).
    max_tilt : float
        Largest angle in degrees between an unprojection plane's normal and the direction
        to the camera; 90 is the paper's plane through the bone.
    inflation_scale : float
        Factor on ``inflation``; 1 is the shapes' round cross-section.
    inflation_cap : float
        Largest inflation offset in bone lengths.
    feet : bool
        Carry the vertices at the ankles by foot frames (the module doc's *feet*); default
        off, the paper's shin frames.
    """

    def __init__(
        self,
        start_vertices: ArrayLike,
        start_pose: ArrayLike,
        K: ArrayLike,
        R: ArrayLike,
        C: ArrayLike,
        vertex_bone_weights: ArrayLike,
        inflation: ArrayLike | None = None,
        *,
        inflate: str = "ray",
        max_tilt: float = MAX_TILT,
        inflation_scale: float = INFLATION_SCALE,
        inflation_cap: float = INFLATION_CAP,
        feet: bool = False,
    ) -> None:
        v2 = np.asarray(start_vertices, dtype=np.float64)
        if v2.ndim != 2 or v2.shape[1] != 2:
            raise InputError(f"start_vertices must have shape (V, 2), got {v2.shape}")
        X_o = np.asarray(start_pose, dtype=np.float64)
        if X_o.shape != (len(JOINTS), 3):
            raise InputError(f"start_pose must have shape ({len(JOINTS)}, 3), got {X_o.shape}")
        W = np.asarray(vertex_bone_weights, dtype=np.float64)
        if W.shape != (len(v2), len(BONES)):
            raise InputError(
                f"vertex_bone_weights must have shape ({len(v2)}, {len(BONES)}), got {W.shape}"
            )
        alpha = np.zeros(len(v2)) if inflation is None else np.asarray(inflation, np.float64)
        if alpha.shape != (len(v2),):
            raise InputError(f"inflation must have shape ({len(v2)},), got {alpha.shape}")
        if inflate not in ("ray", "normal"):
            raise InputError(f"inflate must be 'ray' or 'normal', got {inflate!r}")
        if not 0.0 <= max_tilt <= 90.0:
            raise InputError(f"max_tilt must be an angle in 0..90 degrees, got {max_tilt!r}")
        for name, value in (("inflation_scale", inflation_scale), ("inflation_cap", inflation_cap)):
            if not value >= 0:  # NaN fails too
                raise InputError(f"{name} must be a non-negative number, got {value!r}")
        self.K = np.asarray(K, dtype=np.float64)
        self.R = np.asarray(R, dtype=np.float64)
        self.C = np.asarray(C, dtype=np.float64).reshape(3)
        self.P = self.K @ np.hstack([self.R, -(self.R @ self.C)[:, None]])
        self.n_vertices = len(v2)
        total = W.sum(axis=1)
        if not np.allclose(total, 1.0, atol=1e-6):
            v = int(np.argmax(np.abs(total - 1.0)))
            raise InputError(f"vertex_bone_weights row {v} sums to {total[v]:g}, not 1")

        self._start_lengths = np.linalg.norm(X_o[BONE_CHILD] - X_o[BONE_PARENT], axis=-1)
        frames_o, origin_o = bone_frames(X_o[None], self.C, self.R)
        frames_o, origin_o = frames_o[0], origin_o[0]
        # Viewing rays, scaled to unit camera depth: C + z * ray is at depth z.
        homog = np.concatenate([v2, np.ones((len(v2), 1))], axis=1)
        ray = np.linalg.solve(self.K, homog.T).T @ self.R  # (V, 3) = R^T K^-1 [v, 1]
        focal = float(self.K[0, 0])
        depth_joint = (X_o - self.C) @ self.R[2]  # (J,)

        lifts: list[_BoneLift] = []
        for k in range(len(BONES)):
            verts = np.flatnonzero(W[:, k] > 0)
            if verts.size == 0:
                continue
            L, o = frames_o[k], origin_o[k]
            length = float(np.linalg.norm(L[:, 1]))
            n = _tilted_normal(L[:, 2] / length, self.C - o, max_tilt)
            r = ray[verts]
            # Ray-plane cut: n . (C + z r - o) = 0.
            den = r @ n
            with np.errstate(divide="ignore", invalid="ignore"):
                z = ((o - self.C) @ n) / den
            zp, zc = depth_joint[BONE_PARENT[k]], depth_joint[BONE_CHILD[k]]
            lo, hi = min(zp, zc) - _MARGIN * length, max(zp, zc) + _MARGIN * length
            z = np.where(np.isfinite(z) & (z > 0), z, 0.5 * (zp + zc))
            z = np.clip(z, max(lo, 1e-9 * max(hi, 1.0)), hi)
            flat = self.C + z[:, None] * r
            # Inflation in world units at this depth, clamped to a fraction of the bone.
            a = np.minimum(inflation_scale * alpha[verts] * z / focal, inflation_cap * length)
            if inflate == "normal":
                V = flat + a[:, None] * n
            else:  # along the ray: the vertex comes ``a`` nearer, its pixel stays
                V = flat - np.minimum(a, 0.5 * z)[:, None] * r
            # Local coordinates V_o = L_o^-1 (V - X_i,o); L_o is |b| times a rotation.
            lift = _BoneLift(
                k, verts, W[verts, k], (V - o) @ L / length**2, (flat - o) @ L / length**2
            )
            lifts.append(lift)
        # The lifts side by side, one entry per (bone, vertex) pair, and the sparse (V, E)
        # matrix of their weights that sums each vertex's entries (in bone order, as the
        # weights are): a pose is carried with a few whole-array operations.
        self._entry_bone = np.concatenate(
            [np.full(len(b.vertices), b.bone) for b in lifts] or [np.zeros(0, np.int64)]
        )
        self._entry_local = np.concatenate([b.local for b in lifts] or [np.zeros((0, 3))])
        self._entry_flat = np.concatenate([b.flat for b in lifts] or [np.zeros((0, 3))])
        # Foot frames: per shin entry, its share and its start position from the ankle
        # (inflated and flat), (n, 3) each.
        self._feet: list[tuple[NDArray[np.int64], F64, F64, F64, int, int]] = []
        self._start_heading = float(_heading(X_o[None])[0])
        if feet:
            for s, side in enumerate(("l", "r")):
                k = BONES.index((f"{side}_knee", f"{side}_ankle"))
                entries = np.flatnonzero(self._entry_bone == k)
                L, o = frames_o[k], origin_o[k]
                V = self._entry_local[entries] @ L.T + o
                flat = self._entry_flat[entries] @ L.T + o
                share = foot_weights(V, X_o, side)
                keep = share > 0
                if keep.any():
                    self._feet.append(
                        (entries[keep], share[keep], V[keep] - o, flat[keep] - o, BONE_CHILD[k], s)
                    )
        entry_vertex = np.concatenate([b.vertices for b in lifts] or [np.zeros(0, np.int64)])
        entry_weight = np.concatenate([b.weights for b in lifts] or [np.zeros(0)])
        self._entry_vertex, self._entry_weight = entry_vertex, entry_weight
        # The weighted sum per vertex as a CSR product computes it (each vertex's entries in
        # entry order, added one after the other from zero), without scipy.sparse, whose
        # import was ~0.3 s of CPU of animating a prepared character: the entries sorted by
        # vertex (stably), their weights, and where each vertex's run starts.
        self._sum_order = np.argsort(entry_vertex, kind="stable")
        self._sum_weight = entry_weight[self._sum_order][:, None]
        vertex_sorted = entry_vertex[self._sum_order]
        self._sum_vertices = np.unique(vertex_sorted)
        self._sum_starts = np.searchsorted(vertex_sorted, self._sum_vertices)

    def lift(
        self,
        poses: ArrayLike,
        *,
        flat: bool = False,
        foot_turns: ArrayLike | None = None,
        turned_round: ArrayLike | None = None,
    ) -> F64:
        """3D positions of every vertex carried to each pose, ``V_t = Σ_b w_b (L_t V_o + X_i,t)``.

        Parameters
        ----------
        poses : (F, J, 3) float array
        flat : bool
            Leave the inflation out (the flat template's points).
        foot_turns : (F, 2, 3) float array, optional
            With foot frames (``feet``): per pose and foot (left, right), the clip's
            rotation of the foot against its flat stance in the body's frame, as a rotation
            vector (:func:`charanim.animate.feet.foot_turns`). The drawn foot, taken to
            stand flat in the start pose, is turned by it in the start pose's body frame,
            then about the vertical by the change of heading. Default: no toe, the
            heading's turn alone.
        turned_round : (F,) bool array, optional
            Poses whose heading reads half a turn from the figure's facing (left and right
            exchanged, or the pose mirrored: :attr:`charanim.animate.sides.Sides.
            turned_round`), which the foot frames take back.

        Returns
        -------
        (F, V, 3) float array
            World positions (used for the targets and for the depth order).
        """
        X = np.asarray(poses, dtype=np.float64)
        if X.ndim != 3 or X.shape[1:] != (len(JOINTS), 3):
            raise InputError(f"poses must have shape (F, {len(JOINTS)}, 3), got {X.shape}")
        frames, origins = bone_frames(X, self.C, self.R, self._lengths(X))
        local = self._entry_flat if flat else self._entry_local
        bone = self._entry_bone
        # L_t V_o + X_i,t per entry, (E, F, 3).
        carried = np.einsum("feij,ej->efi", frames[:, bone], local)
        carried += origins[:, bone].transpose(1, 0, 2)
        if self._feet:
            scale = self._lengths(X)[:, 0] / self._start_lengths[0]  # (F,)
            yaw = _heading(X) - self._start_heading  # (F,)
            if turned_round is not None:
                flip = np.asarray(turned_round, dtype=bool)
                if flip.shape != (len(X),):
                    raise InputError(f"turned_round must be ({len(X)},) bool, got {flip.shape}")
                yaw = yaw + np.pi * flip
            if foot_turns is not None:
                turns = np.asarray(foot_turns, dtype=np.float64)
                if turns.shape != (len(X), 2, 3) or not np.isfinite(turns).all():
                    raise InputError(
                        f"foot_turns must be finite ({len(X)}, 2, 3), got {turns.shape}"
                    )
                # Into the body's frame (heading zero) from the start pose's and back.
                h = np.full(1, self._start_heading)
                to_body, from_body = _yaw_matrices(-h)[0], _yaw_matrices(h)[0]
            for entries, share, rel, rel_flat, ankle, side in self._feet:
                turn = _yaw_matrices(yaw)
                if foot_turns is not None:
                    local = rotation_matrices(turns[:, side])
                    turn = turn @ from_body @ local @ to_body
                turn = turn * scale[:, None, None]
                foot = np.einsum("fij,ej->efi", turn, rel_flat if flat else rel) + X[:, ankle]
                w = share[:, None, None]
                carried[entries] = (1.0 - w) * carried[entries] + w * foot
        out = self._vertex_sum(carried.reshape(len(bone), -1))  # (V, F * 3)
        return np.ascontiguousarray(out.reshape(self.n_vertices, len(X), 3).transpose(1, 0, 2))

    @property
    def has_feet(self) -> bool:
        """Whether foot frames carry any vertex (``feet`` and a drawn foot at an ankle)."""
        return bool(self._feet)

    def foot_tips(self, exclude: ArrayLike = ()) -> NDArray[np.int64]:
        """The vertex of each drawn foot farthest from its ankle that the foot frame alone
        carries (its shin's only, with the full foot share), one per foot that has one; to
        be a handle, so that the foot turns as its frame does (the deformer fits each
        target triangle up to a rotation: targets alone cannot turn a foot that no handle
        holds).

        Parameters
        ----------
        exclude : (H,) int array
            Vertices that may not be chosen (the existing handles).

        Returns
        -------
        (n,) int array
            ``n <= 2`` vertex indices (empty without ``feet``).
        """
        skip = np.asarray(exclude, dtype=np.int64)
        tips = []
        for entries, share, rel, _, _, _ in self._feet:
            v = self._entry_vertex[entries]
            ok = (share >= 1.0 - 1e-9) & (self._entry_weight[entries] >= 1.0 - 1e-9)
            ok &= ~np.isin(v, skip)
            if ok.any():
                far = np.linalg.norm(rel, axis=-1)
                tips.append(int(v[ok][np.argmax(far[ok])]))
        return np.asarray(tips, dtype=np.int64)

    def _vertex_sum(self, entries: F64) -> F64:
        """``(E, K)`` per-entry values -> ``(V, K)``: each vertex's weighted sum of its entries
        (zero for a vertex without any)."""
        out = np.zeros((self.n_vertices, entries.shape[1]))
        if len(self._sum_vertices):
            weighted = entries[self._sum_order] * self._sum_weight
            out[self._sum_vertices] = np.add.reduceat(weighted, self._sum_starts, axis=0)
        return out

    def _lengths(self, X: F64) -> F64:
        """``(F, B)`` frame scales: the start pose's bone lengths times the pose's overall
        scale against it (the module docstring's *proportions* choice)."""
        b = np.linalg.norm(X[:, BONE_CHILD] - X[:, BONE_PARENT], axis=-1)
        scale = b.sum(axis=1, keepdims=True) / self._start_lengths.sum()
        return self._start_lengths[None] * scale

    def project(self, points: ArrayLike) -> F64:
        """``(..., 3)`` world points to ``(..., 2)`` pixels with ``P``."""
        X = np.asarray(points, dtype=np.float64)
        h = X @ self.P[:, :3].T + self.P[:, 3]
        return h[..., :2] / h[..., 2:3]

    def depth(self, points: ArrayLike) -> F64:
        """Camera-space depth ``(R (X - C))_z`` of ``(..., 3)`` world points."""
        return np.einsum("...j,j->...", np.asarray(points, dtype=np.float64) - self.C, self.R[2])

    def targets(self, poses: ArrayLike, triangles: ArrayLike) -> F64:
        """The target triangles ``f'`` of every pose.

        Parameters
        ----------
        poses : (F, J, 3) float array
        triangles : (T, 3) int array

        Returns
        -------
        (F, T, 3, 2) float array
            Corner positions in picture pixels, ready for ``Deformer.solve_many``.
        """
        return self.project(self.lift(poses))[:, np.asarray(triangles)]
