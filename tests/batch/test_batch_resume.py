"""A batch killed midway (SIGTERM to its process group, workers included) and run again:
nothing finished is redone, and no partial file ever sits under a final name."""

from __future__ import annotations

import json
import os
import signal
import time

from batch_helpers import check_output, cli, jobs_csv, manifest, partials

# Long enough jobs (60 frames) that the kill lands while some are being written.
FRAMES = "0:60"
N = 60


def _wait_for(test, proc, timeout=300.0):
    t0 = time.monotonic()
    while not test():
        assert proc.poll() is None, proc.communicate()
        assert time.monotonic() - t0 < timeout, "the batch made no progress"
        time.sleep(0.02)


def _done(out):
    try:
        jobs = json.loads((out / "batch.json").read_text())["jobs"]
    except (OSError, ValueError):
        return {}
    return {o: e for o, e in jobs.items() if e.get("state") == "done"}


def test_a_killed_batch_resumes_without_redoing_finished_jobs(tmp_path):
    jobs, outputs = jobs_csv(tmp_path, kinds=(".mp4", ".gif", ""), frames=FRAMES)
    out = tmp_path / "out"
    args = ["batch", jobs, "-o", out, "--workers", "2", "--threads", "1", "--no-progress"]
    proc = cli(*args)
    try:
        # Killed once a job is done and another one is half-written.
        _wait_for(lambda: _done(out) and partials(out), proc)
    finally:
        os.killpg(proc.pid, signal.SIGTERM)
        proc.communicate(timeout=60)
    # charanim's own SIGTERM handler exits 128 + 15 after removing what it can (issue 16);
    # a process killed before it is installed dies of the signal.
    assert proc.returncode in (128 + signal.SIGTERM, -signal.SIGTERM)
    finished = _done(out)
    assert 1 <= len(finished) < len(outputs)
    # Whatever has a final name is a whole output, and only finished jobs have one.
    for output in outputs:
        if (out / output).exists():
            check_output(out / output, N)
    stamps = {o: os.stat(out / o).st_mtime_ns for o in finished}

    proc = cli(*args)
    stdout, stderr = proc.communicate(timeout=600)
    assert proc.returncode == 0, stderr
    assert f"batch: {len(outputs)} jobs: {len(outputs) - len(finished)} done, " in stdout
    assert f"{len(finished)} already done" in stdout
    after = manifest(out)
    for output in outputs:
        check_output(out / output, N)
        assert after[output]["state"] == "done"
    for output, entry in finished.items():  # not redone: same file, same record
        assert os.stat(out / output).st_mtime_ns == stamps[output]
        assert after[output] == entry
    assert partials(out) == []  # the killed writers' temporaries are cleaned up
