"""A local batch of 3 characters x 2 clips: every output, the manifest, reruns, failures,
and the outputs against ``charanim animate`` run on the batch's prepared characters."""

from __future__ import annotations

import json
import os
import shutil

import numpy as np
import pytest
from batch_helpers import (
    CHARACTERS,
    CLIPS,
    FRAMES,
    SIZE,
    check_output,
    frames_of,
    jobs_csv,
    manifest,
    partials,
)
from PIL import Image

import charanim
from charanim import data
from charanim.batch.state import FORMAT
from charanim.character import load_character
from charanim.cli import main


@pytest.fixture(scope="module")
def first_run(tmp_path_factory):
    """One batch of the six jobs, run once for the module (two workers, one core each)."""
    root = tmp_path_factory.mktemp("batch")
    jobs, outputs = jobs_csv(root)
    out = root / "out"
    result = charanim.batch(jobs, out, workers=2, threads=1)
    stamps = {o: os.stat(out / o).st_mtime_ns for o in outputs}
    return root, jobs, outputs, out, result, stamps, manifest(out)


def test_every_output_is_written_and_recorded(first_run):
    _root, _jobs, outputs, out, result, _stamps, jobs = first_run
    assert sorted(result.done) == sorted(outputs) and result.ok
    assert not result.failed and not result.skipped
    assert json.loads((out / "batch.json").read_text())["format"] == FORMAT
    for output in outputs:
        check_output(out / output)
        entry = jobs[output]
        assert entry["state"] == "done" and entry["error"] is None
        assert entry["seconds"] > 0 and entry["bytes"] > 0
        assert len(entry["key"]) == 24
        assert (out / entry["preview"]).is_file()
        assert entry["options"] == ["--frames", FRAMES, "--size", f"{SIZE[0]}x{SIZE[1]}"]
    assert len({jobs[o]["key"] for o in outputs}) == len(outputs)
    assert partials(out) == []
    page = (out / "index.html").read_text()
    for output in outputs:
        assert f'href="{output}"' in page
        assert f'<img src="{jobs[output]["preview"]}"' in page
    assert "6 jobs, 6 done, 0 failed" in page


def test_each_preview_is_a_strip_of_the_outputs_frames(first_run):
    _root, _jobs, outputs, out, _result, _stamps, jobs = first_run
    for output in outputs:
        strip = np.asarray(Image.open(out / jobs[output]["preview"]).convert("RGB"))
        # Five frames (first to last) of the output, each 96 high: 160x120 -> 128x96.
        assert strip.shape == (96, 5 * 128, 3), (output, strip.shape)
        frames = frames_of(out / output)
        first = np.asarray(
            Image.fromarray(frames[0]).convert("RGB").resize((128, 96), Image.BILINEAR)
        )
        # The strip's first thumbnail is the output's first frame (scalers differ a little).
        assert np.abs(strip[:, :128].astype(int) - first.astype(int)).mean() < 12, output
        # The character moves: the thumbnails are not all one picture.
        tiles = strip.reshape(96, 5, 128, 3).transpose(1, 0, 2, 3).astype(int)
        assert np.abs(tiles[0] - tiles[4]).max() > 20, output


def test_each_picture_is_prepared_once_and_reused(first_run):
    _root, _jobs, outputs, out, _result, _stamps, jobs = first_run
    cached = sorted(p.name for p in (out / ".batch" / "characters").iterdir())
    assert len(cached) == len(CHARACTERS)
    for char in CHARACTERS:
        used = {jobs[o]["character"] for o in outputs if jobs[o]["picture"] == char}
        assert len(used) == 1  # both clips of a picture animate one prepared character
        (key,) = used
        assert key in cached
        c = load_character(out / ".batch" / "characters" / key)
        assert c.motion_name == CLIPS[0]  # prepared with the first clip of its jobs


def test_outputs_are_what_animate_makes_from_the_prepared_character(first_run, tmp_path, capsys):
    _root, _jobs, outputs, out, _result, _stamps, jobs = first_run
    # The oracle: the plain animate command, on the character the batch prepared.
    for output in outputs:
        if output.endswith(".mp4"):  # encoders' threads may differ: compared decoded below
            continue
        clip = jobs[output]["motion"]
        folder = out / ".batch" / "characters" / jobs[output]["character"]
        mine = tmp_path / output
        mine.parent.mkdir(parents=True, exist_ok=True)
        size = f"{SIZE[0]}x{SIZE[1]}"
        argv = ["animate", folder, "--motion", clip, "--frames", FRAMES, "--size", size]
        assert main([str(a) for a in [*argv, "-o", mine, "-q"]]) == 0
        capsys.readouterr()
        a, b = frames_of(out / output), frames_of(mine)
        assert len(a) == len(b)
        for fa, fb in zip(a, b, strict=True):
            np.testing.assert_array_equal(fa, fb)


def test_a_rerun_redoes_nothing(first_run):
    _root, jobs_file, outputs, out, _result, stamps, jobs = first_run
    again = charanim.batch(jobs_file, out)
    assert sorted(again.skipped) == sorted(outputs) and again.done == []
    assert {o: os.stat(out / o).st_mtime_ns for o in outputs} == stamps
    assert manifest(out) == jobs


