"""``charanim animate`` and ``charanim demo``: a character (saved, or prepared in memory from
a picture) driven by a BVH clip (paper §7), written as a video, GIF, PNG frames, a sprite
sheet and/or a ``charanim.rig/1`` JSON.

:func:`add_parsers` registers both subcommands on the ``charanim`` parser.
"""

from __future__ import annotations

import argparse
import contextlib
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from charanim import data
from charanim.animate import DEFAULT_PROJECTION
from charanim.animate.framing import ROOT_MOTIONS
from charanim.animate.twist import PROJECTIONS
from charanim.animate.view import FIRST_FRAMING, FRAMINGS
from charanim.errors import InputError
from charanim.video import DEFAULT_H264_PRESET, H264_PRESETS

__all__ = ["add_parsers", "cache_key", "cmd_animate", "cmd_demo", "parse_grid"]


def parse_grid(text: str) -> tuple[int, int | None]:
    """``COLSxROWS`` (or ``COLS`` / ``COLSx``: rows grow to fit) for ``--sprite-sheet``."""
    parts = text.strip().lower().split("x")
    try:
        if len(parts) > 2 or not parts[0]:
            raise ValueError
        cols = int(parts[0])
        rows = int(parts[1]) if len(parts) == 2 and parts[1] else None
    except ValueError:
        raise InputError(f"--sprite-sheet {text!r} is not COLSxROWS (e.g. 8x4)") from None
    if cols < 1 or (rows is not None and rows < 1):
        raise InputError(f"--sprite-sheet {text!r}: columns and rows must be at least 1")
    return cols, rows


def _is_frame_folder(path: str) -> bool:
    return path.endswith(("/", "\\")) or Path(path).suffix == ""


def _load_motion(args: argparse.Namespace) -> Any:
    from charanim.inputs import load_motion_arg

    return load_motion_arg(
        args.motion,
        up_axis=getattr(args, "up_axis", None),
        mapping=getattr(args, "mapping", None),
    )


def _prepare(picture: Any, joints: Any, motion: Any, mask: Any, quiet: bool = False) -> Any:
    try:
        from charanim.prepare import prepare_character  # type: ignore[import-not-found]
    except ImportError:
        raise InputError(
            "preparing a character from a picture needs charanim.prepare, which this build "
            "does not have yet; animate a saved character folder instead"
        ) from None
    options: dict[str, Any] = {"progress": _show_progress(quiet)}
    if mask is not None:
        options["mask"] = mask
    return prepare_character(picture, joints, motion, **options)


def _show_progress(quiet: bool) -> bool:
    return not quiet and sys.stderr.isatty()


