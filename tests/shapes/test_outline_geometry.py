"""The outline geometry of :mod:`charanim.shapes.fit` against the all-pairs tests it replaced.

Crossing edges are found by a sweep over bounding boxes and outline distances chunk by
chunk; both must give, to the bit, what the all-pairs
:func:`charanim.shapes.templates._cross_pairs` and
:func:`charanim.shapes.templates.segment_distance` give.
"""

from __future__ import annotations

import numpy as np
import pytest

from charanim.mesh import LayeredMesh
from charanim.shapes import fit_shape
from charanim.shapes.fit import _crossing_edges, _outline_distance, inflation_weights
from charanim.shapes.templates import _cross_pairs, segment_distance


def _all_pairs_crossing_edges(ring: np.ndarray) -> np.ndarray:
    n = len(ring)
    i = np.arange(n)
    adjacent = (np.abs(i[:, None] - i[None]) <= 1) | (np.abs(i[:, None] - i[None]) == n - 1)
    b = np.roll(ring, -1, axis=0)
    return np.flatnonzero((_cross_pairs(ring, b, ring, b) & ~adjacent).any(axis=1))


def _rings(seed: int):
    rng = np.random.default_rng(seed)
    for trial in range(120):
        n = int(rng.integers(3, 300))
        t = np.sort(rng.uniform(0, 2 * np.pi, n))
        r = 50 + rng.normal(0, (0.5, 3.0, 20.0)[trial % 3], n)
        ring = np.stack([r * np.cos(t), r * np.sin(t)], axis=1)
        if trial % 4 == 0:
            ring = np.round(ring)  # collinear runs, touching and repeated points
        if trial % 5 == 0:
            ring[:, 0] = np.round(ring[:, 0] / 10)  # many edges with the same x
        yield ring


def test_crossing_edges_are_the_all_pairs_ones():
    found = 0
    for ring in _rings(7):
        want = _all_pairs_crossing_edges(ring)
        np.testing.assert_array_equal(_crossing_edges(ring), want)
        found += len(want) > 0
    assert found > 20  # the noisier rings do cross themselves


def test_crossing_edges_of_a_figure_eight_and_a_square():
    eight = np.array([[0, 0], [2, 2], [2, 0], [0, 2]], dtype=float)
    np.testing.assert_array_equal(_crossing_edges(eight), [0, 2])
    square = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], dtype=float)
    assert _crossing_edges(square).size == 0


@pytest.mark.parametrize("n_segments", [1, 3, 257])
def test_outline_distance_is_segment_distance(n_segments):
    rng = np.random.default_rng(n_segments)
    p = rng.uniform(0, 100, (1300, 2))
    a = rng.uniform(0, 100, (n_segments, 2))
    b = a + rng.normal(0, 4, a.shape)
    b[0] = a[0]  # a segment that is a point
    want = segment_distance(p, a, b).min(axis=1)
    np.testing.assert_array_equal(_outline_distance(p, a, b), want)
    np.testing.assert_array_equal(_outline_distance(p, a, b, chunk=7), want)


def test_inflation_of_a_fitted_character_is_unchanged(bundled):
    pic, joints, fit, start_pose, mask = bundled("ad_char1")
    shape = fit_shape(pic, joints, fit, start_pose, mask=mask)
    v = shape.rest_vertices
    mesh = LayeredMesh(v, shape.triangles, shape.triangle_layer, layer_names=shape.layer_names)
    layer_mask = mesh.layer_mask()
    handles = np.concatenate([shape.joint_vertex, shape.bone_vertex])
    got = inflation_weights(v, shape.outline, layer_mask, handles)
    np.testing.assert_array_equal(got, shape.inflation)
    # The inflation as it was computed before: all vertex-segment pairs at once.
    want = np.zeros(len(v))
    for k, loop in enumerate(shape.outline):
        verts = np.flatnonzero(layer_mask[:, k])
        d = segment_distance(v[verts], v[loop], v[np.roll(loop, -1)]).min(axis=1)
        dist = np.zeros(len(v))
        dist[verts] = d
        hk = handles[layer_mask[handles, k]]
        near = np.argmin(np.linalg.norm(v[verts][:, None] - v[hk][None], axis=2), axis=1)
        w = np.maximum(dist[hk][near], 1e-9)
        dd = np.minimum(d, w)
        want[verts] = np.maximum(want[verts], np.sqrt(dd * (2 * w - dd)))
    np.testing.assert_array_equal(got, want)
    assert want.max() > 5.0  # a real character's limbs are inflated by pixels
