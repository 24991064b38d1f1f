"""Every bad input to the triangulation is a charanim error with a message naming it."""

from __future__ import annotations

import re

import numpy as np
import pytest

from charanim.errors import GeometryError, InputError
from charanim.mesh import Layer, triangulate, triangulate_layers

SQUARE = np.array([[0, 0], [4, 0], [4, 4], [0, 4]], dtype=float)


@pytest.mark.parametrize(
    ("outline", "message"),
    [
        (
            [[0, 0], [1, 1], [1, 0], [0, 1]],
            "outline[0] intersects itself: outline[0] edge 0-1 and outline[0] edge 2-3 cross",
        ),
        ([[0, 0], [1, 0]], "outline[0] has 2 distinct points; a polygon needs at least 3"),
        ([[0, 0], [1, 0], [1, 0], [0, 0]], "outline[0] has 2 distinct points"),
        (
            [[0, 0], [1, 1], [2, 2], [3, 3]],
            "outline[0] has zero area (all its points are collinear)",
        ),
        ([[0, 0], [2, 0], [4, 0], [3, 0], [2, 2]], "outline[0] intersects itself"),
        ([[0, 0], [2, 0], [1, 1], [2, 2], [0, 2], [1, 1]], "are the same point"),
    ],
)
def test_bad_outlines(outline: list[list[float]], message: str) -> None:
    with pytest.raises(GeometryError, match=re.escape(message)):
        triangulate(np.array(outline, dtype=float))


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"holes": [[[5, 5], [6, 5], [6, 6]]]}, "holes[0] is not inside the outline"),
        ({"holes": [[[3, 1], [5, 1], [5, 2]]]}, "and holes[0] edge"),
        ({"points": [[5, 1]]}, "points[0] = [5.0, 1.0] lies outside the outline"),
        ({"points": [[4, 1]]}, "points[0] lies on outline[0] edge 1-2"),
        ({"points": [[4, 4]]}, "outline[0][2] and points[0] are the same point"),
        (
            {"holes": [[[1, 1], [2, 1], [2, 2]]], "points": [[1.8, 1.2]]},
            "points[0] = [1.8, 1.2] lies inside holes[0]",
        ),
        (
            {"points": [[1, 1], [3, 3], [1, 3], [3, 1]], "segments": [[0, 1], [2, 3]]},
            "segments[0] and segments[1] cross",
        ),
        (
            {"points": [[1, 1], [3, 3], [2, 2], [3.5, 3.5]], "segments": [[0, 1], [2, 3]]},
            "segments[0] and segments[1] overlap",
        ),
        (
            {"points": [[1, 1], [3, 3], [2, 2]], "segments": [[0, 1]]},
            "points[2] lies on segments[0]",
        ),
    ],
)
def test_bad_holes_points_segments(kwargs: dict, message: str) -> None:
    with pytest.raises(GeometryError, match=re.escape(message)):
        triangulate(SQUARE, **kwargs)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"points": [[1, 1]], "segments": [[0, 3]]}, "refers to a point that does not exist"),
        (
            {"points": [[1, 1], [2, 1]], "segments": [[0, 1], [1, 0]]},
            "segments[1] repeats segments[0]",
        ),
        ({"points": [[1, 1], [2, 1]], "segments": [[0, -1]]}, "segments has a negative index"),
        (
            {"points": [[1, 1], [2, 1]], "segments": [[0.0, 1.0]]},
            "segments must be an integer array",
        ),
        ({"points": [[1, 1, 1]]}, "points must have shape (N, 2), got (1, 3)"),
        ({"min_angle_deg": 50}, "min_angle_deg must be between 0 and 35"),
        ({"max_area": -1.0}, "max_area must be positive and finite, got -1"),
        ({"max_vertices": 2}, "max_vertices = 2 is below the number of input points (4)"),
        ({"max_vertices": 0}, "max_vertices must be a positive integer"),
        ({"points": [[np.nan, 1]]}, "points[0] is not finite: [NaN, 1.0]"),
    ],
)
def test_bad_inputs(kwargs: dict, message: str) -> None:
    with pytest.raises(InputError, match=re.escape(message)):
        triangulate(SQUARE, **kwargs)


def test_non_finite_and_malformed_outlines() -> None:
    with pytest.raises(InputError, match=re.escape("outline[0][1] is not finite: [inf, 0.0]")):
        triangulate([[0, 0], [np.inf, 0], [0, 1]])
    with pytest.raises(InputError, match=re.escape("outline must have shape (N, 2), got (4, 3)")):
        triangulate(np.zeros((4, 3)))
    with pytest.raises(InputError, match="outline has no polygon"):
        triangulate([])
    with pytest.raises(InputError, match="must be a real numeric array"):
        triangulate([np.array([["a", "b"]] * 3)])


def test_spade_panic_inputs_raise_not_panic() -> None:
    # Crossing constraints make spade's bulk loader panic; the checks turn them into a
    # GeometryError before spade runs. Many crossings at once, near-degenerate too.
    rng = np.random.default_rng(0)
    pts = rng.uniform(0.5, 3.5, size=(40, 2))
    segs = np.arange(40).reshape(20, 2)
    with pytest.raises(GeometryError, match=r"cross|touch|overlap|lies on"):
        triangulate(SQUARE, points=pts, segments=segs)
    # A point a hair off a bone: exact predicates decide, no panic either way.
    eps = np.nextafter(2.0, 3.0)
    pts = np.array([[1.0, 1.0], [3.0, 3.0], [2.0, eps]])
    tri = triangulate(SQUARE, points=pts, segments=[[0, 1]])
    assert tri.vertices.shape[1] == 2


def test_layer_errors_are_prefixed() -> None:
    a = Layer(SQUARE)
    b = Layer([[4, 0], [8, 0], [8, 4], [4, 4], [4, 0]], points=[[9, 9]])
    with pytest.raises(GeometryError, match=re.escape("layers[1]: points[0] = [9.0, 9.0] lies")):
        triangulate_layers([a, b])
    c = Layer([[4, 0], [8, 0], [8, 4], [4 + 1e-12, 4]])
    with pytest.raises(GeometryError, match="nearly coincide"):
        triangulate_layers([a, c])
    with pytest.raises(InputError, match=re.escape("layers[0] must be a Layer, got ndarray")):
        triangulate_layers([SQUARE])
