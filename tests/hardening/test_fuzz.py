"""Fuzzing the BVH and joints readers: whatever the bytes, a reader returns a valid result or
raises one of charanim's own errors (never a traceback of another kind, a hang or a result
with values it should have refused).

The number of examples is a Hypothesis profile: ``CHARANIM_FUZZ=ci`` (the default, a few
hundred per test) or ``CHARANIM_FUZZ=large`` (thousands); ``benches/bench_fuzz.py`` runs the
large one and reports the rate.
"""

from __future__ import annotations

import json
import math
import os
import tempfile
from pathlib import Path

import numpy as np
from bad_inputs import GOOD_BVH, ad_joints, char_cfg
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from charanim.errors import BVHError, CharanimError, JointsError
from charanim.joints import Joints2D, read_joints
from charanim.motion import read_bvh
from charanim.motion.bvh import MAX_COORDINATE, MAX_FRAME_TIME, MAX_ROTATION_DEG, MIN_FRAME_TIME

_COMMON = {"deadline": None, "suppress_health_check": [HealthCheck.too_slow], "database": None}
settings.register_profile("charanim-fuzz-ci", max_examples=300, **_COMMON)
settings.register_profile("charanim-fuzz-large", max_examples=5000, **_COMMON)
FUZZ = settings.get_profile(f"charanim-fuzz-{os.environ.get('CHARANIM_FUZZ', 'ci')}")


def _read(reader, name: str, content: bytes):
    """``reader(path)`` on a file holding ``content``; returns (result, error)."""
    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / name
        path.write_bytes(content)
        try:
            return reader(path), None
        except CharanimError as exc:
            return None, exc


# -- BVH ----------------------------------------------------------------------------------

#: Words a BVH is made of, and numbers good and bad.
_BVH_WORDS = st.sampled_from(
    [
        "HIERARCHY", "ROOT", "JOINT", "End", "Site", "{", "}", "OFFSET", "CHANNELS", "MOTION",
        "Frames:", "Frame", "Time:", "Xposition", "Yposition", "Zposition", "Xrotation",
        "Yrotation", "Zrotation", "Hips", "Spine", "\n", "\r\n", "\t",
    ]
)  # fmt: skip
_NUMBERS = st.one_of(
    st.integers(-10, 10).map(str),
    st.floats(allow_nan=True, allow_infinity=True).map(repr),
    st.sampled_from(["1e308", "-1e308", "1e-300", "1e6", "nan", "inf", "0x10", "1_000", "9" * 400]),
)
_BVH_TOKENS = st.lists(st.one_of(_BVH_WORDS, _NUMBERS), max_size=80)


def _check_bvh(bvh) -> None:
    """What a BVH the reader returns must satisfy."""
    n = len(bvh.joint_names)
    assert bvh.parents.shape == (n,) and bvh.offsets.shape == (n, 3)
    assert all(-1 <= p < i for i, p in enumerate(bvh.parents.tolist()))
    assert bvh.motion.shape == (bvh.n_frames, sum(len(c) for c in bvh.channels))
    assert bvh.n_frames >= 1
    assert MIN_FRAME_TIME <= bvh.frame_time <= MAX_FRAME_TIME
    assert np.isfinite(bvh.offsets).all() and (np.abs(bvh.offsets) <= MAX_COORDINATE).all()
    assert (np.abs(bvh.motion) <= MAX_ROTATION_DEG).all()


@FUZZ
@given(tokens=_BVH_TOKENS)
def test_bvh_from_any_words(tokens):
    bvh, err = _read(read_bvh, "fuzz.bvh", " ".join(tokens).encode())
    if err is None:
        _check_bvh(bvh)
    else:
        assert isinstance(err, BVHError) and str(err).startswith("fuzz.bvh")


@FUZZ
@given(
    at=st.integers(0, len(GOOD_BVH)),
    insert=st.lists(st.one_of(_BVH_WORDS, _NUMBERS), min_size=1, max_size=6),
    cut=st.integers(0, 40),
)
def test_bvh_with_words_spliced_in(at, insert, cut):
    """A valid file with a few words put in at any place and some bytes after it lost."""
    text = GOOD_BVH[:at] + " ".join(insert) + GOOD_BVH[at + cut :]
    bvh, err = _read(read_bvh, "fuzz.bvh", text.encode())
    if err is None:
        _check_bvh(bvh)
    else:
        assert isinstance(err, BVHError) and str(err).startswith("fuzz.bvh line ")


