"""Draw a character's layered, textured triangle meshes into video frames (paper §5).

A :class:`Renderer` is bound to one output size and one texture per layer: build it once,
then call :meth:`Renderer.render` per frame with each layer's deformed vertex positions.
It draws with wgpu (in Rust) on whatever adapter there is -- a GPU, or Mesa's software
Vulkan (lavapipe, Debian package ``mesa-vulkan-drivers``) where there is none -- and falls
back to a CPU rasteriser with the same rules when no adapter can be had (it says so once,
through the ``charanim.render`` logger).

Conventions
-----------
* Positions are in output pixels, x right, y down, and the centre of the top-left pixel
  is ``(0, 0)``, as everywhere in charanim; uvs are in texture pixels, same rule. A
  vertex at ``(x, y)`` with uv ``(x, y)`` maps a texture 1:1.
* A pixel is drawn when its centre lies inside a triangle (top-left rule on edges, so
  triangles sharing an edge draw it once); textures are sampled bilinearly at the pixel
  centre, clamped to the edge, without mipmaps.
* Textures have straight alpha (as read from a PNG) and are premultiplied once; layers
  are composited with premultiplied "over", back to front in the order given. Within a
  layer triangles are drawn in index order, or from the largest ``depth`` (farthest) to the
  smallest, ties in index order.
* Frames come back as ``(H, W, 4)`` uint8 RGBA with **straight** alpha. Over an opaque
  background alpha is 255; with ``transparent=True`` there is no background and alpha is
  the layers' coverage.
"""

from __future__ import annotations

import atexit
import logging
import os
import shutil
import tempfile
from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from charanim import _core
from charanim.errors import InputError

__all__ = ["BACKENDS", "DEFAULT_BACKGROUND", "MAX_SIDE", "Renderer"]

log = logging.getLogger(__name__)

#: The values ``backend`` accepts.
BACKENDS = ("auto", "gpu", "cpu", "reference")

#: The largest output or texture side, in pixels (as rust/charanim-render's MAX_SIDE).
MAX_SIDE = 16_384

#: The background when none is given and ``transparent`` is false: opaque black.
DEFAULT_BACKGROUND = (0, 0, 0, 255)

# Kept equal to the Rust renderer's limit (rust/charanim-render/src/lib.rs, MAX_COORDINATE).
_MAX_COORDINATE = 1_048_576.0

_fallback_reported = False
_software_reported = False


def _rgba_image(value: Any, name: str, size: tuple[int, int] | None = None) -> NDArray[np.uint8]:
    """``value`` as a C-contiguous ``(H, W, 4)`` uint8 array; ``(H, W, 3)`` gains alpha 255."""
    arr = np.asarray(value)
    if arr.dtype != np.uint8:
        raise InputError(f"{name} must be a uint8 array of shape (H, W, 4), got {arr.dtype}")
    if arr.ndim != 3 or arr.shape[2] not in (3, 4) or arr.shape[0] == 0 or arr.shape[1] == 0:
        raise InputError(f"{name} must have shape (H, W, 4) with H, W > 0, got {arr.shape}")
    if arr.shape[2] == 3:
        arr = np.concatenate([arr, np.full((*arr.shape[:2], 1), 255, np.uint8)], axis=2)
    if max(arr.shape[:2]) > MAX_SIDE:
        raise InputError(f"{name} is {arr.shape[1]}x{arr.shape[0]}, more than {MAX_SIDE} a side")
    if size is not None and arr.shape[:2] != (size[1], size[0]):
        raise InputError(
            f"{name} is {arr.shape[1]}x{arr.shape[0]} pixels but the output is {size[0]}x{size[1]}"
        )
    return np.ascontiguousarray(arr)


def _colour(value: Any, name: str) -> tuple[int, int, int, int]:
    items = list(value) if isinstance(value, Sequence | np.ndarray) else []
    if len(items) not in (3, 4) or not all(
        isinstance(v, int | np.integer) and not isinstance(v, bool) and 0 <= v <= 255 for v in items
    ):
        raise InputError(
            f"{name} must be an (H, W, 4) uint8 image or an RGB(A) colour of 3 or 4 integers "
            f"in 0..255, got {value!r}"
        )
    c = [int(v) for v in items]
    return (c[0], c[1], c[2], c[3] if len(c) == 4 else 255)


