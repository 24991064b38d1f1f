"""Saving a character folder and loading it back: round trip, validation, safe writes."""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import pytest
from character_synth import make_character
from PIL import Image

from charanim.character import (
    FORMAT,
    Character,
    is_character_folder,
    load_character,
    save_character,
)
from charanim.errors import InputError
from pictures import png_with_header

ARRAYS = (
    "K",
    "R",
    "C",
    "start_pose",
    "rest_vertices",
    "start_vertices",
    "triangles",
    "triangle_layer",
    "joint_vertex",
    "bone_vertex",
    "bone_vertex_bone",
    "bone_vertex_t",
    "vertex_bone_weights",
    "inflation",
    "background",
)


@pytest.fixture
def saved(tmp_path: Path) -> Path:
    return save_character(make_character(), tmp_path / "hero")


def edit_manifest(folder: Path, edit) -> None:
    path = folder / "manifest.json"
    doc = json.loads(path.read_text())
    edit(doc)
    path.write_text(json.dumps(doc))


def edit_mesh(folder: Path, **changes) -> None:
    path = folder / "mesh.npz"
    with np.load(path) as z:
        arrays = {k: z[k] for k in z.files}
    for k, v in changes.items():
        if v is None:
            del arrays[k]
        else:
            arrays[k] = v
    np.savez(path, **arrays)


def test_round_trip_is_exact(saved: Path) -> None:
    c = make_character()
    back = load_character(saved)
    for name in ARRAYS:
        a, b = getattr(c, name), getattr(back, name)
        assert np.array_equal(a, b), name
        assert b.dtype == (np.uint8 if name == "background" else np.asarray(a).dtype), name
    assert len(back.textures) == 2
    for a, b in zip(c.textures, back.textures, strict=True):
        assert np.array_equal(a, b)
    for name in ("width", "height", "motion_name", "start_frame", "template", "layer_names"):
        assert getattr(back, name) == getattr(c, name), name
    assert back.focal_factor == c.focal_factor and back.fit_rms_px == c.fit_rms_px
    assert dict(back.timings) == dict(c.timings)
    assert np.array_equal(back.P, c.P)


def test_saved_pngs_are_the_textures(saved: Path) -> None:
    c = make_character()
    for i, tex in enumerate(c.textures):
        assert np.array_equal(np.asarray(Image.open(saved / f"layer_{i}.png")), tex)
    assert np.array_equal(np.asarray(Image.open(saved / "background.png")), c.background)


def test_save_again_and_reload_is_byte_identical(saved: Path, tmp_path: Path) -> None:
    again = save_character(load_character(saved), tmp_path / "again")
    for name in ("layer_0.png", "layer_1.png", "background.png", "manifest.json"):
        assert (again / name).read_bytes() == (saved / name).read_bytes(), name


def test_manifest_is_the_documented_format(saved: Path) -> None:
    doc = json.loads((saved / "manifest.json").read_text())
    assert doc["format"] == FORMAT == "charanim.character/1"
    assert doc["picture"] == {"width": 40, "height": 30}
    assert set(doc["camera"]) == {"K", "R", "C", "focal_factor", "rms_px"}
    assert doc["start_pose"] == {"motion": "walk_cmu131_01", "frame": 17}
    assert doc["template"] == "half"
    assert doc["layers"] == [
        {"name": "front_arm", "texture": "layer_0.png"},
        {"name": "body", "texture": "layer_1.png"},
    ]
    assert doc["background"] == "background.png" and doc["mesh"] == "mesh.npz"
    assert is_character_folder(saved)


def test_mesh_npz_has_no_pickles(saved: Path) -> None:
    with np.load(saved / "mesh.npz", allow_pickle=False) as z:
        assert all(z[k].dtype != object for k in z.files)
        assert z["start_pose"].shape == (16, 3)


def test_class_methods_delegate(tmp_path: Path) -> None:
    c = make_character()
    c.save(tmp_path / "x")
    assert isinstance(Character.load(tmp_path / "x"), Character)


# -- refusing to overwrite, writing nothing elsewhere --------------------------------------


def test_existing_character_is_refused_and_kept(saved: Path) -> None:
    before = {p.name: p.read_bytes() for p in saved.iterdir()}
    other = make_character(seed=5)
    with pytest.raises(InputError, match=r"a character is already saved there \(pass overwrite"):
        save_character(other, saved)
    assert {p.name: p.read_bytes() for p in saved.iterdir()} == before


