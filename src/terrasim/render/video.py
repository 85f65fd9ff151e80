"""Rut videos from a run's saved frames: MP4 (H.264, which Chromium, Firefox and Safari play) or GIF (Pillow), one
run or two side by side on one colour scale, with progress while encoding.

OpenCV draws the frames; PyAV (FFmpeg's libraries, with libx264, in its PyPI wheels) encodes the H.264 stream:
OpenCV's own MP4 writer only has MPEG-4 Part 2 ('mp4v'), which no browser plays."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from terrasim import io
from terrasim.errors import InputError, TerrasimError
from terrasim.render import fields
from terrasim.render.image import even
from terrasim.render.views import frame_image

# H.264 encoders in FFmpeg, best first: x264 (PyAV's wheels carry it), then Cisco's OpenH264 (a build without x264)
H264_ENCODERS = ("libx264", "libopenh264")


class VideoEncoderUnavailable(TerrasimError):
    """No H.264 encoder is installed: PyAV is missing or its FFmpeg was built without one."""


def h264_encoder() -> str:
    """The name of the first H.264 encoder FFmpeg has here; ``VideoEncoderUnavailable`` if none."""
    try:
        import av
    except ImportError as error:
        raise VideoEncoderUnavailable(f"no H.264 encoder: PyAV is not installed ({error}); pip install av") from None
    for name in H264_ENCODERS:
        try:
            av.codec.Codec(name, "w")
        except (av.codec.codec.UnknownCodecError, ValueError):
            continue
        return name
    raise VideoEncoderUnavailable(f"no H.264 encoder: PyAV {av.__version__}'s FFmpeg has none of "
                                  f"{', '.join(H264_ENCODERS)}")


def frames_of(runs: list[dict], name: str, colour: str, scale: int, vmin=None, vmax=None, labels=None):
    """Yield the composed frames (BGR): each run's frame stacked vertically, all on the same colour range."""
    ranges = [fields.colour_range(run, name, vmin, vmax) for run in runs]
    low, high = min(r[0] for r in ranges), max(r[1] for r in ranges)
    count = max(len(run["frames"]["time_s"]) for run in runs)
    for index in range(count):
        pictures = [frame_image(run, min(index, len(run["frames"]["time_s"]) - 1), name, colour, scale=scale, low=low,
                                high=high, label=(labels[k] if labels else "")) for k, run in enumerate(runs)]
        width = max(p.shape[1] for p in pictures)
        pictures = [cv2.copyMakeBorder(p, 0, 0, 0, width - p.shape[1], cv2.BORDER_CONSTANT, value=(255, 255, 255))
                    for p in pictures]
        yield even(np.vstack(pictures))


def write_video(path: Path, runs: list[dict], name: str = "rut_depth", colour: str = "viridis", *, scale: int = 3,
                fps: int = 12, vmin=None, vmax=None, labels=None, progress: bool = True) -> dict:
    """Write an .mp4 or .gif; returns {frames, width, height, seconds}."""
    import time

    from terrasim.progress import Progress

    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in (".mp4", ".gif"):
        raise InputError("video", str(path), "a file ending in .mp4 or .gif")
    count = max(len(run["frames"]["time_s"]) for run in runs)
    encoder = h264_encoder() if suffix == ".mp4" else None  # before any work: a missing encoder writes nothing
    started = time.perf_counter()
    with Progress(f"encoding {path.name}", total=count, units="frames", show=progress, transient=True) as bar, \
            io.atomic_path(path) as temporary:
        if suffix == ".mp4":
            size = _write_h264(temporary, encoder, frames_of(runs, name, colour, scale, vmin, vmax, labels), fps,
                               bar.advance)
        else:
            from PIL import Image

            images = []
            for frame in frames_of(runs, name, colour, scale, vmin, vmax, labels):
                images.append(Image.fromarray(cv2.cvtColor(frame, cv2.COLOR_BGR2RGB)))
                bar.advance()
            images[0].save(temporary, format="GIF", save_all=True, append_images=images[1:],
                           duration=int(1000 / fps), loop=0)
            size = images[0].size
    seconds = time.perf_counter() - started
    return {"frames": count, "width": size[0], "height": size[1], "seconds": seconds, "fps_rendered": count / seconds}


def _write_h264(path: Path, encoder: str, frames, fps: int, advance) -> tuple[int, int]:
    """Encode BGR frames as H.264 (4:2:0, the pixel format every browser decodes) in MP4; returns (width, height)."""
    import av

    size = None
    # faststart: the index before the data, so a browser starts playing before the whole file has arrived
    with av.open(str(path), "w", format="mp4", options={"movflags": "+faststart"}) as container:
        stream = None
        for frame in frames:
            if stream is None:
                size = (frame.shape[1], frame.shape[0])  # even(): 4:2:0 needs even sides
                stream = container.add_stream(encoder, rate=int(fps))
                stream.width, stream.height, stream.pix_fmt = size[0], size[1], "yuv420p"
                stream.options = {"crf": "18"} if encoder == "libx264" else {}  # x264: near lossless colour maps
            container.mux(stream.encode(av.VideoFrame.from_ndarray(frame, format="bgr24")))
            advance()
        container.mux(stream.encode())  # flush the frames the encoder holds back
    return size