def _character(args: argparse.Namespace, motion: Any) -> Any:
    """A saved character folder, an AnimatedDrawings folder, or a picture (+ joints)."""
    from charanim.character import MANIFEST, is_character_folder, load_character
    from charanim.inputs import picture_path

    arg = args.character
    path = Path(arg)
    if path.is_dir() and is_character_folder(path):
        if args.joints or args.mask:
            raise InputError(f"{arg} is a prepared character: --joints and --mask do not apply")
        return load_character(path)
    if path.is_dir():
        from charanim.adimport import is_ad_folder, prepare_ad_character

        if is_ad_folder(path):
            options: dict[str, Any] = {"progress": _show_progress(args.quiet)}
            if args.mask:
                options["mask"] = args.mask
            return prepare_ad_character(path, motion, **options)
        if (path / MANIFEST).exists():
            return load_character(path)  # a broken manifest: its error names what is wrong
        raise InputError(
            f"{arg} is a folder but neither a saved character (manifest.json) nor an "
            "AnimatedDrawings folder (texture.png, mask.png, char_cfg.yaml)"
        )
    from charanim.cache import cache_root, load_cached, store_cached

    picture = picture_path(arg)
    if not picture.is_file():
        raise InputError(f"no character or picture at {arg}")
    from charanim.detect.resolve import resolve_joints, seed_mask

    mask = args.mask
    if mask is None and arg in data.characters() and not path.exists():
        guess = data.character_dir(arg) / "mask.png"
        mask = guess if guess.is_file() else None
    resolved = resolve_joints(arg, args.joints, picture, warn=_warn)
    if resolved.detection is not None and not args.quiet:
        print(f"charanim: {resolved.origin}", file=sys.stderr)
    key = None
    # Cached by the clip's file: a caller that hands over only a loaded clip is not cached.
    if not getattr(args, "no_cache", False) and getattr(args, "motion", None) is not None:
        key = cache_key(picture, resolved.joints, args, mask)
        cached = load_cached(key, warn=_warn)
        if cached is not None:
            if not args.quiet:
                print(
                    f"charanim: prepared character from the cache {cache_root() / key} "
                    "(--no-cache prepares it again)",
                    file=sys.stderr,
                )
            return cached
    if mask is None:
        mask = seed_mask(picture, resolved)  # the detected silhouette seeds the shape fit
    character = _prepare(picture, resolved.joints, motion, mask, args.quiet)
    if key is not None:
        folder = store_cached(key, character, warn=_warn)
        if folder is not None and not args.quiet:
            print(f"charanim: prepared character cached in {folder}", file=sys.stderr)
    return character


def _warn(line: str) -> None:
    print(f"charanim: warning: {line}", file=sys.stderr)


def cache_key(picture: Path, joints: Any, args: argparse.Namespace, mask: Any) -> str:
    """The cache key of preparing ``picture`` for ``charanim animate`` (and ``prepare``):
    the picture, its joints, the mask given, the clip, and the options that change the
    prepared character (:mod:`charanim.cache`)."""
    from charanim.cache import character_key
    from charanim.inputs import motion_path

    mapping = getattr(args, "mapping", None)
    return character_key(
        picture,
        joints,
        motion_path(args.motion),
        mask=mask,
        options={
            "template": getattr(args, "template", None),
            "limb_layers": getattr(args, "limb_layers", None) or "auto",
            "fov": getattr(args, "fov", None),
            "up_axis": getattr(args, "up_axis", None),
            "mapping": Path(mapping) if mapping else None,
        },
    )


def _inputs(args: argparse.Namespace) -> list[tuple[str, Any]]:
    """Every file the run reads, named for a message: what no output may write over."""
    from charanim.adimport import AD_FILES, is_ad_folder
    from charanim.character import character_files, is_character_folder
    from charanim.inputs import joints_path, motion_path, picture_path

    found: list[tuple[str, Any]] = [("the motion", motion_path(args.motion))]
    found.append(("--mapping", getattr(args, "mapping", None)))
    found.append(("--mask", args.mask))
    path = Path(args.character)
    if path.is_dir() and is_character_folder(path):
        found += [("a file of the character", f) for f in character_files(path)]
    elif path.is_dir() and is_ad_folder(path):
        found += [("a file of the character", path / name) for name in AD_FILES]
    else:
        found.append(("the picture", picture_path(args.character)))
        with contextlib.suppress(InputError):  # missing joints are reported when read
            found.append(("the joints file", joints_path(args.character, args.joints)))
    if args.character in data.characters() and not path.exists():
        folder = data.character_dir(args.character)
        found += [("a file of the character", f) for f in sorted(folder.glob("*")) if f.is_file()]
    return found


def _outputs(args: argparse.Namespace, anim: Any = None) -> list[Any]:
    """What the run writes: ``-o`` (a file or a folder of frames), ``--export-rig`` and, once
    the character is known, the rig's layer textures beside it."""
    from charanim._fs import Output

    outs = []
    if args.output is not None:
        outs.append(Output("-o", Path(args.output), folder=_is_frame_folder(args.output)))
    if args.export_rig is not None:
        rig = Path(args.export_rig)
        outs.append(Output("--export-rig", rig))
        if anim is not None:
            outs += [
                Output("--export-rig's texture", p) for p in _rig_textures(rig, anim.character)
            ]
    return outs