def test_overwrite_replaces_after_the_new_one_is_complete(saved: Path) -> None:
    other = make_character(seed=5)
    save_character(other, saved, overwrite=True)
    assert np.array_equal(load_character(saved).textures[0], other.textures[0])
    assert sorted(p.name for p in saved.parent.iterdir()) == ["hero"]


def test_failed_overwrite_keeps_the_old_one(saved: Path, monkeypatch) -> None:
    import charanim.character as mod

    before = {p.name: p.read_bytes() for p in saved.iterdir()}

    def boom(c, out):
        (out / "layer_0.png").write_bytes(b"partial")
        raise OSError("disk full")

    monkeypatch.setattr(mod, "_write_folder", boom)
    with pytest.raises(OSError, match="disk full"):
        save_character(make_character(seed=5), saved, overwrite=True)
    assert {p.name: p.read_bytes() for p in saved.iterdir()} == before
    assert sorted(p.name for p in saved.parent.iterdir()) == ["hero"]


def test_a_folder_that_is_not_a_character_is_never_replaced(tmp_path: Path) -> None:
    folder = tmp_path / "photos"
    folder.mkdir()
    (folder / "holiday.jpg").write_bytes(b"precious")
    for overwrite in (False, True):
        with pytest.raises(InputError, match="is not a charanim character folder; refusing"):
            save_character(make_character(), folder, overwrite=overwrite)
    assert (folder / "holiday.jpg").read_bytes() == b"precious"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["photos"]


def test_a_file_is_never_replaced(tmp_path: Path) -> None:
    (tmp_path / "out").write_text("keep")
    with pytest.raises(InputError, match="exists and is not a folder"):
        save_character(make_character(), tmp_path / "out", overwrite=True)
    assert (tmp_path / "out").read_text() == "keep"


def test_an_empty_folder_is_filled(tmp_path: Path) -> None:
    (tmp_path / "out").mkdir()
    save_character(make_character(), tmp_path / "out")
    assert is_character_folder(tmp_path / "out")


def test_nothing_is_written_outside_the_folder(tmp_path: Path) -> None:
    (tmp_path / "neighbour.txt").write_text("x")
    before = sorted(p.name for p in tmp_path.iterdir())
    save_character(make_character(), tmp_path / "hero")
    save_character(make_character(seed=2), tmp_path / "hero", overwrite=True)
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted([*before, "hero"])
    assert sorted(p.name for p in (tmp_path / "hero").iterdir()) == [
        "background.png",
        "layer_0.png",
        "layer_1.png",
        "manifest.json",
        "mesh.npz",
    ]


def test_a_bad_character_is_refused_before_anything_is_written(tmp_path: Path) -> None:
    c = make_character()
    bad = Character(**{**c.__dict__, "template": "back"})
    with pytest.raises(InputError, match=r"'template' must be one of front, half, side"):
        save_character(bad, tmp_path / "hero")
    assert list(tmp_path.iterdir()) == []


def test_missing_parent_folder(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="does not exist"):
        save_character(make_character(), tmp_path / "no" / "hero")


# -- loading refuses broken folders, naming the file and the field -------------------------


def test_no_such_folder(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="no such character folder"):
        load_character(tmp_path / "nothing")


@pytest.mark.parametrize(
    "name, pattern",
    [
        ("manifest.json", r"manifest\.json: missing; .* is not a charanim character folder"),
        ("mesh.npz", r"mesh\.npz: missing \(named by 'mesh' in manifest\.json\)"),
        ("layer_1.png", r"layer_1\.png: missing \(named by 'layers\[1\]\.texture'"),
        ("background.png", r"background\.png: missing \(named by 'background'"),
    ],
)
def test_missing_file(saved: Path, name: str, pattern: str) -> None:
    (saved / name).unlink()
    with pytest.raises(InputError, match=pattern):
        load_character(saved)


@pytest.mark.parametrize(
    "fmt, pattern",
    [
        ("charanim.character/2", r"'format' is 'charanim\.character/2', a version this charanim"),
        ("charanim.joints/1", r"'format' must be 'charanim\.character/1', got 'charanim\.joints"),
        (None, r"'format' must be 'charanim\.character/1', got None"),
    ],
)
def test_wrong_format_version(saved: Path, fmt, pattern: str) -> None:
    edit_manifest(saved, lambda d: d.update(format=fmt))
    with pytest.raises(InputError, match=pattern):
        load_character(saved)


