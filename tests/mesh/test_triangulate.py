"""Invariants of charanim.triangulate over the shared corpus (tests/corpus.py)."""

from __future__ import annotations

import numpy as np
import pytest

import charanim
from charanim.mesh import Triangulation, triangulate
from corpus import CorpusMesh, circle, make_corpus
from meshcheck import signed_areas


def ring_area(r: np.ndarray) -> float:
    x, y = r[:, 0], r[:, 1]
    return 0.5 * float(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))


def inside(ring: np.ndarray, p: np.ndarray) -> np.ndarray:
    """Even-odd test of many points against one ring (vectorised over points)."""
    a, b = ring, np.roll(ring, -1, axis=0)
    res = np.zeros(len(p), dtype=bool)
    for (ax, ay), (bx, by) in zip(a, b, strict=True):
        straddle = (ay > p[:, 1]) != (by > p[:, 1])
        with np.errstate(divide="ignore", invalid="ignore"):
            x = ax + (p[:, 1] - ay) * (bx - ax) / (by - ay)
        res ^= straddle & (p[:, 0] < x)
    return res


def min_angles(v: np.ndarray, t: np.ndarray) -> np.ndarray:
    p = v[t]  # (T, 3, 2)
    u = np.roll(p, -1, axis=1) - p
    w = np.roll(p, 1, axis=1) - p
    cross = np.abs(u[..., 0] * w[..., 1] - u[..., 1] * w[..., 0])
    dot = (u * w).sum(-1)
    return np.degrees(np.arctan2(cross, dot)).min(axis=1)


def edge_set(t: np.ndarray) -> set[tuple[int, int]]:
    e = np.concatenate([t[:, [0, 1]], t[:, [1, 2]], t[:, [2, 0]]])
    e.sort(axis=1)
    return set(map(tuple, np.unique(e, axis=0).tolist()))


def check(m: CorpusMesh, tri: Triangulation | None = None) -> None:
    v, t, r = m.vertices, m.triangles, m.region
    assert v.dtype == np.float64 and v.shape[1] == 2 and v.flags.c_contiguous
    assert t.dtype == np.int64 and t.shape[1] == 3
    area = signed_areas(v, t)
    assert (area > 0).all(), "a triangle is not counter-clockwise"
    assert np.array_equal(np.unique(t), np.arange(len(v))), "unused vertex"
    inputs = np.concatenate([*r.outline, *r.holes, r.points])
    assert np.array_equal(v[: len(inputs)], inputs), "input points are not the first vertices"
    g = v[t].mean(axis=1)
    assert np.logical_or.reduce([inside(o, g) for o in r.outline]).all()
    for h in r.holes:
        assert not inside(h, g).any()
    expected = sum(abs(ring_area(o)) for o in r.outline) - sum(abs(ring_area(h)) for h in r.holes)
    assert area.sum() == pytest.approx(expected, rel=1e-9)
    if r.max_area is not None:
        assert area.max() <= r.max_area * (1 + 1e-12)
    assert min_angles(v, t).min() >= r.min_angle_deg - 1e-6


@pytest.mark.parametrize("name", list(make_corpus()))
def test_corpus_invariants(mesh_corpus: dict[str, CorpusMesh], name: str) -> None:
    check(mesh_corpus[name])


def test_corpus_sizes(mesh_corpus: dict[str, CorpusMesh]) -> None:
    sizes = [len(m.vertices) for m in mesh_corpus.values()]
    assert min(sizes) < 500 and max(sizes) > 15_000


def test_bones_are_chains_of_edges() -> None:
    m = make_corpus()["humanoid"]
    r = m.region
    tri = triangulate(r.outline, points=r.points, segments=r.segments, max_area=r.max_area)
    edges = edge_set(tri.triangles)
    n_rings = len(r.outline[0])
    assert len(tri.segment_vertices) == len(r.segments)
    for (a, b), chain in zip(r.segments, tri.segment_vertices, strict=True):
        assert chain[0] == n_rings + a and chain[-1] == n_rings + b
        pairs = np.sort(np.stack([chain[:-1], chain[1:]], 1), axis=1)
        assert set(map(tuple, pairs.tolist())) <= edges
        pa, pb = tri.vertices[chain[0]], tri.vertices[chain[-1]]
        d = tri.vertices[chain] - pa
        along = d @ (pb - pa) / np.linalg.norm(pb - pa)
        off = np.abs(d[:, 0] * (pb - pa)[1] - d[:, 1] * (pb - pa)[0]) / np.linalg.norm(pb - pa)
        assert (np.diff(along) > 0).all() and off.max() <= 1e-9 * np.linalg.norm(pb - pa)


def test_result_unpacks_and_is_exported() -> None:
    v, t = charanim.triangulate(circle((0, 0), 1, 12))
    assert v.shape == (len(v), 2) and t.shape == (len(t), 3)
    assert charanim.triangulate is triangulate


def test_vertex_cap() -> None:
    tri = triangulate(circle((0, 0), 10, 64), min_angle_deg=30, max_area=1e-3, max_vertices=500)
    assert len(tri.vertices) <= 500 and not tri.refinement_complete


def test_closing_point_and_duplicates_are_dropped() -> None:
    sq = [[0, 0], [1, 0], [1, 0], [1, 1], [0, 1], [0, 0]]
    tri = triangulate(sq)
    assert tri.input_index.tolist() == [0, 1, 1, 2, 3, 0]
    assert tri.vertices[:4].tolist() == [[0, 0], [1, 0], [1, 1], [0, 1]]


def test_several_outlines_as_ragged_list() -> None:
    rings = [circle((0, 0), 3, 40), circle((10, 0), 2, 30)]
    tri = triangulate(rings, holes=[circle((0, 0), 1, 20)], max_area=0.1)
    expected = sum(ring_area(o) for o in rings) - ring_area(circle((0, 0), 1, 20))
    assert signed_areas(tri.vertices, tri.triangles).sum() == pytest.approx(expected, rel=1e-9)


def test_image_coordinates_orientation() -> None:
    # y down: the outline is given clockwise on screen; triangles still have positive
    # signed area in the given coordinates.
    outline = np.array([[0, 0], [0, 10], [10, 10], [10, 0]], dtype=float)
    tri = triangulate(outline, max_area=1.0)
    assert (signed_areas(tri.vertices, tri.triangles) > 0).all()
