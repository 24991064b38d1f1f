"""Take the editor's screenshots for the docs (not a test), in headless Chromium:
``charanim edit ad_char1`` after a fit, with the preview made, and a photo without joints as
the editor first shows it.

    python tests/edit/make_screenshot.py docs/images/editor.png [--motion jump_fair]
    python tests/edit/make_screenshot.py docs/images/editor_start.png --fresh photo_skier_coco785
"""

from __future__ import annotations

import argparse
import os
import shutil
import tempfile
from pathlib import Path

from charanim import data
from charanim.edit import EditServer, open_session


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("out", type=Path)
    parser.add_argument("--motion", default="jump_fair")
    parser.add_argument("--character", default=data.DEFAULT_CHARACTER)
    parser.add_argument("--size", default="1440x900")
    parser.add_argument("--chromium", default="/usr/bin/chromium")
    parser.add_argument(
        "--fresh",
        metavar="CHARACTER",
        help="a copy of this bundled character's picture alone: the starting skeleton, no fit",
    )
    args = parser.parse_args()
    width, height = (int(v) for v in args.size.split("x"))
    out = args.out.resolve()

    from playwright.sync_api import sync_playwright

    with tempfile.TemporaryDirectory() as tmp:
        os.chdir(tmp)  # the bundled character's joints would be saved here
        if args.fresh:
            picture = Path(tmp) / data.character_picture(args.fresh).name
            shutil.copy(data.character_picture(args.fresh), picture)
            session = open_session(str(picture), motion=args.motion)
        else:
            session = open_session(args.character, motion=args.motion)
        server = EditServer(session)
        server.start()
        try:
            with sync_playwright() as pw:
                browser = pw.chromium.launch(executable_path=args.chromium, headless=True)
                page = browser.new_page(viewport={"width": width, "height": height})
                page.goto(server.url)
                page.evaluate("window.charanimEditor.ready")
                if not args.fresh:
                    _fit_and_preview(page)
                page.mouse.move(5, height - 5)  # no hover highlight
                page.screenshot(path=str(out))
                browser.close()
        finally:
            server.stop()
    print(f"wrote {out}")


def _fit_and_preview(page) -> None:
    page.click("#fit")
    page.wait_for_selector("#fit-result:not([hidden])")
    page.click("#preview")
    page.wait_for_selector("#preview-video:not([hidden])", timeout=300_000)
    page.wait_for_function("() => document.getElementById('preview-video').readyState >= 2")
    page.evaluate(
        "(() => { const v = document.getElementById('preview-video'); v.pause(); "
        "v.currentTime = v.duration * 0.4; })()"
    )
    page.wait_for_timeout(500)


if __name__ == "__main__":
    main()
