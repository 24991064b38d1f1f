"""MP4 (H.264) and WebM (VP9) encoders: in-process through PyAV, or an ``ffmpeg``
executable fed raw frames through a pipe where PyAV lacks the encoder."""

from __future__ import annotations

import contextlib
import functools
import logging
import os
import re
from pathlib import Path
from typing import Any

import numpy as np

from charanim.errors import CharanimError, InputError
from charanim.writers.base import FrameWriter

_log = logging.getLogger("charanim.video")  # the name it has always logged under

# H.264 in yuv420p at a constant quality that is visually lossless for drawn characters.
# x264's preset trades encoding time for file size at that quality. Measured in one run on
# 300 frames of ad_char1's zombie walk (508x602, crf 18, colour conversion included):
# "ultrafast" 0.97 s CPU, 2.5 Mbit/s, PSNR 39.4 dB; "superfast" 2.4 s, 1.7 Mbit/s, 39.6 dB;
# "veryfast" 2.8 s, 0.8 Mbit/s, 38.7 dB. Encoding is the largest part of an animation's
# time on a small machine, so the fastest is the default; pass preset="veryfast" or slower
# for files a third the size. VP9 in constant-quality mode (crf with no bitrate cap),
# "good" deadline at cpu-used 4 (libvpx's speed/quality sweet spot), row threading.
DEFAULT_H264_PRESET = "ultrafast"
H264_PRESETS = (
    "ultrafast",
    "superfast",
    "veryfast",
    "faster",
    "fast",
    "medium",
    "slow",
    "slower",
    "veryslow",
)
_H264_OPTIONS = {"crf": "18", "preset": DEFAULT_H264_PRESET}
_VP9_OPTIONS = {"crf": "30", "b": "0", "deadline": "good", "cpu-used": "4", "row-mt": "1"}


class _VideoWriter(FrameWriter):
    """What MP4 and WebM writers share: codec choice, alpha rule, even-size padding."""

    _folder = False

    def __init__(self, path: Path, **kw: Any) -> None:
        if path.suffix.lower() == ".mp4":
            self.codec, self._encoder, self._format = "h264", "libx264", "mp4"
            if kw["transparent"]:
                raise InputError(
                    f"{path}: H.264 (.mp4) has no alpha channel; write .webm, .gif or a PNG "
                    "folder for a transparent clip, or pass transparent=False to composite "
                    "the frames onto the background"
                )
        else:
            self.codec, self._encoder, self._format = "vp9", "libvpx-vp9", "webm"
        self._pad = (0, 0)
        self._pix_fmt = "yuva420p" if kw["transparent"] else "yuv420p"
        self._options = dict(_H264_OPTIONS if self.codec == "h264" else _VP9_OPTIONS)
        super().__init__(path, **kw)

    def _stored_size(self, w: int, h: int) -> tuple[int, int]:
        return w + self._pad[0], h + self._pad[1]

    def _start(self, w: int, h: int) -> None:
        if self.codec == "h264" and (w % 2 or h % 2):
            # yuv420p halves chroma resolution, so H.264 needs even sizes.
            self._pad = (w % 2, h % 2)
            self._notes.append(
                f"padded: {w}x{h} padded to {w + w % 2}x{h + h % 2} (one pixel of background "
                "on the right/bottom) because H.264 yuv420p needs even sizes"
            )
            _log.info("%s: %s", self.path, self._notes[-1])
        self._open(w + self._pad[0], h + self._pad[1])

    def _pixels(self, frame: np.ndarray) -> np.ndarray:
        """(H, W, 4) RGBA for transparent output, else (H', W', 3) RGB padded to even."""
        if self.transparent:
            return frame
        rgb = self._rgb(frame)
        if self._pad != (0, 0):
            h, w = rgb.shape[:2]
            padded = np.empty((h + self._pad[1], w + self._pad[0], 3), np.uint8)
            padded[...] = self.background
            padded[:h, :w] = rgb
            rgb = padded
        return rgb

    def _open(self, w: int, h: int) -> None:
        raise NotImplementedError


