"""The character: everything animating needs, made once by ``prepare`` (paper §6).

A :class:`Character` is the hand-off between preparing (slow, once per picture) and
animating (fast, once per motion). Its arrays use these conventions:

* picture pixels, x right, y down, pixel centres at integers (the top-left pixel's
  centre is (0, 0)); the layer textures and the background have the picture's size;
* canonical joints in :data:`charanim.skeleton.JOINTS` order, bones in
  :data:`charanim.skeleton.BONES` order;
* the camera ``P = K R [I | -C]`` maps the clip's Y-up world to picture pixels.

Layers are numbered front to back *in the picture* (layer 0 is the foremost, e.g. the
near arm of a side view); during animation they are re-ordered by the depth of the
3D pose in every frame.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True, eq=False)
class Character:
    """A prepared, re-animatable character.

    Attributes
    ----------
    width, height : int
        Size of the picture in pixels.
    K, R : (3, 3) float arrays
        Intrinsics and world-to-camera rotation of the fitted camera (paper §5).
    C : (3,) float array
        Camera centre in the world.
    start_pose : (J, 3) float array
        The start pose X_o: canonical joints of the best-matching clip frame, world units.
    motion_name : str
        Name of the clip the start pose came from (a reference, not needed to animate).
    start_frame : int
        Index of X_o in that clip.
    template : str
        ``"front"``, ``"half"`` or ``"side"``: the shape template that was fitted.
    rest_vertices : (V, 2) float array
        T': the template aligned to the picture (snapped to the silhouette). These are also
        the texture coordinates, in picture pixels, of every layer.
    start_vertices : (V, 2) float array
        T_o: T' mapped by ARAP onto the projected start pose P X_o; animation deforms this.
    triangles : (T, 3) int64 array
        Counter-clockwise in the (x, y) coordinates given (positive signed area).
    triangle_layer : (T,) int64 array
        Layer of each triangle, 0 = foremost in the picture.
    layer_names : tuple of str
        One name per layer (``"body"``, ``"front_arm"``, ...).
    joint_vertex : (J,) int64 array
        The vertex that sits on each canonical joint (handles of the deformation).
    bone_vertex : (K,) int64 array
        Extra handle vertices placed along bones so limbs stay rigid (paper §6).
    bone_vertex_bone : (K,) int64 array
        Bone index (into BONES) of each extra handle vertex.
    bone_vertex_t : (K,) float array
        Position of each extra handle along its bone, 0 at the parent joint, 1 at the child.
    vertex_bone_weights : (V, B) float array
        Blend weights of each vertex over the B bones; rows sum to 1. Triangles near a
        joint blend the local frames of its bones (paper §7).
    inflation : (V,) float array
        The inflation weight alpha of paper §7: zero on the outline, growing towards the
        bone, in picture pixels.
    textures : tuple of (H, W, 4) uint8 arrays
        One straight-alpha RGBA texture per layer, picture-sized.
    background : (H, W, 4) uint8 array
        The picture with the character removed (image completion), opaque.
    """

    width: int
    height: int
    K: np.ndarray
    R: np.ndarray
    C: np.ndarray
    start_pose: np.ndarray
    motion_name: str
    start_frame: int
    template: str
    rest_vertices: np.ndarray
    start_vertices: np.ndarray
    triangles: np.ndarray
    triangle_layer: np.ndarray
    layer_names: tuple[str, ...]
    joint_vertex: np.ndarray
    bone_vertex: np.ndarray
    bone_vertex_bone: np.ndarray
    bone_vertex_t: np.ndarray
    vertex_bone_weights: np.ndarray
    inflation: np.ndarray
    textures: tuple[np.ndarray, ...]
    background: np.ndarray

    @property
    def P(self) -> np.ndarray:
        """(3, 4) float array: the camera matrix K R [I | -C]."""
        return self.K @ self.R @ np.hstack([np.eye(3), -self.C.reshape(3, 1)])

    @property
    def n_layers(self) -> int:
        """Number of layers."""
        return len(self.layer_names)

    @property
    def handle_indices(self) -> np.ndarray:
        """(H,) int64 array: the joint vertices followed by the bone vertices."""
        return np.concatenate([self.joint_vertex, self.bone_vertex]).astype(np.int64)


__all__ = ["Character"]
