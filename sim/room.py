"""The room's floor, walls and ceiling, drawn by casting one ray per pixel.

The tiny renderer shades every pixel each triangle covers. In a scenario's walled room
nearly every pixel of the head camera is the floor, a wall or the ceiling, and those six
quads cost more than the bodies: 2.9 of the 4.7 ms of a 160×120 render facing the talkers
of ``data/scenarios/fire.yaml`` (``benchmarks/bench_world.py``). They are flat,
axis-aligned and lit by one directional light without shadows, so the tiny renderer gives
each of them a single colour wherever it is seen from. :class:`RoomBackdrop` therefore
draws them itself: the ray of each pixel leaves the box of the room through one surface,
at a depth the ray gives exactly, and takes that surface's colour as the tiny renderer
shades it (measured once per world by :func:`shaded_colour`). The scene bodies are
rasterized by PyBullet as before, and the room fills every pixel where it is nearer than
what the rasterizer drew (a depth test, as the z-buffer did).

Against the tiny renderer drawing the same quads (``tests/sim/test_room.py``: ten head
poses, three rooms): the bodies' pixels are the same, and so is the room's colour but at
0.1 % of the pixels (along the edges between surfaces); where the colours agree, the depth
differs by at most 3.4 cm. The rays go through the tiny renderer's pixel grid, measured the
same way: columns at pixel centres, rows half a pixel below them.
"""

from __future__ import annotations

import math
from functools import lru_cache

import cv2
import numpy as np

from robot import camera as camera_module
from robot.bullet import BulletClient, pybullet
from robot.camera import CameraImage, CameraIntrinsics

#: Colour index of each surface: 2 · axis + (1 when the ray runs towards −axis). Walls at
#: +x, −x, +y, −y, then the ceiling and the floor.
SURFACE_NORMALS = ((-1.0, 0.0, 0.0), (1.0, 0.0, 0.0), (0.0, -1.0, 0.0), (0.0, 1.0, 0.0),
                   (0.0, 0.0, -1.0), (0.0, 0.0, 1.0))
#: One pixel's colour as a single item.
_RGB_ITEM = np.dtype((np.void, 3))
#: Where calibration quads are drawn, world m: far from everything of the scene.
_CALIBRATION_SITE = np.array([0.0, 0.0, -1000.0])


def quad_mesh(corners, normal) -> dict:
    """A flat quad (four corners in order around it, m) seen from the side ``normal``
    points to: ``createVisualShape`` mesh arguments, triangles wound counter-clockwise as
    seen from that side."""
    a, b, c, d = (np.asarray(p, dtype=float) for p in corners)
    if np.dot(np.cross(b - a, c - a), normal) < 0:
        a, b, c, d = d, c, b, a
    return {"vertices": [p.tolist() for p in (a, b, c, d)], "indices": [0, 1, 2, 0, 2, 3],
            "normals": [list(map(float, normal))] * 4}


def shaded_colour(client: BulletClient, rgb, normal) -> np.ndarray:
    """The colour, uint8 ``(3,)``, that the tiny renderer gives a flat surface of colour
    ``rgb`` (floats in [0, 1]) facing ``normal`` under the renders' light.

    Measured: a 2 m square is put far below the scene, rendered at 8 × 8 pixels from 1 m in
    front of it, and removed.
    """
    normal = np.asarray(normal, dtype=float)
    # two unit vectors across the surface
    helper = np.array([0.0, 0.0, 1.0]) if abs(normal[2]) < 0.9 else np.array([1.0, 0.0, 0.0])
    u = np.cross(normal, helper)
    u /= np.linalg.norm(u)
    v = np.cross(normal, u)
    corners = [_CALIBRATION_SITE + su * u + sv * v for su, sv in ((-1, -1), (1, -1), (1, 1), (-1, 1))]
    visual = client.createVisualShape(pybullet.GEOM_MESH, rgbaColor=[*map(float, rgb), 1.0],
                                      **quad_mesh(corners, normal))
    body = client.createMultiBody(0.0, -1, visual, [0.0, 0.0, 0.0], useMaximalCoordinates=True)
    try:
        # the camera link looks along its +x, i.e. against the surface's normal
        rotation = np.column_stack([-normal, v, np.cross(-normal, v)])
        image = camera_module.render(client, _CALIBRATION_SITE + normal, rotation,
                                     CameraIntrinsics(width=8, height=8,
                                                      horizontal_fov=math.radians(30.0)),
                                     segmentation=True)
    finally:
        client.removeBody(body)
    if image.segmentation[4, 4] != body:
        raise RuntimeError("the calibration quad was not in view")  # a bug, not bad input
    return image.rgb[4, 4].copy()


