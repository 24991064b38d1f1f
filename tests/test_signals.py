"""``charanim._signals``: inside :func:`stop_cleanly` SIGTERM and SIGINT raise once (so that
cleanup runs), later signals wait, and the previous handlers come back; ``charanim`` turns them
into one line and the shell's exit status."""

from __future__ import annotations

import os
import signal

import pytest

from charanim import cli
from charanim._signals import Terminated, exit_status, stop_cleanly

pytestmark = pytest.mark.skipif(os.name != "posix", reason="POSIX signals")


def test_sigterm_raises_once_and_cleanup_is_not_cut_short():
    before = signal.getsignal(signal.SIGTERM)
    cleaned = []
    with pytest.raises(Terminated) as info, stop_cleanly():
        try:
            os.kill(os.getpid(), signal.SIGTERM)
            pytest.fail("the signal did not raise")
        finally:
            os.kill(os.getpid(), signal.SIGINT)  # a second signal while cleaning up: ignored
            os.kill(os.getpid(), signal.SIGTERM)
            cleaned.append(True)
    assert cleaned == [True]
    assert info.value.signum == signal.SIGTERM and info.value.name == "SIGTERM"
    assert signal.getsignal(signal.SIGTERM) is before
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler


def test_sigint_is_a_keyboard_interrupt():
    with pytest.raises(KeyboardInterrupt), stop_cleanly():
        os.kill(os.getpid(), signal.SIGINT)
        pytest.fail("the signal did not raise")


def test_exit_statuses_are_the_shells():
    assert exit_status(signal.SIGINT) == 130
    assert exit_status(signal.SIGTERM) == 143


@pytest.mark.parametrize(
    ("raised", "status", "line"),
    [
        (KeyboardInterrupt(), 130, "charanim: interrupted"),
        (Terminated(signal.SIGTERM), 143, "charanim: stopped by SIGTERM"),
        (Terminated(signal.SIGHUP), 129, "charanim: stopped by SIGHUP"),
    ],
)
def test_the_command_prints_one_line_and_the_status(monkeypatch, capsys, raised, status, line):
    def run(args):
        raise raised

    parser = cli.build_parser()
    monkeypatch.setattr(cli, "build_parser", lambda: parser)
    parser.set_defaults(run=run)
    for action in parser._subparsers._group_actions[0].choices.values():
        action.set_defaults(run=run)
    assert cli.main(["data"]) == status
    captured = capsys.readouterr()
    assert captured.err.splitlines() == [line] and captured.out == ""
