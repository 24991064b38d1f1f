"""charanim._threads.ahead: order, errors, and stopping a chain of workers cleanly."""

from __future__ import annotations

import threading
import time

import pytest

from charanim._threads import ahead


def test_items_arrive_in_order_from_another_thread():
    seen = []

    def items():
        for i in range(50):
            seen.append(threading.current_thread().name)
            yield i

    assert list(ahead(items(), 3, name="worker-x")) == list(range(50))
    assert set(seen) == {"worker-x"}


def test_an_error_arrives_after_the_items_made_before_it():
    def items():
        yield 1
        yield 2
        raise ValueError("frame 3 is broken")

    got = []
    with pytest.raises(ValueError, match="frame 3 is broken"):
        for x in ahead(items(), 4):
            got.append(x)
    assert got == [1, 2]


def test_closing_a_chain_stops_every_worker_and_closes_the_sources():
    closed = []

    def endless(tag):
        try:
            i = 0
            while True:
                yield i
                i += 1
        finally:
            closed.append(tag)

    def stage(items, tag):
        try:
            for x in items:
                yield x * 10
        finally:
            closed.append(tag)

    before = threading.active_count()
    chain = ahead(stage(ahead(endless("source"), 2, name="inner"), "middle"), 2, name="outer")
    assert [next(chain) for _ in range(5)] == [0, 10, 20, 30, 40]
    chain.close()
    deadline = time.monotonic() + 5
    while threading.active_count() > before and time.monotonic() < deadline:
        time.sleep(0.01)
    assert threading.active_count() == before, "a worker thread is still running"
    assert sorted(closed) == ["middle", "source"]
