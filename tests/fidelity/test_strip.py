"""The benchmark's strips draw each case against the truth it is scored on: a followed
figure against a followed truth (the zombie walk at 45° with the default root motion, whose
truth used to keep the travel and walk out of the strip while the drawing stayed)."""

from __future__ import annotations

import numpy as np

from charanim.data import motion_path
from charanim.fidelity.figures import strip
from charanim.fidelity.runner import Case
from charanim.fidelity.scene import View


def test_a_followed_case_is_drawn_against_a_followed_truth(tmp_path):
    case = Case(
        str(motion_path("zombie_walk_fair")), View(yaw_deg=45.0, size=(160, 200)), in_place=False
    )
    sheet = strip(case, tmp_path / "case", n_columns=4)
    h = (sheet.shape[0]) // 3  # three rows of pictures (with thin separators)
    row = sheet[h : 2 * h]  # ASAP against the truth
    grey = (row == (210, 210, 210)).all(axis=-1)
    red = (row == (230, 40, 40)).all(axis=-1)
    blue = (row == (40, 110, 240)).all(axis=-1)
    iou = grey.sum() / (grey | red | blue).sum()
    assert iou > 0.8, iou  # the travel kept in the truth alone: 0.20
    assert np.isfinite(iou)
