"""Fixtures shared by every test suite. Being here also puts ``tests/`` on ``sys.path``,
so that suites can ``from corpus import make_corpus``."""

from __future__ import annotations

import pytest

from corpus import CorpusMesh, make_corpus


@pytest.fixture(autouse=True)
def _private_character_cache(tmp_path_factory, monkeypatch) -> None:  # type: ignore[no-untyped-def]
    """Every test gets its own cache of prepared characters (``charanim.cache``), never the
    user's, so that no test takes another's prepared character."""
    monkeypatch.setenv("CHARANIM_CACHE_DIR", str(tmp_path_factory.mktemp("charanim-cache")))


@pytest.fixture(scope="session")
def mesh_corpus() -> dict[str, CorpusMesh]:
    """The shared mesh corpus (see ``tests/corpus.py``), triangulated once per session."""
    return make_corpus()
