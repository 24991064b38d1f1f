"""The drawing path of detection: a drawn figure's mask and joints from the picture alone.

Truth: ``truth/<name>.joints.json`` are the AnimatedDrawings joints of each drawing (its pose
model's output), corrected by hand where they are off (``truth/README.md`` lists each change).
The masks are AnimatedDrawings' own ``mask.png``. Errors are in torso lengths (mid-shoulders to
mid-hips of the truth), as PCK is.
"""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np
import pytest
from PIL import Image

from charanim.detect.drawing import DrawingResult, detect_drawing
from charanim.errors import ImageError
from charanim.skeleton import INDEX, JOINTS, MIRROR

HERE = Path(__file__).parent
CHARACTERS = HERE.parents[1] / "python" / "charanim" / "data" / "characters"
FOLDERS = {
    "ad_char1": CHARACTERS / "ad_char1",
    "ad_char2": CHARACTERS / "ad_char2",
    "ad_char4": CHARACTERS / "ad_char4",
    "ad_char3": HERE / "data" / "ad_char3",
}

#: Floors of the mask's IoU with AnimatedDrawings' mask, per drawing (measured: 0.976, 0.969,
#: 0.896, 0.962; ad_char4's paper has a shadow along its lower left edge that joins the figure).
IOU_FLOOR = {"ad_char1": 0.95, "ad_char2": 0.95, "ad_char4": 0.87, "ad_char3": 0.94}
#: Floor of each drawing's PCK@0.2 (fraction of the 16 joints within 0.2 torso of the truth).
PCK_FLOOR = {"ad_char1": 0.6, "ad_char2": 0.6, "ad_char4": 0.6, "ad_char3": 0.6}


