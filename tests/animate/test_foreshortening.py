"""Paper Fig. 5: ARAP ignores perspective, ASAP's corrected triangles follow it.

A forearm (a 120 x 30 px rectangle mesh around one bone, handles at both joints and at
t = 1/4, 1/2, 3/4) is moved in 3D; the exact answer is the projection of the flat 3D
strip carried rigidly with the bone. We compare the projected width/length ratio (width:
outline-to-outline distance averaged along the limb; length: elbow to wrist) and the RMS
vertex error of the deformed mesh against that truth.

Measured (this file's scenarios, 22.5° camera, limb at 50 units):

=========================  ======  ======  ======  ===========  ===========
scenario                    truth   ASAP    ARAP    ASAP rms px  ARAP rms px
=========================  ======  ======  ======  ===========  ===========
turn 30° towards camera     0.290   0.285   0.282   0.5          1.1
turn 60°                    0.528   0.503   0.518   2.3          4.4
turn 70°                    0.823   0.785   0.827   3.4          6.0
approach to 1/1.5 depth     0.250   0.250   0.173   0.0          6.9
approach to 1/2 depth       0.250   0.250   0.142   0.0          13.7
turn 60° + 1/1.5 depth      0.544   0.518   0.336   3.6          7.1
=========================  ======  ======  ======  ===========  ===========

Turning towards the camera shortens the projected bone by ~cos θ while the width stays:
with hard handles along the bone, ARAP also keeps the width (its rigid triangles cannot
shrink along the bone either, so they buckle: twice ASAP's vertex error). Moving towards
the camera (the skater of Fig. 5) scales everything: ARAP keeps its triangles' size and
the limb thins by 31 % at 1.5x and 43 % at 2x, while ASAP is exact.
"""

from __future__ import annotations

import numpy as np
import pytest
from synth import limb_character

from charanim.animate import Animation, TargetBuilder
from charanim.skeleton import INDEX

E, W = INDEX["l_elbow"], INDEX["l_wrist"]


def scenario(char, turns_deg, depth_factors):
    """Poses and exact projections for the limb turned about the vertical through the
    elbow (the wrist towards the camera) and brought nearer along the optical axis."""
    b = TargetBuilder(
        char.start_vertices, char.start_pose, char.K, char.R, char.C, char.vertex_bone_weights
    )
    start = b.lift(char.start_pose[None])[0]
    pivot = char.start_pose[E]
    poses, truths = [], []
    for deg, factor in zip(turns_deg, depth_factors, strict=True):
        th = np.radians(deg)
        rot = np.array([[np.cos(th), 0, -np.sin(th)], [0, 1, 0], [np.sin(th), 0, np.cos(th)]])
        shift = np.array([0.0, 0.0, (1.0 - factor) * -pivot[2]])  # towards the camera at 0

        def move(P, rot=rot, shift=shift):
            return pivot + (P - pivot) @ rot.T + shift

        poses.append(move(char.start_pose))
        truths.append(b.project(move(start)))
    return np.array(poses), np.array(truths)


def measure(V, grid):
    width = np.linalg.norm(V[:, grid[0]] - V[:, grid[-1]], axis=-1).mean(axis=1)
    centre = grid[grid.shape[0] // 2]
    length = np.linalg.norm(V[:, centre[-1]] - V[:, centre[0]], axis=-1)
    return width / length


def deform(char, poses, kind):
    return Animation(char, poses, 30.0, (char.width, char.height), deformer=kind).deform()[0]


def rms(a, b, used):
    return np.sqrt(((a - b)[:, used] ** 2).sum(-1).mean(-1))


@pytest.fixture(scope="module")
def limb():
    return limb_character()


def test_turning_towards_the_camera_foreshortens(limb):
    char, grid = limb
    turns = [0.0, 30.0, 60.0, 70.0]
    poses, truth = scenario(char, turns, [1.0] * 4)
    used = np.unique(char.triangles)
    ratio_truth = measure(truth, grid)
    # Sanity of the truth: length ~ cos θ, width ~ constant (the wrist, nearer, widens the
    # limb by perspective: +0.4 %, +5.6 %, +12.7 %).
    np.testing.assert_allclose(
        ratio_truth[1:] / ratio_truth[0] * np.cos(np.radians(turns[1:])), 1.0, atol=0.15
    )
    asap, arap = deform(char, poses, "asap"), deform(char, poses, "arap")
    np.testing.assert_allclose(measure(asap, grid), ratio_truth, rtol=0.06)
    np.testing.assert_allclose(asap[:, char.joint_vertex[[E, W]]], truth[:, [E, W]], atol=1e-6)
    e_asap, e_arap = rms(asap, truth, used), rms(arap, truth, used)
    assert e_asap[0] < 1e-9 and e_arap[0] < 1e-9
    assert (e_arap[1:] > 1.5 * e_asap[1:]).all(), (e_asap, e_arap)


def test_approaching_the_camera_thins_arap_not_asap(limb):
    char, grid = limb
    poses, truth = scenario(char, [0.0, 0.0, 0.0], [1.0, 1 / 1.5, 0.5])
    ratio_truth = measure(truth, grid)
    np.testing.assert_allclose(ratio_truth, 0.25, rtol=1e-9)
    asap, arap = deform(char, poses, "asap"), deform(char, poses, "arap")
    np.testing.assert_allclose(measure(asap, grid), ratio_truth, rtol=0.01)
    np.testing.assert_allclose(asap, truth, atol=1e-6)
    thinning = 1.0 - measure(arap, grid) / ratio_truth
    assert thinning[1] > 0.25 and thinning[2] > 0.4, thinning


def test_turning_and_approaching(limb):
    char, grid = limb
    poses, truth = scenario(char, [0.0, 60.0], [1.0, 1 / 1.5])
    ratio_truth = measure(truth, grid)
    asap, arap = deform(char, poses, "asap"), deform(char, poses, "arap")
    np.testing.assert_allclose(measure(asap, grid), ratio_truth, rtol=0.06)
    assert measure(arap, grid)[1] < 0.7 * ratio_truth[1]
