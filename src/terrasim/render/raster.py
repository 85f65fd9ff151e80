"""An off-screen perspective picture of a mesh, by a small software rasteriser: a depth buffer over NumPy, flat
Lambert shading, 2 x 2 supersampling for smooth edges, and OpenCV for the text and the colour bar.

Why not pyrender/EGL: a GL context needs a GPU driver or OSMesa, which headless CI machines and clusters often lack;
this draws the same picture with nothing but NumPy and OpenCV, deterministically. Why a depth buffer, not the
painter's order of faces: a face sorted by its mean depth is drawn whole, over or under a wheel, where in truth the
wheel hides part of it (a rut wall beside a tyre). The terrain's relief is exaggerated (``relief``) so centimetre
ruts show on a metre-long strip.
"""

from __future__ import annotations

import cv2
import numpy as np
import trimesh

SUPERSAMPLE = 2  # pixels a side drawn per output pixel, averaged down (anti-aliased edges)
CHUNK_SAMPLES = 2**21  # pixel tests per batch of triangles (~150 MB of temporaries)
NEAR = 0.05  # faces nearer the eye than this fraction of its distance to the scene are dropped
FILL = 0.94  # of the free frame (title and colour bar aside) the scene's outline spans, the fuller way
TITLE_SPACE, BAR_SPACE, EDGE = 48, 140, 12  # pixels kept for the title, for the colour bar and its labels, at the edges
AZIMUTHS_DEG = np.arange(-170.0, -99.0, 2.5)  # behind the vehicle and to its right: the one that fills the frame best
SOIL_RGB = np.array([176.0, 156.0, 120.0])  # the terrain block's sides: sand
RUT_SHARE = 0.25  # of the wheel radius the deepest rut is drawn at, where the soil's own depth shows too little


def auto_relief(deepest_rut: float, radius: float) -> float:
    """How much to stretch the relief (1-4, in halves) so the deepest rut reads at ``RUT_SHARE`` of the wheel
    radius: a centimetre rut under a 15 cm wheel shows, and a deep one does not bury the wheel to its axle."""
    if not deepest_rut > 0.0:
        return 1.0
    return float(np.clip(np.floor(2.0 * RUT_SHARE * radius / deepest_rut) / 2.0, 1.0, 4.0))


def render(terrain: trimesh.Trimesh, wheels=(), *, size=(1600, 700), relief: float = 4.0, elevation_deg: float = 35.0,
           azimuth_deg: float | None = None, title: str = "", colour_bar=None) -> np.ndarray:
    """BGR image of the terrain (its relief scaled by ``relief``) and the wheels (moved, not stretched, so they still
    touch the scaled rut), seen from behind and to one side of them: the whole terrain block and the wheels framed
    to fill the picture beside the title and the colour bar, from the azimuth (``AZIMUTHS_DEG``, unless given)
    whose outline fills it most. The terrain's vertex colours blend across each face (a rut wall runs from the
    surface's colour to the floor's). ``colour_bar``: (low, high, OpenCV colormap, unit) of the terrain's vertex
    colours, drawn at the right."""
    vertices = [terrain.vertices * np.array([1.0, 1.0, relief])]
    for wheel in wheels:
        centre_z = 0.5 * (wheel.vertices[:, 2].max() + wheel.vertices[:, 2].min())
        radius = 0.5 * (wheel.vertices[:, 2].max() - wheel.vertices[:, 2].min())
        vertices.append(wheel.vertices + np.array([0.0, 0.0, relief * (centre_z - radius) + radius - centre_z]))
    shape = terrain.metadata["grid_shape"]
    grid = vertices[0].reshape(shape + (3,))
    points = np.concatenate(vertices)
    base = grid[..., 2].min() - 0.1 * np.ptp(points[:, 2])  # a slab under the deepest rut
    floor = np.array([[x, y, base] for x in grid[0, [0, -1], 0] for y in grid[[0, -1], 0, 1]])
    framed = np.concatenate([points, floor])  # the whole block (its floor corners too) and the wheels
    width, height = size
    free = (EDGE, TITLE_SPACE if title else EDGE, width - (BAR_SPACE if colour_bar is not None else EDGE),
            height - EDGE)  # left, top, right, bottom
    choices = AZIMUTHS_DEG if azimuth_deg is None else [azimuth_deg]
    camera = max((_Camera(framed, free, np.radians(elevation_deg), np.radians(a)) for a in choices),
                 key=lambda c: c.filled)

    # the terrain as quads split in two, one normal per cell (from its diagonals): the halves of a rut wall shade
    # alike; skirts close it into a block, so a rut wall is not seen through the open side of the surface
    rgb = terrain.visual.vertex_colors[:, :3].astype(float).reshape(shape + (3,))
    corners, corner_rgb = _quads(grid), _quads(rgb)
    for edge in (grid[0], grid[-1], grid[:, 0], grid[:, -1]):
        floor = edge * np.array([1.0, 1.0, 0.0]) + np.array([0.0, 0.0, base])
        skirt = _quads(np.stack([edge, floor]))
        corners = np.concatenate([corners, skirt])
        corner_rgb = np.concatenate([corner_rgb, np.broadcast_to(SOIL_RGB, skirt.shape)])
    light = camera.light_on(np.cross(corners[:, 2] - corners[:, 0], corners[:, 3] - corners[:, 1]))
    corner_rgb = corner_rgb * light[:, None, None]
    triangles = [corners[:, [0, 1, 2]], corners[:, [0, 2, 3]]]
    colours = [corner_rgb[:, [0, 1, 2]], corner_rgb[:, [0, 2, 3]]]
    for wheel, points in zip(wheels, vertices[1:]):
        faces = points[wheel.faces]
        light = camera.light_on(np.cross(faces[:, 1] - faces[:, 0], faces[:, 2] - faces[:, 0]))
        face_rgb = wheel.visual.vertex_colors[:, :3].astype(float)[wheel.faces].mean(axis=1) * light[:, None]
        triangles.append(faces)
        colours.append(np.repeat(face_rgb[:, None], 3, axis=1))  # flat: a wheel's faces are its facets
    screen, inverse_depth, keep = camera.project(np.concatenate(triangles))
    image = rasterise(screen[keep] * SUPERSAMPLE, inverse_depth[keep], np.concatenate(colours)[keep][..., ::-1],
                      width * SUPERSAMPLE, height * SUPERSAMPLE)
    image = cv2.resize(image, (width, height), interpolation=cv2.INTER_AREA)
    if title:
        cv2.putText(image, title, (16, 32), cv2.FONT_HERSHEY_SIMPLEX, 0.7, (0, 0, 0), 1, cv2.LINE_AA)
    if colour_bar is not None:
        from terrasim.render.image import BAR_WIDTH, draw_colour_bar

        low, high, colormap, unit = colour_bar
        draw_colour_bar(image, width - BAR_WIDTH - 70, 72, min(240, height - 110), low, high, colormap, unit)
    return image


