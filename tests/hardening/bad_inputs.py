"""A corpus of hostile inputs, written at test time (no megabytes of fixtures in the tree).

Each :class:`Case` writes its file(s) into a folder and names the ``charanim`` command line
that reads them and the one line the command must print (on exit status 2). Folders holding a
saved character are made from ``make_character`` (tests/character/character_synth.py), then
damaged.
"""

from __future__ import annotations

import io
import json
import sys
import zipfile
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from PIL import Image

from charanim import data

sys.path.insert(0, str(Path(__file__).parents[1] / "character"))

from character_synth import make_character

sys.path.insert(0, str(Path(__file__).parents[1] / "motion"))

from bvh_synth import SMALL_BVH

from charanim.character import save_character

#: A valid BVH: two joints, two frames (line 16 MOTION, 17 Frames, 18 Frame Time, 19-20).
GOOD_BVH = SMALL_BVH


def deep_bvh(depth: int) -> str:
    """A chain of ``depth`` joints, each inside the one before."""
    lines = [
        "HIERARCHY",
        "ROOT j0",
        "{",
        "OFFSET 0 0 0",
        "CHANNELS 3 Zrotation Xrotation Yrotation",
    ]
    for i in range(1, depth):
        lines += [f"JOINT j{i}", "{", "OFFSET 0 1 0", "CHANNELS 1 Zrotation"]
    lines += ["}"] * depth
    lines += ["MOTION", "Frames: 1", "Frame Time: 0.033", " ".join(["0"] * (depth + 2))]
    return "\n".join(lines) + "\n"


def bvh_with(line_no: int, text: str) -> str:
    """:data:`GOOD_BVH` with line ``line_no`` replaced."""
    lines = GOOD_BVH.splitlines()
    lines[line_no - 1] = text
    return "\n".join(lines) + "\n"


def ad_joints() -> dict:
    """ad_char1's joints file, parsed."""
    return json.loads(data.character_joints("ad_char1").read_text())


def joints_with(value_json: str) -> str:
    """ad_char1's joints with the pelvis's x replaced by ``value_json`` (raw JSON text)."""
    doc = ad_joints()
    doc["joints"]["pelvis"] = ["@X@", doc["joints"]["pelvis"][1]]
    return json.dumps(doc).replace('"@X@"', value_json)


def char_cfg(name_yaml: str = "root", x: str = "10") -> str:
    """A minimal AnimatedDrawings char_cfg.yaml (one joint), with the name/x given raw."""
    return (
        "width: 100\nheight: 100\nskeleton:\n"
        f"- loc: [{x}, 20]\n  name: {name_yaml}\n  parent: null\n"
    )


def npz_claiming(shape: tuple[int, ...], member: str = "rest_vertices.npy") -> bytes:
    """An .npz whose member ``member`` has a header claiming ``shape`` float64 but holds 16
    bytes."""
    header = io.BytesIO()
    np.lib.format.write_array_header_1_0(
        header, {"descr": "<f8", "fortran_order": False, "shape": shape}
    )
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w") as z:
        z.writestr(member, header.getvalue() + bytes(16))
    return buf.getvalue()


def save_char(folder: Path) -> Path:
    """A valid saved character at ``folder``."""
    save_character(make_character(), folder)
    return folder


def png_bytes(array: np.ndarray, mode: str | None = None) -> bytes:
    buf = io.BytesIO()
    (Image.fromarray(array) if mode is None else Image.fromarray(array, mode=mode)).save(
        buf, format="PNG"
    )
    return buf.getvalue()


@dataclass(frozen=True)
class Case:
    """One hostile input.

    Attributes
    ----------
    name : str
        The case's id in the test report.
    write : callable
        ``write(folder) -> Path``: writes the input into ``folder``, returns its path.
    argv : callable
        ``argv(path, folder) -> list of str``: the ``charanim`` arguments that read it.
    message : str
        A regular expression the one line ``charanim: error: ...`` must match (searched).
    """

    name: str
    write: Callable[[Path], Path]
    argv: Callable[[Path, Path], list[str]]
    message: str


def _file(name: str, content: str | bytes) -> Callable[[Path], Path]:
    def write(folder: Path) -> Path:
        path = folder / name
        path.write_bytes(content.encode() if isinstance(content, str) else content)
        return path

    return write


def _fit_motion(path: Path, folder: Path) -> list[str]:
    return ["fit", "ad_char1", "--motion", str(path)]


def _fit_joints(path: Path, folder: Path) -> list[str]:
    return ["fit", "ad_char1", "--joints", str(path), "--motion", "walk_cmu131_01"]


def _fit_mapping(path: Path, folder: Path) -> list[str]:
    return ["fit", "ad_char1", "--motion", "walk_cmu131_01", "--mapping", str(path)]


