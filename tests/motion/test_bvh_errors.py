"""Malformed BVH files: each raises BVHError naming the file and the line, never hangs."""

from __future__ import annotations

import re
import tempfile
from pathlib import Path

import pytest
from bvh_synth import SMALL_BVH
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from charanim.errors import BVHError, InputError
from charanim.motion import read_bvh

GOOD = SMALL_BVH


def _lines() -> list[str]:
    return GOOD.splitlines()


def _replace(line_no: int, new: str | None) -> str:
    lines = _lines()
    if new is None:
        del lines[line_no - 1]
    else:
        lines[line_no - 1] = new
    return "\n".join(lines) + "\n"


CORPUS = {
    "truncated_motion": (
        _replace(20, None),
        "line 20: truncated motion: Frames: 2 declared but the file ends after 1 frames",
    ),
    "truncated_mid_line": (GOOD[: GOOD.rindex("20 30")], "line 20: expected 9 values, got 4"),
    "too_few_values": (_replace(19, "0 0 0 0 0 0 0 0"), "line 19: expected 9 values, got 8"),
    "too_many_values": (
        _replace(20, "1 2 3 10 20 30 40 50 60 70"),
        "line 20: expected 9 values, got 10",
    ),
    "unclosed_brace": (
        _replace(15, None),
        "line 15: unbalanced braces: hierarchy ends before '}' closing Hips \\(at MOTION\\)",
    ),
    "extra_closing_brace": (
        _replace(15, "}\n}"),
        "line 16: unbalanced braces: '}' without a matching '{'",
    ),
    "missing_opening_brace": (_replace(7, None), "line 7: expected '{', found 'OFFSET'"),
    "non_numeric_value": (
        _replace(20, "1 2 abc 10 20 30 40 50 60"),
        "line 20: value 3 \\('abc'\\) is not a number",
    ),
    "comma_decimal": (
        _replace(19, "0 0 0 0,5 0 0 0 0 0"),
        "line 19: value 4 \\('0,5'\\) is not a number",
    ),
    "nan_value": (
        _replace(20, "1 2 3 nan 20 30 40 50 60"),
        "line 20: value 4 \\('nan'\\) is not finite",
    ),
    "inf_value": (
        _replace(19, "0 0 0 0 0 0 0 0 -inf"),
        "line 19: value 9 \\('-inf'\\) is not finite",
    ),
    "overflow_value": (
        _replace(19, "0 0 1e999 0 0 0 0 0 0"),
        "line 19: value 3 \\('1e999'\\) is not finite",
    ),
    "no_motion_section": ("\n".join(_lines()[:15]) + "\n", "line 15: no MOTION section"),
    "frames_without_motion": (
        _replace(16, None),
        "line 16: no MOTION section \\(expected MOTION, found 'Frames:'\\)",
    ),
    "zero_frames": (
        "\n".join(_lines()[:16]) + "\nFrames: 0\nFrame Time: 0.1\n",
        "line 17: zero frames \\(Frames: 0\\)",
    ),
    "negative_frames": (_replace(17, "Frames: -3"), "line 17: zero frames \\(Frames: -3\\)"),
    "frames_not_integer": (
        _replace(17, "Frames: 2.5"),
        "line 17: frame count '2.5' is not an integer",
    ),
    "frames_missing": (
        _replace(17, None),
        "line 17: expected 'Frames: <count>', found 'Frame Time: 0.0333333'",
    ),
    "frames_too_many_for_file": (
        _replace(17, "Frames: 99999999999"),
        "line 17: Frames: 99999999999 x 9 channels is more than the file can hold",
    ),
    "frame_time_missing": (
        "\n".join(_lines()[:17]) + "\n",
        "line 17: expected 'Frame Time: <seconds>', found end of file",
    ),
    "frame_time_not_number": (
        _replace(18, "Frame Time: fast"),
        "line 18: frame time 'fast' is not a number",
    ),
    "frame_time_zero": (
        _replace(18, "Frame Time: 0"),
        "line 18: frame time 0 is not a positive number",
    ),
    "more_frames_than_declared": (
        GOOD + "1 1 1 1 1 1 1 1 1\n",
        "line 21: more frame lines than Frames: 2 declares",
    ),
    "missing_hierarchy": (
        _replace(1, None),
        "line 1: missing HIERARCHY \\(file starts with 'ROOT'\\)",
    ),
    "missing_hierarchy_no_motion": (
        "ROOT Hips\n{\nOFFSET 0 0 0\n}\n",
        "line 1: missing HIERARCHY \\(found 'ROOT'\\)",
    ),
    "empty_file": ("", "line 1: empty file \\(missing HIERARCHY\\)"),
    "no_root": (
        "HIERARCHY\nMOTION\nFrames: 1\nFrame Time: 0.1\n0\n",
        "line 2: the hierarchy has no ROOT",
    ),
    "channels_count_mismatch": (
        _replace(9, "    CHANNELS 3 Zrotation Xrotation"),
        "line 9: bad CHANNELS line: declares 3 channels but lists 2",
    ),
    "channels_count_not_integer": (
        _replace(9, "    CHANNELS three Zrotation Xrotation Yrotation"),
        "line 9: bad CHANNELS line: channel count 'three' is not an integer",
    ),
    "channels_empty": (_replace(9, "    CHANNELS"), "line 9: bad CHANNELS line: no channel count"),
    "unknown_channel": (
        _replace(9, "    CHANNELS 3 Zrotation Wrotation Yrotation"),
        "line 9: unknown channel 'Wrotation' on Spine",
    ),
    "repeated_channel": (
        _replace(9, "    CHANNELS 3 Zrotation Zrotation Yrotation"),
        "line 9: channel 'Zrotation' repeated on Spine",
    ),
    "no_channels_at_all": (
        GOOD.replace(
            "CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation", "CHANNELS 0"
        ).replace("CHANNELS 3 Zrotation Xrotation Yrotation", "CHANNELS 0"),
        "line 16: the hierarchy declares no channels",
    ),
    "offset_not_number": (
        _replace(8, "    OFFSET 0 x 0"),
        "line 8: OFFSET of Spine: 'x' is not a number",
    ),
    "offset_nan": (
        _replace(8, "    OFFSET 0 nan 0"),
        "line 8: OFFSET of Spine: 'nan' is not finite",
    ),
    "offset_missing": (_replace(8, None), "line 13: Spine has no OFFSET"),
    "end_site_with_channels": (
        _replace(12, "      CHANNELS 1 Xrotation"),
        "line 12: an End Site has no CHANNELS",
    ),
    "end_without_site": (_replace(10, "    End"), "line 11: expected 'End Site', found 'End {'"),
    "joint_without_name": (_replace(6, "  JOINT"), "line 6: JOINT without a name"),
    "duplicate_name": (_replace(6, "  JOINT Hips"), "line 6: duplicate joint name 'Hips'"),
    "unexpected_keyword": (
        _replace(8, "    OFFSETS 0 1 0"),
        "line 8: unexpected 'OFFSETS' in Spine",
    ),
    "junk_after_motion_keyword": (_replace(16, "MOTION 2"), "line 16: unexpected '2' after MOTION"),
    "root_inside_joint": (
        _replace(10, "    ROOT Other"),
        "line 10: unbalanced braces: ROOT inside Spine",
    ),
}


