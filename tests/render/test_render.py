"""charanim.render through the binding: known answers, the bundled picture drawn 1:1, a
golden image, and the wgpu backend and the fast CPU rasteriser against the reference one."""

from __future__ import annotations

import logging
import os
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from numpy.typing import NDArray
from PIL import Image
from render_scenes import GOLDEN, gpu_available, grid, picture, premultiplied, wave

import charanim.render as render_module
from charanim.errors import NumericalError
from charanim.render import Renderer

NO_GPU = gpu_available()
needs_gpu = pytest.mark.skipif(NO_GPU is not None, reason=f"no wgpu adapter: {NO_GPU}")
BACKENDS = ["cpu", "reference", pytest.param("gpu", marks=needs_gpu)]


def quad(w: int, h: int) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    pos = np.array([[-0.5, -0.5], [w - 0.5, -0.5], [w - 0.5, h - 0.5], [-0.5, h - 0.5]])
    return pos, np.array([[0, 1, 2], [0, 2, 3]])


def rng_texture(w: int, h: int, seed: int, alpha: bool = False) -> NDArray[np.uint8]:
    tex = np.random.default_rng(seed).integers(0, 256, (h, w, 4), dtype=np.uint8)
    if not alpha:
        tex[..., 3] = 255
    return tex


def compare(
    actual: NDArray[np.uint8],
    expected: NDArray[np.uint8],
    tmp_path: Path,
    name: str,
    tolerance: int = 2,
    fraction: float = 1e-3,
) -> None:
    """Premultiplied frames agree within ``tolerance`` per channel except for at most
    ``fraction`` of the pixels; on failure write the actual and the difference images
    into ``tmp_path`` and say where."""
    diff = np.abs(premultiplied(actual) - premultiplied(expected)).max(axis=-1)
    over = int((diff > tolerance).sum())
    if over > fraction * diff.size:
        Image.fromarray(actual).save(tmp_path / f"{name}-actual.png")
        Image.fromarray(expected).save(tmp_path / f"{name}-expected.png")
        scaled = np.clip(diff.astype(np.int64) * 32, 0, 255).astype(np.uint8)
        Image.fromarray(scaled).save(tmp_path / f"{name}-diff.png")
        print(f"wrote {tmp_path / name}-actual.png, -expected.png and -diff.png")
        pytest.fail(
            f"{name}: {over} of {diff.size} pixels differ by more than {tolerance} "
            f"(max {int(diff.max())})"
        )


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("size", [(64, 48), (333, 392), (1, 1)])
def test_a_full_screen_quad_reproduces_an_opaque_texture_exactly(
    backend: str, size: tuple[int, int]
) -> None:
    w, h = size
    tex = rng_texture(w, h, seed=w)
    pos, tris = quad(w, h)
    r = Renderer(w, h, [tex], transparent=True, backend=backend)
    out = r.render([(pos, pos, tris, None)])
    assert out.shape == (h, w, 4) and out.dtype == np.uint8
    np.testing.assert_array_equal(out, tex)


@pytest.mark.parametrize("backend", BACKENDS)
def test_the_bundled_picture_on_a_triangulated_quad_comes_back_1_to_1(
    backend: str, tmp_path: Path
) -> None:
    pic = picture()
    h, w = pic.shape[:2]
    pos, uv, tris = grid(9, 11, (-0.5, -0.5, w - 0.5, h - 0.5), (w, h))
    np.testing.assert_allclose(pos, uv, atol=1e-9)
    r = Renderer(w, h, [pic], transparent=True, backend=backend)
    out = r.render([(pos, uv, tris)])
    # Opaque pixels exactly; translucent ones through premultiplication, within rounding.
    opaque = pic[..., 3] == 255
    np.testing.assert_array_equal(out[opaque], pic[opaque])
    np.testing.assert_array_equal(out[..., 3], pic[..., 3])
    compare(out, pic, tmp_path, f"picture-1to1-{backend}", tolerance=1, fraction=0.0)


def golden_scene() -> tuple[NDArray[np.uint8], list[tuple[Any, ...]], tuple[int, int]]:
    """The bundled picture on a waving grid, two layers (the second half-size, in front,
    with per-triangle depth), 400x320 over a background colour."""
    pic = picture()
    h, w = pic.shape[:2]
    pos, uv, tris = grid(16, 20, (20.0, 10.0, 20.0 + w * 0.55, 10.0 + h * 0.5), (w, h))
    back = wave(pos, 18.0, 0.3)
    pos2, uv2, tris2 = grid(8, 10, (200.0, 60.0, 200.0 + w * 0.3, 60.0 + h * 0.4), (w, h))
    front = wave(pos2, -10.0, 1.1)
    depth = np.sin(np.arange(len(tris2)) * 0.37)
    layers = [(back, uv, tris, None), (front, uv2, tris2, depth)]
    return pic, layers, (400, 320)


