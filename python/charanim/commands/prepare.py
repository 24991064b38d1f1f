"""``charanim prepare``: prepare a character from a picture and save it as a folder.

::

    charanim prepare PICTURE --joints FILE --motion CLIP.bvh [--mask M.png]
        [--template front|half|side] [--limb-layers auto|none|all] [--fov DEG]
        [--debug DIR] [--overwrite] -o CHARACTER/

``PICTURE`` may also be an AnimatedDrawings character folder (``texture.png``,
``mask.png``, ``char_cfg.yaml``) or a bundled character's name (``ad_char1``,
``photo_skier_coco785``). The joints default to ``NAME.joints.json`` or ``joints.json``
beside the picture (or the folder's ``char_cfg.yaml``).
"""

from __future__ import annotations

import argparse
import logging
import re
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from charanim.character import TEMPLATES


@dataclass(frozen=True)
class PrepareInputs:
    """What ``charanim prepare`` prepares: the picture, its joints and its mask.

    Attributes
    ----------
    picture : Path
    joints : Joints2D
    mask : Path, (H, W) uint8 array or None
        The mask file, or the detected silhouette when the joints were detected.
    source : str
        ``"picture"``, ``"animated-drawings"`` (a character folder) or ``"bundled"``.
    joints_file : Path or None
        The file the joints were read from, or the one detected joints were written to.
    origin : str
        Where detected joints came from and went ("" when read from a file).
    """

    picture: Path
    joints: Any
    mask: Any
    source: str
    joints_file: Path | None = None
    origin: str = ""


def resolve_inputs(picture: str, joints: str | None, mask: str | None) -> PrepareInputs:
    """Find the picture, joints and mask that ``charanim prepare PICTURE`` means.

    Parameters
    ----------
    picture : str
        A picture file, an AnimatedDrawings character folder, or a bundled character's name.
    joints : str, optional
        ``--joints``: overrides the folder's ``char_cfg.yaml`` or the joints file beside the
        picture.
    mask : str, optional
        ``--mask``: overrides the folder's ``mask.png``.

    Raises
    ------
    InputError
        A missing picture (reported first), missing joints, an unreadable joints file.
    """
    from charanim import data
    from charanim.adimport import is_ad_folder, read_ad_folder
    from charanim.detect.resolve import resolve_joints
    from charanim.image import image_size
    from charanim.inputs import picture_path
    from charanim.joints import read_joints

    path = Path(picture)
    folder = None
    if path.is_dir():
        folder = path
    elif not path.exists() and picture in data.characters():
        bundled = data.character_dir(picture)
        folder = bundled if is_ad_folder(bundled) else None
    if folder is not None:
        ad = read_ad_folder(folder)
        return PrepareInputs(
            picture=ad.picture,
            joints=ad.joints if joints is None else read_joints(joints),
            mask=ad.mask if mask is None else Path(mask),
            source="animated-drawings",
            joints_file=ad.char_cfg if joints is None else Path(joints),
        )
    picture_file = picture_path(picture)
    image_size(picture_file)  # a missing or broken picture is reported before the joints
    resolved = resolve_joints(picture, joints, picture_file, warn=_warn)
    detected = resolved.detection is not None
    return PrepareInputs(
        picture=picture_file,
        joints=resolved.joints,
        # the detected silhouette seeds the shape fit unless --mask says otherwise
        mask=Path(mask) if mask is not None else (resolved.mask if detected else None),
        source="bundled" if picture_file != path else "picture",
        joints_file=resolved.path,
        origin=resolved.origin if detected else "",
    )


def _warn(line: str) -> None:
    print(f"charanim: warning: {line}", file=sys.stderr)


def run(args: argparse.Namespace) -> int:
    """Carry out ``charanim prepare`` (see the module's docstring); returns the exit status."""
    from charanim._fs import refuse_clashes
    from charanim.character import check_save_target, save_character
    from charanim.inputs import load_motion_arg, motion_path
    from charanim.prepare import prepare_character

    inputs = resolve_inputs(args.picture, args.joints, args.mask)
    refuse_clashes(
        _outputs(args),
        [
            ("the picture", inputs.picture),
            ("the joints file", inputs.joints_file),
            ("the mask", inputs.mask if isinstance(inputs.mask, Path) else None),
            ("the motion", motion_path(args.motion)),
        ],
    )
    if inputs.origin:
        print(f"charanim: {inputs.origin}", file=sys.stderr)
    check_save_target(args.output, overwrite=args.overwrite)
    motion = load_motion_arg(args.motion)
    # The pipeline's warnings (a camera fit that did not converge, swapped sides) read as
    # the command's own.
    handler = logging.StreamHandler(sys.stderr)
    handler.setLevel(logging.WARNING)
    handler.setFormatter(logging.Formatter("charanim: warning: %(message)s"))
    logger = logging.getLogger("charanim.prepare")
    logger.addHandler(handler)
    # The cache of prepared characters (charanim.cache); --debug needs the steps to run.
    key = None
    character = None
    if not args.no_cache and not args.debug:
        from charanim.cache import cache_root, load_cached
        from charanim.commands.animate import cache_key

        given_mask = None if inputs.origin else inputs.mask  # a detected mask is not keyed
        key = cache_key(inputs.picture, inputs.joints, args, given_mask)
        character = load_cached(key, warn=_warn)
        if character is not None:
            print(
                f"charanim: prepared character from the cache {cache_root() / key} "
                "(--no-cache prepares it again)",
                file=sys.stderr,
            )
    if character is None:
        mask = inputs.mask
        if mask is None and inputs.source == "picture" and inputs.joints.confidence:
            # a detector's joints file (an earlier run's): its silhouette seeds the fit again
            from charanim.detect.resolve import detected_silhouette

            mask = detected_silhouette(inputs.picture, inputs.joints)
        try:
            character = prepare_character(
                inputs.picture,
                inputs.joints,
                motion,
                mask=mask,
                template=args.template,
                limb_layers=args.limb_layers,
                fov_deg=args.fov,
                progress=not args.no_progress,
                debug_dir=args.debug,
            )
        finally:
            logger.removeHandler(handler)
        if key is not None:
            from charanim.cache import store_cached

            folder = store_cached(key, character, warn=_warn)
            if folder is not None:
                print(f"charanim: prepared character cached in {folder}", file=sys.stderr)
    else:
        logger.removeHandler(handler)
    t0 = time.perf_counter()
    save_character(character, args.output, overwrite=args.overwrite)
    saved_s = time.perf_counter() - t0
    print(summary(character, args.output))
    if args.verbose:
        print(timings_table({**character.timings, "save": saved_s}))
    if args.debug:
        print(f"debug pictures written to {args.debug}")
    return 0


