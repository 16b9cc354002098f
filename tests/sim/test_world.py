"""The PyBullet world: physical scenario fields, scene bodies, ground truth and the camera."""

import math

import numpy as np
import pytest

from robot import camera
from robot.geometry import HEAD_CENTRE_HEIGHT_M
from sim import scene
from sim.errors import InputError
from sim.scenario import parse_scenario
from sim.world import World

CLOTHING = [0.20, 0.45, 0.85]


def scenario_dict(**world):
    """Two persons talking (o1 at +30°, o2 at -30°), a fire (o3, straight ahead, from frame
    50), and o4 who walks in from the back-right corner at frame 100."""
    d = {
        "name": "test", "n_frames": 400,
        "modalities": [{"name": "audio", "labels": ["talking", "crackling"]},
                       {"name": "visual", "labels": ["person", "fire"], "needs_view": True}],
        "objects": [
            {"id": 1, "azimuth_deg": 30,
             "labels": {"audio": [[0, 400, "talking"]], "visual": [[0, 400, "person"]]},
             "body": {"kind": "person", "distance_m": 2.0, "appearance": {"rgb": CLOTHING}}},
            {"id": 2, "azimuth_deg": -30,
             "labels": {"audio": [[0, 400, "talking"]], "visual": [[0, 400, "person"]]}},
            {"id": 3, "azimuth_deg": 0, "present": [50, 400],
             "labels": {"audio": [[50, 400, "crackling"]], "visual": [[50, 400, "fire"]]},
             "body": {"kind": "fire", "distance_m": 2.5}},
            {"id": 4, "azimuth_deg": -90, "present": [100, 400],
             "labels": {"visual": [[100, 400, "person"]]},
             "body": {"x_m": 3.0, "y_m": -3.5,
                      "motion": {"speed_m_s": 1.25,
                                 "waypoints": [{"x_m": 0.0, "y_m": -3.0},
                                               {"azimuth_deg": -90, "distance_m": 2.0}]}}},
        ],
    }
    if world:
        d["world"] = world
    return d


def parse(d):
    return parse_scenario(d, "test.yaml")


@pytest.fixture
def world():
    w = World(parse(scenario_dict()), np.random.default_rng(0))
    yield w
    w.close()


def label_level():
    d = scenario_dict()
    for o in d["objects"]:
        o.pop("body", None)
    return d


# -- scenario fields ------------------------------------------------------------------


def test_a_label_level_scenario_keeps_no_physical_fields_and_gets_default_bodies():
    s = parse(label_level())
    assert s.world is None
    assert all(o.body is None for o in s.objects)
    world, bodies = scene.resolve_scene(s)
    assert world == scene.WorldSpec()
    assert [b.kind for b in bodies] == ["person", "person", "fire", "person"]
    for o, b in zip(s.objects, bodies):
        assert math.atan2(b.position[1], b.position[0]) == pytest.approx(o.azimuth)
        assert math.hypot(*b.position) == pytest.approx(scene.WorldSpec().default_distance)
    assert bodies[0].appearance.rgb != bodies[1].appearance.rgb  # distinct clothing


def test_a_physical_scenario_fills_every_body_with_stated_defaults():
    s = parse(scenario_dict(robot_x_m=0.5, camera={"width_px": 80, "height_px": 60}))
    assert s.world.robot_position == (0.5, 0.0)
    assert (s.world.camera_width, s.world.camera_height) == (80, 60)
    o1, o2, o3, o4 = (o.body for o in s.objects)
    assert o1.appearance.rgb == tuple(CLOTHING)
    assert o2.kind == "person" and o2.height == scene.DEFAULT_HEIGHT_M["person"]
    assert o2.position == pytest.approx((0.5 + 2 * math.cos(math.radians(-30)), -1.0))
    assert o3.kind == "fire" and o3.position == pytest.approx((3.0, 0.0))
    assert o4.position == (3.0, -3.5)
    assert o4.motion.waypoints[1] == pytest.approx((0.5, -2.0))
    assert o4.motion.start_s == pytest.approx(100 * 0.02)  # the object's first frame


def test_a_hex_colour_and_a_prop_are_accepted():
    d = scenario_dict()
    d["objects"][1]["body"] = {"kind": "prop", "appearance": {"rgb": "#ff8000"}}
    body = parse(d).objects[1].body
    assert body.kind == "prop"
    assert body.appearance.rgb == pytest.approx((1.0, 128 / 255, 0.0))


