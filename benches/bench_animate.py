"""Animation per frame (paper §7): ASAP targets f', the prefactored solve and the render, at
720p and 1080p on wgpu (a GPU, or lavapipe), the fast CPU rasteriser and the reference one,
on a prepared bundled character; then the whole pipeline (deform + render + encode) against
encoding the same frames alone, in the same run. ``python benches/bench_animate.py`` or
``benches/run.py animate``.

``python benches/bench_animate.py peer [RUNS]`` times ``charanim animate`` on
AnimatedDrawings' char1 drawing and zombie clip in fresh processes, from the picture and
from a prepared folder, against the peer's 52 s.

``python benches/bench_animate.py quality [CHARACTER ...] [CLIP ...] [--strips DIR]``
measures instead how well the deformed meshes hold together, ASAP against ARAP, for the
bundled characters (prepared once with ``prepare_character`` and cached in
``/tmp/charanim_quality``; delete it after the shapes change) and three clips, played in
place: the fraction of folded triangles (signed area against ``T_o``'s <= 0) as the
deformer leaves them (``raw%``, counted with the untangler's threshold of 1e-3 of the rest
area) and after :class:`charanim.deform.Untangler` (``fold%``, what is drawn), which
targets the guard kept (inflated / flat / rest triangle), the area ratio against ``T_o``
(min, median, 99th percentile, max) and the mean edge-length distortion
``mean |l / l_o - 1|``. ``--strips DIR`` also writes six frames of each side by side;
``--keep-heading`` takes the clips' slow turns out (as the demo does).
"""

from __future__ import annotations

import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from charanim import data
from charanim.animate import animate
from charanim.animate.targets import guard_choice, guard_targets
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
    print(f"{'size':>10} {'backend':>9} {'ms/frame':>9} {'vs ref':>7}  device")
    for w, h in SIZES:
        times: dict[str, float] = {}
        infos: dict[str, str] = {}
        for backend in ("reference", "cpu", "gpu"):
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
                f"{w:>5}x{h:<4} {backend:>9} {1e3 * t:9.2f} {times['reference'] / t:6.2f}x  "
                f"{infos[backend]}"
            )


def pipeline_table(char, motion, runs: int = 9) -> None:
    """The whole pipeline against encoding the same frames alone, in the same run: from RGBA
    frames (what a script holding frames pays) and from the renderer's yuv420p planes (the
    encoder's own input, the floor). MP4: 600 frames of the zombie walk (kept heading, in
    place), so that the rates are the steady ones and not the start-up's (opening the
    encoder, the first chunk's deformation), in ``runs`` alternating runs, medians; PNG
    frames: 90 frames of ``motion``, once."""
    zombie = load_motion(data.motion_path("zombie_walk_fair"))
    with tempfile.TemporaryDirectory() as tmp:
        for suffix, clip, n, reps in ((".mp4", zombie, 600, runs), ("/", motion, 90, 1)):
            anim = animate(
                char, clip, frames=f"0:{n}", fps="clip", in_place=True, keep_heading=True
            )
            _pipeline_rows(anim, suffix, reps, Path(tmp))


def _pipeline_rows(anim, suffix: str, reps: int, tmp: Path) -> None:
    import statistics

    from charanim.video import write_video

    alone = {"RGBA": list(anim)}
    if suffix == ".mp4":
        alone["yuv420p"] = _Planes(list(anim.yuv420p_frames()), anim.size)
    times: dict[str, list[tuple[float, float]]] = {"pipe": [], **{k: [] for k in alone}}
    for _ in range(reps):
        times["pipe"].append(_timed(write_video, str(tmp / f"pipe{suffix}"), anim, anim.fps))
        for form, frames in alone.items():
            out = str(tmp / f"enc{form}{suffix}")
            times[form].append(_timed(write_video, out, frames, anim.fps))
    n = len(anim)
    w, h = anim.size
    kind = "PNG frames" if suffix == "/" else "MP4"

    def med(key: str, k: int) -> float:
        return statistics.median(t[k] for t in times[key]) / n

    affinity = getattr(os, "sched_getaffinity", None)
    cores = len(affinity(0)) if affinity else os.cpu_count() or 1
    for form in alone:
        ratios = [p[0] / e[0] for p, e in zip(times["pipe"], times[form], strict=True)]
        # The best the pipeline could do with the CPU it spends: all cores busy all the time
        # (and never faster than the encoder alone).
        bound = max(med("pipe", 1) / cores, med(form, 0)) / med(form, 0)
        # What 1.5x leaves the rest (deformation, drawing, hand-offs) on these cores, at most.
        rest = med("pipe", 1) - med(form, 1)
        budget = 1.5 * med(form, 0) * cores - med(form, 1)
        # CPU time (all threads) too: on a busy machine the wall-clock ratio measures the
        # other load as much as the pipeline.
        print(
            f"pipeline {kind:>10} {w}x{h}, {n} frames x {reps}: {1 / med('pipe', 0):6.1f} "
            f"frames/s; encoding the {form} frames alone {1 / med(form, 0):6.1f} frames/s -> "
            f"{statistics.median(ratios):4.2f}x ({min(ratios):.2f}-{max(ratios):.2f}; CPU "
            f"{1e3 * med('pipe', 1):.2f} vs {1e3 * med(form, 1):.2f} ms a frame; that CPU on "
            f"{cores} cores allows no better than {bound:4.2f}x; the rest takes "
            f"{1e3 * rest:.2f} ms of CPU a frame, 1.5x would leave it {1e3 * budget:.2f})"
        )


