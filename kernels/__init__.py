"""Grid kernels: per-cell pressure-sinkage and shear under each wheel, reduced to wheel forces, and the soil update.

One physics source (``physics/``), compiled for NumPy (the float64 reference), NVIDIA Warp (the default) and Taichi
(``backends/``); ``get_backend(name, device)`` picks one explicitly. Importing this package imports neither Warp nor
Taichi: a backend loads its library when first asked for.
"""

from terrasim.kernels.registry import get_backend, parse_backend


def __getattr__(name):  # lazy: the grid wheel pulls in SciPy and the analytic module only when used
    if name in ("GridWheel", "GridWheelSolution", "flat_patch_wheel"):
        from terrasim.kernels import grid_wheel

        return getattr(grid_wheel, name)
    if name in ("TerrainModel", "TerrainState", "build_terrain", "fresh_state"):
        from terrasim.kernels import terrain

        return getattr(terrain, name)
    raise AttributeError(name)


__all__ = ["get_backend", "parse_backend", "GridWheel", "GridWheelSolution", "flat_patch_wheel", "TerrainModel",
           "TerrainState", "build_terrain", "fresh_state"]
