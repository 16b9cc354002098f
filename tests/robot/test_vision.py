"""The visual-label expert on rendered PyBullet scenes and on drawn images."""

import itertools
import math
from dataclasses import replace
from types import SimpleNamespace

import cv2
import numpy as np
import pytest
from scipy import stats

from robot.camera import CameraIntrinsics
from robot.label_errors import inject_label_errors
from robot.vision import FIRE, PERSON, UNKNOWN, VisionConfig, VisualLabelExpert, wrap_angle
from sim import scene
from sim.vision_eval import ORANGE_RGB, Case, Placement, build_scenario
from sim.world import World

LABELS = ("none", "person", "fire")
CAMERA = CameraIntrinsics()  # 160 x 120, 60° wide
IDENTITY = np.eye(3)


def expert(**kw):
    return VisualLabelExpert(VisionConfig(labels=LABELS, **kw), CAMERA)


def render(placements, yaw=0.4, size=(160, 120)):
    """Image, camera pose, head centre and true azimuths of a scene."""
    case = Case("test", tuple(Placement(*p) for p in placements), yaw, size)
    world = World(build_scenario(case), np.random.default_rng(0))
    try:
        image = world.render()
        position, rotation = world.head.camera_pose_world()
        origin, _ = world.head.head_pose_world()
        truth = world.ground_truth()
        return image, position, rotation, origin, truth.azimuth_world
    finally:
        world.close()


@pytest.fixture(scope="module")
def side_by_side():
    """An orange-clothed person and a fire, 3 m away, 10° left and right of the head."""
    return render([("person", ORANGE_RGB, 3.0, math.radians(10.0)),
                   ("fire", scene.DEFAULT_FIRE_RGB, 3.0, math.radians(-10.0))])


@pytest.mark.parametrize("rgb", scene.CLOTHING_PALETTE)
@pytest.mark.parametrize("distance", [1.5, 4.0])
def test_persons_in_every_clothing_colour_are_persons_with_their_bearing(rgb, distance):
    image, position, rotation, origin, azimuth = render([("person", rgb, distance, 0.15)])
    detections = expert().detect(image.rgb, position, rotation, origin)
    assert [d.label for d in detections] == [PERSON]
    assert abs(math.degrees(wrap_angle(detections[0].azimuth_world - azimuth[0]))) < 1.0


@pytest.mark.parametrize("size", [(80, 60), (160, 120), (320, 240)])
def test_a_person_straight_ahead_is_seen_straight_ahead_at_any_resolution(size):
    """The bearing is taken on the renderer's own pixel grid: half a pixel off, a person
    on the optical axis would be seen 0.38°, 0.19° and 0.09° to its side here."""
    image, position, rotation, origin, azimuth = render(
        [("person", scene.CLOTHING_PALETTE[0], 2.0, 0.0)], size=size)
    camera = CAMERA.with_resolution(*size)
    (person,) = VisualLabelExpert(VisionConfig(labels=LABELS), camera).detect(
        image.rgb, position, rotation, origin)
    error = math.degrees(wrap_angle(person.azimuth_world - azimuth[0]))
    assert abs(error) < 0.25 * math.degrees(camera.horizontal_fov) / size[0], error


@pytest.mark.parametrize("distance", [1.0, 2.0, 4.0, 6.0])
def test_a_fire_is_a_fire_with_its_bearing(distance):
    image, position, rotation, origin, azimuth = render(
        [("fire", scene.DEFAULT_FIRE_RGB, distance, -0.1)])
    detections = expert().detect(image.rgb, position, rotation, origin)
    assert [d.label for d in detections] == [FIRE]
    assert abs(math.degrees(wrap_angle(detections[0].azimuth_world - azimuth[0]))) < 1.0


def test_the_fire_is_told_from_an_orange_person_by_more_than_colour(side_by_side):
    image, position, rotation, origin, azimuth = side_by_side
    person, fire = expert().detect(image.rgb, position, rotation, origin)  # left to right
    assert (person.label, fire.label) == (PERSON, FIRE)
    # both are of the one warm colour class: the colour alone cannot tell them apart ...
    hsv = cv2.cvtColor(image.rgb, cv2.COLOR_RGB2HSV)
    for d in (person, fire):
        x, y, w, h = d.bbox
        hue_deg = 2.0 * np.median(hsv[y:y + h, x:x + w, 0][hsv[y:y + h, x:x + w, 1] > 115])
        assert hue_deg <= 62.0
    # ... the shape does: a head on a rectangle of one hue, pointed tongues of many
    assert person.has_head and not fire.has_head
    assert person.hue_spread_deg < 1.0 < fire.hue_spread_deg or fire.taper < 0.5 < person.taper
    assert person.fill > fire.fill
    labels = expert().label(image.rgb, position, rotation, azimuth, np.random.default_rng(0),
                            origin=origin)
    assert labels.labels.tolist() == [LABELS.index("person"), LABELS.index("fire")]


