"""The toe-driven feet (``animate --feet``, the default for side characters) against the
ground truth: the zombie walk from the side through the real commands (``charanim fit``,
``prepare``, ``animate``), once with the feet and once with ``--no-feet`` (the paper's shins),
compared with the exact silhouettes of the clip's body, whose feet are capsules from the
ankle to the clip's toe joint (:mod:`charanim.fidelity.body`)."""

from __future__ import annotations

import numpy as np
import pytest

from charanim.data import motion_path
from charanim.fidelity.runner import Case, run_case
from charanim.fidelity.scene import View

SIZE = (200, 250)

#: Measured when written (6 frames over 1.5 s, 200x250, ASAP, mean after the start frame):
#: IoU 0.882 -> 0.893; the true feet missed 4.2 % -> 3.5 % of the silhouette and drawn
#: outside it 0.8 % -> 0.2 %.
IOU_GAIN = 0.005
FEET_GAIN = 0.006


@pytest.fixture(scope="module")
def measured():
    out = {}
    for feet in (False, True):
        case = Case(
            str(motion_path("zombie_walk_fair")),
            View(yaw_deg=90.0, size=SIZE),
            n_frames=6,
            seconds=1.5,
            feet=feet,
        )
        out[feet] = run_case(case, deformers=("asap",), backend="cpu")
    return out


def test_side_feet_follow_the_clips_toes_closer_than_the_shins(measured):
    shins, feet = measured[False], measured[True]
    assert shins.error is None and feet.error is None
    # The start frame is the picture either way.
    assert feet.iou["asap"][0] == pytest.approx(shins.iou["asap"][0], abs=1e-9)
    assert feet.mean_iou("asap") > shins.mean_iou("asap") + IOU_GAIN, (feet.iou, shins.iou)

    def wrong_at_feet(r):
        m = r.missed["asap"]
        return float(np.mean(m["feet"][1:]) + np.mean(m["extra:feet"][1:]))

    assert wrong_at_feet(feet) < wrong_at_feet(shins) - FEET_GAIN
