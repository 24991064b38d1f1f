"""A large BVH file is read without needing many times its size in memory."""

from __future__ import annotations

import io
import tracemalloc
from pathlib import Path

import numpy as np
import pytest

import charanim
from charanim.motion import read_bvh

MOTIONS = Path(charanim.__file__).parent / "data" / "motions"


@pytest.fixture(scope="module")
def big_file(tmp_path_factory) -> tuple[Path, np.ndarray, int]:
    """About 25 MB: the CMU walk's hierarchy (96 channels) over 26,000 random frames."""
    src = (MOTIONS / "walk_cmu131_01.bvh").read_bytes()
    hierarchy = src[: src.index(b"MOTION")]
    rng = np.random.default_rng(0)
    block = np.round(rng.uniform(-180.0, 180.0, size=(2000, 96)), 4)
    text = io.StringIO()
    np.savetxt(text, block, fmt="%.4f")
    body = text.getvalue().replace("\n", "\r\n").encode()  # CRLF, as in the real file
    reps = 13
    path = tmp_path_factory.mktemp("big") / "big.bvh"
    with path.open("wb") as f:
        f.write(hierarchy + b"MOTION\r\nFrames: %d\r\nFrame Time: .0083333\r\n" % (2000 * reps))
        for _ in range(reps):
            f.write(body)
    return path, block, reps


def test_peak_memory_is_a_small_multiple_of_the_file(big_file):
    path, block, reps = big_file
    size = path.stat().st_size
    assert size > 20e6
    tracemalloc.start()
    try:
        bvh = read_bvh(path)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert bvh.motion.shape == (2000 * reps, 96)
    np.testing.assert_array_equal(bvh.motion[:2000], block)
    np.testing.assert_array_equal(bvh.motion[-2000:], block)
    # the (F, C) float64 result alone is about 0.8x this file; the parse adds a few MiB
    assert peak < 3 * size, f"peak {peak / 1e6:.1f} MB for a {size / 1e6:.1f} MB file"
