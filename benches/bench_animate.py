"""Animation per frame (paper §7): ASAP targets f', the prefactored solve and the render, at
720p and 1080p on wgpu (a GPU, or lavapipe) and the CPU rasteriser, on a prepared bundled
character; then the whole pipeline (deform + render + encode) against encoding the same
frames alone, in the same run. ``python benches/bench_animate.py`` or ``benches/run.py
animate``.
"""

from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from charanim import data
from charanim.animate import animate
from charanim.animate.targets import guard_targets
from charanim.errors import NumericalError
from charanim.motion import load_motion

SIZES = [(1280, 720), (1920, 1080)]
FRAMES = 64


def _character(name: str, motion):
    from charanim.adimport import is_ad_folder, prepare_ad_character
    from charanim.prepare import prepare_character

    folder = data.character_dir(name)
    if is_ad_folder(folder):
        return prepare_ad_character(folder, motion, progress=False)
    return prepare_character(
        data.character_picture(name), data.character_joints(name), motion, progress=False
    )


def _per_frame(fn, n: int, seconds: float = 1.5) -> float:
    fn()  # warm up
    count, start = 0, time.perf_counter()
    while (elapsed := time.perf_counter() - start) < seconds or count < 2:
        fn()
        count += 1
    return elapsed / (count * n)


def deform_table(char, motion) -> None:
    anim = animate(char, motion, frames=f"0:{FRAMES}", fps="clip")
    X = anim.poses
    b, tris = anim._builder, char.triangles
    rest = np.asarray(char.start_vertices)[tris]
    handles = anim.handle_targets(X)

    def targets():
        return guard_targets(b.project(b.lift(X))[:, tris], rest)

    f = targets()
    solver = anim._deformer()
    t_targets = _per_frame(targets, FRAMES)
    t_asap = _per_frame(lambda: solver.solve_many(handles, f), FRAMES)
    t_arap = _per_frame(lambda: solver.solve_many(handles), FRAMES)
    print(
        f"deform ({len(char.start_vertices)} vertices, {len(tris)} triangles, "
        f"{len(char.handle_indices)} handles, {FRAMES}-frame batches)"
    )
    print(f"  targets f' (lift + project + guard) {1e3 * t_targets:7.3f} ms/frame")
    print(f"  ASAP solve                          {1e3 * t_asap:7.3f} ms/frame")
    print(f"  ARAP solve (no targets)             {1e3 * t_arap:7.3f} ms/frame")
    print(f"  ASAP frame / ARAP frame             {(t_targets + t_asap) / t_arap:7.2f}x")


def _pick(v, z, i):
    return v[i], z[i]


def render_table(char, motion) -> None:
    print(f"{'size':>10} {'backend':>8} {'ms/frame':>9} {'vs cpu':>7}  device")
    for w, h in SIZES:
        times: dict[str, float] = {}
        infos: dict[str, str] = {}
        for backend in ("cpu", "gpu"):
            try:
                anim = animate(char, motion, frames="0:8", fps="clip", size=(w, h), backend=backend)
                vertices, lifted = anim.deform()
                z = anim._builder.depth(lifted)
                anim.draw(vertices[0], z[0])
            except NumericalError as exc:
                print(f"{w}x{h}: no {backend} backend: {exc}")
                continue
            counter = iter(range(10**9))
            times[backend] = _per_frame(
                lambda a=anim, v=vertices, z=z, k=counter: a.draw(*_pick(v, z, next(k) % 8)), 1
            )
            infos[backend] = anim._renderer.adapter_info
        for backend, t in times.items():
            print(
                f"{w:>5}x{h:<4} {backend:>8} {1e3 * t:9.2f} {times['cpu'] / t:6.2f}x  "
                f"{infos[backend]}"
            )


def pipeline_table(char, motion) -> None:
    from charanim.video import write_video

    n = 90
    with tempfile.TemporaryDirectory() as tmp:
        for suffix in (".mp4", "/"):
            anim = animate(char, motion, frames=f"0:{n}", fps="clip", in_place=True)
            out = str(Path(tmp) / f"pipe{suffix}")
            start = time.perf_counter()
            write_video(out, anim, fps=anim.fps)
            t_pipe = time.perf_counter() - start
            frames = list(anim)
            start = time.perf_counter()
            write_video(str(Path(tmp) / f"enc{suffix}"), frames, fps=anim.fps)
            t_enc = time.perf_counter() - start
            w, h = anim.size
            kind = "PNG frames" if suffix == "/" else "MP4"
            print(
                f"pipeline {kind:>10} {w}x{h}: {n / t_pipe:6.1f} frames/s, encoding alone "
                f"{n / t_enc:6.1f} frames/s -> animation costs {t_pipe / t_enc - 1:5.2f}x "
                "the encoding on top of it"
            )


def main(argv: list[str] | None = None) -> None:
    args = sys.argv[1:] if argv is None else argv
    name = args[0] if args else "photo_street_man_usgov"  # a real-size mesh (~1.6k vertices)
    motion = load_motion(data.motion_path(data.DEFAULT_MOTION))
    start = time.perf_counter()
    char = _character(name, motion)
    print(f"{name}: prepared in {time.perf_counter() - start:.1f} s")
    deform_table(char, motion)
    render_table(char, motion)
    pipeline_table(char, motion)


if __name__ == "__main__":
    main()
