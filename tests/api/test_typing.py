"""The public API's type hints, as a user's type checker reads them (the package ships
``py.typed``): the API's modules, the examples and the README's script check clean, and the
hints catch a script's mistakes and name what the calls return."""

from __future__ import annotations

import re
from pathlib import Path

import pytest
from test_readme import readme

mypy_api = pytest.importorskip("mypy.api")

ROOT = Path(__file__).parents[2]
#: The API's modules, as files (mypy takes files or packages, not both).
API = ("api.py", "scene", "video.py", "writers", "playback.py")

MISTAKES = """\
import numpy as np
import charanim

hero = charanim.prepare(42)
walk = hero.animate("walk_cmu131_01")
reveal_type(walk)
frames: list[str] = list(walk)
scene = charanim.Scene(background="white", size=(320, 240))
scene.add(hero, "walk_cmu131_01", at=(160, 220), scale="big")
reveal_type(scene.animate(duration=1.0))
charanim.video.open_writer("clip.mp4")
"""


@pytest.fixture(scope="module")
def report(tmp_path_factory) -> dict[str, list[str]]:
    """One mypy run over the API's modules, the examples, the README's script and a script
    with mistakes; its messages by file."""
    tmp = tmp_path_factory.mktemp("typing")
    script = re.findall(r"```python\n(.*?)```", readme().read_text(encoding="utf-8"), re.S)[0]
    (tmp / "readme_script.py").write_text(script, encoding="utf-8")
    (tmp / "mistakes.py").write_text(MISTAKES, encoding="utf-8")
    files = [str(ROOT / "python" / "charanim" / name) for name in API]
    files += [str(p) for p in sorted((ROOT / "examples").glob("*.py"))]
    files += [str(tmp / "readme_script.py"), str(tmp / "mistakes.py")]
    args = ["--ignore-missing-imports", "--cache-dir", str(tmp / "cache"), "--no-error-summary"]
    out, err, _status = mypy_api.run([*args, *files])
    assert err == "", err
    by_file: dict[str, list[str]] = {}
    for line in out.splitlines():
        name, _, rest = line.partition(":")
        by_file.setdefault(Path(name).name, []).append(rest)
    return by_file


def test_the_api_the_examples_and_the_readme_check_clean(report):
    assert set(report) == {"mistakes.py"}, report


#: What mypy must say of MISTAKES, line by line.
EXPECTED = (
    r'4: error: Argument 1 to "prepare" has incompatible type "int"',
    r'6: note: Revealed type is "charanim\.animate\.frames\.Animation"',
    r'7: error: Argument 1 to "list" has incompatible type "Animation"',
    r"7: note: .*def __iter__\(self\) -> Iterator\[ndarray\[.*unsignedinteger\[_8Bit\]",
    r'9: error: Argument "scale" to "add" of "Scene" has incompatible type "str"',
    r'10: note: Revealed type is "charanim\.scene\.compose\.SceneAnimation"',
    r'11: error: Missing named argument "fps" for "open_writer"',
)


def test_the_hints_catch_mistakes_and_name_what_calls_return(report):
    text = "\n".join(report["mistakes.py"])
    missing = [pattern for pattern in EXPECTED if not re.search(pattern, text)]
    assert missing == [], text
