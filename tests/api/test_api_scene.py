"""``charanim.Scene``: several characters on a background, nearer ones on top, each with its
own clip, place, scale and start; ``charanim scene FILE``."""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pytest

import charanim
from charanim.cli import main
from charanim.errors import InputError
from charanim.image import read_image

WALK = "walk_cmu131_01"


def painted(character, rgb):
    """The character with every texture painted one colour (its alpha kept)."""
    textures = []
    for t in character.textures:
        t = np.array(t)
        t[..., :3] = rgb
        textures.append(t)
    return replace(character, textures=tuple(textures))


def foot(character):
    v = np.asarray(character.start_vertices)
    return (0.5 * (v[:, 0].min() + v[:, 0].max()), v[:, 1].max())


@pytest.mark.parametrize("red_nearer", [True, False])
def test_the_nearer_character_is_drawn_on_top(figure, red_nearer):
    red, blue = painted(figure, (255, 0, 0)), painted(figure, (0, 0, 255))
    low, high = (150.0, 200.0), (165.0, 190.0)  # lower feet: nearer
    scene = charanim.Scene(background="white", size=(300, 240))
    # Added in the order that would put the farther one on top if the order were kept.
    near, far = (red, blue) if red_nearer else (blue, red)
    scene.add(near, WALK, at=low, frames="0:1")
    scene.add(far, WALK, at=high, frames="0:1")
    anim = scene.animate(backend="cpu")
    assert len(anim) == 1 and anim.depth_order(0) == [1, 0]
    frame = anim.to_array()[0]
    cover = []
    for a, (x, y) in zip(anim.animations, anim.offsets, strict=True):
        alpha = np.zeros((240, 300), bool)
        own = a.to_array()[0][..., 3] == 255
        alpha[y : y + own.shape[0], x : x + own.shape[1]] = own
        cover.append(alpha)
    both = cover[0] & cover[1]
    assert both.sum() > 500  # the two overlap over much of their bodies
    want = (255, 0, 0) if red_nearer else (0, 0, 255)
    assert (frame[both][:, :3] == want).all()
    only_far = cover[1] & ~cover[0]
    assert only_far.sum() > 0 and (frame[only_far][:, :3] != want).any(axis=1).all()
    assert (frame[~(cover[0] | cover[1])][:, :3] == 255).all()


def test_one_character_over_its_own_background_is_its_animation(figure):
    """Laid by the scene at its own place, the transparent frames over the completed
    background give what the renderer draws with that background (within rounding)."""
    scene = charanim.Scene(background=figure)
    scene.add(figure, WALK, at=foot(figure), frames="0:60:20", anchor=False)
    anim = scene.animate(fps=6.0, backend="cpu")
    assert anim.offsets == [(0, 0)] and not anim.transparent
    want = figure.animate(WALK, frames="0:60:20", fps=6.0, anchor=False, backend="cpu")
    got = anim.to_array().astype(int)
    diff = np.abs(got - want.to_array().astype(int))
    assert got.shape == (3, 160, 120, 4) and diff.max() <= 2 and diff.mean() < 0.05


def test_scale_place_and_start(figure):
    scene = charanim.Scene(background=(20, 30, 40), size=(200, 150))
    scene.add(figure, WALK, at=(100, 140), scale=0.5, start=0.5, frames="0:120")
    anim = scene.animate(fps=10.0, backend="cpu")
    (part,) = anim.animations
    assert part.size == (60, 80) and part.transparent
    x, y = anim.offsets[0]
    fx, fy = foot(figure)
    assert (x, y) == (round(100 - ((fx + 0.5) * 0.5 - 0.5)), round(140 - ((fy + 0.5) * 0.5 - 0.5)))
    # 120 frames of a 120-fps clip at 10 fps are 10 frames, shown after half a second.
    assert len(anim) == 5 + 10 and anim.frame_index(0) == [0] and anim.frame_index(7) == [2]
    frames = anim.to_array()
    assert all((frames[k] == frames[0]).all() for k in range(6))  # it holds its first pose
    assert (frames[6] != frames[5]).any()
    assert (frames[0, 0, 0] == (20, 30, 40, 255)).all()
    longer = scene.animate(fps=10.0, duration=3.0, backend="cpu")
    assert len(longer) == 30 and (longer.to_array()[-1] == frames[-1]).all()  # holds its last


