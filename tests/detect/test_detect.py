"""charanim.detect on the bundled photos (against their hand-placed joints) and on bad input."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest

import charanim
from charanim import data
from charanim.detect import model_files
from charanim.errors import ImageError, InputError, ModelFileError
from charanim.image import read_image
from charanim.joints import read_joints, write_joints
from charanim.skeleton import JOINTS

PHOTOS = ["photo_skier_coco785", "photo_street_man_usgov"]


def torso(j) -> float:  # type: ignore[no-untyped-def]
    return float(np.linalg.norm(np.subtract(j.joints["neck"], j.joints["pelvis"])))


def errors_of(found, hand) -> np.ndarray:  # type: ignore[no-untyped-def]
    """Each joint's distance to the hand-placed one, in torso lengths of the hand joints."""
    return np.linalg.norm(found.to_array(JOINTS) - hand.to_array(JOINTS), axis=1) / torso(hand)


@pytest.fixture(scope="module")
def skier() -> np.ndarray:
    return read_image(data.character_picture("photo_skier_coco785"))[..., :3].copy()


@pytest.mark.parametrize("name", PHOTOS)
def test_bundled_photos_match_their_hand_joints(name: str) -> None:
    hand = read_joints(data.character_joints(name))
    d = charanim.detect(data.character_picture(name))
    assert d.source == "photo" and "upright person" in d.reason
    assert (d.joints.width, d.joints.height) == (hand.width, hand.height)
    e = errors_of(d.joints, hand)
    # Tolerances: every joint within 0.3 of the torso, 0.2 (PCK@0.2) for all but one, and
    # the median within 0.1 (the hand placements differ from BlazePose's hip convention).
    assert e.max() < 0.3, dict(zip(JOINTS, e.round(3), strict=True))
    assert (e < 0.2).mean() >= 15 / 16
    assert np.median(e) < 0.1
    # No left/right swap: each joint is nearer its own hand joint than its mirror's.
    mirrored = errors_of(d.joints.mirrored(), hand)
    sided = [i for i, n in enumerate(JOINTS) if n[:2] in ("l_", "r_")]
    assert (e[sided] < mirrored[sided]).mean() >= 0.8
    assert not d.joints.inactive
    assert all(0.5 <= d.joints.confidence[n] <= 1.0 for n in JOINTS)
    # The mask covers the person: most joints lie on it, and it is not the whole picture.
    xy = d.joints.to_array(JOINTS).round().astype(int)
    assert (d.mask[xy[:, 1], xy[:, 0]] > 0.5).mean() >= 0.8
    assert d.mask.dtype == np.float32 and d.mask.shape == (hand.height, hand.width)
    assert 0.01 < (d.mask > 0.5).mean() < 0.5


def test_the_street_man_is_chosen_over_the_rickshaw_man() -> None:
    name = "photo_street_man_usgov"
    d = charanim.detect(data.character_picture(name))
    assert d.person == 0 and len(d.people) >= 2
    assert any("people found; using person 0" in w for w in d.warnings)
    x0, _, x1, _ = d.people[0]
    assert x0 < read_joints(data.character_joints(name)).joints["pelvis"][0] < x1
    # --person 1 and a --box around another person pick them instead.
    other = charanim.detect(data.character_picture(name), person=1)
    bx0, _, bx1, _ = other.people[1]
    assert bx0 < other.joints.joints["pelvis"][0] < bx1
    boxed = charanim.detect(data.character_picture(name), box=(290, 170, 560, 470))
    assert 290 < boxed.joints.joints["pelvis"][0] < 560 and boxed.people == []


