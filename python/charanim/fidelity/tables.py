"""The fidelity report's Markdown tables: one row per case (camera recovery, the mean IoU of
every method), the groups of the grid, the parts each method misses, the summary that
``docs/fidelity.md`` shows, and the part-label table; :func:`turn_deg` says how far a
case's figure turns."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from charanim.fidelity.runner import METHODS, Case, CaseResult, load_clip
from charanim.fidelity.scene import View

#: The view every clip of the grid is seen with (the yaw aside).
DEFAULT_VIEW = View()


def _is_main(r: CaseResult) -> bool:
    v = r.case.view
    d = DEFAULT_VIEW
    return (
        (v.pitch_deg, v.fov_deg, v.fill, v.size)
        == (
            d.pitch_deg,
            d.fov_deg,
            d.fill,
            d.size,
        )
        and r.case.noise == 0.0
        and r.case.in_place
        and r.case.picture_pose == "clip"
        and r.case.limb_layers == "auto"
    )


def _fmt(x: float, spec: str = ".3f") -> str:
    return "–" if x is None or not np.isfinite(x) else format(x, spec)


def turn_deg(case: Case) -> float:
    """How far the figure turns about the vertical over the case's frames: the largest
    change of its facing (:func:`~charanim.fidelity.scene.facing_yaw`) from the start frame,
    in degrees. A picture shows one side; a turn shows another, which no template has."""
    from charanim.fidelity.scene import facing_yaw

    motion = load_clip(case.clip)
    yaw = np.unwrap([facing_yaw(motion.positions[int(f)]) for f in case.frames(motion)])
    return float(np.degrees(np.abs(yaw - yaw[0]).max()))


def case_table(results: Sequence[CaseResult]) -> str:
    """One Markdown row per case: camera recovery and the mean IoU of every method."""
    head = (
        "| clip | yaw | pitch | fov | noise px | turn ° | start (true → fit) | pose err | "
        "fit RMS px | truth px | rot ° | fov fit | IoU baseline | IoU ARAP | IoU ASAP | "
        "ASAP − ARAP | min ASAP |\n|" + "---|" * 17
    )
    rows = []
    for r in results:
        c, v, cam = r.case, r.case.view, r.camera
        if cam is None:
            start = fit = "–"
            pe = rms = tp = rot = "–"
        else:
            start = f"{cam.true_start_frame} → {cam.start_frame}"
            pe = f"{cam.pose_error:.1%}"
            rms, tp = _fmt(cam.rms_px, ".2f"), _fmt(cam.truth_px, ".2f")
            rot, fit = _fmt(cam.rotation_deg, ".1f"), _fmt(cam.fov_deg, ".1f")
        a, b, s = (r.mean_iou(m) for m in METHODS)
        tail = r.iou["asap"][1:] if "asap" in r.iou else np.array([np.nan])
        mn = float(np.nanmin(tail)) if np.isfinite(tail).any() else float("nan")
        gap = f"{s - b:+.3f}" if np.isfinite(s - b) else "–"
        note = ""
        if r.error:
            step = r.error.split(":")[0]
            reason = r.error.splitlines()[-1].split("error: ")[-1].split("fits these joints: ")[-1]
            note = f" (**{step} refused**: {_md(reason[:110])})"
        motion = "" if c.in_place else " (root motion)"
        motion += "" if c.picture_pose == "clip" else f" ({c.picture_pose})"
        motion += "" if c.limb_layers == "auto" else f" (limb layers {c.limb_layers})"
        rows.append(
            f"| {Path(c.clip).stem}{motion}{note} | {v.yaw_deg:g} | {v.pitch_deg:g} | "
            f"{v.fov_deg:g} | "
            f"{r.joint_noise_px:.1f} | {turn_deg(c):.0f} | {start} | {pe} | {rms} | {tp} | "
            f"{rot} | {fit} | "
            f"{_fmt(a)} | {_fmt(b)} | {_fmt(s)} | {gap} | {_fmt(mn)} |"
        )
    return head + "\n" + "\n".join(rows)


def _mean(results: Sequence[CaseResult], method: str) -> float:
    v = [r.mean_iou(method) for r in results if method in r.iou]
    return float(np.mean(v)) if v else float("nan")


def group_table(results: Sequence[CaseResult], key: str) -> str:
    """Mean IoU per method, grouped by ``"yaw"``, ``"clip"``, ``"variation"`` or
    ``"pose"`` (the picture's arm pose and the yaw)."""

    def group(r: CaseResult) -> str:
        v = r.case.view
        if key == "yaw":
            return f"{v.yaw_deg:g}°"
        if key == "clip":
            return Path(r.case.clip).stem
        if key == "pose":
            return f"{r.case.picture_pose} ({v.yaw_deg:g}°)"
        d = DEFAULT_VIEW
        if not r.case.in_place:
            return "root motion (no --in-place: kept in view, else followed)"
        if r.case.noise:
            return f"joint noise {r.case.noise:.1%}"
        if v.pitch_deg != d.pitch_deg:
            return f"pitch {v.pitch_deg:g}°"
        if v.fov_deg != d.fov_deg:
            return f"fov {v.fov_deg:g}°"
        return f"default (pitch {d.pitch_deg:g}°, fov {d.fov_deg:g}°, exact joints)"

    groups: dict[str, list[CaseResult]] = {}
    for r in results:
        groups.setdefault(group(r), []).append(r)
    turn = key == "clip"
    lines = [
        f"| {key} | cases | IoU baseline | IoU ARAP | IoU ASAP | ASAP − ARAP | ASAP wins |"
        + (" max turn ° |" if turn else ""),
        "|---|---|---|---|---|---|---|" + ("---|" if turn else ""),
    ]
    for name, rs in groups.items():
        a, b, s = (_mean(rs, m) for m in METHODS)
        ok = [r for r in rs if "asap" in r.iou and "arap" in r.iou]
        wins = sum(r.mean_iou("asap") > r.mean_iou("arap") for r in ok)
        lines.append(
            f"| {name} | {len(rs)} | {_fmt(a)} | {_fmt(b)} | {_fmt(s)} | {s - b:+.3f} | "
            f"{wins}/{len(ok)} |" + (f" {max(turn_deg(r.case) for r in rs):.0f} |" if turn else "")
        )
    return "\n".join(lines)


def miss_table(results: Sequence[CaseResult], key: str = "yaw", what: str = "missed") -> str:
    """Where the error lies: per group of cases (by ``"yaw"`` or ``"clip"``), the mean share
    of the true silhouette that ASAP (ARAP) misses in every part group (``what="missed"``),
    or covers outside the truth nearest to each part group (``what="extra"``; last column:
    the total), over the frames after the start frame."""
    from charanim.fidelity.metrics import PART_GROUPS

    def name(r: CaseResult) -> str:
        return f"{r.case.view.yaw_deg:g}°" if key == "yaw" else Path(r.case.clip).stem

    groups: dict[str, list[CaseResult]] = {}
    for r in results:
        if "asap" in r.missed and "arap" in r.missed:
            groups.setdefault(name(r), []).append(r)
    if what == "missed":
        cols = list(PART_GROUPS)
        heads = cols
    else:
        cols = [f"extra:{g}" for g in PART_GROUPS] + ["extra"]
        heads = [f"extra near {g}" for g in PART_GROUPS] + ["extra, all"]
    lines = [
        f"| {key} | " + " | ".join(f"{h} ASAP (ARAP)" for h in heads) + " |",
        "|---|" + "---|" * len(cols),
    ]
    for g, rs in groups.items():

        def share(m: str, c: str, rs: list[CaseResult] = rs) -> float:
            v = [np.nanmean(r.missed[m][c][1:]) for r in rs if c in r.missed[m]]
            return float(np.nanmean(v)) if v else float("nan")

        cells = [f"{share('asap', c):.1%} ({share('arap', c):.1%})" for c in cols]
        lines.append(f"| {g} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def summary_table(results: Sequence[CaseResult]) -> str:
    """The whole report as Markdown: by yaw and by clip (the main grid), by variation (the
    focus clips), and every case."""
    main = [r for r in results if _is_main(r)]
    root = [r for r in results if not r.case.in_place]
    posed = [r for r in results if r.case.picture_pose != "clip" and r.case.limb_layers == "auto"]
    plain = [r for r in results if r.case.picture_pose == "clip" and r.case.limb_layers == "auto"]
    focus_clips = {r.case.clip for r in plain if not _is_main(r) and r.case.in_place}
    focus = [r for r in plain if r.case.clip in focus_clips and r.case.in_place]
    failed = [r for r in results if r.error]
    parts = [
        f"{len(results)} cases, {len(failed)} refused by a command. Mean IoU over the frames "
        "after the start frame (the start frame's own IoU is the preparation's).",
        "",
        "**By view** (every clip, default view):",
        "",
        group_table(main, "yaw"),
        "",
        "**By clip** (every yaw, default view):",
        "",
        group_table(main, "clip"),
        "",
        "**Where the pixels are lost** (every clip, default view): the share of the true "
        "silhouette missed in each part group ...",
        "",
        miss_table(main, "yaw"),
        "",
        miss_table(main, "clip"),
        "",
        "... and the share covered outside the truth, by the part group nearest to it "
        "(IoU = (1 − sum of the misses) / (1 + extra)):",
        "",
        miss_table(main, "yaw", "extra"),
        "",
        miss_table(main, "clip", "extra"),
    ]
    if root:
        parts += [
            "",
            "**Root motion by default** (no `--in-place`: the travel kept while the figure "
            "stays in view, else a camera that follows it, and the truth likewise; every clip "
            "and yaw):",
            "",
            group_table(root, "yaw"),
            "",
            group_table(root, "clip"),
        ]
    if posed:
        parts += [
            "",
            "**Arms posed** (every clip's start frame with its arms hanging against the trunk, "
            "crossed or on the hips; default view):",
            "",
            group_table(posed, "pose"),
        ]
    if focus:
        parts += [
            "",
            f"**By variation** ({', '.join(sorted(Path(c).stem for c in focus_clips))}, "
            "every yaw):",
            "",
            group_table(focus, "variation"),
        ]
    parts += ["", "**Every case:**", "", case_table(results)]
    return "\n".join(parts)


def parts_table(results: Sequence[CaseResult]) -> str:
    """The part-label measure per case (:func:`~charanim.fidelity.metrics.part_accuracy`):
    mean part accuracy and IoU of ASAP and ARAP, frame 0 left out, and the means of every
    ``limb_layers`` setting over the cases that have it."""
    lines = [
        "| case | limb layers | parts ASAP | parts ARAP | IoU ASAP | IoU ARAP |",
        "|------|-------------|-----------:|-----------:|---------:|---------:|",
    ]
    by_mode: dict[str, list[CaseResult]] = {}
    for r in results:
        name = r.case.label.replace(f" layers={r.case.limb_layers}", "")
        if r.error:
            lines.append(f"| {_md(name)} | {r.case.limb_layers} | {_md(r.error[:60])} | | | |")
            continue
        by_mode.setdefault(r.case.limb_layers, []).append(r)
        cells = [_fmt(r.mean_parts(m)) for m in ("asap", "arap")]
        cells += [_fmt(r.mean_iou(m)) for m in ("asap", "arap")]
        lines.append(f"| {_md(name)} | {r.case.limb_layers} | " + " | ".join(cells) + " |")
    for mode, rs in by_mode.items():
        cells = [_fmt(float(np.nanmean([r.mean_parts(m) for r in rs]))) for m in ("asap", "arap")]
        cells += [_fmt(float(np.nanmean([r.mean_iou(m) for r in rs]))) for m in ("asap", "arap")]
        lines.append(f"| **mean** ({len(rs)} cases) | {mode} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def _md(text: str) -> str:
    return text.replace("|", "\\|")
