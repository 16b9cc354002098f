"""The robot head: its URDF loaded into a PyBullet client, the neck motors and the poses of
its microphones and camera.

The URDF (``robot/urdf/head.urdf``, package data) has a fixed base and torso, a neck pan
joint ``neck_pan`` (yaw, about z, limits ±180°) and a neck tilt joint ``neck_tilt``
(pitch, about y, limits ±30°; by the right-hand rule a positive pitch looks *down*), a
spherical head of radius 0.0875 m whose centre is 1.10 m above the base, two microphone
links at ±0.0875 m along the head's y axis (left +) and a camera link 0.095 m ahead of the
head centre, looking along +x (intrinsics in :mod:`robot.camera`). See
:mod:`robot.geometry` for the dimensions as constants.

Joint angles are radians. The robot's base is not rotated, so the yaw joint angle is also
the head's azimuth in the world frame (counter-clockwise from +x).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from importlib import resources
from typing import NamedTuple, Sequence
from xml.etree import ElementTree

import numpy as np

from robot.bullet import BulletClient, pybullet, silenced_c_output
from robot.camera import CameraIntrinsics

#: Joint and link names of the URDF.
YAW_JOINT = "neck_pan"
PITCH_JOINT = "neck_tilt"
HEAD_LINK = "head_link"
LEFT_MIC_LINK = "left_mic_link"
RIGHT_MIC_LINK = "right_mic_link"
CAMERA_LINK = "camera_link"

#: Motor torque limit of both neck joints, N·m (enough to reach the speed limit in one
#: physics step; the head's inertia is 0.0046 kg·m²).
MOTOR_FORCE_NM = 20.0


def _urdf_resource():
    """The head URDF, package data, found through :mod:`importlib.resources` (never
    relative to the working directory)."""
    return resources.files("robot").joinpath("urdf", "head.urdf")


def load_urdf(client: BulletClient, base_position: Sequence[float] = (0.0, 0.0, 0.0)) -> int:
    """Load the head URDF (package data) with a fixed base; return its body unique id.

    PyBullet's C-level output while loading is silenced.
    """
    with resources.as_file(_urdf_resource()) as path, silenced_c_output():
        return client.loadURDF(str(path), basePosition=list(map(float, base_position)),
                               useFixedBase=True)


class JointLimits(NamedTuple):
    """A revolute joint's range, rad, and velocity limit, rad/s, as the URDF gives them."""

    lower: float
    upper: float
    velocity: float


@functools.cache
def yaw_joint_limits() -> JointLimits:
    """The neck pan joint's limits, read from the URDF without loading it into a world
    (for whoever models the head's turns elsewhere, such as the label-level twin of
    ``dwmod cosim``, and for :class:`sim.world.World`'s check of a scenario's head speed);
    :class:`Head` reads the same from PyBullet. Read once per process: the URDF is package
    data."""
    root = ElementTree.fromstring(_urdf_resource().read_text(encoding="utf-8"))
    limit = root.find(f"joint[@name='{YAW_JOINT}']/limit")
    return JointLimits(float(limit.get("lower")), float(limit.get("upper")),
                       float(limit.get("velocity")))


@dataclass(frozen=True)
class HeadFrames:
    """Where the head's links are at one moment, world frame (arrays read-only).

    Attributes
    ----------
    head_position : np.ndarray
        Head centre, m, ``(3,)``.
    head_rotation : np.ndarray
        Head orientation, ``(3, 3)`` (its x, y, z axes as columns).
    camera_position : np.ndarray
        Camera link origin, m, ``(3,)``.
    camera_rotation : np.ndarray
        Camera link orientation, ``(3, 3)``; it looks along the first column.
    microphones : np.ndarray
        Microphone positions, m, ``(2, 3)``; row 0 is the LEFT ear.
    """

    head_position: np.ndarray
    head_rotation: np.ndarray
    camera_position: np.ndarray
    camera_rotation: np.ndarray
    microphones: np.ndarray