def bad(change, field, *words):
    d = scenario_dict()
    change(d)
    with pytest.raises(InputError) as error:
        parse(d)
    assert error.value.field == field
    for word in words:
        assert word in error.value.problem
    return error.value


def test_an_object_inside_the_head_is_refused():
    bad(lambda d: d["objects"][0]["body"].update(distance_m=0.1), "objects[0].body.distance_m",
        "inside the robot")
    bad(lambda d: d["objects"][1].update(body={"x_m": 0.0, "y_m": 0.2}), "objects[1].body.x_m",
        "inside the robot")


def test_a_walk_through_the_robot_is_refused():
    def walk_through(d):
        d["objects"][3]["body"]["motion"]["waypoints"] = [{"x_m": -3.0, "y_m": 3.0}]
    bad(walk_through, "objects[3].body.motion.waypoints[0]", "inside the robot")


def test_overlapping_bodies_are_refused_naming_both():
    def overlap(d):
        d["objects"][1]["body"] = {"x_m": 1.9, "y_m": 1.1}
    error = bad(overlap, "objects[1].body", "overlaps objects[0]", "frame 0")
    assert "0.25 + 0.25" in error.problem


def test_bodies_that_meet_only_while_one_is_absent_do_not_overlap():
    d = scenario_dict()
    d["objects"][0]["present"] = [0, 50]  # o1 leaves before the fire appears at its place
    d["objects"][0]["labels"] = {"visual": [[0, 50, "person"]]}
    d["objects"][2]["azimuth_deg"] = 30   # where its body is put
    d["objects"][2]["body"] = {"kind": "fire", "x_m": 1.732, "y_m": 1.0}
    assert parse(d).objects[2].body.position == (1.732, 1.0)


def test_a_body_away_from_its_objects_azimuth_is_refused():
    """The label level and the ideal schedule know an object by its azimuth_deg only."""
    def elsewhere(d):
        d["objects"][2]["body"] = {"kind": "fire", "x_m": 2.349, "y_m": 0.855}  # 20°, not 0°
    error = bad(elsewhere, "objects[2].body", "stands at azimuth 20.0°")
    assert "azimuth_deg is 0.0°" in error.problem

    def walk_elsewhere(d):
        d["objects"][3]["body"]["motion"]["waypoints"][-1] = {"azimuth_deg": -60,
                                                              "distance_m": 2.0}
    bad(walk_elsewhere, "objects[3].body", "ends its walk at azimuth -60.0°")


def test_a_walk_into_another_body_is_refused_at_the_frame_it_happens():
    def collide(d):
        d["objects"][3]["body"]["motion"]["waypoints"] = [{"x_m": 2.0, "y_m": -1.2}]
    bad(collide, "objects[3].body", "overlaps objects[1]")


def test_a_missing_appearance_colour_is_refused():
    bad(lambda d: d["objects"][0]["body"].update(appearance={"skin_rgb": [1, 1, 1]}),
        "objects[0].body.appearance.rgb", "missing")
    bad(lambda d: d["objects"][0]["body"].update(appearance={"rgb": [1.2, 0, 0]}),
        "objects[0].body.appearance.rgb[0]", "<= 1")
    bad(lambda d: d["objects"][0]["body"].update(appearance={"rgb": [1, 0]}),
        "objects[0].body.appearance.rgb", "[r, g, b]")


def test_waypoints_with_zero_speed_are_refused():
    bad(lambda d: d["objects"][3]["body"]["motion"].update(speed_m_s=0),
        "objects[3].body.motion.speed_m_s", "> 0")
    bad(lambda d: d["objects"][3]["body"]["motion"].update(waypoints=[]),
        "objects[3].body.motion.waypoints", "at least one")
    bad(lambda d: d["objects"][3]["body"]["motion"].pop("speed_m_s"),
        "objects[3].body.motion.speed_m_s", "missing")