def _timed(write_video, out: str, frames, fps: float) -> tuple[float, float]:
    start, cpu = time.perf_counter(), time.process_time()
    write_video(out, frames, fps=fps)
    return time.perf_counter() - start, time.process_time() - cpu


class _Planes:
    """yuv420p planes held in memory, handed to ``write_video`` as they are."""

    def __init__(self, planes: list, size: tuple[int, int]) -> None:
        self.planes, self.size = planes, size

    def __len__(self) -> int:
        return len(self.planes)

    def __iter__(self):
        raise TypeError("planes are not RGBA frames")

    def yuv420p_frames(self):
        return iter(self.planes)


#: AnimatedDrawings on this kind of machine (2 cores, headless OSMesa, mp4v): its char1
#: drawing with its zombie clip, 779 frames at 500x500, from the issue (not rerun here).
PEER_SECONDS = 52.0
PEER_COMMAND = ["--motion", "zombie_walk_fair", "--in-place", "--keep-heading"]


def peer_table(runs: int = 3) -> None:
    """``charanim animate`` on AnimatedDrawings' own drawing and clip, as a user runs it (a
    fresh process each time): from the picture (preparation included) and from a prepared
    folder; medians of ``runs`` runs against the peer's 52 s."""
    import os
    import statistics
    import subprocess

    # As an installed package runs: with its bytecode cached (this machine's environment sets
    # PYTHONDONTWRITEBYTECODE, which would recompile every module in every run).
    env = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp) / "char1"
        cli = [sys.executable, "-m", "charanim"]
        subprocess.run(
            [*cli, "prepare", "ad_char1", "--motion", "zombie_walk_fair", "-o", str(folder)],
            check=True,
            capture_output=True,
            env=env,
        )
        for label, source in (("from the picture", "ad_char1"), ("prepared folder", str(folder))):
            times = []
            for k in range(runs):
                out = Path(tmp) / f"z{k}.mp4"
                start = time.perf_counter()
                subprocess.run(
                    [*cli, "animate", source, *PEER_COMMAND, "-o", str(out), "-q"],
                    check=True,
                    capture_output=True,
                    env=env,
                )
                times.append(time.perf_counter() - start)
            t = statistics.median(times)
            print(
                f"zombie walk, 779 frames, {label:>16}: median {t:5.2f} s of {runs} "
                f"({', '.join(f'{x:.2f}' for x in times)}) -> {PEER_SECONDS / t:4.1f}x faster "
                f"than AnimatedDrawings' {PEER_SECONDS:.0f} s"
            )


QUALITY_CHARACTERS = [
    "ad_char1",
    "ad_char2",
    "ad_char4",
    "photo_skier_coco785",
    "photo_street_man_usgov",
]
QUALITY_CLIPS = ["zombie_walk_fair", "jumping_jacks_cmu14", "dance_rokoko_jesse"]
CACHE = Path(tempfile.gettempdir()) / "charanim_quality"


def prepared(name: str):
    """The bundled character ``name`` prepared with the default clip, cached on disk."""
    from charanim.character import load_character, save_character
    from charanim.prepare import prepare_character

    folder = CACHE / name
    if folder.is_dir():
        return load_character(folder)
    motion = load_motion(data.motion_path(data.DEFAULT_MOTION))
    mask = data.character_dir(name) / "mask.png"
    char = prepare_character(
        data.character_picture(name),
        data.character_joints(name),
        motion,
        mask=mask if mask.is_file() else None,
        progress=False,
    )
    CACHE.mkdir(parents=True, exist_ok=True)
    save_character(char, folder, overwrite=True)
    return char


def _area(p):
    e1, e2 = p[..., 1, :] - p[..., 0, :], p[..., 2, :] - p[..., 0, :]
    return e1[..., 0] * e2[..., 1] - e1[..., 1] * e2[..., 0]


def mesh_quality(anim) -> dict[str, float]:
    """Fold, guard, area and edge figures of one animation (see the module docstring)."""
    c = anim.character
    tris = np.asarray(c.triangles)
    rest = np.asarray(c.start_vertices)[tris]
    D = anim.meshes().vertices[:, tris]
    ratio = _area(D) / _area(rest)
    e = np.array([[0, 1], [1, 2], [2, 0]])
    l0 = np.linalg.norm(rest[:, e[:, 1]] - rest[:, e[:, 0]], axis=-1)
    length = np.linalg.norm(D[:, :, e[:, 1]] - D[:, :, e[:, 0]], axis=-1)
    before = np.array([b for b, _ in anim.fold_stats.values()], dtype=np.float64)
    out = {
        "raw": float(before.sum() / ratio.size) if len(before) else float((ratio <= 0).mean()),
        "folded": float((ratio <= 0).mean()),
        "min": float(ratio.min()),
        "median": float(np.median(ratio)),
        "p99": float(np.quantile(ratio, 0.99)),
        "max": float(ratio.max()),
        "edge": float(np.abs(length / l0 - 1).mean()),
    }
    if anim.deformer == "asap":
        b, X = anim._builder, anim.poses
        lifted = b.lift(X)
        expected = (anim._start_depth / b.depth(lifted)[:, tris].mean(axis=-1)) ** 2
        choice = guard_choice(
            b.project(lifted)[:, tris],
            rest,
            b.project(b.lift(X, flat=True))[:, tris],
            expected=expected,
        )
        out["flat"], out["rest"] = float((choice == 1).mean()), float((choice == 2).mean())
    return out


