"""Iterating ahead in a worker thread, so that the stages of making a video overlap.

A clip is made in three stages: deforming chunks of frames (numpy and Rust), drawing each
frame (Rust; lavapipe's own threads on a machine without a GPU) and encoding it (FFmpeg).
The heavy parts of each release the GIL, so running each stage in its own thread, a few
items ahead of the next, keeps both cores of a small machine busy:
``ahead(ahead(chunks) -> frames) -> encoder``.
"""

from __future__ import annotations

import threading
from collections.abc import Iterable, Iterator
from queue import Full, Queue
from typing import Any, TypeVar

T = TypeVar("T")

#: How long a worker waits on a full queue before it checks whether it should stop.
_POLL_SECONDS = 0.1


def ahead(items: Iterable[T], depth: int, *, name: str = "charanim-ahead") -> Iterator[T]:
    """Iterate ``items`` in a worker thread, up to ``depth`` items ahead of the consumer.

    Parameters
    ----------
    items : iterable
        Consumed in the worker thread only.
    depth : int
        Items made ahead (at least 1).
    name : str
        The worker thread's name (shown by debuggers and profilers).

    Yields
    ------
    The items, in order. An exception raised while making them is re-raised here, in the
    consumer's thread, after the items made before it.

    Notes
    -----
    Closing this generator (or leaving a loop over it by an exception) stops the worker:
    it finishes the item it is making, closes ``items`` if it is a generator (so that a
    chain of ``ahead`` stops stage by stage) and exits.
    """
    queue: Queue[tuple[str, Any]] = Queue(maxsize=max(1, int(depth)))
    stop = threading.Event()

    def put(item: tuple[str, Any]) -> bool:
        while not stop.is_set():
            try:
                queue.put(item, timeout=_POLL_SECONDS)
                return True
            except Full:
                continue
        return False

    def work() -> None:
        source = iter(items)
        try:
            for item in source:
                if not put(("item", item)):
                    return
        except BaseException as exc:  # handed to the consumer, which re-raises it
            put(("error", exc))
            return
        finally:
            close = getattr(source, "close", None)
            if close is not None:
                close()
        put(("end", None))

    worker = threading.Thread(target=work, name=name, daemon=True)
    worker.start()
    try:
        while True:
            kind, value = queue.get()
            if kind == "end":
                return
            if kind == "error":
                raise value
            yield value
    finally:
        stop.set()
        worker.join(timeout=5)
