"""Bad input to charanim.render raises InputError naming the input."""

from __future__ import annotations

import numpy as np
import pytest

from charanim import _core
from charanim.errors import InputError
from charanim.render import Renderer

TEX = np.zeros((2, 2, 4), np.uint8)
POS = np.array([[0.0, 0.0], [5.0, 0.0], [0.0, 5.0]])
UV = np.zeros((3, 2))
TRI = np.array([[0, 1, 2]])


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"width": 0}, r"width must be a positive integer, got 0"),
        ({"height": 2.5}, r"height must be a positive integer, got 2.5"),
        ({"width": True}, r"width must be a positive integer, got True"),
        ({"height": 20_000}, r"height is 20000, more than 16384 pixels"),
        ({"textures": [np.zeros((1, 16385, 4), np.uint8)]}, r"textures\[0\] is 16385x1, more than"),
        (
            {"backend": "cuda"},
            r"backend must be one of \('auto', 'gpu', 'cpu', 'reference'\), got 'cuda'",
        ),
        ({"textures": TEX}, r"textures must be a list of \(h, w, 4\) uint8 arrays"),
        ({"textures": [TEX.astype(float)]}, r"textures\[0\] must be a uint8 array .* float64"),
        ({"textures": [TEX, TEX[..., :2]]}, r"textures\[1\] must have shape \(H, W, 4\)"),
        ({"textures": [np.zeros((0, 3, 4), np.uint8)]}, r"textures\[0\] must have shape"),
        (
            {"background": np.zeros((3, 8, 4), np.uint8)},
            r"background is 8x3 pixels but the output is 8x4",
        ),
        ({"background": (1, 2)}, r"background must be an \(H, W, 4\) uint8 image or an RGB\(A\)"),
        ({"background": (1, 2, 300)}, r"colour of 3 or 4 integers in 0..255, got \(1, 2, 300\)"),
        ({"background": (0, 0, 0), "transparent": True}, r"give a background or transparent"),
    ],
)
def test_bad_construction(kwargs: dict[str, object], match: str) -> None:
    args: dict[str, object] = {"width": 8, "height": 4, "textures": [TEX]}
    args.update(kwargs)
    with pytest.raises(InputError, match=match):
        Renderer(args.pop("width"), args.pop("height"), args.pop("textures"), **args)  # type: ignore[arg-type]


@pytest.mark.parametrize(
    ("layers", "match"),
    [
        ("nope", r"layers must be a list of"),
        ([], r"got 0 layers for 1 textures; give one per texture"),
        ([(POS, UV)], r"layers\[0\] must be a \(positions, uvs, triangles\[, depth\]\) tuple"),
        ([(POS[:, :1], UV, TRI)], r"layers\[0\].positions must have shape \(V, 2\), got \(3, 1\)"),
        ([(POS.astype(str), UV, TRI)], r"layers\[0\].positions must be a real array"),
        ([(np.array([[0, 0], [np.nan, 1], [2, 2]]), UV, TRI)], r"positions row 1 is \[nan, 1.0\]"),
        ([(POS * 1e7, UV, TRI)], r"positions row 1 .* within ±1.04858e\+06 pixels"),
        ([(POS, UV[:2], TRI)], r"layers\[0\].uvs has 2 rows for 3 positions"),
        ([(POS, np.full((3, 2), np.inf), TRI)], r"layers\[0\].uvs row 0 is \[inf, inf\]"),
        ([(POS, UV, TRI + 1)], r"triangles row 0 is \[1, 2, 3\], an index out of range for 3"),
        ([(POS, UV, -TRI)], r"triangles row 0 is \[0, -1, -2\], an index out of range"),
        ([(POS, UV, TRI.astype(float))], r"triangles must be an integer array"),
        ([(POS, UV, TRI[:, :2])], r"triangles must have shape \(T, 3\), got \(1, 2\)"),
        ([(POS, UV, TRI, [1.0, 2.0])], r"depth must have shape \(1,\), one per triangle"),
        ([(POS, UV, TRI, [np.nan])], r"layers\[0\].depth of triangle 0 is nan, not finite"),
        ([(0, POS, UV)], r"layers\[0\] must be a \(texture, positions, uvs, triangles\[, depth"),
        ([(1, POS, UV, TRI)], r"layers\[0\] samples texture 1, out of range for 1 textures"),
        ([(-1, POS, UV, TRI)], r"layers\[0\] samples texture -1, out of range"),
        (
            [(0, POS, UV, TRI), (POS, UV, TRI)],
            r"layers\[1\] has no texture index but others do",
        ),
        ([(0, POS[:, :1], UV, TRI)], r"layers\[0\].positions must have shape \(V, 2\)"),
        ([(True, POS, UV, TRI)], r"layers\[0\].positions must be a real array .* got bool"),
    ],
)
def test_bad_frames(layers: object, match: str) -> None:
    r = Renderer(8, 8, [TEX], backend="cpu")
    with pytest.raises(InputError, match=match):
        r.render(layers)  # type: ignore[arg-type]


def test_the_rust_side_validates_too() -> None:
    # The binding is reachable without the wrapper; it must raise, never panic.
    r = _core.Renderer(8, 8, [TEX], None, None, "cpu")
    pos = POS.astype(np.float32)
    with pytest.raises(InputError, match=r"layer 0: triangle 0 is \[0, 1, 7\], an index out"):
        r.render([(0, pos, pos, np.array([[0, 1, 7]], np.uint32), None)])
    with pytest.raises(InputError, match=r"layer 0: texture index 3 is out of range for 1"):
        r.render([(3, pos, pos, TRI.astype(np.uint32), None)])
    with pytest.raises(InputError, match=r"layers\[0\].positions must have shape \(V, 2\)"):
        r.render([(0, np.zeros((3, 3), np.float32), pos, TRI.astype(np.uint32), None)])
    message = r"backend must be 'auto', 'gpu', 'cpu' or 'reference', got \"x\""
    with pytest.raises(InputError, match=message):
        _core.Renderer(8, 8, [TEX], None, None, "x")
    with pytest.raises(InputError, match=r"the output size must be positive, got 0x8"):
        _core.Renderer(0, 8, [TEX], None, None, "cpu")
    with pytest.raises(InputError, match=r"background colour or a background image, not both"):
        _core.Renderer(8, 8, [TEX], (0, 0, 0, 0), np.zeros((8, 8, 4), np.uint8), "cpu")
