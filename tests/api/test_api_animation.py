"""``character.animate(...)`` -> Animation: frames, ``save`` by suffix, ``rig``, the
notebook display, and the command's errors for the same mistakes."""

from __future__ import annotations

import base64
import re
from html.parser import HTMLParser

import av
import numpy as np
import pytest
from PIL import Image
from synth import clip

import charanim
from charanim.animate import animate as animate_poses
from charanim.cli import main
from charanim.errors import InputError
from charanim.image import read_image
from charanim.rig import read_rig

WALK = "walk_cmu131_01"
OPTIONS = {"frames": "0:40:10", "fps": "clip", "backend": "cpu"}


@pytest.fixture(scope="module")
def anim(figure):
    return figure.animate(WALK, **OPTIONS)


@pytest.fixture(scope="module")
def frames(anim):
    return anim.to_array()


def test_the_frames_are_the_pipelines(figure, anim, frames):
    want = list(animate_poses(figure, clip(WALK), **OPTIONS))
    assert isinstance(anim, charanim.Animation) and len(anim) == len(want) == 4
    assert frames.shape == (4, 160, 120, 4) and frames.dtype == np.uint8
    for got, w in zip(anim, want, strict=True):
        np.testing.assert_array_equal(got, w)
    np.testing.assert_array_equal(frames, np.stack(want))


def test_every_option_of_the_pipeline_reaches_it(figure):
    """The script API takes every keyword of :func:`charanim.animate.animate` (root motion,
    feet and projection included), and hands it on: the frames are the pipeline's."""
    import inspect

    from charanim import api

    pipeline = set(inspect.signature(animate_poses).parameters) - {"character", "motion"}
    assert pipeline <= set(inspect.signature(api.animate).parameters)
    options = {**OPTIONS, "root_motion": "in-place", "feet": True, "projection": "plain"}
    got = figure.animate(WALK, **options).to_array()
    want = np.stack(list(animate_poses(figure, clip(WALK), **options)))
    np.testing.assert_array_equal(got, want)


def test_save_by_suffix(anim, frames, tmp_path):
    seen = []
    report = anim.save(tmp_path / "sheet.png", progress=seen.append)
    assert seen == [1, 2, 3, 4] and report.n_frames == 4
    sheet = read_image(tmp_path / "sheet.png")
    assert sheet.shape == (2 * 160, 2 * 120, 4)  # the default grid is near-square: 2x2
    for k, frame in enumerate(frames):
        r, c = divmod(k, 2)
        np.testing.assert_array_equal(
            sheet[160 * r : 160 * (r + 1), 120 * c : 120 * (c + 1)], frame
        )
    wide = anim.save(tmp_path / "wide.png", sprite_sheet=(4, 1), progress=False)
    assert read_image(wide.path).shape == (160, 4 * 120, 4)
    folder = anim.save(f"{tmp_path / 'frames'}/", progress=False)
    files = sorted(folder.path.glob("frame_*.png"))
    assert [read_image(f)[..., :3].tolist() for f in files] == frames[..., :3].tolist()
    for suffix in ("mp4", "webm", "gif"):
        out = anim.save(tmp_path / f"a.{suffix}", progress=False)
        with av.open(str(out.path)) as container:
            decoded = [f.to_ndarray(format="rgb24") for f in container.decode(video=0)]
        assert len(decoded) == 4 and decoded[0].shape == (160, 120, 3), suffix
        assert np.abs(decoded[2].astype(int) - frames[2, ..., :3]).mean() < 6, suffix


def test_save_errors(anim, figure, tmp_path):
    with pytest.raises(InputError, match=r"sprite_sheet needs a .png output"):
        anim.save(tmp_path / "a.gif", sprite_sheet=(2, 2))
    with pytest.raises(InputError, match=r"unsupported|suffix"):
        anim.save(tmp_path / "a.avi")
    clear = figure.animate(WALK, transparent=True, **OPTIONS)
    with pytest.raises(InputError, match=r"alpha"):
        clear.save(tmp_path / "a.mp4")
    assert not list(tmp_path.iterdir())


def test_rig(anim, tmp_path):
    report = anim.rig(tmp_path / "walk.json")
    rig = read_rig(report.path)
    assert report.n_frames == len(rig["frames"]) == 4
    assert [layer["texture"] for layer in rig["mesh"]["layers"]] == [
        f"walk.{k}_{name}.png" for k, name in enumerate(anim.character.layer_names)
    ]
    assert all((tmp_path / layer["texture"]).is_file() for layer in rig["mesh"]["layers"])
    meshes = anim.meshes()
    np.testing.assert_allclose(rig["frames"][3]["vertices"], meshes.vertices[3], atol=0.006)