def _rig_textures(rig: Path, character: Any) -> list[Path]:
    return [rig.with_name(f"{rig.stem}.{k}_{n}.png") for k, n in enumerate(character.layer_names)]


def _write_frames(out: str, anim: Any, args: argparse.Namespace, sheet: Any) -> Any:
    if not _show_progress(args.quiet):
        # No bar: tqdm (and the multiprocessing lock it makes) is not even imported.
        return anim.save(
            out, sprite_sheet=sheet, preset=getattr(args, "preset", None), progress=False
        )
    from tqdm import tqdm

    with tqdm(total=anim.n_frames, unit="frame", file=sys.stderr, leave=False) as bar:
        # Animation.save hands the animation itself to the writer (not a generator over
        # it), so that an MP4/WebM takes its frames as the renderer's yuv420p planes.
        return anim.save(
            out,
            sprite_sheet=sheet,
            preset=getattr(args, "preset", None),
            progress=lambda n: bar.update(n - bar.n),
        )


def _run(args: argparse.Namespace, character_from: Any) -> int:
    from charanim.animate import animate, output_size, parse_frames

    # Everything that can be checked without reading a file is checked first.
    if args.output is None and args.export_rig is None:
        raise InputError("nothing to write: give -o OUT and/or --export-rig OUT.json")
    if args.fps is not None and not (np.isfinite(args.fps) and args.fps > 0):
        raise InputError(f"--fps must be positive, got {args.fps:g}")
    if args.blend_in < 0:
        raise InputError(f"--blend-in must be zero or more seconds, got {args.blend_in:g}")
    sheet = parse_grid(args.sprite_sheet) if args.sprite_sheet else None
    if sheet is not None and (args.output is None or not args.output.lower().endswith(".png")):
        raise InputError("--sprite-sheet needs an -o OUT.png")
    if args.frames is not None:
        parse_frames(args.frames, 1 << 62)  # syntax only; the clip's length comes later
    if args.size is not None:
        output_size(args.size, 1000, 1000)

    # No output may land on a file the run reads (the picture, the clip, the character's
    # own files) or on another output: checked before the slow steps, and again with the
    # rig's textures once the character's layers are known, before anything is written.
    from charanim._fs import refuse_clashes

    inputs = _inputs(args)
    refuse_clashes(_outputs(args), inputs)
    root_motion = getattr(args, "root_motion", None)
    if args.in_place:
        if root_motion not in (None, "in-place"):
            raise InputError(f"--in-place contradicts --root-motion {root_motion}")
        root_motion = "in-place"
    motion = _load_motion(args)
    character = character_from(args, motion)
    fps: Any = args.fps
    if fps is None and args.output is not None and _is_frame_folder(args.output):
        fps = "clip"  # frame k of the folder is clip frame START + k STEP
    anim = animate(
        character,
        motion,
        frames=args.frames,
        fps=fps,
        size=args.size,
        deformer=args.deformer,
        blend_in=args.blend_in,
        root_motion=root_motion,
        keep_heading=args.keep_heading,
        anchor=not args.no_anchor,
        transparent=args.transparent,
        backend=args.backend,
        untangle=not getattr(args, "no_untangle", False),
        feet=getattr(args, "feet", None),
        projection=getattr(args, "projection", None),
        framing=getattr(args, "framing", None) or FIRST_FRAMING,
        swap_sides=getattr(args, "swap_sides", None),
    )
    refuse_clashes(_outputs(args, anim), inputs)
    if not args.quiet:
        for note in anim.notes:
            print(f"note: {note}", file=sys.stderr)
    start = time.perf_counter()
    if args.export_rig:
        rig = anim.rig(args.export_rig)
        if not args.quiet:
            print(f"rig: {anim.n_frames} frames -> {getattr(rig, 'path', args.export_rig)}")
    if args.output:
        report = _write_frames(args.output, anim, args, sheet)
        took = time.perf_counter() - start
        if not args.quiet:
            w, h = anim.size
            print(
                f"{report.n_frames} frames, {w}x{h} at {anim.fps:g} fps ({anim.deformer}) -> "
                f"{report.path}  [{report.n_frames / max(took, 1e-9):.1f} frames/s]"
            )
    return 0