@pytest.mark.parametrize(
    "edit, pattern",
    [
        (lambda d: d.pop("camera"), r"manifest\.json: missing key\(s\) 'camera'"),
        (lambda d: d.update(extra=1), r"manifest\.json: unknown key\(s\) 'extra'"),
        (lambda d: d["picture"].update(width="40"), r"'picture\.width' has the wrong type"),
        (lambda d: d["picture"].update(width=0), r"picture width must be a positive integer"),
        (lambda d: d["camera"].update(K=[[1, 0], [0, 1]]), r"camera 'K' must have shape \(3, 3\)"),
        (lambda d: d["camera"]["R"][0].__setitem__(0, 2.0), r"camera 'R' must be a rotation"),
        (lambda d: d["start_pose"].update(frame=-1), r"'frame' must be an integer >= 0"),
        (lambda d: d["start_pose"].update(frame=True), r"'start_pose\.frame' has the wrong type"),
        (lambda d: d.update(template="back"), r"'template' must be one of front, half, side"),
        (lambda d: d["layers"][1].update(name="front_arm"), r"layer names must be distinct"),
        (lambda d: d["layers"][0].update(path="x"), r"'layers\[0\]' must be \{\"name\""),
        (lambda d: d["camera"].update(rms_px=float("nan")), r"'fit_rms_px' must be a finite"),
    ],
)
def test_malformed_manifest(saved: Path, edit, pattern: str) -> None:
    edit_manifest(saved, edit)
    with pytest.raises(InputError, match=pattern):
        load_character(saved)


def test_manifest_not_json(saved: Path) -> None:
    (saved / "manifest.json").write_text("{not json")
    with pytest.raises(InputError, match=r"manifest\.json: not valid JSON"):
        load_character(saved)


# -- paths in the manifest must stay inside the folder -------------------------------------


@pytest.mark.parametrize(
    "where, value",
    [
        ("texture", "../evil.png"),
        ("texture", "sub/../../evil.png"),
        ("texture", "/etc/passwd"),
        ("texture", "C:\\evil.png"),
        ("background", "../evil.png"),
        ("mesh", "/tmp/mesh.npz"),
    ],
)
def test_path_outside_the_folder(saved: Path, where: str, value: str) -> None:
    # A real file sits there, so only the path check can refuse it.
    (saved.parent / "evil.png").write_bytes((saved / "layer_0.png").read_bytes())
    if where == "texture":
        edit_manifest(saved, lambda d: d["layers"][0].update(texture=value))
    else:
        edit_manifest(saved, lambda d: d.update({where: value}))
    with pytest.raises(InputError, match=r"is outside the character folder; it must name a file"):
        load_character(saved)


def test_symlink_pointing_outside(saved: Path) -> None:
    outside = saved.parent / "evil.png"
    outside.write_bytes((saved / "layer_0.png").read_bytes())
    (saved / "layer_0.png").unlink()
    os.symlink(outside, saved / "layer_0.png")
    with pytest.raises(
        InputError,
        match=r"'layers\[0\]\.texture' 'layer_0\.png' is a link to .*"
        r"outside the character folder",
    ):
        load_character(saved)


def test_symlinked_manifest_pointing_outside(saved: Path) -> None:
    outside = saved.parent / "manifest.json"
    outside.write_bytes((saved / "manifest.json").read_bytes())
    (saved / "manifest.json").unlink()
    os.symlink(outside, saved / "manifest.json")
    with pytest.raises(InputError, match=r"the manifest 'manifest\.json' is a link to"):
        load_character(saved)


def test_symlink_inside_the_folder_is_fine(saved: Path) -> None:
    (saved / "layer_0.png").rename(saved / "real.png")
    os.symlink("real.png", saved / "layer_0.png")
    assert load_character(saved).n_layers == 2


def test_texture_that_is_a_folder(saved: Path) -> None:
    (saved / "sub").mkdir()
    edit_manifest(saved, lambda d: d["layers"][0].update(texture="sub"))
    with pytest.raises(InputError, match=r"sub: not a file \(named by 'layers\[0\]\.texture'"):
        load_character(saved)


# -- textures -------------------------------------------------------------------------------


def test_texture_size_mismatch(saved: Path) -> None:
    Image.fromarray(np.zeros((30, 41, 4), np.uint8)).save(saved / "layer_1.png")
    with pytest.raises(InputError, match=r"layer_1\.png: is 41x30 but the picture is 40x30"):
        load_character(saved)


def test_background_size_mismatch(saved: Path) -> None:
    Image.fromarray(np.zeros((29, 40, 4), np.uint8)).save(saved / "background.png")
    with pytest.raises(InputError, match=r"background\.png: is 40x29 but the picture is 40x30"):
        load_character(saved)


