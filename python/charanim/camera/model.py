"""The parametrised pinhole camera of paper §5: ``P = K R(α, β, γ) [I | -C]``.

Conventions
-----------
Pixels: x right, y down, origin at the top-left pixel, pixel centres at integers, so the
principal point of a ``width`` x ``height`` picture is ``((width - 1) / 2, (height - 1) / 2)``.

Intrinsics (paper eq. 2): zero skew, unit aspect ratio, principal point at the image centre
and focal length ``δ = f · width / (2 tan(φ / 2))``, with ``φ`` the horizontal field of view
(``π / 8`` by default) and ``f`` the focal factor the fit adjusts::

    K = [[δ, 0, px],
         [0, δ, py],
         [0, 0,  1]]

The camera looks along its own ``+z`` axis with its ``y`` axis pointing down the picture (the
computer-vision convention, so ``δ > 0``).

Extrinsics: the world is right-handed and Y up. The paper starts from "R = Id", an
OpenGL-style camera looking down world ``-Z`` with world ``+Y`` up the picture; in our
convention that camera is ``R0 = diag(1, -1, -1)`` (a rotation by π about x). The full
world-to-camera rotation is ::

    R = R(α, β, γ) · R0,        R(α, β, γ) = Rz(γ) · Rx(α) · Ry(β),

with the usual right-handed elementary rotations (``Rx(t) = [[1,0,0],[0,c,-s],[0,s,c]]``,
``Ry(t) = [[c,0,s],[0,1,0],[-s,0,c]]``, ``Rz(t) = [[c,-s,0],[s,c,0],[0,0,1]]``). Because
conjugating by ``R0`` negates y- and z-rotations, ``R = R0 · Rz(-γ) Rx(α) Ry(-β)``: seen from
the world, the camera is turned by the yaw ``β`` about world ``+Y`` (at ``β = 0`` it looks
along ``-Z``, at ``β = π/2`` along ``-X``), then tilted by ``-α`` about its own x axis
(``α > 0`` looks down) and rolled by ``γ`` about its viewing axis. The angles are singular
(gimbal lock) only when the camera looks straight up or down, ``α = ±π/2``.

A world point ``X`` maps to the camera frame as ``Xc = R (X - C)``; it is in front of the
camera when ``Xc_z > 0``; its pixel is ``(δ Xc_x / Xc_z + px, δ Xc_y / Xc_z + py)``, which is
exactly ``P @ [X, 1]`` dehomogenised with ``P = K R [I | -C]``.

The 7 unknowns of the fit are packed as ``params = (f, α, β, γ, Cx, Cy, Cz)``.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from charanim.errors import InputError

#: The paper's default horizontal field of view φ = π/8, in degrees.
DEFAULT_FOV_DEG = 22.5

#: World-to-camera rotation of the paper's "R = Id" camera in our convention (looks down -Z,
#: +Y up the picture).
R0: NDArray[np.float64] = np.diag([1.0, -1.0, -1.0])

#: Number of camera unknowns (f, α, β, γ, Cx, Cy, Cz).
N_PARAMS = 7

F64 = NDArray[np.float64]


def focal_length(width: float, focal_factor: ArrayLike = 1.0, fov_deg: float = DEFAULT_FOV_DEG):
    """Focal length in pixels, ``δ = f · width / (2 tan(φ / 2))`` (paper eq. 2).

    Parameters
    ----------
    width : float
        Picture width in pixels.
    focal_factor : float or array
        The factor ``f``.
    fov_deg : float
        The horizontal field of view ``φ`` in degrees at ``f = 1``.
    """
    return np.asarray(focal_factor, dtype=np.float64) * base_focal(width, fov_deg)


def base_focal(width: float, fov_deg: float = DEFAULT_FOV_DEG) -> float:
    """Focal length in pixels at ``f = 1``: ``width / (2 tan(φ / 2))``."""
    return float(width) / (2.0 * np.tan(np.radians(fov_deg) / 2.0))


def principal_point(width: float, height: float) -> tuple[float, float]:
    """The image centre ``((width - 1) / 2, (height - 1) / 2)`` in pixels."""
    return (float(width) - 1.0) / 2.0, (float(height) - 1.0) / 2.0


def intrinsics(
    width: float, height: float, focal_factor: float = 1.0, fov_deg: float = DEFAULT_FOV_DEG
) -> F64:
    """The calibration matrix ``K`` of paper eq. 2.

    Returns
    -------
    K : (3, 3) float array
    """
    delta = float(focal_length(width, focal_factor, fov_deg))
    px, py = principal_point(width, height)
    return np.array([[delta, 0.0, px], [0.0, delta, py], [0.0, 0.0, 1.0]])


def effective_fov_deg(focal_factor: float, fov_deg: float = DEFAULT_FOV_DEG) -> float:
    """The horizontal field of view of a camera with focal factor ``f``:
    ``2 atan(tan(φ / 2) / f)``, in degrees."""
    return float(np.degrees(2.0 * np.arctan(np.tan(np.radians(fov_deg) / 2.0) / focal_factor)))


def _elementary(alpha: F64, beta: F64, gamma: F64) -> tuple[F64, F64, F64]:
    """Rx(α), Ry(β), Rz(γ), each (..., 3, 3)."""
    z = np.zeros(np.shape(alpha))
    o = np.ones(np.shape(alpha))
    ca, sa = np.cos(alpha), np.sin(alpha)
    cb, sb = np.cos(beta), np.sin(beta)
    cg, sg = np.cos(gamma), np.sin(gamma)

    def mat(rows):
        return np.stack([np.stack(r, axis=-1) for r in rows], axis=-2)

    rx = mat([[o, z, z], [z, ca, -sa], [z, sa, ca]])
    ry = mat([[cb, z, sb], [z, o, z], [-sb, z, cb]])
    rz = mat([[cg, -sg, z], [sg, cg, z], [z, z, o]])
    return rx, ry, rz


def rotation(alpha: ArrayLike, beta: ArrayLike, gamma: ArrayLike) -> F64:
    """The full world-to-camera rotation ``R = Rz(γ) Rx(α) Ry(β) R0``.

    Parameters
    ----------
    alpha, beta, gamma : float or (...) float arrays
        Euler angles in radians (see the module docstring for their meaning).

    Returns
    -------
    R : (..., 3, 3) float array
        A proper rotation (``det R = +1``).
    """
    a, b, g = np.broadcast_arrays(*(np.asarray(v, dtype=np.float64) for v in (alpha, beta, gamma)))
    ca, sa, cb, sb, cg, sg = np.cos(a), np.sin(a), np.cos(b), np.sin(b), np.cos(g), np.sin(g)
    # N = Rx(α) Ry(β) = [[cb, 0, sb], [sa sb, ca, -sa cb], [-ca sb, sa, ca cb]]; R = Rz(γ) N R0,
    # and R0 = diag(1, -1, -1) negates the last two columns.
    R = np.empty((*a.shape, 3, 3))
    n10, n12 = sa * sb, -sa * cb
    R[..., 0, 0] = cg * cb - sg * n10
    R[..., 0, 1] = sg * ca
    R[..., 0, 2] = -(cg * sb - sg * n12)
    R[..., 1, 0] = sg * cb + cg * n10
    R[..., 1, 1] = -cg * ca
    R[..., 1, 2] = -(sg * sb + cg * n12)
    R[..., 2, 0] = -ca * sb
    R[..., 2, 1] = -sa
    R[..., 2, 2] = -ca * cb
    return R


def _rotation_reference(alpha: ArrayLike, beta: ArrayLike, gamma: ArrayLike) -> F64:
    """``Rz(γ) Rx(α) Ry(β) R0`` as a product of elementary rotations (for the tests)."""
    a, b, g = np.broadcast_arrays(*(np.asarray(v, dtype=np.float64) for v in (alpha, beta, gamma)))
    rx, ry, rz = _elementary(a, b, g)
    return rz @ rx @ ry @ R0


def euler_from_rotation(R: ArrayLike) -> tuple[float, float, float]:
    """Angles ``(α, β, γ)`` with ``rotation(α, β, γ) == R`` (``|α| <= π/2``).

    Parameters
    ----------
    R : (3, 3) float array
        A proper rotation.
    """
    R = np.asarray(R, dtype=np.float64)
    # M = Rz(γ) Rx(α) Ry(β) = R R0^T; its third row is (-cα sβ, sα, cα cβ) and its second
    # column is (-sγ cα, cγ cα, sα).
    M = R @ R0.T
    alpha = float(np.arcsin(np.clip(M[2, 1], -1.0, 1.0)))
    beta = float(np.arctan2(-M[2, 0], M[2, 2]))
    gamma = float(np.arctan2(-M[0, 1], M[1, 1]))
    return alpha, beta, gamma


def projection_matrix(K: ArrayLike, R: ArrayLike, C: ArrayLike) -> F64:
    """``P = K R [I | -C]``.

    Parameters
    ----------
    K, R : (3, 3) float arrays
    C : (3,) float array

    Returns
    -------
    P : (3, 4) float array
    """
    K = np.asarray(K, dtype=np.float64)
    R = np.asarray(R, dtype=np.float64)
    C = np.asarray(C, dtype=np.float64).reshape(3)
    return K @ np.hstack([R, -(R @ C)[:, None]])


def project(P: ArrayLike, X: ArrayLike) -> F64:
    """Project world points with a 3 x 4 camera matrix.

    Parameters
    ----------
    P : (3, 4) float array
    X : (..., 3) float array
        World points.

    Returns
    -------
    x : (..., 2) float array
        Pixel coordinates (x right, y down). Points on the camera plane give inf or NaN.
    """
    P = np.asarray(P, dtype=np.float64)
    X = np.asarray(X, dtype=np.float64)
    if P.shape != (3, 4):
        raise InputError(f"P must have shape (3, 4), got {P.shape}")
    if X.shape[-1:] != (3,):
        raise InputError(f"X must have shape (..., 3), got {X.shape}")
    h = X @ P[:, :3].T + P[:, 3]
    with np.errstate(divide="ignore", invalid="ignore"):
        return h[..., :2] / h[..., 2:3]


def camera_matrices(
    params: ArrayLike, width: float, height: float, fov_deg: float = DEFAULT_FOV_DEG
) -> tuple[F64, F64, F64, F64]:
    """``K``, ``R``, ``C`` and ``P`` of one parameter vector ``(f, α, β, γ, Cx, Cy, Cz)``."""
    p = np.asarray(params, dtype=np.float64).reshape(N_PARAMS)
    K = intrinsics(width, height, p[0], fov_deg)
    R = rotation(p[1], p[2], p[3])
    C = p[4:7].copy()
    return K, R, C, projection_matrix(K, R, C)


def residuals_and_jacobian(
    params: F64,
    X: F64,
    obs: F64,
    delta0: float,
    pp: tuple[float, float],
    jacobian: bool = True,
) -> tuple[F64, F64 | None, F64]:
    """Reprojection residuals of a batch of cameras and their analytic Jacobian.

    Parameters
    ----------
    params : (B, 7) float array
        ``(f, α, β, γ, Cx, Cy, Cz)`` per problem.
    X : (B, J, 3) float array
        World positions of the joints of each problem.
    obs : (J, 2) float array
        Observed pixel positions.
    delta0 : float
        Focal length in pixels at ``f = 1``.
    pp : (float, float)
        Principal point.
    jacobian : bool
        Compute the Jacobian.

    Returns
    -------
    r : (B, 2, J) float array
        Projected minus observed pixel positions (x errors, then y errors).
    Jac : (B, 7, 2, J) float array or None
        ``∂r / ∂params``, parameter-major so that its rows are contiguous.
    depth : (B, J) float array
        Camera-frame depth ``Xc_z`` of each joint (positive in front of the camera).

    Notes
    -----
    With ``Xc = R (X - C) = (a, b, c)`` and ``δ = f δ0``, the residual is
    ``(δ a / c + px - x, δ b / c + py - y)``, so ``∂u / ∂Xc = (δ / c) (1, 0, -a / c)``,
    ``∂v / ∂Xc = (δ / c) (0, 1, -b / c)`` and ``∂Xc / ∂C = -R``. Every Euler angle turns the
    camera frame about some axis ``ω`` (``∂R / ∂θ = [ω]x R``), so ``∂Xc / ∂θ = ω × Xc`` and
    the angle columns depend only on the normalised coordinates ``(a / c, b / c)`` (the
    interaction matrix of visual servoing). The work is done on (B, J) component arrays rather
    than batched 3 x 3 products, which numpy runs far slower for small matrices.
    """
    R = rotation(params[:, 1], params[:, 2], params[:, 3])
    Y = [X[..., k] - params[:, 4 + k, None] for k in range(3)]  # 3 x (B, J)
    a, b, c = (R[:, i, 0, None] * Y[0] + R[:, i, 1, None] * Y[1] + R[:, i, 2, None] * Y[2]
               for i in range(3))  # fmt: skip
    delta = params[:, 0, None] * delta0
    B, J = a.shape
    r = np.empty((B, 2, J))
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        inv_c = 1.0 / c
        xa = a * inv_c
        xb = b * inv_c
        r[:, 0] = delta * xa + (pp[0] - obs[:, 0])
        r[:, 1] = delta * xb + (pp[1] - obs[:, 1])
        if not jacobian:
            return r, None, c
        Jac = np.empty((B, N_PARAMS, 2, J))
        Jac[:, 0, 0] = delta0 * xa
        Jac[:, 0, 1] = delta0 * xb
        # Angles: ∂R/∂θ = [ω]x R, so ∂Xc/∂θ = ω × Xc, with ω the rotation axis of θ in the
        # camera frame: α turns about Rz e_x = (cγ, sγ, 0), β about Rz Rx e_y =
        # (-sγ cα, cγ cα, sα) and γ about e_z. For ω = (wx, wy, wz):
        #   ∂u/∂θ = δ (wy (1 + xa²) - wx xa xb - wz xb),
        #   ∂v/∂θ = δ (wz xa + wy xa xb - wx (1 + xb²)).
        ca, sa = np.cos(params[:, 1, None]), np.sin(params[:, 1, None])
        cg, sg = np.cos(params[:, 3, None]), np.sin(params[:, 3, None])
        dxaxb = delta * xa * xb
        dxa2 = delta + delta * xa * xa
        dxb2 = delta + delta * xb * xb
        Jac[:, 1, 0] = sg * dxa2 - cg * dxaxb
        Jac[:, 1, 1] = sg * dxaxb - cg * dxb2
        wx, wy = -sg * ca, cg * ca
        dxa, dxb = delta * xa, delta * xb
        Jac[:, 2, 0] = wy * dxa2 - wx * dxaxb - sa * dxb
        Jac[:, 2, 1] = sa * dxa + wy * dxaxb - wx * dxb2
        Jac[:, 3, 0] = -dxb
        Jac[:, 3, 1] = dxa
        # Centre: ∂u/∂C_k = (δ / c) (xa R[2, k] - R[0, k]), likewise v with xb and R[1, k],
        # for all three k at once.
        s = (delta * inv_c)[:, None, None, :]
        x2 = np.stack([xa, xb], axis=1)[:, None, :, :]  # (B, 1, 2, J)
        RT = R.transpose(0, 2, 1)  # RT[:, k, i] = R[:, i, k]
        Jac[:, 4:] = s * (x2 * RT[:, :, 2, None, None] - RT[:, :, :2, None])
    return r, Jac, c


__all__ = [
    "DEFAULT_FOV_DEG",
    "N_PARAMS",
    "R0",
    "base_focal",
    "camera_matrices",
    "effective_fov_deg",
    "euler_from_rotation",
    "focal_length",
    "intrinsics",
    "principal_point",
    "project",
    "projection_matrix",
    "residuals_and_jacobian",
    "rotation",
]