def _points(value: ArrayLike, name: str, n: int | None = None) -> NDArray[np.float32]:
    """``(V, 2)`` finite coordinates within the renderer's range, as float32."""
    arr = np.asarray(value)
    if arr.dtype.kind not in "iuf":
        raise InputError(f"{name} must be a real array of shape (V, 2), got {arr.dtype}")
    if arr.ndim != 2 or arr.shape[1] != 2:
        raise InputError(f"{name} must have shape (V, 2), got {arr.shape}")
    if n is not None and arr.shape[0] != n:
        raise InputError(f"{name} has {arr.shape[0]} rows for {n} positions; give one per vertex")
    # The common case in one pass (a NaN makes the comparison false); the row-wise search
    # for the message only when something is wrong.
    if arr.size and not (arr.dtype.kind == "f" and float(np.abs(arr).max()) <= _MAX_COORDINATE):
        bad = ~(np.isfinite(arr) & (np.abs(arr) <= _MAX_COORDINATE)).all(axis=1)
    else:
        bad = np.zeros(0, bool)
    if bad.any():
        i = int(np.argmax(bad))
        raise InputError(
            f"{name} row {i} is {arr[i].tolist()}: coordinates must be finite and within "
            f"±{_MAX_COORDINATE:g} pixels"
        )
    return np.ascontiguousarray(arr, dtype=np.float32)


def _triangles(value: ArrayLike, name: str, n_vertices: int) -> NDArray[np.uint32]:
    arr = np.asarray(value)
    if arr.size == 0 and (arr.ndim == 1 or arr.shape[-1:] == (3,)):
        return np.zeros((0, 3), np.uint32)  # no triangles, whatever the dtype
    if arr.dtype.kind not in "iu":
        raise InputError(f"{name} must be an integer array of shape (T, 3), got {arr.dtype}")
    if arr.ndim != 2 or arr.shape[1] != 3:
        raise InputError(f"{name} must have shape (T, 3), got {arr.shape}")
    if int(arr.min()) >= 0 and int(arr.max()) < n_vertices:  # the common case, two passes
        return np.ascontiguousarray(arr, dtype=np.uint32)
    bad = ((arr < 0) | (arr >= n_vertices)).any(axis=1)
    if bad.any():
        t = int(np.argmax(bad))
        raise InputError(
            f"{name} row {t} is {arr[t].tolist()}, an index out of range for {n_vertices} vertices"
        )
    return np.ascontiguousarray(arr, dtype=np.uint32)


def _depth(value: ArrayLike | None, name: str, n_triangles: int) -> NDArray[np.float32] | None:
    if value is None:
        return None
    arr = np.asarray(value)
    if arr.dtype.kind not in "iuf":
        raise InputError(f"{name} must be a real array of shape (T,), got {arr.dtype}")
    if arr.shape != (n_triangles,):
        raise InputError(
            f"{name} must have shape ({n_triangles},), one per triangle, got {arr.shape}"
        )
    if not np.isfinite(arr).all():
        t = int(np.argmax(~np.isfinite(arr)))
        raise InputError(f"{name} of triangle {t} is {arr[t]}, not finite")
    return np.ascontiguousarray(arr, dtype=np.float32)


def _is_index(value: object) -> bool:
    return isinstance(value, int | np.integer) and not isinstance(value, bool)


def _quiet_mesa() -> None:
    """Give Mesa a runtime folder when the session has none (containers, CI, ssh).

    Without ``XDG_RUNTIME_DIR`` Mesa's Vulkan loader prints "error: XDG_RUNTIME_DIR is
    invalid or not set" on every renderer it creates, which reads like a failure of ours.
    A private folder (mode 0700) for this process is what the variable promises.
    """
    if not os.environ.get("XDG_RUNTIME_DIR"):
        folder = tempfile.mkdtemp(prefix="charanim-xdg-")
        os.environ["XDG_RUNTIME_DIR"] = folder
        atexit.register(shutil.rmtree, folder, ignore_errors=True)