def _animate_motion(path: Path, folder: Path) -> list[str]:
    return ["animate", "ad_char1", "--motion", str(path), "-o", str(folder / "out.mp4")]


def _animate(path: Path, folder: Path) -> list[str]:
    return ["animate", str(path), "--motion", "walk_cmu131_01", "-o", str(folder / "out.mp4")]


def _character(damage: Callable[[Path], None]) -> Callable[[Path], Path]:
    def write(folder: Path) -> Path:
        char = save_char(folder / "char")
        damage(char)
        return char

    return write


def _replace_file(name: str, content: bytes) -> Callable[[Path], None]:
    def damage(char: Path) -> None:
        (char / name).unlink()
        (char / name).write_bytes(content)

    return damage


def _manifest_folder(char: Path) -> None:
    (char / "manifest.json").unlink()
    (char / "manifest.json").mkdir()


def _manifest_truncated(char: Path) -> None:
    text = (char / "manifest.json").read_bytes()
    (char / "manifest.json").write_bytes(text[: len(text) // 2])


def _rgb_texture(char: Path) -> None:
    rgba = np.asarray(Image.open(char / "layer_0.png"))
    (char / "layer_0.png").write_bytes(png_bytes(np.ascontiguousarray(rgba[..., :3])))


def _thin_picture(folder: Path) -> Path:
    """A 3x1000 picture and joints on it (ad_char1's, squeezed)."""
    doc = ad_joints()
    w, h = doc["image"]["width"], doc["image"]["height"]
    doc["image"] = {"width": 3, "height": 1000}
    doc["joints"] = {k: [1.5 + (x / w - 0.5), y / h * 1000] for k, (x, y) in doc["joints"].items()}
    (folder / "thin.joints.json").write_text(json.dumps(doc))
    rng = np.random.default_rng(0)
    path = folder / "thin.png"
    path.write_bytes(png_bytes(rng.integers(0, 256, (1000, 3, 3), dtype=np.uint8)))
    return path


def _prepare(path: Path, folder: Path) -> list[str]:
    return [
        "prepare",
        str(path),
        "--joints",
        str(folder / "thin.joints.json"),
        "--motion",
        "walk_cmu131_01",
        "-o",
        str(folder / "out"),
    ]


NESTED = "[" * 100_000 + "]" * 100_000
HUGE_INT = "1" * 100_000

CASES: tuple[Case, ...] = (
    # -- BVH ---------------------------------------------------------------------------------
    Case(
        "bvh_nested_10000_deep",
        _file("deep.bvh", deep_bvh(10_000)),
        _fit_motion,
        r"deep\.bvh line \d+: the hierarchy is nested more than 200 joints deep",
    ),
    Case(
        "bvh_frame_time_1e6",
        _file("slow.bvh", bvh_with(18, "Frame Time: 1e6")),
        _fit_motion,
        r"slow\.bvh line 18: frame time 1e6 s is out of range \(0\.0001 to 10 s",
    ),
    Case(
        "bvh_frame_time_1e6_in_animate",  # it raised ZeroDivisionError in Fraction
        _file("slow.bvh", bvh_with(18, "Frame Time: 1e6")),
        _animate_motion,
        r"slow\.bvh line 18: frame time 1e6 s is out of range \(0\.0001 to 10 s",
    ),
    Case(
        "bvh_frame_time_1e-300_in_animate",  # it made a one-frame video
        _file("fast.bvh", bvh_with(18, "Frame Time: 1e-300")),
        _animate_motion,
        r"fast\.bvh line 18: frame time 1e-300 s is out of range",
    ),
    Case(
        "bvh_rotation_1e308_in_animate",  # it animated into garbage
        _file("spin.bvh", bvh_with(20, "1 2 3 10 20 1e308 40 50 60")),
        _animate_motion,
        r"spin\.bvh line 20: value 6 \('1e308', Hips Yrotation\) is out of range",
    ),
    Case(
        "bvh_frame_time_1e-300",
        _file("fast.bvh", bvh_with(18, "Frame Time: 1e-300")),
        _fit_motion,
        r"fast\.bvh line 18: frame time 1e-300 s is out of range",
    ),
    Case(
        "bvh_rotation_1e308",
        _file("spin.bvh", bvh_with(20, "1 2 3 10 20 1e308 40 50 60")),
        _fit_motion,
        r"spin\.bvh line 20: value 6 \('1e308', Hips Yrotation\) is out of range "
        r"\(\|v\| > 1e\+06 degrees\)",
    ),
    Case(
        "bvh_position_1e300",
        _file("far.bvh", bvh_with(19, "1e300 0 0 0 0 0 0 0 0")),
        _fit_motion,
        r"far\.bvh line 19: value 1 \('1e300', Hips Xposition\) is out of range",
    ),
    Case(
        "bvh_offset_1e300",
        _file("long.bvh", bvh_with(8, "    OFFSET 0 1e300 0")),
        _fit_motion,
        r"long\.bvh line 8: OFFSET of Spine: 1e300 is out of range",
    ),
    # -- joints ------------------------------------------------------------------------------
    Case(
        "joints_json_nested_100000_deep",
        _file("deep.joints.json", NESTED),
        _fit_joints,
        r"deep\.joints\.json: nested too deeply to be a joints file",
    ),
    Case(
        "joints_yaml_nested_100000_deep",
        _file("char_cfg.yaml", "skeleton: " + NESTED),
        _fit_joints,
        r"char_cfg\.yaml: nested too deeply to be a joints file",
    ),
    Case(
        "joints_json_100000_digit_number",
        _file("long.joints.json", joints_with(HUGE_INT)),
        _fit_joints,
        r"long\.joints\.json: a number of 100000 characters \(at most 100\)",
    ),
    Case(
        "joints_json_100000_digit_float",
        _file("longf.joints.json", joints_with(HUGE_INT + ".5")),
        _fit_joints,
        r"longf\.joints\.json: a number of 100002 characters \(at most 100\)",
    ),
    Case(
        "joints_yaml_100000_digit_number",
        _file("char_cfg.yaml", char_cfg(x=HUGE_INT)),
        _fit_joints,
        r"char_cfg\.yaml: not valid JSON or YAML \(.*a number of 100000 characters",
    ),
    Case(
        "joints_yaml_alias_as_joint_name",
        _file(
            "char_cfg.yaml",
            char_cfg(name_yaml="*a").replace("width: 100", "x: &a [1, 2]\nwidth: 100"),
        ),
        _fit_joints,
        r"char_cfg\.yaml: skeleton entry 0's name must be a string, got list \[1, 2\]",
    ),
    Case(
        "joints_coco_list_as_image_id",
        _file(
            "coco.json",
            json.dumps({"images": [{"id": [1], "width": 9, "height": 9}], "annotations": []}),
        ),
        _fit_joints,
        r"coco\.json: image 0: 'id' must be an integer or a string, got list",
    ),
    Case(
        "mapping_nested_100000_deep",
        _file("deep.mapping.json", NESTED),
        _fit_mapping,
        r"deep\.mapping\.json: nested too deeply to be a mapping",
    ),
    Case(
        "mapping_100000_digit_number",
        _file(
            "long.mapping.json",
            '{"pelvis": {"from": "Hips", "to": "Spine", "t": ' + HUGE_INT + "}}",
        ),
        _fit_mapping,
        r"long\.mapping\.json: a number of 100000 characters \(at most 100\)",
    ),
    Case(
        "mapping_oversize",
        _file("big.mapping.json", b" " * (1 << 20) + b"{}"),
        _fit_mapping,
        r"big\.mapping\.json: larger than 1048576 bytes",
    ),
    # -- pictures ----------------------------------------------------------------------------
    Case(
        "picture_3x1000",
        _thin_picture,
        _prepare,
        r"the picture is 3x1000 pixels: too small to fit a character's shape to",
    ),
    # -- saved characters --------------------------------------------------------------------
    Case(
        "character_npz_header_claims_32_gb",
        _character(_replace_file("mesh.npz", npz_claiming((2_000_000_000, 2)))),
        _animate,
        r"mesh\.npz: member 'rest_vertices\.npy' claims a 2000000000x2 float64 array "
        r"\(32000000000 bytes\), over the limit",
    ),
    Case(
        "character_npz_header_lies_about_size",
        _character(_replace_file("mesh.npz", npz_claiming((1000, 2)))),
        _animate,
        r"mesh\.npz: member 'rest_vertices\.npy' claims a 1000x2 float64 array \(16000 bytes\) "
        r"but holds 16 \(damaged file\?\)",
    ),
    Case(
        "character_texture_without_alpha",
        _character(_rgb_texture),
        _animate,
        r"layer_0\.png: a layer texture must have an alpha channel",
    ),
    Case(
        "character_manifest_truncated",
        _character(_manifest_truncated),
        _animate,
        r"manifest\.json: not valid JSON",
    ),
    Case(
        "character_manifest_not_json",
        _character(_replace_file("manifest.json", b"\x89PNG not a manifest")),
        _animate,
        r"manifest\.json: not (valid JSON|UTF-8 text)",
    ),
    Case(
        "character_manifest_oversize",
        _character(_replace_file("manifest.json", b" " * (1 << 20) + b"{}")),
        _animate,
        r"manifest\.json: larger than 1048576 bytes",
    ),
    Case(
        "character_manifest_nested_100000_deep",
        _character(_replace_file("manifest.json", NESTED.encode())),
        _animate,
        r"manifest\.json: nested too deeply to be a character's manifest",
    ),
    Case(
        "character_manifest_a_folder",
        _character(_manifest_folder),
        _animate,
        r"manifest\.json: a folder, not a file",
    ),
)