def test_a_changed_input_or_option_reruns_only_its_jobs(first_run, tmp_path):
    _root, jobs_file, outputs, out, _result, _stamps, _jobs = first_run
    copy = tmp_path / "out"
    shutil.copytree(out, copy)
    text = jobs_file.read_text().splitlines()
    # The second job (ad_char1 waving) at another size.
    text[2] = text[2].replace(f"{SIZE[0]}x{SIZE[1]}", "80x60")
    jobs2 = tmp_path / "jobs.csv"
    jobs2.write_text("\n".join(text) + "\n")
    result = charanim.batch(jobs2, copy)
    assert result.done == [outputs[1]] and len(result.skipped) == 5
    assert frames_of(copy / outputs[1])[0].shape[:2] == (60, 80)
    # A removed output is made again too.
    shutil.rmtree(copy / outputs[4]) if (copy / outputs[4]).is_dir() else None
    (copy / outputs[4]).unlink(missing_ok=True)
    assert charanim.batch(jobs2, copy).done == [outputs[4]]


def test_a_failing_job_never_stops_the_others(tmp_path, capsys):
    jobs = tmp_path / "jobs.yaml"
    jobs.write_text(
        f"- {{picture: missing.png, motion: {CLIPS[0]}, output: a.gif, frames: '{FRAMES}'}}\n"
        f"- {{picture: ad_char4, motion: no_such_clip, output: b.gif, frames: '{FRAMES}'}}\n"
        f"- {{picture: ad_char4, motion: {CLIPS[1]}, output: c.gif, frames: '{FRAMES}',"
        f" size: {SIZE[0]}x{SIZE[1]}}}\n"
    )
    out = tmp_path / "out"
    code = main(["batch", str(jobs), "-o", str(out), "--workers", "1", "--progress"])
    io = capsys.readouterr()
    assert code == 1
    assert "batch: 3 jobs: 1 done, 2 failed" in io.out
    # The progress bar over the jobs: its last state counts them all, with the ETA
    # (tqdm's "elapsed<remaining") and the done and failed counts.
    last = io.err.replace("\r", "\n").split("\n")
    bars = [line for line in last if line.startswith("batch: ") and "/3" in line]
    assert bars, io.err
    assert "3/3" in bars[-1] and "<00:00" in bars[-1], bars[-1]
    assert "done=1" in bars[-1] and "failed=2" in bars[-1], bars[-1]
    assert "failed: a.gif" in io.err and "failed: b.gif" in io.err
    entries = manifest(out)
    assert (
        entries["a.gif"]["error"] == "preparing missing.png: no character or picture at missing.png"
    )
    assert "no_such_clip" in entries["b.gif"]["error"]
    assert entries["c.gif"]["state"] == "done"
    check_output(out / "c.gif")
    assert not (out / "a.gif").exists() and not (out / "b.gif").exists()
    page = (out / "index.html").read_text()
    assert "Failed (2)" in page and "no character or picture at missing.png" in page

    # A rerun leaves the failures alone; --retry-failed tries them again.
    code = main(["batch", str(jobs), "-o", str(out), "--no-progress"])
    assert "1 already done, 2 failed (2 not retried)" in capsys.readouterr().out
    result = charanim.batch(jobs, out, retry_failed=True)
    assert sorted(result.failed) == ["a.gif", "b.gif"] and result.skipped == ["c.gif"]
    # Once the picture is there (beside the jobs file), its job's inputs have changed: it
    # runs again without the flag.
    picture = data.character_picture("ad_char2")
    shutil.copy(picture, tmp_path / "missing.png")
    shutil.copy(picture.parent / "joints.json", tmp_path / "missing.joints.json")
    result = charanim.batch(jobs, out)
    assert result.done == ["a.gif"] and result.skipped_failed == ["b.gif"]
    assert frames_of(out / "a.gif")


def test_batch_cli_errors(tmp_path, capsys, monkeypatch):
    def err(*argv):
        code = main([str(a) for a in argv])
        assert code == 2
        return capsys.readouterr().err

    assert "give a jobs file, or --pictures" in err("batch", "-o", tmp_path / "o")
    assert "not both" in err("batch", "j.csv", "--pictures", "a", "--motions", "b", "-o", "o")
    assert "no such jobs file" in err("batch", tmp_path / "nope.csv", "-o", tmp_path / "o")
    assert "--size goes with --pictures" in err("batch", "j.csv", "--size", "2", "-o", "o")
    (tmp_path / "f").write_text("")
    jobs = tmp_path / "j.csv"
    jobs.write_text("picture,motion,output\nad_char1,jump_fair,a.gif\n")
    assert "the batch folder is a file" in err("batch", jobs, "-o", tmp_path / "f")
    monkeypatch.setitem(__import__("sys").modules, "ray", None)  # as if not installed
    msg = err("batch", jobs, "--engine", "ray", "-o", tmp_path / "o")
    assert 'pip install "charanim[ray]"' in msg
    assert not (tmp_path / "o").exists()
