"""How an :class:`~charanim.animate.frames.Animation`'s deformed frames are drawn: the
renderer with the character's textures, each frame's layers far to near and their
triangles part by part (:mod:`charanim.animate.order`), through the output's view
(:mod:`charanim.animate.view`) and over a moving background
(:func:`charanim.animate.framing.over_background`) where there is one.
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

import numpy as np
from numpy.typing import NDArray

from charanim.animate.planes import pad_layer, yuv420p
from charanim.animate.targets import BONE_CHILD, BONE_PARENT

F64 = NDArray[np.float64]

__all__ = ["Drawing"]


class Drawing:
    """The drawing half of :class:`~charanim.animate.frames.Animation` (a mixin).

    It uses the animation's ``character``, ``size``, ``scale``, ``transparent``,
    ``backend``, ``poses``, ``background_view``, ``view``, ``_order`` (a
    :class:`~charanim.animate.order.DepthOrder`), ``_builder`` (a
    :class:`~charanim.animate.targets.TargetBuilder`) and keeps its renderers and the
    extended background in ``_renderer``, ``_padded_renderer`` and ``_canvas``.
    """

    character: Any
    size: tuple[int, int]
    scale: F64
    transparent: bool
    backend: str
    poses: F64
    background_view: F64 | None
    view: F64 | None
    _order: Any
    _builder: Any
    _renderer: Any
    _padded_renderer: Any
    _canvas: Any

    def _make_renderer(self, padding: tuple[int, int, int] | None = None) -> Any:
        """The renderer of this animation's frames; with ``padding`` (an opaque still
        background only) one whose frames are padded to an even size, which draws the
        padding in ``padding``'s colour with one more texture
        (:func:`~charanim.animate.planes.pad_layer`)."""
        from charanim.render import Renderer

        c = self.character
        w, h = self.size
        textures = list(c.textures)
        background = None
        moving = self.background_view is not None and not self.transparent
        if not self.transparent and not moving:
            background = np.ascontiguousarray(c.background)
            if (w, h) != (c.width, c.height):
                from PIL import Image

                background = np.asarray(
                    Image.fromarray(background).resize((w, h), Image.Resampling.BILINEAR)
                )
        if padding is not None:
            assert background is not None, "only an opaque still background is padded"
            ph, pw = h % 2, w % 2
            full = np.empty((h + ph, w + pw, 4), dtype=np.uint8)
            full[...] = (*padding, 255)
            full[:h, :w, : background.shape[2]] = background
            background, w, h = full, w + pw, h + ph
            textures.append(np.full((2, 2, 4), (*padding, 255), dtype=np.uint8))
        r = Renderer(
            w,
            h,
            textures,
            background=background,
            transparent=self.transparent or moving,
            backend=self.backend,
        )
        self._uvs = np.ascontiguousarray(c.rest_vertices, dtype=np.float32)
        self._layer_tris = [
            np.ascontiguousarray(c.triangles[idx], dtype=np.uint32)
            for idx in self._order.layer_triangles
        ]
        return r

    def draw(self, vertices: F64, vertex_depth: F64, frame: int = 0) -> NDArray[np.uint8]:
        """Draw one frame from its ``(V, 2)`` picture-pixel vertices and ``(V,)`` depths
        (over output frame ``frame``'s view of the background, where it moves; its pose
        orders the bones, :meth:`bone_depth`)."""
        return next(self._draw_chunk("render", vertices[None], vertex_depth[None], frame))

    def _draw_chunk(
        self,
        method: str,
        vertices: F64,
        vertex_depth: F64,
        first: int = 0,
        padding: tuple[int, int, int] | None = None,
    ) -> Iterator[NDArray[np.uint8]]:
        """Draw ``(F, V, 2)`` vertices with ``(F, V)`` depths, frame by frame, with the
        renderer's ``method``; what the frames share (output positions, the layers' triangle
        depths and order) is worked out for all of them at once. With ``padding`` (r, g, b),
        frames of an odd size come padded to even (:meth:`yuv420p_frames`)."""
        moving = self.background_view is not None and not self.transparent
        w, h = self.size
        pad = padding is not None and (w % 2 or h % 2)
        cover: tuple[Any, ...] | None = None  # the layer painting the padding
        if pad and not moving:
            if self._padded_renderer is None or self._padded_renderer[0] != padding:
                self._padded_renderer = (padding, self._make_renderer(padding))
            renderer = self._padded_renderer[1]
            cover = pad_layer(w, h, len(self.character.textures))
        else:
            if self._renderer is None:
                self._renderer = self._make_renderer()
            renderer = self._renderer
        render = getattr(renderer, method)
        if self.view is not None:
            vertices = vertices @ self.view[:, :2].T + self.view[:, 2]
        pos = np.ascontiguousarray((vertices + 0.5) * self.scale - 0.5, dtype=np.float32)
        key = self.draw_keys(vertex_depth, first)
        layer_depth = [np.ascontiguousarray(key[:, idx]) for idx in self._order.layer_triangles]
        orders = self._order.layer_order(vertex_depth).tolist()
        if moving:
            render = renderer.render
        for f, order in enumerate(orders):
            # (texture, ...) tuples: layer k samples texture k, drawn in this frame's order.
            layers = [(k, pos[f], self._uvs, self._layer_tris[k], layer_depth[k][f]) for k in order]
            if cover is not None:
                layers.append(cover)  # last: over everything the layers drew there
            frame = render(layers)
            if moving:
                frame = self._over_background(frame, first + f)
                if pad:
                    assert padding is not None
                    frame = np.pad(
                        frame[..., :3], ((0, h % 2), (0, w % 2), (0, 0)), constant_values=0
                    )
                    frame[h:, :] = padding
                    frame[:, w:] = padding
                if method == "render_yuv420p":
                    frame = yuv420p(frame)
            yield frame

    def draw_keys(self, vertex_depth: F64, first: int = 0) -> NDArray[np.float32]:
        """The depths the renderer draws each layer's triangles by (larger first), for
        ``(n, V)`` vertex depths of output frames ``first .. first + n - 1``: ranks part by
        part
        (:meth:`charanim.animate.order.DepthOrder.draw_key`), ``(n, T)``."""
        z = np.asarray(vertex_depth, dtype=np.float64)
        return self._order.draw_key(z, self.bone_depth(first, first + len(z)))

    def bone_depth(self, start: int = 0, stop: int | None = None) -> F64:
        """``(n, B)`` camera depth of every bone of output frames ``start:stop``: the mean of
        its two joints' (the flat bones the triangles are ordered by)."""
        z = self._builder.depth(self.poses[start:stop])
        return 0.5 * (z[:, BONE_PARENT] + z[:, BONE_CHILD])

    def _over_background(self, frame: NDArray[np.uint8], index: int) -> NDArray[np.uint8]:
        """A transparent frame of the figure laid over this frame's view of the background
        (the background extended as far as the views reach, made once)."""
        from charanim.animate.framing import background_canvas, over_background

        assert self.background_view is not None
        if self._canvas is None:
            self._canvas = background_canvas(self.character.background, self.background_view)
        canvas, origin = self._canvas
        return over_background(
            frame, canvas, origin, self.background_view[index], self.scale, self.size
        )