#: What ``--debug DIR`` writes (:func:`charanim.prepare.write_debug`).
_DEBUG_NAMES = re.compile(
    r"(fit|mesh|start_mesh|silhouette|coverage|background|layer_[0-9]+)\.png(\.tmp-[0-9]+)?"
)


def _outputs(args: argparse.Namespace) -> list[Any]:
    """The folders ``prepare`` writes, each with the names it may replace in it."""
    from charanim._fs import Output
    from charanim.character import OWN_NAMES

    outs = [Output("-o", Path(args.output), folder=True, names=OWN_NAMES)]
    if args.debug:
        outs.append(Output("--debug", Path(args.debug), folder=True, names=_DEBUG_NAMES))
    return outs


def summary(character: Any, output: str | Path) -> str:
    """The lines ``charanim prepare`` prints about the saved character."""
    c = character
    rms = "" if c.fit_rms_px is None else f" ({c.fit_rms_px:.1f} px RMS)"
    return "\n".join(
        [
            f"character saved to {output}",
            f"template {c.template}: {c.n_layers} layer(s) ({', '.join(c.layer_names)}), "
            f"{len(c.rest_vertices)} vertices, {len(c.triangles)} triangles",
            f"start pose: frame {c.start_frame} of {c.motion_name}{rms}",
        ]
    )


def timings_table(timings: Any) -> str:
    """One line per preparation step with its seconds, and the total."""
    width = max([len(k) for k in timings] + [5])
    lines = [f"  {name:<{width}}  {t:8.3f} s" for name, t in timings.items()]
    lines.append(f"  {'total':<{width}}  {sum(timings.values()):8.3f} s")
    return "time per step:\n" + "\n".join(lines)


def add_parser(sub: Any) -> argparse.ArgumentParser:
    """Register ``prepare`` with the ``charanim`` command's subparsers."""
    p = sub.add_parser(
        "prepare",
        help="prepare a character from a picture (camera, fitted layered mesh, textures) and "
        "save it as a folder (paper §5-§6)",
        description="Fit the camera and start pose, fit and snap the shape template, cut the "
        "picture into layer textures with alpha mattes and complete the background, then save "
        "everything as a character folder that 'charanim animate' re-animates in seconds.",
    )
    p.add_argument(
        "picture",
        help="the picture, an AnimatedDrawings character folder (texture.png, mask.png, "
        "char_cfg.yaml) or a bundled character's name",
    )
    p.add_argument(
        "--joints",
        metavar="FILE",
        help="2D joints file (default: NAME.joints.json or joints.json beside the picture, or "
        "the folder's char_cfg.yaml; else detected and written to NAME.joints.json)",
    )
    p.add_argument("--motion", required=True, help="BVH clip (or a bundled clip's name)")
    p.add_argument(
        "--mask",
        metavar="M.png",
        help="the character's silhouette, the picture's size (default: the folder's mask.png, "
        "the picture's alpha, or GrabCut)",
    )
    p.add_argument("--template", choices=TEMPLATES, help="force a shape template")
    p.add_argument(
        "--limb-layers",
        choices=("auto", "none", "all"),
        default="auto",
        help="front template: which arms and legs get a layer of their own over the body "
        "(auto: those overlapping the rest of the figure; none: the paper's one layer)",
    )
    p.add_argument("--fov", type=float, metavar="DEG", help="fix the camera's field of view")
    p.add_argument("--debug", metavar="DIR", help="write pictures of every step into DIR")
    p.add_argument(
        "--no-cache",
        action="store_true",
        help="prepare the picture again instead of taking it from the cache of prepared "
        "characters ($XDG_CACHE_HOME/charanim/characters, default ~/.cache/charanim), and "
        "do not cache it (--debug never takes it from the cache)",
    )
    p.add_argument(
        "--overwrite", action="store_true", help="replace a character already saved at -o"
    )
    p.add_argument(
        "-o", "--output", required=True, metavar="CHARACTER/", help="the folder to save to"
    )
    p.add_argument("-v", "--verbose", action="store_true", help="print the time of every step")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(run=run)
    return p


__all__ = ["PrepareInputs", "add_parser", "resolve_inputs", "run", "summary", "timings_table"]
