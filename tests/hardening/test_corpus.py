"""Every hostile input of the corpus (bad_inputs.py) gets its one line from the ``charanim``
command, with exit status 2: no traceback, no hang, nothing allocated for a lie."""

from __future__ import annotations

import re

import pytest
from bad_inputs import CASES, Case

from charanim.cli import main


@pytest.mark.parametrize("case", CASES, ids=[c.name for c in CASES])
def test_the_command_says_what_is_wrong_in_one_line(case: Case, tmp_path, capsys):
    path = case.write(tmp_path)
    rc = main(case.argv(path, tmp_path))
    out, err = capsys.readouterr()
    assert rc == 2, (out, err)
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("charanim: error: "), err
    assert "Traceback" not in err
    assert re.search(case.message, lines[0]), lines[0]
    assert not (tmp_path / "out.mp4").exists() and not (tmp_path / "out").exists()


def test_case_names_are_unique():
    names = [c.name for c in CASES]
    assert len(set(names)) == len(names)