@pytest.mark.parametrize("change, field", [
    (lambda d: d["objects"][0]["body"].update(kind="dragon"), "objects[0].body.kind"),
    (lambda d: d["objects"][0]["body"].update(x_m=1.0), "objects[0].body.y_m"),
    (lambda d: d["objects"][0]["body"].update(height_m=-1), "objects[0].body.height_m"),
    (lambda d: d["objects"][0]["body"].update(colour=[1, 0, 0]), "objects[0].body.colour"),
    (lambda d: d["objects"][3]["body"].update(x_m=7.0), "objects[3].body.x_m"),
    (lambda d: d["objects"][3]["body"]["motion"].update(start_frame=400),
     "objects[3].body.motion.start_frame"),
    (lambda d: d.update(world={"physics_substeps": 0}), "world.physics_substeps"),
    (lambda d: d.update(world={"camera": {"horizontal_fov_deg": 180}}),
     "world.camera.horizontal_fov_deg"),
])
def test_other_bad_physical_fields_name_the_field(change, field):
    bad(change, field)


# -- the world ------------------------------------------------------------------------


def test_the_frame_is_divided_into_physics_steps(world):
    assert world.physics_substeps == 5
    assert world.physics_dt == pytest.approx(1 / 250)
    assert (world.frame_index, world.time_s) == (0, 0.0)
    world.step_frame()
    world.step_frame()
    assert (world.frame_index, world.time_s) == (2, pytest.approx(0.04))
    with pytest.raises(ValueError, match="before the current frame"):
        world.advance_to(1)


def test_a_joint_target_outside_the_limits_is_refused_in_the_world(world):
    with pytest.raises(ValueError, match="neck_tilt"):
        world.head.set_target(0.0, math.radians(45))


def test_a_head_faster_than_the_urdf_allows_is_an_input_error():
    d = scenario_dict()
    d["head"] = {"max_speed_deg_s": 1000}
    with pytest.raises(InputError, match=r"1000°/s is faster than the robot's neck turns "
                                         r"\(at most 344°/s") as error:
        World(parse(d), np.random.default_rng(0))
    assert error.value.field == "head.max_speed_deg_s"


def test_the_camera_sees_the_scenarios_field_of_view():
    d = scenario_dict()
    d["field_of_view_deg"] = 90
    assert math.degrees(parse(d).world.camera_horizontal_fov) == pytest.approx(90.0)
    d.setdefault("world", {})["camera"] = {"horizontal_fov_deg": 60}
    with pytest.raises(InputError, match=r"world\.camera\.horizontal_fov_deg: 60° differs "
                                         r"from field_of_view_deg \(90°\)"):
        parse(d)
    d["world"]["camera"] = {"horizontal_fov_deg": 90}
    assert math.degrees(parse(d).world.camera_horizontal_fov) == pytest.approx(90.0)
    # wider than a camera: the label level takes it, the world refuses it
    del d["world"]["camera"]
    d["field_of_view_deg"] = 200
    wide = parse(d)
    with pytest.raises(InputError, match=r"field_of_view_deg: 200° is wider than the head "
                                         r"camera can be drawn with \(at most 170°\)"):
        World(wide, np.random.default_rng(0))


def test_the_head_frames_are_those_of_the_current_frame(world):
    world.head.set_target(math.radians(40))
    for _ in range(3):
        world.step_frame()
        frames = world.head_frames()
        assert frames is world.head_frames()  # one forward kinematics call per frame
        assert np.array_equal(frames.camera_rotation, world.head.camera_pose_world()[1])
    world.head.reset(math.radians(-60))  # and again after a reset
    assert np.array_equal(world.head_frames().camera_rotation, world.head.camera_pose_world()[1])
    assert not np.array_equal(world.head_frames().camera_rotation, frames.camera_rotation)


def test_ground_truth_in_the_world_and_in_the_head_frame(world):
    truth = world.ground_truth()
    assert list(truth.object_ids) == [1, 2, 3, 4]
    assert list(truth.present) == [True, True, False, False]
    assert truth.azimuth_world[:2] == pytest.approx(np.radians([30, -30]))
    person_mouth = world.bodies[0].source_height - HEAD_CENTRE_HEIGHT_M
    assert truth.distance[0] == pytest.approx(math.hypot(2.0, person_mouth))
    assert np.isnan(truth.azimuth_world[2:]).all() and not truth.in_view[2:].any()
    world.head.reset(math.radians(30))
    truth = world.ground_truth()
    assert truth.azimuth_head[:2] == pytest.approx(np.radians([0, -60]), abs=1e-6)
    assert truth.azimuth_world[:2] == pytest.approx(np.radians([30, -30]))
    assert list(truth.in_view[:2]) == [True, False]
    assert truth.elevation_head[0] == pytest.approx(math.atan2(person_mouth, 2.0))


