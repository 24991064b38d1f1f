"""One editing session: the picture, where its joints are read from and saved to, the current
edit state, the last fit and the preview, behind one lock.

The web page (:mod:`charanim.edit.server`) sends every request through an
:class:`EditSession`; the session never reads or writes a file the user did not name, and never
writes the picture.

Where the joints come from and go to: :func:`charanim.edit.paths.resolve_joints_paths`.
With nothing to read, the page starts from the joints :func:`charanim.detect` finds, or from
a standing skeleton scaled to the figure (:func:`charanim.edit.initial.initial_joints`) when
it finds nobody; the page's Detect button asks for a detection at any time
(:meth:`EditSession.detect`). The joints read or detected, completed on the standing
skeleton, come from :mod:`charanim.edit.start`; the edit state the page sends and reads is
checked and written by :mod:`charanim.edit.state` (both re-exported here).
"""

from __future__ import annotations

import re
import secrets
import shutil
import tempfile
import threading
import time
from collections.abc import Mapping
from pathlib import Path
from typing import Any, Final

import numpy as np

from charanim import data
from charanim._fs import same_file
from charanim.edit.initial import initial_joints
from charanim.edit.paths import JointsPaths, resolve_joints_paths
from charanim.edit.preview import PreviewJob
from charanim.edit.start import detect_request, detected_joints, read_start
from charanim.edit.state import STATE_KEYS, parse_state, state_json
from charanim.errors import CharanimError, InputError
from charanim.joints import MARGIN
from charanim.skeleton import ALL_JOINTS, JOINTS, PARENT, mirror_name

#: Picture suffixes a browser shows as they are; others are sent as PNG.
BROWSER_PICTURES: Final[dict[str, str]] = {
    ".png": "image/png",
    ".jpg": "image/jpeg",
    ".jpeg": "image/jpeg",
    ".gif": "image/gif",
    ".webp": "image/webp",
}


