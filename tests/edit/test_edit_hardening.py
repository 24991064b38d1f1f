"""The editor under hostile requests: ``/api/motions`` opens only the session's clips, every
request that changes something needs the page's token (and a same-origin ``Origin``), bodies
must arrive in time, numbers out of range are a 400 with a message, and a client that goes away
mid-request leaves no traceback."""

from __future__ import annotations

import hashlib
import json
import os
import socket
import time

import pytest
from edit_helpers import Editor, copy_character, http_request

from charanim import data
from charanim.edit import EditServer, open_session
from charanim.edit.server import TOKEN_HEADER


def _sha(path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _walk_bvh() -> bytes:
    return data.motion_path("walk_cmu131_01").read_bytes()


# -- /api/motions ---------------------------------------------------------------------------

OFFERS_ONLY = "the editor offers only the bundled clips, the --motion file and .bvh files in"


@pytest.mark.parametrize("path", ["/etc/passwd", "/etc/hostname", "../../../../etc/passwd"])
def test_motions_never_open_a_file_outside_the_session(editor: Editor, path):
    status, body, _ = editor.request("POST", "/api/motions", body={"path": path})
    assert status == 422
    assert body["error"].startswith(f"{path}: {OFFERS_ONLY}"), body["error"]
    assert "root:" not in json.dumps(body)


def test_motions_refuse_other_files_of_the_folder_and_links_out_of_it(editor, tmp_path_factory):
    # The joints file sits in the session's folder, but it is not a clip.
    status, body, _ = editor.request("POST", "/api/motions", body={"path": str(editor.joints)})
    assert status == 422 and OFFERS_ONLY in body["error"]
    assert "charanim.joints/1" not in json.dumps(body)
    elsewhere = tmp_path_factory.mktemp("elsewhere") / "walk.bvh"
    elsewhere.write_bytes(_walk_bvh())
    status, body, _ = editor.request("POST", "/api/motions", body={"path": str(elsewhere)})
    assert status == 422 and OFFERS_ONLY in body["error"]
    link = editor.folder / "linked.bvh"
    os.symlink(elsewhere, link)
    status, body, _ = editor.request("POST", "/api/motions", body={"path": str(link)})
    assert status == 422 and OFFERS_ONLY in body["error"]


def test_motions_never_echo_what_a_file_holds(editor: Editor):
    secret = editor.folder / "secret.bvh"
    secret.write_text("root:x:0:0:root:/root:/bin/bash\nsecond line\n")
    status, body, _ = editor.request("POST", "/api/motions", body={"path": str(secret)})
    assert status == 422
    assert body["error"] == (
        "secret.bvh: cannot be read as a BVH clip (line 1); 'charanim fit' on it says why"
    )
    assert "root" not in body["error"].replace("secret", "")


def test_motions_offer_bundled_names_session_clips_and_the_command_lines(
    tmp_path, tmp_path_factory
):
    picture, _, mask = copy_character(tmp_path)
    given = tmp_path_factory.mktemp("clips") / "given.bvh"
    given.write_bytes(_walk_bvh())
    session = open_session(str(picture), mask=str(mask), motion=str(given))
    server = EditServer(session)
    server.start()
    try:
        editor = Editor(server, session, tmp_path, picture, tmp_path / "x", mask)
        for name in ("zombie_walk_fair", "zombie_walk_fair.bvh"):
            status, doc, _ = editor.request("POST", "/api/motions", body={"path": name})
            assert status == 200 and doc["key"] == "zombie_walk_fair"
        # The --motion file, outside the session's folder, is offered by its own path.
        status, doc, _ = editor.request("POST", "/api/motions", body={"path": str(given)})
        assert status == 200 and doc["key"] == str(given.resolve())
        # A clip in the picture's folder, by an absolute or a relative path.
        (tmp_path / "run.bvh").write_bytes(_walk_bvh())
        status, doc, _ = editor.request("POST", "/api/motions", body={"path": "run.bvh"})
        assert status == 200 and doc["key"] == str((tmp_path / "run.bvh").resolve())
        assert [m["name"] for m in doc["motions"] if not m["bundled"]] == ["given", "run"]
    finally:
        server.stop()


# -- the page's token and the origin ----------------------------------------------------------


def _save_body(editor: Editor) -> dict:
    return {**editor.state(), "overwrite": True}


def test_the_page_carries_the_sessions_token(editor: Editor):
    status, page, _ = editor.request("GET", "/")
    assert status == 200
    assert f'<meta name="charanim-token" content="{editor.session.token}">'.encode() in page
    assert len(editor.session.token) >= 32


@pytest.mark.parametrize(
    ("headers", "message"),
    [
        ({TOKEN_HEADER: ""}, f"the request has no valid {TOKEN_HEADER}"),
        ({TOKEN_HEADER: "guess"}, f"the request has no valid {TOKEN_HEADER}"),
        ({"Origin": "http://evil.example"}, "a page from http://evil.example may not change"),
        ({"Origin": "http://127.0.0.1:1"}, "a page from http://127.0.0.1:1 may not change"),
    ],
)
def test_changes_need_the_token_and_the_servers_own_origin(editor: Editor, headers, message):
    before = _sha(editor.joints)
    for method, path in (("POST", "/api/save"), ("POST", "/api/fit"), ("PUT", "/api/state")):
        status, body, _ = editor.request(method, path, body=_save_body(editor), headers=headers)
        assert status == 403, (method, path)
        assert body["error"].startswith(message), body["error"]
    status, body, _ = editor.request("POST", "/api/motions", body={"path": "x"}, headers=headers)
    assert status == 403
    assert _sha(editor.joints) == before


def test_a_request_without_the_token_header_is_refused(editor: Editor):
    # What a form or a script on another site can send: no custom header at all.
    status, body, _ = http_request(editor.port, "POST", "/api/save", body=_save_body(editor))
    assert status == 403 and TOKEN_HEADER in body["error"]


@pytest.mark.parametrize("origin", [None, "null", "same"])
def test_the_pages_own_requests_pass(editor: Editor, origin):
    headers = {} if origin is None else {"Origin": origin}
    if origin == "same":
        headers["Origin"] = f"http://127.0.0.1:{editor.port}"
    status, doc, _ = editor.request("POST", "/api/save", body=_save_body(editor), headers=headers)
    assert status == 200 and doc["saved"]


# -- bodies ------------------------------------------------------------------------------------


def _raw_request(port: int, token: str, length: int, sent: bytes) -> socket.socket:
    sock = socket.create_connection(("127.0.0.1", port), timeout=30)
    sock.sendall(
        b"POST /api/fit HTTP/1.1\r\nHost: 127.0.0.1\r\nContent-Type: application/json\r\n"
        + f"{TOKEN_HEADER}: {token}\r\nContent-Length: {length}\r\n\r\n".encode()
        + sent
    )
    return sock


def _read_all(sock: socket.socket) -> bytes:
    chunks = []
    while chunk := sock.recv(65536):
        chunks.append(chunk)
    return b"".join(chunks)


def test_a_body_shorter_than_its_length_times_out(tmp_path):
    picture, _, mask = copy_character(tmp_path)
    server = EditServer(open_session(str(picture), mask=str(mask)), body_timeout=0.5)
    server.start()
    try:
        sock = _raw_request(server.server_address[1], server.session.token, 100, b'{"joi')
        with sock:
            answer = _read_all(sock)  # the server closes the connection after answering
        head, _, body = answer.partition(b"\r\n\r\n")
        assert head.startswith(b"HTTP/1.1 408")
        assert json.loads(body)["error"] == "the request body did not arrive within 0.5 s"
    finally:
        server.stop()


@pytest.mark.parametrize(
    ("number", "message"),
    [
        ("9" * 60_000, "the request body holds a number out of range: 99999999999999999999..."),
        ("-" + "9" * 400, "the request body holds a number out of range: -9999999999999999999..."),
        ("1e999", "the request body holds a number out of range: 1e999"),
        ("NaN", "the request body holds a number out of range: NaN"),
        ("-Infinity", "the request body holds a number out of range: -Infinity"),
    ],
)
def test_a_number_out_of_range_is_a_400(editor: Editor, capfd, number, message):
    state = editor.state()
    text = json.dumps(state).replace(json.dumps(state["joints"]["neck"]), f"[{number}, 3]", 1)
    status, body, _ = editor.request("POST", "/api/fit", raw=text.encode())
    assert status == 400 and body["error"] == message
    assert "Traceback" not in capfd.readouterr().err


def test_deep_nesting_is_a_400(editor: Editor, capfd):
    depth = 30_000
    status, body, _ = editor.request("POST", "/api/fit", raw=b"[" * depth + b"]" * depth)
    assert status == 400 and body["error"] == "the request body is nested too deeply"
    assert "Traceback" not in capfd.readouterr().err


def test_a_client_that_leaves_mid_body_leaves_no_traceback(editor: Editor, capfd):
    sock = _raw_request(editor.port, editor.session.token, 1000, b'{"joints": ')
    sock.close()
    # A client that sends a whole request and leaves without reading the answer.
    sock = _raw_request(editor.port, editor.session.token, 2, b"{}")
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_LINGER, b"\x01\x00\x00\x00\x00\x00\x00\x00")
    sock.close()  # a reset, not a polite close
    time.sleep(0.3)
    status, _, _ = editor.request("GET", "/api/session")  # the server still answers
    assert status == 200
    err = capfd.readouterr().err
    assert "Traceback" not in err and "Error" not in err


# -- stopping ----------------------------------------------------------------------------------


@pytest.mark.skipif(os.name != "posix", reason="POSIX signals")
def test_sigterm_stops_the_editor_with_one_line_and_removes_its_folder(tmp_path):
    import signal
    import subprocess
    import sys

    picture, _, _ = copy_character(tmp_path)
    tmp = tmp_path / "tmp"
    tmp.mkdir()
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    env["TMPDIR"] = str(tmp)
    proc = subprocess.Popen(
        [sys.executable, "-m", "charanim.cli", "edit", str(picture), "--no-browser"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=env,
    )
    try:
        assert proc.stdout is not None
        assert proc.stdout.readline().startswith("charanim edit: http://127.0.0.1:")
        assert [p.name.startswith("charanim-edit-") for p in tmp.iterdir()] == [True]
    finally:
        proc.send_signal(signal.SIGTERM)
        _, err = proc.communicate(timeout=60)
    assert proc.returncode == 143, err
    assert err.strip().splitlines() == ["charanim: stopped by SIGTERM"]
    assert list(tmp.iterdir()) == []