def test_the_bearings_are_the_ground_truth_s_fields_bit_for_bit(world):
    # the loop reads World.bearings in place of ground_truth: absent objects (NaN), one
    # appearing, one walking, a turning head and a head reset
    world.head.set_target(math.radians(50))
    for frame in (0, 49, 50, 100, 130):
        world.advance_to(frame)
        if frame == 130:
            world.head.reset(math.radians(-20))
        bearings, truth = world.bearings(), world.ground_truth()
        for name in ("present", "position_world", "azimuth_world"):
            a, b = getattr(bearings, name), getattr(truth, name)
            assert a.dtype == b.dtype and a.shape == b.shape
            assert a.tobytes() == b.tobytes(), (frame, name)


def test_the_labels_of_each_body_are_queryable(world):
    world.advance_to(60)
    labels = world.labels()
    assert labels[3] == {"audio": "crackling", "visual": "fire"}
    assert labels[4] == {"audio": "none", "visual": "none"}


def centre_row_pixel(image):
    h, w = image.rgb.shape[:2]
    return image.rgb[h // 2, w // 2].astype(float) / 255.0


def test_facing_a_person_it_fills_the_centre_columns_in_its_clothing_colour(world):
    world.head.reset(math.radians(30))
    image = world.render()
    ids = world.object_id_image(image.segmentation)
    columns = np.nonzero((ids == 1).any(axis=0))[0]
    width = image.rgb.shape[1]
    assert columns.size > 0
    assert columns.min() <= width // 2 <= columns.max()
    assert abs(columns.mean() - (width - 1) / 2) < 2.0  # centred
    # the centre row looks horizontally at the head's height: the person's torso
    seen = centre_row_pixel(image)
    assert ids[image.rgb.shape[0] // 2, width // 2] == 1
    expected = np.array(CLOTHING)
    assert seen / seen.max() == pytest.approx(expected / expected.max(), abs=0.03)
    assert 0.5 <= seen.max() / expected.max() <= 1.05  # lit, not blown out
    assert image.depth[image.rgb.shape[0] // 2, width // 2] == pytest.approx(
        2.0 - 0.095 - 0.11, abs=0.05)  # the torso's front face, from the camera


def test_every_pixel_is_the_room_or_a_scene_body_from_every_head_pose(world):
    # the floor's collision plane is drawn by the tiny renderer unless hidden: chequered,
    # it showed through the floor from some poses (yaw 170°, or 60° looking 8° down)
    world.advance_to(120)  # every body present
    shown = np.array([-1] + [uid for uids in world.body_uids.values() for uid in uids])
    for yaw in range(-180, 180, 10):
        for pitch in (0.0, 8.0):
            world.head.reset(math.radians(yaw), math.radians(pitch))
            segmentation = world.render().segmentation
            assert np.isin(segmentation, shown).all(), (yaw, pitch)


def test_facing_away_the_person_is_absent(world):
    world.head.reset(math.radians(30 - 180))
    ids = world.object_id_image(world.render().segmentation)
    assert not (ids == 1).any()


def test_an_absent_body_is_not_seen_until_it_appears(world):
    world.head.reset(0.0)
    assert not (world.object_id_image(world.render().segmentation) == 3).any()
    world.advance_to(50)
    image = world.render()
    ids = world.object_id_image(image.segmentation)
    assert (ids == 3).any()
    flame = image.rgb[ids == 3].astype(float)
    assert (flame[:, 0] > flame[:, 2]).mean() > 0.9  # orange-red, not blue


def test_a_moving_body_reaches_its_waypoints_when_its_speed_says(world):
    body = world.bodies[3]
    legs = [math.dist((3.0, -3.5), (0.0, -3.0)), math.dist((0.0, -3.0), (0.0, -2.0))]
    arrival = [100 * 0.02 + legs[0] / 1.25, 100 * 0.02 + sum(legs) / 1.25]
    assert body.arrival_times()[1:] == pytest.approx(arrival)
    for waypoint, t in zip([(0.0, -3.0), (0.0, -2.0)], arrival):
        world.advance_to(round(t / world.frame_s))
        assert world.source_positions_world()[3, :2] == pytest.approx(
            waypoint, abs=1.25 * world.frame_s)
    world.advance_to(world.frame_index + 50)  # and it stays at the last one
    assert world.source_positions_world()[3, :2] == pytest.approx((0.0, -2.0))
    assert world.ground_truth().azimuth_world[3] == pytest.approx(-math.pi / 2)


def test_a_moving_body_is_drawn_where_it_walks(world):
    world.head.reset(math.radians(-90))
    world.advance_to(100)  # o4 appears in the corner, behind the head's view
    assert not (world.object_id_image(world.render().segmentation) == 4).any()
    world.advance_to(380)  # o4 has arrived 2 m to the robot's right
    ids = world.object_id_image(world.render().segmentation)
    columns = np.nonzero((ids == 4).any(axis=0))[0]
    assert abs(columns.mean() - (ids.shape[1] - 1) / 2) < 3.0


def run_and_render(seed, frames=60):
    with World(parse(scenario_dict()), np.random.default_rng(seed)) as w:
        w.head.set_target(0.0, math.radians(10))
        images = []
        for _ in range(frames):
            w.step_frame()
        for _ in range(3):
            w.advance_to(w.frame_index + 5)  # a flicker step (10 Hz) apart
            images.append(w.render())
        return images


def test_the_same_seed_gives_identical_images_and_another_seed_another_fire():
    first, second, other = run_and_render(3), run_and_render(3), run_and_render(4)
    for a, b in zip(first, second):
        assert np.array_equal(a.rgb, b.rgb)
        assert np.array_equal(a.depth, b.depth)
        assert np.array_equal(a.segmentation, b.segmentation)
    assert not np.array_equal(first[0].rgb, first[1].rgb)  # the fire flickers
    assert not all(np.array_equal(a.rgb, b.rgb) for a, b in zip(first, other))


def flame_changes(flicker_hz=None, frames=50):
    """Frames at which the camera's image of the fire changed over ``frames`` frames from
    its ignition (frame 50), the head still and facing it, and the flame's pixels at the
    first."""
    d = scenario_dict()
    if flicker_hz is not None:
        d["objects"][2]["body"]["appearance"] = {"flicker_hz": flicker_hz}
    with World(parse(d), np.random.default_rng(0)) as w:
        w.head.reset(0.0)
        w.advance_to(50)
        first = w.render()
        last, changes = first.rgb, []
        for _ in range(frames):
            w.step_frame()
            image = w.render().rgb
            if not np.array_equal(image, last):
                changes.append(w.frame_index)
            last = image
        return changes, first.rgb[w.object_id_image(first.segmentation) == 3]


def test_the_flame_changes_colour_flicker_hz_times_a_second_and_holds_in_between():
    changes, _ = flame_changes()  # the default, 10 Hz: every 5th 20 ms frame
    assert changes == list(range(55, 101, 5))
    assert flame_changes(25)[0] == list(range(52, 101, 2))
    assert flame_changes(50)[0] == list(range(51, 101))  # every frame, the most
    steady, flame = flame_changes(0)
    assert steady == []
    orange = (flame[:, 0] > flame[:, 1]) & (flame[:, 1] > flame[:, 2])
    assert orange.mean() > 0.9  # a fire's appearance without rgb keeps the flame colour


def test_a_flicker_faster_than_the_frames_is_refused():
    for value, problem in ((60, "<= 50"), (-1, ">= 0"), ("fast", "finite number")):
        bad(lambda d, value=value: d["objects"][2]["body"].update(appearance={"flicker_hz": value}),
            "objects[2].body.appearance.flicker_hz", problem)
    bad(lambda d: d["objects"][0]["body"].update(appearance={"rgb": CLOTHING, "flicker_hz": 5}),
        "objects[0].body.appearance.flicker_hz", "unknown")  # persons do not flicker


def test_a_kept_image_is_the_image_a_new_render_draws(world):
    # the head turns from the back (the fire flickering behind it) to the fire and the
    # talkers, holds the fire at the image's edges, and holds still while o4 walks in
    # behind and then beside it
    targets = ([math.radians(150)] * 80 + [0.0] * 40 + [math.radians(33)] * 30
               + [math.radians(-33)] * 30 + [math.radians(-60)] * 140 + [0.0] * 40)
    for n, yaw in enumerate(targets):
        world.head.set_target(yaw)
        world.step_frame()
        if n % 2:  # renders that skip frames gather their changes
            continue
        image = world.render()
        position, rotation = world.head.camera_pose_world()
        world._draw_every_body()  # those out of view too
        fresh = camera.render(world.client, position, rotation, world.head.camera)
        world.backdrop.draw_under(fresh, position, rotation, world.head.camera)
        assert np.array_equal(image.rgb, fresh.rgb), n
        assert np.array_equal(image.depth, fresh.depth), n
        assert np.array_equal(image.segmentation, fresh.segmentation), n
        assert image.frame_index == world.frame_index
    renders = len(targets) // 2
    assert 0.2 * renders < world.images_drawn < 0.8 * renders
    # a kept image is a copy: changing one changes nothing for the next
    image = world.render()
    image.rgb[:] = 0
    assert world.render().rgb.any()
    drawn = world.images_drawn
    world.render()
    assert world.images_drawn == drawn  # nothing changed
    world.forget_last_image()
    world.render()
    assert world.images_drawn == drawn + 1


def test_bodies_out_of_view_are_left_out_of_the_render_and_the_image_is_the_same(world):
    # the tiny renderer transforms every triangle of every body, in view or not; the
    # world has it skip those whose bounding sphere is out of view, and parked ones
    left_out = 0
    for frame in (60, 150, 380):  # o4 absent (parked), walking in, arrived
        world.advance_to(frame)
        for yaw in range(-180, 180, 4):
            for pitch in (-20.0, 0.0, 25.0):
                world.head.reset(math.radians(yaw), math.radians(pitch))
                image = world.render()
                left_out += sum(not body.drawn for body in world._bodies)
                position, rotation = world.head.camera_pose_world()
                world._draw_every_body()
                full = camera.render(world.client, position, rotation, world.head.camera)
                world.backdrop.draw_under(full, position, rotation, world.head.camera)
                assert np.array_equal(image.rgb, full.rgb), (frame, yaw, pitch)
                assert np.array_equal(image.depth, full.depth), (frame, yaw, pitch)
                assert np.array_equal(image.segmentation, full.segmentation), (frame, yaw, pitch)
    assert left_out > 0.4 * 3 * 90 * 3 * len(world.bodies)


def test_an_object_rendered_alone_shows_what_the_others_hide_and_they_come_back():
    d = scenario_dict()
    d["objects"][1]["azimuth_deg"] = 24  # o2 steps in front of o1, 1.2 m from the robot
    d["objects"][1]["body"] = {"kind": "person", "distance_m": 1.2}
    with World(parse(d), np.random.default_rng(0)) as world:
        world.advance_to(60)
        world.head.reset(math.radians(27))
        before = world.render()
        ids = world.object_id_image(before.segmentation)
        alone = world.object_id_image(world.render_alone(1).segmentation)
        assert set(np.unique(alone)) == {0, 1}  # the other bodies are parked
        assert ((ids == 1) <= (alone == 1)).all()  # alone, at least where it was seen
        assert (alone == 1).sum() > 1.5 * (ids == 1).sum()  # o2 hides much of it
        after = world.render()  # and the others are back where they were
        assert np.array_equal(after.rgb, before.rgb)
        assert np.array_equal(after.segmentation, before.segmentation)
        with pytest.raises(KeyError):
            world.render_alone(99)


def test_a_world_stepped_without_rendering_keeps_no_list_of_changes(world):
    world.head.reset(0.0)
    world.advance_to(60)  # the fire flickers in view from frame 50
    world.render()
    world.advance_to(60 + 10_000)
    assert world._changed is None  # it stopped counting: the next render draws
    drawn = world.images_drawn
    world.render()
    assert world.images_drawn == drawn + 1


def test_the_camera_renders_every_kth_frame():
    with World(parse(scenario_dict(camera={"every_n_frames": 3})), np.random.default_rng(0)) as w:
        frames = []
        for _ in range(7):
            frames.append(w.camera_image().frame_index)
            w.step_frame()
    assert frames == [0, 0, 0, 3, 3, 3, 6]


def test_camera_image_arrays_have_the_documented_shapes_and_types(world):
    image = world.render()
    assert image.rgb.shape == (120, 160, 3) and image.rgb.dtype == np.uint8
    assert image.depth.shape == (120, 160) and image.depth.dtype == np.float32
    assert image.segmentation.shape == (120, 160) and image.segmentation.dtype == np.int32
    assert image.rgb.flags.c_contiguous
    assert 0.05 <= image.depth.min() and image.depth.max() <= 20.0
    assert world.render(segmentation=False).segmentation is None


def test_a_label_level_scenario_can_be_rendered():
    with World(parse(label_level()), np.random.default_rng(0)) as w:
        w.head.reset(math.radians(-30))
        ids = w.object_id_image(w.render().segmentation)
    assert (ids == 2).any()