class EditSession:
    """The state of one ``charanim edit`` run.

    Parameters
    ----------
    picture : Path
        The picture (only ever read).
    paths : JointsPaths
        Where the joints come from and go to (:func:`resolve_joints_paths`).
    motions : dict of str to Path
        The clips offered, by key (bundled clips by name).
    motion : str
        The key of the clip selected at the start.
    mask : Path, optional
        The character's mask (sizes the starting skeleton; used by the preview).
    fov_deg : float, optional
        Fixed field of view at the start (None: fitted).
    name : str, optional
        What the page calls the picture (default: its file name).

    Raises
    ------
    InputError
        An unreadable picture or mask, joints of another picture size, an unknown clip.
    """

    def __init__(
        self,
        picture: Path,
        paths: JointsPaths,
        motions: Mapping[str, Path],
        motion: str,
        *,
        mask: Path | None = None,
        fov_deg: float | None = None,
        name: str | None = None,
        detect: bool = True,
    ) -> None:
        from charanim.image import read_image, read_mask

        self.picture = Path(picture)
        self.name = self.picture.name if name is None else name
        self.paths = paths
        rgba = read_image(self.picture)
        self.height, self.width = rgba.shape[:2]
        self.mask = mask
        coverage = None
        if mask is not None:
            coverage = read_mask(mask, size=(self.width, self.height))
        elif rgba[..., 3].min() < 255:
            coverage = rgba[..., 3]
        self.initial = initial_joints(self.width, self.height, coverage)
        self._picture_bytes, self.picture_type = self._encode_picture(rgba)
        if motion not in motions:
            raise InputError(f"no clip {motion!r} among {', '.join(motions)}")
        self._motion_paths: dict[str, Path] = dict(motions)
        self._motions: dict[str, Any] = {}
        self._motion_lock = threading.Lock()

        self.notice: str | None = None
        joints = self.initial
        self._known_text: str | None = None
        if paths.read_from is not None:
            joints, self.notice = read_start(
                paths.read_from, self.picture, self.width, self.height, self.initial
            )
            if paths.read_from == paths.save_to:
                self._known_text = paths.save_to.read_text(encoding="utf-8")
        elif detect:
            try:
                joints, self.notice = detected_joints(
                    self.picture, self.width, self.height, self.initial
                )
            except InputError as exc:
                self.notice = f"{exc}: starting from a standing skeleton"

        self._lock = threading.Lock()
        self._state = (joints, motion, fov_deg)
        self._saved_joints = joints if self._known_text is not None else None
        self._fit: dict[str, Any] | None = None
        self._fit_order = 0  # the latest fit request's number; its result is the one kept
        self._stored_fit_order = 0
        self._preview: PreviewJob | None = None
        self._previews = 0
        #: The folders whose ``.bvh`` files the page may offer: the joints file's and the
        #: picture's (unless it is bundled).
        self.folders: list[Path] = [paths.save_to.parent.absolute()]
        picture_folder = self.picture.parent.resolve()
        if not picture_folder.is_relative_to(data.CHARACTERS_DIR.resolve()) and (
            picture_folder != self.folders[0].resolve()
        ):
            self.folders.append(self.picture.parent.absolute())
        #: A random token of this session: the page sends it with every request that
        #: changes something, which a page from elsewhere cannot read (see the server).
        self.token = secrets.token_urlsafe(24)
        self._tmp = Path(tempfile.mkdtemp(prefix="charanim-edit-"))

    # -- start ----------------------------------------------------------------------------

    def _encode_picture(self, rgba: np.ndarray) -> tuple[bytes, str]:
        import io

        from PIL import Image

        kind = BROWSER_PICTURES.get(self.picture.suffix.lower())
        with Image.open(self.picture) as img:
            # The joints are in the upright picture's pixels (read_image applies the EXIF
            # orientation); a rotated file is sent upright rather than trusting the browser.
            upright = img.getexif().get(0x0112, 1) in (None, 1)
        if kind is not None and upright:
            return self.picture.read_bytes(), kind

        buf = io.BytesIO()
        Image.fromarray(rgba).save(buf, format="PNG")
        return buf.getvalue(), "image/png"

    def detect(self, doc: object) -> dict[str, Any]:
        """Detect the joints (``POST /api/detect``), in ``{"box": [x0, y0, x1, y1]}`` when
        given, or of the person whose box holds ``{"point": [x, y]}`` (an Alt-click on the
        picture); returns ``{"joints", "inactive", "notice"}`` for the page to apply as an edit.

        Raises
        ------
        InputError
            A malformed box or point, nobody found, or nobody at the point.
        """
        box, point = detect_request(doc)
        joints, notice = detected_joints(
            self.picture, self.width, self.height, self.initial, box, point
        )
        state = state_json(joints, self._state[1], self._state[2])
        return {"joints": state["joints"], "inactive": state["inactive"], "notice": notice}

    # -- reading --------------------------------------------------------------------------

    @property
    def picture_bytes(self) -> bytes:
        """The picture as the browser gets it (its own bytes, or PNG for other formats)."""
        return self._picture_bytes

    def motion_list(self) -> list[dict[str, Any]]:
        """The clips offered: ``key``, ``name`` and whether it is ``bundled``."""
        bundled = set(data.motions())
        with self._motion_lock:
            keys = list(self._motion_paths)
        return [
            {"key": k, "name": Path(k).stem if k not in bundled else k, "bundled": k in bundled}
            for k in keys
        ]

    def motion(self, key: str) -> Any:
        """The clip ``key``, loaded once (:func:`charanim.motion.load_motion`)."""
        from charanim.motion import load_motion

        with self._motion_lock:
            if key not in self._motion_paths:
                raise InputError(f"no clip {key!r} in this session")
            if key not in self._motions:
                self._motions[key] = load_motion(self._motion_paths[key])
            return self._motions[key]

    def add_motion(self, path: str) -> str:
        """Offer another clip: a bundled clip's name, the ``--motion`` file, or a ``.bvh``
        file inside one of the session's :attr:`folders`; returns its key.

        Nothing else is opened, so the page cannot make the server read other files, and a
        clip that cannot be read is reported by its name and line only, never by what it
        holds (``charanim fit`` shows the details).

        Raises
        ------
        InputError
            A path outside the session's folders, not ``.bvh``, missing, or unreadable.
        """
        from charanim.motion import load_motion

        name = path.removesuffix(".bvh")
        with self._motion_lock:
            if path in self._motion_paths:
                return path
            if name in self._motion_paths and name in data.motions():
                return name
        p = Path(path).expanduser()
        if not p.is_absolute():  # relative to the session's folders
            p = next((f / p for f in self.folders if (f / p).is_file()), self.folders[0] / p)
        shown = "the folder" + ("s " if len(self.folders) > 1 else " ")
        shown += " and ".join(str(f) for f in self.folders)
        key = str(p.resolve())
        with self._motion_lock:
            if key in self._motion_paths:
                return key
        if p.suffix.lower() != ".bvh" or not any(
            Path(key).is_relative_to(f.resolve()) for f in self.folders
        ):
            raise InputError(
                f"{path}: the editor offers only the bundled clips, the --motion file and .bvh "
                f"files in {shown}; start charanim edit with --motion FILE for another clip"
            )
        if not p.is_file():
            raise InputError(f"{p}: no such clip file")
        try:
            motion = load_motion(p)
        except CharanimError as exc:
            line = re.search(r"\bline ([0-9]+)", str(exc))
            where = f" (line {line[1]})" if line else ""
            raise InputError(
                f"{p.name}: cannot be read as a BVH clip{where}; 'charanim fit' on it says why"
            ) from None
        with self._motion_lock:
            if key not in self._motions:
                self._motions[key] = motion
                self._motion_paths[key] = p
        return key

    def snapshot(self) -> dict[str, Any]:
        """Everything the page needs to show the session (``GET /api/session``)."""
        with self._lock:
            joints, motion, fov = self._state
            fit = self._fit
            preview = None if self._preview is None else self._preview.status()
            saved = self._saved_joints == joints
        return {
            "picture": {
                "name": self.name,
                "width": self.width,
                "height": self.height,
                "url": "/api/picture",
            },
            "joints_file": str(self.paths.save_to),
            "read_from": None if self.paths.read_from is None else str(self.paths.read_from),
            "notice": self.notice,
            "state": state_json(joints, motion, fov),
            "initial": state_json(self.initial, motion, fov)["joints"],
            "saved": saved,
            "motions": self.motion_list(),
            "fit": fit,
            "preview": preview,
            "skeleton": {
                "joints": list(ALL_JOINTS),
                "required": list(JOINTS),
                "parent": PARENT,
                "mirror": {n: mirror_name(n) for n in ALL_JOINTS},
            },
            "margin": MARGIN,
        }

    # -- edits ----------------------------------------------------------------------------

    def set_state(self, doc: object) -> dict[str, Any]:
        """Keep the page's edit state (so that a reload restores it); returns it checked."""
        joints, motion, fov = parse_state(doc, self.width, self.height)
        self.motion_key_exists(motion)
        with self._lock:
            self._state = (joints, motion, fov)
            saved = self._saved_joints == joints
        return {"state": state_json(joints, motion, fov), "saved": saved}

    def motion_key_exists(self, key: str) -> None:
        """Raise :class:`InputError` unless ``key`` is a clip of the session."""
        with self._motion_lock:
            if key not in self._motion_paths:
                raise InputError(f"no clip {key!r} in this session")

    def fit(self, doc: object) -> dict[str, Any]:
        """Fit the camera and start pose for an edit state (paper §5).

        Fits run in the calling thread, side by side; the session keeps the result of the
        latest request (not of the last to finish), together with the state it was fitted
        for, so the overlay a reload shows always belongs to its joints.

        Returns
        -------
        dict
            ``fit`` (:meth:`CameraFit.to_json`), ``input`` (the state fitted), ``motion``
            (name), ``n_frames`` and ``seconds``.
        """
        from charanim.camera import fit_camera

        joints, key, fov = parse_state(doc, self.width, self.height)
        motion = self.motion(key)
        with self._lock:
            self._fit_order += 1
            order = self._fit_order
        t0 = time.perf_counter()
        fit = fit_camera(joints, motion, (self.width, self.height), fov_deg=fov)
        result = {
            "fit": fit.to_json(),
            "input": state_json(joints, key, fov),
            "motion": motion.name,
            "n_frames": int(motion.n_frames),
            "seconds": round(time.perf_counter() - t0, 3),
        }
        with self._lock:
            if order > self._stored_fit_order:
                self._stored_fit_order = order
                self._fit = result
        return result

    def save(self, doc: object) -> dict[str, Any]:
        """Write the joints of an edit state to the session's joints file, atomically.

        ``doc`` is the edit state plus ``"overwrite": true`` to replace a file that this
        session did not read or write (or that changed since); without it such a file is
        refused with :class:`FileConflict`. The picture is never written.

        Returns
        -------
        dict
            ``path`` and ``text`` (the document written).
        """
        from charanim.joints import write_joints

        if not isinstance(doc, Mapping):
            raise InputError("the save request must be a JSON object")
        overwrite = doc.get("overwrite", False)
        if not isinstance(overwrite, bool):
            raise InputError(f"'overwrite' must be true or false, got {overwrite!r}")
        joints, motion, fov = parse_state(
            {k: v for k, v in doc.items() if k != "overwrite"}, self.width, self.height
        )
        target = self.paths.save_to
        with self._lock:
            if same_file(target, self.picture):
                raise InputError(f"{target}: refusing to overwrite the picture")
            try:
                current = target.read_text(encoding="utf-8") if target.exists() else None
            except (OSError, UnicodeDecodeError):
                current = ""
            if current is not None and current != self._known_text and not overwrite:
                raise FileConflict(
                    f"{target} exists and is not the file this editor read or last saved "
                    "(it holds other joints or was changed meanwhile): overwrite it?"
                )
            try:
                write_joints(target, joints, overwrite=True)
            except OSError as exc:
                raise InputError(f"{target}: cannot be written ({exc.strerror or exc})") from None
            self._known_text = target.read_text(encoding="utf-8")
            self._saved_joints = joints
            self._state = (joints, motion, fov)
        return {"path": str(target), "text": self._known_text, "saved": True}

    # -- preview --------------------------------------------------------------------------

    def start_preview(self, doc: object) -> dict[str, Any]:
        """Start preparing and animating the character for an edit state, in a worker
        thread; returns the job's status. Refused while one is running."""
        joints, key, fov = parse_state(doc, self.width, self.height)
        motion = self.motion(key)
        with self._lock:
            if self._preview is not None and self._preview.running:
                raise FileConflict("a preview is being made already: wait for it to finish")
            self._previews += 1
            job = PreviewJob(
                self._previews,
                self.picture,
                joints,
                motion,
                self._tmp,
                mask=self.mask,
                fov_deg=fov,
            )
            self._preview = job
        return job.start().status()

    def preview_status(self) -> dict[str, Any] | None:
        """The latest preview job's status, or None."""
        with self._lock:
            job = self._preview
        return None if job is None else job.status()

    def preview_video(self) -> Path | None:
        """The latest finished preview's video file, or None."""
        with self._lock:
            job = self._preview
        if job is None or job.running or not job.video.is_file():
            return None
        return job.video

    def wait_preview(self, timeout: float | None = None) -> None:
        """Wait for the running preview (tests)."""
        with self._lock:
            job = self._preview
        if job is not None:
            job.join(timeout)

    def close(self) -> None:
        """Remove the session's temporary folder (the previews)."""
        self.wait_preview(timeout=5)  # a preview still running is left to its daemon thread
        shutil.rmtree(self._tmp, ignore_errors=True)


