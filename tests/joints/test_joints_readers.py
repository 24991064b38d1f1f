"""The AnimatedDrawings and COCO readers, on the bundled files and on malformed ones."""

from __future__ import annotations

import copy
import json
from pathlib import Path

import pytest
import yaml

from charanim.errors import JointsError
from charanim.joints import AD_TO_CANONICAL, COCO_KEYPOINTS, read_joints
from charanim.joints.coco import joints_from_coco_keypoints
from charanim.skeleton import JOINTS

CHARACTERS = Path(__file__).parents[2] / "python" / "charanim" / "data" / "characters"
AD = ["ad_char1", "ad_char2", "ad_char4"]
COCO_785 = Path(__file__).parent / "data" / "coco_000000000785.json"
SHARED_COCO = Path("/work/shared/data/characters/photo_skier_coco785/test_coco.json")


def load_yaml(path: Path) -> dict:
    return yaml.safe_load(path.read_text())


# -- AnimatedDrawings -------------------------------------------------------------------------


@pytest.mark.parametrize("name", AD)
def test_ad_reader_maps_every_joint_to_the_yaml_coordinates(name: str) -> None:
    path = CHARACTERS / name / "char_cfg.yaml"
    cfg = load_yaml(path)
    loc = {j["name"]: tuple(map(float, j["loc"])) for j in cfg["skeleton"]}
    joints = read_joints(path)
    assert (joints.width, joints.height) == (cfg["width"], cfg["height"])
    # All 16 canonical joints: 15 mapped and the derived spine.
    assert set(joints.joints) == set(JOINTS)
    assert joints.inactive == frozenset()
    for ad_name, ours in AD_TO_CANONICAL.items():
        assert joints.joints[ours] == loc[ad_name], ad_name
    assert loc["hip"] == loc["root"]
    pelvis, neck = joints.joints["pelvis"], joints.joints["neck"]
    assert joints.joints["spine"] == ((pelvis[0] + neck[0]) / 2, (pelvis[1] + neck[1]) / 2)


@pytest.mark.parametrize("name", AD)
def test_ad_drawings_face_the_camera(name: str) -> None:
    j = read_joints(CHARACTERS / name / "char_cfg.yaml").joints
    # The character's own left is on the picture's right for a front-facing drawing.
    for part in ("shoulder", "wrist", "hip", "ankle"):
        assert j[f"l_{part}"][0] > j[f"r_{part}"][0], part
    # Head above neck above pelvis (y down).
    assert j["head"][1] < j["neck"][1] < j["spine"][1] < j["pelvis"][1]


def test_ad_torso_is_the_shoulders_midpoint_and_root_the_hips() -> None:
    # The evidence for the mapping (AnimatedDrawings' image_to_annotations.py): in ad_char1
    # AD's torso is the shoulders' midpoint and its root the hips' midpoint, to the pixel.
    j = read_joints(CHARACTERS / "ad_char1" / "char_cfg.yaml").joints
    assert j["neck"] == (247.0, 232.0)
    assert (j["l_shoulder"][0] + j["r_shoulder"][0]) / 2 == 247.0
    assert (j["l_hip"][0] + j["r_hip"][0]) / 2 == j["pelvis"][0]
    assert (j["l_hip"][1] + j["r_hip"][1]) / 2 == j["pelvis"][1]


def _ad_file(tmp_path: Path, mutate) -> Path:
    cfg = load_yaml(CHARACTERS / "ad_char2" / "char_cfg.yaml")
    mutate(cfg)
    path = tmp_path / "char_cfg.yaml"
    path.write_text(yaml.safe_dump(cfg))
    return path


def _drop(cfg: dict, *names: str) -> None:
    cfg["skeleton"] = [j for j in cfg["skeleton"] if j["name"] not in names]


def test_ad_missing_joints_stay_missing_and_hip_stands_in_for_root(tmp_path: Path) -> None:
    joints = read_joints(_ad_file(tmp_path, lambda c: _drop(c, "root", "left_hand")))
    assert "l_wrist" not in joints.joints
    assert joints.joints["pelvis"] == (166.0, 248.0)  # from `hip`
    joints = read_joints(_ad_file(tmp_path, lambda c: _drop(c, "root", "hip")))
    assert "pelvis" not in joints.joints and "spine" not in joints.joints


def _set(cfg: dict, index: int, key: str, value: object) -> None:
    cfg["skeleton"][index][key] = value


