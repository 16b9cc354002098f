"""The head URDF, its neck motors, and the poses of its microphones and camera."""

import math
import subprocess
import sys

import numpy as np
import pytest

from robot import geometry
from robot.bullet import direct_client, pybullet, silenced_c_output
from robot.camera import CameraIntrinsics, in_view, view_matrix
from robot.head import CAMERA_LINK, HEAD_LINK, PITCH_JOINT, YAW_JOINT, Head

FRAME_S = 0.02
SUBSTEPS = 5


@pytest.fixture
def client():
    c = direct_client()
    c.setGravity(0.0, 0.0, -9.81)
    c.setTimeStep(FRAME_S / SUBSTEPS)
    yield c
    with silenced_c_output():
        c.disconnect()
    c._client = -1


def run_frames(client, n):
    for _ in range(n * SUBSTEPS):
        client.stepSimulation()


def test_urdf_loads_with_the_documented_joints_and_links(client):
    head = Head(client)
    names = {client.getJointInfo(head.body_id, j)[1].decode(): client.getJointInfo(head.body_id, j)
             for j in range(client.getNumJoints(head.body_id))}
    assert names[YAW_JOINT][2] == pybullet.JOINT_REVOLUTE
    assert names[PITCH_JOINT][2] == pybullet.JOINT_REVOLUTE
    assert tuple(names[YAW_JOINT][13]) == (0.0, 0.0, 1.0)
    assert tuple(names[PITCH_JOINT][13]) == (0.0, 1.0, 0.0)
    assert {info[12].decode() for info in names.values()} >= {
        HEAD_LINK, "left_mic_link", "right_mic_link", CAMERA_LINK}
    # the fixed base does not fall under gravity
    base_before = client.getBasePositionAndOrientation(head.body_id)[0]
    run_frames(client, 10)
    assert client.getBasePositionAndOrientation(head.body_id)[0] == pytest.approx(base_before)


def test_geometry_constants_match_the_urdf(client):
    head = Head(client)
    centre, _ = head.head_pose_world()
    assert centre == pytest.approx([0.0, 0.0, geometry.HEAD_CENTRE_HEIGHT_M], abs=1e-6)
    mics = head.microphone_positions_world()
    assert mics[0] - centre == pytest.approx([0.0, geometry.MIC_OFFSET_M, 0.0], abs=1e-6)
    assert mics[1] - centre == pytest.approx([0.0, -geometry.MIC_OFFSET_M, 0.0], abs=1e-6)
    camera, _ = head.camera_pose_world()
    assert camera - centre == pytest.approx([geometry.CAMERA_OFFSET_M, 0.0, 0.0], abs=1e-6)
    sphere = [s for s in client.getCollisionShapeData(head.body_id, head._head_link)
              if s[2] == pybullet.GEOM_SPHERE]
    assert sphere[0][3][0] == pytest.approx(geometry.HEAD_RADIUS_M)
    base_disc = [v for v in client.getVisualShapeData(head.body_id)
                 if v[1] == -1 and v[2] == pybullet.GEOM_CYLINDER]
    assert max(v[3][1] for v in base_disc) == pytest.approx(geometry.FOOTPRINT_RADIUS_M)


@pytest.mark.parametrize("yaw, pitch, joint", [(3.2, 0.0, YAW_JOINT), (-3.2, 0.0, YAW_JOINT),
                                               (0.0, 0.6, PITCH_JOINT), (0.0, -0.6, PITCH_JOINT),
                                               (math.nan, 0.0, YAW_JOINT)])
def test_a_target_outside_the_limits_is_refused_naming_the_joint(client, yaw, pitch, joint):
    head = Head(client)
    with pytest.raises(ValueError, match=joint) as error:
        head.set_target(yaw, pitch)
    lower, upper = head.yaw_limits if joint == YAW_JOINT else head.pitch_limits
    assert f"{math.degrees(lower):.1f}°" in str(error.value)
    assert f"{math.degrees(upper):.1f}°" in str(error.value)
    assert head.target == (0.0, 0.0)  # nothing half-commanded


def test_joints_stay_within_their_limits_when_driven_to_them(client):
    head = Head(client, max_yaw_speed=6.0, max_pitch_speed=6.0)
    head.set_target(math.radians(180.0), math.radians(30.0))
    angles = []
    for _ in range(60):
        run_frames(client, 1)
        angles.append(head.joint_angles())
    angles = np.array(angles)
    assert angles[:, 0].max() <= head.yaw_limits[1] + 1e-6
    assert angles[:, 1].max() <= head.pitch_limits[1] + 1e-6
    assert angles[-1] == pytest.approx([math.pi, math.radians(30.0)], abs=1e-4)


