"""Fixtures of the API tests: the synthetic strip figure of the animation tests, saved."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

# The strip figure lives with the animation tests (tests/animate/synth.py), the small
# synthetic character with the character tests (tests/character/character_synth.py).
for _suite in ("animate", "character"):
    if str(Path(__file__).parents[1] / _suite) not in sys.path:
        sys.path.insert(0, str(Path(__file__).parents[1] / _suite))

from synth import clip, strip_figure  # noqa: E402


@pytest.fixture(scope="module")
def figure():
    """A 120x160 strip figure whose start pose is the walk's first frame."""
    return strip_figure(clip("walk_cmu131_01"), 0, size=(120, 160))


@pytest.fixture(scope="module")
def figure_dir(figure, tmp_path_factory):
    """The strip figure saved as a character folder."""
    folder = tmp_path_factory.mktemp("api") / "figure"
    figure.save(folder)
    return folder
