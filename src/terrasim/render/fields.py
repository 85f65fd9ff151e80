"""The per-cell fields a run saves, how to read each from a run folder, and how to show it (unit, scale, colours).

Every renderer works from what ``terrasim run`` wrote (``terrasim.simulation.outputs.read_run``): nothing here needs
the simulator or a GPU.
"""

from __future__ import annotations

import dataclasses

import cv2
import numpy as np

from terrasim.errors import InputError


@dataclasses.dataclass(frozen=True)
class Field:
    """A displayable field: the array in the final terrain, its display unit and scale (SI value x scale)."""

    name: str
    key: str  # array in terrain_final.npz
    unit: str
    scale: float
    in_frames: bool  # available per frame (derived from the frames' surface height)


FIELDS = {
    "rut_depth": Field("rut depth", "rut_depth_m", "mm", 1e3, True),
    "height": Field("surface height", "height_m", "mm", 1e3, True),
    "sinkage_max": Field("compaction memory z_max", "sinkage_max_m", "mm", 1e3, False),
    "pressure_max": Field("largest pressure carried", "pressure_max_Pa", "kPa", 1e-3, False),
    "recovery": Field("recovery u", "recovery_m", "mm", 1e3, False),
    "displaced": Field("soil displaced (slip sinkage, berms < 0)", "displaced_m", "mm", 1e3, False),
}

# Perceptually uniform colormaps OpenCV ships.
COLORMAPS = {
    "viridis": cv2.COLORMAP_VIRIDIS,
    "magma": cv2.COLORMAP_MAGMA,
    "inferno": cv2.COLORMAP_INFERNO,
    "plasma": cv2.COLORMAP_PLASMA,
    "cividis": cv2.COLORMAP_CIVIDIS,
}


def field(name: str) -> Field:
    if name not in FIELDS:
        raise InputError("field", name, "one of " + ", ".join(FIELDS))
    return FIELDS[name]


def colormap(name: str) -> int:
    if name not in COLORMAPS:
        raise InputError("colormap", name, "one of " + ", ".join(COLORMAPS) + " (perceptually uniform)")
    return COLORMAPS[name]


def final_values(run: dict, name: str) -> np.ndarray:
    """The field at the end of the run (ny, nx), in display units."""
    spec = field(name)
    return run["terrain"][spec.key] * spec.scale


def frame_values(run: dict, name: str, index: int) -> np.ndarray:
    """The field at saved frame ``index`` (ny, nx), in display units (rut depth or height only)."""
    spec = field(name)
    if not spec.in_frames:
        raise InputError("field", name, "rut_depth or height for frames and videos (the other fields are saved at the "
                         "end of the run only)")
    height = run["frames"]["height_m"][index]
    values = run["frames"]["height_initial_m"] - height if name == "rut_depth" else height
    return values * spec.scale


def colour_range(run: dict, name: str, vmin=None, vmax=None) -> tuple[float, float]:
    """A fixed range for a run, so all its frames (and runs compared with it) share one colour scale."""
    if vmin is not None and vmax is not None:  # given: no frame need be read
        stack = None
    elif name in ("rut_depth", "height") and len(run["frames"]["height_m"]):
        stack = np.stack([frame_values(run, name, i) for i in range(len(run["frames"]["time_s"]))])
        stack = np.concatenate([stack, final_values(run, name)[None]])
    else:
        stack = final_values(run, name)
    low = float(np.nanmin(stack)) if vmin is None else float(vmin)
    high = float(np.nanmax(stack)) if vmax is None else float(vmax)
    if name == "rut_depth" and vmin is None:
        low = min(0.0, low)
    if not high > low:
        high = low + 1.0
    return low, high
