"""The editor end to end in a real browser: Playwright for Python driving Debian's Chromium,
headless, against a server on a copy of the bundled ad_char1.

Locally these tests skip when playwright or /usr/bin/chromium is missing; with ``CI`` set they
fail instead (CI installs both: ``make system-deps`` and the ``test`` extra).
"""

from __future__ import annotations

import hashlib
import json
import os
import subprocess
import time
from pathlib import Path

import numpy as np
import pytest
from edit_helpers import Editor

from charanim import data
from charanim.camera import fit_camera, project
from charanim.joints import Joints2D
from charanim.skeleton import JOINTS, MIRROR

CHROMIUM = Path(os.environ.get("CHARANIM_CHROMIUM", "/usr/bin/chromium"))


def _has_a_font() -> bool:
    """Whether fontconfig, which Chromium draws its text with, finds at least one font."""
    try:
        out = subprocess.run(["fc-list"], capture_output=True, text=True, timeout=60, check=False)
    except (OSError, subprocess.SubprocessError):
        return True  # no fc-list to ask: let Chromium try
    return bool(out.stdout.strip())


def _need_browser() -> None:
    reason = None
    try:
        import playwright.sync_api  # noqa: F401
    except ImportError:
        reason = "playwright is not installed (pip install playwright, or the test extra)"
    if reason is None and not CHROMIUM.is_file():
        reason = f"no Chromium at {CHROMIUM} (apt-get install chromium, or make system-deps)"
    if reason is None and not _has_a_font():
        # Chromium's page then dies at its first navigation ("Target page, context or
        # browser has been closed"), which says nothing of why.
        reason = (
            "no font for Chromium (fc-list lists none; apt-get install fonts-dejavu-core, or "
            "make system-deps)"
        )
    if reason is not None:
        if os.environ.get("CI"):
            pytest.fail(f"CI must run the browser tests: {reason}")
        pytest.skip(reason)


@pytest.fixture(scope="module")
def browser():
    _need_browser()
    from playwright.sync_api import sync_playwright

    with sync_playwright() as pw:
        b = pw.chromium.launch(executable_path=str(CHROMIUM), headless=True)
        try:
            yield b
        finally:
            b.close()


@pytest.fixture
def page(browser, editor: Editor):
    context = browser.new_context(viewport={"width": 1280, "height": 800}, has_touch=True)
    p = context.new_page()
    errors: list[str] = []
    p.on("pageerror", lambda e: errors.append(str(e)))
    # The browser logs every 4xx answer; a 409 is the server asking before an overwrite.
    expected = "Failed to load resource: the server responded with a status of 409"
    p.on(
        "console",
        lambda m: errors.append(m.text) if m.type == "error" and expected not in m.text else None,
    )
    p.goto(editor.url)
    p.evaluate("window.charanimEditor.ready")
    yield p
    context.close()
    assert errors == [], errors