@pytest.mark.parametrize("backend", BACKENDS)
def test_the_golden_frame(backend: str, tmp_path: Path) -> None:
    pic, layers, (w, h) = golden_scene()
    r = Renderer(w, h, [pic, pic], background=(235, 225, 200), backend=backend)
    out = r.render(layers)
    path = GOLDEN / "two_layers_wave.png"
    if os.environ.get("CHARANIM_GOLDEN_UPDATE") and backend == "reference":
        Image.fromarray(out).save(path)
    with Image.open(path) as im:
        expected = np.asarray(im.convert("RGBA"))
    assert (out[..., 3] == 255).all()
    compare(out, expected, tmp_path, f"golden-{backend}")


@pytest.mark.parametrize("backend", ["cpu", pytest.param("gpu", marks=needs_gpu)])
@pytest.mark.parametrize("transparent", [False, True])
def test_backends_agree_with_the_reference_on_a_deformed_translucent_scene(
    backend: str, transparent: bool, tmp_path: Path
) -> None:
    """wgpu within 2/255 of the reference rasteriser (but for a few edge pixels); the fast
    CPU one within 1/255 on every pixel, with the same coverage."""
    pic, layers, (w, h) = golden_scene()
    pic = pic.copy()
    pic[..., 3] = (pic[..., 3].astype(np.int64) * 3 // 4).astype(np.uint8)  # translucent
    bg = None if transparent else (30, 60, 90)
    frames = [
        Renderer(w, h, [pic, pic], background=bg, transparent=transparent, backend=b).render(layers)
        for b in (backend, "reference")
    ]
    if backend == "gpu":
        compare(frames[0], frames[1], tmp_path, f"gpu-vs-reference-{transparent}")
    else:
        compare(frames[0], frames[1], tmp_path, f"cpu-vs-reference-{transparent}", 1, 0.0)
        np.testing.assert_array_equal(frames[0][..., 3] > 0, frames[1][..., 3] > 0)
    assert (frames[0][..., 3] > 0).sum() > 10_000  # something was drawn


@pytest.mark.parametrize("backend", BACKENDS)
def test_over_blending_and_depth_order(backend: str) -> None:
    red = np.array([[[250, 10, 0, 100]]], np.uint8)
    blue = np.array([[[0, 20, 240, 150]]], np.uint8)
    pos = np.array([[2.0, 2.0], [30.0, 2.0], [2.0, 30.0]])
    uv = np.zeros((3, 2))
    tri = np.array([[0, 1, 2]])
    r = Renderer(32, 32, [red, blue], background=(255, 255, 255, 255), backend=backend)
    out = r.render([(pos, uv, tri, None), (pos, uv, tri, None)])
    # blue over red over white, 8-bit after each step (worked in the Rust tests).
    assert out[10, 10].tolist() == [104, 77, 205, 255]
    assert out[31, 31].tolist() == [255, 255, 255, 255]

    # Depth within one layer: two triangles over the same pixels, red texel 0 and green
    # texel 1 of a 2x1 texture; the larger depth is drawn first.
    tex = np.array([[[255, 0, 0, 255], [0, 255, 0, 255]]], np.uint8)
    pos2 = np.concatenate([pos, pos])
    uv2 = np.array([[0.0, 0.0]] * 3 + [[1.0, 0.0]] * 3)
    tris = np.array([[0, 1, 2], [3, 4, 5]])
    r = Renderer(32, 32, [tex], backend=backend)
    colour = {
        depth: r.render([(pos2, uv2, tris, depth)])[5, 5].tolist()
        for depth in [None, (1.0, 2.0), (2.0, 1.0), (3.0, 3.0)]
    }
    assert colour[None] == [0, 255, 0, 255]
    assert colour[(1.0, 2.0)] == [255, 0, 0, 255]
    assert colour[(2.0, 1.0)] == [0, 255, 0, 255]
    assert colour[(3.0, 3.0)] == [0, 255, 0, 255]


@pytest.mark.parametrize("backend", BACKENDS)
def test_background_picture_and_reuse_across_frames(backend: str) -> None:
    bg = rng_texture(37, 23, seed=5)
    tex = rng_texture(8, 8, seed=6)
    r = Renderer(37, 23, [tex], background=bg, backend=backend)
    assert (r.render([(np.zeros((0, 2)), np.zeros((0, 2)), np.zeros((0, 3), int))]) == bg).all()
    pos, tris = quad(8, 8)
    for dx in range(3):
        out = r.render([(pos + np.array([dx, 0]), pos, tris)])
        np.testing.assert_array_equal(out[:8, dx : dx + 8], tex)
        np.testing.assert_array_equal(out[8:], bg[8:])


def test_the_backend_and_adapter_are_reported(
    monkeypatch: pytest.MonkeyPatch, caplog: pytest.LogCaptureFixture
) -> None:
    monkeypatch.setattr(render_module, "_software_reported", False)
    tex = [np.zeros((1, 1, 4), np.uint8)]
    r = Renderer(4, 4, tex, backend="cpu")
    assert r.backend == "cpu" and "CPU" in r.adapter_info and r.fallback_reason is None
    assert repr(r) == "Renderer(4x4, backend='cpu')"
    ref = Renderer(4, 4, tex, backend="reference")
    assert ref.backend == "reference" and "reference" in ref.adapter_info
    with caplog.at_level(logging.INFO, logger="charanim.render"):
        auto = Renderer(4, 4, tex)
        Renderer(4, 4, tex)
    if NO_GPU is not None:
        assert auto.backend == "cpu"
        return
    gpu = Renderer(4, 4, tex, backend="gpu")
    assert auto.fallback_reason is None
    if ", Cpu," in gpu.adapter_info:
        # A software adapter (lavapipe): auto draws on the CPU and names what it passed over.
        assert auto.backend == "cpu" and gpu.adapter_info.split(" (")[0] in auto.adapter_info
        # Said once, at INFO (it is not a failure).
        lines = [r.getMessage() for r in caplog.records if r.levelno == logging.INFO]
        assert len(lines) == 1 and "software" in lines[0], lines
    else:
        assert auto.backend == "gpu" and auto.adapter_info == gpu.adapter_info


def test_auto_falls_back_to_the_cpu_and_says_so_once(
    monkeypatch: pytest.MonkeyPatch, caplog: pytest.LogCaptureFixture
) -> None:
    # No Metal backend is built on Linux, so asking wgpu for it finds no adapter.
    monkeypatch.setenv("WGPU_BACKEND", "metal")
    monkeypatch.setattr(render_module, "_fallback_reported", False)
    tex = [np.zeros((1, 1, 4), np.uint8)]
    with caplog.at_level(logging.WARNING, logger="charanim.render"):
        a = Renderer(4, 4, tex)
        b = Renderer(4, 4, tex)
    assert a.backend == b.backend == "cpu"
    assert a.fallback_reason is not None and "no wgpu adapter" in a.fallback_reason
    lines = [rec.getMessage() for rec in caplog.records]
    assert len(lines) == 1 and "rendering on the CPU" in lines[0]
    with pytest.raises(NumericalError, match="no wgpu adapter could be had"):
        Renderer(4, 4, tex, backend="gpu")


@pytest.mark.parametrize("backend", BACKENDS)
def test_layers_name_their_texture_and_draw_in_the_order_given(backend: str) -> None:
    """(texture, positions, uvs, triangles, depth) tuples: any order, any count; the last
    drawn is on top, and the identity order matches the one-per-texture form."""
    red = np.zeros((4, 4, 4), np.uint8) + np.array([255, 0, 0, 255], np.uint8)
    blue = np.zeros((4, 4, 4), np.uint8) + np.array([0, 0, 255, 255], np.uint8)
    r = Renderer(8, 8, [red, blue], background=(0, 0, 0), backend=backend)
    pos, tris = quad(8, 8)
    uvs = np.array([[-0.5, -0.5], [3.5, -0.5], [3.5, 3.5], [-0.5, 3.5]])
    left = pos * [0.5, 1.0] - [0.25, 0.0]  # the left half only
    implicit = r.render([(pos, uvs, tris, None), (left, uvs, tris)])
    explicit = r.render([(0, pos, uvs, tris, None), (1, left, uvs, tris)])
    np.testing.assert_array_equal(implicit, explicit)
    np.testing.assert_array_equal(explicit[:, :4, :3], np.broadcast_to([0, 0, 255], (8, 4, 3)))
    np.testing.assert_array_equal(explicit[:, 4:, :3], np.broadcast_to([255, 0, 0], (8, 4, 3)))
    # Blue first, red over it: the red layer covers everything.
    swapped = r.render([(np.int64(1), left, uvs, tris, None), (0, pos, uvs, tris, None)])
    np.testing.assert_array_equal(swapped[..., :3], np.broadcast_to([255, 0, 0], (8, 8, 3)))
    # One texture twice, the other not at all.
    twice = r.render([(1, pos, uvs, tris), (1, left, uvs, tris)])
    np.testing.assert_array_equal(twice[..., :3], np.broadcast_to([0, 0, 255], (8, 8, 3)))
