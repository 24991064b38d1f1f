"""The preview: a real character prepared and animated in a worker thread, its status polled
and its video served, as the page does."""

from __future__ import annotations

import io
import itertools
import time

import av
import numpy as np
from edit_helpers import Editor

from charanim.edit import preview


def _poll(editor: Editor, guard_s: float = 300.0) -> list[dict]:
    """Poll like the page until the job ends (the guard only stops a hung test)."""
    seen = []
    end = time.monotonic() + guard_s
    while time.monotonic() < end:
        status, doc, _ = editor.request("GET", "/api/preview")
        assert status == 200
        seen.append(doc["preview"])
        if doc["preview"]["step"] in ("done", "error"):
            return seen
        time.sleep(0.2)
    raise AssertionError(f"the preview did not finish: {seen[-1]}")


def test_preview_prepares_animates_and_serves_a_video(editor: Editor):
    before = editor.joints.read_bytes()
    status, doc, _ = editor.request("GET", "/api/preview/video")
    assert status == 404 and doc["error"] == "no finished preview"
    state = editor.state()
    state["motion"] = "jumping_jacks_cmu14"
    status, doc, _ = editor.request("POST", "/api/preview", body=state)
    assert status == 202
    assert doc["preview"]["number"] == 1
    assert doc["preview"]["step"] in ("queued", "prepare")
    # One at a time.
    status, busy, _ = editor.request("POST", "/api/preview", body=state)
    if status != 202:  # (unless the first was already done, on a fast machine)
        assert status == 409
        assert busy["error"] == "a preview is being made already: wait for it to finish"
    seen = _poll(editor)
    final = seen[-1]
    assert final["step"] == "done", final
    assert "preparing the character" in preview.STEPS["prepare"]
    assert {s["step"] for s in seen} <= {"queued", "prepare", "animate", "done"}
    n = final["number"]
    assert final["video"] == f"/api/preview/video?n={n}"
    status, video, headers = editor.request("GET", final["video"])
    assert status == 200 and headers["content-type"] == "video/webm"
    with av.open(io.BytesIO(video)) as container:
        frames = [f.to_ndarray(format="rgb24") for f in container.decode(video=0)]
    assert len(frames) == final["frames"]
    # The first seconds of the clip at the preview's rate and size.
    motion = editor.session.motion("jumping_jacks_cmu14")
    seconds = min(preview.SECONDS, motion.n_frames / motion.fps)
    assert abs(len(frames) - seconds * final["fps"]) <= 2
    h, w = frames[0].shape[:2]
    assert [w, h] == final["size"] and max(w, h) <= preview.MAX_SIDE
    assert abs(w / h - 508 / 602) < 0.02
    # The character moves: frames differ, and not only by encoder noise.
    diffs = [np.abs(a.astype(int) - b.astype(int)).mean() for a, b in itertools.pairwise(frames)]
    assert max(diffs) > 1.0
    first, mid = frames[0].astype(int), frames[len(frames) // 2].astype(int)
    assert np.abs(first - mid).mean() > 2.0
    # The drawing's dark purple lines are in the picture, not a blank frame.
    assert (frames[0].sum(axis=2) < 300).mean() > 0.01
    # Nothing was written beside the picture.
    assert editor.joints.read_bytes() == before


def test_a_failing_preview_reports_why(editor: Editor):
    state = editor.state()
    # Three active joints: preparing starts with the camera fit, which needs four.
    state["inactive"] = [n for n in state["joints"] if n not in ("pelvis", "neck", "head")]
    status, _, _ = editor.request("POST", "/api/preview", body=state)
    assert status == 202
    final = _poll(editor)[-1]
    assert final["step"] == "error"
    assert final["error"] and final["message"] == final["error"]
    assert final["error"].startswith("joints_2d: need at least 4 usable joints")
    status, _, _ = editor.request("GET", "/api/preview/video")
    assert status == 404