def _load(name: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    folder = FOLDERS[name]
    rgb = np.array(Image.open(folder / "texture.png").convert("RGB"))
    mask = np.array(Image.open(folder / "mask.png")) > 0
    doc = json.loads((HERE / "truth" / f"{name}.joints.json").read_text())
    truth = np.array([doc["joints"][n] for n in JOINTS], dtype=np.float64)
    return rgb, mask, truth


def _torso(joints: np.ndarray) -> float:
    shoulders = 0.5 * (joints[INDEX["l_shoulder"]] + joints[INDEX["r_shoulder"]])
    hips = 0.5 * (joints[INDEX["l_hip"]] + joints[INDEX["r_hip"]])
    return float(np.linalg.norm(shoulders - hips))


def _errors(result: DrawingResult, truth: np.ndarray) -> np.ndarray:
    got = np.array([result.joints[n] for n in JOINTS])
    return np.linalg.norm(got - truth, axis=1) / _torso(truth)


@pytest.fixture(scope="module")
def detected() -> dict[str, DrawingResult]:
    return {name: detect_drawing(_load(name)[0]) for name in FOLDERS}


@pytest.mark.parametrize("name", sorted(FOLDERS))
def test_mask_overlaps_the_hand_mask(name: str, detected: dict[str, DrawingResult]) -> None:
    _, hand, _ = _load(name)
    result = detected[name]
    assert result.mask.shape == hand.shape and result.mask.dtype == np.float32
    assert result.mask.min() >= 0.0 and result.mask.max() <= 1.0
    ours = result.mask > 0.5
    iou = (ours & hand).sum() / (ours | hand).sum()
    assert iou >= IOU_FLOOR[name], f"{name}: mask IoU {iou:.3f}"


@pytest.mark.parametrize("name", sorted(FOLDERS))
def test_joints_near_the_corrected_truth(name: str, detected: dict[str, DrawingResult]) -> None:
    _, _, truth = _load(name)
    result = detected[name]
    assert sorted(result.joints) == sorted(JOINTS) == sorted(result.confidence)
    assert all(0.0 <= c <= 1.0 for c in result.confidence.values())
    err = _errors(result, truth)
    pck = float(np.mean(err < 0.2))
    assert pck >= PCK_FLOOR[name], f"{name}: PCK@0.2 {pck:.2f}, errors {np.round(err, 2)}"
    assert result.score > 0.5


@pytest.mark.parametrize("name", sorted(FOLDERS))
def test_left_and_right_are_the_characters_own(
    name: str, detected: dict[str, DrawingResult]
) -> None:
    """No side is swapped: each limb's joints are nearer the truth than the mirror's are."""
    _, _, truth = _load(name)
    got = np.array([detected[name].joints[n] for n in JOINTS])
    own = np.linalg.norm(got - truth, axis=1).sum()
    mirrored = np.linalg.norm(got[list(MIRROR)] - truth, axis=1).sum()
    assert own < mirrored


def test_blank_page_has_no_figure() -> None:
    rng = np.random.default_rng(1)
    page = np.full((300, 240, 3), (236, 232, 222), dtype=np.float64)
    page += np.linspace(-12, 6, 240)[None, :, None]  # a lamp's falloff across the paper
    page += rng.normal(0, 2.0, page.shape)  # the camera's noise
    result = detect_drawing(np.clip(page, 0, 255).astype(np.uint8))
    assert result.score == 0.0
    assert result.joints == {} and result.confidence == {}
    assert result.mask.shape == (300, 240) and not result.mask.any()


def test_given_mask_is_used() -> None:
    rgb, hand, _ = _load("ad_char2")
    result = detect_drawing(rgb, mask=hand.astype(np.uint8) * 255)
    assert np.array_equal(result.mask > 0.5, hand)
    assert sorted(result.joints) == sorted(JOINTS)


@pytest.mark.parametrize(
    ("picture", "message"),
    [
        (np.zeros((40, 40, 3), dtype=np.float32), "must be a uint8 array"),
        (np.zeros((40, 40, 2), dtype=np.uint8), r"must be an \(H, W\), \(H, W, 3\)"),
        (np.zeros((8, 40, 3), dtype=np.uint8), "too small"),
    ],
)
def test_bad_pictures_are_refused(picture: np.ndarray, message: str) -> None:
    with pytest.raises(ImageError, match=message):
        detect_drawing(picture)


def test_bad_mask_is_refused() -> None:
    rgb = np.full((60, 50, 3), 230, dtype=np.uint8)
    with pytest.raises(ImageError, match="mask is 40x60 but the picture is 50x60"):
        detect_drawing(rgb, mask=np.ones((60, 40), dtype=bool))
    with pytest.raises(ImageError, match="mask is empty"):
        detect_drawing(rgb, mask=np.zeros((60, 50), dtype=bool))


# Synthetic drawings with known joints: a pose drawn on paper, as a stick figure (strokes and a
# ring for the head) or as a child draws a body (outlined capsules, a trunk and a round head).

PAPER = (236, 231, 220)
INK = (45, 42, 70)


def _pose(arms: tuple[float, float, float, float], legs: tuple[float, float]) -> np.ndarray:
    """16 joints (x, y) of a front-facing figure, in a 300x400 picture.

    ``arms`` is (left upper, left fore, right upper, right fore) in degrees from hanging straight
    down, outwards positive; ``legs`` (left, right) likewise. The character's left is on the
    viewer's right.
    """
    j = {"pelvis": np.array([150.0, 235.0]), "neck": np.array([150.0, 130.0])}
    j["spine"] = 0.5 * (j["pelvis"] + j["neck"])
    j["head"] = j["neck"] + (0.0, -48.0)

    def down(deg: float, sign: float) -> np.ndarray:
        a = np.radians(deg)
        return np.array([sign * np.sin(a), np.cos(a)])

    for side, sign, (up, fore) in (("l", 1.0, arms[:2]), ("r", -1.0, arms[2:])):
        j[f"{side}_shoulder"] = j["neck"] + (sign * 30.0, 4.0)
        j[f"{side}_elbow"] = j[f"{side}_shoulder"] + 52.0 * down(up, sign)
        j[f"{side}_wrist"] = j[f"{side}_elbow"] + 46.0 * down(fore, sign)
    for side, sign, deg in (("l", 1.0, legs[0]), ("r", -1.0, legs[1])):
        j[f"{side}_hip"] = j["pelvis"] + (sign * 18.0, 0.0)
        j[f"{side}_knee"] = j[f"{side}_hip"] + 66.0 * down(deg, sign)
        j[f"{side}_ankle"] = j[f"{side}_knee"] + 62.0 * down(deg * 0.6, sign)
    return np.array([j[n] for n in JOINTS])


#: Floors of the synthetic figures' mask IoU (measured 0.76 for strokes, 0.85 for capsules) ...
SYNTH_IOU_FLOOR = {"stick": 0.72, "capsules": 0.82}
#: ... and of their PCK@0.2 (measured 0.81-1.0).
SYNTH_PCK_FLOOR = 0.8

POSES = {
    "arms_down_out": ((35.0, 30.0, 35.0, 30.0), (12.0, 12.0)),
    "arms_raised": ((120.0, 160.0, 120.0, 160.0), (10.0, 14.0)),
    "wave_and_step": ((100.0, 150.0, 30.0, 20.0), (25.0, 6.0)),
    "arms_level": ((90.0, 90.0, 90.0, 95.0), (8.0, 8.0)),
}


def _paper(shape: tuple[int, int], seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    page = np.empty((*shape, 3), dtype=np.float64)
    page[:] = PAPER
    page += np.linspace(-10.0, 5.0, shape[0])[:, None, None]  # uneven light
    page += rng.normal(0.0, 2.0, page.shape)
    return page


def _draw(joints: np.ndarray, style: str, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """The drawing (H, W, 3) uint8 and its figure mask (H, W) bool."""
    h, w = 400, 300
    p = {n: tuple(round(v) for v in joints[INDEX[n]]) for n in JOINTS}
    limbs = [
        (a, b)
        for s in "lr"
        for a, b in (
            (f"{s}_shoulder", f"{s}_elbow"),
            (f"{s}_elbow", f"{s}_wrist"),
            (f"{s}_hip", f"{s}_knee"),
            (f"{s}_knee", f"{s}_ankle"),
        )
    ]
    ink = np.zeros((h, w), dtype=np.uint8)
    fill = np.zeros((h, w), dtype=np.uint8)
    if style == "stick":
        for a, b in [*limbs, ("neck", "pelvis"), ("l_shoulder", "r_shoulder"), ("l_hip", "r_hip")]:
            cv2.line(ink, p[a], p[b], 255, 5, cv2.LINE_AA)
        cv2.line(ink, p["neck"], (p["head"][0], p["head"][1] + 26), 255, 5, cv2.LINE_AA)
        cv2.circle(ink, p["head"], 28, 255, 4, cv2.LINE_AA)
        figure = ink > 0
        figure = figure | (cv2.circle(np.zeros_like(ink), p["head"], 28, 255, -1) > 0)
    else:  # outlined capsules: ink drawn wide, then the inside painted over it
        parts = [(a, b, 9) for a, b in limbs]
        parts += [("neck", "head", 8)]
        for a, b, r in parts:
            cv2.line(ink, p[a], p[b], 255, 2 * r + 6, cv2.LINE_AA)
            cv2.line(fill, p[a], p[b], 255, 2 * r, cv2.LINE_AA)
        centre = (p["spine"][0], p["spine"][1] + 4)
        cv2.ellipse(ink, centre, (37, 62), 0, 0, 360, 255, -1, cv2.LINE_AA)
        cv2.ellipse(fill, centre, (34, 59), 0, 0, 360, 255, -1, cv2.LINE_AA)
        cv2.circle(ink, p["head"], 32, 255, -1, cv2.LINE_AA)
        cv2.circle(fill, p["head"], 29, 255, -1, cv2.LINE_AA)
        figure = ink > 127
    page = _paper((h, w), seed)
    a = ink.astype(np.float64)[..., None] / 255.0
    page = page * (1 - a) + np.array(INK, dtype=np.float64) * a
    f = fill.astype(np.float64)[..., None] / 255.0
    page = page * (1 - f) + np.array((250.0, 236.0, 205.0)) * f  # a pale crayon inside
    return np.clip(page, 0, 255).astype(np.uint8), figure


@pytest.mark.parametrize("style", ["stick", "capsules"])
@pytest.mark.parametrize("pose", sorted(POSES))
def test_synthetic_figure_is_recovered(pose: str, style: str) -> None:
    truth = _pose(*POSES[pose])
    rgb, figure = _draw(truth, style, seed=len(pose))
    result = detect_drawing(rgb)
    ours = result.mask > 0.5
    iou = (ours & figure).sum() / (ours | figure).sum()
    # The mask takes in the strokes' soft rim (it is grown by about 2 pixels here, as
    # AnimatedDrawings' masks are), which costs a 5-pixel stroke a quarter of its IoU.
    assert iou >= SYNTH_IOU_FLOOR[style], f"{pose}/{style}: mask IoU {iou:.3f}"
    assert result.score > 0.5
    err = _errors(result, truth)
    bad = {n: round(float(e), 2) for n, e in zip(JOINTS, err, strict=True) if e >= 0.2}
    pck = float(np.mean(err < 0.2))
    assert pck >= SYNTH_PCK_FLOOR, f"{pose}/{style}: off by more than 0.2 torso: {bad}"


def test_the_figure_is_chosen_over_a_larger_drawing() -> None:
    """A page with a big sun beside the figure: the piece that looks like a figure wins."""
    truth = _pose(*POSES["arms_level"])
    rgb, figure = _draw(truth, "capsules")
    page = np.concatenate([rgb, _paper((400, 300), 7).astype(np.uint8)], axis=1)
    cv2.circle(page, (450, 200), 120, INK, 4, cv2.LINE_AA)  # the sun: larger than the figure
    result = detect_drawing(page)
    ours = result.mask[:, :300] > 0.5
    assert not (result.mask[:, 300:] > 0.5).any()
    assert (ours & figure).sum() / (ours | figure).sum() >= SYNTH_IOU_FLOOR["capsules"]
    assert np.mean(_errors(result, truth) < 0.2) >= SYNTH_PCK_FLOOR


def test_the_table_around_a_photographed_page_is_not_the_figure() -> None:
    """The page lies on a dark table, the figure's feet near the page's lower edge."""
    truth = _pose(*POSES["arms_raised"])
    rgb, figure = _draw(truth, "stick", seed=3)
    rng = np.random.default_rng(5)
    table = np.clip(rng.normal((70, 52, 40), 6.0, (560, 420, 3)), 0, 255).astype(np.uint8)
    table[100:500, 60:360] = rgb[:, :]  # the page, 60 px from the table's edges
    result = detect_drawing(table)
    ours = result.mask[100:500, 60:360] > 0.5
    assert (result.mask > 0.5).sum() == ours.sum(), "the mask reaches onto the table"
    # All of the figure, and next to nothing farther than its strokes' soft rim (4 px) from it
    # (the closing that joins strokes fills the sharpest corners between them).
    assert (ours & figure).sum() >= 0.97 * figure.sum()
    near = cv2.dilate(figure.astype(np.uint8), np.ones((9, 9), np.uint8)) > 0
    assert (ours & ~near).sum() <= 0.002 * ours.sum()
    got = np.array([result.joints[n] for n in JOINTS]) - (60, 100)
    assert np.mean(np.linalg.norm(got - truth, axis=1) / _torso(truth) < 0.2) >= SYNTH_PCK_FLOOR