def test_an_orange_rectangle_without_a_head_is_not_a_person_and_with_one_it_is():
    image = np.full((120, 160, 3), (165, 160, 150), dtype=np.uint8)  # a wall
    cv2.rectangle(image, (66, 40), (94, 95), (230, 115, 25), thickness=-1)  # orange shirt
    found = expert().detect(image, np.array([0.0, 0.0, 1.1]), IDENTITY)
    assert [d.label for d in found] == [UNKNOWN]  # one hue, square-cut: no fire either
    cv2.circle(image, (80, 31), 8, (222, 176, 143), thickness=-1)  # a head on top
    found = expert().detect(image, np.array([0.0, 0.0, 1.1]), IDENTITY)
    assert [d.label for d in found] == [PERSON]
    assert found[0].has_head and found[0].distance_cue == "ground"
    # 1.1 m above the floor, its bottom row meets the floor 4.2 m away: 29 px is 0.9 m there
    assert found[0].distance == pytest.approx(1.1 * CAMERA.focal_length_px / 36.0 + 0.1, rel=0.02)


def test_a_person_shape_far_too_wide_for_its_distance_is_unknown():
    image = np.full((120, 160, 3), (165, 160, 150), dtype=np.uint8)
    cv2.rectangle(image, (30, 40), (130, 95), (40, 90, 200), thickness=-1)  # 3 m wide at 4.2 m
    cv2.circle(image, (80, 31), 8, (222, 176, 143), thickness=-1)
    (found,) = expert().detect(image, np.array([0.0, 0.0, 1.1]), IDENTITY)
    assert found.label == UNKNOWN and found.distance_cue == "ground"


def test_the_bearing_follows_the_pixel_column_and_the_camera_orientation():
    image = np.full((120, 160, 3), (165, 160, 150), dtype=np.uint8)
    yaw = math.radians(120.0)
    rotation = np.array([[math.cos(yaw), -math.sin(yaw), 0.0],
                         [math.sin(yaw), math.cos(yaw), 0.0], [0.0, 0.0, 1.0]])
    tip = [(40, 95), (44, 60), (48, 95)], [(46, 95), (50, 50), (54, 95)]  # tongues
    for points, colour in zip(tip, [(255, 170, 40), (250, 100, 10)]):
        cv2.fillPoly(image, [np.array(points)], colour)
    (fire,) = expert().detect(image, np.zeros(3) + [0, 0, 1.1], rotation)
    assert fire.label == FIRE
    # column u (continuous, pixel i covering [i, i + 1)) → azimuth atan((c_x − u) / f)
    # left of the optical axis, which the tiny renderer puts at c_x = W/2 + 1/2
    expected = math.atan((80.5 - fire.column) / CAMERA.focal_length_px)
    assert fire.azimuth_camera == pytest.approx(expected)
    assert fire.column == pytest.approx(47.5, abs=1.0)
    assert math.degrees(wrap_angle(fire.azimuth_world - yaw - expected)) == pytest.approx(0.0, abs=1e-6)


@pytest.mark.parametrize("pitch_deg", [-20.0, -10.0])
def test_a_persons_bearing_holds_with_the_head_pitched(pitch_deg):
    """With the camera pitched (here up, the persons' heads in the image) a pixel's
    azimuth depends on its row as well as its column: a person's bearing comes from its
    head's column and row (the clothing's row beside the head's column was 1-1.4° off at
    20°)."""
    from sim.scenario import parse_scenario

    raw = {"name": "pitched", "n_frames": 5,
           "modalities": [{"name": "visual", "labels": ["person", "fire"], "needs_view": True}],
           "objects": [{"id": k + 1, "azimuth_deg": azimuth, "labels": {"visual": [[0, 5, "person"]]},
                        "body": {"kind": "person", "distance_m": distance}}
                       for k, (azimuth, distance) in enumerate([(35.0, 2.5), (-12.0, 3.0)])]}
    world = World(parse_scenario(raw, "pitched.yaml"), np.random.default_rng(0))
    try:
        world.head.reset(math.radians(10.0), math.radians(pitch_deg))
        world.step_frame()
        frames = world.head_frames()
        detections = expert().detect(world.render().rgb, frames.camera_position,
                                     frames.camera_rotation, frames.head_position)
        truth = world.ground_truth().azimuth_world
    finally:
        world.close()
    persons = [d for d in detections if d.label == PERSON]
    assert len(persons) == 2
    for d in persons:
        error = min(abs(math.degrees(wrap_angle(d.azimuth_world - t))) for t in truth)
        assert error < 0.3


