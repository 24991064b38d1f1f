"""No output of a run lands on one of its inputs: ``animate -o`` / ``--export-rig`` /
``--sprite-sheet`` / a frame folder, ``prepare -o`` / ``--debug``, ``fit --overlay`` and the
editor's joints file are each refused, with nothing written, when they would replace the
picture, the clip, the joints file, the mask, a file of the character being read, or another
output of the same run (by its path, through a link, or as a hard link to it)."""

from __future__ import annotations

import hashlib
import os
import shutil
from pathlib import Path

import pytest
from synth import clip, strip_figure

from charanim import data
from charanim._fs import Output, refuse_clashes, same_file
from charanim.cli import main
from charanim.errors import InputError


@pytest.fixture(scope="module")
def saved(tmp_path_factory) -> Path:
    folder = tmp_path_factory.mktemp("char") / "figure"
    strip_figure(clip("walk_cmu131_01"), 0, size=(120, 160)).save(folder)
    return folder


@pytest.fixture
def work(tmp_path: Path, saved: Path) -> Path:
    """A folder with a character, a picture, its joints and mask, and a clip."""
    shutil.copytree(saved, tmp_path / "figure")
    src = data.character_dir(data.DEFAULT_CHARACTER)
    shutil.copy(data.character_picture(data.DEFAULT_CHARACTER), tmp_path / "drawing.png")
    shutil.copy(data.character_joints(data.DEFAULT_CHARACTER), tmp_path / "drawing.joints.json")
    shutil.copy(src / "mask.png", tmp_path / "mask.png")
    shutil.copy(data.motion_path("walk_cmu131_01"), tmp_path / "walk.bvh")
    return tmp_path


def _snapshot(folder: Path) -> dict[str, str]:
    return {
        str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(folder.rglob("*"))
        if p.is_file()
    }


def _refused(argv: list[str], folder: Path, capsys, message: str) -> None:
    before = _snapshot(folder)
    code = main([str(a) for a in argv])
    err = capsys.readouterr().err
    assert code == 2, err
    assert err.startswith(f"charanim: error: {message}"), err
    assert err.rstrip().endswith("nothing was written (choose another output)") or (
        "give each output its own" in err
    ), err
    assert _snapshot(folder) == before  # nothing written, nothing replaced


# -- animate ---------------------------------------------------------------------------------

ANIMATE = ["animate", "--motion", "walk_cmu131_01", "--frames", "0:4", "-q"]


def test_animate_refuses_to_write_over_the_picture(work: Path, capsys):
    pic = work / "drawing.png"
    _refused(
        [*ANIMATE, pic, "-o", pic, "--sprite-sheet", "2x2"],
        work,
        capsys,
        f"-o {pic}: is the picture {pic}, which this run reads",
    )
    # The same picture as a GIF: the video writer would replace it.
    gif = work / "drawing.gif"
    shutil.copy(pic, gif)
    shutil.copy(work / "drawing.joints.json", work / "drawing.gif.joints.json")
    _refused(
        [*ANIMATE, gif, "--joints", work / "drawing.joints.json", "-o", gif],
        work,
        capsys,
        f"-o {gif}: is the picture {gif}",
    )


def test_animate_refuses_to_write_over_the_motion_joints_mask_and_mapping(work: Path, capsys):
    pic, joints, mask = work / "drawing.png", work / "drawing.joints.json", work / "mask.png"
    clip_gif = work / "clip.gif"
    shutil.copy(work / "walk.bvh", clip_gif)
    base = ["animate", pic, "-q"]
    _refused(
        [*base, "--motion", clip_gif, "-o", clip_gif],
        work,
        capsys,
        f"-o {clip_gif}: is the motion {clip_gif}",
    )
    _refused(
        [*base, "--motion", "walk_cmu131_01", "-o", "x.gif", "--export-rig", joints],
        work,
        capsys,
        f"--export-rig {joints}: is the joints file {joints}",
    )
    mask_sheet = work / "mask.png"
    _refused(
        [*base, "--motion", "walk_cmu131_01", "--mask", mask, "-o", mask_sheet, "--sprite-sheet",
         "2"],
        work,
        capsys,
        f"-o {mask_sheet}: is --mask {mask}",
    )  # fmt: skip
    mapping = work / "map.json"
    mapping.write_text("{}")
    _refused(
        [*base, "--motion", "walk_cmu131_01", "--mapping", mapping, "--export-rig", mapping],
        work,
        capsys,
        f"--export-rig {mapping}: is --mapping {mapping}",
    )


def test_animate_refuses_to_write_over_the_characters_own_files(work: Path, capsys):
    char = work / "figure"
    texture, manifest = char / "layer_0.png", char / "manifest.json"
    _refused(
        [*ANIMATE, char, "-o", texture, "--sprite-sheet", "4x4"],
        work,
        capsys,
        f"-o {texture}: is a file of the character {texture}",
    )
    _refused(
        [*ANIMATE, char, "--export-rig", manifest],
        work,
        capsys,
        f"--export-rig {manifest}: is a file of the character {manifest}",
    )
    # A frame folder that is the character folder itself.
    _refused(
        [*ANIMATE, char, "-o", char],
        work,
        capsys,
        f"-o {char}: holds a file of the character {char / 'background.png'}",
    )