def test_the_windows_side_by_side_find_what_they_find_one_after_the_other() -> None:
    # The street photo's four detector passes (the letterboxed picture and three windows)
    # run in threads on copies of the detector, and while one thread's copy is busy a
    # second picture's passes queue on it: every answer is the sequential one.
    import threading

    from charanim.detect import blazepose, photo
    from charanim.image import read_image

    rgb = read_image(data.character_picture("photo_street_man_usgov"))[..., :3].copy()
    one = photo.find_people(blazepose.BlazePose(workers=1), rgb)
    model = blazepose.BlazePose(workers=3)
    assert model.workers == 3 and len(photo.windows(rgb.shape[1], rgb.shape[0])) == 4
    got: list[list[blazepose.PersonBox]] = []
    others = [
        threading.Thread(target=lambda: got.append(photo.find_people(model, rgb))) for _ in range(2)
    ]
    for t in others:
        t.start()
    got.append(photo.find_people(model, rgb))
    for t in others:
        t.join()
    assert len(got) == 3 and len(one) >= 2
    for people in got:
        assert len(people) == len(one)
        for a, b in zip(people, one, strict=True):
            assert a.score == b.score
            assert np.array_equal(a.keypoints, b.keypoints)
            assert np.array_equal(a.face_box, b.face_box)


def test_two_copies_side_by_side(skier: np.ndarray) -> None:
    two = np.concatenate([skier, skier[:, ::-1]], axis=1)
    d = charanim.detect(two)
    assert len(d.people) == 2
    other = d.people[1]
    listed = f"1: ({other[0]:.0f},{other[1]:.0f},{other[2]:.0f},{other[3]:.0f})"
    assert any(
        "2 people found; using person 0, the most prominent" in line and listed in line
        for line in d.warnings
    ), d.warnings
    w = skier.shape[1]
    left, right = (charanim.detect(two, person=k).joints.joints["pelvis"][0] for k in (0, 1))
    assert {left < w, right < w} == {True, False}  # one each side
    with pytest.raises(InputError, match=r"--person 2: the picture has 2 person\(s\) found"):
        charanim.detect(two, person=2)


def test_a_person_cut_by_the_border(skier: np.ndarray) -> None:
    cut = np.ascontiguousarray(skier[:260])  # the knees are at y ~ 270-295
    d = charanim.detect(cut)
    assert {"l_knee", "r_knee", "l_ankle", "r_ankle"} <= d.joints.inactive
    assert {"neck", "l_shoulder", "r_shoulder", "pelvis"}.isdisjoint(d.joints.inactive)
    assert any("cut by the picture's border" in w and "l_ankle" in w for w in d.warnings)
    assert d.joints.confidence["l_ankle"] == 0.0


def test_no_person() -> None:
    blank = np.full((300, 400, 3), 255, dtype=np.uint8)
    with pytest.raises(InputError, match=r"no person found .*`charanim edit PICTURE`"):
        charanim.detect(blank, source="photo")


def test_no_person_in_a_file_names_it(tmp_path: Path) -> None:
    from charanim.image import write_png

    path = tmp_path / "empty.png"
    write_png(path, np.zeros((120, 160, 3), dtype=np.uint8))
    with pytest.raises(InputError, match=f"no person found in {path}.*`charanim edit {path}`"):
        charanim.detect(path, source="photo")


@pytest.mark.parametrize(
    ("image", "cls", "message"),
    [
        (np.zeros((10, 10), np.uint8), ImageError, r"must be an \(H, W, 3\) or \(H, W, 4\) uint8"),
        (np.zeros((10, 10, 3), np.float32), ImageError, "uint8 array, got float32"),
        (np.zeros((0, 10, 3), np.uint8), ImageError, "has no pixels"),
    ],
)
def test_bad_arrays(image: np.ndarray, cls: type, message: str) -> None:
    with pytest.raises(cls, match=message):
        charanim.detect(image)


def test_bad_arguments(skier: np.ndarray) -> None:
    with pytest.raises(InputError, match="source must be one of auto, photo, drawing"):
        charanim.detect(skier, source="painting")
    with pytest.raises(InputError, match="person must be a non-negative integer"):
        charanim.detect(skier, person=-1)
    with pytest.raises(InputError, match="box must be four finite numbers"):
        charanim.detect(skier, box=(1, 2, 3))
    with pytest.raises(InputError, match="x1 must exceed x0"):
        charanim.detect(skier, box=(100, 10, 50, 300))
    with pytest.raises(InputError, match="lies outside the 640x425 picture"):
        charanim.detect(skier, box=(700, 10, 800, 300))


