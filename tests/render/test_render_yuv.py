"""Renderer.render_yuv420p: the frame the renderer draws, converted to BT.709 yuv420p in
the core, against a floating-point oracle (tests/yuvcheck.py) on every backend."""

from __future__ import annotations

import numpy as np
import pytest
from render_scenes import gpu_available, grid, picture, wave

from charanim.errors import InputError
from charanim.render import Renderer
from yuvcheck import yuv420p_reference

NO_GPU = gpu_available()
needs_gpu = pytest.mark.skipif(NO_GPU is not None, reason=f"no wgpu adapter: {NO_GPU}")
BACKENDS = ["cpu", "reference", pytest.param("gpu", marks=needs_gpu)]


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("size", [(330, 248), (64, 2)])
def test_planes_match_the_reference_conversion(backend, size):
    w, h = size
    tex = picture()
    th, tw = tex.shape[:2]
    bg = np.random.default_rng(3).integers(0, 256, (h, w, 4), dtype=np.uint8)
    bg[..., 3] = 255
    r = Renderer(w, h, [tex], background=bg, backend=backend)
    pos, uv, tris = grid(9, 7, (10.0, 0.0, w - 10.0, h - 1.0), (tw, th))
    layers = [(wave(pos, 6.0, 0.4), uv, tris)]
    rgba = r.render(layers)
    planes = r.render_yuv420p(layers)
    assert planes.shape == (3 * h // 2, w) and planes.dtype == np.uint8
    err = np.abs(planes - yuv420p_reference(rgba))
    # Fixed point with 16 fractional bits, rounded: within 0.51 of the exact value.
    assert err.max() <= 0.51, err.max()
    assert planes[:h].min() >= 16 and planes[:h].max() <= 235
    assert planes[h:].min() >= 16 and planes[h:].max() <= 240


@pytest.mark.parametrize("size", [(31, 20), (20, 31)])
def test_odd_sizes_are_refused(size):
    r = Renderer(*size, [picture()], background=(0, 0, 0))
    with pytest.raises(InputError, match=rf"even width and height.*{size[0]}x{size[1]}"):
        r.render_yuv420p([(np.zeros((0, 2)), np.zeros((0, 2)), np.zeros((0, 3), int))])
