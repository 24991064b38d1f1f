"""``charanim edit``: the joint editor in the browser (paper §4, Fig. 2).

Serves the page of :mod:`charanim.edit` on 127.0.0.1 (a free port unless ``--port``), prints
its address and opens it when a browser is likely to be there. :func:`add_parser` registers the
subcommand on the ``charanim`` parser.
"""

from __future__ import annotations

import argparse
import os
import sys
from typing import Any

from charanim import data
from charanim.errors import InputError

#: ``--host``'s default, :data:`charanim.edit.server.DEFAULT_HOST` (kept equal by a test;
#: not imported from there, so that building the parser of every command does not import
#: the editor's HTTP server).
DEFAULT_HOST = "127.0.0.1"

__all__ = ["add_parser", "browser_available", "cmd_edit"]


def browser_available() -> bool:
    """Whether opening a browser is likely to show something: a desktop (Windows, macOS) or a
    display on other systems, and not over SSH without one."""
    if sys.platform in ("win32", "darwin"):
        return True
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def cmd_edit(args: argparse.Namespace) -> int:
    """Run ``charanim edit`` until interrupted (Ctrl+C)."""
    from charanim.edit import open_session

    if not 0 <= args.port <= 65535:
        raise InputError(f"--port must be 0..65535, got {args.port}")
    session = open_session(
        args.picture, joints=args.joints, motion=args.motion, mask=args.mask, fov_deg=args.fov
    )
    try:  # the session's folder goes whatever ends the command (a signal included)
        _serve(args, session)
    finally:
        session.close()
    return 0


def _serve(args: argparse.Namespace, session: Any) -> None:
    from charanim.edit import EditServer
    from charanim.edit.server import is_loopback

    try:
        server = EditServer(
            session,
            host=args.host,
            port=args.port,
            log=(lambda line: print(line, file=sys.stderr)) if args.verbose else None,
        )
    except OSError as exc:
        reason = exc.strerror or exc
        raise InputError(f"cannot listen on {args.host}:{args.port} ({reason})") from None
    try:
        print(f"charanim edit: {server.url}", flush=True)
        print(
            f"  picture {session.picture}\n  joints saved to {session.paths.save_to}\n"
            "  Ctrl+C stops the server",
            flush=True,
        )
        if not is_loopback(args.host):
            print(
                f"charanim: warning: listening on {args.host}: anyone who can reach it can edit "
                f"and save {session.paths.save_to}",
                file=sys.stderr,
            )
        if not args.no_browser and browser_available():
            import webbrowser

            webbrowser.open(server.url)
        server.serve_forever()
    except KeyboardInterrupt:
        print("charanim edit: stopped", file=sys.stderr)
    finally:
        server.server_close()


def add_parser(sub: Any) -> None:
    """Add the ``edit`` subcommand to ``charanim``'s subparsers."""
    p = sub.add_parser(
        "edit",
        help="place the skeleton's joints on a picture in the browser, fit and preview (§4)",
        description="Start a local web page to drag the skeleton's joints onto the picture, "
        "fit the camera and start pose of a clip, preview the animation and save the joints "
        "(charanim.joints/1). Without a joints file the page starts from a standing skeleton "
        "scaled to the picture.",
    )
    p.add_argument("picture", help="the picture (or a bundled character's name)")
    p.add_argument(
        "--joints",
        metavar="FILE",
        help="joints to start from and save to (default: NAME.joints.json beside the picture; "
        "for a bundled character NAME.joints.json in the current folder)",
    )
    p.add_argument(
        "--motion",
        metavar="CLIP.bvh",
        help="clip selected for the fit, offered beside the bundled ones "
        f"(default {data.DEFAULT_MOTION})",
    )
    p.add_argument("--mask", help="the character's mask (sizes the first skeleton; the preview)")
    p.add_argument("--fov", type=float, metavar="DEG", help="start with a fixed field of view")
    p.add_argument("--port", type=int, default=0, help="port (default: a free one)")
    p.add_argument(
        "--host",
        default=DEFAULT_HOST,
        help=f"address to listen on (default {DEFAULT_HOST}: this machine only)",
    )
    p.add_argument("--no-browser", action="store_true", help="only print the address")
    p.add_argument("-v", "--verbose", action="store_true", help="log every request on stderr")
    p.set_defaults(run=cmd_edit)