def test_background_not_opaque(saved: Path) -> None:
    Image.fromarray(np.zeros((30, 40, 4), np.uint8)).save(saved / "background.png")
    with pytest.raises(InputError, match=r"background\.png: the background must be opaque"):
        load_character(saved)


def test_corrupt_texture(saved: Path) -> None:
    (saved / "layer_0.png").write_bytes(b"\x89PNG\r\n\x1a\n garbage")
    with pytest.raises(
        InputError, match=r"layer_0\.png: (not a picture|the picture data is|cannot be read)"
    ):
        load_character(saved)


def test_empty_texture(saved: Path) -> None:
    (saved / "layer_0.png").write_bytes(b"")
    with pytest.raises(InputError, match=r"layer_0\.png: the file is empty"):
        load_character(saved)


# -- the mesh arrays ----------------------------------------------------------------------


@pytest.mark.parametrize(
    "changes, pattern",
    [
        (
            {"triangles": np.zeros((5, 4), np.int64)},
            r"mesh\.npz: 'triangles' must have shape \(T, 3\) \(V=30\), got \(5, 4\)",
        ),
        (
            {"rest_vertices": np.zeros((30, 3))},
            r"'rest_vertices' must have shape \(V, 2\), got \(30, 3\)",
        ),
        (
            {"start_vertices": np.zeros((29, 2))},
            r"'start_vertices' must have shape \(V, 2\) \(V=30\), got \(29, 2\)",
        ),
        (
            {"joint_vertex": np.zeros(15, np.int64)},
            r"'joint_vertex' must have shape \(16,\)",
        ),
        (
            {"vertex_bone_weights": np.full((30, 14), 1 / 14)},
            r"'vertex_bone_weights' must have shape \(V, 15\)",
        ),
        ({"triangles": None}, r"mesh\.npz: missing array\(s\) 'triangles'"),
        ({"extra": np.zeros(3)}, r"mesh\.npz: unknown array\(s\) 'extra'"),
    ],
)
def test_bad_shape(saved: Path, changes, pattern: str) -> None:
    edit_mesh(saved, **changes)
    with pytest.raises(InputError, match=pattern):
        load_character(saved)


def test_bad_dtype(saved: Path) -> None:
    c = make_character()
    edit_mesh(saved, triangles=c.triangles.astype(np.int32))
    with pytest.raises(InputError, match=r"mesh\.npz: 'triangles' must be int64, got int32"):
        load_character(saved)
    edit_mesh(saved, triangles=c.triangles, inflation=c.inflation.astype(np.float32))
    with pytest.raises(InputError, match=r"'inflation' must be float64, got float32"):
        load_character(saved)


def test_pickled_array_is_refused(saved: Path) -> None:
    edit_mesh(saved, inflation=np.array([{"a": 1}] * 30, dtype=object))
    with pytest.raises(
        InputError, match=r"mesh\.npz: member 'inflation\.npy' holds Python objects"
    ):
        load_character(saved)


def test_mesh_not_an_npz(saved: Path) -> None:
    (saved / "mesh.npz").write_bytes(b"PK not really")
    with pytest.raises(InputError, match=r"mesh\.npz: not an \.npz file"):
        load_character(saved)


def _index_cases():
    c = make_character()
    tri = c.triangles.copy()
    tri[3, 1] = 30
    neg = c.triangles.copy()
    neg[0, 0] = -1
    jv = c.joint_vertex.copy()
    jv[2] = 99
    bv = c.bone_vertex.copy()
    bv[0] = 30
    return [
        ({"triangles": tri}, r"'triangles' refers to vertex 30, out of range for 30 vertices"),
        ({"triangles": neg}, r"'triangles' refers to vertex -1, out of range for 30 vertices"),
        ({"joint_vertex": jv}, r"'joint_vertex' refers to vertex 99, out of range"),
        ({"bone_vertex": bv}, r"'bone_vertex' refers to vertex 30, out of range"),
        (
            {"triangle_layer": np.full(len(tri), 2, np.int64)},
            r"'triangle_layer' refers to layer 2, out of range for 2 layers \(0\.\.1\)",
        ),
        (
            {"bone_vertex_bone": np.full(8, 15, np.int64)},
            r"'bone_vertex_bone' refers to bone 15, out of range for 15 bones \(0\.\.14\)",
        ),
    ]


@pytest.mark.parametrize("changes, pattern", _index_cases())
def test_index_out_of_range(saved: Path, changes, pattern: str) -> None:
    edit_mesh(saved, **changes)
    with pytest.raises(InputError, match=pattern):
        load_character(saved)


