"""How an :class:`~charanim.animate.frames.Animation`'s deformed frames are drawn: the
renderer with the character's textures, each frame's layers far to near and their
triangles part by part (:mod:`charanim.animate.order`), through the output's view
(:mod:`charanim.animate.view`) and over a moving background where there is one (the
picture extended past its borders, :func:`charanim.animate.framing.background_canvas`, as
the first layer of every frame).
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

import numpy as np
from numpy.typing import NDArray

from charanim.animate.planes import pad_layer
from charanim.animate.targets import BONE_CHILD, BONE_PARENT

F64 = NDArray[np.float64]

__all__ = ["BACKDROP_SIDE", "Drawing"]

#: The extended background is drawn from a texture of at most this many pixels a side
#: (shrunk where a long follow would make it larger).
BACKDROP_SIDE = 8192


class Drawing:
    """The drawing half of :class:`~charanim.animate.frames.Animation` (a mixin).

    It uses the animation's ``character``, ``size``, ``scale``, ``transparent``,
    ``backend``, ``poses``, ``sides``, ``background_view``, ``view``, ``_order`` (a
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
    sides: Any
    background_view: F64 | None
    view: F64 | None
    _order: Any
    _builder: Any
    _renderer: Any
    _padded_renderer: Any
    _canvas: Any

    def _make_renderer(self, padding: tuple[int, int, int] | None = None) -> Any:
        """The renderer of this animation's frames; with ``padding`` one whose frames are
        padded to an even size, which draws the padding in ``padding``'s colour with one more
        texture (:func:`~charanim.animate.planes.pad_layer`). Where the background moves
        (:attr:`background_view`), the background extended past the picture is one more
        texture, drawn first in every frame as a quad placed by that frame's view
        (:meth:`_backdrop`): the frames are composed in the renderer, which also converts
        them to yuv420p."""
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
        if moving:
            canvas, _, _ = self._backdrop_canvas()
            textures.append(canvas)
        if padding is not None:
            ph, pw = h % 2, w % 2
            if background is not None:
                full = np.empty((h + ph, w + pw, 4), dtype=np.uint8)
                full[...] = (*padding, 255)
                full[:h, :w, : background.shape[2]] = background
                background = full
            w, h = w + pw, h + ph
            textures.append(np.full((2, 2, 4), (*padding, 255), dtype=np.uint8))
        r = Renderer(
            w,
            h,
            textures,
            background=background,
            transparent=self.transparent,
            backend=self.backend,
        )
        self._uvs = np.ascontiguousarray(c.rest_vertices, dtype=np.float32)
        self._layer_tris = [
            np.ascontiguousarray(c.triangles[idx], dtype=np.uint32)
            for idx in self._order.layer_triangles
        ]
        return r

    def _backdrop_canvas(self) -> tuple[NDArray[np.uint8], F64, float]:
        """The background extended as far as the views reach
        (:func:`~charanim.animate.framing.background_canvas`) as an RGBA texture of at most
        :data:`BACKDROP_SIDE` pixels a side, the picture's pixel (0, 0) in it (canvas
        pixels), and the texture's pixels per canvas pixel; made once."""
        if self._canvas is None:
            from charanim.animate.framing import background_canvas

            assert self.background_view is not None
            canvas, origin = background_canvas(self.character.background, self.background_view)
            k = min(1.0, BACKDROP_SIDE / max(canvas.shape[:2]))
            if k < 1.0:
                import cv2

                size = (max(1, round(canvas.shape[1] * k)), max(1, round(canvas.shape[0] * k)))
                canvas = cv2.resize(canvas, size, interpolation=cv2.INTER_AREA)
            if canvas.ndim == 2:
                canvas = canvas[..., None]
            rgba = np.full((*canvas.shape[:2], 4), 255, dtype=np.uint8)
            rgba[..., : min(3, canvas.shape[2])] = canvas[..., :3]
            if canvas.shape[2] == 1:
                rgba[..., 1:3] = canvas
            self._canvas = (rgba, origin, k)
        return self._canvas

    def _backdrop(self, index: int, texture: int) -> tuple[Any, ...]:
        """The layer that draws output frame ``index``'s view of the extended background:
        the canvas as one quad reaching well past the output (its uvs past the texture's
        edge repeat the edge, as the texture sampler clamps), placed by that frame's
        similarity and the output's scale."""
        canvas, origin, k = self._backdrop_canvas()
        assert self.background_view is not None
        M = self.background_view[index]
        hc, wc = canvas.shape[:2]
        reach = 4.0 * max(wc, hc) / max(k, 1e-9)  # canvas pixels past each edge
        x0, y0 = -0.5 - reach, -0.5 - reach
        x1, y1 = (wc - 0.5) / k + reach, (hc - 0.5) / k + reach
        v = np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]])  # canvas pixels
        u = v - origin  # picture pixels
        pos = ((u @ M[:, :2].T + M[:, 2]) + 0.5) * self.scale - 0.5
        uv = (v + 0.5) * k - 0.5  # texture pixels
        tris = np.array([[0, 1, 2], [0, 2, 3]], dtype=np.uint32)
        return (texture, pos.astype(np.float32), uv.astype(np.float32), tris, None)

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
        n_tex = len(self.character.textures)
        cover: tuple[Any, ...] | None = None  # the layer painting the padding
        if pad:
            if self._padded_renderer is None or self._padded_renderer[0] != padding:
                self._padded_renderer = (padding, self._make_renderer(padding))
            renderer = self._padded_renderer[1]
            cover = pad_layer(w, h, n_tex + int(moving))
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
        for f, order in enumerate(orders):
            # (texture, ...) tuples: layer k samples texture k, drawn in this frame's order.
            layers = [(k, pos[f], self._uvs, self._layer_tris[k], layer_depth[k][f]) for k in order]
            if moving:
                layers.insert(0, self._backdrop(first + f, n_tex))  # first: under the figure
            if cover is not None:
                layers.append(cover)  # last: over everything the layers drew there
            yield render(layers)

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
        X = self.poses[start:stop]
        if self.sides is not None:  # the drawn limbs follow the joints of their own side
            X = self.sides.part(start, stop).labelled(X)
        z = self._builder.depth(X)
        return 0.5 * (z[:, BONE_PARENT] + z[:, BONE_CHILD])