def cmd_animate(args: argparse.Namespace) -> int:
    """Run ``charanim animate``."""
    return _run(args, _character)


def cmd_demo(args: argparse.Namespace) -> int:
    """Run ``charanim demo``: the bundled default character and clip, end to end."""
    args.character = data.DEFAULT_CHARACTER
    args.motion = args.motion or data.DEFAULT_MOTION
    args.joints = args.mask = None
    args.export_rig = getattr(args, "export_rig", None)
    args.sprite_sheet = None

    def character_from(a: argparse.Namespace, motion: Any) -> Any:
        from charanim.adimport import prepare_ad_character

        folder = data.character_dir(data.DEFAULT_CHARACTER)
        try:
            import charanim.prepare  # type: ignore[import-not-found] # noqa: F401
        except ImportError:
            return _prepare(None, None, motion, None)  # raises the explanation
        return prepare_ad_character(folder, motion, progress=_show_progress(a.quiet))

    return _run(args, character_from)


def _common(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--keep-heading",
        action=argparse.BooleanOptionalAction,
        default=None,
        help="take the clip's slow turns out, so the figure keeps facing as in the picture "
        "(default: on for a front drawing on a clip that turns it, which it has no side to "
        "turn to, with a note; off otherwise)",
    )
    p.add_argument(
        "--root-motion",
        nargs="?",
        const="keep",
        choices=ROOT_MOTIONS,
        help="the clip's travel: keep it, follow the figure with a virtual camera (its place "
        "and size stay, the background pans and zooms) or pin it in place (default: keep "
        "while the figure stays in view, else follow, with a note; a bare --root-motion "
        "keeps it)",
    )
    p.add_argument(
        "--projection",
        choices=PROJECTIONS,
        help="plain: every joint through the fitted camera (the paper); twisted: a front "
        "drawing's arms that reach towards or away from the camera are swung out to the "
        "sides, the trunk facing the viewer (AnimatedDrawings' twisted perspective; default "
        f"for a front drawing: {DEFAULT_PROJECTION}, half and side drawings: plain)",
    )
    p.add_argument(
        "--framing",
        choices=FRAMINGS,
        help="fit: where the motion takes the figure past the picture's borders (a tight "
        "drawing raising its arms), the view zooms out, the same in every frame, to show all "
        "of it (the default, with a note); picture: the picture's frame",
    )
    p.add_argument(
        "--in-place",
        action="store_true",
        help="pin the pelvis horizontally (--root-motion in-place)",
    )
    p.add_argument("--frames", metavar="START:STOP[:STEP]", help="clip frames (STOP exclusive)")
    p.add_argument("--size", metavar="WxH|SCALE", help="output size (default: the picture's)")
    p.add_argument(
        "--fps",
        type=float,
        help="output frame rate (default: the clip's, at most 30; a PNG folder keeps every "
        "selected clip frame)",
    )
    p.add_argument(
        "--deformer",
        choices=["asap", "arap"],
        default="asap",
        help="asap: perspective-corrected triangles (paper §7, default); arap: plain ARAP",
    )
    p.add_argument(
        "--preset",
        choices=H264_PRESETS,
        help=f"x264 preset of an .mp4 (default {DEFAULT_H264_PRESET}; slower ones make "
        "smaller files of the same quality)",
    )
    p.add_argument(
        "--no-untangle",
        action="store_true",
        help="keep the triangles the deformer turns over (default: mend them locally)",
    )
    p.add_argument(
        "--feet",
        action=argparse.BooleanOptionalAction,
        default=None,
        help="drawn feet follow the clip's toe joints (where it has none, they stay flat and "
        "turn with the body's heading); --no-feet: they ride the shins, as in the paper "
        "(default: --feet for half and side characters, --no-feet for front ones)",
    )
    p.add_argument(
        "--swap-sides",
        action=argparse.BooleanOptionalAction,
        default=None,
        help="where the clip shows the figure's other side, draw it mirrored and/or with its "
        "left and right exchanged, which keeps the picture's side and silhouette instead of "
        "turning the mesh inside out (default: on, with a note); --no-swap-sides turns it "
        "as the clip does",
    )
    p.add_argument(
        "--blend-in", type=float, default=0.0, metavar="SECONDS", help="ease in from the picture"
    )
    p.add_argument(
        "--no-anchor",
        action="store_true",
        help="leave the clip where it is instead of starting it at the picture's position",
    )
    p.add_argument("--transparent", action="store_true", help="no background (alpha)")
    p.add_argument(
        "--backend",
        choices=["auto", "gpu", "cpu", "reference"],
        default="auto",
        help="renderer: auto (wgpu on a hardware GPU, else the CPU rasteriser), gpu (wgpu on "
        "any adapter, Mesa's software lavapipe included), cpu, or reference (the slow "
        "floating-point rasteriser the others are tested against)",
    )
    p.add_argument("-q", "--quiet", action="store_true", help="no progress bar or summary")