class _Videos(HTMLParser):
    def __init__(self) -> None:
        super().__init__()
        self.videos: list[dict] = []
        self.sources: list[dict] = []
        self.open = 0

    def handle_starttag(self, tag, attrs):
        if tag == "video":
            self.videos.append(dict(attrs))
            self.open += 1
        elif tag == "source":
            self.sources.append(dict(attrs))

    def handle_endtag(self, tag):
        if tag == "video":
            self.open -= 1


def _embedded(html: str, kind: str, tmp_path) -> list[np.ndarray]:
    p = _Videos()
    p.feed(html)
    p.close()
    assert p.open == 0 and len(p.videos) == 1 and len(p.sources) == 1
    assert {"autoplay", "loop", "muted", "playsinline"} <= set(p.videos[0])
    source = p.sources[0]
    assert source["type"] == f"video/{kind}"
    head = f"data:video/{kind};base64,"
    assert source["src"].startswith(head)
    video = tmp_path / f"shown.{kind}"
    video.write_bytes(base64.b64decode(source["src"][len(head) :], validate=True))
    with av.open(str(video)) as container:
        return [f.to_ndarray(format="rgba") for f in container.decode(video=0)]


def test_the_notebook_display_is_an_embedded_looping_video(anim, frames, figure, tmp_path):
    bundle = anim._repr_mimebundle_()
    assert set(bundle) == {"text/html", "text/plain"} and bundle["text/plain"] == repr(anim)
    assert anim._repr_html_() == bundle["text/html"]
    shown = _embedded(bundle["text/html"], "mp4", tmp_path)
    assert len(shown) == len(frames) and shown[0].shape == (160, 120, 4)
    assert np.abs(shown[1][..., :3].astype(int) - frames[1, ..., :3]).mean() < 6
    clear = figure.animate(WALK, transparent=True, **OPTIONS)
    assert len(_embedded(clear._repr_html_(), "webm", tmp_path)) == len(frames)
    with pytest.raises(InputError, match=r"format must be 'mp4' or 'webm'"):
        anim.to_html(format="gif")


def test_the_commands_errors_for_the_same_mistakes(figure, figure_dir, tmp_path, capsys):
    argv = ["animate", figure_dir, "--motion", "nosuch", "-o", tmp_path / "o.gif"]
    assert main([str(a) for a in argv]) == 2
    said = capsys.readouterr().err.removeprefix("charanim: error: ").strip()
    assert said.startswith("motion 'nosuch' is neither a BVH file nor a bundled clip")
    with pytest.raises(InputError, match=f"^{re.escape(said)}$"):
        figure.animate("nosuch")
    for flag, value, option in (
        ("--frames", "a:b", {"frames": "a:b"}),
        ("--size", "big", {"size": "big"}),
        ("--frames", "30:10", {"frames": "30:10"}),
    ):
        argv = ["animate", figure_dir, "--motion", WALK, flag, value, "-o", tmp_path / "o.gif"]
        assert main([str(a) for a in argv]) == 2
        said = capsys.readouterr().err.removeprefix("charanim: error: ").strip()
        with pytest.raises(InputError, match=f"^{re.escape(said)}$"):
            figure.animate(WALK, **option)
    # A picture with nobody in it: the command and the API name the editor alike.
    photo = tmp_path / "blank.png"
    Image.fromarray(np.full((240, 180, 3), 255, np.uint8)).save(photo)
    assert main(["animate", str(photo), "--motion", WALK, "-o", str(tmp_path / "o.gif")]) == 2
    said = capsys.readouterr().err.removeprefix("charanim: error: ").strip()
    assert said.startswith(f"no joints given for {photo} ") and "charanim edit" in said
    with pytest.raises(InputError, match=f"^{re.escape(said)}$"):
        charanim.prepare(photo)
    with pytest.raises(InputError, match=f"^no character or picture at {re.escape(str(photo))}x$"):
        charanim.load_or_prepare(f"{photo}x")
    with pytest.raises(InputError, match=r"character must be a Character .* got str"):
        charanim.api.animate("ad_char1", WALK)
    with pytest.raises(InputError, match=r"deformer must be one of asap, arap, got 'x'"):
        figure.animate(WALK, deformer="x")
    with pytest.raises(TypeError, match=r"unexpected keyword argument 'speed'"):
        figure.animate(WALK, speed=2)
