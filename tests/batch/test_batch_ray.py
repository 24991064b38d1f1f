"""The Ray engine on a local ``ray.init(num_cpus=2)``: the same outputs as the local engine,
and a worker killed mid-task still yields every output exactly once."""

from __future__ import annotations

import os
import signal
import threading
import time

import numpy as np
import pytest
from batch_helpers import PARTIAL, check_output, frames_of, jobs_csv, manifest, partials

import charanim

ray = pytest.importorskip("ray", reason="the Ray engine needs the extra charanim[ray]")


@pytest.fixture(scope="module")
def ray_session():
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    yield ray
    ray.shutdown()


def test_ray_makes_the_outputs_of_the_local_engine(ray_session, tmp_path):
    jobs, outputs = jobs_csv(tmp_path, kinds=(".gif", ""))
    local = charanim.batch(jobs, tmp_path / "local", workers=2, threads=1)
    remote = charanim.batch(jobs, tmp_path / "ray", engine="ray")
    # The tasks return the outputs' bytes and this process writes them.
    driver = charanim.batch(jobs, tmp_path / "driver", engine="ray", ray_outputs="driver")
    assert sorted(remote.done) == sorted(local.done) == sorted(outputs)
    assert sorted(driver.done) == sorted(outputs)
    by_local = manifest(tmp_path / "local")
    for folder in ("ray", "driver"):
        by_ray = manifest(tmp_path / folder)
        for output in outputs:
            check_output(tmp_path / folder / output)
            a = frames_of(tmp_path / "local" / output)
            b = frames_of(tmp_path / folder / output)
            assert len(a) == len(b)
            for fa, fb in zip(a, b, strict=True):
                np.testing.assert_array_equal(fa, fb)
            assert by_ray[output]["engine"] == "ray"
            assert by_ray[output]["key"] == by_local[output]["key"]
            assert by_ray[output]["bytes"] == by_local[output]["bytes"]
            preview = tmp_path / folder / by_ray[output]["preview"]
            assert (
                preview.read_bytes()
                == (tmp_path / "local" / by_local[output]["preview"]).read_bytes()
            )
            assert by_ray[output]["pid"] != os.getpid()  # made in a Ray worker
        # Ray's preparation goes through the object store, not the batch's character cache.
        assert not (tmp_path / folder / ".batch" / "characters").exists()
        assert partials(tmp_path / folder) == []
    again = charanim.batch(jobs, tmp_path / "ray", engine="ray")
    assert again.done == [] and sorted(again.skipped) == sorted(outputs)


def test_a_killed_ray_worker_still_yields_every_output_once(ray_session, tmp_path):
    jobs, outputs = jobs_csv(tmp_path, kinds=(".mp4",), frames="0:60")
    out = tmp_path / "out"
    result = {}
    run = threading.Thread(
        target=lambda: result.update(r=charanim.batch(jobs, out, engine="ray")), daemon=True
    )
    run.start()
    killed = None
    t0 = time.monotonic()
    while killed is None and run.is_alive() and time.monotonic() - t0 < 300:
        for p in partials(out):
            pid = int(PARTIAL.match(p.name)["pid"])
            if pid != os.getpid():
                os.kill(pid, signal.SIGKILL)  # the Ray worker writing that output
                killed = (pid, p)
                break
        time.sleep(0.01)
    run.join(600)
    assert killed is not None, "no job was caught being written"
    r = result["r"]
    assert sorted(r.done) == sorted(outputs) and r.failed == []
    entries = manifest(out)
    pid, partial = killed
    m = PARTIAL.match(partial.name)
    retried = (partial.parent / f"{m['stem']}{m['suffix']}").relative_to(out).as_posix()
    assert entries[retried]["pid"] != pid  # done again by another worker
    for output in outputs:
        check_output(out / output, 60)
        assert entries[output]["state"] == "done"
    assert partials(out) == []
    names = sorted(p.relative_to(out).as_posix() for p in out.rglob("*.mp4"))
    assert names == sorted(outputs)  # each output once, nothing else
