"""Reading pictures and masks safely.

Every picture enters charanim through :func:`read_image`, which refuses corrupt,
empty and oversized files with an :class:`~charanim.errors.ImageError` naming the
file, and always returns the same layout: an (H, W, 4) uint8 RGBA array.
"""

from __future__ import annotations

import os
import warnings
from pathlib import Path

import numpy as np
from PIL import Image, UnidentifiedImageError

from charanim.errors import ImageError

#: Largest picture accepted, in pixels (width x height): 64 megapixels, e.g. 8000 x 8000.
#: Larger pictures are refused before they are decoded, so a hostile file cannot
#: exhaust memory; downscale them first.
MAX_PIXELS = 64_000_000


def _open(path: str | os.PathLike[str], max_pixels: int) -> Image.Image:
    p = Path(path)
    if not p.is_file():
        raise ImageError(f"{p}: no such picture file")
    if p.stat().st_size == 0:
        raise ImageError(f"{p}: the file is empty")
    try:
        img = Image.open(p)
    except Image.DecompressionBombError as exc:
        raise ImageError(
            f"{p}: the picture is over the limit of {max_pixels} pixels ({exc}); "
            "downscale the picture first"
        ) from exc
    except UnidentifiedImageError as exc:
        raise ImageError(f"{p}: not a picture in a known format (corrupt or wrong file?)") from exc
    except OSError as exc:
        raise ImageError(f"{p}: cannot be read: {exc}") from exc
    w, h = img.size
    if w <= 0 or h <= 0:
        img.close()
        raise ImageError(f"{p}: the picture has no pixels ({w}x{h})")
    if w * h > max_pixels:
        img.close()
        raise ImageError(
            f"{p}: {w}x{h} = {w * h} pixels is over the limit of {max_pixels} pixels; "
            "downscale the picture first"
        )
    return img


def _eight_bit(img: Image.Image) -> Image.Image:
    """A picture of 16-bit or 32-bit grey (Pillow's modes ``I;16*``, ``I`` and ``F``) as
    8-bit grey ``L``; any other picture unchanged.

    Pillow's own conversion of those modes clips their values at 255, which turns a
    16-bit grey PNG all white. Integer grey is taken as 16-bit (0..65535, the range of
    every format that stores it) and scaled by 255/65535; floating-point grey as 0..1.
    16-bit RGB and RGBA PNGs Pillow already reads as 8 bits a channel.
    """
    mode = img.mode
    if not (mode.startswith("I") or mode == "F"):
        return img
    values = np.asarray(img, dtype=np.float64)
    scale = 255.0 if mode == "F" else 255.0 / 65535.0
    grey = np.clip(np.nan_to_num(values * scale, nan=0.0), 0.0, 255.0)
    return Image.fromarray(np.rint(grey).astype(np.uint8), mode="L")


def image_size(path: str | os.PathLike[str], *, max_pixels: int = MAX_PIXELS) -> tuple[int, int]:
    """Return ``(width, height)`` of a picture without decoding its pixels."""
    with _open(path, max_pixels) as img:
        return img.size


def has_alpha(path: str | os.PathLike[str], *, max_pixels: int = MAX_PIXELS) -> bool:
    """Whether a picture has an alpha channel (or a transparent palette entry), from its
    header alone."""
    with _open(path, max_pixels) as img:
        return "A" in img.getbands() or "a" in img.mode or "transparency" in img.info


def read_image(path: str | os.PathLike[str], *, max_pixels: int = MAX_PIXELS) -> np.ndarray:
    """Read a picture as RGBA.

    Parameters
    ----------
    path : path-like
        A PNG, JPEG or any format Pillow reads. EXIF orientation is applied. A 16-bit
        picture is reduced to 8 bits a channel (16-bit grey by 255/65535; 32-bit float grey
        is taken as 0..1).
    max_pixels : int
        Refuse pictures with more pixels than this (see :data:`MAX_PIXELS`).

    Returns
    -------
    rgba : (H, W, 4) uint8 array
        Pictures without alpha get an opaque alpha channel.

    Raises
    ------
    ImageError
        Missing, empty, corrupt, truncated or oversized file.
    """
    from PIL import ImageOps

    try:
        with _open(path, max_pixels) as img, warnings.catch_warnings():
            warnings.simplefilter("ignore", Image.DecompressionBombWarning)
            img.load()
            upright = _eight_bit(ImageOps.exif_transpose(img))
            rgba = np.asarray(upright.convert("RGBA"), dtype=np.uint8)
    except ImageError:  # _open's own, already naming the problem (an InputError, a ValueError)
        raise
    except (OSError, ValueError, SyntaxError) as exc:
        raise ImageError(f"{Path(path)}: the picture data is corrupt or truncated: {exc}") from exc
    return np.ascontiguousarray(rgba)


def read_mask(
    path: str | os.PathLike[str],
    *,
    size: tuple[int, int] | None = None,
    max_pixels: int = MAX_PIXELS,
) -> np.ndarray:
    """Read a mask as a float coverage in [0, 1].

    A mask is a grey picture (any non-zero value is foreground, scaled by 1/255) or an
    RGBA picture whose alpha is used.

    Parameters
    ----------
    path : path-like
    size : (width, height), optional
        The size of the picture the mask belongs to; a mismatch raises.

    Returns
    -------
    mask : (H, W) float32 array
    """
    with _open(path, max_pixels) as img:
        if size is not None and tuple(img.size) != tuple(size):
            raise ImageError(
                f"{Path(path)}: mask is {img.size[0]}x{img.size[1]} but the picture is "
                f"{size[0]}x{size[1]}"
            )
        return _mask_values(img, path)


def _mask_values(img: Image.Image, path: str | os.PathLike[str]) -> np.ndarray:
    try:
        img.load()
        if "A" in img.getbands():
            arr = np.asarray(img.getchannel("A"), dtype=np.float32)
        else:
            arr = np.asarray(_eight_bit(img).convert("L"), dtype=np.float32)
    except (OSError, ValueError, SyntaxError) as exc:
        raise ImageError(f"{Path(path)}: the mask data is corrupt or truncated: {exc}") from exc
    return arr / 255.0


#: zlib level of the PNGs charanim writes (characters' textures, PNG frame folders).
PNG_COMPRESS_LEVEL = 3


def write_png(path: str | os.PathLike[str], image: np.ndarray) -> None:
    """Write an (H, W, 3|4) uint8 array as PNG atomically (temp file + rename)."""
    p = Path(path)
    arr = np.ascontiguousarray(image)
    if arr.dtype != np.uint8 or arr.ndim != 3 or arr.shape[2] not in (3, 4):
        raise ImageError(f"{p}: expected an (H, W, 3|4) uint8 image, got {arr.dtype} {arr.shape}")
    tmp = p.with_name(f".{p.name}.tmp-{os.getpid()}")
    try:
        # zlib level 3, not Pillow's 6: a quarter of the time for 13-15 % more bytes
        # (ad_char1's texture: 0.26 -> 0.07 s, 418 -> 471 kB); same pixels.
        Image.fromarray(arr).save(tmp, format="PNG", compress_level=PNG_COMPRESS_LEVEL)
        os.replace(tmp, p)
    finally:
        if tmp.exists():
            tmp.unlink()


__all__ = ["MAX_PIXELS", "has_alpha", "image_size", "read_image", "read_mask", "write_png"]
