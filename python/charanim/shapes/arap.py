"""The ARAP steps of paper §6 on the skeleton's handles: the joint vertices and the bone
vertices placed along the bones (:func:`bone_handle_positions`). :func:`fit_template` is the
first step, T -> I -> F -> D onto the user's joints; :func:`start_shape` the last,
T' -> I -> F -> T_o onto the projected start pose, with the bone vertices that the start
pose would flatten a triangle of handles with released first (:func:`held_bone_vertices`)
and a T_o that the deformer would refuse as a rest shape refused here."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike, NDArray

from charanim.deform import Deformer, check_rest_triangles
from charanim.errors import GeometryError, InputError
from charanim.shapes.foldfree import folded, untangle_region
from charanim.skeleton import BONES, INDEX, JOINTS

if TYPE_CHECKING:
    from charanim.shapes.templates import Template

__all__ = [
    "COLLAPSED_HEIGHT",
    "bone_handle_positions",
    "fit_template",
    "held_bone_vertices",
    "start_shape",
]


F64 = NDArray[np.float64]
I64 = NDArray[np.int64]


_PARENT_IDX = np.array([INDEX[p] for p, _ in BONES])
_CHILD_IDX = np.array([INDEX[c] for _, c in BONES])


def bone_handle_positions(joints: F64, bone_vertex_bone: I64, bone_vertex_t: F64) -> F64:
    """Handle positions: the joints, then each bone vertex at its fraction along its bone.

    Parameters
    ----------
    joints : (16, D) float array
        2D joints, or 3D joints (then the points are along the 3D bones).
    bone_vertex_bone : (K,) int array
    bone_vertex_t : (K,) float array

    Returns
    -------
    (16 + K, D) float array
    """
    a = joints[_PARENT_IDX[bone_vertex_bone]]
    b = joints[_CHILD_IDX[bone_vertex_bone]]
    return np.vstack([joints, a + bone_vertex_t[:, None] * (b - a)])


def fit_template(template: Template, joints: F64) -> F64:
    """ARAP-fit a template to 2D joints: T -> I -> F -> D (paper §6, Fig. 4).

    Parameters
    ----------
    template : Template
    joints : (16, 2) float array
        Target joint positions (pixels, JOINTS order).

    Returns
    -------
    (V, 2) float array
        D; its joint vertices are exactly ``joints``, its bone vertices on the bones.
    """
    mesh = template.mesh
    deformer = Deformer(mesh.vertices, mesh.triangles, template.handle_indices)
    q = bone_handle_positions(joints, template.bone_vertex_bone, template.bone_vertex_t)
    return deformer.solve(q)


def start_shape(
    rest_vertices: ArrayLike,
    triangles: ArrayLike,
    joint_vertex: ArrayLike,
    bone_vertex: ArrayLike,
    bone_vertex_bone: ArrayLike,
    bone_vertex_t: ArrayLike,
    P: ArrayLike,
    start_pose: ArrayLike,
) -> F64:
    """The final ARAP step T' -> I -> F -> T_o onto the projected start pose (paper §6).

    Parameters
    ----------
    rest_vertices : (V, 2) float array
        T'.
    triangles : (T, 3) int array
    joint_vertex : (16,) int array
    bone_vertex, bone_vertex_bone : (K,) int arrays
    bone_vertex_t : (K,) float array
    P : (3, 4) float array
        The fitted camera.
    start_pose : (16, 3) float array
        X_o, world units.

    Returns
    -------
    (V, 2) float array
        T_o: joint vertices at P X_i, bone vertices at the projection of the point at
        fraction t along their 3D bone. Where the ARAP solution turns triangles over
        against T' (a limb the start pose foreshortens far more than the picture, squeezed
        between its handles), the free vertices around those triangles are re-placed by
        :func:`charanim.shapes.foldfree.untangle_region`: T_o is the reference of every
        animation frame, and a fold in it would be drawn mirrored in all of them.
    """
    X = np.asarray(start_pose, dtype=np.float64)
    if X.shape != (len(JOINTS), 3):
        raise InputError(f"start_pose must have shape ({len(JOINTS)}, 3), got {X.shape}")
    Pm = np.asarray(P, dtype=np.float64)
    if Pm.shape != (3, 4):
        raise InputError(f"P must have shape (3, 4), got {Pm.shape}")
    bvb = np.asarray(bone_vertex_bone, dtype=np.int64)
    pts = bone_handle_positions(X, bvb, np.asarray(bone_vertex_t, dtype=np.float64))
    h = pts @ Pm[:, :3].T + Pm[:, 3]
    if (h[:, 2] <= 0).any():
        raise InputError("start_pose: a joint is behind the camera")
    q = h[:, :2] / h[:, 2:3]
    handles = np.concatenate([np.asarray(joint_vertex), np.asarray(bone_vertex)]).astype(np.int64)
    start = Deformer(rest_vertices, triangles, handles).solve(q)
    rest, tris = np.asarray(rest_vertices, dtype=np.float64), np.asarray(triangles, np.int64)
    n_folded = int(folded(start, rest, tris).sum())
    if n_folded:
        repaired = untangle_region(start, rest, tris, handles)
        if folded(repaired, rest, tris).sum() < n_folded:
            start = repaired
    return start


#: A triangle whose three corners are handles is shaped by the start pose alone; it counts as
#: collapsed there when its height is below this share of its longest edge (an angle < 0.06 deg).
COLLAPSED_HEIGHT = 1e-3


def held_bone_vertices(
    triangles: ArrayLike,
    joint_vertex: ArrayLike,
    bone_vertex: ArrayLike,
    bone_vertex_bone: ArrayLike,
    bone_vertex_t: ArrayLike,
    P: ArrayLike,
    start_pose: ArrayLike,
) -> NDArray[np.bool_]:
    """Which bone vertices stay handles of T_o: not those that the start pose flattens a
    triangle of handles with.

    A triangle whose three corners are joint or bone vertices has the shape that the
    projected start pose gives those handles, in T_o and in every animation frame. Where
    three of them lie on one straight 3D line, that shape has no area: a clip whose
    ``pelvis`` is the midpoint of its hips (every CMU clip, :mod:`charanim.motion.mapping`)
    puts the pelvis and the bone vertices of both pelvis-hip bones on the hips' line, so a
    triangle that a picture's V-shaped hips gave the mesh (pelvis, one vertex on each hip
    bone) is degenerate in T_o, and the deformer refuses that T_o as a rest shape. Such a
    triangle's bone vertices are released: the last ARAP step places them with the free
    vertices, and the animation does too.

    Parameters
    ----------
    triangles : (T, 3) int array
    joint_vertex : (16,) int array
    bone_vertex, bone_vertex_bone : (K,) int arrays
    bone_vertex_t : (K,) float array
    P : (3, 4) float array
        The fitted camera.
    start_pose : (16, 3) float array
        X_o, world units.

    Returns
    -------
    (K,) bool array
        False for a bone vertex on a triangle of handles whose projected height is below
        :data:`COLLAPSED_HEIGHT` of its longest edge (a triangle of three joints cannot be
        helped here: :func:`fit_shape` then raises).
    """
    tris = np.asarray(triangles, dtype=np.int64)
    jv = np.asarray(joint_vertex, dtype=np.int64)
    bv = np.asarray(bone_vertex, dtype=np.int64)
    handles = np.concatenate([jv, bv])
    n = int(max(tris.max(initial=-1), handles.max(initial=-1))) + 1
    pts = bone_handle_positions(
        np.asarray(start_pose, dtype=np.float64),
        np.asarray(bone_vertex_bone, dtype=np.int64),
        np.asarray(bone_vertex_t, dtype=np.float64),
    )
    Pm = np.asarray(P, dtype=np.float64)
    h = pts @ Pm[:, :3].T + Pm[:, 3]
    q = np.full((n, 2), np.nan)
    with np.errstate(divide="ignore", invalid="ignore"):
        q[handles] = h[:, :2] / h[:, 2:3]
    is_handle = np.zeros(n, dtype=bool)
    is_handle[handles] = True
    held = np.ones(len(bv), dtype=bool)
    all_handles = tris[is_handle[tris].all(axis=1)]
    if len(all_handles) == 0:
        return held
    p = q[all_handles]  # (A, 3, 2)
    e1, e2 = p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]
    cross = np.abs(e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0])
    longest2 = ((p - np.roll(p, -1, axis=1)) ** 2).sum(axis=2).max(axis=1)
    flat = ~(cross > COLLAPSED_HEIGHT * longest2)  # NaN (behind the camera) counts as flat
    held[np.isin(bv, all_handles[flat])] = False
    return held


def _check_start_shape(start: F64, triangles: I64) -> None:
    """Refuse, here in preparing, a T_o that the deformer would refuse as a rest shape."""
    try:
        check_rest_triangles(start, triangles)
    except GeometryError as exc:
        raise GeometryError(
            f"the start pose flattens the fitted mesh: {exc} (joints on one line of the "
            "projected start pose?)"
        ) from None
