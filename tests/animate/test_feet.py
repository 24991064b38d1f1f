"""The feet's turns from a clip's toe joints (:mod:`charanim.animate.feet`) on the bundled
clips, against oracles taken from the toe joints directly."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from synth import clip, strip_figure

from charanim.animate import animate
from charanim.animate.clip import heading
from charanim.animate.feet import YAW_FADE, foot_turns, rotation_matrices
from charanim.errors import InputError
from charanim.skeleton import INDEX

CLIPS = ("walk_cmu131_01", "zombie_walk_fair", "dance_rokoko_jesse", "jump_fair")


def _toes(m):
    return np.stack([m.extras["l_toe"], m.extras["r_toe"]], axis=1)


def _body_directions(X, toes):
    """Unit ankle-to-toe directions turned about the vertical to heading zero, written out
    with an explicit rotation matrix per frame (the oracle of ``feet._unyaw``)."""
    d = toes - X[:, [INDEX["l_ankle"], INDEX["r_ankle"]]]
    d /= np.linalg.norm(d, axis=-1, keepdims=True)
    h = heading(X)
    out = np.empty_like(d)
    for f in range(len(X)):
        c, s = np.cos(h[f]), np.sin(h[f])
        unturn = np.array([[c, 0.0, -s], [0.0, 1.0, 0.0], [s, 0.0, c]])
        out[f] = d[f] @ unturn.T
    return out


@pytest.mark.parametrize("name", CLIPS)
def test_turns_take_the_reference_foot_onto_every_frames_foot(name):
    """Against the start frame: zero there, and every frame's rotation carries that frame's
    foot direction onto the frame's own (exactly where the foot is not near vertical, where
    the yaw fades; within the fade, the pitch alone, so at most the fade's share off)."""
    m = clip(name)
    X, toes = m.positions, _toes(m)
    ref = m.n_frames // 3
    turns = foot_turns(X, toes, ref)
    assert turns.shape == (m.n_frames, 2, 3)
    np.testing.assert_allclose(turns[ref], 0.0, atol=1e-9)
    u = _body_directions(X, toes)
    got = np.einsum("fsij,sj->fsi", rotation_matrices(turns), u[ref])
    horizontal = np.hypot(u[..., 0], u[..., 2])
    clear = horizontal >= YAW_FADE
    assert clear.mean() > 0.5
    np.testing.assert_allclose(got[clear], u[clear], atol=1e-9)
    # Inside the fade the foot is within 60 degrees of vertical, and so is the result.
    assert (np.abs(got[~clear][:, 1]) > 0.8).all()


@pytest.mark.parametrize("name", CLIPS)
def test_a_drawn_foot_is_never_rolled_nor_mirrored(name):
    """The reference foot's left-right axis stays horizontal in every frame (no roll about
    the foot), and turns by at most 90 degrees about the vertical: a foot swung back is
    pitched past 90 degrees, not turned round to show its mirror image. (The least rotation
    between the two directions does roll it.)"""
    m = clip(name)
    ref = m.n_frames // 3
    R = rotation_matrices(foot_turns(m.positions, _toes(m), ref))
    u = _body_directions(m.positions, _toes(m))
    a = np.arctan2(u[ref, :, 0], u[ref, :, 2])
    left = np.stack([np.cos(a), np.zeros(2), -np.sin(a)], axis=-1)  # (2, 3)
    image = np.einsum("fsij,sj->fsi", R, left)
    assert np.abs(image[..., 1]).max() < 1e-9
    assert (np.einsum("fsi,si->fs", image, left) >= -1e-9).all()
    # ... while the feet do pitch past 90 degrees in these clips, and do turn.
    assert np.degrees(np.linalg.norm(R[..., 0, 0] - 1.0)) > 0
    pitched_back = (u[..., 2] * u[ref, None, :, 2] < 0) & (u[..., 1] < -0.5)
    if name == "walk_cmu131_01":
        assert pitched_back.any()


def test_the_flat_stance_of_a_clip_standing_still_is_where_it_stands():
    """The wave's feet never leave the floor: its flat stance is the feet of any of its
    frames, within 3 degrees (against the first frame's here)."""
    m = clip("wave_hello_fair")
    stance = rotation_matrices(foot_turns(m.positions, _toes(m)))
    first = rotation_matrices(foot_turns(m.positions, _toes(m), 0))
    between = np.einsum("fsji,fsjk->fsik", stance, first)  # stance^T first
    cos = (np.trace(between, axis1=-2, axis2=-1) - 1.0) / 2.0
    assert np.degrees(np.arccos(np.clip(cos, -1.0, 1.0))).max() < 3.0


