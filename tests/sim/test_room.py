"""The room drawn by ray casting under the rasterized bodies, against the tiny renderer
drawing it as quads."""

import math
from pathlib import Path

import numpy as np
import pytest
import yaml

from robot import camera
from sim.room import RoomBackdrop, pixel_rays
from sim.scenario import parse_scenario
from sim.world import World

FIRE = Path(__file__).resolve().parents[2] / "data" / "scenarios" / "fire.yaml"
#: (yaw, pitch) of the head, degrees: the talkers, the fire, corners, looking up and down.
POSES = ((0, 0), (45, 0), (120, 10), (-100, -20), (30, 25), (77, -5), (60, 8), (-170, 5),
         (135, 0), (-45, 15))


def fire_world(room_size):
    raw = yaml.safe_load(FIRE.read_text())
    raw["world"]["room_size_m"] = room_size
    world = World(parse_scenario(raw, "fire.yaml"), np.random.default_rng(0))
    world.advance_to(1360)  # every body present, o4 walking in
    return world


@pytest.mark.parametrize("room_size", [[10.0, 10.0], [12.0, 9.5], [0, 0]])
def test_the_backdrop_draws_the_room_as_the_tiny_renderer_draws_its_quads(room_size):
    world = fire_world(room_size)
    try:
        drawn = []
        for yaw, pitch in POSES:
            world.head.reset(math.radians(yaw), math.radians(pitch))
            drawn.append(world.render())
        quads = world.backdrop.build_quads(world.client)
        differing = 0
        for (yaw, pitch), ours in zip(POSES, drawn):
            world.head.reset(math.radians(yaw), math.radians(pitch))
            position, rotation = world.head.camera_pose_world()
            world._draw_every_body()  # those out of view too
            reference = camera.render(world.client, position, rotation, world.head.camera)
            segmentation = np.where(np.isin(reference.segmentation, quads), -1,
                                    reference.segmentation)
            # the bodies are the rasterizer's in both: same pixels, same colours
            assert np.array_equal(ours.segmentation, segmentation), (yaw, pitch)
            bodies = segmentation >= 0
            assert np.array_equal(ours.rgb[bodies], reference.rgb[bodies])
            # the room: the same colour but along the edges between surfaces
            same = (ours.rgb == reference.rgb).all(axis=-1)
            differing += (~same).sum()
            room = same & ~bodies & (reference.depth < world.head.camera.far)
            assert ours.depth[room] == pytest.approx(reference.depth[room], abs=0.05)
        assert differing / (len(POSES) * ours.segmentation.size) < 0.0005
    finally:
        world.close()


def test_the_room_takes_its_six_shaded_colours_and_no_other():
    world = fire_world([10.0, 10.0])
    try:
        colours = {tuple(c) for c in world.backdrop.colours}
        assert len(colours) >= 4  # the floor, the ceiling, walls lit differently
        for yaw in range(-180, 180, 15):
            world.head.reset(math.radians(yaw))
            image = world.render()
            room = image.segmentation == -1
            assert room.sum() > 1000
            assert {tuple(c) for c in image.rgb[room]} <= colours
    finally:
        world.close()


def test_pixel_rays_are_one_metre_forward_and_span_the_field_of_view():
    intrinsics = camera.CameraIntrinsics(width=160, height=120)
    rays = pixel_rays(intrinsics).reshape(3, 120, 160)
    assert np.all(rays[0] == 1.0)
    tan_h = math.tan(intrinsics.horizontal_fov / 2)
    # column 0 is the image's left (+y), the last its right; the renderer's axis is at
    # column 80 (robot.vision)
    assert rays[1, 0, 0] == pytest.approx(tan_h)
    assert rays[1, 0, -1] == pytest.approx(-tan_h * (1 - 2 / 160))
    assert rays[1, 0, 80] == 0.0
    assert rays[2, 0, 0] > 0 > rays[2, -1, 0]  # row 0 is the top
    assert not pixel_rays(intrinsics).flags.writeable


def test_a_backdrop_without_walls_is_a_square_floor():
    backdrop = RoomBackdrop((-1.0, -1.0, 0.0), (1.0, 1.0, 3.0), np.full((6, 3), 0.5),
                            np.full((6, 3), 100), walls=False)
    intrinsics = camera.CameraIntrinsics(width=40, height=30, far=20.0)
    image = camera.CameraImage(rgb=np.zeros((30, 40, 3), np.uint8),
                               depth=np.full((30, 40), 20.0, np.float32),
                               segmentation=np.full((30, 40), 7, np.int32))
    # 1 m above the floor's centre, looking 45° down along +x: the floor's far edge, 1 m
    # ahead, is 45° down, on the image's middle row
    pitch = math.radians(45)
    rotation = np.array([[math.cos(pitch), 0.0, math.sin(pitch)],
                         [0.0, 1.0, 0.0],
                         [-math.sin(pitch), 0.0, math.cos(pitch)]])
    backdrop.draw_under(image, np.array([0.0, 0.0, 1.0]), rotation, intrinsics)
    floor = image.segmentation == -1
    assert floor[-1].all() and not floor[0].any()
    assert (image.rgb[floor] == 100).all() and (image.rgb[~floor] == 0).all()
    rows = np.nonzero(floor.any(axis=1))[0]
    assert abs(rows.min() - 15) <= 1
    # depth along the optical axis of the bottom-centre pixel: the ray hits the floor
    ray = rotation @ pixel_rays(intrinsics)[:, -20]
    assert image.depth[-1, 20] == pytest.approx(-1.0 / ray[2], rel=1e-5)