def test_animate_sees_through_links_and_hard_links(work: Path, capsys):
    char = work / "figure"
    hard = work / "copy.png"
    os.link(char / "layer_1.png", hard)
    _refused(
        [*ANIMATE, char, "-o", hard, "--sprite-sheet", "2"],
        work,
        capsys,
        f"-o {hard}: is the same file as a file of the character {char / 'layer_1.png'}",
    )
    soft = work / "mesh.gif"
    os.symlink(char / "mesh.npz", soft)
    _refused(
        [*ANIMATE, char, "-o", soft],
        work,
        capsys,
        f"-o {soft}: is a file of the character {char / 'mesh.npz'}",
    )
    # Through another spelling of the same path.
    dotted = work / "figure" / ".." / "figure" / "layer_0.png"
    _refused(
        [*ANIMATE, char, "-o", dotted, "--sprite-sheet", "2"],
        work,
        capsys,
        f"-o {dotted}: is a file of the character {char / 'layer_0.png'}",
    )


def test_the_rigs_textures_are_checked_once_the_layers_are_known(work: Path, capsys):
    char = work / "figure"
    # The rig's first texture would be rig.0_front_arm.png: here, the clip being read.
    motion = work / "rig.0_front_arm.png"
    shutil.copy(work / "walk.bvh", motion)
    rig = work / "rig.json"
    _refused(
        ["animate", char, "--motion", motion, "--frames", "0:4", "-q", "--export-rig", rig],
        work,
        capsys,
        f"--export-rig's texture {motion}: is the motion {motion}",
    )


def test_two_outputs_of_one_run_are_refused(work: Path, capsys):
    char = work / "figure"
    out = work / "out.gif"
    _refused(
        [*ANIMATE, char, "-o", out, "--export-rig", out],
        work,
        capsys,
        f"--export-rig {out}: is also -o",
    )
    frames = work / "frames"
    _refused(
        [*ANIMATE, char, "-o", frames, "--export-rig", frames / "rig.json"],
        work,
        capsys,
        f"--export-rig {frames / 'rig.json'}: is inside -o {frames}",
    )


def test_a_new_file_in_the_character_folder_is_allowed(work: Path, capsys):
    char = work / "figure"
    code = main([str(a) for a in [*ANIMATE, char, "-o", char / "preview.gif"]])
    assert code == 0, capsys.readouterr().err
    assert (char / "preview.gif").is_file()
    # ... and is no input of the next run, which may replace it.
    assert main([str(a) for a in [*ANIMATE, char, "-o", char / "preview.gif"]]) == 0


# -- prepare, fit, edit ----------------------------------------------------------------------


def test_prepare_refuses_an_output_folder_holding_its_inputs(work: Path, capsys):
    char = work / "figure"
    picture = char / "layer_0.png"
    _refused(
        ["prepare", picture, "--joints", work / "drawing.joints.json", "--motion", "walk.bvh",
         "-o", char, "--overwrite"],
        work,
        capsys,
        f"-o {char}: holds the picture {picture}, which this run reads and writing the folder "
        "would replace",
    )  # fmt: skip
    debug = work / "debug"
    debug.mkdir()
    shutil.copy(work / "drawing.png", debug / "fit.png")
    _refused(
        ["prepare", debug / "fit.png", "--joints", work / "drawing.joints.json", "--motion",
         "walk_cmu131_01", "-o", work / "new", "--debug", debug],
        work,
        capsys,
        f"--debug {debug}: holds the picture {debug / 'fit.png'}",
    )  # fmt: skip


def test_fit_refuses_an_overlay_over_its_inputs(work: Path, capsys):
    pic, joints = work / "drawing.png", work / "drawing.joints.json"
    for target, what in ((pic, "the picture"), (joints, "the joints file")):
        _refused(
            ["fit", pic, "--motion", "walk_cmu131_01", "--overlay", target],
            work,
            capsys,
            f"--overlay {target}: is {what} {target}",
        )


def test_the_editor_never_saves_over_a_hard_link_to_the_picture(work: Path):
    from charanim.edit import open_session

    # The joints file the editor finds beside the picture is another name of the picture.
    (work / "drawing.joints.json").unlink()
    os.link(work / "drawing.png", work / "drawing.joints.json")
    with pytest.raises(InputError, match=r"the joints file .*drawing.joints.json: is the same"):
        open_session(str(work / "drawing.png"))


# -- the helper --------------------------------------------------------------------------------


def test_refuse_clashes_skips_missing_inputs_and_matches_only_named_folder_files(tmp_path):
    (tmp_path / "keep.txt").write_text("x")
    (tmp_path / "layer_0.png").write_text("x")
    refuse_clashes([Output("-o", tmp_path / "a.gif")], [("x", tmp_path / "missing"), ("y", None)])
    names = Output("-o", tmp_path, folder=True, names=__import__("re").compile(r"layer_\d+\.png"))
    refuse_clashes([names], [("notes", tmp_path / "keep.txt")])
    with pytest.raises(InputError, match="holds the texture"):
        refuse_clashes([names], [("the texture", tmp_path / "layer_0.png")])
    assert same_file(tmp_path / "keep.txt", tmp_path / "." / "keep.txt")
    assert not same_file(tmp_path / "keep.txt", tmp_path / "layer_0.png")
