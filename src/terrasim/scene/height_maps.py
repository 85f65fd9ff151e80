"""A height map from a file beside the scene (``[terrain.height_map]``): a PNG or a .npy array, resampled to the grid;
a file that is missing or does not hold a height map is an ``InputError`` naming the field and the file."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from terrasim.errors import InputError

FIELD = "terrain.height_map.file"
MAX_HEIGHT = 10.0  # m, either way: a full-white PNG at the largest scale; float32 device grids keep ~1 um there


def read_height_map(height_map, folder: Path, count_x: int, count_y: int) -> np.ndarray:
    """The (count_y, count_x) heights [m] of ``height_map`` (its file relative to ``folder``), resampled linearly."""
    import cv2

    path = (folder / height_map.file) if not Path(height_map.file).is_absolute() else Path(height_map.file)
    if not path.is_file():
        raise InputError(FIELD, height_map.file, f"an existing file (looked for {path})")
    if path.suffix.lower() == ".npy":
        values = _npy_heights(path, height_map.file) * height_map.scale
    else:
        image = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
        if image is None or image.size == 0 or (image.ndim == 3 and image.shape[2] not in (3, 4)):
            raise InputError(FIELD, height_map.file, "a readable grey, colour or colour-and-alpha image (PNG) or a "
                             ".npy array")
        if image.ndim == 3:
            image = cv2.cvtColor(image, cv2.COLOR_BGRA2GRAY if image.shape[2] == 4 else cv2.COLOR_BGR2GRAY)
        full = 65535.0 if image.dtype == np.uint16 else 255.0
        values = image.astype(float) / full * height_map.scale
    if not np.all(np.abs(values) <= MAX_HEIGHT):
        raise InputError(FIELD, height_map.file, f"heights (times scale) within +-{MAX_HEIGHT:g} m (this one reaches "
                         f"{np.max(np.abs(values)):.3g} m)")
    return cv2.resize(values, (count_x, count_y), interpolation=cv2.INTER_LINEAR)


def _npy_heights(path: Path, name: str) -> np.ndarray:
    try:
        values = np.load(path, allow_pickle=False)
    except (ValueError, OSError, EOFError) as error:
        raise InputError(FIELD, name, f"a NumPy .npy array ({error})") from None
    real = np.issubdtype(values.dtype, np.integer) or np.issubdtype(values.dtype, np.floating)
    if values.ndim != 2 or values.size == 0 or not real or not np.all(np.isfinite(values)):
        raise InputError(FIELD, name, f"a non-empty 2-D array of finite real heights in metres (this one: "
                         f"{values.dtype} of shape {values.shape})")
    return values.astype(float)