@pytest.mark.parametrize("speed", [1.0, 2.5, 6.0])
def test_a_quarter_turn_at_maximum_speed_takes_its_time_within_one_frame(client, speed):
    head = Head(client, max_yaw_speed=speed)
    head.set_target(math.pi / 2)
    reached = None
    for n in range(1, 200):
        run_frames(client, 1)
        yaw, _ = head.joint_angles()
        if reached is None and abs(yaw - math.pi / 2) < math.radians(0.1):
            reached = n * FRAME_S
    expected = (math.pi / 2) / speed
    assert reached is not None
    assert abs(reached - expected) <= FRAME_S
    assert head.joint_angles()[0] == pytest.approx(math.pi / 2, abs=1e-6)  # and it stays


def test_the_head_never_turns_faster_than_its_maximum_speed(client):
    head = Head(client, max_yaw_speed=2.0)
    head.set_target(-math.pi / 2)
    previous = head.joint_angles()[0]
    for _ in range(50):
        run_frames(client, 1)
        yaw = head.joint_angles()[0]
        assert abs(yaw - previous) <= 2.0 * FRAME_S * (1 + 1e-6)
        previous = yaw


@pytest.mark.parametrize("yaw_deg, pitch_deg", [(90.0, 0.0), (-135.0, 0.0), (40.0, 20.0),
                                                (-10.0, -25.0)])
def test_after_a_turn_microphones_and_camera_are_where_the_geometry_says(client, yaw_deg, pitch_deg):
    head = Head(client, base_position=(1.0, -2.0, 0.0))
    yaw, pitch = math.radians(yaw_deg), math.radians(pitch_deg)
    head.set_target(yaw, pitch)
    run_frames(client, 100)
    centre = np.array([1.0, -2.0, geometry.HEAD_CENTRE_HEIGHT_M])
    a = geometry.MIC_OFFSET_M
    left = centre + a * np.array([-math.sin(yaw), math.cos(yaw), 0.0])
    mics = head.microphone_positions_world()
    assert np.abs(mics[0] - left).max() < 1e-3
    assert np.abs(mics[1] - (2 * centre - left)).max() < 1e-3
    # the tilt axis passes through the head centre; a positive pitch looks down
    forward = np.array([math.cos(yaw) * math.cos(pitch), math.sin(yaw) * math.cos(pitch),
                        -math.sin(pitch)])
    position, rotation = head.camera_pose_world()
    assert np.abs(position - (centre + geometry.CAMERA_OFFSET_M * forward)).max() < 1e-3
    assert rotation[:, 0] == pytest.approx(forward, abs=1e-4)
    head_position, head_rotation = head.head_pose_world()
    assert head_position == pytest.approx(centre, abs=1e-4)
    assert head_rotation.T @ head_rotation == pytest.approx(np.eye(3), abs=1e-9)


def test_link_frames_are_the_poses_each_method_gives_and_read_only(client):
    head = Head(client)
    head.set_target(math.radians(70), math.radians(-12))
    run_frames(client, 7)  # mid-turn
    frames = head.link_frames()
    head_position, head_rotation = head.head_pose_world()
    camera_position, camera_rotation = head.camera_pose_world()
    for got, want in ((frames.head_position, head_position), (frames.head_rotation, head_rotation),
                      (frames.camera_position, camera_position),
                      (frames.camera_rotation, camera_rotation),
                      (frames.microphones, head.microphone_positions_world())):
        assert np.array_equal(got, want)
        with pytest.raises(ValueError):
            got[0] = 0.0
    resets = head.resets
    head.reset(0.3)
    assert head.resets == resets + 1


def test_a_target_is_sent_to_the_motors_once_and_a_new_one_at_once(client):
    head = Head(client)
    sent = []
    command = client.setJointMotorControl2
    client.setJointMotorControl2 = lambda *a, **k: (sent.append(k["targetPosition"]),
                                                    command(*a, **k))
    for _ in range(5):
        head.set_target(0.5)
        run_frames(client, 1)
    head.set_target(-0.2)
    assert sent == [0.5, 0.0, -0.2, 0.0]  # yaw then pitch, each time the target changes
    run_frames(client, 25)
    assert head.joint_angles()[0] == pytest.approx(-0.2, abs=1e-3)


def test_reset_puts_the_head_there_at_once_and_holds_it(client):
    head = Head(client)
    head.reset(1.0, -0.2)
    assert head.joint_angles() == pytest.approx((1.0, -0.2))
    run_frames(client, 50)
    assert head.joint_angles() == pytest.approx((1.0, -0.2), abs=1e-6)