def _sha(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _screen(page, x: float, y: float) -> tuple[float, float]:
    s = page.evaluate("([x, y]) => window.charanimEditor.toScreen(x, y)", [x, y])
    return s["x"], s["y"]


def _drag_joint(page, name: str, to: tuple[float, float]) -> None:
    """Press on the joint where it is drawn, move in steps, release over pixel ``to``."""
    jx, jy = page.evaluate(f"window.charanimEditor.state.joints[{json.dumps(name)}]")
    page.mouse.move(*_screen(page, jx, jy))
    page.mouse.down()
    page.mouse.move(*_screen(page, *to), steps=8)
    page.mouse.up()


def _state(page) -> dict:
    return page.evaluate("window.charanimEditor.state")


def _flush(page) -> None:
    page.evaluate("window.charanimEditor.flush()")


def _joints(state: dict) -> Joints2D:
    return Joints2D(
        508,
        602,
        {k: tuple(v) for k, v in state["joints"].items()},
        frozenset(state["inactive"]),
    )


def test_place_fit_save_and_reload(page, editor: Editor):
    picture_sha = _sha(editor.picture)
    start = _state(page)
    assert start["joints"]["l_wrist"] == [449.0, 278.0]  # from drawing.joints.json
    assert page.locator("g.joint").count() == 16
    assert page.locator("g.joint.left").count() == page.locator("g.joint.right").count() == 6
    assert page.locator("text.label.left", has_text="L wrist").count() == 1
    assert page.locator("text.label.right", has_text="R wrist").count() == 1

    # Drag the character's left wrist to pixel (470, 200).
    _drag_joint(page, "l_wrist", (470.0, 200.0))
    moved = _state(page)["joints"]["l_wrist"]
    assert moved == pytest.approx([470.0, 200.0], abs=0.15)
    drawn = page.get_attribute('g.joint[data-joint="l_wrist"]', "transform")
    assert drawn == f"translate({moved[0]:g} {moved[1]:g})"

    # Mark the right wrist inactive (its box in the joint list).
    page.uncheck('tr[data-joint="r_wrist"] input.active')
    assert "inactive" in page.get_attribute('g.joint[data-joint="r_wrist"]', "class")
    assert page.locator("text.label", has_text="R wrist (off)").count() == 1

    # Fit with a clip from the picker; the page shows what fit_camera finds.
    page.select_option("#motion", "jump_fair")
    page.click("#fit")
    page.wait_for_selector("#fit-result:not([hidden])")
    state = _state(page)
    assert state["inactive"] == ["r_wrist"] and state["motion"] == "jump_fair"
    expected = fit_camera(
        _joints(state), editor.session.motion("jump_fair"), (508, 602), fov_deg=None
    )
    assert page.text_content("#fit-rms") == f"{expected.rms_px:.2f}"
    assert f"RMS {expected.rms_px:.1f} px" in page.text_content("#caption")
    assert f"start frame {expected.start_frame} of 654" in page.text_content("#fit-details")
    # The overlay: the re-projected start pose and one error line per used joint.
    fitted = page.eval_on_selector_all(
        "#fit-layer circle[data-fit-joint]",
        "cs => cs.map(c => [c.dataset.fitJoint, +c.getAttribute('cx'), +c.getAttribute('cy')])",
    )
    assert sorted(n for n, _, _ in fitted) == sorted(JOINTS)
    for name, x, y in fitted:
        assert (x, y) == pytest.approx(expected.reprojected[name], abs=1e-6)
    errors = page.eval_on_selector_all("#fit-layer line.fit-error", "ls => ls.length")
    assert errors == len(expected.per_joint_px) == 15
    for name, px in expected.per_joint_px.items():
        assert page.text_content(f'tr[data-joint="{name}"] td.err') == f"{px:.1f}"
    assert page.text_content('tr[data-joint="r_wrist"] td.err') == ""
    assert page.is_hidden("#fit-stale") and page.is_hidden("#swap-hint")

    # Save: the joints file holds exactly the page's joints; the picture is untouched.
    page.click("#save")
    page.wait_for_function(
        "() => document.getElementById('save-status').textContent.startsWith('saved at')"
    )
    assert editor.joints.read_text() == _joints(state).to_json()
    saved = json.loads(editor.joints.read_text())
    assert saved["joints"]["l_wrist"] == pytest.approx([470.0, 200.0], abs=0.15)
    assert saved["inactive"] == ["r_wrist"]
    assert _sha(editor.picture) == picture_sha
    assert not page.title().startswith("•")

    # Reloading restores the session: joints, inactive, clip, the fit and its overlay.
    page.reload()
    page.evaluate("window.charanimEditor.ready")
    assert _state(page) == state
    assert page.input_value("#motion") == "jump_fair"
    assert not page.is_checked('tr[data-joint="r_wrist"] input.active')
    assert page.text_content("#fit-rms") == f"{expected.rms_px:.2f}"
    assert page.locator("#fit-layer circle[data-fit-joint]").count() == 16
    # ... and the undo history: undo the inactive mark, then the drag.
    page.click("#undo")
    assert _state(page)["inactive"] == []
    assert page.is_visible("#fit-stale")  # the overlay is now of other joints
    page.keyboard.press("Control+z")
    assert _state(page)["joints"]["l_wrist"] == [449.0, 278.0]
    assert page.title().startswith("•")
    page.keyboard.press("Control+Shift+z")
    assert _state(page)["joints"]["l_wrist"] == pytest.approx([470.0, 200.0], abs=0.15)
    _flush(page)
    assert editor.state() == _state(page)


def test_save_asks_before_overwriting_a_changed_file(page, editor: Editor):
    other = editor.joints.read_text().replace("[231.0, 119.0]", "[200.0, 100.0]")
    editor.joints.write_text(other)  # changed by someone else after the editor read it
    _drag_joint(page, "head", (240.0, 125.0))
    messages: list[str] = []

    def dismiss(dialog):
        messages.append(dialog.message)
        dialog.dismiss()

    page.once("dialog", dismiss)
    page.click("#save")
    page.wait_for_function(
        "() => document.getElementById('save-status').textContent === 'not saved'"
    )
    assert messages and messages[0].endswith("overwrite it?")
    assert str(editor.joints) in messages[0]
    assert editor.joints.read_text() == other

    page.once("dialog", lambda dialog: dialog.accept())
    page.click("#save")
    page.wait_for_function(
        "() => document.getElementById('save-status').textContent.startsWith('saved at')"
    )
    assert json.loads(editor.joints.read_text())["joints"]["head"] == pytest.approx(
        [240.0, 125.0], abs=0.15
    )


def test_zoom_pan_and_touch(page, editor: Editor):
    # The wheel zooms about the cursor: the pixel under it stays under it.
    x0, y0 = (round(v) for v in _screen(page, 300.0, 250.0))  # the browser rounds the wheel's
    px, py = page.evaluate(f"window.charanimEditor.toPicture({x0}, {y0})")
    page.mouse.move(x0, y0)
    page.mouse.wheel(0, -600)
    page.wait_for_function("() => document.getElementById('zoom-level').textContent !== '122%'")
    zoom = page.text_content("#zoom-level")
    assert int(zoom.rstrip("%")) > 150
    assert _screen(page, px, py) == pytest.approx((x0, y0), abs=0.01)
    # Dragging the picture (not a joint) pans it and moves no joint.
    before = _state(page)
    page.mouse.move(x0, y0 - 120)  # the head's top: no joint there
    assert page.evaluate(f"!document.elementFromPoint({x0}, {y0 - 120}).closest('g.joint')")
    page.mouse.down()
    page.mouse.move(x0 + 80, y0 - 60, steps=5)
    page.mouse.up()
    assert _screen(page, px, py) == pytest.approx((x0 + 80, y0 + 60), abs=0.01)
    assert _state(page) == before
    page.click("#zoom-reset")
    assert page.text_content("#zoom-level") == "122%"

    # A finger drags a joint (touch events, as a tablet sends them).
    cdp = page.context.new_cdp_session(page)
    jx, jy = before["joints"]["r_ankle"]
    sx, sy = _screen(page, jx, jy)
    tx, ty = _screen(page, 120.0, 570.0)
    cdp.send(
        "Input.dispatchTouchEvent", {"type": "touchStart", "touchPoints": [{"x": sx, "y": sy}]}
    )
    for k in range(1, 7):
        x, y = sx + (tx - sx) * k / 6, sy + (ty - sy) * k / 6
        cdp.send(
            "Input.dispatchTouchEvent", {"type": "touchMove", "touchPoints": [{"x": x, "y": y}]}
        )
    cdp.send("Input.dispatchTouchEvent", {"type": "touchEnd", "touchPoints": []})
    assert _state(page)["joints"]["r_ankle"] == pytest.approx([120.0, 570.0], abs=0.6)
    # Two fingers moving apart zoom in (a pinch), about their midpoint.
    cx, cy = _screen(page, 254.0, 80.0)  # above the head: no joint under the fingers
    zoom = page.text_content("#zoom-level")

    def fingers(kind: str, spread: float) -> None:
        points = [{"x": cx - spread, "y": cy, "id": 1}, {"x": cx + spread, "y": cy, "id": 2}]
        cdp.send("Input.dispatchTouchEvent", {"type": kind, "touchPoints": points})

    fingers("touchStart", 20)
    for k in range(1, 6):
        fingers("touchMove", 20 + 16 * k)
    cdp.send("Input.dispatchTouchEvent", {"type": "touchEnd", "touchPoints": []})
    assert int(page.text_content("#zoom-level").rstrip("%")) > 2 * int(zoom.rstrip("%"))
    assert _state(page)["joints"]["r_ankle"] == pytest.approx([120.0, 570.0], abs=0.6)
    page.click("#zoom-reset")
    # A double click marks a joint inactive and back.
    page.mouse.dblclick(*_screen(page, *before["joints"]["l_knee"]))
    assert _state(page)["inactive"] == ["l_knee"]
    page.mouse.dblclick(*_screen(page, *before["joints"]["l_knee"]))
    assert _state(page)["inactive"] == []


def test_swap_hint_and_fixed_field_of_view(page, editor: Editor):
    # A picture of a dab seen from the front, labelled from the viewer's side.
    motion = editor.session.motion("dab_fair")
    pose = motion.positions[160]
    centre = 0.5 * (pose.min(0) + pose.max(0))
    delta = 508 / (2 * np.tan(np.radians(22.5) / 2))
    eye = centre + np.array([0.0, 0.0, delta * np.ptp(pose[:, 1]) / (0.7 * 602)])
    R = np.array([[-1.0, 0, 0], [0, -1, 0], [0, 0, -1]])  # looking down -z, y down
    K = np.array([[delta, 0, 253.5], [0, delta, 300.5], [0, 0, 1]])
    x = project(K @ np.hstack([R, -(R @ eye)[:, None]]), pose)[list(MIRROR)]
    state = {
        "joints": {
            n: [round(float(p[0]), 1), round(float(p[1]), 1)]
            for n, p in zip(JOINTS, x, strict=True)
        },
        "inactive": [],
        "motion": "dab_fair",
        "fov_deg": None,
    }
    assert editor.request("PUT", "/api/state", body=state)[0] == 200
    page.reload()
    page.evaluate("window.charanimEditor.ready")
    page.click("#fit")
    page.wait_for_selector("#swap-hint:not([hidden])")
    before = page.evaluate("window.charanimEditor.fit.fit")
    hint = page.text_content("#swap-hint")
    assert f"({before['swapped_rms_px']:.1f} px vs {before['rms_px']:.1f} px)" in hint
    assert "fit much better with left and right swapped" in hint
    page.click("#swap-hint button")
    swapped = _state(page)
    for name, j in zip(JOINTS, MIRROR, strict=True):
        assert swapped["joints"][JOINTS[j]] == state["joints"][name]
    page.click("#fit")
    page.wait_for_function("() => !document.getElementById('fit-stale').checkVisibility()")
    assert page.is_hidden("#swap-hint")
    after = page.evaluate("window.charanimEditor.fit.fit")
    assert after["rms_px"] < 0.5 * before["rms_px"]
    assert after["rms_px"] == pytest.approx(before["swapped_rms_px"], rel=0.05)
    assert page.text_content("#fit-rms") == f"{after['rms_px']:.2f}"
    # The fixed field of view goes to the fit.
    page.check("#fov-fixed")
    page.fill("#fov", "40")
    page.press("#fov", "Enter")
    page.dispatch_event("#fov", "change")
    page.click("#fit")
    page.wait_for_function(
        "() => document.getElementById('fit-details').textContent.includes('40.0°')"
    )
    assert _state(page)["fov_deg"] == 40.0


def test_a_picture_without_joints_starts_from_a_standing_skeleton(page, editor: Editor):
    initial = editor.session.snapshot()["initial"]
    page.click("#reset")
    assert _state(page)["joints"] == initial
    # Shown where the server put it: a standing figure inside the drawing's mask.
    ys = {n: initial[n][1] for n in JOINTS}
    assert ys["head"] < ys["neck"] < ys["pelvis"] < ys["l_ankle"]
    assert initial["l_wrist"][0] > initial["r_wrist"][0]
    page.click("#undo")
    assert _state(page)["joints"]["l_wrist"] == [449.0, 278.0]


#: Longest wait for a preview to be made: a generous bound for a slow, fresh machine (cold
#: caches, software Vulkan), there only so that a stuck job fails the test instead of hanging.
PREVIEW_WAIT_S = 600.0


def _preview_failure(page, editor: Editor, requests: list[str], what: str) -> str:
    """Everything that tells why a preview did not show: the job, the page, the requests."""
    return (
        f"{what}\n  server's job: {editor.session.preview_status()}\n  page's status: "
        f"{page.text_content('#preview-status')!r}\n  last requests:\n    "
        + "\n    ".join(requests[-15:])
    )


def test_preview_plays_in_the_page(page, editor: Editor):
    """The page starts a preview, shows its progress, then plays the video.

    The test follows the job on the server, where it ends (done or failed), instead of
    waiting on an element that a failed or lost job never shows: once it waited 300 s for
    ``#preview-video`` on a fresh machine and said nothing more. Every wait is bounded, and a
    failure says what the server's job, the page and the last requests were.
    """
    from playwright.sync_api import TimeoutError as PlaywrightTimeout

    requests: list[str] = []
    editor.server.log = requests.append
    page.click("#preview")
    shown: list[str] = []
    t0 = time.monotonic()
    while True:
        status = editor.session.preview_status()
        shown.append(page.text_content("#preview-status") or "")
        if status is not None and status["step"] in ("done", "error"):
            break
        if time.monotonic() - t0 > PREVIEW_WAIT_S:
            pytest.fail(_preview_failure(page, editor, requests, "the preview never ended"))
        page.wait_for_timeout(200)  # (Playwright dispatches the page's events meanwhile)
    assert status["step"] == "done", _preview_failure(page, editor, requests, "it failed")
    assert any("preparing the character" in text for text in shown), shown
    try:
        page.wait_for_selector("#preview-video:not([hidden])", timeout=30_000)
        page.wait_for_function(
            "() => document.getElementById('preview-video').readyState >= 2", timeout=30_000
        )
    except PlaywrightTimeout:
        pytest.fail(
            _preview_failure(page, editor, requests, "the job is done but the page shows no video")
        )
    size = page.evaluate(
        "(() => { const v = document.getElementById('preview-video'); "
        "return [v.videoWidth, v.videoHeight, v.duration]; })()"
    )
    assert size[:2] == status["size"]
    assert size[2] == pytest.approx(status["frames"] / status["fps"], abs=0.2)
    # It plays: the time moves on.
    t0 = page.evaluate("document.getElementById('preview-video').currentTime")
    page.wait_for_function(
        f"() => document.getElementById('preview-video').currentTime > {t0} + 0.2", timeout=20_000
    )
    assert page.text_content("#preview-status").startswith(f"{status['frames']} frames")


def test_the_bundled_character_by_name(browser, tmp_path, monkeypatch):
    """``charanim edit ad_char1`` in an empty folder: the bundled joints, saved to the folder."""
    from charanim.edit import EditServer, open_session

    monkeypatch.chdir(tmp_path)
    session = open_session("ad_char1")
    server = EditServer(session)
    server.start()
    context = browser.new_context(viewport={"width": 1100, "height": 700})
    try:
        p = context.new_page()
        p.goto(server.url)
        p.evaluate("window.charanimEditor.ready")
        assert p.text_content("#joints-file") == str(tmp_path / "ad_char1.joints.json")
        p.click("#save")
        p.wait_for_function(
            "() => document.getElementById('save-status').textContent.startsWith('saved at')"
        )
    finally:
        context.close()
        server.stop()
    saved = tmp_path / "ad_char1.joints.json"
    assert (
        saved.read_text()
        == Joints2D.from_json(data.character_joints("ad_char1").read_text()).to_json()
    )
    # The folder holds only that file.
    assert [q.name for q in tmp_path.iterdir()] == ["ad_char1.joints.json"]
