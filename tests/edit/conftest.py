"""Fixtures of the editor tests: an editor server on a free loopback port over a copy of a
bundled character (helpers in ``edit_helpers``)."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent))

from edit_helpers import Editor, copy_character

from charanim.edit import EditServer, open_session


@pytest.fixture
def editor(tmp_path: Path):
    """An editor on a copy of ``ad_char1`` (joints beside the picture), on 127.0.0.1."""
    picture, joints, mask = copy_character(tmp_path)
    session = open_session(str(picture), mask=str(mask))
    server = EditServer(session)
    server.start()
    try:
        yield Editor(server, session, tmp_path, picture, joints, mask)
    finally:
        server.stop()
