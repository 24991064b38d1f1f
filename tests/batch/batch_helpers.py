"""What the batch tests share: small jobs and a check of every kind of output."""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
from PIL import Image

#: Three bundled characters (two drawings, one photo) and two clips, on short frame ranges.
CHARACTERS = ("ad_char1", "ad_char2", "photo_skier_coco785")
CLIPS = ("jumping_jacks_cmu14", "dab_fair")
FRAMES = "0:12"
SIZE = (160, 120)
# Both clips are at 30 fps, so frames 0:12 are 12 output frames.
N_FRAMES = 12

PARTIAL = re.compile(r"\A\.(?P<stem>.+)\.partial-(?P<pid>\d+)(-\d+)?(?P<suffix>\.\w+)?\Z")


def jobs_csv(folder: Path, kinds: tuple[str, ...] = (".gif", "", ".mp4"), frames: str = FRAMES):
    """A jobs CSV of every character with every clip; the outputs' kinds rotate through
    ``kinds`` (``""`` is a PNG folder)."""
    rows = ["picture,motion,output,frames,size"]
    k = 0
    outputs = []
    for char in CHARACTERS:
        for clip in CLIPS:
            name = f"{char}/{clip}{kinds[k % len(kinds)]}"
            k += 1
            outputs.append(name)
            rows.append(f"{char},{clip},{name},{frames},{SIZE[0]}x{SIZE[1]}")
    path = folder / "jobs.csv"
    path.write_text("\n".join(rows) + "\n")
    return path, outputs


def frames_of(path: Path) -> list[np.ndarray]:
    """Every frame of an output (MP4/WebM decoded, GIF frames, a PNG folder's files) as
    RGB(A) arrays."""
    if path.is_dir():
        return [np.asarray(Image.open(p)) for p in sorted(path.glob("frame_*.png"))]
    if path.suffix in (".mp4", ".webm"):
        import av

        with av.open(os.fspath(path)) as c:
            return [f.to_ndarray(format="rgb24") for f in c.decode(video=0)]
    with Image.open(path) as im:
        out = []
        for k in range(im.n_frames):
            im.seek(k)
            out.append(np.asarray(im.convert("RGBA")))
        return out


def check_output(path: Path, n_frames: int = N_FRAMES) -> None:
    """A complete output of a job: the size asked, the frames asked (a GIF may merge
    identical neighbours), readable to its end."""
    frames = frames_of(path)
    assert frames, path
    for f in frames:
        assert f.shape[:2] == (SIZE[1], SIZE[0]), (path, f.shape)
    if path.suffix == ".gif":
        assert 1 <= len(frames) <= n_frames, (path, len(frames))
    else:
        assert len(frames) == n_frames, (path, len(frames))


def partials(folder: Path) -> list[Path]:
    """The writers' temporaries anywhere under ``folder``."""
    return [p for p in folder.rglob(".*") if PARTIAL.match(p.name)]


def manifest(folder: Path) -> dict:
    return json.loads((folder / "batch.json").read_text())["jobs"]


def cli(*args: object, **kw) -> subprocess.Popen:
    """``python -m charanim ARGS`` in its own process group (its workers join it)."""
    return subprocess.Popen(
        [sys.executable, "-m", "charanim", *map(str, args)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
        **kw,
    )
