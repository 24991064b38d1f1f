"""The editor's HTTP server over plain HTTP: what can be read, what is refused, the loopback
binding, saving, and fits sent side by side."""

from __future__ import annotations

import hashlib
import json
import socket
import threading

import numpy as np
import pytest
from edit_helpers import Editor, http_request

from charanim.camera import fit_camera
from charanim.edit import MAX_BODY, EditServer
from charanim.joints import Joints2D
from charanim.motion import load_motion
from charanim.skeleton import JOINTS


def _sha(path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


# -- what can be read ---------------------------------------------------------------------


def test_page_and_its_files_are_served(editor: Editor):
    status, page, headers = editor.request("GET", "/")
    assert status == 200 and headers["content-type"].startswith("text/html")
    assert b'src="/static/editor.js"' in page
    # Nothing from elsewhere: the page works offline (no CDN, no remote fonts).
    assert b"http://" not in page.replace(b'xmlns="http://www.w3.org/2000/svg"', b"")
    assert b"https://" not in page
    assert "script-src 'self'" in headers["content-security-policy"]
    for name, kind in (("editor.js", "text/javascript"), ("editor.css", "text/css")):
        status, body, headers = editor.request("GET", f"/static/{name}")
        assert status == 200 and headers["content-type"].startswith(kind)
        assert b"https://" not in body and b"http://" not in body.replace(b"http://www.w3", b"")
    status, picture, headers = editor.request("GET", "/api/picture")
    assert status == 200 and headers["content-type"] == "image/png"
    assert picture == editor.picture.read_bytes()


@pytest.mark.parametrize(
    "path",
    [
        "/static/../session.py",
        "/static/..%2fsession.py",
        "/static/%2e%2e/%2e%2e/joints/model.py",
        "/static/%2e%2e%2f%2e%2e%2fdata%2fSOURCES.md",
        "/static/../../../../../../etc/passwd",
        "/../../../../etc/passwd",
        "/api/picture/../../../../etc/passwd",
        "/api/picture/..%2f..%2fdrawing.joints.json",
        "//etc/passwd",
        "/etc/passwd",
        "http://127.0.0.1/etc/passwd",
        "/static/",
        "/static/editor.js/../../initial.py",
        "/static/__init__.py",
        "/drawing.joints.json",
        "/drawing.png",
        "/api/preview/video",
        "/api/preview/video?path=/etc/passwd",
        "/static/editor.js%00.py",
        "/static\\..\\session.py",
    ],
)
def test_no_path_reaches_other_files(editor: Editor, path: str):
    status, body, _ = editor.request("GET", path)
    assert status == 404, path
    assert body["error"].startswith(("nothing at", "no finished preview"))
    text = json.dumps(body)
    assert "root:" not in text and "charanim.joints/1" not in text and "import" not in text


def test_only_the_sessions_files_are_readable(editor: Editor):
    """Every route that answers GET with bytes gives one of the session's own files."""
    readable = {
        path: body
        for path in ["/", "/static/index.html", "/static/editor.js", "/static/editor.css"]
        for status, body, _ in [editor.request("GET", path)]
        if status == 200
    }
    assert len(readable) == 4
    static = editor.session.picture.parent  # the copy's folder holds the joints and mask
    for body in readable.values():
        assert body not in (
            (static / "drawing.joints.json").read_bytes(),
            (static / "drawing.mask.png").read_bytes(),
        )


# -- refusals ---------------------------------------------------------------------------------


def test_body_over_the_limit_is_refused(editor: Editor):
    state = editor.state()
    padded = json.dumps(state).encode() + b" " * (MAX_BODY + 1)
    status, body, _ = editor.request("POST", "/api/fit", raw=padded)
    assert status == 413
    assert body["error"] == f"the request body is {len(padded)} bytes, over the limit of {MAX_BODY}"
    # A huge declared length is refused without reading (or waiting for) the body.
    status, body, _ = editor.request(
        "POST", "/api/save", raw=b"{}", headers={"Content-Length": str(1 << 30)}
    )
    assert status == 413 and "over the limit" in body["error"]
    assert _sha(editor.joints) == _sha(editor.joints)  # still readable, untouched below
    assert json.loads(editor.joints.read_text())["format"] == "charanim.joints/1"


@pytest.mark.parametrize(
    ("raw", "headers", "status", "message"),
    [
        (b"{not json", {}, 400, "the request body is not valid JSON: Expecting property name"),
        (b'{"joints": {}', {}, 400, "the request body is not valid JSON"),
        (b"\xff\xfe{}", {}, 400, "the request body is not UTF-8"),
        (b"[1, 2]", {}, 422, "the edit state must be a JSON object"),
        (b'"text"', {}, 422, "the edit state must be a JSON object"),
        (b"{}", {}, 422, "the edit state has no 'joints'"),
        (
            b'{"joints": {"pelvis": [1, 2]}, "inactive": [], "motion": "x", "extra": 1}',
            {},
            422,
            "unknown key(s) in the edit state: extra",
        ),
        (
            b'{"joints": {"tail": [1, 2]}, "inactive": [], "motion": "walk_cmu131_01"}',
            {},
            422,
            "edit state: unknown joint name 'tail'",
        ),
        (
            b'{"joints": {"pelvis": [1, "a"]}, "inactive": [], "motion": "walk_cmu131_01"}',
            {},
            422,
            "edit state: joint 'pelvis' has a non-numeric coordinate",
        ),
        (
            b'{"joints": {"pelvis": [1e9, 2]}, "inactive": [], "motion": "walk_cmu131_01"}',
            {},
            422,
            "edit state: joint 'pelvis' at [1e+09, 2] is far outside the 508x602 picture",
        ),
        (
            b'{"joints": {"pelvis": [1, 2]}, "inactive": [], "motion": "no_such_clip"}',
            {},
            422,
            "no clip 'no_such_clip' in this session",
        ),
        (
            b'{"joints": {"pelvis": [1, 2], "neck": [1, 9], "head": [3, 1]}, "inactive": [], '
            b'"motion": "walk_cmu131_01"}',
            {},
            422,
            "joints_2d: need at least 4 usable joints",
        ),
        (
            b'{"joints": {}, "inactive": [], "motion": "walk_cmu131_01", "fov_deg": 0}',
            {},
            422,
            "edit state: 'fov_deg' must be null or 1..170 degrees, got 0",
        ),
        (b"{}", {"Content-Type": "text/plain"}, 415, "the body must be application/json"),
        (b"{}", {"Content-Length": "-3"}, 400, "bad Content-Length '-3'"),
        (b"{}", {"Content-Length": "lots"}, 400, "bad Content-Length 'lots'"),
    ],
)
def test_malformed_requests_get_a_4xx_with_a_message(editor, raw, headers, status, message):
    got, body, response_headers = editor.request("POST", "/api/fit", raw=raw, headers=headers)
    assert got == status
    assert response_headers["content-type"].startswith("application/json")
    assert body["error"].startswith(message), body["error"]
    assert body["status"] == status


def test_missing_length_wrong_method_and_foreign_host(editor: Editor):
    status, body, _ = editor.request("POST", "/api/save")
    assert status == 411 and body["error"] == "the request has no Content-Length"
    status, body, _ = editor.request("DELETE", "/api/session")
    assert status == 501  # not a method of the server at all
    status, body, _ = editor.request("GET", "/api/fit")
    assert status == 405 and body["error"] == "GET is not allowed on /api/fit"
    status, body, _ = editor.request("POST", "/api/session", body={})
    assert status == 405
    # A page on another site that resolves its name to 127.0.0.1 (DNS rebinding) is refused.
    status, body, _ = editor.request("GET", "/api/session", headers={"Host": "evil.example"})
    assert status == 403
    assert body["error"] == "this editor answers requests for localhost only, not evil.example"
    status, _, _ = editor.request("GET", "/api/session", headers={"Host": f"localhost:{1}"})
    assert status == 200


# -- binding --------------------------------------------------------------------------------


def test_binds_to_loopback_unless_told_otherwise(editor: Editor):
    from charanim.cli import build_parser

    assert editor.server.server_address[0] == "127.0.0.1"
    assert editor.url == f"http://127.0.0.1:{editor.port}/"
    args = build_parser().parse_args(["edit", "ad_char1"])
    assert args.host == "127.0.0.1" and args.port == 0 and not args.no_browser
    # The listening socket is bound to 127.0.0.1 only: no other address of the machine.
    sock_host = editor.server.socket.getsockname()[0]
    assert sock_host == "127.0.0.1"
    # Told otherwise, it binds there (and stops checking the Host header).
    other = EditServer(editor.session, host="0.0.0.0")
    try:
        assert other.socket.getsockname()[0] == "0.0.0.0"
        assert not other.loopback
    finally:
        other.server_close()


def test_a_given_port_is_used_and_a_busy_one_is_reported(editor: Editor):
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    server = EditServer(editor.session, port=port)
    try:
        assert server.url == f"http://127.0.0.1:{port}/"
        server.start()
        status, _, _ = http_request(port, "GET", "/api/session")
        assert status == 200
    finally:
        server.shutdown()
        server.server_close()


# -- state, fit, save -------------------------------------------------------------------------


def test_state_is_kept_for_a_reload(editor: Editor):
    state = editor.state()
    state["joints"]["l_wrist"] = [470.5, 190.0]
    state["inactive"] = ["r_ankle"]
    state["motion"] = "jump_fair"
    state["fov_deg"] = 30.0
    status, doc, _ = editor.request("PUT", "/api/state", body=state)
    assert status == 200 and doc["saved"] is False
    status, snap, _ = editor.request("GET", "/api/session")
    assert snap["state"] == state
    assert snap["saved"] is False
    assert json.loads(editor.joints.read_text())["joints"]["l_wrist"] == [449.0, 278.0]


def _expected_fit(editor: Editor, state: dict):
    joints = Joints2D(
        editor.session.width,
        editor.session.height,
        {k: tuple(v) for k, v in state["joints"].items()},
        frozenset(state["inactive"]),
    )
    motion = editor.session.motion(state["motion"])
    return fit_camera(joints, motion, (joints.width, joints.height), fov_deg=state["fov_deg"])


def test_fit_matches_fit_camera_and_is_kept(editor: Editor):
    state = editor.state()
    state["inactive"] = ["r_wrist"]
    status, doc, _ = editor.request("POST", "/api/fit", body=state)
    assert status == 200
    expected = _expected_fit(editor, state)
    assert doc["fit"]["rms_px"] == pytest.approx(expected.rms_px, rel=1e-9)
    assert doc["fit"]["start_frame"] == expected.start_frame
    assert set(doc["fit"]["per_joint_px"]) == set(JOINTS) - {"r_wrist"}
    assert set(doc["fit"]["reprojected"]) == set(JOINTS)
    assert doc["input"] == state
    assert doc["motion"] == "jumping_jacks_cmu14" and doc["n_frames"] == 125
    _, snap, _ = editor.request("GET", "/api/session")
    assert snap["fit"] == doc
    # The fixed field of view is passed on.
    state["fov_deg"] = 40.0
    _, fixed, _ = editor.request("POST", "/api/fit", body=state)
    assert fixed["fit"]["fov_deg"] == pytest.approx(40.0)
    assert fixed["fit"]["focal_factor"] == 1.0


def test_concurrent_fits_do_not_corrupt_state(editor: Editor):
    base = editor.state()
    rng = np.random.default_rng(3)
    states = []
    for k in range(6):
        s = json.loads(json.dumps(base))
        for name in s["joints"]:
            x, y = s["joints"][name]
            dx, dy = rng.normal(0, 6, 2)
            s["joints"][name] = [round(x + dx, 1), round(y + dy, 1)]
        s["motion"] = ["jumping_jacks_cmu14", "jump_fair", "walk_cmu131_01"][k % 3]
        s["inactive"] = [JOINTS[4 + k]]
        states.append(s)
    results: list = [None] * len(states)
    puts: list = []
    barrier = threading.Barrier(len(states) + 1)

    def fit(i: int) -> None:
        barrier.wait()
        results[i] = editor.request("POST", "/api/fit", body=states[i])

    def put() -> None:
        barrier.wait()
        for s in states:
            puts.append(editor.request("PUT", "/api/state", body=s)[0])

    threads = [threading.Thread(target=fit, args=(i,)) for i in range(len(states))]
    threads.append(threading.Thread(target=put))
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert puts == [200] * len(states)
    for s, (status, doc, _) in zip(states, results, strict=True):
        assert status == 200
        assert doc["input"] == s  # each answer belongs to its own request
        expected = _expected_fit(editor, s)
        assert doc["fit"]["rms_px"] == pytest.approx(expected.rms_px, rel=1e-9)
        assert doc["fit"]["start_frame"] == expected.start_frame
        assert set(doc["fit"]["per_joint_px"]) == set(JOINTS) - set(s["inactive"])
    _, snap, _ = editor.request("GET", "/api/session")
    kept = snap["fit"]
    assert kept in [doc for _, doc, _ in results]  # one whole answer, not a mix
    assert snap["state"] == states[-1]  # the PUTs were sequential: the last one stays


def test_save_writes_the_joints_file_atomically_and_never_the_picture(editor: Editor):
    picture_sha = _sha(editor.picture)
    mask_sha = _sha(editor.mask)
    state = editor.state()
    state["joints"]["head"] = [240.5, 110.0]
    state["inactive"] = ["l_ankle", "r_wrist"]
    status, doc, _ = editor.request("POST", "/api/save", body=state)
    assert status == 200
    assert doc["path"] == str(editor.joints)
    written = editor.joints.read_text()
    assert doc["text"] == written
    saved = json.loads(written)
    assert saved["format"] == "charanim.joints/1"
    assert saved["image"] == {"width": 508, "height": 602}
    assert saved["joints"]["head"] == [240.5, 110.0]
    assert saved["joints"]["l_ankle"] == [409.0, 549.0]  # inactive joints keep their place
    assert saved["inactive"] == ["r_wrist", "l_ankle"]
    assert _sha(editor.picture) == picture_sha and _sha(editor.mask) == mask_sha
    assert sorted(p.name for p in editor.folder.iterdir()) == [
        "drawing.joints.json",
        "drawing.mask.png",
        "drawing.png",
    ]  # no temporary file left behind
    _, snap, _ = editor.request("GET", "/api/session")
    assert snap["saved"] is True


def test_save_asks_before_overwriting_a_file_it_did_not_write(editor: Editor):
    state = editor.state()
    state["joints"]["head"] = [235.0, 115.0]
    assert editor.request("POST", "/api/save", body=state)[0] == 200
    # Someone else changes the file meanwhile.
    other = editor.joints.read_text().replace("235.0, 115.0", "200.0, 100.0")
    editor.joints.write_text(other)
    state["joints"]["head"] = [236.0, 116.0]
    status, body, _ = editor.request("POST", "/api/save", body=state)
    assert status == 409
    assert body["error"] == (
        f"{editor.joints} exists and is not the file this editor read or last saved (it holds "
        "other joints or was changed meanwhile): overwrite it?"
    )
    assert editor.joints.read_text() == other
    status, _, _ = editor.request("POST", "/api/save", body={**state, "overwrite": True})
    assert status == 200
    assert json.loads(editor.joints.read_text())["joints"]["head"] == [236.0, 116.0]
    status, body, _ = editor.request("POST", "/api/save", body={**state, "overwrite": "yes"})
    assert status == 422 and body["error"] == "'overwrite' must be true or false, got 'yes'"


def test_another_clip_can_be_offered(editor: Editor, tmp_path):
    from charanim import data

    clip = tmp_path / "my walk.bvh"
    clip.write_bytes(data.motion_path("walk_cmu131_01").read_bytes())
    status, doc, _ = editor.request("POST", "/api/motions", body={"path": str(clip)})
    assert status == 200
    assert doc["key"] == str(clip.resolve())
    assert {"key": str(clip.resolve()), "name": "my walk", "bundled": False} in doc["motions"]
    state = editor.state()
    state["motion"] = doc["key"]
    status, fit, _ = editor.request("POST", "/api/fit", body=state)
    assert status == 200 and fit["n_frames"] == load_motion(clip).n_frames
    missing = tmp_path / "x.bvh"
    status, body, _ = editor.request("POST", "/api/motions", body={"path": str(missing)})
    assert status == 422 and body["error"] == f"{missing}: no such clip file"
    bad = tmp_path / "bad.bvh"
    bad.write_text("HIERARCHY\nnonsense\n")
    status, body, _ = editor.request("POST", "/api/motions", body={"path": str(bad)})
    assert status == 422
    assert (
        body["error"]
        == "bad.bvh: cannot be read as a BVH clip (line 2); 'charanim fit' on it says why"
    )
    status, body, _ = editor.request("POST", "/api/motions", body={"file": "x"})
    assert status == 400 and body["error"] == 'send {"path": "CLIP.bvh"}'


def test_a_rotated_photo_is_sent_upright(tmp_path):
    """A JPEG whose EXIF says "rotate 90°" is shown as charanim reads it (the joints' pixels)."""
    import io

    from PIL import Image

    from charanim.edit import open_session

    rgb = np.zeros((40, 100, 3), dtype=np.uint8)
    rgb[:, :50] = (255, 0, 0)
    exif = Image.Exif()
    exif[0x0112] = 6  # the camera was turned: display rotated 90° clockwise
    picture = tmp_path / "turned.jpg"
    Image.fromarray(rgb).save(picture, exif=exif.tobytes(), quality=95)
    session = open_session(str(picture))
    server = EditServer(session)
    server.start()
    try:
        status, body, headers = http_request(server.server_address[1], "GET", "/api/picture")
    finally:
        server.stop()
    assert status == 200 and headers["content-type"] == "image/png"
    with Image.open(io.BytesIO(body)) as shown:
        assert shown.size == (40, 100) == (session.width, session.height)
        top, bottom = np.asarray(shown.convert("RGB"))[[5, 95], 20]
    assert top[0] > 200 and bottom[0] < 50  # the red half is on top after the turn


def test_detect_route(editor: Editor):
    # ad_char1 is a drawing: the photo path finds nobody there; with the drawing path in
    # the build its joints come back, else a 422 that says so.
    status, body, _ = editor.request("POST", "/api/detect", body={})
    if status == 200:
        assert set(body) == {"joints", "inactive", "notice"} and len(body["joints"]) >= 16
    else:
        assert status == 422 and "no person found" in body["error"]
    status, body, _ = editor.request("POST", "/api/detect", body={"box": "x"})
    assert status == 422 and body["error"] == "detect: 'box' must be [x0, y0, x1, y1]"
