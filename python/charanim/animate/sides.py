"""The side the picture shows, kept where a clip turns the figure away from it (issue 17).

A picture shows a figure from one side: from the front-left at 45°, say, its chest
pointing to the picture's left and its left shoulder on the right of its right one. A clip
that turns the figure on the spot or walks it round brings its chest to point the other way
on the picture, or its other shoulder to that side; the mesh, whose handles are the
projected joints, then has to turn inside out, which no deformation of the picture's shape
can do (the triangles fold, the untangler flattens them, the trunk's outline sticks out on
the wrong side; the drawn foot cannot point the other way). Up to the body's own left-right
asymmetry, two things keep the silhouette and let the drawing keep its side:

* **exchanging left and right** (the joints' labels, :data:`charanim.skeleton.MIRROR`): the
  same points, so the same silhouette, with the other shoulder and hip on each side -- a
  figure that turned past its profile to show its back is drawn by the pose of one showing
  its front at the same angle;
* **mirroring**: the pose reflected in the vertical plane through the camera centre and its
  pelvis, which the picture sees as a reflection of the image (an exact homography
  ``H = K R (I - 2 n nᵀ) Rᵀ K⁻¹``); the drawing is deformed to the reflected pose, which
  points the way the picture's does, and the deformed mesh is reflected back by ``H``, so
  the drawing appears mirrored, pointing the way the clip's figure does.

Per frame, the figure's left-to-right vector ``v`` (hips plus shoulders, as
:func:`~charanim.animate.clip.heading`) is compared on the ground with the camera's view of
the pelvis, against the start pose's: along the view (which shoulder is nearer the camera)
and across it (which one is on the picture's left). Exchanging reverses both, mirroring the
second alone. So the sides are exchanged where the other shoulder has come nearer the
camera than in the picture, and the pose is mirrored where the shoulders' order on the
picture then still differs from the picture's. Both together draw the figure pointing the
other way: a profile that turned round is the picture's profile mirrored. A start within
:data:`LEAST_START_DEG` of facing the camera (or away) has no nearer shoulder to keep, and
one within it of the profile no order across the picture: that test is left out (a front
drawing is only ever mirrored, a profile one mirrored and exchanged together). Each test
has a hysteresis of :data:`HYSTERESIS_DEG`, so a walk swaying across a boundary does not
flicker. Mirroring keeps every drawn limb on its own joints (the reflection is undone on
the picture); exchanging draws each limb on the other side's. The layers' depth order comes
from the pose as drawn: the limb that is now nearer is drawn in front.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Final

import numpy as np
from numpy.typing import ArrayLike, NDArray

from charanim.errors import InputError
from charanim.skeleton import INDEX, JOINTS, MIRROR

__all__ = ["HYSTERESIS_DEG", "LEAST_START_DEG", "Sides", "plan_sides"]

F64 = NDArray[np.float64]

#: A test's boundary must be passed by this much (as the sine of an angle) to switch, and
#: passed back as far to switch back.
HYSTERESIS_DEG: Final[float] = 10.0
#: A start within this angle of a test's boundary leaves that test out.
LEAST_START_DEG: Final[float] = 20.0


def _ground_shares(poses: F64, C: F64) -> tuple[F64, F64]:
    """Per pose, the left-to-right vector's shares across and along the camera's view of
    the pelvis, on the ground (cosine and sine of its angle; 0 where undefined)."""
    v = poses[:, INDEX["l_hip"]] - poses[:, INDEX["r_hip"]]
    v = v + poses[:, INDEX["l_shoulder"]] - poses[:, INDEX["r_shoulder"]]
    d = poses[:, INDEX["pelvis"]] - C[None]
    v, d = v[:, [0, 2]], d[:, [0, 2]]  # (x, z) on the ground (Y up)
    a = np.stack([-d[:, 1], d[:, 0]], axis=1)  # across the view
    n = np.linalg.norm(v, axis=1) * np.linalg.norm(a, axis=1)
    ok = n > 1e-12
    across = np.divide((v * a).sum(axis=1), n, out=np.zeros(len(v)), where=ok)
    along = np.divide((v * d).sum(axis=1), n, out=np.zeros(len(v)), where=ok)
    return across, along


def _switched(share: F64, start: float) -> NDArray[np.bool_]:
    """Per frame, whether ``share`` lies on the other side of 0 than ``start``, with the
    hysteresis (all False for a start within :data:`LEAST_START_DEG` of 0)."""
    out = np.zeros(len(share), dtype=bool)
    if abs(start) < np.sin(np.radians(LEAST_START_DEG)):
        return out
    side = np.sign(start) * share
    margin = np.sin(np.radians(HYSTERESIS_DEG))
    other = False
    for i, s in enumerate(side.tolist()):  # frames, not mesh elements
        if other and s > margin:
            other = False
        elif not other and s < -margin:
            other = True
        out[i] = other
    return out


@dataclass(frozen=True, eq=False)
class Sides:
    """Per frame, how the drawing keeps the picture's side (:func:`plan_sides`).

    Attributes
    ----------
    exchanged : (F,) bool array
        Left and right joints exchanged.
    mirrored : (F,) bool array
        The pose reflected in the vertical plane through ``C`` and the pelvis, the drawing
        reflected back on the picture.
    normals : (F, 3) float array
        That plane's unit normal per frame (horizontal).
    C : (3,) float array
        The camera centre the planes pass through.
    foot_references : (2, 3) float array or None
        The reference feet the clip's foot turns are measured against
        (:func:`~charanim.animate.feet.foot_references`), for :meth:`drawn_foot_turns`.
    """

    exchanged: NDArray[np.bool_]
    mirrored: NDArray[np.bool_]
    normals: F64
    C: F64
    foot_references: F64 | None = None

    @property
    def n_frames(self) -> int:
        """Number of frames."""
        return len(self.exchanged)

    @property
    def any(self) -> bool:
        """Whether any frame is exchanged or mirrored."""
        return bool(self.exchanged.any() or self.mirrored.any())

    @property
    def turned_round(self) -> NDArray[np.bool_]:
        """Frames whose drawn pose reads its heading half a turn from the figure's facing
        (exchanged or mirrored, not both): the foot frames take it back."""
        return self.exchanged ^ self.mirrored

    def part(self, start: int, stop: int | None) -> Sides:
        """The plan of frames ``start:stop``."""
        s = slice(start, stop)
        return Sides(
            self.exchanged[s], self.mirrored[s], self.normals[s], self.C, self.foot_references
        )

    def reflect(self, points: ArrayLike) -> F64:
        """``(F, N, 3)`` world points reflected in each mirrored frame's plane (an
        involution: the same call maps them back)."""
        P = np.array(points, dtype=np.float64)
        m = self.mirrored
        if m.any():
            n = self.normals[m][:, None, :]
            rel = P[m] - self.C
            P[m] = P[m] - 2.0 * (rel * n).sum(axis=-1, keepdims=True) * n
        return P

    def drawn_poses(self, poses: ArrayLike) -> F64:
        """``(F, J, 3)`` poses as the drawing is deformed to: reflected where mirrored,
        left and right exchanged where exchanged."""
        return self.labelled(self.reflect(poses))

    def labelled(self, poses: ArrayLike) -> F64:
        """``(F, J, 3)`` poses with left and right exchanged where exchanged, not
        reflected: where the drawn joints are in the world (their depth order)."""
        X = np.array(poses, dtype=np.float64)
        e = self.exchanged
        X[e] = X[e][:, np.asarray(MIRROR)]
        return X

    def drawn_foot_turns(self, turns: ArrayLike) -> F64:
        """``(F, 2, 3)`` foot turns (:func:`~charanim.animate.feet.foot_turns`: rotation
        vectors in the body's frame, left and right) for :meth:`drawn_poses`.

        Where exchanged, each drawn foot follows the other side's foot; where mirrored, the
        foot as the mirror shows it (the body frame's left-right axis reversed). The turn
        is taken from the drawn foot's *own* reference (:attr:`foot_references`) onto that
        direction (:func:`~charanim.animate.feet.turns_between`): the two feet of the
        picture need not point alike. Without references, the other foot's turn itself
        (``r -> (r_x, -r_y, -r_z)`` where mirrored), which is that where they do.
        """
        T = np.array(turns, dtype=np.float64)
        e, m = self.exchanged, self.mirrored
        if T.shape != (len(e), 2, 3):
            raise InputError(f"turns must be ({len(e)}, 2, 3), got {T.shape}")
        flip = np.array([-1.0, 1.0, 1.0])  # the left-right axis of the body's frame
        if self.foot_references is None:
            T[e] = T[e][:, ::-1]
            T[m] = T[m] * -flip
            return T
        from charanim.animate.feet import rotation_matrices, turns_between

        ref = np.asarray(self.foot_references, dtype=np.float64)
        moved = e | m
        if not moved.any():
            return T
        src = T[moved]
        src_ref = np.repeat(ref[None], len(src), axis=0)
        ex = e[moved]
        src[ex], src_ref[ex] = src[ex][:, ::-1], src_ref[ex][:, ::-1]
        u = np.einsum("fsij,fsj->fsi", rotation_matrices(src), src_ref)
        u[m[moved]] *= flip
        T[moved] = turns_between(u, ref)
        return T

    def image_maps(self, K: ArrayLike, R: ArrayLike) -> F64:
        """``(F, 3, 3)`` homographies of the picture that each frame's reflection induces
        (identity where not mirrored): ``H = K R (I - 2 n nᵀ) Rᵀ K⁻¹``."""
        K_, R_ = np.asarray(K, dtype=np.float64), np.asarray(R, dtype=np.float64)
        n = self.normals
        house = np.eye(3)[None] - 2.0 * n[:, :, None] * n[:, None, :]
        H = K_ @ R_ @ house @ R_.T @ np.linalg.inv(K_)
        H[~self.mirrored] = np.eye(3)
        return H


def map_points(H: F64, points: F64) -> F64:
    """``(F, N, 2)`` picture points through ``(F, 3, 3)`` homographies."""
    p = np.concatenate([points, np.ones((*points.shape[:2], 1))], axis=-1)
    q = np.einsum("fij,fnj->fni", H, p)
    return q[..., :2] / q[..., 2:3]


def plan_sides(poses: ArrayLike, start_pose: ArrayLike, C: ArrayLike) -> Sides:
    """How each pose keeps the side of the figure the start pose shows (module doc).

    Parameters
    ----------
    poses : (F, J, 3) float array
        World positions, Y up, in :data:`~charanim.skeleton.JOINTS` order.
    start_pose : (J, 3) float array
        The picture's pose ``X_o``.
    C : (3,) float array
        The camera centre.

    Returns
    -------
    Sides
    """
    X = np.asarray(poses, dtype=np.float64)
    X0 = np.asarray(start_pose, dtype=np.float64)
    c = np.asarray(C, dtype=np.float64)
    if X.ndim != 3 or X.shape[1:] != (len(JOINTS), 3) or X0.shape != (len(JOINTS), 3):
        raise InputError(
            f"poses must be (F, {len(JOINTS)}, 3) and the start pose ({len(JOINTS)}, 3), "
            f"got {X.shape} and {X0.shape}"
        )
    if c.shape != (3,) or not (np.isfinite(X).all() and np.isfinite(X0).all()):
        raise InputError("poses, start pose and camera centre must be finite (C: (3,))")
    across, along = _ground_shares(X, c)
    across0, along0 = (float(x[0]) for x in _ground_shares(X0[None], c))
    exchanged = _switched(along, along0)  # the other shoulder nearer the camera
    mirrored = exchanged ^ _switched(across, across0)  # the order across the picture
    d = X[:, INDEX["pelvis"]] - c[None]
    normals = np.stack([-d[:, 2], np.zeros(len(d)), d[:, 0]], axis=1)
    length = np.linalg.norm(normals, axis=1, keepdims=True)
    normals = np.divide(
        normals, length, out=np.tile([1.0, 0.0, 0.0], (len(d), 1)), where=length > 0
    )
    return Sides(exchanged, mirrored, normals, c)
