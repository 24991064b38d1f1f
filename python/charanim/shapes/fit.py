"""Fitting a shape template to a picture: T -> D -> T' -> T_o (paper §6).

1. The template T for the view (:func:`charanim.shapes.select.select_template`) is built
   on the start pose projected by the fitted camera, P X_o: it has the picture's view and
   the clip's proportions (:func:`charanim.shapes.templates.build_template`), and the part
   widths and toes measured on the silhouette (:mod:`charanim.shapes.measure`).
2. One ARAP step T -> I -> F -> D fits it to the user's joints, the joint vertices and the
   extra bone vertices being the handles (:func:`fit_template`,
   :mod:`charanim.shapes.arap`); the few triangles it folds are smoothed out
   (:mod:`charanim.shapes.folds`).
3. The outline of D is snapped to the character's silhouette (:mod:`charanim.shapes.snap`)
   and the interior re-solved with the snapped outline vertices as further handles: the
   aligned shape T' (:func:`snap_shape`, :mod:`charanim.shapes.align`).
4. A last ARAP step T' -> I -> F -> T_o maps the picture's pose onto the projected start
   pose P X_o (:func:`start_shape`).

:func:`fit_shape` runs all of it, with the bone weights and inflation of
:mod:`charanim.shapes.weights`, and returns a :class:`FittedShape`, everything a
:class:`charanim.character.Character` needs from this stage. The public names of those
modules are importable from here too.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import cv2
import numpy as np
from numpy.typing import ArrayLike, NDArray

from charanim.errors import GeometryError, InputError, NumericalError
from charanim.shapes.align import _crossing_edges as _crossing_edges
from charanim.shapes.align import outline_fits as outline_fits
from charanim.shapes.align import outline_on_silhouette, snap_shape
from charanim.shapes.arap import COLLAPSED_HEIGHT as COLLAPSED_HEIGHT
from charanim.shapes.arap import (
    _check_start_shape,
    bone_handle_positions,
    fit_template,
    held_bone_vertices,
    start_shape,
)
from charanim.shapes.folds import flipped_triangles, unfold
from charanim.shapes.folds import signed_areas as signed_areas
from charanim.shapes.limbs import LIMB_LAYER_MODES, front_layers
from charanim.shapes.measure import TOE_REACH as TOE_REACH
from charanim.shapes.measure import TOE_SUPPORT as TOE_SUPPORT
from charanim.shapes.measure import measure_widths, supported_toes, toe_offsets
from charanim.shapes.select import select_template
from charanim.shapes.silhouette import (
    clean_silhouette,
    grabcut_silhouette,
    rasterize_triangles,
    see_through,
    silhouette_source,
)
from charanim.shapes.snap import EdgeField
from charanim.shapes.templates import (
    Template,
    build_template,
    figure_height,
    layer_bones,
    part_radii,
    spread_limbs,
    uncross_bones,
)
from charanim.shapes.weights import _outline_distance as _outline_distance
from charanim.shapes.weights import inflation_weights, vertex_bone_weights
from charanim.skeleton import BONES, INDEX, JOINTS

__all__ = [
    "FittedShape",
    "bone_handle_positions",
    "fit_shape",
    "fit_template",
    "flipped_triangles",
    "held_bone_vertices",
    "inflation_weights",
    "measure_widths",
    "outline_on_silhouette",
    "snap_shape",
    "start_shape",
    "vertex_bone_weights",
]

if TYPE_CHECKING:
    from charanim.camera import CameraFit
    from charanim.joints import Joints2D

F64 = NDArray[np.float64]
I64 = NDArray[np.int64]

_PARENT_IDX = np.array([INDEX[p] for p, _ in BONES])
_CHILD_IDX = np.array([INDEX[c] for _, c in BONES])


#: The smallest picture side a shape is fitted in, in pixels (a thinner picture has no room
#: for a figure, nor for GrabCut to sample a background).
MIN_PICTURE_SIDE = 16

#: Fraction of the skeleton (sampled along the bones) that must lie on the silhouette.
MIN_ON_SILHOUETTE = 0.5


@dataclass(frozen=True, eq=False)
class FittedShape:
    """A template fitted to a picture (paper §6): what a Character takes from this stage.

    Attributes
    ----------
    template : str
        ``"front"``, ``"half"`` or ``"side"``.
    foremost : str
        The character's side nearer the camera (``"l"`` or ``"r"``).
    view_angle_deg : float
        Angle between the body's facing direction and the camera, 0 to 180.
    rest_vertices : (V, 2) float array
        T', the aligned shape in picture pixels (also the texture coordinates).
    start_vertices : (V, 2) float array
        T_o, T' mapped by ARAP onto the projected start pose P X_o.
    triangles : (T, 3) int64 array
        Positive signed area in T' (and, in a clean fit, in T_o: see ``start_flipped``).
    triangle_layer : (T,) int64 array
        0 = foremost.
    layer_names : tuple of str
    joint_vertex : (16,) int64 array
        The vertex of each joint of :data:`charanim.skeleton.JOINTS`;
        ``rest_vertices[joint_vertex]`` are the (completed) user joints.
    bone_vertex, bone_vertex_bone : (K,) int64 arrays
        Extra handle vertices along bones and their bone (index into BONES).
    bone_vertex_t : (K,) float array
        Position along the bone, 0 at the parent joint, 1 at the child.
    vertex_bone_weights : (V, 15) float array
        Rows sum to 1; vertices near a joint blend the bones meeting there (paper §7).
    inflation : (V,) float array
        The inflation alpha of §7 in pixels: 0 on a layer's outline, the limb's half-width
        at its bone (a round cross-section).
    outline : tuple of (N_l,) int64 arrays
        Per layer, its outline vertices in order.
    snapped : tuple of (N_l,) bool arrays
        Per layer, the outline vertices of T' on the silhouette's edge (the others kept
        the template's shape: no evidence there).
    stitch : tuple of (int, int, (M,) int64 array)
        ``(limb layer, body layer, shared vertices)`` per stitched limb.
    template_vertices : (V0, 2) float array
        T, the template as built (on the projected start pose, or see ``built_on``).
    fitted_vertices : (V0, 2) float array
        D, the template after the ARAP fit to the joints, before snapping.
    template_triangles, template_triangle_layer : (T0, 3), (T0,) int64 arrays
        The triangles of T and D (T' is triangulated again inside its snapped outline).
    silhouette : (H, W) float32 array
        The silhouette the outline was snapped to.
    silhouette_source : str
        ``"mask"``, ``"alpha"`` or ``"grabcut"``.
    see_through : (H, W) bool array
        Pixels of ``silhouette`` that are background seen through the figure: holes of the
        mask or alpha, filled for the fit (:func:`~charanim.shapes.silhouette.see_through`;
        none for a GrabCut silhouette).
    joints : (16, 2) float array
        The joints used: the user's, missing ones filled from the re-projected start pose,
        and a joint beside which two bones of one layer cross moved off the other bone, by
        at most the thinnest limb's radius
        (:func:`charanim.shapes.templates.uncross_bones`).
    built_on : str
        The skeleton T was built on: ``"start_pose"`` (P X_o), or ``"joints"`` when that
        template crossed its bones or folded triangles in the fit.
    start_flipped : int
        Triangles of T_o with non-positive area (0 in a clean fit; reported, not raised).
    """

    template: str
    foremost: str
    view_angle_deg: float
    rest_vertices: F64
    start_vertices: F64
    triangles: I64
    triangle_layer: I64
    layer_names: tuple[str, ...]
    joint_vertex: I64
    bone_vertex: I64
    bone_vertex_bone: I64
    bone_vertex_t: F64
    vertex_bone_weights: F64
    inflation: F64
    outline: tuple[I64, ...]
    snapped: tuple[NDArray[np.bool_], ...]
    stitch: tuple[tuple[int, int, I64], ...]
    template_vertices: F64
    fitted_vertices: F64
    template_triangles: I64
    template_triangle_layer: I64
    silhouette: NDArray[np.float32]
    silhouette_source: str
    see_through: NDArray[np.bool_]
    joints: F64
    built_on: str
    start_flipped: int

    @property
    def n_layers(self) -> int:
        """Number of layers."""
        return len(self.layer_names)

    @property
    def handle_indices(self) -> I64:
        """(16 + K,) int64 array: joint vertices, then bone vertices."""
        return np.concatenate([self.joint_vertex, self.bone_vertex]).astype(np.int64)


def _bones_mask(joints: F64, shape: tuple[int, int], thickness: int) -> NDArray[np.bool_]:
    img = np.zeros(shape, dtype=np.uint8)
    seg = np.stack([joints[_PARENT_IDX], joints[_CHILD_IDX]], axis=1)  # (15, 2, 2)
    cv2.polylines(img, np.round(seg * 16).astype(np.int32), False, 255, thickness, cv2.LINE_8, 4)
    return img > 0


def _complete_joints(joints: Joints2D, fit: CameraFit) -> F64:
    """(16, 2) user joints, missing ones filled from the re-projected start pose."""
    arr = np.asarray(joints.to_array(JOINTS), dtype=np.float64)
    missing = ~np.isfinite(arr).all(axis=1)
    for i in np.flatnonzero(missing):
        name = JOINTS[i]
        if name not in fit.reprojected:
            raise InputError(f"joint {name!r} is missing and the camera fit has no re-projection")
        arr[i] = fit.reprojected[name]
    return arr


def _check_on_silhouette(joints: F64, sil: NDArray[np.float32], h: float) -> None:
    t = np.linspace(0.0, 1.0, 9)
    a, b = joints[_PARENT_IDX], joints[_CHILD_IDX]
    pts = (a[:, None] + t[None, :, None] * (b - a)[:, None]).reshape(-1, 2)
    hgt, wid = sil.shape
    ij = np.round(pts).astype(np.int64)
    ok = (ij[:, 0] >= 0) & (ij[:, 0] < wid) & (ij[:, 1] >= 0) & (ij[:, 1] < hgt)
    k = max(3, int(2 * round(0.03 * h) + 1))
    grown = cv2.dilate((sil > 0.5).astype(np.uint8), np.ones((k, k), np.uint8)) > 0
    on = np.zeros(len(pts), dtype=bool)
    on[ok] = grown[ij[ok, 1], ij[ok, 0]]
    if on.mean() < MIN_ON_SILHOUETTE:
        raise InputError(
            f"the joints are far from the silhouette: only {100 * on.mean():.0f}% of the "
            f"skeleton lies on it (at least {100 * MIN_ON_SILHOUETTE:.0f}% expected); "
            "check that the joints and the mask belong to this picture"
        )


def _build_and_fit(
    choice, candidates, joints, widths=None, toes=None, layers=None
) -> tuple[Template, F64, str]:
    """The first candidate skeleton whose template fits the joints without folding."""
    best = None
    last_error: Exception | None = None
    if choice.template == "front":
        # The generic front template has its limbs apart (paper Fig. 3a): built on the
        # candidate with the arms and legs spread, the outline runs between arm and trunk
        # and the ARAP fit moves the arms back onto the joints (no web under the arms).
        # A limb with a layer of its own stays: nothing of its layer lies by the trunk.
        keep = tuple(n for n in (layers or ()) if n != "body")
        spread = [
            (f"{label}_spread", spread_limbs(sk, widths, keep=keep)) for label, sk in candidates
        ]
        candidates = spread + list(candidates)
    for label, skeleton in candidates:
        try:
            tmpl = build_template(
                choice.template,
                skeleton,
                foremost=choice.foremost,
                widths=widths,
                toes=toes,
                layers=layers,
            )
            fitted = fit_template(tmpl, joints)
        except (GeometryError, NumericalError) as exc:
            last_error = exc
            continue
        n_bad = flipped_triangles(fitted, tmpl.mesh.triangles, tmpl.mesh.vertices).size
        if n_bad:
            # Closing the armpit of a spread arm can fold a few triangles there; smoothing
            # them out is kept where it folds fewer.
            smooth = unfold(fitted, tmpl.mesh.triangles, tmpl.handle_indices, tmpl.mesh.vertices)
            n_smooth = flipped_triangles(smooth, tmpl.mesh.triangles, tmpl.mesh.vertices).size
            if n_smooth < n_bad:
                fitted, n_bad = smooth, n_smooth
        if n_bad == 0:
            return tmpl, fitted, label
        if best is None or n_bad < best[0]:
            best = (n_bad, tmpl, fitted, label)
    if best is None:
        raise GeometryError(f"no {choice.template!r} template fits these joints: {last_error}")
    return best[1], best[2], best[3]


def fit_shape(
    picture: ArrayLike,
    joints: Joints2D,
    fit: CameraFit,
    start_pose: ArrayLike,
    *,
    mask: ArrayLike | None = None,
    template: str | None = None,
    snake: bool = True,
    passes: int = 3,
    limb_layers: str = "auto",
) -> FittedShape:
    """Fit a shape template to a picture (paper §6): T -> D -> T' -> T_o.

    Parameters
    ----------
    picture : (H, W, 3) or (H, W, 4) uint8 array
    joints : Joints2D
        The user's joints; missing ones are taken from ``fit.reprojected``.
    fit : CameraFit
        The camera fit (``R``, ``C``, ``P``, ``reprojected``).
    start_pose : (16, 3) float array
        X_o, the clip frame ``fit.start_frame``.
    mask : (H, W) array, optional
        The character's silhouette (bool, 0-1 float or 0-255 integers). Without it the
        picture's alpha is used when it is not all opaque, else GrabCut seeded by D.
    template : {"front", "half", "side"}, optional
        Override the template chosen from the camera.
    snake : bool
        Refine the snapping with an active contour.
    passes : int
        Snapping passes (each starts from the previous T').
    limb_layers : {"auto", "none", "all"}
        ``front`` only: which arms and legs get a layer of their own over the body
        (:func:`charanim.shapes.limbs.front_layers`): those that overlap the rest of the
        figure in the picture (``"auto"``), none (the paper's one layer) or all.

    Returns
    -------
    FittedShape

    Raises
    ------
    ImageError
        A mask of the wrong size, or an empty one.
    InputError
        Joints far from the silhouette (less than half the skeleton on it), a picture or
        pose of the wrong shape, a picture under :data:`MIN_PICTURE_SIDE` pixels a side.
    GeometryError
        No template can be built and fitted for these joints, or the fit folds triangles
        that snapping cannot unfold.
    """
    pic = np.asarray(picture)
    if pic.dtype != np.uint8 or pic.ndim != 3 or pic.shape[2] not in (3, 4):
        raise InputError(f"picture must be an (H, W, 3|4) uint8 array, got {pic.dtype} {pic.shape}")
    X = np.asarray(start_pose, dtype=np.float64)
    if X.shape != (len(JOINTS), 3) or not np.isfinite(X).all():
        raise InputError(f"start_pose must be a finite ({len(JOINTS)}, 3) array, got {X.shape}")
    hgt, wid = pic.shape[:2]
    if min(hgt, wid) < MIN_PICTURE_SIDE:
        raise InputError(
            f"the picture is {wid}x{hgt} pixels: too small to fit a character's shape to (at "
            f"least {MIN_PICTURE_SIDE} pixels a side)"
        )
    source, sil = silhouette_source(pic, None if mask is None else np.asarray(mask))
    j2 = _complete_joints(joints, fit)
    h = figure_height(j2)
    if sil is not None:
        _check_on_silhouette(j2, sil, h)
    if limb_layers not in LIMB_LAYER_MODES:
        raise InputError(
            f"limb_layers must be one of {', '.join(LIMB_LAYER_MODES)}, got {limb_layers!r}"
        )
    choice = select_template(fit.R, fit.C, X, template=template)
    widths = None if sil is None else measure_widths(sil, j2)
    radii = part_radii(j2, widths)
    depth = (X - np.asarray(fit.C, dtype=np.float64)) @ np.asarray(fit.R, dtype=np.float64)[2]

    def choose_layers(sil_now, radii_now) -> tuple[str, ...] | None:
        if choice.template != "front":
            return None
        return front_layers(j2, radii_now, silhouette=sil_now, depth=depth, mode=limb_layers)

    layers = choose_layers(sil, radii)
    if sil is not None and layers is not None and len(layers) > 1:
        widths = measure_widths(sil, j2, layers)
        radii = part_radii(j2, widths)
    # Two bones of one layer crossing beside a joint (a side view's near thigh over the
    # pelvis) would fold any mesh fitted to them: that joint moves off the other bone.
    r_min = min(radii["forearm"], radii["upper_arm"], radii["shin"], radii["thigh"])
    j2 = uncross_bones(j2, layer_bones(choice.template, choice.foremost, layers), r_min)
    candidates = [("start_pose", fit.project(X)), ("joints", j2)]
    # From the side or half-profile the feet point forward, away from the shins' line.
    # (Where the silhouette has them: without one yet, after the segmentation.)
    toes = toe_offsets(fit, X) if choice.template != "front" else None
    if toes is not None and sil is not None:
        toes = supported_toes(toes, j2, sil)
    tmpl, fitted, built_on = _build_and_fit(
        choice, candidates, j2, widths, None if sil is None else toes, layers
    )
    mesh = tmpl.mesh
    seeds = _bones_mask(j2, (hgt, wid), max(1, round(0.01 * h)))
    if sil is None:
        inside = rasterize_triangles(fitted, mesh.triangles, (hgt, wid))
        sure = _bones_mask(j2, (hgt, wid), max(1, round(0.02 * h)))
        band = 0.12 * h
        fg = grabcut_silhouette(pic, inside, sure, band=band)
        sil_b = clean_silhouette(fg, seeds)
        if not sil_b.any():
            sil_b = inside
        sil = sil_b.astype(np.float32)
        # Rebuild the template with the proportions of the segmented character.
        toes = None if toes is None else supported_toes(toes, j2, sil)
        widths = measure_widths(sil, j2)
        layers = choose_layers(sil, part_radii(j2, widths))
        if layers is not None and len(layers) > 1:
            widths = measure_widths(sil, j2, layers)
        tmpl, fitted, built_on = _build_and_fit(choice, candidates, j2, widths, toes, layers)
        mesh = tmpl.mesh
        holes = np.zeros((hgt, wid), dtype=bool)
    else:
        cleaned = clean_silhouette(sil, seeds)
        holes = see_through(sil, cleaned, h)
        if cleaned.any():
            sil = np.where(cleaned, np.maximum(sil, 0.51), np.minimum(sil, 0.49)).astype(np.float32)
    field = EdgeField(sil)
    aligned, first_ok = snap_shape(tmpl, fitted, j2, field, snake=snake)
    for _ in range(passes - 1):
        # Snap again from T': the search limits are measured from the new outline, so a
        # part far narrower or wider than the template gets there in steps. When T' kept
        # D's mesh (the arms of a spread front template over the trunk), each pass snaps
        # by ARAP from the previous T', a smaller step than the first one from T.
        again, ok = snap_shape(aligned, aligned.mesh.vertices, j2, field, snake=snake)
        if not ok and first_ok:
            break
        aligned = again
    am = aligned.mesh
    rest = am.vertices
    bones = (aligned.bone_vertex, aligned.bone_vertex_bone, aligned.bone_vertex_t)
    held = held_bone_vertices(am.triangles, aligned.joint_vertex, *bones, fit.P, X)
    bone_vertex, bone_vertex_bone, bone_vertex_t = (a[held] for a in bones)
    start = start_shape(
        rest,
        am.triangles,
        aligned.joint_vertex,
        bone_vertex,
        bone_vertex_bone,
        bone_vertex_t,
        fit.P,
        X,
    )
    _check_start_shape(start, am.triangles)
    lm = am.layer_mask()
    # Bone weights where the parts are apart: on T when T' kept its mesh (the arms of the
    # front template are spread there, while in T' a trunk vertex under an arm is nearest
    # the arm's bone), else on T'.
    same = am.triangles.shape == mesh.triangles.shape and np.array_equal(
        am.triangles, mesh.triangles
    )
    weights = (
        vertex_bone_weights(mesh.vertices, tmpl.skeleton, lm, aligned.layer_bone_ids, 0.04 * h)
        if same
        else vertex_bone_weights(rest, j2, lm, aligned.layer_bone_ids, 0.04 * h)
    )
    infl = inflation_weights(rest, aligned.outline, lm, aligned.handle_indices)
    return FittedShape(
        template=choice.template,
        foremost=choice.foremost,
        view_angle_deg=choice.angle_deg,
        rest_vertices=rest.copy(),
        start_vertices=start,
        triangles=am.triangles.copy(),
        triangle_layer=am.triangle_layer.copy(),
        layer_names=tuple(am.layer_names),
        joint_vertex=aligned.joint_vertex.copy(),
        bone_vertex=bone_vertex,
        bone_vertex_bone=bone_vertex_bone,
        bone_vertex_t=bone_vertex_t,
        vertex_bone_weights=weights,
        inflation=infl,
        outline=aligned.outline,
        snapped=outline_on_silhouette(rest, aligned.outline, field),
        stitch=aligned.stitch,
        template_vertices=mesh.vertices.copy(),
        fitted_vertices=fitted,
        template_triangles=mesh.triangles.copy(),
        template_triangle_layer=mesh.triangle_layer.copy(),
        silhouette=np.ascontiguousarray(sil, dtype=np.float32),
        silhouette_source=source,
        see_through=holes,
        joints=j2,
        built_on=built_on,
        start_flipped=int(flipped_triangles(start, am.triangles).size),
    )