def strip(anim, path: Path, n: int = 6, height: int = 220, label: str = "") -> Path:
    """``n`` frames side by side, cropped to the character, each ``height`` pixels high and
    labelled with ``label`` and its clip frame."""
    from PIL import Image, ImageDraw

    idx = np.linspace(0, anim.n_frames - 1, n).round().astype(int)
    vertices, lifted = anim.deform()
    z = anim._builder.depth(lifted)
    c = anim.character
    lo, hi = vertices[idx].min(axis=(0, 1)), vertices[idx].max(axis=(0, 1))
    pad = 0.06 * float((hi - lo).max())
    x0, y0 = np.maximum(np.floor(lo - pad), 0).astype(int)
    x1, y1 = np.minimum(np.ceil(hi + pad), [c.width - 1, c.height - 1]).astype(int)
    tiles = []
    for i in idx:
        im = Image.fromarray(anim.draw(vertices[i], z[i])).convert("RGB")
        im = im.crop((x0, y0, x1 + 1, y1 + 1))
        im = im.resize(
            (max(1, round(im.width * height / im.height)), height), Image.Resampling.LANCZOS
        )
        draw = ImageDraw.Draw(im)
        draw.rectangle((0, 0, im.width, 11), fill=(255, 255, 255))
        draw.text((3, 0), f"{label} f{int(anim.source_frames[i])}", fill=(0, 0, 0))
        tiles.append(im)
    out = Image.new("RGB", (sum(t.width for t in tiles), height))
    x = 0
    for t in tiles:
        out.paste(t, (x, 0))
        x += t.width
    out.save(path, optimize=True)
    return path


def quality_table(args: list[str]) -> None:
    keep = "--keep-heading" in args
    args = [a for a in args if a != "--keep-heading"]
    strips = None
    if "--strips" in args:
        i = args.index("--strips")
        strips = Path(args[i + 1])
        strips.mkdir(parents=True, exist_ok=True)
        args = args[:i] + args[i + 2 :]
    chars = [a for a in args if a in data.characters()] or QUALITY_CHARACTERS
    clips = [a for a in args if a in data.motions()] or QUALITY_CLIPS
    print(
        f"{'character':<23} {'clip':<20} {'':4} {'raw%':>6} {'fold%':>6} {'flat%':>6} {'rest%':>6} "
        f"{'a min':>7} {'a med':>6} {'a p99':>6} {'a max':>7} {'edge':>6}"
    )
    for name in chars:
        char = prepared(name)
        for clip in clips:
            motion = load_motion(data.motion_path(clip))
            for deformer in ("asap", "arap"):
                anim = animate(char, motion, deformer=deformer, in_place=True, keep_heading=keep)
                q = mesh_quality(anim)
                guard = (
                    f"{100 * q['flat']:6.1f} {100 * q['rest']:6.1f}" if "flat" in q else " " * 13
                )
                print(
                    f"{name:<23} {clip:<20} {deformer:4} {100 * q['raw']:6.2f} "
                    f"{100 * q['folded']:6.3f} {guard} "
                    f"{q['min']:7.2f} {q['median']:6.2f} {q['p99']:6.2f} {q['max']:7.2f} "
                    f"{q['edge']:6.3f}",
                    flush=True,
                )
                if strips is not None:
                    strip(
                        anim, strips / f"{name}_{clip}_{deformer}.png", label=f"{clip} {deformer}"
                    )


def main(argv: list[str] | None = None) -> None:
    args = sys.argv[1:] if argv is None else argv
    if args[:1] == ["quality"]:
        quality_table(args[1:])
        return
    if args[:1] == ["peer"]:
        peer_table(int(args[1]) if len(args) > 1 else 3)
        return
    name = args[0] if args else "photo_street_man_usgov"  # a real-size mesh (~1.6k vertices)
    motion = load_motion(data.motion_path(data.DEFAULT_MOTION))
    start = time.perf_counter()
    char = _character(name, motion)
    print(f"{name}: prepared in {time.perf_counter() - start:.1f} s")
    deform_table(char, motion)
    # The pipeline before the render table: after the render table the pipeline took more
    # CPU a frame in the same process (two pairs of runs: 1.79x and 1.83x against 1.66x
    # and 1.68x without it), though lavapipe's threads are gone by then.
    pipeline_table(char, motion)
    render_table(char, motion)


if __name__ == "__main__":
    main()
