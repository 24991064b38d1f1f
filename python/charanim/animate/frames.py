"""The per-frame driver (paper §7): poses -> handle targets and ``f'`` -> ASAP -> frames.

For every pose ``X_t`` the joints are projected, ``x_i = P X_i``, onto the joint vertices
of ``T_o`` (and the bone vertices onto the projection of ``X_parent + t (X_child -
X_parent)``); the perspectively corrected triangles ``f'`` come from
:class:`~charanim.animate.targets.TargetBuilder`; one prefactored
:class:`~charanim.Deformer` on ``T_o`` solves chunks of frames at once
(:meth:`~charanim.Deformer.solve_many`); the layers are drawn far to near with per-triangle
depths from the same 3D vertex positions (:mod:`charanim.animate.order`).
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from charanim._threads import ahead
from charanim.animate.order import DepthOrder, layer_offset
from charanim.animate.planes import colour3, pad_layer, yuv420p
from charanim.animate.targets import BONE_CHILD, BONE_PARENT, TargetBuilder, guard_targets
from charanim.character import Character
from charanim.deform import Deformer, Untangler
from charanim.errors import InputError
from charanim.playback import Playback
from charanim.skeleton import JOINTS

if TYPE_CHECKING:
    from charanim.rig import RigReport

F64 = NDArray[np.float64]

#: The deformer kinds: ``"asap"`` (paper §7) and ``"arap"`` (no targets, paper Fig. 5).
DEFORMERS = ("asap", "arap")

#: Frames deformed per ``solve_many`` call (bounds the (F, T, 3, 2) target buffer).
CHUNK = 32
#: Chunks deformed ahead of the frames being drawn.
DEFORM_AHEAD = 1

__all__ = ["CHUNK", "DEFORMERS", "Animation", "AnimationMeshes", "yuv420p"]


@dataclass(frozen=True, eq=False)
class AnimationMeshes:
    """The deformed meshes of a whole animation (for rig export and analysis).

    Attributes
    ----------
    vertices : (F, V, 2) float array
        Deformed vertices ``D`` per frame, in **picture** pixels (the texture coordinates
        are ``character.rest_vertices``; multiply by :attr:`scale` for output pixels).
    joints : (F, J, 2) float array
        The projected joints ``P X_t`` (the handle targets), picture pixels.
    vertices_3d : (F, V, 3) float array
        The lifted 3D vertex positions the targets and depths come from (world units).
    triangle_depth : (F, T) float array
        Camera-space depth of every triangle (larger is farther).
    layer_order : (F, L) int array
        Layers in drawing order, farthest first.
    fps : float
    scale : (2,) float array
        Output pixels per picture pixel in x and y.
    """

    vertices: F64
    joints: F64
    vertices_3d: F64
    triangle_depth: F64
    layer_order: NDArray[np.int64]
    fps: float
    scale: F64


class Animation(Playback):
    """A character driven by a pose sequence; iterate it for ``(H, W, 4)`` uint8 frames.

    Made by :func:`charanim.animate.animate` (or ``character.animate(motion)``); nothing is
    deformed or drawn until asked. :meth:`~charanim.playback.Playback.save` writes it by
    suffix, :meth:`rig` as a ``charanim.rig/1`` file, and in Jupyter it shows as a looping
    video (:class:`~charanim.playback.Playback`).

    Parameters
    ----------
    character : Character
    poses : (F, J, 3) float array
        The poses ``X_t`` to show, one per output frame, in the camera's world.
    fps : float
        Output frame rate.
    size : (width, height)
        Output size in pixels.
    deformer : {"asap", "arap"}
    transparent : bool
        No background: alpha is the character's coverage.
    backend : {"auto", "gpu", "cpu", "reference"}
        Renderer backend.
    source_frames : (F,) float array, optional
        The clip frame (possibly fractional) each output frame shows.
    untangle : bool
        Repair triangles the deformer turned over (:class:`~charanim.deform.Untangler`,
        default on); the folds found and left are counted in :attr:`fold_stats`.
    background_view : (F, 2, 3) float array, optional
        Per frame, the similarity (picture pixels to picture pixels) that places the
        background: a following camera's pan and zoom
        (:func:`~charanim.animate.framing.background_views`). The background is then the
        picture's extended beyond its borders (:func:`~charanim.animate.framing.
        extended_background`) and each frame is drawn over its own view of it.
    notes : list of str, optional
        One-line notes of what ``animate`` chose for the user (root motion, facing).
    feet : bool
        Carry the drawn feet by foot frames that stay flat and turn with the clip's heading
        (:class:`~charanim.animate.targets.TargetBuilder`); default off, the shins carry
        them (measured against the shins in docs/fidelity.md, "Root motion, facing, feet").
    """

    def __init__(
        self,
        character: Character,
        poses: F64,
        fps: float,
        size: tuple[int, int],
        *,
        deformer: str = "asap",
        transparent: bool = False,
        backend: str = "auto",
        source_frames: F64 | None = None,
        untangle: bool = True,
        background_view: F64 | None = None,
        notes: list[str] | None = None,
        feet: bool = False,
    ) -> None:
        if deformer not in DEFORMERS:
            raise InputError(f"deformer must be one of {DEFORMERS}, got {deformer!r}")
        X = np.ascontiguousarray(poses, dtype=np.float64)
        if X.ndim != 3 or X.shape[1:] != (len(JOINTS), 3) or len(X) == 0:
            raise InputError(f"poses must have shape (F, {len(JOINTS)}, 3), F > 0, got {X.shape}")
        self.character = character
        self.poses = X
        self.fps = float(fps)
        self.size = (int(size[0]), int(size[1]))
        self.deformer = deformer
        self.transparent = bool(transparent)
        self.backend = backend
        self.source_frames = (
            np.arange(len(X), dtype=np.float64) if source_frames is None else source_frames
        )
        self.scale = np.array(
            [self.size[0] / character.width, self.size[1] / character.height], dtype=np.float64
        )
        c = character
        self._builder = TargetBuilder(
            c.start_vertices,
            c.start_pose,
            c.K,
            c.R,
            c.C,
            c.vertex_bone_weights,
            c.inflation,
            feet=bool(feet),
        )
        self._order = DepthOrder(
            c.triangles, c.triangle_layer, c.n_layers, len(c.start_vertices), layer_offset(c)
        )
        self._rest_triangles = np.asarray(c.start_vertices, np.float64)[c.triangles]
        self._inflated = bool(np.any(np.asarray(c.inflation) != 0))
        start_lift = self._builder.lift(np.asarray(c.start_pose, np.float64)[None])
        self._start_depth = self._builder.depth(start_lift)[:, c.triangles].mean(axis=-1)
        self.untangle = bool(untangle)
        self.notes: list[str] = list(notes or [])
        #: What became of the clip's travel: "keep", "follow" or "in-place" (set by
        #: :func:`~charanim.animate.animate`; "keep" for poses given as they are).
        self.root_motion = "keep"
        #: How the joints were projected: "plain" or "twisted" (set by
        #: :func:`~charanim.animate.animate`; "plain" for poses given as they are).
        self.projection = "plain"
        self.background_view: F64 | None = None
        if background_view is not None:
            view = np.asarray(background_view, dtype=np.float64)
            if view.shape != (len(X), 2, 3) or not np.isfinite(view).all():
                raise InputError(
                    f"background_view must be finite (F, 2, 3) = ({len(X)}, 2, 3), got {view.shape}"
                )
            self.background_view = view
        self._canvas: tuple[NDArray[np.uint8], F64] | None = None
        self._solver: Deformer | None = None
        self._untangler: Untangler | None = None
        self._renderer: Any = None
        self._padded_renderer: tuple[tuple[int, int, int], Any] | None = None
        #: Per deformed frame, filled as frames are deformed: ``{output frame: (folded
        #: before repair, folded after)}`` (triangle counts; "after" is 0 unless a fold
        #: could not be mended locally).
        self.fold_stats: dict[int, tuple[int, int]] = {}

    @property
    def n_frames(self) -> int:
        """Number of output frames."""
        return len(self.poses)

    def __len__(self) -> int:
        return self.n_frames

    @property
    def duration(self) -> float:
        """Length in seconds, ``n_frames / fps``."""
        return self.n_frames / self.fps

    # -- deformation -------------------------------------------------------------------

    def _deformer(self) -> Deformer:
        if self._solver is None:
            c = self.character
            self._solver = Deformer(c.start_vertices, c.triangles, c.handle_indices)
        return self._solver

    def handle_targets(self, poses: F64) -> F64:
        """``(F, J, 3)`` poses -> ``(F, H, 2)`` handle positions: the projected joints, then
        the projected points ``X_parent + t (X_child - X_parent)`` of the bone vertices
        (``t = bone_vertex_t`` is a parameter along the 3D bone; in ``T_o`` the bone vertex
        sits at the projection of that point in ``X_o``)."""
        c = self.character
        k = np.asarray(c.bone_vertex_bone, dtype=np.int64)
        t = np.asarray(c.bone_vertex_t, dtype=np.float64)[None, :, None]
        parent, child = poses[:, BONE_PARENT[k]], poses[:, BONE_CHILD[k]]
        points = np.concatenate([poses, parent + t * (child - parent)], axis=1)
        return self._builder.project(points)

    def deform(self, start: int = 0, stop: int | None = None) -> tuple[F64, F64]:
        """Deform output frames ``start:stop`` in one ``solve_many`` call.

        Returns
        -------
        vertices : (n, V, 2) float array
            ``D`` per frame, picture pixels.
        vertices_3d : (n, V, 3) float array
            The lifted 3D vertex positions (targets and depth order).
        """
        X = self.poses[start:stop]
        lifted = self._builder.lift(X)
        handles = self.handle_targets(X)
        if self.deformer == "asap":
            vertices = self._deformer().solve_many(handles, self.targets(X, lifted))
        else:
            vertices = self._deformer().solve_many(handles)
        if self.untangle and len(vertices):
            if self._untangler is None:
                c = self.character
                self._untangler = Untangler(c.start_vertices, c.triangles, c.handle_indices)
            vertices, stats = self._untangler.apply(vertices)
            first = int(np.arange(self.n_frames)[start:stop][0])
            self.fold_stats.update(
                {first + i: (int(a), int(b)) for i, (a, b) in enumerate(stats[:, :2].tolist())}
            )
        return vertices, lifted

    def targets(self, poses: F64, lifted: F64 | None = None) -> F64:
        """The guarded ASAP targets ``f'`` of some poses (paper §7).

        Inflated targets, else the flat template's, else the rest triangle
        (:func:`~charanim.animate.targets.guard_targets`), allowing for each triangle's
        change of depth against ``T_o``.

        Parameters
        ----------
        poses : (F, J, 3) float array
        lifted : (F, V, 3) float array, optional
            ``TargetBuilder.lift(poses)`` when already at hand.

        Returns
        -------
        (F, T, 3, 2) float array
            Picture pixels.
        """
        b, tris = self._builder, self.character.triangles
        if lifted is None:
            lifted = b.lift(poses)
        targets = b.project(lifted)[:, tris]
        flat = b.project(b.lift(poses, flat=True))[:, tris] if self._inflated else None
        expected = (self._start_depth / b.depth(lifted)[:, tris].mean(axis=-1)) ** 2
        return guard_targets(targets, self._rest_triangles, flat, expected=expected)

    def _chunks(self, chunk: int = CHUNK) -> Iterator[tuple[F64, F64]]:
        for start in range(0, self.n_frames, chunk):
            yield self.deform(start, start + chunk)

    def meshes(self) -> AnimationMeshes:
        """Deform every frame (no drawing) and return the meshes with their depth order."""
        parts = list(self._chunks())
        vertices = np.concatenate([p[0] for p in parts])
        lifted = np.concatenate([p[1] for p in parts])
        z = self._builder.depth(lifted)
        joints = self._builder.project(self.poses)
        return AnimationMeshes(
            vertices=vertices,
            joints=joints,
            vertices_3d=lifted,
            triangle_depth=self._order.triangle_depth(z),
            layer_order=self._order.layer_order(z),
            fps=self.fps,
            scale=self.scale.copy(),
        )

    # -- drawing -----------------------------------------------------------------------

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

    def frame(self, index: int) -> NDArray[np.uint8]:
        """Deform and draw output frame ``index`` alone, ``(H, W, 4)`` uint8 (to sample a
        few frames of a long animation: a gallery strip, a measure)."""
        i = int(index)
        if not 0 <= i < self.n_frames:
            raise InputError(f"frame {index} is outside the animation's 0..{self.n_frames - 1}")
        vertices, lifted = self.deform(i, i + 1)
        return self.draw(vertices[0], self._builder.depth(lifted)[0], i)

    def draw(self, vertices: F64, vertex_depth: F64, frame: int = 0) -> NDArray[np.uint8]:
        """Draw one frame from its ``(V, 2)`` picture-pixel vertices and ``(V,)`` depths
        (over output frame ``frame``'s view of the background, where it moves)."""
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
        pos = np.ascontiguousarray((vertices + 0.5) * self.scale - 0.5, dtype=np.float32)
        tri_depth = self._order.triangle_depth(vertex_depth)
        layer_depth = [
            np.ascontiguousarray(tri_depth[:, idx], dtype=np.float32)
            for idx in self._order.layer_triangles
        ]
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

    def _background_canvas(self) -> tuple[NDArray[np.uint8], F64]:
        """The background extended as far as the views reach, and the offset (x, y) of
        the picture's pixel (0, 0) in it."""
        if self._canvas is None:
            from charanim.animate.framing import MAX_ZOOM, extended_background

            assert self.background_view is not None
            c = self.character
            w, h = c.width, c.height
            M = self.background_view
            corners = np.array([[-0.5, -0.5], [w - 0.5, -0.5], [-0.5, h - 0.5], [w - 0.5, h - 0.5]])
            # Invert u -> s u + t for the output's corners: where each view looks.
            s = M[:, 0, 0][:, None, None]
            u = (corners[None] - M[:, None, :, 2]) / s
            lo, hi = u.reshape(-1, 2).min(axis=0), u.reshape(-1, 2).max(axis=0)
            limit = MAX_ZOOM * max(w, h)
            left = int(np.ceil(np.clip(-lo[0], 0, limit)))
            top = int(np.ceil(np.clip(-lo[1], 0, limit)))
            right = int(np.ceil(np.clip(hi[0] - (w - 1), 0, limit)))
            bottom = int(np.ceil(np.clip(hi[1] - (h - 1), 0, limit)))
            canvas = extended_background(c.background, (left, top, right, bottom))
            self._canvas = (np.ascontiguousarray(canvas), np.array([left, top], np.float64))
        return self._canvas

    def _over_background(self, frame: NDArray[np.uint8], index: int) -> NDArray[np.uint8]:
        """A transparent frame of the figure laid over this frame's view of the background."""
        import cv2

        canvas, origin = self._background_canvas()
        assert self.background_view is not None
        M = self.background_view[index]
        sx, sy = self.scale
        # canvas pixel v -> picture pixel u = v - origin -> view s u + t -> output pixels
        # (o + 0.5) = (view + 0.5) * scale.
        A = np.zeros((2, 3))
        A[0, 0], A[1, 1] = M[0, 0] * sx, M[1, 1] * sy
        A[0, 2] = sx * (M[0, 2] - M[0, 0] * origin[0] + 0.5) - 0.5
        A[1, 2] = sy * (M[1, 2] - M[1, 1] * origin[1] + 0.5) - 0.5
        w, h = self.size
        bg = cv2.warpAffine(
            canvas, A, (w, h), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE
        )
        alpha = frame[..., 3].astype(np.float32) * np.float32(1 / 255)
        out = np.empty((h, w, 4), dtype=np.uint8)
        out[..., :3] = cv2.blendLinear(
            np.ascontiguousarray(frame[..., :3]),
            np.ascontiguousarray(bg[..., :3]),
            alpha,
            1 - alpha,
        )
        out[..., 3] = 255
        return out

    def _chunks_ahead(self) -> Iterator[tuple[F64, F64]]:
        # The next chunk is deformed in a worker thread while this one is drawn.
        return ahead(self._chunks(), DEFORM_AHEAD, name="charanim-deform")

    def __iter__(self) -> Iterator[NDArray[np.uint8]]:
        first = 0
        for vertices, lifted in self._chunks_ahead():
            yield from self._draw_chunk("render", vertices, self._builder.depth(lifted), first)
            first += len(vertices)

    def yuv420p_frames(
        self, padding: tuple[int, int, int] | None = None
    ) -> Iterator[NDArray[np.uint8]]:
        """The frames as the video encoders take them: planar YUV 4:2:0, BT.709 limited range.

        The renderer converts each frame itself (:meth:`charanim.render.Renderer.render_yuv420p`),
        which is how :func:`charanim.video.write_video` writes an opaque animation to MP4 or
        WebM without an RGBA copy and a colour conversion per frame.

        Parameters
        ----------
        padding : (r, g, b), optional
            For an odd width or height: pad each frame to even with one column on the right
            and/or one row at the bottom of this colour, as an MP4 stores an odd-sized frame
            (:func:`charanim.video.open_writer`). The renderer draws the padding (an opaque
            quad over the layers, on a canvas one pixel larger), so the frame is converted
            in the renderer like an even-sized one. Ignored for an even size.

        Yields
        ------
        (3 * H' // 2, W') uint8 array
            Luma rows, then the Cb and Cr planes; ``W'``, ``H'`` the size, padded to even.

        Raises
        ------
        InputError
            The animation is transparent (4:2:0 has no alpha) or its size is odd and no
            ``padding`` is given.
        """
        w, h = self.size
        if self.transparent:
            raise InputError("a transparent animation has no yuv420p frames: they carry no alpha")
        if (w % 2 or h % 2) and padding is None:
            raise InputError(
                f"yuv420p frames need an even width and height, not {w}x{h} (or a padding colour)"
            )
        colour = None if padding is None else colour3(padding)
        first = 0
        for vertices, lifted in self._chunks_ahead():
            depth = self._builder.depth(lifted)
            yield from self._draw_chunk("render_yuv420p", vertices, depth, first, colour)
            first += len(vertices)

    def rig(self, path: str | os.PathLike[str]) -> RigReport:
        """Write the animated layered mesh as a ``charanim.rig/1`` JSON with one texture
        per layer beside it (:func:`charanim.rig.animation_rig`), for a game engine.

        Parameters
        ----------
        path : path-like
            The ``.json`` file; the layer textures are written beside it.

        Returns
        -------
        RigReport
            ``path`` and the numbers of frames, vertices, triangles and layers written.
        """
        from charanim.rig import animation_rig

        return animation_rig(path, self)

    def __repr__(self) -> str:
        w, h = self.size
        return f"Animation({self.n_frames} frames at {self.fps:g} fps, {w}x{h}, {self.deformer})"
