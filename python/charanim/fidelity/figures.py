"""The fidelity report's pictures: the IoU plot (hand-written SVG, one small plot per clip
and yaw), a case's strip (the picture and ASAP frames over the silhouettes of both
deformers against the truth, :func:`overlay`) and a part-label case's strip (PNG)."""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from charanim.fidelity.metrics import coverage
from charanim.fidelity.runner import (
    GRID_YAWS,
    METHODS,
    Case,
    CaseResult,
    load_clip,
    read_frames,
    run_case,
)
from charanim.fidelity.scene import Scene, make_scene
from charanim.fidelity.tables import _is_main

#: Line colours of the methods in the plot.
COLOURS = {"baseline": "#999999", "arap": "#3b6fd6", "asap": "#e0701b"}


def iou_plot_svg(
    results: Sequence[CaseResult], *, yaws: Sequence[float] = GRID_YAWS, in_place: bool = True
) -> str:
    """An SVG grid of small plots, one per clip (rows) and yaw (columns) of the default view
    (pelvis pinned, or with root motion): the IoU of every method over the frames."""

    def wanted(r: CaseResult) -> bool:
        if in_place:
            return _is_main(r)
        alike = dataclasses.replace(r.case, in_place=True)
        return not r.case.in_place and _is_main(dataclasses.replace(r, case=alike))

    main = [r for r in results if wanted(r) and r.iou]
    clips = list(dict.fromkeys(Path(r.case.clip).stem for r in main))
    pw, ph, ml, mt, gap = 190, 110, 175, 40, 18
    width = ml + len(yaws) * (pw + gap) + 10
    height = mt + len(clips) * (ph + gap) + 56
    lo = 0.0
    el = [
        f'<svg xmlns="http://www.w3.org/2000/svg" width="{width}" height="{height}" '
        f'font-family="sans-serif" font-size="11">',
        f'<rect width="{width}" height="{height}" fill="white"/>',
    ]
    for j, y in enumerate(yaws):
        x = ml + j * (pw + gap)
        name = {0.0: "front", 45.0: "45°", 90.0: "side", 180.0: "back"}.get(y, f"{y:g}°")
        el.append(
            f'<text x="{x + pw / 2}" y="{mt - 22}" text-anchor="middle" '
            f'font-weight="bold">{name} (yaw {y:g}°)</text>'
        )
    for i, clip in enumerate(clips):
        top = mt + i * (ph + gap)
        el.append(f'<text x="{ml - 28}" y="{top + ph / 2}" text-anchor="end">{clip}</text>')
        for j, y in enumerate(yaws):
            left = ml + j * (pw + gap)
            el.append(
                f'<rect x="{left}" y="{top}" width="{pw}" height="{ph}" fill="#f6f6f6" '
                'stroke="#cccccc"/>'
            )
            for tick in (0.25, 0.5, 0.75, 1.0):
                ty = top + ph * (1 - (tick - lo) / (1 - lo))
                el.append(
                    f'<line x1="{left}" x2="{left + pw}" y1="{ty:.1f}" y2="{ty:.1f}" '
                    'stroke="#dddddd"/>'
                )
                if j == 0:
                    el.append(
                        f'<text x="{left - 4}" y="{ty + 4:.1f}" text-anchor="end" '
                        f'fill="#666666">{tick:g}</text>'
                    )
            match = [r for r in main if Path(r.case.clip).stem == clip and r.case.view.yaw_deg == y]
            if not match:
                continue
            r = match[0]
            for m in METHODS:
                v = r.iou.get(m)
                if v is None or len(v) < 2:
                    continue
                xs = left + np.arange(len(v)) / (len(v) - 1) * pw
                ys = top + ph * (1 - (np.clip(v, lo, 1.0) - lo) / (1 - lo))
                # One polyline per run of finite values: a gap where the figure has left.
                finite = np.isfinite(ys)
                runs = np.split(np.arange(len(ys)), np.flatnonzero(np.diff(finite)) + 1)
                for run in (r_ for r_ in runs if finite[r_[0]]):
                    pts = " ".join(f"{xs[i]:.1f},{ys[i]:.1f}" for i in run)
                    el.append(
                        f'<polyline points="{pts}" fill="none" stroke="{COLOURS[m]}" '
                        'stroke-width="1.6"/>'
                    )
            if r.error:
                el.append(
                    f'<text x="{left + 6}" y="{top + ph - 6}" fill="#b00000">refused: '
                    f"{_xml(r.error.split(':')[0])}</text>"
                )
            else:
                txt = "  ".join(f"{m} {r.mean_iou(m):.2f}" for m in ("arap", "asap"))
                el.append(f'<text x="{left + 6}" y="{top + ph - 6}" fill="#333333">{txt}</text>')
    ly = height - 36
    for k, m in enumerate(METHODS):
        lx = ml + k * 190
        el.append(
            f'<line x1="{lx}" x2="{lx + 24}" y1="{ly}" y2="{ly}" stroke="{COLOURS[m]}" '
            'stroke-width="2.5"/>'
        )
        label = {"baseline": "baseline (rigid, pelvis)", "arap": "ARAP", "asap": "ASAP"}[m]
        el.append(f'<text x="{lx + 30}" y="{ly + 4}">{label}</text>')
    motion = "pelvis pinned (--in-place)" if in_place else "root motion"
    el.append(
        f'<text x="{ml}" y="{ly + 22}" fill="#666666">silhouette IoU over the frames (x: the '
        f"start frame to 2 s later), {motion}; gaps: the figure has left the picture</text>"
    )
    el.append("</svg>")
    return "\n".join(el) + "\n"


