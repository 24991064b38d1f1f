"""Layered templates: stitched layers, per-vertex layer lists, save/load."""

from __future__ import annotations

import itertools
import re
from pathlib import Path

import numpy as np
import pytest

from charanim.errors import GeometryError, InputError
from charanim.mesh import Layer, LayeredMesh, triangulate_layers
from meshcheck import signed_areas


def torso_and_arm() -> list[Layer]:
    """A torso and an arm overlapping it at the shoulder; they share the edge
    (30,40)-(40,40) and the vertex (40,30); the arm has a bone."""
    torso = Layer([[0, 0], [40, 0], [40, 30], [40, 40], [30, 40], [0, 40]], name="body")
    arm = Layer(
        [[30, 40], [32, 32], [40, 30], [80, 30], [80, 40], [40, 40]],
        points=[[36, 36], [55, 35], [76, 35]],
        segments=[[0, 1], [1, 2]],
        name="arm",
    )
    return [torso, arm]


@pytest.mark.parametrize("max_area", [5.0, 0.2])
def test_layers_are_stitched(max_area: float) -> None:
    lt = triangulate_layers(torso_and_arm(), min_angle_deg=20, max_area=max_area)
    m = lt.mesh
    assert lt.refinement_complete and not lt.constraints_kept
    assert m.layer_names == ("body", "arm") and m.n_layers == 2
    v = m.vertices
    assert (signed_areas(v, m.triangles) > 0).all()
    # Each layer covers exactly its region.
    assert signed_areas(v, m.layer_triangles(0)).sum() == pytest.approx(1600 - 0, rel=1e-9)
    arm_area = 0.5 * abs(
        np.sum(
            (r := np.array([[30, 40], [32, 32], [40, 30], [80, 30], [80, 40], [40, 40]]))[:, 0]
            * np.roll(r[:, 1], -1)
            - np.roll(r[:, 0], -1) * r[:, 1]
        )
    )
    assert signed_areas(v, m.layer_triangles(1)).sum() == pytest.approx(arm_area, rel=1e-9)
    # Shared inputs are one vertex; no other coincident vertices.
    assert lt.input_index[0][4] == lt.input_index[1][0]  # (30, 40)
    assert lt.input_index[0][2] == lt.input_index[1][2]  # (40, 30)
    assert lt.input_index[0][3] == lt.input_index[1][5]  # (40, 40)
    d = np.linalg.norm(v[:, None] - v[None], axis=-1) if len(v) < 4000 else None
    if d is not None:
        np.fill_diagonal(d, np.inf)
        assert d.min() > 1e-9
    # Vertices of both layers: exactly those on the shared edge, plus (40, 30).
    mask = m.layer_mask()
    both = v[mask.all(axis=1)]
    on_edge = (both[:, 1] == 40) & (both[:, 0] >= 30) & (both[:, 0] <= 40)
    assert (on_edge | np.all(both == [40, 30], axis=1)).all() and on_edge.sum() >= 3
    # The shared edge is split identically: its sub-edges exist in both layers.
    xs = np.sort(both[on_edge][:, 0])
    for layer in (0, 1):
        t = m.layer_triangles(layer)
        e = np.sort(np.concatenate([t[:, [0, 1]], t[:, [1, 2]], t[:, [2, 0]]]), axis=1)
        keys = {tuple(p) for p in e.tolist()}
        idx = {tuple(p): i for i, p in enumerate(v.tolist())}
        for x0, x1 in itertools.pairwise(xs):
            a, b = sorted((idx[(x0, 40.0)], idx[(x1, 40.0)]))
            assert (a, b) in keys
    # CSR and mask agree.
    for k in range(0, len(v), max(1, len(v) // 50)):
        assert m.vertex_layers(k).tolist() == np.flatnonzero(mask[k]).tolist()
    assert len(lt.segment_vertices[1]) == 2


def test_save_load_round_trip(tmp_path: Path) -> None:
    m = LayeredMesh.from_layers(torso_and_arm(), max_area=20.0)
    m.set_attribute("depth", np.arange(m.num_vertices, dtype=float))
    m.save(tmp_path / "char.npz")
    back = LayeredMesh.load(tmp_path / "char.npz")
    names = ("vertices", "triangles", "triangle_layer", "vertex_layer_offsets", "vertex_layer_ids")
    for name in names:
        assert np.array_equal(getattr(back, name), getattr(m, name)), name
    assert back.layer_names == m.layer_names
    assert np.array_equal(back.attributes["depth"], m.attributes["depth"])


def test_layered_mesh_validation(tmp_path: Path) -> None:
    v = np.array([[0, 0], [1, 0], [0, 1], [5, 5]], dtype=float)
    with pytest.raises(GeometryError, match=re.escape("triangles[0] = [0, 2, 1] has non-positive")):
        LayeredMesh(v[:3], [[0, 2, 1]])
    with pytest.raises(GeometryError, match="vertex 3 is used by no triangle"):
        LayeredMesh(v, [[0, 1, 2]])
    with pytest.raises(InputError, match=re.escape("triangles[0] refers to vertex 7")):
        LayeredMesh(v, [[0, 1, 7]])
    with pytest.raises(InputError, match=re.escape("triangle_layer[0] = 3 is not below")):
        LayeredMesh(v[:3], [[0, 1, 2]], [3], n_layers=2)
    with pytest.raises(InputError, match=re.escape("triangle_layer must have shape (1,)")):
        LayeredMesh(v[:3], [[0, 1, 2]], [0, 0])
    m = LayeredMesh(v[:3], [[0, 1, 2]])
    with pytest.raises(InputError, match="attribute 'depth' must be a float array of shape"):
        m.set_attribute("depth", [1.0])
    (tmp_path / "bad.npz").write_bytes(b"nope")
    with pytest.raises(InputError, match="cannot read a layered mesh"):
        LayeredMesh.load(tmp_path / "bad.npz")


def test_side_by_side_layers_share_the_seam() -> None:
    left = Layer([[0, 0], [20, 0], [20, 7], [20, 20], [0, 20]])
    right = Layer([[20, 0], [40, 0], [40, 20], [20, 20], [20, 7]])
    lt = triangulate_layers([left, right], min_angle_deg=25, max_area=2.0)
    m = lt.mesh
    seam = m.vertices[:, 0] == 20
    assert seam.sum() > 3
    assert m.layer_mask()[seam].all()
    assert not m.layer_mask()[~seam].all(axis=1).any()
