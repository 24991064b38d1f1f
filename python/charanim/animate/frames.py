"""The per-frame driver (paper §7): poses -> handle targets and ``f'`` -> ASAP -> frames.

For every pose ``X_t`` the joints are projected, ``x_i = P X_i``, onto the joint vertices
of ``T_o`` (and the bone vertices onto the projection of ``X_parent + t (X_child -
X_parent)``); the perspectively corrected triangles ``f'`` come from
:class:`~charanim.animate.targets.TargetBuilder`; one prefactored
:class:`~charanim.Deformer` on ``T_o`` solves chunks of frames at once
(:meth:`~charanim.Deformer.solve_many`); the layers are drawn far to near, and within a
layer the parts (trunk, arms, legs) far to near by their bones' depth in the pose, the
triangles of a part by the bones carrying them, then by their own depth from the same 3D
vertex positions (:mod:`charanim.animate.order`).
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from charanim._threads import ahead
from charanim.animate.drawing import Drawing
from charanim.animate.order import DepthOrder, body_parts, layer_offset
from charanim.animate.planes import colour3, yuv420p
from charanim.animate.sides import Sides, map_points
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


class Animation(Drawing, Playback):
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
        Carry the drawn feet by foot frames that turn with the clip's heading
        (:class:`~charanim.animate.targets.TargetBuilder`), and with ``foot_turns`` by the
        clip's feet; False: the shins carry them, as in the paper (measured against the
        shins in docs/fidelity.md, "Root motion, facing and feet").
    foot_turns : (F, 2, 3) float array, optional
        With ``feet``: per frame, the left and right foot's rotation against its flat
        stance, from the clip's toes (:func:`charanim.animate.feet.foot_turns`); without,
        the feet stay flat.
    view : (2, 3) float array, optional
        The output window's similarity (picture pixels to picture-sized output pixels,
        :func:`~charanim.animate.view.fit_view`) the figure is drawn through; the
        background's goes in ``background_view``. Meshes stay in picture pixels.
    sides : Sides, optional
        Per frame, whether the drawing is deformed to the pose with left and right
        exchanged and/or reflected, so that it keeps the side the picture shows where the
        clip turns the figure away from it (:mod:`~charanim.animate.sides`); ``poses`` and
        ``foot_turns`` stay the clip's. Default: the poses as they are.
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
        foot_turns: F64 | None = None,
        view: F64 | None = None,
        sides: Sides | None = None,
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
        if sides is not None and sides.n_frames != len(X):
            raise InputError(f"sides must plan {len(X)} frames, got {sides.n_frames}")
        self.sides: Sides | None = sides if sides is not None and sides.any else None
        self.foot_turns: F64 | None = None
        if foot_turns is not None and feet:
            turns = np.asarray(foot_turns, dtype=np.float64)
            if turns.shape != (len(X), 2, 3) or not np.isfinite(turns).all():
                raise InputError(
                    f"foot_turns must be finite (F, 2, 3) = ({len(X)}, 2, 3), got {turns.shape}"
                )
            self.foot_turns = turns
        #: With ``feet``, the extra handle vertices at the drawn toes
        #: (:meth:`~charanim.animate.targets.TargetBuilder.foot_tips`), placed every frame at
        #: the projection of their foot frame.
        self.foot_handles = (
            self._builder.foot_tips(c.handle_indices) if feet else np.zeros(0, np.int64)
        )
        self._handles = np.concatenate([np.asarray(c.handle_indices, np.int64), self.foot_handles])
        self._order = DepthOrder(
            c.triangles,
            c.triangle_layer,
            c.n_layers,
            len(c.start_vertices),
            layer_offset(c),
            c.vertex_bone_weights,
            *body_parts(c),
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
            bg_view = np.asarray(background_view, dtype=np.float64)
            if bg_view.shape != (len(X), 2, 3) or not np.isfinite(bg_view).all():
                raise InputError(
                    "background_view must be finite (F, 2, 3) = "
                    f"({len(X)}, 2, 3), got {bg_view.shape}"
                )
            self.background_view = bg_view
        self.view: F64 | None = None
        if view is not None:
            fit = np.asarray(view, dtype=np.float64)
            if fit.shape != (2, 3) or not np.isfinite(fit).all():
                raise InputError(f"view must be a finite (2, 3) array, got {fit.shape}")
            self.view = fit
        self._canvas: tuple[NDArray[np.uint8], F64] | None = None
        self._solver: Deformer | None = None
        self._untangler: Untangler | None = None
        self._renderer: Any = None
        self._padded_renderer: tuple[tuple[int, int, int], Any] | None = None
        #: Per deformed frame, filled as frames are deformed: ``{output frame: (folded
        #: before repair, folded after)}`` (triangle counts; "after" is 0 unless a fold
        #: could not be mended locally).
        self.fold_stats: dict[int, tuple[int, int]] = {}
        #: With ``feet``, the output frames drawn with the shins carrying the feet instead,
        #: because the foot frames left folds there that the untangler could not mend.
        self.shin_frames: set[int] = set()
        self._without_feet: Animation | None = None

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
            self._solver = Deformer(c.start_vertices, c.triangles, self._handles)
        return self._solver

    def handle_targets(self, poses: F64, lifted: F64 | None = None) -> F64:
        """``(F, J, 3)`` poses -> ``(F, H, 2)`` handle positions: the projected joints, then
        the projected points ``X_parent + t (X_child - X_parent)`` of the bone vertices
        (``t = bone_vertex_t`` is a parameter along the 3D bone; in ``T_o`` the bone vertex
        sits at the projection of that point in ``X_o``), then with ``feet`` the
        :attr:`foot_handles` at the projection of their lifted positions (``lifted``: the
        poses' ``TargetBuilder.lift``, computed when not given; only poses that are the
        animation's own frames from the first have their foot turns then)."""
        c = self.character
        k = np.asarray(c.bone_vertex_bone, dtype=np.int64)
        t = np.asarray(c.bone_vertex_t, dtype=np.float64)[None, :, None]
        parent, child = poses[:, BONE_PARENT[k]], poses[:, BONE_CHILD[k]]
        points = np.concatenate([poses, parent + t * (child - parent)], axis=1)
        if len(self.foot_handles):
            if lifted is None:
                turns = None if self.foot_turns is None else self.foot_turns[: len(poses)]
                lifted = self._builder.lift(poses, foot_turns=turns)
            points = np.concatenate([points, lifted[:, self.foot_handles]], axis=1)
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
        turns = None if self.foot_turns is None else self.foot_turns[start:stop]
        sides = None if self.sides is None else self.sides.part(start, stop)
        round_ = None
        if sides is not None:  # the drawing keeps its side: deformed to the drawn poses
            X = sides.drawn_poses(X)
            turns = None if turns is None else sides.drawn_foot_turns(turns)
            round_ = sides.turned_round
        lifted = self._builder.lift(X, foot_turns=turns, turned_round=round_)
        handles = self.handle_targets(X, lifted)
        if self.deformer == "asap":
            targets = self.targets(X, lifted, turns, round_)
            vertices = self._deformer().solve_many(handles, targets)
        else:
            vertices = self._deformer().solve_many(handles)
        if self.untangle and len(vertices):
            if self._untangler is None:
                c = self.character
                self._untangler = Untangler(c.start_vertices, c.triangles, self._handles)
            vertices, stats = self._untangler.apply(vertices)
            left = np.flatnonzero(stats[:, 1] > 0)
            if len(left) and self._builder.has_feet:  # those frames as the paper: shins
                vertices, lifted, stats = self._shins(X, left, vertices, lifted, stats)
            first = int(np.arange(self.n_frames)[start:stop][0])
            self.fold_stats.update(
                {first + i: (int(a), int(b)) for i, (a, b) in enumerate(stats[:, :2].tolist())}
            )
            self.shin_frames.update(first + int(i) for i in left)
        if sides is not None and sides.mirrored.any():  # reflected back onto the picture
            m = sides.mirrored
            maps = sides.image_maps(self.character.K, self.character.R)
            vertices = vertices.copy()
            vertices[m] = map_points(maps[m], vertices[m])
            lifted = sides.reflect(lifted)
        return vertices, lifted

    def _shins(self, X: F64, rows: NDArray[np.int64], vertices: F64, lifted: F64, stats):
        """Deform frames ``rows`` of ``X`` again with the shins carrying the feet (an
        Animation without ``feet``), where the foot frames left folds the untangler could
        not mend (see ``shin_frames``)."""
        if self._without_feet is None:
            c = self.character
            self._without_feet = Animation(c, X[:1], self.fps, self.size, deformer=self.deformer)
        plain = self._without_feet
        plain.poses = X[rows]
        again, lifted_again = plain.deform(0, len(rows))
        vertices, lifted, stats = vertices.copy(), lifted.copy(), stats.copy()
        vertices[rows], lifted[rows] = again, lifted_again
        stats[rows, 1] = [plain.fold_stats[i][1] for i in range(len(rows))]  # folds left
        return vertices, lifted, stats

    def targets(
        self,
        poses: F64,
        lifted: F64 | None = None,
        foot_turns: F64 | None = None,
        turned_round: NDArray[np.bool_] | None = None,
    ) -> F64:
        """The guarded ASAP targets ``f'`` of some poses (paper §7).

        Inflated targets, else the flat template's, else the rest triangle
        (:func:`~charanim.animate.targets.guard_targets`), allowing for each triangle's
        change of depth against ``T_o``.

        Parameters
        ----------
        poses : (F, J, 3) float array
        lifted : (F, V, 3) float array, optional
            ``TargetBuilder.lift(poses)`` when already at hand.
        foot_turns : (F, 2, 3) float array, optional
            The feet's turns of these poses (see the class's ``foot_turns``).
        turned_round : (F,) bool array, optional
            Which of these poses read their heading half a turn round
            (:attr:`~charanim.animate.sides.Sides.turned_round`).

        Returns
        -------
        (F, T, 3, 2) float array
            Picture pixels.
        """
        b, tris = self._builder, self.character.triangles
        if lifted is None:
            lifted = b.lift(poses, foot_turns=foot_turns, turned_round=turned_round)
        targets = b.project(lifted)[:, tris]
        flat = None
        if self._inflated:
            lift_flat = b.lift(poses, flat=True, foot_turns=foot_turns, turned_round=turned_round)
            flat = b.project(lift_flat)[:, tris]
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

    def frame(self, index: int) -> NDArray[np.uint8]:
        """Deform and draw output frame ``index`` alone, ``(H, W, 4)`` uint8 (to sample a
        few frames of a long animation: a gallery strip, a measure)."""
        i = int(index)
        if not 0 <= i < self.n_frames:
            raise InputError(f"frame {index} is outside the animation's 0..{self.n_frames - 1}")
        vertices, lifted = self.deform(i, i + 1)
        return self.draw(vertices[0], self._builder.depth(lifted)[0], i)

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