class _AVWriter(_VideoWriter):
    """MP4 (H.264) and WebM (VP9) in-process through PyAV."""

    def __init__(self, path: Path, **kw: Any) -> None:
        import av

        self._av = av
        self._container: Any = None
        self._stream: Any = None
        super().__init__(path, **kw)

    def _open(self, w: int, h: int) -> None:
        av = self._av
        options = {"movflags": "+faststart"} if self._format == "mp4" else {}
        try:
            container = av.open(
                os.fspath(self._temp.path), "w", format=self._format, options=options
            )
        except av.FFmpegError as exc:
            raise CharanimError(f"{self.path}: cannot open the output: {exc}") from exc
        self._container = container
        self._temp.closers.append(container.close)
        stream = container.add_stream(self._encoder, rate=self.fps)
        stream.width, stream.height = w, h
        stream.pix_fmt = self._pix_fmt
        stream.options = self._options
        if self.codec == "vp9":
            stream.bit_rate = 0
        cc = stream.codec_context
        # Tag BT.709 limited range, which is what the frames are converted with, so that
        # players (browsers included) decode the colours that were written.
        cc.colorspace = cc.color_primaries = cc.color_trc = 1  # BT.709
        cc.color_range = 1  # MPEG (tv)
        self._stream = stream

    def _write(self, frame: np.ndarray) -> None:
        av = self._av
        if frame.shape[2] == 4 and frame[..., 3].min() == 255:
            # Opaque RGBA goes to the colour conversion as it is (padded with opaque
            # background where the size is odd): swscale converts RGBA to yuv420p three
            # times faster than RGB, to the same bytes, and dropping the alpha channel
            # first would copy every frame once more for nothing.
            pixels = self._padded_rgba(frame) if self._pad != (0, 0) else frame
        else:
            pixels = self._pixels(frame)
        vf = av.VideoFrame.from_ndarray(pixels, format="rgba" if pixels.shape[2] == 4 else "rgb24")
        vf = vf.reformat(
            format=self._pix_fmt,
            dst_colorspace=av.video.reformatter.Colorspace.ITU709,
            dst_color_range=av.video.reformatter.ColorRange.MPEG,
        )
        vf.pts = self.n_frames
        vf.time_base = 1 / self.fps
        self._encode(vf)

    def _padded_rgba(self, frame: np.ndarray) -> np.ndarray:
        """An opaque (H, W, 4) frame padded to the stored (even) size with opaque background."""
        h, w = frame.shape[:2]
        out = np.empty((h + self._pad[1], w + self._pad[0], 4), np.uint8)
        out[:h, :w] = frame
        out[h:, :, :3] = self.background
        out[:h, w:, :3] = self.background
        out[h:, :, 3] = 255
        out[:h, w:, 3] = 255
        return out

    def takes_yuv420p(self, size: tuple[int, int] | None) -> bool:
        # H.264 stores an odd size padded to even (_start): its planes come padded. VP9
        # stores odd sizes as they are, which planes of even size cannot give.
        return (
            self._pix_fmt == "yuv420p"
            and size is not None
            and (self.codec == "h264" or (size[0] % 2 == 0 and size[1] % 2 == 0))
        )

    def _write_planes(self, planes: np.ndarray) -> None:
        # The frame wraps the planes as they are (no copy): the encoders copy what they are
        # sent before encode() returns, and the frame keeps the array alive until then.
        vf = self._av.VideoFrame.from_numpy_buffer(planes, format="yuv420p")
        vf.colorspace = vf.color_primaries = vf.color_trc = 1  # BT.709, as the stream says
        vf.color_range = 1  # MPEG (tv)
        vf.pts = self.n_frames
        vf.time_base = 1 / self.fps
        self._encode(vf)

    def _encode(self, vf: Any) -> None:
        try:
            for packet in self._stream.encode(vf):
                self._container.mux(packet)
        except self._av.FFmpegError as exc:
            raise CharanimError(f"{self.path}: the {self._encoder} encoder failed: {exc}") from exc

    def _finish(self) -> None:
        self._encode(None)
        try:
            self._container.close()  # writes the index; +faststart moves it to the front
        except self._av.FFmpegError as exc:
            raise CharanimError(f"{self.path}: finishing the file failed: {exc}") from exc
        self._temp.closers.clear()


