"""Image completion: fill the part of a picture a character leaves behind (paper §6).

The paper completes "disoccluded texture regions" of every layer, and the background
behind the character, with the interactive image completion of Pavić et al. 2006.
charanim does it automatically with :func:`complete`, which dilates the hole a little (so
the character's antialiased edge and halo go too), fills it with a method chosen by name,
and pastes the result into the untouched picture.

Methods are kept in a registry (:func:`register_completion`), so a better one can be
plugged in without touching the callers. Built in:

``"telea"``
    OpenCV's fast-marching inpainting [Telea 2004]: each hole pixel is a weighted mean of
    the known pixels near the advancing front. About 0.1-0.3 s for a megapixel picture
    whatever the hole; right for thin holes, smooth (blurred) in wide ones.
``"ns"``
    OpenCV's Navier-Stokes inpainting [Bertalmio et al. 2001]; like Telea.
``"fsr_fast"``, ``"fsr_best"``
    ``cv2.xphoto``'s frequency-selective reconstruction [Genser et al. 2018], which
    continues structure and texture into the hole, at full resolution: slow (the fast
    variant takes seconds for 20 000 hole pixels, the best one much longer).
``"shiftmap"``
    ``cv2.xphoto``'s patch-offset completion [He & Sun 2012], exemplar-based; slower still.
``"multiscale"``
    FSR (fast) on a copy scaled down until the hole has at most
    :data:`MULTISCALE_HOLE_PIXELS` pixels, scaled back up (bilinear) into the hole, plus
    the fine texture the copy lost, copied from the known part of the picture at scattered
    offsets (grain, clipped so no edge is pasted), with a full-resolution Telea fill
    feathered in over the rim so that the seam does not show (made in a worker thread while
    FSR runs: both are OpenCV calls that release the GIL). It keeps FSR's continuation
    of structure at a bounded cost (about 1-2 s for a person-sized hole in a megapixel
    photo). Measured against the true pixels of a snow region cut out of the skier photo
    at 1 MP (9 % of the picture): mean error 4.7 levels (Telea 8.1, NS 4.7) and 38 % of the
    true fine-texture amplitude (Telea 24 %, NS 22 %, without the copied texture 8 %);
    unlike Telea and NS it does not draw streaks across wide holes.
``"auto"`` (the default)
    ``"telea"`` when the hole is thin (no hole pixel farther than
    :data:`THIN_HOLE_PX` pixels from the known ones: outlines, halos), ``"multiscale"``
    otherwise.

Everything is vectorised (OpenCV, numpy); no Python loop visits a pixel.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import cv2
import numpy as np
import scipy.ndimage as ndi
from numpy.typing import NDArray

from charanim.errors import InputError, NumericalError
from charanim.matting import _check_image, _check_mask, _start

__all__ = [
    "DEFAULT_DILATE_PX",
    "MULTISCALE_HOLE_PIXELS",
    "THIN_HOLE_PX",
    "CompletionMethod",
    "complete",
    "completion_methods",
    "register_completion",
]

#: A completion method: ``fn(rgb, hole) -> rgb``. It gets an (H, W, 3) uint8 C-contiguous
#: picture and an (H, W) bool hole that is neither empty nor the whole picture, and returns
#: an (H, W, 3) uint8 picture with the hole filled; pixels outside the hole are ignored
#: (:func:`complete` keeps the input's there).
CompletionMethod = Callable[[NDArray[np.uint8], NDArray[np.bool_]], NDArray[np.uint8]]

#: Pixels by which :func:`complete` grows the hole by default (the antialiased edge and the
#: halo of a segmentation are 1-3 pixels wide).
DEFAULT_DILATE_PX = 3

#: ``"auto"`` uses Telea when no hole pixel is farther than this from the known pixels.
THIN_HOLE_PX = 6.0

#: ``"multiscale"`` scales the picture down until the hole has at most this many pixels.
MULTISCALE_HOLE_PIXELS = 12_000

_TELEA_RADIUS = 3.0

_METHODS: dict[str, CompletionMethod] = {}


def register_completion(name: str, fn: CompletionMethod, *, replace: bool = False) -> None:
    """Make ``fn`` available to :func:`complete` as ``method=name``.

    Parameters
    ----------
    name : str
        The method's name; ``"auto"`` is reserved.
    fn : callable
        ``fn(rgb (H, W, 3) uint8, hole (H, W) bool) -> (H, W, 3) uint8`` (see
        :data:`CompletionMethod`).
    replace : bool
        Allow replacing a method already registered under ``name``.

    Raises
    ------
    InputError
        ``name`` is not a non-empty string, is ``"auto"``, or is taken and ``replace`` is
        false; ``fn`` is not callable.
    """
    if not isinstance(name, str) or not name:
        raise InputError(f"a completion method needs a non-empty name, got {name!r}")
    if name == "auto":
        raise InputError("the completion method name 'auto' is reserved")
    if not callable(fn):
        raise InputError(f"completion method {name!r} must be callable, got {type(fn).__name__}")
    if name in _METHODS and not replace:
        raise InputError(f"completion method {name!r} is already registered (pass replace=True)")
    _METHODS[name] = fn


def completion_methods() -> tuple[str, ...]:
    """Names :func:`complete` accepts as ``method``, ``"auto"`` first."""
    return ("auto", *sorted(_METHODS))


def _hole_u8(hole: NDArray[np.bool_]) -> NDArray[np.uint8]:
    return hole.astype(np.uint8) * np.uint8(255)


def _telea(rgb: NDArray[np.uint8], hole: NDArray[np.bool_]) -> NDArray[np.uint8]:
    return np.asarray(cv2.inpaint(rgb, _hole_u8(hole), _TELEA_RADIUS, cv2.INPAINT_TELEA), np.uint8)


def _navier_stokes(rgb: NDArray[np.uint8], hole: NDArray[np.bool_]) -> NDArray[np.uint8]:
    return np.asarray(cv2.inpaint(rgb, _hole_u8(hole), _TELEA_RADIUS, cv2.INPAINT_NS), np.uint8)


def _xphoto(flag: int, lab: bool = False) -> CompletionMethod:
    def run(rgb: NDArray[np.uint8], hole: NDArray[np.bool_]) -> NDArray[np.uint8]:
        src = cv2.cvtColor(rgb, cv2.COLOR_RGB2Lab) if lab else rgb
        dst = np.zeros_like(src)
        # xphoto's mask is the other way round: non-zero marks the *valid* pixels.
        cv2.xphoto.inpaint(src, _hole_u8(~hole), dst, flag)
        return np.asarray(cv2.cvtColor(dst, cv2.COLOR_Lab2RGB) if lab else dst, np.uint8)

    return run


def _inner_distance(hole: NDArray[np.bool_]) -> NDArray[np.float32]:
    """Distance of each hole pixel to the nearest known pixel (0 outside the hole)."""
    dist = cv2.distanceTransform(hole.astype(np.uint8), cv2.DIST_L2, cv2.DIST_MASK_PRECISE)
    return np.asarray(dist, np.float32)


def _multiscale(rgb: NDArray[np.uint8], hole: NDArray[np.bool_]) -> NDArray[np.uint8]:
    h, w = hole.shape
    n_hole = int(hole.sum())
    scale = min(1.0, float(np.sqrt(MULTISCALE_HOLE_PIXELS / n_hole)))
    fsr = _METHODS.get("fsr_fast", _xphoto(cv2.xphoto.INPAINT_FSR_FAST))
    if scale >= 1.0:
        rim = _start(_telea, rgb, hole)
        return _near_border_from(fsr(rgb, hole), rim.result(), hole, 2.0)
    lw, lh = max(1, round(w * scale)), max(1, round(h * scale))
    small = np.asarray(cv2.resize(rgb, (lw, lh), interpolation=cv2.INTER_AREA), np.uint8)
    # A small pixel is a hole pixel if any picture pixel under it is: no colour of the
    # removed object may leak into the known part of the scaled copy. One more pixel of
    # margin covers the bilinear taps of the way back up.
    small_hole = cv2.resize(hole.astype(np.float32), (lw, lh), interpolation=cv2.INTER_AREA) > 0
    small_hole = cv2.dilate(small_hole.astype(np.uint8), np.ones((3, 3), np.uint8)) > 0
    if small_hole.all():
        return _telea(rgb, hole)
    # A full-resolution Telea fill is feathered in over the rim, where the scaled copy is
    # coarser than the picture beside it; it is made meanwhile, in a worker thread.
    telea = _start(_telea, rgb, hole)
    filled_small = fsr(small, small_hole)
    up = cv2.resize(filled_small, (w, h), interpolation=cv2.INTER_LINEAR).astype(np.float32)
    detail = _detail(rgb, hole, scale)
    rim = telea.result().astype(np.float32)
    ramp = max(2.0, 2.0 / scale)
    wt = np.clip(1.0 - _inner_distance(hole) / ramp, 0.0, 1.0)
    # FSR leaves a band of wrong colour (green on ad_char1, where a hand touches the right
    # edge) where a hole meets the picture's border: Telea's fill takes over there too.
    wt = np.maximum(wt, _border_weight(hole.shape, 2.0 / scale, ramp))[..., None]
    fill = wt * rim + (1.0 - wt) * (up + detail)
    return np.clip(np.rint(fill), 0, 255).astype(np.uint8)


def _border_weight(shape: tuple[int, int], margin: float, ramp: float) -> NDArray[np.float32]:
    """1 within ``margin`` pixels of the picture's border, falling to 0 over ``ramp``."""
    h, w = shape
    y, x = np.ogrid[:h, :w]
    d = np.minimum(np.minimum(x, w - 1 - x), np.minimum(y, h - 1 - y)).astype(np.float32)
    return np.clip(1.0 - (d - margin) / ramp, 0.0, 1.0)