def test_turns_are_the_same_for_the_clip_turned_scaled_and_moved():
    m = clip("zombie_walk_fair")
    X, toes = m.positions, _toes(m)
    th = np.radians(70.0)
    c, s = np.cos(th), np.sin(th)
    M = np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]]) * 2.5
    shift = np.array([40.0, -3.0, -900.0])
    a = foot_turns(X, toes, 100)
    b = foot_turns(X @ M.T + shift, toes @ M.T + shift, 100)
    np.testing.assert_allclose(a, b, atol=1e-9)


def test_bad_input_is_refused_by_name():
    m = clip("jump_fair")
    X, toes = m.positions[:20], _toes(m)[:20]
    with pytest.raises(InputError, match="toes must have shape"):
        foot_turns(X, toes[:10])
    on_ankle = toes.copy()
    on_ankle[3, 1] = X[3, INDEX["r_ankle"]]
    with pytest.raises(InputError, match="frame 3: the r toe lies on its ankle"):
        foot_turns(X, on_ankle)
    with pytest.raises(InputError, match="reference frame 20"):
        foot_turns(X, toes, 20)


def test_animate_turns_profile_feet_by_the_clips_toes_by_default():
    """``animate(feet=None)``: a side character's feet ride the toe-driven foot frames, each
    held by a handle at its drawn toe; a front character's ride the shins; ``feet=False``
    and ``True`` say so for either. With the same clip as the start pose, the start frame's
    feet are the reference: its turns are zero, the later ones not."""
    m = clip("walk_cmu131_01")
    front = strip_figure(m, 0, size=(120, 160))
    side = replace(front, template="side")
    kw = {"frames": "0:481:120", "transparent": True, "keep_heading": False}
    a = animate(side, m, **kw)
    assert a.foot_turns is not None and len(a.foot_handles) == 2
    np.testing.assert_allclose(a.foot_turns[0], 0.0, atol=1e-9)
    assert np.degrees(np.linalg.norm(a.foot_turns[1:], axis=-1)).max() > 5.0
    assert len(animate(side, m, feet=False, **kw).foot_handles) == 0
    assert animate(front, m, **kw).foot_turns is None
    b = animate(front, m, feet=True, projection="plain", **kw)
    assert len(b.foot_handles) == 2
    # The handles hold the drawn toes where their foot frames put them.
    vertices, lifted = b.deform(0, b.n_frames)
    want = b._builder.project(lifted[:, b.foot_handles])
    np.testing.assert_allclose(vertices[:, b.foot_handles], want, atol=1e-6)


def test_a_clip_without_toes_turns_the_feet_with_the_heading_alone():
    """A skeleton without toe joints (the walk mapped with its toes left out): the feet still
    ride foot frames held at their tips, turned by the body's heading only (no clip turns);
    the tips then keep their start offset from the ankle, turned about the vertical."""
    from charanim.data import motion_path
    from charanim.motion import load_motion
    from charanim.motion.mapping import read_mapping

    m = load_motion(
        motion_path("walk_cmu131_01"), mapping=read_mapping({"l_toe": None, "r_toe": None})
    )
    assert "l_toe" not in m.extras
    side = replace(strip_figure(m, 0, size=(120, 160)), template="side")
    a = animate(side, m, frames="0:481:120", transparent=True, keep_heading=False)
    assert a.foot_turns is None and len(a.foot_handles) == 2
    lifted = a._builder.lift(a.poses)
    X = a.poses
    for tip, ankle in zip(a.foot_handles, (INDEX["l_ankle"], INDEX["r_ankle"]), strict=True):
        rel = lifted[:, tip] - X[:, ankle]
        # Flat: the tip's height above its ankle never changes (the pose keeps its size),
        # while the shin it rode before swings through the stride.
        assert np.ptp(rel[:, 1]) < 1e-3 * m.height()  # (bone-length sums vary by a hair)
        shin = X[:, ankle] - X[:, ankle - 1]
        assert np.degrees(np.ptp(np.arctan2(shin[:, 2], -shin[:, 1]))) > 10
