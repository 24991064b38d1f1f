"""Template selection from the camera (paper §6): synthetic cameras at known yaws."""

from __future__ import annotations

import numpy as np
import pytest
from shape_pictures import camera_matrix, pose_array

from charanim.errors import InputError
from charanim.shapes import select_template, view_angle


@pytest.mark.parametrize(
    ("yaw", "template"),
    [
        (0, "front"),
        (45, "half"),
        (90, "side"),
        (135, "half"),
        (180, "front"),
        (-45, "half"),
        (-90, "side"),
        (10, "front"),
        (60, "half"),
        (80, "side"),
    ],
)
def test_template_for_known_yaw(yaw, template):
    _, R, C, _ = camera_matrix(yaw)
    choice = select_template(R, C, pose_array())
    assert choice.template == template
    assert choice.angle_deg == pytest.approx(abs(yaw), abs=2.0)


@pytest.mark.parametrize(
    ("yaw", "side"), [(90, "l"), (45, "l"), (-90, "r"), (-45, "r"), (135, "l"), (-135, "r")]
)
def test_foremost_side_is_the_nearer(yaw, side):
    # The pose faces +Z with its left towards +X: a camera on the +X side sees the left first.
    _, R, C, _ = camera_matrix(yaw)
    assert select_template(R, C, pose_array()).foremost == side


def test_rotating_the_body_is_rotating_the_camera():
    X = pose_array()
    t = np.radians(30.0)
    Ry = np.array([[np.cos(t), 0, np.sin(t)], [0, 1, 0], [-np.sin(t), 0, np.cos(t)]])
    _, R, C, _ = camera_matrix(60.0)
    assert view_angle(R, C, X @ Ry.T) == pytest.approx(30.0, abs=2.0)


def test_override_and_bad_names():
    _, R, C, _ = camera_matrix(0)
    assert select_template(R, C, pose_array(), template="side").template == "side"
    with pytest.raises(InputError, match="template must be one of"):
        select_template(R, C, pose_array(), template="back")
    with pytest.raises(InputError, match=r"start_pose must be a finite \(16, 3\) array"):
        select_template(R, C, np.zeros((15, 3)))