def add_parsers(sub: Any) -> None:
    """Add the ``animate`` and ``demo`` subcommands to ``charanim``'s subparsers."""
    a = sub.add_parser(
        "animate",
        help="animate a character with a BVH clip (paper §7)",
        description="Drive a prepared character folder, or a picture prepared on the fly, "
        "with a motion clip. The output's suffix picks the format: .mp4, .webm, .gif, .png "
        "(sprite sheet) or a folder of PNG frames.",
    )
    a.add_argument(
        "character",
        help="a character folder, an AnimatedDrawings folder, a picture or a bundled name",
    )
    a.add_argument(
        "--joints",
        help="2D joints of the picture (when animating a picture; default: NAME.joints.json "
        "beside it, else detected and written there)",
    )
    a.add_argument("--mask", help="the character's mask (when animating a picture)")
    a.add_argument("--motion", required=True, help="BVH clip (or a bundled clip's name)")
    a.add_argument("-o", "--output", metavar="OUT", help="video, GIF, sprite sheet or folder")
    a.add_argument("--export-rig", metavar="OUT.json", help="also write a charanim.rig/1 file")
    a.add_argument(
        "--sprite-sheet",
        metavar="COLSxROWS",
        help="grid of an -o OUT.png sheet (default: near-square, ceil(sqrt(frames)) columns)",
    )
    a.add_argument("--up-axis", choices=["y", "z"], help="override the clip's detected up axis")
    a.add_argument("--mapping", help="JSON file mapping the clip's joints onto charanim's")
    a.add_argument(
        "--no-cache",
        action="store_true",
        help="prepare a picture again instead of taking it from the cache of prepared "
        "characters ($XDG_CACHE_HOME/charanim/characters, default ~/.cache/charanim), and "
        "do not cache it",
    )
    _common(a)
    a.set_defaults(run=cmd_animate)

    d = sub.add_parser(
        "demo",
        help=f"animate the bundled {data.DEFAULT_CHARACTER} with {data.DEFAULT_MOTION}",
        description="Prepare the bundled default character in memory and animate it with "
        "the default clip: the README's first command.",
    )
    d.add_argument("-o", "--output", default="demo.mp4", metavar="OUT", help="default demo.mp4")
    d.add_argument("--motion", help=f"another bundled clip (default {data.DEFAULT_MOTION})")
    _common(d)
    d.set_defaults(run=cmd_demo)