def test_a_transparent_scene(figure, tmp_path):
    scene = charanim.Scene(background=None, size=(150, 170))
    scene.add(figure, WALK, at=(75, 160), frames="0:8")
    anim = scene.animate(backend="cpu")
    assert anim.transparent
    frames = anim.to_array()
    assert frames[0, 0, 0, 3] == 0 and (frames[..., 3] == 255).any()
    report = anim.save(tmp_path / "clear.webm", progress=False)
    assert report.transparent


@pytest.mark.parametrize(
    ("make", "message"),
    [
        (lambda f: charanim.Scene("notacolour"), r"'notacolour' is neither a picture file nor"),
        (lambda f: charanim.Scene("white"), r"a colour background needs size"),
        (lambda f: charanim.Scene(3), r"background must be a picture .* got int"),
        (lambda f: charanim.Scene("white", (0, 5)), r"size 0x5: each side must be"),
        (lambda f: charanim.Scene("red", (9, 9)).animate(), r"the scene has no characters"),
        (lambda f: charanim.Scene("red", (9, 9)).add(f, WALK, speed=2), r"unknown option.*speed"),
        (lambda f: charanim.Scene("red", (9, 9)).add(f, WALK, scale=0), r"scale must be a posi"),
        (lambda f: charanim.Scene("red", (9, 9)).add(f, WALK, start=-1), r"start must be a num"),
        (lambda f: charanim.Scene("red", (9, 9)).add(f, WALK, at="x"), r"at must be \(x, y\)"),
        (lambda f: charanim.Scene("red", (9, 9)).add(f, "nosuch"), r"'nosuch' is neither a BVH"),
        (lambda f: charanim.Scene("red", (9, 9)).add(f, WALK).animate(fps=-1), r"fps must be"),
    ],
)
def test_errors(figure, make, message):
    with pytest.raises(InputError, match=message):
        make(figure)


def test_the_scene_command(figure_dir, tmp_path, capsys):
    doc = {
        "size": [200, 150],
        "background": "#ffeedd",
        "fps": 10,
        "characters": [
            {"character": figure_dir.name, "motion": WALK, "at": [60, 140], "scale": 0.5,
             "frames": "0:60"},
            {"character": figure_dir.name, "motion": WALK, "at": [140, 145], "scale": 0.6,
             "start": 0.2, "frames": "0:60", "in_place": True},
        ],
    }  # fmt: skip
    spec = figure_dir.parent / "scene.json"
    spec.write_text(json.dumps(doc))
    out = tmp_path / "frames"
    code = main(["scene", str(spec), "-o", f"{out}/", "--backend", "cpu"])
    assert code == 0, capsys.readouterr().err
    assert "7 frames, 200x150 at 10 fps, 2 character(s)" in capsys.readouterr().out
    files = sorted(out.glob("frame_*.png"))
    want = charanim.Scene.from_file(spec).animate(backend="cpu").to_array()
    assert len(files) == len(want) == 7
    for f, w in zip(files, want, strict=True):
        np.testing.assert_array_equal(read_image(f)[..., :3], w[..., :3])

    doc["characters"][1]["speed"] = 2
    spec.write_text(json.dumps(doc))
    assert main(["scene", str(spec), "-o", str(tmp_path / "x.gif")]) == 2
    err = capsys.readouterr().err
    assert f"charanim: error: {spec}: characters[1]: unknown key(s) speed; allowed:" in err
    doc["characters"][1].pop("speed")
    doc["characters"][0]["motion"] = "nosuch"
    spec.write_text(json.dumps(doc))
    assert main(["scene", str(spec), "-o", str(tmp_path / "x.gif")]) == 2
    assert f"{spec}: characters[0]: motion 'nosuch' is neither" in capsys.readouterr().err
    spec.write_text("size: [1, 2]\ncast: []\n")
    assert main(["scene", str(spec), "-o", str(tmp_path / "x.gif")]) == 2
    assert "unknown key(s) cast" in capsys.readouterr().err
    assert not (tmp_path / "x.gif").exists()