@pytest.mark.parametrize(
    ("mutate", "message"),
    [
        (
            lambda c: _set(c, 6, "name", "right_claw"),
            r"unknown AnimatedDrawings joint 'right_claw'",
        ),
        (
            lambda c: _set(c, 6, "name", "left_hand"),
            r"AnimatedDrawings joint 'left_hand' appears tw",
        ),
        (lambda c: _set(c, 6, "loc", [1, "a"]), r"joint 'right_hand' has a non-numeric coordinate"),
        (lambda c: _set(c, 6, "loc", [1]), r"joint 'right_hand' must be \[x, y\], got 1 values"),
        (lambda c: _set(c, 6, "loc", [1000, 1]), r"joint 'right_hand' at \[1000, 1\] is far outs"),
        (lambda c: c["skeleton"][6].pop("loc"), r"skeleton entry 6 must have 'name' and 'loc'"),
        (lambda c: c.update(skeleton={"a": 1}), r"'skeleton' must be a list of joints"),
        (lambda c: c.pop("width"), r"image width must be an integer, got None"),
        (lambda c: c.update(height=0), r"image height must be in 1\.\.65536, got 0"),
    ],
)
def test_ad_malformed(tmp_path: Path, mutate, message: str) -> None:
    path = _ad_file(tmp_path, mutate)
    with pytest.raises(JointsError, match=rf"^{path}: {message}"):
        read_joints(path)


# -- COCO -------------------------------------------------------------------------------------


def _kp(path: Path = COCO_785, ann_id: int = 442619) -> dict[str, tuple[float, float, float]]:
    data = json.loads(path.read_text())
    (ann,) = [a for a in data["annotations"] if a["id"] == ann_id]
    k = ann["keypoints"]
    return {n: tuple(map(float, k[3 * i : 3 * i + 3])) for i, n in enumerate(COCO_KEYPOINTS)}


def _mid(a: tuple[float, ...], b: tuple[float, ...]) -> tuple[float, float]:
    return ((a[0] + b[0]) / 2, (a[1] + b[1]) / 2)


def test_coco_reader_on_the_real_annotation() -> None:
    joints = read_joints(COCO_785)
    kp = _kp()
    assert (joints.width, joints.height) == (640, 425)
    assert set(joints.joints) == set(JOINTS)
    j = joints.joints
    assert j["pelvis"] == _mid(kp["left_hip"], kp["right_hip"])
    assert j["neck"] == _mid(kp["left_shoulder"], kp["right_shoulder"])
    assert j["head"] == _mid(kp["left_ear"], kp["right_ear"])
    assert j["spine"] == _mid(j["pelvis"], j["neck"])
    for side in ("left", "right"):
        for part in ("shoulder", "elbow", "wrist", "hip", "knee", "ankle"):
            assert j[f"{side[0]}_{part}"] == kp[f"{side}_{part}"][:2]
    assert j["pelvis"] == (408.5, 208.5)


def test_coco_person_and_image_choices() -> None:
    default = read_joints(COCO_785)
    assert read_joints(COCO_785, person=442619) == default  # by annotation id
    assert read_joints(COCO_785, person=0) == default  # by index (largest first)
    assert read_joints(COCO_785, image="000000000785.jpg") == default
    assert read_joints(COCO_785, image=785, person=442619) == default


@pytest.mark.skipif(not SHARED_COCO.exists(), reason="the shared COCO file is not here")
def test_coco_reader_on_the_whole_shared_file() -> None:
    assert read_joints(SHARED_COCO, person=442619) == read_joints(COCO_785)
    assert read_joints(SHARED_COCO, image="000000000785.jpg") == read_joints(COCO_785)
    with pytest.raises(JointsError, match=r"the file has people on 4 images; choose one with"):
        read_joints(SHARED_COCO)
    # Image 40083 has three annotations, two with keypoints: 198196 is the larger.
    assert read_joints(SHARED_COCO, image=40083) == read_joints(SHARED_COCO, person=198196)
    assert read_joints(SHARED_COCO, image=40083, person=1) == read_joints(
        SHARED_COCO, person=230195
    )
    with pytest.raises(JointsError, match=r"annotation 198196 is on image 40083, not on image 785"):
        read_joints(SHARED_COCO, image=785, person=198196)


def _coco(tmp_path: Path, mutate=None) -> Path:
    data = json.loads(COCO_785.read_text())
    if mutate is not None:
        mutate(data)
    path = tmp_path / "coco.json"
    path.write_text(json.dumps(data))
    return path