def test_detected_joints_round_trip_with_their_confidence(
    tmp_path: Path, skier: np.ndarray
) -> None:
    d = charanim.detect(skier)
    back = read_joints(write_joints(tmp_path / "skier.joints.json", d.joints))
    assert back == d.joints and back.confidence


def test_missing_and_corrupt_model_files(tmp_path: Path) -> None:
    name = model_files.LANDMARKER
    sha = model_files.SHA256[name]
    with pytest.raises(ModelFileError, match=f"{tmp_path / name} cannot be read.*{sha}"):
        model_files.checked_model(name, tmp_path)
    shutil.copy(model_files.MODELS_DIR / name, tmp_path / name)
    assert model_files.checked_model(name, tmp_path)[:8]  # the copy is fine
    blob = bytearray((tmp_path / name).read_bytes())
    blob[1000] ^= 0xFF
    (tmp_path / name).write_bytes(bytes(blob))
    with pytest.raises(ModelFileError, match=f"{tmp_path / name} is corrupt: .*expected {sha}"):
        model_files.checked_model(name, tmp_path)


def test_a_corrupt_model_stops_detect_with_its_name(
    tmp_path: Path, skier: np.ndarray, monkeypatch: pytest.MonkeyPatch
) -> None:
    (tmp_path / model_files.DETECTOR).write_bytes(b"not a model")
    monkeypatch.setattr(model_files, "MODELS_DIR", tmp_path)
    model_files.interpreter.cache_clear()
    try:
        with pytest.raises(ModelFileError, match=f"{model_files.DETECTOR} is corrupt"):
            charanim.detect(skier)
    finally:
        model_files.interpreter.cache_clear()


@pytest.mark.parametrize("name", ["ad_char1", "ad_char2", "ad_char4"])
def test_drawings_take_the_drawing_path(name: str) -> None:
    picture = data.character_picture(name)
    d = charanim.detect(picture)
    assert d.source == "drawing" and d.reason == "the pose detector finds no person: a drawing"
    assert d.people == [] and d.person is None and len(d.joints.joints) == 16
    truth = read_joints(data.character_joints(name))
    assert (errors_of(d.joints, truth) < 0.2).mean() >= 0.6  # the drawing path's own tests
    with pytest.raises(InputError, match="no person found"):
        charanim.detect(picture, source="photo")
    assert charanim.detect(picture, source="drawing").reason == "asked for the drawing path"


def test_photos_can_be_sent_down_the_drawing_path(skier: np.ndarray) -> None:
    with pytest.raises(InputError, match="person= and box= apply only to the photo path"):
        charanim.detect(skier, source="drawing", person=0)


def test_a_real_photo_cut_at_the_chest() -> None:
    # scikit-image's astronaut (public domain): chest up, so pelvis, hips, knees and ankles
    # are below the picture; the joints one can see are placed by hand in truth/.
    from skimage import data as skdata

    truth = read_joints(Path(__file__).parent / "truth" / "astronaut.joints.json")
    d = charanim.detect(skdata.astronaut())
    assert d.source == "photo"
    assert {"pelvis", "l_knee", "r_knee", "l_ankle", "r_ankle"} <= d.joints.inactive
    assert any("cut by the picture's border" in w for w in d.warnings), d.warnings
    width = truth.joints["l_shoulder"][0] - truth.joints["r_shoulder"][0]
    for name, (x, y) in truth.joints.items():
        assert name not in d.joints.inactive, name
        gx, gy = d.joints.joints[name]
        assert np.hypot(gx - x, gy - y) < 0.1 * width, (name, (gx, gy), (x, y))