@lru_cache(maxsize=8)
def pixel_rays(intrinsics: CameraIntrinsics) -> np.ndarray:
    """Direction of each pixel's ray in the camera link frame (+x forward, +y left, +z up),
    scaled to 1 m forward, so that the distance along a ray is the depth along the optical
    axis; shape ``(3, height · width)``, float32, pixels in image order, read-only."""
    w, h = intrinsics.width, intrinsics.height
    # The tiny renderer's sampling of columns and rows, measured: against its drawing of
    # the room as quads, 0.03 % of the pixels differ (0.08 % with columns at i + 0.5).
    x_ndc = 2.0 * np.arange(w) / w - 1.0
    y_ndc = 1.0 - 2.0 * (np.arange(h) + 1.0) / h
    rays = np.empty((3, h, w), dtype=np.float32)
    rays[0] = 1.0
    rays[1] = -x_ndc[None, :] * math.tan(intrinsics.horizontal_fov / 2.0)
    rays[2] = y_ndc[:, None] * math.tan(intrinsics.vertical_fov / 2.0)
    rays = rays.reshape(3, -1)
    rays.setflags(write=False)
    return rays


class RoomBackdrop:
    """An axis-aligned room (or a bare floor) drawn by ray casting under rasterized bodies.

    Parameters
    ----------
    low, high : array-like
        Opposite corners of the room, world m, shape ``(3,)``; the floor is at
        ``low[2] = 0``.
    rgbs : array-like
        Colour of each surface's material, floats in [0, 1], shape ``(6, 3)``, in the order
        of :data:`SURFACE_NORMALS`.
    colours : array-like
        The same surfaces as the tiny renderer shades them, uint8, shape ``(6, 3)``
        (:meth:`measured` measures them).
    walls : bool
        Whether the room has walls and a ceiling. Without them, only the floor is drawn,
        from ``low`` to ``high`` in x and y; rays beyond it see nothing.
    """

    def __init__(self, low, high, rgbs, colours, *, walls: bool):
        self.low = np.array(low, dtype=float)
        self.high = np.array(high, dtype=float)
        self.rgbs = np.array(rgbs, dtype=float).reshape(6, 3)
        self.colours = np.array(colours, dtype=np.uint8).reshape(6, 3)
        self.walls = bool(walls)
        self._centre = (self.low + self.high) / 2
        self._half = ((self.high - self.low) / 2).astype(np.float32)
        # one 3-byte item per colour, so that a pixel's colour is one item to copy
        as_items = np.ascontiguousarray(self.colours).view(_RGB_ITEM).reshape(6)
        # colour by code = 8 · (axis the ray leaves through) + (which components are < 0)
        code = np.arange(24)
        axis, negative = code >> 3, (code[:, None] >> np.arange(3)) & 1
        palette = as_items[2 * axis + negative[code, axis]]
        rgbx = np.zeros((24, 4), dtype=np.uint8)  # as 4-byte items, the fourth byte unused
        rgbx[:, :3] = palette.view(np.uint8).reshape(24, 3)
        self._palette4 = rgbx.view(np.uint32).ravel()
        self._floor = as_items[5]
        self._last: tuple | None = None  # (pose and intrinsics, what _cast gave for them)

    @classmethod
    def measured(cls, client: BulletClient, low, high, *, walls: bool, floor_rgb, wall_rgb,
                 ceiling_rgb) -> RoomBackdrop:
        """A backdrop whose colours are measured in ``client``'s tiny renderer."""
        rgbs = (wall_rgb,) * 4 + (ceiling_rgb, floor_rgb)
        colours = [shaded_colour(client, rgb, normal) if walls or k == 5 else (0, 0, 0)
                   for k, (rgb, normal) in enumerate(zip(rgbs, SURFACE_NORMALS))]
        return cls(low, high, rgbs, colours, walls=walls)

    def build_quads(self, client: BulletClient) -> list[int]:
        """Add the same room to ``client`` as quad bodies for the rasterizer to draw (what
        the backdrop replaces; to check it against) and return their body ids."""
        (x0, y0, z0), (x1, y1, z1) = self.low, self.high
        floor = [(x0, y0, z0), (x1, y0, z0), (x1, y1, z0), (x0, y1, z0)]
        ceiling = [(x, y, z1) for x, y, _ in floor]
        surfaces = [(5, floor)]
        if self.walls:
            surfaces += [(0, [(x1, y0, z0), (x1, y1, z0), (x1, y1, z1), (x1, y0, z1)]),
                         (1, [(x0, y0, z0), (x0, y1, z0), (x0, y1, z1), (x0, y0, z1)]),
                         (2, [(x0, y1, z0), (x1, y1, z0), (x1, y1, z1), (x0, y1, z1)]),
                         (3, [(x0, y0, z0), (x1, y0, z0), (x1, y0, z1), (x0, y0, z1)]),
                         (4, ceiling)]
        uids = []
        for k, corners in surfaces:
            visual = client.createVisualShape(pybullet.GEOM_MESH,
                                              rgbaColor=[*self.rgbs[k].tolist(), 1.0],
                                              **quad_mesh(corners, SURFACE_NORMALS[k]))
            uids.append(client.createMultiBody(0.0, -1, visual, [0.0, 0.0, 0.0],
                                               useMaximalCoordinates=True))
        return uids

    def _cast(self, position, rotation, intrinsics: CameraIntrinsics):
        """The room seen from a camera pose: depth along the optical axis, shaded colour
        (one 3-byte item per pixel, or one for all) and which pixels see it (``None``:
        all), each ``(H, W)``; a depth of inf or NaN sees nothing."""
        rays = np.asarray(rotation, dtype=np.float32) @ pixel_rays(intrinsics)  # world, (3, N)
        offset = (self._centre - np.asarray(position, dtype=float)).astype(np.float32)
        shape = (intrinsics.height, intrinsics.width)
        with np.errstate(divide="ignore", invalid="ignore"):
            if self.walls:
                # leaving the box through the planes of axis k at (half_k + sign(r_k) c_k) / |r_k|,
                # c the box centre from the camera; NaN or inf where a ray runs along a plane
                # half |1/r| + c / r, in place (the temporaries cost as much as the sums)
                inverse = 1.0 / rays
                exit_ = np.abs(inverse)
                exit_ *= self._half[:, None]
                exit_ += np.multiply(offset[:, None], inverse, out=inverse)
                tx, ty, tz = exit_
                depth = np.fmin(tx, ty)
                np.fmin(depth, tz, out=depth)
                # the axis left through: 0 (x), 1 (y) or 2 (z); at an edge, the first
                not_x = tx != depth
                axis = not_x.view(np.uint8) + (not_x & (ty != depth)).view(np.uint8)
                negative = (rays < 0.0).view(np.uint8)
                code = (axis << 3) | negative[0] | (negative[1] << 1) | (negative[2] << 2)
                # colours looked up as 4-byte items (numpy's take is several times faster
                # on them than on 3-byte ones), then packed to RGB
                packed = np.take(self._palette4, code).view(np.uint8).reshape(*shape, 4)
                colour = cv2.cvtColor(packed, cv2.COLOR_RGBA2RGB).view(_RGB_ITEM)[..., 0]
                return depth.reshape(shape), colour, None
            # the floor alone, a square
            depth = -np.float32(position[2]) / rays[2]
            seen = depth >= 0.0
            for k in range(2):
                seen &= np.abs(depth * rays[k] - offset[k]) <= self._half[k]
        return depth.reshape(shape), self._floor, seen.reshape(shape)

    def draw_under(self, image: CameraImage, position: np.ndarray, rotation: np.ndarray,
                   intrinsics: CameraIntrinsics) -> CameraImage:
        """Fill the pixels of ``image`` where the room is nearer than what was drawn, in
        place (colour, depth, and -1, no body, in the segmentation); return ``image``.

        Parameters
        ----------
        image : CameraImage
            A render of the bodies alone, with ``intrinsics`` from ``position`` and
            ``rotation`` (the camera link's pose, as :func:`robot.camera.render` takes it).
            The camera must be inside the room.
        """
        key = (np.asarray(position, dtype=float).tobytes(),
               np.asarray(rotation, dtype=float).tobytes(), intrinsics)
        if self._last is None or self._last[0] != key:  # the room from a still head is kept
            self._last = (key, *self._cast(position, rotation, intrinsics))
        _, depth, colour, seen = self._last
        room = (depth < image.depth) if seen is None else (depth < image.depth) & seen
        np.copyto(image.rgb.view(_RGB_ITEM)[..., 0], colour, where=room)
        np.copyto(image.depth, depth, where=room)
        if image.segmentation is not None:
            image.segmentation[room] = -1
        return image
