"""The README's script runs as printed and writes what it says."""

from __future__ import annotations

import re
from pathlib import Path

import av

ROOT = Path(__file__).parents[2]


def readme() -> Path:
    return ROOT / "README.md"


def test_the_readme_script_runs(tmp_path, monkeypatch):
    blocks = re.findall(r"```python\n(.*?)```", readme().read_text(encoding="utf-8"), re.S)
    assert blocks, "the README has a Python script"
    script = blocks[0]
    assert len([line for line in script.splitlines() if line.strip()]) <= 11
    monkeypatch.chdir(tmp_path)
    exec(compile(script, str(readme()), "exec"), {"__name__": "readme"})
    assert (tmp_path / "hero" / "manifest.json").is_file()
    for name, frames in (("wave.mp4", 60), ("scene.gif", 60)):
        with av.open(str(tmp_path / name)) as container:
            assert sum(1 for _ in container.decode(video=0)) == frames, name
