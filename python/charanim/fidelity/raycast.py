"""Exact ray casting of a :class:`~charanim.fidelity.body.Body` through a pinhole camera.

Every pixel centre gets one ray from the camera centre ``C``; each primitive is intersected
in closed form for all rays at once (a capsule as a cylinder with two spherical caps, an
ellipsoid as the unit sphere in its own scaled frame), and the nearest hit in front of the
camera wins. Python loops only over the ~20 primitives, never over pixels.

The camera is the pipeline's: ``x = K R (X - C)`` dehomogenised, pixel centres at integers
(:mod:`charanim.camera.model`), so a joint projected with :func:`charanim.camera.project`
lands on the pixel whose ray passes through it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from charanim.fidelity.body import Body, Capsule, Ellipsoid

F64 = NDArray[np.float64]


@dataclass(frozen=True)
class Hits:
    """The nearest surface along every ray.

    Attributes
    ----------
    t : (N,) float array
        Distance along the (unit) ray to the hit, ``inf`` where the ray misses.
    part : (N,) int array
        Index of the part hit (into ``Body.parts``), -1 on a miss.
    normal : (N, 3) float array
        Outward unit surface normal at the hit (zero on a miss).
    point : (N, 3) float array
        World position of the hit (``inf`` on a miss).
    """

    t: F64
    part: NDArray[np.int64]
    normal: F64
    point: F64


def pixel_rays(K: ArrayLike, R: ArrayLike, width: int, height: int) -> F64:
    """World-space unit directions of the rays through every pixel centre.

    Parameters
    ----------
    K, R : (3, 3) float arrays
        Intrinsics and world-to-camera rotation.
    width, height : int

    Returns
    -------
    (H * W, 3) float array
        Row-major (pixel ``(x, y)`` is row ``y * W + x``).
    """
    K = np.asarray(K, dtype=np.float64)
    R = np.asarray(R, dtype=np.float64)
    yy, xx = np.mgrid[0:height, 0:width].astype(np.float64)
    pix = np.stack([xx.ravel(), yy.ravel(), np.ones(width * height)], axis=1)
    cam = pix @ np.linalg.inv(K).T
    world = cam @ R  # R^T applied to every row
    return world / np.linalg.norm(world, axis=1, keepdims=True)


def _capsule(o: F64, d: F64, cap: Capsule) -> tuple[F64, F64]:
    """Nearest hit distance (inf on a miss) and the normal, for rays ``o + t d``."""
    ba = cap.b - cap.a
    oa = o - cap.a
    r = cap.radius
    baba = float(ba @ ba)
    bard = d @ ba
    baoa = float(oa @ ba)
    rdoa = d @ oa
    oaoa = float(oa @ oa)
    t = np.full(len(d), np.inf)
    if baba > 1e-24:
        # The infinite cylinder: |(o + t d - a) x ba|^2 = r^2 |ba|^2, in IQ's form.
        qa = baba - bard * bard
        qb = baba * rdoa - baoa * bard
        qc = baba * oaoa - baoa * baoa - r * r * baba
        h = qb * qb - qa * qc
        ok = (h >= 0.0) & (qa > 1e-12 * baba)
        with np.errstate(invalid="ignore", divide="ignore"):
            tc = np.where(ok, (-qb - np.sqrt(np.maximum(h, 0.0))) / np.where(ok, qa, 1.0), np.inf)
        with np.errstate(invalid="ignore"):
            y = baoa + tc * bard
        body = ok & (y > 0.0) & (y < baba) & (tc > 0.0)
        t[body] = tc[body]
    # The two spherical caps (the whole capsule when a == b).
    for centre in (cap.a, cap.b):
        oc = o - centre
        b = d @ oc
        c = float(oc @ oc) - r * r
        h = b * b - c
        ts = np.where(h > 0.0, -b - np.sqrt(np.maximum(h, 0.0)), np.inf)
        ts = np.where(ts > 0.0, ts, np.inf)
        t = np.minimum(t, ts)
    hit = np.isfinite(t)
    n = np.zeros_like(d)
    if hit.any():
        p = o + t[hit, None] * d[hit]
        axis_pt = cap.a
        if baba > 1e-24:
            u = np.clip(((p - cap.a) @ ba) / baba, 0.0, 1.0)
            axis_pt = cap.a + u[:, None] * ba
        n[hit] = (p - axis_pt) / r
    return t, n


def _ellipsoid(o: F64, d: F64, ell: Ellipsoid) -> tuple[F64, F64]:
    """Nearest hit distance (inf on a miss) and the normal, for rays ``o + t d``."""
    A, s = ell.axes, ell.radii
    o2 = ((o - ell.centre) @ A) / s
    d2 = (d @ A) / s
    qa = np.einsum("ij,ij->i", d2, d2)
    qb = d2 @ o2
    qc = float(o2 @ o2) - 1.0
    h = qb * qb - qa * qc
    t = np.where(h > 0.0, (-qb - np.sqrt(np.maximum(h, 0.0))) / qa, np.inf)
    t = np.where(t > 0.0, t, np.inf)
    hit = np.isfinite(t)
    n = np.zeros_like(d)
    if hit.any():
        p2 = o2 + t[hit, None] * d2[hit]
        g = (p2 / s) @ A.T  # the gradient of |A^T (x - c) / s|^2, up to a factor 2
        n[hit] = g / np.linalg.norm(g, axis=1, keepdims=True)
    return t, n


def cast(body: Body, origin: ArrayLike, directions: ArrayLike) -> Hits:
    """Intersect rays from ``origin`` with every part of ``body``; keep the nearest hit.

    Parameters
    ----------
    body : Body
    origin : (3,) float array
        The camera centre, outside the body.
    directions : (N, 3) float array
        Unit ray directions (e.g. :func:`pixel_rays`).

    Returns
    -------
    Hits
    """
    o = np.asarray(origin, dtype=np.float64).reshape(3)
    d = np.asarray(directions, dtype=np.float64)
    best = np.full(len(d), np.inf)
    part = np.full(len(d), -1, dtype=np.int64)
    normal = np.zeros_like(d)
    for k, prim in enumerate(body.parts):
        t, n = _capsule(o, d, prim) if isinstance(prim, Capsule) else _ellipsoid(o, d, prim)
        nearer = t < best
        best = np.where(nearer, t, best)
        part[nearer] = k
        normal[nearer] = n[nearer]
    with np.errstate(invalid="ignore"):
        point = o + best[:, None] * d
    return Hits(t=best, part=part, normal=normal, point=point)


def screen_box(
    body: Body, K: ArrayLike, R: ArrayLike, C: ArrayLike, width: int, height: int
) -> tuple[int, int, int, int]:
    """A pixel box ``(x0, y0, x1, y1)`` (exclusive ends) that holds the body's image.

    Every primitive's bounding sphere is projected with a margin of 1.5x its on-axis image
    radius (the image of a sphere off the axis stretches by ``1 / cos^2`` of its angle,
    1.2 at the corner of a 45° picture) and 2 pixels. Rays outside it cannot hit.
    """
    K = np.asarray(K, dtype=np.float64)
    R = np.asarray(R, dtype=np.float64)
    C = np.asarray(C, dtype=np.float64)
    centres, radii = [], []
    for prim in body.parts:
        if isinstance(prim, Capsule):
            centres += [prim.a, prim.b]
            radii += [prim.radius, prim.radius]
        else:
            centres.append(prim.centre)
            radii.append(float(prim.radii.max()))
    Xc = (np.array(centres) - C) @ R.T
    r = np.array(radii)
    if (Xc[:, 2] - r <= 0.0).any():
        return 0, 0, width, height  # something at or behind the camera plane: cast everything
    uv = Xc[:, :2] / Xc[:, 2:3] * K[0, 0] + K[:2, 2]
    rad = 1.5 * K[0, 0] * r / (Xc[:, 2] - r) + 2.0
    x0 = int(np.clip(np.floor((uv[:, 0] - rad).min()), 0, width))
    x1 = int(np.clip(np.ceil((uv[:, 0] + rad).max()) + 1, 0, width))
    y0 = int(np.clip(np.floor((uv[:, 1] - rad).min()), 0, height))
    y1 = int(np.clip(np.ceil((uv[:, 1] + rad).max()) + 1, 0, height))
    return x0, y0, max(x0, x1), max(y0, y1)


def cast_image(
    body: Body, K: ArrayLike, R: ArrayLike, C: ArrayLike, width: int, height: int
) -> Hits:
    """:func:`cast` for every pixel centre of a ``width x height`` picture, row-major; only
    the rays inside :func:`screen_box` are traced (the others miss)."""
    x0, y0, x1, y1 = screen_box(body, K, R, C, width, height)
    rays = pixel_rays(K, R, width, height).reshape(height, width, 3)[y0:y1, x0:x1]
    inner = cast(body, C, rays.reshape(-1, 3))
    n = width * height
    t = np.full(n, np.inf)
    part = np.full(n, -1, dtype=np.int64)
    normal = np.zeros((n, 3))
    point = np.full((n, 3), np.inf)
    idx = (np.arange(y0, y1)[:, None] * width + np.arange(x0, x1)[None, :]).ravel()
    t[idx], part[idx], normal[idx], point[idx] = inner.t, inner.part, inner.normal, inner.point
    return Hits(t=t, part=part, normal=normal, point=point)


def part_labels(
    body: Body, K: ArrayLike, R: ArrayLike, C: ArrayLike, width: int, height: int
) -> NDArray[np.int8]:
    """(H, W) int8 array: the part every pixel centre's ray hits first, -1 on a miss."""
    return cast_image(body, K, R, C, width, height).part.astype(np.int8).reshape(height, width)


def silhouette(
    body: Body, K: ArrayLike, R: ArrayLike, C: ArrayLike, width: int, height: int
) -> NDArray[np.bool_]:
    """The exact silhouette: pixels whose centre's ray hits the body.

    Returns
    -------
    (H, W) bool array
    """
    return (cast_image(body, K, R, C, width, height).part >= 0).reshape(height, width)


__all__ = ["Hits", "cast", "cast_image", "part_labels", "pixel_rays", "screen_box", "silhouette"]
