"""charanim.rig: a charanim.rig/1 JSON written from a small animated mesh and read back."""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import pytest

from charanim.errors import InputError
from charanim.rig import RIG_FORMAT, export_rig, read_rig

TRI = np.array([[0, 1, 2], [1, 3, 2]])
LAYER = np.array([0, 1])
UV = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0], [1.0, 1.0]]) / 3 + 0.1
REST = np.array([[10.0, 10.0], [50.0, 10.0], [10.0, 40.0], [50.0, 40.0]])


def frames(n: int = 5):
    for i in range(n):
        yield REST + np.array([i * 1.234567, -i / 3])


def joints(n: int = 5):
    for i in range(n):
        yield {"head": (30.0 + i / 7, 5.0), "pelvis": np.array([30.0, 35.0 + i])}


def rig(path, **overrides):
    kw = {
        "triangles": TRI,
        "triangle_layer": LAYER,
        "layer_textures": ["layers/body.png", Path("layers/arm.png")],
        "uvs": UV,
        "frames_vertices": frames(),
        "frames_joints": joints(),
        "fps": 24,
        "image_size": (64, 48),
    }
    kw.update(overrides)
    return export_rig(path, **kw)


def test_round_trip(tmp_path):
    path = tmp_path / "char.json"
    report = rig(path)
    assert (report.n_frames, report.n_vertices, report.n_triangles, report.n_layers) == (5, 4, 2, 2)
    assert report.joint_names == ("head", "pelvis")
    data = read_rig(path)
    assert data["format"] == RIG_FORMAT == "charanim.rig/1"
    assert data["fps"] == 24.0 and data["image"] == {"width": 64, "height": 48}
    mesh = data["mesh"]
    assert mesh["triangles"] == TRI.tolist() and mesh["triangle_layer"] == [0, 1]
    assert mesh["layers"] == [
        {"name": "body", "texture": "layers/body.png"},
        {"name": "arm", "texture": "layers/arm.png"},
    ]
    np.testing.assert_allclose(mesh["uvs"], UV, atol=5e-7)
    assert len(data["frames"]) == 5
    for got, verts, js in zip(data["frames"], frames(), joints(), strict=True):
        np.testing.assert_allclose(got["vertices"], verts, atol=0.005 + 1e-9)
        assert set(got["joints"]) == {"head", "pelvis"}
        for name, xy in js.items():
            np.testing.assert_allclose(got["joints"][name], xy, atol=0.005 + 1e-9)
    assert os.listdir(tmp_path) == ["char.json"]


def test_positions_rounded_to_a_hundredth_of_a_pixel(tmp_path):
    path = tmp_path / "r.json"
    rig(path, frames_vertices=[REST + 1 / 3], frames_joints=[{"a": (2 / 3, 1e-9)}])
    data = json.loads(path.read_text())
    assert data["frames"][0]["vertices"][0] == [10.33, 10.33]
    assert data["frames"][0]["joints"] == {"a": [0.67, 0.0]}
    assert "0.333" not in path.read_text()


def test_layer_names_and_no_joints(tmp_path):
    rig(
        tmp_path / "r.json",
        layer_names=["torso", "left arm"],
        frames_vertices=[REST],
        frames_joints=[{}],
    )
    data = read_rig(tmp_path / "r.json")
    assert [la["name"] for la in data["mesh"]["layers"]] == ["torso", "left arm"]
    assert data["frames"][0]["joints"] == {}


@pytest.mark.parametrize(
    ("overrides", "match"),
    [
        ({"fps": 0}, r"fps must be a finite number > 0, got 0"),
        ({"fps": float("nan")}, r"fps must be a finite number > 0, got nan"),
        ({"image_size": (0, 4)}, r"image_size must be at least 1x1, got 0x4"),
        ({"image_size": None}, r"image_size must be \(width, height\) integers, got None"),
        ({"layer_textures": []}, r"layer_textures: expected a non-empty list of texture paths"),
        ({"layer_names": ["a"]}, r"layer_names: expected 2 strings, one per layer texture"),
        ({"uvs": UV[:, :1]}, r"uvs: expected shape \(N, 2\), got \(4, 1\)"),
        ({"uvs": UV[:2]}, r"uvs: a mesh needs at least 3 vertices, got 2"),
        ({"uvs": UV * np.nan}, r"uvs: holds NaN or infinite values"),
        ({"triangles": TRI.astype(float)}, r"triangles: expected integers, got float64"),
        ({"triangles": TRI[:, :2]}, r"triangles: expected shape \(2, 3\), got \(2, 2\)"),
        (
            {"triangles": TRI + 2},
            r"triangles: values must be in \[0, 4\) \(the number of vertices\)",
        ),
        ({"triangles": TRI[:0]}, r"triangles: the mesh has no triangles"),
        ({"triangle_layer": LAYER[:1]}, r"triangle_layer: expected shape \(2\), got \(1,\)"),
        ({"triangle_layer": LAYER + 1}, r"triangle_layer: values must be in \[0, 2\)"),
        ({"frames_vertices": [], "frames_joints": []}, r"r\.json: no frames; nothing was written"),
        ({"frames_vertices": frames(3)}, r"different lengths \(one ends at frame 3\)"),
        ({"frames_joints": joints(2)}, r"different lengths \(one ends at frame 2\)"),
        ({"frames_vertices": [REST[:3]] * 5}, r"frame 0 vertices: expected shape \(4, 2\)"),
        ({"frames_vertices": [REST, REST * np.inf]}, r"frame 1 vertices: holds NaN or infinite"),
        (
            {"frames_joints": [{"a": (1, 2)}, {"b": (1, 2)}], "frames_vertices": [REST] * 2},
            r"frame 1: joints differ from the first frame's \(a, b\)",
        ),
        ({"frames_joints": [[(1, 2)]] * 5}, r"frame 0: joints must be a dict name -> \(x, y\)"),
        ({"frames_joints": [{"a": (1, 2, 3)}] * 5}, r"frame 0 joints: expected shape \(1, 2\)"),
    ],
)
def test_bad_input_leaves_the_old_file(tmp_path, overrides, match):
    path = tmp_path / "r.json"
    path.write_text("old")
    with pytest.raises(InputError, match=match):
        rig(path, **overrides)
    assert path.read_text() == "old"
    assert os.listdir(tmp_path) == ["r.json"]


def test_interrupted_frames_leave_nothing(tmp_path):
    def dying():
        yield REST
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        rig(tmp_path / "r.json", frames_vertices=dying())
    assert os.listdir(tmp_path) == []


def test_output_location_and_reading_errors(tmp_path):
    with pytest.raises(InputError, match=r"the output folder .*nowhere does not exist"):
        rig(tmp_path / "nowhere" / "r.json")
    with pytest.raises(InputError, match=r"r\.json: is a folder; give a \.json file name"):
        (tmp_path / "r.json").mkdir()
        rig(tmp_path / "r.json")
    (tmp_path / "x.json").write_text('{"format": "other"}')
    with pytest.raises(InputError, match=r"x\.json: not a charanim\.rig/1 file"):
        read_rig(tmp_path / "x.json")
    (tmp_path / "y.json").write_text("{")
    with pytest.raises(InputError, match=r"y\.json: not a readable JSON file"):
        read_rig(tmp_path / "y.json")
