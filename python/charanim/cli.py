"""The ``charanim`` command.

Subcommands follow the data flow: ``fit`` (camera and start pose, paper §5). Later
stages (``prepare``, ``animate``, ``demo``) live in :mod:`charanim.commands`. Every file
argument also accepts the name of a bundled clip or character (``charanim data``
lists them), so ``charanim fit ad_char1 --motion zombie_walk_fair`` works anywhere.
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import json
import sys
from collections.abc import Sequence
from pathlib import Path

from charanim import data
from charanim.errors import CharanimError, InputError
from charanim.inputs import joints_path, load_motion_arg, motion_path, picture_path
from charanim.skeleton import ALL_JOINTS


def _cmd_fit(args: argparse.Namespace) -> int:
    from charanim.camera import fit_camera
    from charanim.detect.resolve import resolve_joints
    from charanim.image import image_size

    picture = picture_path(args.picture)
    width, height = image_size(picture)
    joints_file = None
    with contextlib.suppress(InputError):  # no joints file: they are detected below
        joints_file = joints_path(args.picture, args.joints)
    if args.overlay:
        from charanim._fs import Output, refuse_clashes

        refuse_clashes(
            [Output("--overlay", Path(args.overlay))],
            [
                ("the picture", picture),
                ("the joints file", joints_file),
                ("the motion", motion_path(args.motion)),
                ("--mapping", args.mapping),
            ],
        )
    resolved = resolve_joints(args.picture, args.joints, picture, warn=_warn)
    if resolved.detection is not None:
        print(f"charanim: {resolved.origin}", file=sys.stderr)
    joints = resolved.joints
    if (joints.width, joints.height) != (width, height):
        raise InputError(
            f"the joints were placed on a {joints.width}x{joints.height} picture but {picture} "
            f"is {width}x{height}"
        )
    if args.inactive:
        unknown = sorted(set(args.inactive) - set(ALL_JOINTS))
        if unknown:
            raise InputError(f"--inactive: unknown joint(s) {', '.join(unknown)}")
        joints = dataclasses.replace(joints, inactive=joints.inactive | frozenset(args.inactive))
    motion = load_motion_arg(args.motion, up_axis=args.up_axis, mapping=args.mapping)
    fit = fit_camera(
        joints,
        motion,
        (width, height),
        fov_deg=args.fov,
        loss=args.loss,
        **({} if args.focal_prior is None else {"focal_prior": args.focal_prior}),
    )
    if args.overlay:
        from charanim.image import read_image, write_png
        from charanim.overlay import fit_overlay

        write_png(args.overlay, fit_overlay(read_image(picture), joints, fit))
    if args.json:
        out = fit.to_json()
        out["motion"] = motion.name
        out["n_frames"] = motion.n_frames
        out["picture"] = str(picture)
        json.dump(out, sys.stdout, indent=None)
        sys.stdout.write("\n")
    else:
        print(_fit_summary(fit, motion.name, motion.n_frames))
        if args.overlay:
            print(f"overlay written to {args.overlay}")
    if not fit.converged:
        print("charanim: warning: the camera fit did not converge", file=sys.stderr)
    if fit.swap_suspected:
        print(
            f"charanim: warning: the joints fit much better with left and right swapped "
            f"({fit.swapped_rms_px:.1f} px vs {fit.rms_px:.1f} px): were they labelled from the "
            "viewer's side? Left and right are the character's own.",
            file=sys.stderr,
        )
    return 0


def _warn(line: str) -> None:
    print(f"charanim: warning: {line}", file=sys.stderr)


def _fit_summary(fit, motion_name: str, n_frames: int) -> str:
    lines = [
        f"start pose: frame {fit.start_frame} of {n_frames} in {motion_name}",
        f"reprojection error: {fit.rms_px:.2f} px RMS"
        + ("" if fit.converged else "  (NOT converged)"),
        f"camera: focal factor {fit.focal_factor:.3f} (field of view {fit.fov_deg:.1f} deg), "
        f"centre C = ({fit.C[0]:.2f}, {fit.C[1]:.2f}, {fit.C[2]:.2f})",
        "per joint (px): "
        + ", ".join(
            f"{k} {v:.1f}" for k, v in sorted(fit.per_joint_px.items(), key=lambda kv: -kv[1])
        ),
    ]
    return "\n".join(lines)


def _cmd_data(args: argparse.Namespace) -> int:
    print("motions:   " + " ".join(data.motions()))
    print("characters: " + " ".join(data.characters()))
    print(
        f"(default: {data.DEFAULT_CHARACTER} with {data.DEFAULT_MOTION}; "
        f"sources: {data.MOTIONS_DIR.parent / 'SOURCES.md'})"
    )
    return 0


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of the ``charanim`` command."""
    from charanim import __version__

    parser = argparse.ArgumentParser(
        prog="charanim",
        description="Animate the person in a single picture with 3D motion capture (BVH).",
    )
    parser.add_argument("--version", action="version", version=f"charanim {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    fit = sub.add_parser(
        "fit",
        help="fit the camera and the start pose of a clip to the picture's joints (paper §5)",
        description="Fit a plausible pinhole camera for every frame of the clip and keep the "
        "frame whose pose best matches the picture's 2D joints.",
    )
    fit.add_argument("picture", help="the picture (or a bundled character's name)")
    fit.add_argument(
        "--joints",
        help="2D joints file (default: NAME.joints.json or joints.json beside it, else "
        "detected and written to NAME.joints.json)",
    )
    fit.add_argument("--motion", required=True, help="BVH clip (or a bundled clip's name)")
    fit.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    fit.add_argument("--overlay", metavar="OUT.png", help="draw the joints and the fitted pose")
    fit.add_argument(
        "--fov",
        type=float,
        metavar="DEG",
        help="fix the horizontal field of view (default: fitted, starting from 22.5)",
    )
    fit.add_argument(
        "--focal-prior",
        type=float,
        metavar="K",
        help="how strongly the fitted field of view is kept plausible "
        "(default 0.5; 0: free, as in the paper)",
    )
    fit.add_argument(
        "--inactive", nargs="+", default=[], metavar="JOINT", help="joints to leave out of the fit"
    )
    fit.add_argument(
        "--loss",
        choices=["linear", "huber", "soft_l1"],
        default="linear",
        help="robust loss against a badly placed joint (default: linear)",
    )
    fit.add_argument("--up-axis", choices=["y", "z"], help="override the clip's detected up axis")
    fit.add_argument("--mapping", help="JSON file mapping the clip's joints onto charanim's")
    fit.set_defaults(run=_cmd_fit)

    from charanim.commands import prepare as prepare_command

    prepare_command.add_parser(sub)

    lst = sub.add_parser("data", help="list the bundled clips and characters")
    lst.set_defaults(run=_cmd_data)

    from charanim.commands.animate import add_parsers as _animate_parsers

    _animate_parsers(sub)  # animate, demo

    from charanim.commands import edit as edit_command

    edit_command.add_parser(sub)

    from charanim.commands import detect as detect_command

    detect_command.add_parser(sub)

    from charanim.commands import scene as scene_command

    scene_command.add_parser(sub)

    from charanim.commands import batch as batch_command

    batch_command.add_parser(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the ``charanim`` command; returns the exit status (2 on a charanim error; 130
    after Ctrl-C and 128 + N after signal N, with one line on stderr and nothing half
    written left behind: :mod:`charanim._signals`)."""
    from charanim._signals import Terminated, exit_status, stop_cleanly

    try:
        with stop_cleanly():
            args = build_parser().parse_args(argv)
            return int(args.run(args))
    except CharanimError as exc:
        print(f"charanim: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("charanim: interrupted", file=sys.stderr)
        return exit_status(2)
    except Terminated as exc:
        print(f"charanim: stopped by {exc.name}", file=sys.stderr)
        return exit_status(exc.signum)


if __name__ == "__main__":
    sys.exit(main())