def test_out_of_view_and_hidden_objects_get_the_empty_label():
    # o1 in front, o2 straight behind it (hidden), o3 behind the robot (out of view)
    image, position, rotation, origin, azimuth = render([
        ("person", scene.CLOTHING_PALETTE[0], 2.0, 0.0),
        ("person", scene.CLOTHING_PALETTE[1], 4.0, 0.0),
        ("fire", scene.DEFAULT_FIRE_RGB, 2.0, math.pi)])
    frame = expert().label(image.rgb, position, rotation, azimuth, np.random.default_rng(0),
                           origin=origin)
    assert frame.labels.tolist() == [LABELS.index("person"), 0, 0]
    assert frame.sensed.tolist() == [True, False, False]
    assert frame.assignment.tolist() == [0, -1, -1]


def test_a_track_outside_the_gate_gets_no_detection(side_by_side):
    image, position, rotation, origin, azimuth = side_by_side
    far = azimuth + np.radians([15.0, -15.0])
    frame = expert().label(image.rgb, position, rotation, far, np.random.default_rng(0),
                           origin=origin)
    assert frame.labels.tolist() == [0, 0]
    near = azimuth + np.radians([3.0, -3.0])
    frame = expert().label(image.rgb, position, rotation, near, np.random.default_rng(0),
                           origin=origin)
    assert frame.labels.tolist() == [1, 2]


def test_a_label_missing_from_the_modality_gives_the_empty_label(side_by_side):
    image, position, rotation, origin, azimuth = side_by_side
    persons_only = VisualLabelExpert(VisionConfig(labels=("none", "person")), CAMERA)
    frame = persons_only.label(image.rgb, position, rotation, azimuth,
                               np.random.default_rng(0), origin=origin)
    assert frame.labels.tolist() == [1, 0]


def test_injected_visual_errors_match_epsilon_and_are_uniform_over_v_with_the_empty_label():
    # 12 000 labels through the expert's own injection (Eq. 11) at ε(v) = 0.4
    n, rate = 12_000, 0.4
    true = np.where(np.arange(n) % 2 == 0, 1, 2)
    out = inject_label_errors(true, rate, len(LABELS), np.random.default_rng(5))
    wrong = out != true
    low, high = stats.binom.interval(0.99, n, rate)
    assert low <= np.count_nonzero(wrong) <= high
    for v in (1, 2):
        others = np.bincount(out[wrong & (true == v)], minlength=3)
        assert others[v] == 0
        assert stats.chisquare(np.delete(others, v)).pvalue > 1e-3  # ∅ and the other label


def test_the_expert_injects_errors_at_its_epsilon_and_is_deterministic(side_by_side):
    image, position, rotation, origin, azimuth = side_by_side
    noisy = expert(error_rate=0.4)
    runs = []
    for _ in range(2):
        rng = np.random.default_rng(11)
        runs.append(np.array([noisy.label(image.rgb, position, rotation, azimuth, rng,
                                          origin=origin).labels for _ in range(400)]))
    assert np.array_equal(runs[0], runs[1])
    wrong = np.mean(runs[0] != np.array([1, 2]))
    assert 0.33 < wrong < 0.47
    # a wrong label is any other, the empty one included (Eq. 11-12): for a person, the
    # empty label or fire, half each (about 320 wrong labels: 0.5 +- 0.03)
    errors = runs[0][runs[0] != np.array([1, 2])]
    assert 0.4 < np.mean(errors == 0) < 0.6


@pytest.mark.parametrize("image, message", [
    (np.zeros((0, 160, 3), dtype=np.uint8), "empty"),
    (np.zeros((120, 160), dtype=np.uint8), r"shape \(H, W, 3\)"),
    (np.zeros((120, 160, 4), dtype=np.uint8), r"shape \(H, W, 3\)"),
    (np.zeros((120, 160, 3), dtype=np.float32), "uint8"),
    (np.zeros((60, 80, 3), dtype=np.uint8), "160 x 120"),
    ([[0, 0, 0]], "numpy array"),
])
def test_bad_images_are_refused_with_a_clear_message(image, message):
    with pytest.raises(ValueError, match=f"rgb.*{message}|{message}"):
        expert().detect(image, np.zeros(3), IDENTITY)