def _quads(values: np.ndarray) -> np.ndarray:
    """The corners (quads, 4, k), in order round each, of the quads between neighbouring entries of ``values``
    (rows, columns, k): a grid's points or their colours."""
    return np.stack([values[:-1, :-1], values[:-1, 1:], values[1:, 1:], values[1:, :-1]], axis=2).reshape(
        -1, 4, values.shape[-1])


class _Camera:
    """A pinhole camera looking at the centre of ``framed`` (points) from ``elevation`` above the ground and
    ``azimuth`` about it, at the distance and focal length that make their outline span ``FILL`` of the ``free``
    rectangle (left, top, right, bottom pixels) the fuller way, centred in it; ``filled``: the share of the
    rectangle the outline's bounding box covers."""

    def __init__(self, framed: np.ndarray, free, elevation: float, azimuth: float):
        low, high = framed.min(axis=0), framed.max(axis=0)
        centre, extent = 0.5 * (low + high), float(np.linalg.norm(high - low))
        direction = np.array([np.cos(elevation) * np.cos(azimuth), np.cos(elevation) * np.sin(azimuth),
                              np.sin(elevation)])
        self.eye = centre + 2.5 * extent * direction  # far enough for a mild perspective
        self.forward = -direction
        self.right = np.cross(self.forward, [0.0, 0.0, 1.0])
        self.right /= np.linalg.norm(self.right)
        self.up = np.cross(self.right, self.forward)
        self.near = NEAR * 2.5 * extent
        self.light = direction + np.array([0.0, 0.0, 0.8])
        self.light /= np.linalg.norm(self.light)
        left, top, right, bottom = free
        relative = framed - self.eye
        depth = relative @ self.forward
        across, upward = (relative @ self.right) / depth, (relative @ self.up) / depth
        spans = np.array([max(np.ptp(across), 1e-9), max(np.ptp(upward), 1e-9)])
        room = np.array([right - left, bottom - top], float)
        self.focal = FILL * float(np.min(room / spans))
        self.filled = float(np.prod(self.focal * spans / room))
        # the outline's centre at the free rectangle's
        self.offset = np.array([0.5 * (left + right) - self.focal * 0.5 * (across.min() + across.max()),
                                0.5 * (top + bottom) + self.focal * 0.5 * (upward.min() + upward.max())])

    def project(self, points: np.ndarray):
        """Pixel coordinates (..., 2), the inverse depth (...) (linear across a face on the screen) and, per face
        (the last axis but one), whether all of it lies beyond the near plane."""
        relative = points - self.eye
        depth = relative @ self.forward
        safe = np.maximum(depth, 1e-12)
        screen = np.stack([self.offset[0] + self.focal * (relative @ self.right) / safe,
                           self.offset[1] - self.focal * (relative @ self.up) / safe], axis=-1)
        return screen, 1.0 / safe, np.all(depth > self.near, axis=-1)

    def light_on(self, normals: np.ndarray) -> np.ndarray:
        """The brightness (0.35-1) of faces of these normals, lit from over the camera's shoulder (Lambert, both
        sides of a face alike)."""
        normals = normals / np.maximum(np.linalg.norm(normals, axis=-1, keepdims=True), 1e-30)
        return 0.35 + 0.65 * np.abs(normals @ self.light)


