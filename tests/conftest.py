"""Fixtures shared by every test suite. Being here also puts ``tests/`` on ``sys.path``,
so that suites can ``from corpus import make_corpus``."""

from __future__ import annotations

import pytest

from corpus import CorpusMesh, make_corpus


@pytest.fixture(scope="session")
def mesh_corpus() -> dict[str, CorpusMesh]:
    """The shared mesh corpus (see ``tests/corpus.py``), triangulated once per session."""
    return make_corpus()