def test_a_speed_above_the_urdf_limit_is_refused(client):
    with pytest.raises(ValueError, match="neck_pan: maximum speed"):
        Head(client, max_yaw_speed=7.0)
    with pytest.raises(ValueError, match="neck_tilt: maximum speed"):
        Head(client, max_pitch_speed=0.0)


def test_the_yaw_limits_read_from_the_urdf_are_pybullets(client):
    from robot.head import yaw_joint_limits

    head = Head(client)
    limits = yaw_joint_limits()
    assert (limits.lower, limits.upper) == head.yaw_limits
    assert limits.velocity == head.max_yaw_speed


def test_view_and_projection_matrices_match_pybullets_own(client):
    intrinsics = CameraIntrinsics(width=160, height=120)
    expected = client.computeProjectionMatrixFOV(math.degrees(intrinsics.vertical_fov),
                                                 intrinsics.aspect, intrinsics.near,
                                                 intrinsics.far)
    assert intrinsics.projection_matrix() == pytest.approx(expected, rel=1e-6)
    head = Head(client)
    head.reset(0.7, 0.3)
    position, rotation = head.camera_pose_world()
    expected = client.computeViewMatrix(position, position + rotation[:, 0], rotation[:, 2])
    assert view_matrix(position, rotation) == pytest.approx(expected, abs=1e-6)


def test_camera_intrinsics_are_validated():
    assert CameraIntrinsics().focal_length_px == pytest.approx(80 / math.tan(math.radians(30)))
    with pytest.raises(ValueError, match="width"):
        CameraIntrinsics(width=0)
    with pytest.raises(ValueError, match="horizontal_fov"):
        CameraIntrinsics(horizontal_fov=math.pi)
    with pytest.raises(ValueError, match="near < far"):
        CameraIntrinsics(near=1.0, far=0.5)


def test_pybullet_prints_nothing_when_the_head_is_built():
    code = ("from robot.bullet import direct_client\n"
            "from robot.head import Head\n"
            "c = direct_client()\n"
            "Head(c).set_target(0.5)\n"
            "c.stepSimulation()\n")
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                            timeout=60)
    assert result.returncode == 0, result.stderr
    assert result.stdout == ""
    assert result.stderr == ""


def test_in_view_tests_points_and_spheres_against_the_frustum():
    intrinsics = CameraIntrinsics(width=160, height=120)  # 60° wide, 45° high
    yaw = math.radians(40)  # a camera at (1, 2, 1) turned 40° left
    rotation = np.array([[math.cos(yaw), -math.sin(yaw), 0.0],
                         [math.sin(yaw), math.cos(yaw), 0.0], [0.0, 0.0, 1.0]])
    position = np.array([1.0, 2.0, 1.0])

    def at(azimuth_deg, elevation_deg, distance):
        a, e = math.radians(40 + azimuth_deg), math.radians(elevation_deg)
        return position + distance * np.array([math.cos(e) * math.cos(a),
                                               math.cos(e) * math.sin(a), math.sin(e)])

    points = [at(0, 0, 3), at(29, 0, 3), at(31, 0, 3), at(-31, 0, 3), at(0, 21, 3),
              at(0, -25, 3), at(0, 0, 0.04), at(0, 0, 25), at(180, 0, 3),
              [np.nan, np.nan, np.nan]]
    assert in_view(position, rotation, intrinsics, points).tolist() == [
        True, True, False, False, True, False, False, False, False, False]
    assert in_view(position, rotation, intrinsics, points[0]).shape == ()
    # spheres 0.3 m across (2.9° at 3 m) whose centres are 1-2.6° outside reach into view
    radii = [0.0, 0.0, 0.15, 0.15, 0.0, 0.15, 0.0, 0.0, 0.15, 0.15]
    assert in_view(position, rotation, intrinsics, points, radii).tolist() == [
        True, True, True, True, True, True, False, False, False, False]


def test_a_client_binds_each_function_once_and_a_closed_one_reaches_no_other():
    first = direct_client()
    assert first.getNumBodies() == 0
    assert first.getNumBodies is first.getNumBodies  # bound once, kept
    with silenced_c_output():
        first.disconnect()
    second = direct_client()  # PyBullet may give it the closed client's id
    try:
        Head(second)
        with pytest.raises(pybullet.error):
            first.getNumBodies()
        assert second.getNumBodies() == 1
    finally:
        with silenced_c_output():
            second.disconnect()
