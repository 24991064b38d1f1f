"""Stopping a command cleanly: Ctrl-C, SIGTERM and SIGHUP unwind like an exception.

By default SIGTERM (``kill``, a CI runner's timeout, a container stopping) ends Python at
once, leaving a writer's temporary beside its output and temporary folders behind; Ctrl-C
raises :class:`KeyboardInterrupt` and prints a traceback. Inside :func:`stop_cleanly` each
of these signals raises instead (:class:`KeyboardInterrupt` for SIGINT, :class:`Terminated`
for the others), so that every ``finally`` and ``except BaseException`` on the way out runs:
the writers remove their temporaries and the command removes its folders. Signals arriving
while that happens are ignored, so that a second Ctrl-C does not cut the cleaning short.
"""

from __future__ import annotations

import contextlib
import signal
import threading
from collections.abc import Iterator
from types import FrameType
from typing import Any

#: The signals :func:`stop_cleanly` turns into exceptions (those this platform has).
SIGNALS: tuple[signal.Signals, ...] = tuple(
    getattr(signal, name) for name in ("SIGINT", "SIGTERM", "SIGHUP") if hasattr(signal, name)
)


class Terminated(BaseException):
    """The process was asked to stop (SIGTERM, SIGHUP); like :class:`KeyboardInterrupt`, not
    an :class:`Exception`, so that nothing on the way out mistakes it for an error."""

    def __init__(self, signum: int) -> None:
        super().__init__(signum)
        self.signum = signum

    @property
    def name(self) -> str:
        return signal.Signals(self.signum).name


def exit_status(signum: int) -> int:
    """The shell's exit status of a process stopped by ``signum``: 128 + its number."""
    return 128 + int(signum)


@contextlib.contextmanager
def stop_cleanly() -> Iterator[None]:
    """Within the block, SIGINT raises :class:`KeyboardInterrupt` and SIGTERM / SIGHUP
    raise :class:`Terminated`, once; later signals are ignored until the block is left.
    The previous handlers are restored on leaving. Outside the main thread (where Python
    cannot handle signals) nothing changes."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous: dict[int, Any] = {}

    def ignore(signum: int, frame: FrameType | None) -> None:
        """A signal while the first one's exception unwinds: cleaning up goes on."""

    def raise_once(signum: int, frame: FrameType | None) -> None:
        for s in SIGNALS:
            signal.signal(s, ignore)
        if signum == signal.SIGINT:
            raise KeyboardInterrupt
        raise Terminated(signum)

    try:
        for s in SIGNALS:
            previous[s] = signal.signal(s, raise_once)
        yield
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)


__all__ = ["SIGNALS", "Terminated", "exit_status", "stop_cleanly"]
