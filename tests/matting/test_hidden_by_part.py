"""A layer's hidden part completed part by part (issue 18): under a front layer that covers
the seam of two parts, each part's hidden pixels take that part's colour."""

from __future__ import annotations

import numpy as np
import pytest

from charanim.errors import InputError
from charanim.prepare import nearest_parts
from charanim.skeleton import INDEX, JOINTS
from charanim.textures import cut_layers


def _picture():
    pic = np.full((60, 80, 3), 240, np.uint8)
    back = np.zeros((60, 80), bool)
    back[10:50, 10:70] = True  # the back layer: red left half, blue right half
    pic[10:50, 10:40] = (220, 30, 30)
    pic[10:50, 40:70] = (30, 30, 220)
    front = np.zeros((60, 80), bool)
    front[20:40, 25:55] = True  # the front layer over the seam, green
    pic[front] = (30, 200, 30)
    return pic, front, back


def test_hidden_pixels_take_their_own_parts_colour():
    pic, front, back = _picture()
    sil = front | back
    parts = np.where(np.arange(80)[None, :] < 40, 0, 1).repeat(60, axis=0)
    kw = {"band_px": 1.0, "matte": "mask", "method": "telea"}
    tex_all, _ = cut_layers(pic, [front, back], sil, **kw)
    tex_part, _ = cut_layers(pic, [front, back], sil, parts=[None, parts], **kw)
    hidden = front.copy()
    hidden[:, 38:42] = False  # the seam itself may blend
    left, right = hidden & (parts == 0), hidden & (parts == 1)
    by_part = tex_part[1][..., :3].astype(int)
    assert (by_part[left][:, 0] > 180).all() and (by_part[left][:, 2] < 80).all()  # red
    assert (by_part[right][:, 2] > 180).all() and (by_part[right][:, 0] < 80).all()  # blue
    # Completed from the whole layer, the hidden pixels mix the two near the seam.
    whole = tex_all[1][..., :3].astype(int)
    near_seam = hidden & (np.abs(np.arange(80)[None, :] - 40) < 8)
    assert (np.abs(whole[near_seam] - by_part[near_seam]).max(axis=1) > 40).any()
    # The front layer and the visible pixels are the same either way.
    assert np.array_equal(tex_all[0], tex_part[0])
    vis = back & ~front
    assert np.array_equal(tex_all[1][vis], tex_part[1][vis])
    with pytest.raises(InputError, match="one map"):
        cut_layers(pic, [front, back], sil, parts=[parts], **kw)
    with pytest.raises(InputError, match=r"parts\[1\]"):
        cut_layers(pic, [front, back], sil, parts=[None, parts[:-1]], **kw)


def test_nearest_parts_follow_the_bones():
    j = np.zeros((len(JOINTS), 2))
    for name, (x, y) in {
        "head": (50, 10),
        "neck": (50, 20),
        "spine": (50, 40),
        "pelvis": (50, 60),
        "l_shoulder": (60, 20),
        "l_elbow": (75, 35),
        "l_wrist": (85, 50),
        "r_shoulder": (40, 20),
        "r_elbow": (25, 35),
        "r_wrist": (15, 50),
        "l_hip": (58, 60),
        "l_knee": (60, 80),
        "l_ankle": (60, 98),
        "r_hip": (42, 60),
        "r_knee": (40, 80),
        "r_ankle": (40, 98),
    }.items():
        j[INDEX[name]] = (x, y)
    p = nearest_parts(j, (100, 100))
    assert p[40, 50] == 0 and p[10, 50] == 0  # trunk, head
    assert p[50, 86] == 1 and p[50, 14] == 2  # left arm, right arm (FRONT_LIMBS order)
    assert p[90, 62] == 3 and p[90, 38] == 4  # left leg, right leg
    q = nearest_parts(j, (100, 100), without=("l_arm",))
    assert q[50, 86] != 1 and not (q == 1).any()