@FUZZ
@given(blob=st.binary(max_size=400), keep=st.integers(0, len(GOOD_BVH)))
def test_bvh_with_binary_garbage(blob, keep):
    bvh, err = _read(read_bvh, "fuzz.bvh", GOOD_BVH[:keep].encode() + blob)
    if err is None:
        _check_bvh(bvh)
    else:
        assert isinstance(err, BVHError)


# -- joints -------------------------------------------------------------------------------

_SCALARS = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(-(10**30), 10**30),
    st.floats(allow_nan=True, allow_infinity=True),
    st.text(max_size=12),
    st.sampled_from(["pelvis", "l_wrist", "root", "torso", "charanim.joints/1"]),
)
_KEYS = st.sampled_from(
    ["format", "image", "joints", "inactive", "width", "height", "skeleton", "name", "loc",
     "images", "annotations", "keypoints", "id", "image_id"]
)  # fmt: skip
_JSON = st.recursive(
    _SCALARS,
    lambda inner: st.one_of(
        st.lists(inner, max_size=5),
        st.dictionaries(st.one_of(st.text(max_size=8), _KEYS), inner, max_size=5),
    ),
    max_leaves=30,
)


def _check_joints(joints) -> None:
    assert isinstance(joints, Joints2D)
    assert joints.width >= 1 and joints.height >= 1
    for x, y in joints.joints.values():
        assert math.isfinite(x) and math.isfinite(y)


def _replace_somewhere(doc, value, path: list[int]):
    """``doc`` with the node that ``path`` (choices at each level) leads to replaced."""
    if not path or not isinstance(doc, dict | list) or not doc:
        return value
    keys = list(doc) if isinstance(doc, dict) else list(range(len(doc)))
    key = keys[path[0] % len(keys)]
    out = dict(doc) if isinstance(doc, dict) else list(doc)
    out[key] = _replace_somewhere(doc[key], value, path[1:])
    return out


@FUZZ
@given(doc=_JSON)
def test_joints_from_any_json(doc):
    joints, err = _read(read_joints, "fuzz.json", json.dumps(doc).encode())
    if err is None:
        _check_joints(joints)
    else:
        assert isinstance(err, JointsError) and "fuzz.json" in str(err)


def _bases() -> list:
    """Valid documents of each kind read_joints knows: charanim's, char_cfg, COCO."""
    import yaml

    from charanim import data

    cfg = yaml.safe_load((data.character_dir("ad_char1") / "char_cfg.yaml").read_text())
    kp = []
    for i in range(17):
        kp += [100.0 + 3 * i, 50.0 + 10 * i, 2]
    coco = {
        "images": [{"id": 7, "file_name": "a.jpg", "width": 300, "height": 400}],
        "annotations": [{"id": 1, "image_id": 7, "keypoints": kp, "area": 900.0}],
    }
    return [ad_joints(), cfg, coco]


BASES = _bases()


@FUZZ
@given(
    base=st.sampled_from(range(len(BASES))),
    value=_JSON,
    path=st.lists(st.integers(0, 60), max_size=5),
)
def test_joints_file_with_one_node_replaced(base, value, path):
    """A real file of each kind (charanim's joints, a char_cfg, a COCO file) with any one
    node (a coordinate, the size, a name, a list...) replaced by any JSON value."""
    doc = _replace_somewhere(BASES[base], value, path)
    joints, err = _read(read_joints, "fuzz.json", json.dumps(doc).encode())
    if err is None:
        _check_joints(joints)
    else:
        assert isinstance(err, JointsError)


_YAML_BITS = st.sampled_from(
    ["&a ", "*a", "!!python/object:os.system ", "[", "]", "{", "}", ": ", "- ", "\n", "  ",
     "null", "~", "1e999", "0x1F", "0o7", ".nan", "<<: *a", "? ", "|", ">", "'", '"', "%YAML 1.1"]
)  # fmt: skip


@FUZZ
@given(
    at=st.integers(0, 200),
    insert=st.lists(st.one_of(_YAML_BITS, st.text(max_size=4)), min_size=1, max_size=6),
    cut=st.integers(0, 10),
)
def test_char_cfg_yaml_with_bits_spliced_in(at, insert, cut):
    good = char_cfg() + "- loc: [30, 40]\n  name: torso\n  parent: root\n"
    at = min(at, len(good))
    text = good[:at] + "".join(insert) + good[at + cut :]
    joints, err = _read(read_joints, "char_cfg.yaml", text.encode())
    if err is None:
        _check_joints(joints)
    else:
        assert isinstance(err, JointsError)


@FUZZ
@given(blob=st.binary(max_size=300))
def test_joints_from_any_bytes(blob):
    joints, err = _read(read_joints, "fuzz.joints", blob)
    if err is None:
        _check_joints(joints)
    else:
        assert isinstance(err, JointsError)