@pytest.mark.parametrize(
    "name", ["rest_vertices", "start_vertices", "inflation", "start_pose", "bone_vertex_t"]
)
def test_nan(saved: Path, name: str) -> None:
    arr = getattr(make_character(), name).copy()
    arr.flat[1] = np.nan
    edit_mesh(saved, **{name: arr})
    with pytest.raises(InputError, match=rf"mesh\.npz: '{name}' has NaN or infinite values"):
        load_character(saved)


def test_inf_in_weights(saved: Path) -> None:
    w = make_character().vertex_bone_weights.copy()
    w[4, 2] = np.inf
    edit_mesh(saved, vertex_bone_weights=w)
    with pytest.raises(InputError, match=r"'vertex_bone_weights' has NaN or infinite values"):
        load_character(saved)


def test_weights_not_summing_to_one(saved: Path) -> None:
    w = make_character().vertex_bone_weights.copy()
    w[7] *= 0.5
    edit_mesh(saved, vertex_bone_weights=w)
    with pytest.raises(
        InputError, match=r"rows of 'vertex_bone_weights' must sum to 1; row 7 sums to 0\.5"
    ):
        load_character(saved)


def test_negative_weight(saved: Path) -> None:
    w = np.zeros((30, 15))
    w[:, 0] = 1.0
    w[3, 0], w[3, 1] = 1.5, -0.5
    edit_mesh(saved, vertex_bone_weights=w)
    with pytest.raises(InputError, match=r"'vertex_bone_weights' has a negative weight \(row 3\)"):
        load_character(saved)


def test_clockwise_triangle(saved: Path) -> None:
    tri = make_character().triangles.copy()
    tri[5] = tri[5, ::-1]
    edit_mesh(saved, triangles=tri)
    with pytest.raises(InputError, match=r"triangle 5 of 'triangles' is not counter-clockwise"):
        load_character(saved)


def test_bone_handle_parameter_outside_the_bone(saved: Path) -> None:
    edit_mesh(saved, bone_vertex_t=np.full(8, 1.5))
    with pytest.raises(InputError, match=r"'bone_vertex_t' must lie in \[0, 1\]"):
        load_character(saved)


def test_negative_inflation(saved: Path) -> None:
    edit_mesh(saved, inflation=-np.ones(30))
    with pytest.raises(InputError, match=r"'inflation' must be >= 0"):
        load_character(saved)


# -- validating an in-memory character -------------------------------------------------------


def test_validated_normalises_dtypes() -> None:
    c = make_character()
    loose = Character(
        **{
            **c.__dict__,
            "triangles": c.triangles.astype(np.int32),
            "rest_vertices": c.rest_vertices.astype(np.float32),
            "layer_names": list(c.layer_names),
        }
    )
    v = loose.validated()
    assert v.triangles.dtype == np.int64 and v.rest_vertices.dtype == np.float64
    assert v.layer_names == c.layer_names


def test_validated_rejects_float_indices() -> None:
    c = make_character()
    bad = Character(**{**c.__dict__, "joint_vertex": c.joint_vertex.astype(float)})
    with pytest.raises(InputError, match=r"Character: 'joint_vertex' must be an integer array"):
        bad.validated()


def test_validated_counts_textures() -> None:
    c = make_character()
    bad = Character(**{**c.__dict__, "textures": c.textures[:1]})
    with pytest.raises(InputError, match=r"Character: 1 textures for 2 layers"):
        bad.validated()


def test_validated_texture_dtype() -> None:
    c = make_character()
    bad = Character(**{**c.__dict__, "textures": (c.textures[0], c.textures[1].astype(float))})
    with pytest.raises(InputError, match=r"textures\[1\]: must be an \(H, W, 4\) uint8 RGBA"):
        bad.validated()


def test_mesh_arrays_over_the_limit_are_refused_unread(saved: Path, monkeypatch) -> None:
    import charanim.character_folder as mod  # where mesh.npz is read

    monkeypatch.setattr(mod, "MAX_MESH_BYTES", 1000)
    with pytest.raises(InputError, match=r"mesh\.npz: the arrays take \d+ bytes, over 1000"):
        load_character(saved)


def test_huge_texture_is_refused_undecoded(saved: Path) -> None:
    png_with_header(saved / "layer_0.png", 100_000, 100_000)
    with pytest.raises(InputError, match=r"layer_0\.png: the picture is over the limit"):
        load_character(saved)
    png_with_header(saved / "layer_0.png", 4000, 4000)
    with pytest.raises(InputError, match=r"layer_0\.png: is 4000x4000 but the picture is 40x30"):
        load_character(saved)
