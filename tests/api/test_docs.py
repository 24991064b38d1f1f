"""The user's API is documented in numpydoc: every parameter is named under ``Parameters``,
what a call gives back under ``Returns`` (or ``Yields``), and an array, given or returned,
with its shape."""

from __future__ import annotations

import inspect
import re
from collections.abc import Callable
from typing import Any

import pytest

import charanim
from charanim import api, playback, video
from charanim.scene import compose

#: What a script calls, by the name the docs use.
API: dict[str, Callable[..., Any]] = {
    "charanim.prepare": api.prepare,
    "charanim.load_or_prepare": api.load_or_prepare,
    "charanim.api.animate": api.animate,
    "Character.save": charanim.Character.save,
    "Character.load": charanim.Character.load,
    "Character.animate": charanim.Character.animate,
    "Scene": charanim.Scene,
    "Scene.add": charanim.Scene.add,
    "Scene.animate": charanim.Scene.animate,
    "Scene.from_file": charanim.Scene.from_file,
    "Animation.__len__": charanim.Animation.__len__,
    "Animation.__iter__": charanim.Animation.__iter__,
    "Animation.save": charanim.Animation.save,
    "Animation.to_array": charanim.Animation.to_array,
    "Animation.to_html": charanim.Animation.to_html,
    "Animation.rig": charanim.Animation.rig,
    "Animation._repr_mimebundle_": charanim.Animation._repr_mimebundle_,
    "SceneAnimation.__iter__": compose.SceneAnimation.__iter__,
    "SceneAnimation.frame_index": compose.SceneAnimation.frame_index,
    "SceneAnimation.depth_order": compose.SceneAnimation.depth_order,
    "charanim.video.open_writer": video.open_writer,
    "charanim.video.write_video": video.write_video,
}

SECTION = re.compile(r"^(\w[\w ]*)\n-{3,}\n", re.M)


def sections(doc: str) -> dict[str, str]:
    """A numpydoc docstring's sections by title (the summary under ``""``)."""
    out: dict[str, str] = {}
    marks = list(SECTION.finditer(doc))
    out[""] = doc[: marks[0].start()] if marks else doc
    for m, nxt in zip(marks, [*marks[1:], None], strict=True):
        out[m.group(1)] = doc[m.end() : nxt.start() if nxt else len(doc)]
    return out


def entries(section: str) -> dict[str, str]:
    """``name : type`` entries of a section (at its left margin), name -> type."""
    out = {}
    for line in section.splitlines():
        if line and not line[0].isspace():
            names, _, kind = line.partition(" : ")
            for name in names.split(","):
                out[name.strip().lstrip("*")] = kind.strip()
    return out


def _params(f: Callable[..., Any]) -> list[inspect.Parameter]:
    target = f.__init__ if inspect.isclass(f) else f  # type: ignore[misc]
    return [
        p for p in inspect.signature(target).parameters.values() if p.name not in ("self", "cls")
    ]


def test_the_parser_reads_numpydoc():
    doc = (
        "Sum.\n\nParameters\n----------\na, b : (N,) float array\n    Terms.\n**kw\n\n"
        "Returns\n-------\nfloat\n    The sum.\n"
    )
    s = sections(doc)
    assert set(s) == {"", "Parameters", "Returns"}
    assert entries(s["Parameters"]) == {"a": "(N,) float array", "b": "(N,) float array", "kw": ""}


@pytest.mark.parametrize("name", sorted(API))
def test_every_parameter_and_result_is_documented(name):
    f = API[name]
    doc = inspect.getdoc(f)
    assert doc, f"{name}: no docstring"
    s = sections(doc)
    assert s[""].strip(), f"{name}: no summary"
    params = _params(f)
    documented = entries(s.get("Parameters", ""))
    missing = [p.name for p in params if p.name not in documented]
    assert missing == [], f"{name}: parameters not under 'Parameters': {missing}"
    returns = inspect.signature(f).return_annotation
    if not inspect.isclass(f) and returns not in ("None", None):
        assert "Returns" in s or "Yields" in s, f"{name}: no 'Returns' or 'Yields'"


@pytest.mark.parametrize("name", sorted(API))
def test_arrays_are_documented_with_their_shape(name):
    f = API[name]
    s = sections(inspect.getdoc(f) or "")
    kinds = list(entries(s.get("Parameters", "")).values())
    results = (s.get("Returns", "") + s.get("Yields", "")).splitlines()
    kinds += [line for line in results if line and not line[0].isspace()]
    for kind in kinds:
        if re.search(r"\barray\b", kind):
            assert re.search(r"\(\w+(, [\w|]+)*,?\)", kind), f"{name}: {kind!r} has no shape"


def test_the_frames_are_documented_as_rgba_arrays():
    # Animation and SceneAnimation inherit the docs of Playback's __iter__.
    for cls in (charanim.Animation, compose.SceneAnimation):
        yields = sections(inspect.getdoc(cls.__iter__) or "")["Yields"]
        assert "(H, W, 4) uint8 array" in yields, cls
    assert playback.Playback.__iter__.__doc__
