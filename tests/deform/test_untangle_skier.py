"""The fold repair on the frames of a real character where local vertex moves alone got
stuck: the skier photo (``photo_skier_coco785``) with the zombie walk and the dance
(every second frame, in place, ``keep_heading``), as ``tests/animate/test_folds.py``
animates them. At its left shoulder, when the arms point at the camera, and at its left
hip in the dance, whole stars collapse to a few pixels around their handles; every vertex
of a folded triangle had its neighbours folded too, so no single move had room, and the
local moves left 1-4 visible folds in each of these frames. The fallback re-places such a
region jointly (the foldover-free energy of Garanzha et al. 2021, in
``rust/charanim-core/src/deform/foldfree.rs``).

``data/skier_folds.npz`` holds the prepared mesh (``T_o``, its triangles and handles) and
the deformer's frames before repair; ``python tests/deform/test_untangle_skier.py``
writes it again from the bundled data. Orientation is checked in numpy
(``tests/meshcheck.py``), independently of the Rust code."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from charanim.deform import Untangler
from meshcheck import oriented_ratio, signed_areas

DATA = Path(__file__).parent / "data" / "skier_folds.npz"
# (clip, output frame) pairs the local moves left folded.
FRAMES = [
    ("zombie_walk_fair", 23),
    ("zombie_walk_fair", 45),
    ("zombie_walk_fair", 91),
    ("dance_rokoko_jesse", 23),
    ("dance_rokoko_jesse", 126),
    ("dance_rokoko_jesse", 416),
]


@pytest.fixture(scope="module")
def skier():
    with np.load(DATA) as d:
        return {k: d[k] for k in d.files}


def rings_around(tris, seed, k):
    """(V,) bool: the vertices within ``k`` rings of the vertices ``seed`` (bool)."""
    near = seed.copy()
    for _ in range(k):
        near[tris[near[tris].any(axis=1)].ravel()] = True
    return near


@pytest.mark.parametrize("i", range(len(FRAMES)), ids=[f"{c}-{f}" for c, f in FRAMES])
def test_stuck_folds_are_mended(skier, i):
    rest, tris, handles = skier["start"], skier["triangles"], skier["handles"]
    raw = skier["frames"][i]
    before = oriented_ratio(raw, rest, tris)
    assert (before <= 0).any()
    out, stats = Untangler(rest, tris, handles).apply(raw)
    after = oriented_ratio(out, rest, tris)
    # Every triangle has its rest orientation, with more than the trigger's area.
    assert after.min() > 1e-3, (int((after <= 1e-3).sum()), float(after.min()))
    assert stats[0] == (before <= 1e-3).sum() and stats[1] == 0
    # The handles have not moved, bit for bit.
    np.testing.assert_array_equal(out[handles], raw[handles])
    # Moves stay within 0.85 of each vertex's longest rest edge per axis,
    # scaled with the frame (the fallback's budget; the local moves keep to half).
    edges = np.concatenate([tris[:, [0, 1]], tris[:, [1, 2]], tris[:, [2, 0]]])
    length = np.linalg.norm(rest[edges[:, 0]] - rest[edges[:, 1]], axis=1)
    reach = np.zeros(len(rest))
    np.maximum.at(reach, edges[:, 0], length)
    np.maximum.at(reach, edges[:, 1], length)
    scale = np.sqrt(np.abs(signed_areas(raw, tris)).sum() / np.abs(signed_areas(rest, tris)).sum())
    assert (np.abs(out - raw).max(axis=1) <= 0.85 * reach * scale * (1 + 1e-12)).all()
    # Vertices more than three rings from the deformer's folds are where it put them
    # (the local moves stay within a ring of the folds, the fallback two rings further).
    folded_v = np.zeros(len(rest), dtype=bool)
    folded_v[tris[before <= 1e-3].ravel()] = True
    far = ~rings_around(tris, folded_v, 3)
    np.testing.assert_array_equal(out[far], raw[far])


def test_fold_free_frames_are_not_touched(skier):
    """The fallback only runs where folds are left: a frame with none comes back bit for
    bit (here the rest mesh itself, and a similarity of it)."""
    rest, tris, handles = skier["start"], skier["triangles"], skier["handles"]
    frames = np.stack([rest, rest @ [[0.6, 0.8], [-0.8, 0.6]] * 0.7 + [3.0, -2.0]])
    out, stats = Untangler(rest, tris, handles).apply(frames)
    np.testing.assert_array_equal(out, frames)
    assert (stats == 0).all()


def _write() -> None:  # pragma: no cover - regenerates DATA from the bundled files
    from charanim import data
    from charanim.animate import animate
    from charanim.motion import load_motion
    from charanim.prepare import prepare_character

    name = "photo_skier_coco785"
    mask = data.character_dir(name) / "mask.png"
    c = prepare_character(
        data.character_picture(name),
        data.character_joints(name),
        load_motion(data.motion_path(data.DEFAULT_MOTION)),
        mask=mask if mask.is_file() else None,
        progress=False,
    )
    frames = []
    for clip, f in FRAMES:
        kw = dict(frames="::2", fps="clip", in_place=True, keep_heading=True)
        anim = animate(c, load_motion(data.motion_path(clip)), untangle=False, **kw)
        frames.append(anim.meshes().vertices[f])
    np.savez_compressed(
        DATA,
        start=np.asarray(c.start_vertices, dtype=np.float64),
        triangles=np.asarray(c.triangles, dtype=np.int32),
        handles=np.asarray(c.handle_indices, dtype=np.int32),
        frames=np.stack(frames),
    )


if __name__ == "__main__":
    _write()
