"""The deformed terrain as a triangle mesh (trimesh), coloured by rut depth, and the wheels as cylinders at their
final positions: PLY, OBJ and GLB that any 3-D viewer opens. Metres in every file.

Axes. The meshes built here, and the PLY and OBJ files, are in the simulator's frame: x along the terrain (the
direction of travel), y across it (the vehicle's left), z up (right-handed, Z-up). The GLB is glTF 2.0, whose frame
is +Y up, +Z forward, +X left (right-handed): it is written rotated into it, x -> +Z, y -> +X, z -> +Y (a rotation,
so the triangles keep their winding and the terrain's normals point up), and opens upright in any glTF viewer.
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import trimesh

from terrasim import io
from terrasim.render import fields

# the simulator's frame (x travel, y left, z up) into glTF's (+Z forward, +X left, +Y up): a proper rotation
Z_UP_TO_GLTF = np.array([[0.0, 1.0, 0.0, 0.0],
                         [0.0, 0.0, 1.0, 0.0],
                         [1.0, 0.0, 0.0, 0.0],
                         [0.0, 0.0, 0.0, 1.0]])


def terrain_mesh(run: dict, colour: str = "viridis", vmin=None, vmax=None) -> trimesh.Trimesh:
    """One vertex per cell centre at its final surface height; two triangles per quad; vertex colours by rut depth.
    In the simulator's frame (Z-up)."""
    terrain = run["terrain"]
    height = terrain["height_m"]
    cell = float(terrain["cell_size_m"])
    origin_x, origin_y = (float(v) for v in terrain["origin_m"])  # where the wheels' x are measured from too
    ny, nx = height.shape
    x = (np.arange(nx) + 0.5) * cell + origin_x
    y = (np.arange(ny) + 0.5) * cell + origin_y
    xx, yy = np.meshgrid(x, y)
    vertices = np.column_stack([xx.ravel(), yy.ravel(), height.ravel()])
    index = np.arange(ny * nx).reshape(ny, nx)
    a, b, c, d = index[:-1, :-1], index[:-1, 1:], index[1:, :-1], index[1:, 1:]
    faces = np.concatenate([np.stack([a, b, d], -1).reshape(-1, 3), np.stack([a, d, c], -1).reshape(-1, 3)])
    low, high = fields.colour_range(run, "rut_depth", vmin, vmax)
    rut = fields.final_values(run, "rut_depth").ravel()
    levels = (255 * np.clip((rut - low) / (high - low), 0.0, 1.0)).astype(np.uint8)
    bgr = cv2.applyColorMap(levels[:, None], fields.colormap(colour))[:, 0, :]
    rgba = np.column_stack([bgr[:, ::-1], np.full(len(bgr), 255, np.uint8)])
    mesh = trimesh.Trimesh(vertices=vertices, faces=faces, vertex_colors=rgba, process=False)
    mesh.metadata["grid_shape"] = (ny, nx)  # vertices are the cell centres, row by row (the 3-D view draws quads)
    return mesh


def drawn_axle_heights(run: dict, last) -> tuple[float, float]:
    """Where the wheels are drawn: each rim's bottom a whole sinkage s (eqs 1, 2) below the surface it meets, the
    final surface half a radius ahead of its axle (a wheel writes its rut only where its exit passed), so it bottoms
    on the rut it leaves, a recovery u below its floor. The recorded axle heights are the grid's static balance, a
    slip sinkage higher: drawn there the wheels floated over their ruts."""
    summary, terrain = run["summary"], run["terrain"]
    vehicle = summary["vehicle"]
    track = terrain["height_m"][terrain["height_m"].shape[0] // 2]  # the track centre's row
    x = (np.arange(track.size) + 0.5) * float(terrain["cell_size_m"]) + float(terrain["origin_m"][0])
    heights = []
    for axle, wheel in (("front", "front_wheel"), ("rear", "rear_wheel")):
        radius = vehicle[f"{wheel}_radius_m"]
        met = float(np.interp(last[f"{axle}_x_m"] + 0.5 * radius, x, track))
        heights.append(met - last[f"sinkage_{axle}_m"] + radius)
    return heights[0], heights[1]


def wheel_meshes(run: dict) -> list[trimesh.Trimesh]:
    """The two wheels as grey cylinders (axis across the track) at their last recorded positions (``drawn_axle_
    heights``), in the simulator's frame (Z-up)."""
    summary, last = run["summary"], run["timeseries"].iloc[-1]
    vehicle = summary["vehicle"]
    axle_front, axle_rear = drawn_axle_heights(run, last)
    wheels = []
    for x, axle, radius, width in ((last["front_x_m"], axle_front, vehicle["front_wheel_radius_m"],
                                    vehicle["front_wheel_width_m"]),
                                   (last["rear_x_m"], axle_rear, vehicle["rear_wheel_radius_m"],
                                    vehicle["rear_wheel_width_m"])):
        if not np.isfinite(axle):
            continue
        cylinder = trimesh.creation.cylinder(radius=radius, height=width, sections=64)
        cylinder.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, [1, 0, 0]))
        cylinder.apply_translation([x, summary["track_y_m"], axle])
        cylinder.visual.vertex_colors = np.tile([150, 150, 150, 255], (len(cylinder.vertices), 1)).astype(np.uint8)
        wheels.append(cylinder)
    return wheels


def write_meshes(folder: Path, run: dict, colour: str = "viridis", formats=("ply", "obj", "glb")) -> list[Path]:
    """terrain.<fmt> (the terrain alone) and terrain_and_wheels.<fmt>, for each format: PLY and OBJ Z-up (the
    simulator's frame), GLB Y-up (glTF's, ``Z_UP_TO_GLTF``)."""
    terrain = terrain_mesh(run, colour)
    combined = trimesh.util.concatenate([terrain, *wheel_meshes(run)])
    written = []
    for fmt in formats:
        for name, mesh in (("terrain", terrain), ("terrain_and_wheels", combined)):
            if fmt == "glb":
                mesh = mesh.copy()
                mesh.apply_transform(Z_UP_TO_GLTF)
            path = Path(folder) / f"{name}.{fmt}"
            data = mesh.export(file_type=fmt)
            io.write_atomic(path, lambda temporary, data=data: temporary.write_bytes(
                data if isinstance(data, bytes) else data.encode()))
            written.append(path)
    return written