class FileConflict(CharanimError):
    """The request conflicts with the session's files or jobs (HTTP 409): a joints file that
    would be overwritten without asking, a preview already running."""


def open_session(
    picture_arg: str,
    *,
    joints: str | None = None,
    motion: str | None = None,
    mask: str | None = None,
    fov_deg: float | None = None,
    cwd: Path | None = None,
    detect: bool = True,
) -> EditSession:
    """An :class:`EditSession` from the command's arguments.

    Parameters
    ----------
    picture_arg : str
        A picture or a bundled character's name.
    joints : str, optional
        ``--joints`` (see :func:`resolve_joints_paths`).
    motion : str, optional
        ``--motion``: a BVH file (added to the bundled clips) or a bundled clip's name;
        default :data:`charanim.data.DEFAULT_MOTION`.
    mask : str, optional
        The character's mask; by default ``mask.png`` beside an AnimatedDrawings
        ``texture.png`` or a bundled character's.
    fov_deg : float, optional
        Start with this fixed field of view.
    cwd : Path, optional
        Where a bundled character's joints are saved (default: the current folder).
    detect : bool
        Without a joints file to read, start from :func:`charanim.detect`'s joints.

    Raises
    ------
    InputError
        A missing picture, clip or mask, or an unusable joints path.
    """
    from charanim._fs import Output, refuse_clashes
    from charanim.inputs import picture_path

    picture = picture_path(picture_arg)
    if not picture.is_file():
        raise InputError(f"{picture_arg}: no such picture (nor a bundled character's name)")
    paths = resolve_joints_paths(picture_arg, picture, joints, cwd)
    motions: dict[str, Path] = {name: data.motion_path(name) for name in data.motions()}
    selected = data.DEFAULT_MOTION
    if motion is not None:
        if Path(motion).is_file():
            selected = str(Path(motion).resolve())
            motions[selected] = Path(motion)
        elif motion.removesuffix(".bvh") in motions:
            selected = motion.removesuffix(".bvh")
        else:
            raise InputError(f"--motion {motion}: no such BVH file nor bundled clip")
    mask_path = None if mask is None else Path(mask)
    if mask_path is None and picture.name == "texture.png":
        guess = picture.parent / "mask.png"
        mask_path = guess if guess.is_file() else None
    if mask_path is not None and not mask_path.is_file():
        raise InputError(f"--mask {mask_path}: no such file")
    if fov_deg is not None and not 1 <= fov_deg <= 170:
        raise InputError(f"--fov must be 1..170 degrees, got {fov_deg:g}")
    bundled = picture_arg in data.characters() and not Path(picture_arg).exists()
    refuse_clashes(
        [Output("the joints file", paths.save_to)],
        [
            ("the picture", picture),
            ("the mask", mask_path),
            *((f"the clip {key}", path) for key, path in motions.items()),
        ],
    )
    session = EditSession(
        picture,
        paths,
        motions,
        selected,
        mask=mask_path,
        fov_deg=fov_deg,
        name=f"{picture_arg} ({picture.name})" if bundled else picture.name,
        detect=detect,
    )
    try:
        session.motion(selected)  # a clip the user named is checked now, not at the first fit
    except BaseException:
        session.close()
        raise
    return session


__all__ = [
    "STATE_KEYS",
    "EditSession",
    "FileConflict",
    "JointsPaths",
    "open_session",
    "parse_state",
    "resolve_joints_paths",
    "state_json",
]
