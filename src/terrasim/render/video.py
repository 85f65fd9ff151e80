"""Rut videos from a run's saved frames: MP4 (OpenCV, MPEG-4 'mp4v', decodable everywhere OpenCV is) or GIF
(Pillow), one run or two side by side on one colour scale, with progress while encoding."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from terrasim import io
from terrasim.errors import InputError
from terrasim.render import fields
from terrasim.render.image import even
from terrasim.render.views import frame_image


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
    started = time.perf_counter()
    with Progress(f"encoding {path.name}", total=count, units="frames", show=progress, transient=True) as bar, \
            io.atomic_path(path) as temporary:
        if suffix == ".mp4":
            writer = None
            for frame in frames_of(runs, name, colour, scale, vmin, vmax, labels):
                if writer is None:
                    size = (frame.shape[1], frame.shape[0])
                    # the temporary file keeps the .mp4 suffix, which OpenCV uses to pick the container
                    writer = cv2.VideoWriter(str(temporary), cv2.VideoWriter_fourcc(*"mp4v"), float(fps), size)
                    if not writer.isOpened():
                        raise RuntimeError("OpenCV could not open an MPEG-4 writer")
                writer.write(frame)
                bar.advance()
            writer.release()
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