class Renderer:
    """Draws frames of ``width x height`` pixels from layered textured triangle meshes.

    Parameters
    ----------
    width, height : int
        Output size in pixels.
    textures : list of (h, w, 4) uint8 arrays
        One straight-alpha RGBA texture per layer (``(h, w, 3)`` is taken as opaque);
        uploaded once.
    background : (height, width, 4) uint8 array or RGB(A) colour, optional
        Laid down under the first layer; default :data:`DEFAULT_BACKGROUND`.
    transparent : bool
        Leave the background out: the frame starts transparent and alpha is coverage.
    backend : {"auto", "gpu", "cpu", "reference"}
        ``"auto"`` draws with wgpu on a hardware GPU and with the fast CPU rasteriser
        otherwise (Mesa's lavapipe, a software Vulkan, draws these meshes slower than it);
        ``"gpu"`` uses wgpu on whatever adapter there is, lavapipe included, and raises
        when there is none; ``"cpu"`` is the fast CPU rasteriser; ``"reference"`` the
        plain floating-point one that the others are tested against (slow).

    Examples
    --------
    >>> r = Renderer(64, 48, [texture], background=(255, 255, 255))  # doctest: +SKIP
    >>> frame = r.render([(positions, uvs, triangles, None)])  # doctest: +SKIP
    """

    def __init__(
        self,
        width: int,
        height: int,
        textures: Sequence[ArrayLike],
        *,
        background: ArrayLike | Sequence[int] | None = None,
        transparent: bool = False,
        backend: str = "auto",
    ) -> None:
        for name, v in (("width", width), ("height", height)):
            if isinstance(v, bool) or not isinstance(v, int | np.integer) or v <= 0:
                raise InputError(f"{name} must be a positive integer, got {v!r}")
            if v > MAX_SIDE:
                raise InputError(f"{name} is {v}, more than {MAX_SIDE} pixels")
        if backend not in BACKENDS:
            raise InputError(f"backend must be one of {BACKENDS}, got {backend!r}")
        if isinstance(textures, np.ndarray | str) or not isinstance(textures, Sequence):
            raise InputError("textures must be a list of (h, w, 4) uint8 arrays, one per layer")
        size = (int(width), int(height))
        texs = [_rgba_image(t, f"textures[{i}]") for i, t in enumerate(textures)]
        colour: tuple[int, int, int, int] | None = None
        image: NDArray[np.uint8] | None = None
        if transparent:
            if background is not None:
                raise InputError("give a background or transparent=True, not both")
        elif background is None:
            colour = DEFAULT_BACKGROUND
        elif np.ndim(background) == 3:
            image = _rgba_image(background, "background", size)
        else:
            colour = _colour(background, "background")
        if backend not in ("cpu", "reference"):
            _quiet_mesa()
        self._inner = _core.Renderer(size[0], size[1], texs, colour, image, backend)
        self._n_textures = len(texs)
        reason = self._inner.fallback_reason
        global _fallback_reported, _software_reported
        if reason is not None and not _fallback_reported:
            _fallback_reported = True
            log.warning("charanim.render: no GPU adapter, rendering on the CPU (%s)", reason)
        elif backend == "auto" and self.backend == "cpu" and not _software_reported:
            # Not a failure: the only adapter draws in software, slower than the CPU path.
            _software_reported = True
            log.info("charanim.render: %s", self._inner.adapter_info)

    @property
    def width(self) -> int:
        """Output width in pixels."""
        return self._inner.width

    @property
    def height(self) -> int:
        """Output height in pixels."""
        return self._inner.height

    @property
    def backend(self) -> str:
        """``"gpu"`` (wgpu, on a GPU or lavapipe), ``"cpu"`` (the fast CPU rasteriser) or
        ``"reference"`` (the reference rasteriser)."""
        return self._inner.backend

    @property
    def adapter_info(self) -> str:
        """The device drawing the frames, e.g. ``"llvmpipe (LLVM 15.0.6, 256 bits) (Vulkan,
        Cpu, ...)"``."""
        return self._inner.adapter_info

    @property
    def fallback_reason(self) -> str | None:
        """Why ``backend="auto"`` ended up on the CPU, or ``None``."""
        return self._inner.fallback_reason

    def render(self, layers: Sequence[Sequence[Any]]) -> NDArray[np.uint8]:
        """Draw one frame.

        Parameters
        ----------
        layers : list of ([texture, ]positions, uvs, triangles[, depth]) tuples
            Drawn back to front in the order given. Without ``texture`` there is one tuple
            per texture and layer ``i`` samples ``textures[i]``; with it (an ``int``, the
            index into the renderer's textures; every tuple must then have one) any number
            of layers may be given in any order, e.g. re-ordered by depth every frame.
            ``positions`` : (V, 2) float, output pixels; ``uvs`` : (V, 2) float, texture
            pixels; ``triangles`` : (T, 3) int; ``depth`` : (T,) float or None, larger is
            farther and drawn first (may be left out).

        Returns
        -------
        (height, width, 4) uint8 array
            Straight-alpha RGBA.

        Examples
        --------
        Layer 1 drawn under layer 0:

        >>> frame = r.render([(1, pos, uv, tris1, None), (0, pos, uv, tris0)])  # doctest: +SKIP
        """
        return self._inner.render(self._layer_args(layers))

    def render_yuv420p(self, layers: Sequence[Sequence[Any]]) -> NDArray[np.uint8]:
        """Draw one frame as planar YUV 4:2:0, the pixel format H.264 and VP9 encode.

        The conversion runs in the renderer (BT.709, limited range: ``Y`` in [16, 235],
        ``Cb``/``Cr`` in [16, 240]; chroma from the mean of each 2x2 block), which spares
        the video encoder its own colour conversion and two copies of every RGBA frame.
        Pixels that are not opaque are taken as composited over black, so this is meant for
        renderers with an opaque background.

        Parameters
        ----------
        layers : list of tuples
            As for :meth:`render`.

        Returns
        -------
        (3 * height // 2, width) uint8 array
            ``height`` rows of luma, then the ``Cb`` plane and the ``Cr`` plane, each
            ``(height // 2, width // 2)``, stored row after row (FFmpeg's ``yuv420p``).

        Raises
        ------
        InputError
            The renderer's width or height is odd (4:2:0 needs even sizes).
        """
        if self.width % 2 or self.height % 2:
            raise InputError(
                f"yuv420p frames need an even width and height, the renderer is "
                f"{self.width}x{self.height}"
            )
        return self._inner.render_yuv420p(self._layer_args(layers))

    def _layer_args(self, layers: Sequence[Sequence[Any]]) -> list[tuple[Any, ...]]:
        """Validate ``layers`` and return ``(texture, positions, uvs, triangles, depth)``
        tuples with arrays of the dtypes the core takes."""
        if isinstance(layers, np.ndarray | str) or not isinstance(layers, Sequence):
            raise InputError("layers must be a list of (positions, uvs, triangles, depth) tuples")
        explicit = [
            isinstance(layer, Sequence) and len(layer) > 0 and _is_index(layer[0])
            for layer in layers
        ]
        if any(explicit) and not all(explicit):
            i = explicit.index(False)
            raise InputError(
                f"layers[{i}] has no texture index but others do; give every layer as "
                "(texture, positions, uvs, triangles[, depth]) or none"
            )
        if not any(explicit) and len(layers) != self._n_textures:
            raise InputError(
                f"got {len(layers)} layers for {self._n_textures} textures; give one per "
                "texture, or (texture, positions, uvs, triangles[, depth]) tuples"
            )
        args = []
        for i, layer in enumerate(layers):
            if explicit[i]:
                texture, body = int(layer[0]), layer[1:]
                if not 0 <= texture < self._n_textures:
                    raise InputError(
                        f"layers[{i}] samples texture {texture}, out of range for "
                        f"{self._n_textures} textures"
                    )
            else:
                texture, body = i, layer
            if not isinstance(layer, Sequence) or len(body) not in (3, 4):
                form = "texture, " if explicit[i] else ""
                raise InputError(
                    f"layers[{i}] must be a ({form}positions, uvs, triangles[, depth]) tuple"
                )
            positions = _points(body[0], f"layers[{i}].positions")
            uvs = _points(body[1], f"layers[{i}].uvs", len(positions))
            tris = _triangles(body[2], f"layers[{i}].triangles", len(positions))
            depth = _depth(body[3] if len(body) == 4 else None, f"layers[{i}].depth", len(tris))
            args.append((texture, positions, uvs, tris, depth))
        return args

    def __repr__(self) -> str:
        return f"Renderer({self.width}x{self.height}, backend={self.backend!r})"
