"""``OUT/index.html``: the contact sheet of a batch, a preview per job and the failures.

Each job done shows the strip of a few of its frames (made by the worker from the
written output) linking to the output; each failed job shows its error. The page is
self-contained (no script, no network) and written atomically.
"""

from __future__ import annotations

import html
import time
from pathlib import Path
from typing import Any
from urllib.parse import quote

from charanim.batch.state import Manifest, atomic_write_text

__all__ = ["write_report"]

_STYLE = """
body { font-family: system-ui, sans-serif; margin: 1.5em; color: #222; background: #fafafa; }
h1 { font-size: 1.3em; } h2 { font-size: 1.1em; margin-top: 1.5em; }
.grid { display: flex; flex-wrap: wrap; gap: 12px; }
.job { background: #fff; border: 1px solid #ddd; border-radius: 6px; padding: 8px; }
.job img { display: block; max-width: 100%; height: auto;
  background: repeating-conic-gradient(#ddd 0 25%, #fff 0 50%) 0 0 / 16px 16px; }
.meta { font-size: 0.8em; color: #555; margin-top: 4px; }
.failed { border-color: #c33; } .failed pre { color: #a00; white-space: pre-wrap;
  font-size: 0.8em; max-width: 60em; }
.warn { color: #a60; }
"""


def _href(name: str) -> str:
    return quote(name, safe="/")


def _card(output: str, entry: dict[str, Any]) -> str:
    name = html.escape(output)
    preview = entry.get("preview")
    if preview:
        picture = f'<img src="{_href(preview)}" alt="frames of {name}" loading="lazy">'
    else:
        picture = "<p>(no preview)</p>"
    secs = entry.get("seconds")
    size = entry.get("bytes")
    meta = [html.escape(f"{entry.get('picture')} x {entry.get('motion')}")]
    if isinstance(secs, int | float):
        meta.append(f"{secs:.1f} s")
    if isinstance(size, int):
        meta.append(f"{size / 1e6:.2f} MB")
    warnings = "".join(
        f'<div class="warn">{html.escape(str(w))}</div>' for w in entry.get("warnings") or []
    )
    return (
        f'<div class="job"><a href="{_href(output)}">{picture}</a>'
        f'<div><a href="{_href(output)}">{name}</a></div>'
        f'<div class="meta">{" · ".join(meta)}</div>{warnings}</div>'
    )


def _failure(output: str, entry: dict[str, Any]) -> str:
    inputs = f"{entry.get('picture')} x {entry.get('motion')}"
    return (
        f'<div class="job failed"><b>{html.escape(output)}</b>'
        f'<div class="meta">{html.escape(inputs)}'
        f"</div><pre>{html.escape(str(entry.get('error') or 'unknown error'))}</pre></div>"
    )


def write_report(out: Path, manifest: Manifest, outputs: list[str]) -> Path:
    """Write ``out/index.html`` for the jobs ``outputs`` (in order) from the manifest.

    Returns
    -------
    Path
        The page.
    """
    done, failed, other = [], [], []
    for output in outputs:
        entry = manifest.jobs.get(output, {})
        state = entry.get("state")
        if state == "done":
            done.append(_card(output, entry))
        elif state == "failed":
            failed.append(_failure(output, entry))
        else:
            other.append(f"<li>{html.escape(output)}: {html.escape(str(state or 'not run'))}</li>")
    stamp = time.strftime("%Y-%m-%d %H:%M:%S")
    parts = [
        "<!doctype html>",
        '<html lang="en"><head><meta charset="utf-8">',
        f"<title>charanim batch: {html.escape(out.name or str(out))}</title>",
        f"<style>{_STYLE}</style></head><body>",
        f"<h1>charanim batch: {len(outputs)} jobs, {len(done)} done, {len(failed)} failed</h1>",
        f'<p class="meta">{stamp}; the state of every job is in '
        '<a href="batch.json">batch.json</a>.</p>',
    ]
    if failed:
        parts += [f"<h2>Failed ({len(failed)})</h2>", '<div class="grid">', *failed, "</div>"]
    if other:
        parts += [f"<h2>Not finished ({len(other)})</h2>", "<ul>", *other, "</ul>"]
    parts += [f"<h2>Done ({len(done)})</h2>", '<div class="grid">', *done, "</div>"]
    parts.append("</body></html>")
    page = out / "index.html"
    atomic_write_text(page, "\n".join(parts) + "\n")
    return page