def rasterise(screen: np.ndarray, inverse_depth: np.ndarray, colours: np.ndarray, width: int, height: int):
    """A white BGR image (height, width) where each pixel takes the colour of the nearest triangle covering its
    centre, interpolated from the triangle's corners. ``screen`` (n, 3, 2) pixel coordinates, ``inverse_depth``
    (n, 3), ``colours`` (n, 3, 3) BGR per corner.

    Triangles go in batches of like size: each tests the pixels of its bounding square (a power of two a side),
    keeps those inside, and interpolates 1/depth there (linear on the screen under perspective). Of all the samples
    of a pixel the one of largest 1/depth wins, picked by one sort: order-independent, so the picture is the same on
    every machine."""
    low = np.clip(np.floor(screen.min(axis=1) - 0.5), 0, [width - 1, height - 1]).astype(np.int64)
    high = np.clip(np.ceil(screen.max(axis=1) - 0.5), 0, [width - 1, height - 1]).astype(np.int64)
    edge_a, edge_b = screen[:, 1] - screen[:, 0], screen[:, 2] - screen[:, 0]
    area = edge_a[:, 0] * edge_b[:, 1] - edge_a[:, 1] * edge_b[:, 0]
    on_screen = (screen.max(axis=1) >= 0).all(axis=1) & (screen.min(axis=1)[:, 0] < width) \
        & (screen.min(axis=1)[:, 1] < height) & (np.abs(area) > 1e-12)

    def weights(which, px, py):
        """Barycentric weights of pixel centres (px, py) in triangles ``which`` (broadcast alike)."""
        dx, dy = px + 0.5 - screen[which, 0, 0], py + 0.5 - screen[which, 0, 1]
        a, b = edge_a[which], edge_b[which]
        weight_1 = (dx * b[..., 1] - dy * b[..., 0]) / area[which]
        weight_2 = (a[..., 0] * dy - a[..., 1] * dx) / area[which]
        return 1.0 - weight_1 - weight_2, weight_1, weight_2

    powers = np.ceil(np.log2(np.max(high - low + 1, axis=1))).astype(int)  # the bounding square's side: 2**power
    pixels, depths, owners = [], [], []
    for power in np.unique(powers[on_screen]):
        span = 2**power
        members = np.flatnonzero(on_screen & (powers == power))
        step = max(1, CHUNK_SAMPLES // (span * span))
        for start in range(0, members.size, step):
            chosen = members[start:start + step][:, None, None]
            px = low[chosen, 0] + np.arange(span)[None, None, :]
            py = low[chosen, 1] + np.arange(span)[None, :, None]
            weight_0, weight_1, weight_2 = weights(chosen, px, py)
            inside = (weight_0 >= 0) & (weight_1 >= 0) & (weight_2 >= 0) & (px <= high[chosen, 0]) \
                & (py <= high[chosen, 1])
            z = inverse_depth[chosen[:, 0, 0]]
            triangle, row, column = np.nonzero(inside)
            pixels.append(py[triangle, row, 0] * width + px[triangle, 0, column])
            depths.append(weight_0[triangle, row, column] * z[triangle, 0] + weight_1[triangle, row, column]
                          * z[triangle, 1] + weight_2[triangle, row, column] * z[triangle, 2])
            owners.append(chosen[triangle, 0, 0])
    image = np.full((height * width, 3), 255, np.uint8)
    if pixels:
        pixel, depth, owner = np.concatenate(pixels), np.concatenate(depths), np.concatenate(owners)
        order = np.lexsort((owner, -depth, pixel))  # by pixel, nearest first (ties: the lower triangle index)
        nearest = order[np.unique(pixel[order], return_index=True)[1]]
        pixel, owner = pixel[nearest], owner[nearest]
        weight_0, weight_1, weight_2 = weights(owner, pixel % width, pixel // width)
        corner = colours[owner]
        colour = weight_0[:, None] * corner[:, 0] + weight_1[:, None] * corner[:, 1] + weight_2[:, None] * corner[:, 2]
        image[pixel] = np.clip(np.round(colour), 0, 255).astype(np.uint8)
    return image.reshape(height, width, 3)