def _second_person(data: dict, ann_id: int = 7, area: float = 10.0) -> None:
    ann = copy.deepcopy(data["annotations"][0])
    ann.update(id=ann_id, area=area)
    ann["keypoints"] = [v + 1 if i % 3 != 2 else v for i, v in enumerate(ann["keypoints"])]
    data["annotations"].append(ann)


def test_coco_largest_person_by_default_and_index_by_area(tmp_path: Path) -> None:
    path = _coco(tmp_path, lambda d: _second_person(d, 7, 1e9))
    assert read_joints(path) == read_joints(path, person=7)
    assert read_joints(path, person=1) == read_joints(path, person=442619)


def test_coco_ambiguous_person(tmp_path: Path) -> None:
    path = _coco(tmp_path, lambda d: _second_person(d, 1, 10.0))
    # 1 is the id of the small person and also its index (second by area): not ambiguous.
    small = read_joints(path, person=1).joints["pelvis"]
    assert small == tuple(v + 1 for v in read_joints(path, person=442619).joints["pelvis"])
    path = _coco(tmp_path, lambda d: _second_person(d, 0, 10.0))
    with pytest.raises(JointsError, match=r"person=0 is ambiguous: both an annotation id and"):
        read_joints(path, person=0)


def test_coco_missing_keypoints_and_head_fallbacks() -> None:
    kp = [[float(i), float(i), 2.0] for i in range(17)]
    j = joints_from_coco_keypoints(kp, 100, 100).joints
    assert j["head"] == (3.5, 3.5)  # ears
    kp[3][2] = 0.0  # one ear missing: eyes
    assert joints_from_coco_keypoints(kp, 100, 100).joints["head"] == (1.5, 1.5)
    kp[1][2] = 0.0  # one eye missing too: mean of nose, right eye, right ear
    assert joints_from_coco_keypoints(kp, 100, 100).joints["head"] == (2.0, 2.0)
    for i in range(5):
        kp[i][2] = 0.0
    kp[11][2] = 0.0  # left hip missing: no pelvis, no spine
    j = joints_from_coco_keypoints(kp, 100, 100).joints
    assert "head" not in j and "pelvis" not in j and "spine" not in j and "l_hip" not in j
    assert j["neck"] == (5.5, 5.5) and j["r_hip"] == (12.0, 12.0)
    kp[5][2] = 1.0  # labelled but hidden still counts
    assert "l_shoulder" in joints_from_coco_keypoints(kp, 100, 100).joints
    with pytest.raises(
        JointsError, match=r"COCO keypoints must be a \(17, 3\) array, got \(2, 3\)"
    ):
        joints_from_coco_keypoints(kp[:2], 100, 100)


def _ann(data: dict) -> dict:
    return data["annotations"][0]


@pytest.mark.parametrize(
    ("mutate", "kwargs", "message"),
    [
        (None, {"image": "nope.jpg"}, r"no image 'nope\.jpg' in the file"),
        (None, {"image": 1.5}, r"image= must be a file name or an image id, got 1\.5"),
        (None, {"person": "x"}, r"person= must be an annotation id or an index, got 'x'"),
        (None, {"person": 3}, r"person=3 is neither an annotation id nor an index of the 1 peop"),
        (lambda d: _ann(d).update(keypoints=[0] * 51), {}, r"no person with labelled keypoints"),
        (
            lambda d: _ann(d).update(keypoints=[1, 1, 2]),
            {},
            r"annotation 442619 must have 51 keypoint values",
        ),
        (
            lambda d: _ann(d)["keypoints"].__setitem__(0, "a"),
            {},
            r"annotation 442619 has non-numeric keypoints",
        ),
        (
            lambda d: _ann(d)["keypoints"].__setitem__(9, 5000),  # left ear's x
            {},
            r"\(annotation 442619\): joint 'head' at \[2678, 79\.5\] is far outside the 640x425",
        ),
        (lambda d: d["images"][0].pop("width"), {}, r"image width must be an integer, got None"),
        (lambda d: d.update(images=[]), {}, r"the annotations name image 785, which the file lac"),
        (lambda d: d.update(images={}), {}, r"'images' and 'annotations' must be lists"),
    ],
)
def test_coco_malformed(tmp_path: Path, mutate, kwargs: dict, message: str) -> None:
    path = _coco(tmp_path, mutate)
    with pytest.raises(JointsError, match=rf"^{path}.*{message}"):
        read_joints(path, **kwargs)
