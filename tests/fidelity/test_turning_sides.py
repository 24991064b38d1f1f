"""The walk that turns 114° seen at 45° (a half-profile picture) through the real commands
(``charanim fit``, ``prepare``, ``animate``), with and without keeping the picture's side
(:mod:`charanim.animate.sides`), against the exact silhouettes of the clip's body; and what
the kept side does to the drawn joints."""

from __future__ import annotations

import pytest

from charanim.data import motion_path
from charanim.fidelity.runner import Case, run_case
from charanim.fidelity.scene import View

SIZE = (200, 250)

#: Measured when written (10 frames over 2 s, 200x250, ASAP, mean after the start frame):
#: 0.834 turning with the clip, 0.847 with the side kept (frames 3-4, where the figure has
#: turned to show its chest the other way: 0.816 / 0.829 -> 0.885 / 0.875).
IOU_GAIN = 0.006


@pytest.fixture(scope="module")
def measured():
    out = {}
    for swap in (False, True):
        case = Case(
            str(motion_path("walk_cmu131_01")), View(yaw_deg=45.0, size=SIZE), swap_sides=swap
        )
        out[swap] = run_case(case, deformers=("asap",), backend="cpu")
    return out


def test_keeping_the_side_follows_the_turning_walk_closer(measured):
    plain, kept = measured[False], measured[True]
    assert plain.error is None and kept.error is None
    assert kept.iou["asap"][0] == pytest.approx(plain.iou["asap"][0], abs=1e-9)  # the picture
    assert kept.mean_iou("asap") > plain.mean_iou("asap") + IOU_GAIN, (kept.iou, plain.iou)
