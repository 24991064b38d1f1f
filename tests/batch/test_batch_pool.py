"""The local pool's shape: processes x cores for 2 cores and for 64."""

from __future__ import annotations

import pytest

from charanim.batch import local
from charanim.batch.local import MEMORY_PER_WORKER, pool_shape


@pytest.fixture
def memory(monkeypatch):
    def set_gib(gib):
        monkeypatch.setattr(local, "_memory", lambda: gib * (1 << 30))

    set_gib(128)
    return set_gib


@pytest.mark.parametrize(
    ("cores", "jobs", "shape"),
    [
        (2, 35, (2, 1)),  # this machine: both cores, one job each
        (2, 1, (1, 2)),  # a single job gets both
        (1, 10, (1, 1)),
        (64, 500, (64, 1)),  # a big batch: one job per core
        (64, 35, (35, 1)),  # fewer jobs than cores: none waits, the rest stay idle
        (64, 8, (8, 4)),  # a few jobs: each spreads over up to 4 cores
        (16, 4, (4, 4)),
    ],
)
def test_the_pool_fills_the_cores(memory, cores, jobs, shape):
    assert pool_shape(cores, jobs) == shape
    workers, threads = shape
    assert workers * threads <= cores


def test_memory_and_the_user_bound_the_pool(memory):
    memory(6)
    assert pool_shape(64, 500) == (6 * (1 << 30) // MEMORY_PER_WORKER, 1)
    memory(128)
    assert pool_shape(64, 500, workers=16) == (16, 4)
    assert pool_shape(64, 500, threads=2) == (32, 2)
    assert pool_shape(2, 35, workers=3) == (3, 1)  # more than the cores: not pinned
    assert pool_shape(8, 3, workers=2, threads=3) == (2, 3)