class _FFmpegWriter(_VideoWriter):
    """The fallback when PyAV is missing or lacks the encoder: an ``ffmpeg`` executable
    (imageio-ffmpeg's, or one on PATH) fed raw frames through a pipe, with the same
    encoder settings and tags as :class:`_AVWriter`."""

    def __init__(self, path: Path, *, encoder_exe: str, **kw: Any) -> None:
        self._exe = encoder_exe
        self._proc: Any = None
        self._stderr: Any = None
        super().__init__(path, **kw)

    def _open(self, w: int, h: int) -> None:
        import subprocess
        import tempfile

        opts = [a for k, v in self._options.items() for a in (f"-{k}", v)]
        cmd = [
            self._exe, "-hide_banner", "-loglevel", "error", "-y",
            "-f", "rawvideo", "-pix_fmt", "rgba" if self.transparent else "rgb24",
            "-s", f"{w}x{h}", "-framerate", str(self.fps), "-i", "pipe:0",
            "-vf", f"scale=out_color_matrix=bt709:out_range=tv,format={self._pix_fmt}",
            "-c:v", self._encoder, *opts,
            "-colorspace", "bt709", "-color_primaries", "bt709", "-color_trc", "bt709",
            "-color_range", "tv",
            *(["-movflags", "+faststart"] if self._format == "mp4" else []),
            "-f", self._format, os.fspath(self._temp.path),
        ]  # fmt: skip
        # A file, not a pipe, so that a chatty ffmpeg never blocks; closed in _finish/discard.
        self._stderr = tempfile.TemporaryFile()  # noqa: SIM115
        self._proc = subprocess.Popen(
            cmd, stdin=subprocess.PIPE, stdout=subprocess.DEVNULL, stderr=self._stderr
        )
        proc = self._proc
        self._temp.closers += [proc.kill, proc.stdin.close, proc.wait, self._stderr.close]

    def _failed(self) -> CharanimError:
        self._proc.wait()
        self._stderr.seek(0)
        tail = self._stderr.read().decode(errors="replace").strip().splitlines()[-3:]
        return CharanimError(
            f"{self.path}: ffmpeg ({self._encoder}) failed with exit code "
            f"{self._proc.returncode}: {' | '.join(tail) or 'no message'}"
        )

    def _write(self, frame: np.ndarray) -> None:
        try:
            self._proc.stdin.write(self._pixels(frame).tobytes())
        except (BrokenPipeError, OSError) as exc:
            raise self._failed() from exc

    def _finish(self) -> None:
        with contextlib.suppress(OSError):  # a dead ffmpeg is reported just below
            self._proc.stdin.close()
        if self._proc.wait() != 0:
            raise self._failed()
        self._stderr.close()
        self._temp.closers.clear()


def _pyav_has(encoder: str) -> bool:
    try:
        import av
    except ImportError:
        return False
    return encoder in av.codecs_available


@functools.cache
def _ffmpeg_with(encoder: str) -> str | None:
    """An ffmpeg executable that has ``encoder``: imageio-ffmpeg's, else one on PATH."""
    import shutil
    import subprocess

    candidates = []
    try:
        import imageio_ffmpeg

        candidates.append(imageio_ffmpeg.get_ffmpeg_exe())
    except (ImportError, RuntimeError):
        pass
    if (on_path := shutil.which("ffmpeg")) is not None:
        candidates.append(on_path)
    for exe in candidates:
        try:
            out = subprocess.run(
                [exe, "-hide_banner", "-encoders"], capture_output=True, timeout=30, check=True
            ).stdout.decode(errors="replace")
        except (OSError, subprocess.SubprocessError):
            continue
        if re.search(rf"\s{re.escape(encoder)}\s", out):
            return exe
    return None
