"""Fixtures of the animation tests: a real clip and the synthetic strip figure posed by it."""

from __future__ import annotations

import pytest
from synth import clip, strip_figure


@pytest.fixture(scope="module")
def walk():
    """CMU's walk (subject 131, clip 1), 120 fps."""
    return clip("walk_cmu131_01")


@pytest.fixture(scope="module")
def figure(walk):
    """The strip figure whose start pose is the walk's first frame."""
    return strip_figure(walk, 0)
