"""``charanim edit`` as a user runs it: a process that prints its address, serves the page on
loopback, stops on Ctrl+C, and refuses bad arguments with a message."""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys

import pytest
from edit_helpers import copy_character, http_request

from charanim.cli import main


def _start(*argv: str, cwd) -> subprocess.Popen:
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    return subprocess.Popen(
        [sys.executable, "-m", "charanim.cli", "edit", *argv],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        cwd=cwd,
        env=env,
    )


def test_edit_serves_on_loopback_and_stops_on_ctrl_c(tmp_path):
    picture, joints, _ = copy_character(tmp_path)
    before = joints.read_bytes()
    proc = _start(str(picture), "--motion", "jump_fair", cwd=tmp_path)
    try:
        assert proc.stdout is not None
        line = proc.stdout.readline()
        match = re.fullmatch(r"charanim edit: http://127\.0\.0\.1:(\d+)/\n", line)
        assert match, line
        port = int(match.group(1))
        assert port > 0
        assert proc.stdout.readline() == f"  picture {picture}\n"
        assert proc.stdout.readline() == f"  joints saved to {joints}\n"
        status, doc, _ = http_request(port, "GET", "/api/session")
        assert status == 200
        assert doc["state"]["motion"] == "jump_fair"
        assert doc["picture"] == {
            "name": "drawing.png",
            "width": 508,
            "height": 602,
            "url": "/api/picture",
        }
        status, page, _ = http_request(port, "GET", "/")
        assert status == 200 and b"charanim edit" in page
    finally:
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=60)
    assert proc.returncode == 0, err
    assert "charanim edit: stopped" in err
    assert joints.read_bytes() == before


def test_edit_opens_a_browser_only_with_a_display(monkeypatch):
    from charanim.commands.edit import browser_available

    monkeypatch.setattr(sys, "platform", "linux")
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    assert not browser_available()
    monkeypatch.setenv("WAYLAND_DISPLAY", "wayland-0")
    assert browser_available()


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["nope.png"], "charanim: error: nope.png: no such picture (nor a bundled character"),
        (["ad_char1", "--port", "70000"], "charanim: error: --port must be 0..65535, got 70000"),
        (["ad_char1", "--motion", "nope"], "charanim: error: --motion nope: no such BVH file"),
        (["text.png"], "text.png: not a picture in a known format"),
        (["ad_char1", "--joints", "text.png"], "charanim: error: text.png: not UTF-8 text"),
    ],
)
def test_edit_refuses_bad_arguments(capsys, tmp_path, monkeypatch, argv, message):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "text.png").write_bytes(b"\x89 not a picture \xff")
    assert main(["edit", *argv, "--no-browser"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("charanim: error: ") and err.count("\n") == 1
    assert message in err


def test_edit_reports_a_busy_port(capsys, tmp_path, monkeypatch):
    import socket

    monkeypatch.chdir(tmp_path)
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        port = s.getsockname()[1]
        assert main(["edit", "ad_char1", "--no-browser", "--port", str(port)]) == 2
    assert capsys.readouterr().err.startswith(f"charanim: error: cannot listen on 127.0.0.1:{port}")


def test_the_cli_default_host_is_the_servers_and_the_parser_needs_no_server():
    # The parser keeps its own copy of the default, so that building it for every command
    # (animate included) does not import the editor's HTTP server.
    import subprocess
    import sys

    from charanim.commands import edit as edit_command
    from charanim.edit.server import DEFAULT_HOST

    assert edit_command.DEFAULT_HOST == DEFAULT_HOST
    code = (
        "import sys, charanim.cli; charanim.cli.build_parser(); "
        "print('charanim.edit.server' in sys.modules)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"