def _xml(text: str) -> str:
    return text.replace("&", "&amp;").replace("<", "&lt;").replace(">", "&gt;")


def overlay(truth: np.ndarray, rendered: np.ndarray) -> np.ndarray:
    """(H, W, 3) uint8: both = light grey, truth only (missed) = red, rendered only (extra)
    = blue, neither = black."""
    out = np.zeros((*truth.shape, 3), np.uint8)
    out[truth & rendered] = (210, 210, 210)
    out[truth & ~rendered] = (230, 40, 40)
    out[~truth & rendered] = (40, 110, 240)
    return out


def strip(case: Case, folder: Path, n_columns: int = 6) -> np.ndarray:
    """A picture of one case: the input picture and ASAP frames (top row), ASAP and ARAP
    silhouettes against the truth (:func:`overlay`, rows 2 and 3), ``n_columns`` frames."""
    from charanim.image import read_image
    from charanim.prepare import over_checkerboard

    motion = load_clip(case.clip)
    # The truth the case's run is scored against (as run_case makes it: the root motion's
    # rule too, so a followed figure is drawn against a followed truth).
    scene = make_scene(
        motion,
        case.frames(motion),
        case.view,
        in_place=case.in_place,
        root_motion=case.root_motion,
        picture_pose=case.picture_pose,
        keep_heading=case.keep_heading,
    )
    run_case(case, workdir=folder, scene=scene)
    pick = np.unique(np.linspace(0, len(scene.frames) - 1, n_columns).round().astype(int))
    rows = []
    asap = read_frames(folder / "asap")
    picture = read_image(folder / "picture.png")[..., :3]
    top = [picture] + [over_checkerboard(asap[k]) for k in pick[1:]]
    rows.append(top)
    for d in ("asap", "arap"):
        frames = coverage(read_frames(folder / d))
        rows.append([overlay(scene.silhouettes[k], frames[k]) for k in pick])
    return _sheet(rows, fill=255)


def parts_strip(layered: Path, single: Path, scene: Scene, n_columns: int = 6) -> np.ndarray:
    """A picture of one part-label case (:func:`parts_table`): the truth's labels (top row,
    the label picture first), the layered front template's ASAP frames (middle) and the
    one layer's (bottom), over white, ``n_columns`` frames.

    Parameters
    ----------
    layered, single : Path
        The case folders (``run_case(parts=True, workdir=...)``) of ``limb_layers="auto"``
        and ``"none"``.
    scene : Scene
        Their ground truth.
    """
    from charanim.fidelity.metrics import label_picture

    white = np.full(scene.picture.shape, 255, np.uint8)
    pick = np.unique(np.linspace(0, len(scene.frames) - 1, n_columns).round().astype(int))
    truth = [label_picture(scene.labels[k], scene.part_names, white) for k in pick]
    rows = [truth]
    for folder in (layered, single):
        f = read_frames(folder / "parts_asap").astype(np.float64)
        a = f[..., 3:] / 255.0
        over = np.clip(np.rint(f[..., :3] * a + 255.0 * (1 - a)), 0, 255).astype(np.uint8)
        rows.append([over[k] for k in pick])
    return _sheet(rows, fill=200)


def _sheet(rows: list[list[np.ndarray]], fill: int, pad: int = 4) -> np.ndarray:
    """``rows`` of equally sized (h, w, 3) uint8 pictures tiled ``pad`` pixels apart on a
    sheet of grey level ``fill``."""
    h, w = rows[0][0].shape[:2]
    n = max(len(r) for r in rows)
    sheet = np.full((len(rows) * (h + pad) + pad, n * (w + pad) + pad, 3), fill, np.uint8)
    for i, row in enumerate(rows):
        for j, img in enumerate(row):
            y, x = pad + i * (h + pad), pad + j * (w + pad)
            sheet[y : y + h, x : x + w] = img
    return sheet