@pytest.mark.parametrize("field, value", [
    ("error_rate", -0.01), ("error_rate", 1.01), ("error_rate", float("nan")),
    ("gate", 0.0), ("min_saturation", 2.0), ("skin_hue_deg", (40.0, 10.0)),
    ("labels", ("person", "fire")), ("dark_max_value", 0.5),
])
def test_bad_configuration_is_refused_naming_the_field(field, value):
    with pytest.raises(ValueError, match=field):
        VisionConfig(**{field: value})


def test_bad_pose_tracks_and_generator_are_refused():
    image = np.zeros((120, 160, 3), dtype=np.uint8)
    with pytest.raises(ValueError, match="camera_position"):
        expert().detect(image, np.zeros(2), IDENTITY)
    with pytest.raises(ValueError, match="camera_rotation"):
        expert().detect(image, np.zeros(3), np.eye(2))
    with pytest.raises(ValueError, match="track_azimuths"):
        expert().label(image, np.zeros(3), IDENTITY, [[0.0]], np.random.default_rng(0))
    with pytest.raises(ValueError, match="rng"):
        expert().label(image, np.zeros(3), IDENTITY, [0.0], np.random)


def test_a_coarser_image_still_finds_both(side_by_side):
    small = CameraIntrinsics(width=80, height=60)
    image, position, rotation, origin, azimuth = render(
        [("person", ORANGE_RGB, 3.0, math.radians(10.0)),
         ("fire", scene.DEFAULT_FIRE_RGB, 3.0, math.radians(-10.0))], size=(80, 60))
    found = VisualLabelExpert(replace(VisionConfig()), small).detect(image.rgb, position,
                                                                     rotation, origin)
    assert [d.label for d in found] == [PERSON, FIRE]


def test_the_same_image_from_the_same_pose_gives_the_same_detections_without_looking(
        side_by_side):
    image, position, rotation, origin, _ = side_by_side
    looker = expert()
    first = looker.detect(image.rgb, position, rotation, origin)
    assert looker.detect(image.rgb.copy(), position, rotation, origin) is first
    # a different image, pose or origin is looked at anew, and gives what a new expert sees
    dimmed = (image.rgb * 0.5).astype(np.uint8)
    turned = rotation @ np.array([[math.cos(0.1), -math.sin(0.1), 0.0],
                                  [math.sin(0.1), math.cos(0.1), 0.0], [0.0, 0.0, 1.0]])
    for args in [(dimmed, position, rotation, origin), (image.rgb, position, turned, origin),
                 (image.rgb, position, rotation, origin + 0.1)]:
        again = looker.detect(*args)
        assert again is not first
        assert again == expert().detect(*args)
    assert [d.label for d in looker.detect(image.rgb, position, rotation, origin)] == [PERSON, FIRE]
    # forgetting the last image makes it look at the same image again
    kept = looker.detect(image.rgb, position, rotation, origin)
    looker.forget_last_image()
    anew = looker.detect(image.rgb, position, rotation, origin)
    assert anew is not kept and anew == kept


def test_association_is_the_cheapest_one_to_one_within_the_gate():
    looker = expert()
    gate = looker.config.gate
    rng = np.random.default_rng(0)

    def score(tracks, found, columns):
        """(-pairs within the gate, their total cost), or None when not one to one."""
        pairs = [(t, c) for t, c in enumerate(columns)
                 if c >= 0 and abs(tracks[t] - found[c]) <= gate]
        if len({c for _, c in pairs}) < len(pairs) or len(pairs) < sum(c >= 0 for c in columns):
            return None
        return -len(pairs), sum(abs(tracks[t] - found[c]) for t, c in pairs)

    for n_tracks, n_found in [(1, 1), (1, 4), (5, 1), (2, 3), (3, 2), (4, 4)] * 40:
        tracks = rng.uniform(-0.5, 0.5, n_tracks)  # some within the gate of each other
        found = rng.uniform(-0.5, 0.5, n_found)
        got = looker.associate([SimpleNamespace(azimuth_world=a) for a in found], tracks)
        # brute force over every assignment: the most pairs, then the least cost
        best = min(key for columns in itertools.product(range(-1, n_found), repeat=n_tracks)
                   if (key := score(tracks, found, columns)) is not None)
        mine = score(tracks, found, got.tolist())
        assert mine is not None and mine[0] == best[0] and mine[1] == pytest.approx(best[1])