class Head:
    """The robot head in a PyBullet world.

    Parameters
    ----------
    client : BulletClient
        The world to load the head into.
    base_position : sequence of float
        World position of the robot's base (on the floor), m, shape ``(3,)``.
    max_yaw_speed, max_pitch_speed : float, optional
        Maximum angular velocity of each neck joint, rad/s, in ``(0, limit]`` where limit
        is the URDF's velocity limit (6 rad/s); default: the limit.
    camera : CameraIntrinsics, optional
        Intrinsics of the head camera (default :class:`CameraIntrinsics()`).

    Notes
    -----
    Both joints are held under position control from the start (an uncommanded joint
    goes limp). PyBullet ignores the URDF velocity limit, so the speed is given to the
    motor as ``maxVelocity``; with a position gain of 1 the joint turns at that speed
    until it is within one physics step of the target, then stops on it.

    Attributes
    ----------
    resets : int
        How many times :meth:`reset` has put the neck somewhere at once (for whoever
        keeps the link frames of a moment, such as ``sim.world.World.head_frames``).
    """

    def __init__(self, client: BulletClient, base_position: Sequence[float] = (0.0, 0.0, 0.0),
                 *, max_yaw_speed: float | None = None, max_pitch_speed: float | None = None,
                 camera: CameraIntrinsics | None = None):
        self.client = client
        self.body_id = load_urdf(client, base_position)
        self.camera = camera if camera is not None else CameraIntrinsics()
        joints: dict[str, int] = {}
        links: dict[str, int] = {}
        limits: dict[str, tuple[float, float, float]] = {}
        for index in range(client.getNumJoints(self.body_id)):
            info = client.getJointInfo(self.body_id, index)
            joint_name, link_name = info[1].decode(), info[12].decode()
            joints[joint_name] = index
            links[link_name] = index
            limits[joint_name] = (float(info[8]), float(info[9]), float(info[11]))
        self._yaw_index = joints[YAW_JOINT]
        self._pitch_index = joints[PITCH_JOINT]
        self._head_link = links[HEAD_LINK]
        self._mic_links = [links[LEFT_MIC_LINK], links[RIGHT_MIC_LINK]]
        self._camera_link = links[CAMERA_LINK]
        self._frame_links = [self._head_link, self._camera_link, *self._mic_links]
        #: Links rigid with the camera and wholly behind it, which its images never show: the
        #: head sphere (it reaches 0.0875 m ahead of its centre, the camera sits 0.095 m
        #: ahead) and the microphones on its sides.
        self.links_behind_camera = (self._head_link, *self._mic_links)
        self.resets = 0
        self._limits = {YAW_JOINT: limits[YAW_JOINT][:2], PITCH_JOINT: limits[PITCH_JOINT][:2]}
        self._max_speed = {
            YAW_JOINT: _check_speed(max_yaw_speed, YAW_JOINT, limits[YAW_JOINT][2]),
            PITCH_JOINT: _check_speed(max_pitch_speed, PITCH_JOINT, limits[PITCH_JOINT][2]),
        }
        self._target: tuple[float, float] | None = None  # none given yet
        self.set_target(0.0, 0.0)

    # -- limits and speeds ------------------------------------------------------------

    @property
    def yaw_limits(self) -> tuple[float, float]:
        """(lower, upper) of the yaw joint, rad."""
        return self._limits[YAW_JOINT]

    @property
    def pitch_limits(self) -> tuple[float, float]:
        """(lower, upper) of the pitch joint, rad (positive looks down)."""
        return self._limits[PITCH_JOINT]

    @property
    def max_yaw_speed(self) -> float:
        """Maximum yaw angular velocity, rad/s."""
        return self._max_speed[YAW_JOINT]

    @property
    def max_pitch_speed(self) -> float:
        """Maximum pitch angular velocity, rad/s."""
        return self._max_speed[PITCH_JOINT]

    @property
    def target(self) -> tuple[float, float]:
        """The commanded (yaw, pitch), rad."""
        return self._target

    # -- commands ---------------------------------------------------------------------

    def set_target(self, yaw: float, pitch: float = 0.0) -> None:
        """Command the neck to turn to ``(yaw, pitch)`` at its maximum speeds.

        Parameters
        ----------
        yaw : float
            Target pan angle, rad (counter-clockwise, +left).
        pitch : float
            Target tilt angle, rad (positive looks down).

        Raises
        ------
        ValueError
            When a target is not finite or outside its joint's limits; the message names
            the joint and the limits.

        Notes
        -----
        The target the motors were last given is not sent again (it would be two PyBullet
        calls to the same effect); a motor command sent to the client from outside is not
        seen.
        """
        yaw = self._check_target(YAW_JOINT, yaw)
        pitch = self._check_target(PITCH_JOINT, pitch)
        if (yaw, pitch) == self._target:
            return  # the motors are given this target already
        for index, joint, angle in ((self._yaw_index, YAW_JOINT, yaw),
                                    (self._pitch_index, PITCH_JOINT, pitch)):
            self.client.setJointMotorControl2(
                self.body_id, index, pybullet.POSITION_CONTROL, targetPosition=angle,
                targetVelocity=0.0, maxVelocity=self._max_speed[joint], force=MOTOR_FORCE_NM,
                positionGain=1.0, velocityGain=1.0)
        self._target = (yaw, pitch)

    def reset(self, yaw: float, pitch: float = 0.0) -> None:
        """Put the neck at ``(yaw, pitch)`` at rest at once, and hold it there.

        Raises
        ------
        ValueError
            As :meth:`set_target`.
        """
        self.set_target(yaw, pitch)
        self.client.resetJointState(self.body_id, self._yaw_index, self._target[0], 0.0)
        self.client.resetJointState(self.body_id, self._pitch_index, self._target[1], 0.0)
        self.resets += 1

    def _check_target(self, joint: str, angle: float) -> float:
        lower, upper = self._limits[joint]
        angle = float(angle)
        tolerance = 1e-9  # math.radians(180) may round past π
        if not math.isfinite(angle) or not lower - tolerance <= angle <= upper + tolerance:
            raise ValueError(
                f"joint {joint}: target {angle:.4f} rad ({math.degrees(angle):.1f}°) is "
                f"outside its limits [{lower:.4f}, {upper:.4f}] rad "
                f"([{math.degrees(lower):.1f}°, {math.degrees(upper):.1f}°])")
        return min(max(angle, lower), upper)

    # -- state ------------------------------------------------------------------------

    def joint_angles(self) -> tuple[float, float]:
        """The current (yaw, pitch), rad."""
        yaw, pitch = self.client.getJointStates(self.body_id, [self._yaw_index, self._pitch_index])
        return float(yaw[0]), float(pitch[0])

    def joint_velocities(self) -> tuple[float, float]:
        """The current (yaw, pitch) angular velocities, rad/s."""
        yaw, pitch = self.client.getJointStates(self.body_id, [self._yaw_index, self._pitch_index])
        return float(yaw[1]), float(pitch[1])

    def _link_frame(self, link: int) -> tuple[np.ndarray, np.ndarray]:
        # indices 4 and 5: the link frame (the URDF joint frame), not the centre of mass
        state = self.client.getLinkState(self.body_id, link, computeForwardKinematics=True)
        return _pose(state[4], state[5])

    def microphone_positions_world(self) -> np.ndarray:
        """World positions of the microphones, m, shape ``(2, 3)``; row 0 is the LEFT ear."""
        states = self.client.getLinkStates(self.body_id, self._mic_links,
                                           computeForwardKinematics=True)
        return np.array([state[4] for state in states], dtype=float)

    def head_pose_world(self) -> tuple[np.ndarray, np.ndarray]:
        """Head centre, m, shape ``(3,)``, and head orientation, shape ``(3, 3)``.

        The orientation's columns are the head's x (forward), y (left) and z (up) axes in
        world coordinates, so ``rotation.T @ (p - position)`` is point ``p`` in the head
        frame.
        """
        return self._link_frame(self._head_link)

    def link_frames(self) -> HeadFrames:
        """The head's, the camera's and the microphones' frames now, from one forward
        kinematics call (the three methods below make one each)."""
        head, camera, left, right = self.client.getLinkStates(
            self.body_id, self._frame_links, computeForwardKinematics=True)
        # two arrays, and the frames as views of them (read-only like them): each array
        # made costs about as much as the arithmetic on it, and the loop asks every frame
        positions = np.array([head[4], camera[4], left[4], right[4]], dtype=float)
        rotations = np.array([pybullet.getMatrixFromQuaternion(head[5]),
                              pybullet.getMatrixFromQuaternion(camera[5])],
                             dtype=float).reshape(2, 3, 3)
        positions.flags.writeable = rotations.flags.writeable = False
        return HeadFrames(positions[0], rotations[0], positions[1], rotations[1], positions[2:])

    def camera_pose_world(self) -> tuple[np.ndarray, np.ndarray]:
        """Camera link origin, m, shape ``(3,)``, and orientation, shape ``(3, 3)``.

        The camera looks along the orientation's first column.
        """
        return self._link_frame(self._camera_link)


def _pose(position, quaternion) -> tuple[np.ndarray, np.ndarray]:
    rotation = np.array(pybullet.getMatrixFromQuaternion(quaternion), dtype=float).reshape(3, 3)
    return np.array(position, dtype=float), rotation


def _check_speed(value: float | None, joint: str, limit: float) -> float:
    if value is None:
        return limit
    value = float(value)
    if not 0.0 < value <= limit:
        raise ValueError(f"joint {joint}: maximum speed must be in (0, {limit:g}] rad/s "
                         f"(the URDF velocity limit), got {value:g} rad/s")
    return value