@pytest.mark.parametrize("case", sorted(CORPUS))
def test_malformed_corpus(tmp_path, case):
    text, message = CORPUS[case]
    path = tmp_path / f"{case}.bvh"
    path.write_text(text)
    with pytest.raises(BVHError, match="^" + re.escape(f"{case}.bvh ") + message):
        read_bvh(path)


def test_the_corpus_mutates_a_valid_file(tmp_path):
    path = tmp_path / "good.bvh"
    path.write_text(GOOD)
    bvh = read_bvh(path)
    assert bvh.motion.shape == (2, 9)


def test_crlf_line_numbers(tmp_path):
    path = tmp_path / "walk.bvh"
    path.write_bytes(_replace(20, "1 2 3").replace("\n", "\r\n").encode())
    with pytest.raises(BVHError, match=r"^walk\.bvh line 20: expected 9 values, got 3$"):
        read_bvh(path)


def test_error_after_the_first_block_has_the_right_line(tmp_path):
    body = "0 0 0 0 0 0 0 0 0\n" * 200_000  # about 3.6 MB: several parse blocks
    lines = body.splitlines()
    lines[150_000] = "0 0 0 0 0 0 0 0"
    text = "\n".join(_lines()[:16]) + f"\nFrames: {len(lines)}\nFrame Time: 0.01\n"
    path = tmp_path / "long.bvh"
    path.write_text(text + "\n".join(lines) + "\n")
    with pytest.raises(BVHError, match=r"^long\.bvh line 150019: expected 9 values, got 8$"):
        read_bvh(path)


def test_missing_file(tmp_path):
    with pytest.raises(BVHError, match=r"^nope\.bvh: cannot open"):
        read_bvh(tmp_path / "nope.bvh")


def test_a_folder_is_not_a_file(tmp_path):
    (tmp_path / "dir.bvh").mkdir()
    with pytest.raises(BVHError, match=r"^dir\.bvh: cannot (open|read)"):
        read_bvh(tmp_path / "dir.bvh")


def test_bvh_error_is_an_input_error():
    assert issubclass(BVHError, InputError) and issubclass(BVHError, ValueError)


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    cut=st.integers(0, len(GOOD)),
    flips=st.lists(st.tuples(st.integers(0, len(GOOD) - 1), st.integers(0, 255)), max_size=3),
)
def test_any_damage_gives_bvherror_or_a_file(cut, flips):
    data = bytearray(GOOD.encode())
    for at, byte in flips:
        data[at] = byte
    data = data[:cut]
    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / "fuzz.bvh"
        path.write_bytes(bytes(data))
        try:
            bvh = read_bvh(path)
        except BVHError as e:
            assert str(e).startswith("fuzz.bvh line ")
        else:
            assert bvh.motion.shape == (2, bvh.n_channels)
