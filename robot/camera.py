"""The head camera: intrinsics and off-screen rendering.

The camera sits on ``camera_link`` of the head URDF and looks along the link's +x axis,
with +z up in the image (REP-103). Images are rendered by PyBullet's software tiny
renderer (``ER_TINY_RENDERER``), or by the EGL plugin where it was loaded; shadows are off
(they triple the cost of a render and carry nothing the visual expert uses).

Default intrinsics (:class:`CameraIntrinsics`): 160 × 120 pixels, 60° horizontal field of
view (46.8° vertical; focal length 138.6 px), near plane 0.05 m, far plane 20 m.
"""

from __future__ import annotations

import contextlib
import math
from dataclasses import dataclass, replace

import cv2
import numpy as np

from robot.bullet import BulletClient, pybullet, silenced_c_output

#: World direction towards the light of the renders: nearly overhead.
LIGHT_DIRECTION = (0.25, 0.15, 1.0)
#: Ambient, diffuse and specular light coefficients of the renders.
LIGHT_COEFFICIENTS = (0.75, 0.3, 0.03)


@dataclass(frozen=True)
class CameraIntrinsics:
    """A pinhole camera with square pixels.

    Attributes
    ----------
    width, height : int
        Image size, pixels (1 to 4096).
    horizontal_fov : float
        Full horizontal field of view, radians, in (0, π).
    near, far : float
        Clipping planes, m, ``0 < near < far``. ``far`` is also the depth of pixels that
        see nothing.
    """

    width: int = 160
    height: int = 120
    horizontal_fov: float = math.radians(60.0)
    near: float = 0.05
    far: float = 20.0

    def __post_init__(self):
        for name in ("width", "height"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or not 1 <= value <= 4096:
                raise ValueError(f"CameraIntrinsics.{name} must be an integer in [1, 4096] "
                                 f"pixels, got {value!r}")
        if not 0.0 < self.horizontal_fov < math.pi:
            raise ValueError("CameraIntrinsics.horizontal_fov must be in (0, π) radians, got "
                             f"{self.horizontal_fov!r}")
        if not 0.0 < self.near < self.far or not math.isfinite(self.far):
            raise ValueError(f"CameraIntrinsics needs 0 < near < far (finite), got near = "
                             f"{self.near!r} m, far = {self.far!r} m")

    @property
    def aspect(self) -> float:
        """Width over height."""
        return self.width / self.height

    @property
    def vertical_fov(self) -> float:
        """Full vertical field of view, radians: ``2 atan(tan(h/2) / aspect)``."""
        return 2.0 * math.atan(math.tan(self.horizontal_fov / 2.0) / self.aspect)

    @property
    def focal_length_px(self) -> float:
        """Focal length in pixels, ``(width / 2) / tan(h / 2)``."""
        return (self.width / 2.0) / math.tan(self.horizontal_fov / 2.0)

    def with_resolution(self, width: int, height: int) -> "CameraIntrinsics":
        """The same horizontal field of view and planes at another image size."""
        return replace(self, width=width, height=height)

    def projection_matrix(self) -> tuple[float, ...]:
        """OpenGL projection matrix, column-major, 16 floats (as PyBullet takes it).

        The same matrix as ``computeProjectionMatrixFOV(degrees(vertical_fov), aspect,
        near, far)``.
        """
        f = 1.0 / math.tan(self.vertical_fov / 2.0)
        n, far = self.near, self.far
        return (f / self.aspect, 0.0, 0.0, 0.0,
                0.0, f, 0.0, 0.0,
                0.0, 0.0, (far + n) / (n - far), -1.0,
                0.0, 0.0, 2.0 * far * n / (n - far), 0.0)


#: Camera-link axes → OpenGL eye axes: the eye's x (right) is the link's -y, its y (up)
#: the link's z, and it looks down its -z, i.e. along the link's +x.
_LINK_TO_EYE = np.array([[0.0, 0.0, -1.0],
                         [-1.0, 0.0, 0.0],
                         [0.0, 1.0, 0.0]])


def view_matrix(position: np.ndarray, rotation: np.ndarray) -> tuple[float, ...]:
    """OpenGL view matrix of a camera link, column-major, 16 floats.

    Parameters
    ----------
    position : np.ndarray
        Camera link origin in the world, m, shape ``(3,)``.
    rotation : np.ndarray
        Camera link orientation (link axes as columns, in world coordinates), shape
        ``(3, 3)``. The camera looks along the link's +x, with the link's +z up.
    """
    eye_to_world = np.asarray(rotation, dtype=float) @ _LINK_TO_EYE
    world_to_eye = np.eye(4)
    world_to_eye[:3, :3] = eye_to_world.T
    world_to_eye[:3, 3] = -eye_to_world.T @ np.asarray(position, dtype=float)
    return tuple(world_to_eye.T.ravel().tolist())


def in_view(position: np.ndarray, rotation: np.ndarray, intrinsics: CameraIntrinsics,
            centres, radius=0.0) -> np.ndarray:
    """Whether each point, or any of each sphere around it, may be inside the camera's view
    frustum (between the clipping planes and within the field of view).

    Parameters
    ----------
    position, rotation : np.ndarray
        The camera link's pose, as :func:`render` takes it.
    intrinsics : CameraIntrinsics
    centres : array-like
        Points or sphere centres, world m, shape ``(n, 3)`` (or ``(3,)`` for one); NaN
        rows are not in view.
    radius : float or array-like
        Sphere radii, m, ``(n,)`` or one for all; 0 for points.

    Returns
    -------
    np.ndarray
        Shape ``(n,)`` (or ``()``), bool; ``False`` only where none of the sphere is in view.
    """
    # in the camera link frame: x forward, y left, z up
    local = (np.asarray(centres, dtype=float) - position) @ rotation
    shape = local.shape[:-1]
    radii = np.broadcast_to(np.asarray(radius, dtype=float), shape)
    near, far = intrinsics.near, intrinsics.far
    half_h, half_v = intrinsics.horizontal_fov / 2, intrinsics.vertical_fov / 2
    cos_h, sin_h, cos_v, sin_v = (math.cos(half_h), math.sin(half_h),
                                  math.cos(half_v), math.sin(half_v))
    # point by point in plain floats (the world asks for a few, every frame, where a
    # dozen numpy calls cost more than the loop); a side plane's term is the signed
    # distance outside it; NaN compares False, so not in view
    inside = [x + r >= near and x - r <= far
              and abs(y) * cos_h - x * sin_h <= r and abs(z) * cos_v - x * sin_v <= r
              for (x, y, z), r in zip(local.reshape(-1, 3).tolist(), radii.ravel().tolist())]
    inside = np.array(inside, dtype=bool).reshape(shape)
    return inside if shape else inside[()]


@dataclass(frozen=True)
class CameraImage:
    """One rendered frame of the head camera.

    Attributes
    ----------
    rgb : np.ndarray
        Colour, shape ``(height, width, 3)``, uint8; row 0 is the top of the image and
        column 0 its left (the robot's left, +y).
    depth : np.ndarray
        Depth along the optical axis, m, shape ``(height, width)``, float32; ``far``
        where nothing is seen.
    segmentation : np.ndarray or None
        PyBullet body unique id seen at each pixel, -1 for none, shape
        ``(height, width)``, int32; ``None`` when not asked for.
    frame_index : int
        The world frame ``n`` the image was rendered at (-1 when rendered outside a world).
    """

    rgb: np.ndarray
    depth: np.ndarray
    segmentation: np.ndarray | None
    frame_index: int = -1


def render(client: BulletClient, position: np.ndarray, rotation: np.ndarray,
           intrinsics: CameraIntrinsics, *, segmentation: bool = True, egl: bool = False,
           frame_index: int = -1) -> CameraImage:
    """Render what a camera link sees.

    Parameters
    ----------
    client : BulletClient
        The world to render.
    position : np.ndarray
        Camera link origin, world frame, m, shape ``(3,)``.
    rotation : np.ndarray
        Camera link orientation, world frame, shape ``(3, 3)``.
    intrinsics : CameraIntrinsics
    segmentation : bool
        Return the segmentation mask too (costs nothing measurable with the tiny renderer).
    egl : bool
        Render through the EGL plugin (``ER_BULLET_HARDWARE_OPENGL``); it must have been
        loaded into ``client`` before the bodies were created.
    frame_index : int
        Stored in the result.

    Returns
    -------
    CameraImage
    """
    flags = 0 if segmentation else pybullet.ER_NO_SEGMENTATION_MASK
    # the EGL plugin reports its driver on C-level stdout when it first draws
    quiet = silenced_c_output() if egl else contextlib.nullcontext()
    with quiet:
        _, _, rgba, depth_buffer, seg = client.getCameraImage(
            intrinsics.width, intrinsics.height,
            viewMatrix=view_matrix(position, rotation),
            projectionMatrix=intrinsics.projection_matrix(),
            lightDirection=LIGHT_DIRECTION,
            lightAmbientCoeff=LIGHT_COEFFICIENTS[0],
            lightDiffuseCoeff=LIGHT_COEFFICIENTS[1],
            lightSpecularCoeff=LIGHT_COEFFICIENTS[2],
            shadow=0, flags=flags,
            renderer=pybullet.ER_BULLET_HARDWARE_OPENGL if egl else pybullet.ER_TINY_RENDERER)
    shape = (intrinsics.height, intrinsics.width)
    rgba = np.reshape(np.asarray(rgba, dtype=np.uint8), shape + (4,))
    rgb = cv2.cvtColor(rgba, cv2.COLOR_RGBA2RGB)  # a contiguous copy, 30 times faster than numpy's
    near, far = intrinsics.near, intrinsics.far
    # z = far·near / (far − (far − near)·d), d the OpenGL depth-buffer value in [0, 1]
    depth = far * near / (far - (far - near) * np.reshape(depth_buffer, shape))
    depth = np.clip(depth, near, far).astype(np.float32)  # float32 buffer rounding
    mask = np.reshape(seg, shape).astype(np.int32, copy=False) if segmentation else None
    return CameraImage(rgb=rgb, depth=depth, segmentation=mask, frame_index=frame_index)