def _near_border_from(
    fill: NDArray[np.uint8], other: NDArray[np.uint8], hole: NDArray[np.bool_], margin: float
) -> NDArray[np.uint8]:
    """``fill`` with ``other`` blended in near the picture's border (see _multiscale)."""
    wt = _border_weight(hole.shape, margin, 2.0)[..., None]
    out = wt * other.astype(np.float32) + (1.0 - wt) * fill.astype(np.float32)
    return np.clip(np.rint(out), 0, 255).astype(np.uint8)


# Offsets tried, in order, by _detail: fixed so that completion is deterministic.
_DETAIL_OFFSETS = np.random.default_rng(20070101).uniform(-1.0, 1.0, (48, 2))


def _detail(rgb: NDArray[np.uint8], hole: NDArray[np.bool_], scale: float) -> np.ndarray:
    """The fine texture the scaled copy lost, copied into the hole from the known part.

    The detail band is the picture minus its blur at the scale of the copy. Each hole
    pixel takes it from the first of a fixed list of offsets that lands on a known pixel
    far enough from the hole that the blur saw none of the removed colours, the offsets
    scattered over the picture; strong detail (edges rather than grain) is clipped to
    twice the typical amplitude so that no ghost of a structure is pasted. A texture
    synthesis in the spirit of shift-map completion [He & Sun 2012], one offset per pixel
    picked in a vectorised pass instead of by optimisation.
    """
    h, w = hole.shape
    sigma = 0.6 / scale
    f = rgb.astype(np.float32)
    band = f - cv2.GaussianBlur(f, (0, 0), sigmaX=sigma, sigmaY=sigma)
    reach = int(np.ceil(3 * sigma)) + 2
    source = ~(cv2.dilate(hole.astype(np.uint8), np.ones((2 * reach + 1,) * 2, np.uint8)) > 0)
    if not source.any():
        return np.zeros_like(f)
    amp = float(np.median(np.abs(band[source]))) * 2.0 + 1e-3
    band = np.clip(band, -amp, amp)
    ys, xs = np.nonzero(hole)
    detail = np.zeros_like(f)
    # The pixels still without a source, fewer with every offset.
    for dy, dx in _DETAIL_OFFSETS * np.array([h, w]):
        sy, sx = ys + round(dy), xs + round(dx)
        ok = (sy >= 0) & (sy < h) & (sx >= 0) & (sx < w)
        ok[ok] &= source[sy[ok], sx[ok]]
        detail[ys[ok], xs[ok]] = band[sy[ok], sx[ok]]
        ys, xs = ys[~ok], xs[~ok]
        if not len(ys):
            break
    return detail


