"""An off-screen perspective picture of a mesh, by a small software rasteriser (OpenCV polygons, painter's order,
Lambert shading).

Why not pyrender/EGL: a GL context needs a GPU driver or OSMesa, which headless CI machines and clusters often lack;
this draws the same picture with nothing but NumPy and OpenCV, deterministically. The terrain's relief is exaggerated
(``relief``) so centimetre ruts show on a metre-long strip.
"""

from __future__ import annotations

import cv2
import numpy as np
import trimesh


def _finer(mesh: trimesh.Trimesh) -> trimesh.Trimesh:
    """``mesh`` with each face split in 16, in its own (first vertex's) colour: subdivide drops vertex colours."""
    colour = mesh.visual.vertex_colors[0]
    finer = mesh.subdivide().subdivide()
    finer.visual.vertex_colors = np.tile(colour, (len(finer.vertices), 1))
    return finer


def render(terrain: trimesh.Trimesh, wheels=(), *, size=(1600, 700), relief: float = 4.0, elevation_deg: float = 45.0,
           azimuth_deg: float = -125.0, span: float = 1.4, title: str = "") -> np.ndarray:
    """BGR image of the terrain (its relief scaled by ``relief``) and the wheels (moved, not stretched, so they still
    touch the scaled rut), seen from behind and to one side of the wheels, framing ``span`` metres."""
    # small wheel faces (a cap's fan triangles reach from its centre to its rim): the painter's order sorts faces
    # by their mean depth, and a long face's mean says little about the part of it beside a rut wall
    wheels = [_finer(wheel) for wheel in wheels]
    vertices = [terrain.vertices * np.array([1.0, 1.0, relief])]
    for wheel in wheels:
        centre_z = 0.5 * (wheel.vertices[:, 2].max() + wheel.vertices[:, 2].min())
        radius = 0.5 * (wheel.vertices[:, 2].max() - wheel.vertices[:, 2].min())
        vertices.append(wheel.vertices + np.array([0.0, 0.0, relief * (centre_z - radius) + radius - centre_z]))
    meshes = [terrain, *wheels]
    if wheels:
        centre = np.mean([v.mean(axis=0) for v in vertices[1:]], axis=0) * np.array([1.0, 1.0, 0.0])
    else:
        centre = 0.5 * (vertices[0].min(axis=0) + vertices[0].max(axis=0))
    elevation, azimuth = np.radians(elevation_deg), np.radians(azimuth_deg)
    direction = np.array([np.cos(elevation) * np.cos(azimuth), np.cos(elevation) * np.sin(azimuth), np.sin(elevation)])
    eye = centre + span * direction
    forward = (centre - eye) / np.linalg.norm(centre - eye)
    right = np.cross(forward, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    up = np.cross(right, forward)
    width, height = size
    focal = 1.15 * width
    light = -forward + np.array([0.0, 0.0, 0.8])
    light /= np.linalg.norm(light)

    def project(points):
        relative = points - eye
        depth = relative @ forward
        screen = np.stack([width / 2 + focal * (relative @ right) / depth,
                           height / 2 - focal * (relative @ up) / depth], axis=-1)
        return screen, depth

    def shaded(base, normals):
        normals = normals / np.maximum(np.linalg.norm(normals, axis=-1, keepdims=True), 1e-30)
        return np.clip(base * (0.35 + 0.65 * np.abs(normals @ light))[:, None], 0, 255)[:, ::-1]  # RGB -> BGR

    # The terrain as quads, one normal per cell (from its diagonals): triangle pairs would shade the two halves
    # of a rut wall differently and stripe it in painter's order.
    grid = vertices[0].reshape(terrain.metadata["grid_shape"] + (3,))
    corners = np.stack([grid[:-1, :-1], grid[:-1, 1:], grid[1:, 1:], grid[1:, :-1]], axis=2).reshape(-1, 4, 3)
    rgb = terrain.visual.vertex_colors[:, :3].astype(float).reshape(terrain.metadata["grid_shape"] + (3,))
    quad_rgb = 0.25 * (rgb[:-1, :-1] + rgb[:-1, 1:] + rgb[1:, 1:] + rgb[1:, :-1]).reshape(-1, 3)
    normals = np.cross(corners[:, 2] - corners[:, 0], corners[:, 3] - corners[:, 1])
    screen, depth = project(corners)
    keep = np.all(depth > 0.05 * span, axis=1)
    polygons, depths, colours = [screen[keep]], [depth[keep].mean(axis=1)], [shaded(quad_rgb[keep], normals[keep])]
    for mesh, verts in zip(meshes[1:], vertices[1:]):
        screen, depth = project(verts)
        faces = mesh.faces[np.all(depth[mesh.faces] > 0.05 * span, axis=1)]
        normals = np.cross(verts[faces[:, 1]] - verts[faces[:, 0]], verts[faces[:, 2]] - verts[faces[:, 0]])
        polygons += [np.concatenate([screen[faces], screen[faces][:, -1:]], axis=1)]  # as degenerate quads
        depths += [depth[faces].mean(axis=1)]
        colours += [shaded(mesh.visual.vertex_colors[:, :3].astype(float)[faces].mean(axis=1), normals)]
    polygons, depths, colours = np.concatenate(polygons), np.concatenate(depths), np.concatenate(colours)
    image = np.full((height, width, 3), 255, np.uint8)
    for k in np.argsort(-depths, kind="stable"):  # far to near
        cv2.fillPoly(image, [np.round(polygons[k] * 4).astype(np.int32)], colours[k].tolist(), cv2.LINE_AA, 2)
    if title:
        cv2.putText(image, title, (16, 32), cv2.FONT_HERSHEY_SIMPLEX, 0.7, (0, 0, 0), 1, cv2.LINE_AA)
    return image