register_completion("telea", _telea)
register_completion("ns", _navier_stokes)
register_completion("fsr_fast", _xphoto(cv2.xphoto.INPAINT_FSR_FAST))
register_completion("fsr_best", _xphoto(cv2.xphoto.INPAINT_FSR_BEST))
register_completion("shiftmap", _xphoto(cv2.xphoto.INPAINT_SHIFTMAP, lab=True))
register_completion("multiscale", _multiscale)


def _choose(hole: NDArray[np.bool_]) -> str:
    return "telea" if float(_inner_distance(hole).max()) <= THIN_HOLE_PX else "multiscale"


def complete(
    image: Any, hole: Any, *, method: str = "auto", dilate_px: int = DEFAULT_DILATE_PX
) -> NDArray[np.uint8]:
    """Fill a hole in a picture from the rest of it (image completion, paper §6).

    Parameters
    ----------
    image : (H, W, 3) or (H, W, 4) uint8 array
        The picture. An alpha channel is completed with the nearest known alpha,
        whatever ``method``.
    hole : (H, W) bool or float array
        The pixels to replace (a float mask is thresholded at 0.5). It may touch the
        picture's border and cover most of it.
    method : str
        A name from :func:`completion_methods`; see the module docs for what each does.
    dilate_px : int
        Grow the hole by this many pixels (a disc) first, so that the removed object's
        antialiased edge and halo are replaced too; 0 keeps the hole as given.

    Returns
    -------
    completed : (H, W, 3) or (H, W, 4) uint8 array
        Like ``image``; equal to it outside the dilated hole.

    Raises
    ------
    ImageError
        ``image`` is not an (H, W, 3|4) uint8 array.
    InputError
        ``hole`` has the wrong shape or values, or (dilated) covers the whole picture;
        ``method`` is unknown; ``dilate_px`` is not a non-negative int.
    NumericalError
        A method returned something other than an (H, W, 3) uint8 picture.
    """
    img = _check_image("image", image)
    hole_f = _check_mask("hole", hole, img.shape[:2])
    if isinstance(dilate_px, bool) or not isinstance(dilate_px, int | np.integer) or dilate_px < 0:
        raise InputError(f"dilate_px must be a non-negative int, got {dilate_px!r}")
    if method != "auto" and method not in _METHODS:
        raise InputError(
            f"unknown completion method {method!r}; known: {', '.join(completion_methods())}"
        )
    mask = hole_f > 0.5
    if dilate_px > 0 and mask.any():
        k = 2 * int(dilate_px) + 1
        disc = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (k, k))
        mask = cv2.dilate(mask.astype(np.uint8), disc) > 0
    out = img.copy()
    if not mask.any():
        return out
    if mask.all():
        raise InputError("hole covers the whole picture: there is nothing to complete it from")
    name = _choose(mask) if method == "auto" else method
    rgb = np.ascontiguousarray(img[..., :3])
    filled = np.asarray(_METHODS[name](rgb, mask))
    if filled.dtype != np.uint8 or filled.shape != rgb.shape:
        raise NumericalError(
            f"completion method {name!r} returned {filled.dtype} {filled.shape}, "
            f"expected uint8 {rgb.shape}"
        )
    out[mask, :3] = filled[mask]
    if img.shape[2] == 4:
        # Alpha takes the value of the nearest known pixel: exact on constant alpha (an
        # opaque picture stays opaque), where Telea's gradient term would overshoot.
        iy, ix = ndi.distance_transform_edt(mask, return_distances=False, return_indices=True)
        out[mask, 3] = img[iy[mask], ix[mask], 3]
    return out
