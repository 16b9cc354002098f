"""The closed-loop co-simulation: one loop, its determinism, its CLI and its outputs."""

import copy
import csv
import json
import math
import re
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
import yaml

from robot.localisation import Track
from sim.cli import main
from sim.cosim import (CosimConfig, CoSimulation, OracleTracks, TrackSlots, mirror_images,
                       run_streams, sound_activity)
from sim.cosim_run import (RunResult, format_table, heard_activity, label_level_twin, neck_twin,
                            proportion_interval, summarise_runs)
from sim.scenario import load_scenario, parse_scenario

SHORT = {
    "name": "short", "n_frames": 120,
    "modalities": [{"name": "audio", "labels": ["talking", "crackling"]},
                   {"name": "visual", "labels": ["person", "fire"], "needs_view": True}],
    "error_rates": {"audio": 0.0, "visual": 0.0},
    "world": {"room_size_m": [0, 0]},
    "objects": [
        {"id": 1, "name": "talker", "azimuth_deg": 60,
         "labels": {"audio": [[0, 120, "talking"]], "visual": [[0, 120, "person"]]}},
        {"id": 2, "name": "talker too", "azimuth_deg": 80, "present": [60, 120],
         "labels": {"audio": [[60, 120, "talking"]], "visual": [[60, 120, "person"]]}},
    ],
    "ideal": [[0, 120, 1]],
}


@pytest.fixture(scope="module")
def short():
    return parse_scenario(SHORT, "short.yaml")


def play(scenario, seed=0, frames=None, **config):
    sim = CoSimulation(scenario, CosimConfig(camera_every=5, **config), np.random.SeedSequence(seed))
    try:
        return [sim.step() for _ in range(frames or scenario.n_frames)]
    finally:
        sim.close()


def test_the_head_turns_to_the_first_object_it_hears(short):
    records = play(short, frames=60)
    # The lone talker at 60° is incongruent (nothing else shares its category): the
    # model's first focus is its track, and the head turns to face it, within a few
    # degrees of its true azimuth. (Where the head is at the end depends on the run: the
    # ghost tracks of the noise take the focus in many; over 24 seeds the first focus was
    # the talker in 20 and the head faced it in 15.)
    first = next(r for r in records if r.focus_track >= 0)
    assert first.focus_object == 1
    assert first.frame < 40  # heard, localised and decided within 0.8 s
    assert any(abs(math.degrees(r.head_yaw) - 60.0) < 5.0 for r in records[first.frame:])
    assert abs(math.degrees(records[-1].true_azimuth[0]) - 60.0) < 1.0


def test_the_model_is_told_which_expert_had_an_input_for_each_track(short):
    # As GEPE tells it at the label level: audio for a sounding source behind the track,
    # visual for a detection in the image; with window labelling an expert without input
    # says ∅ at once instead of voting ∅ for a window's length.
    sim = CoSimulation(short, CosimConfig(camera_every=5), np.random.SeedSequence(0))
    seen = []
    step = sim.model.step
    sim.model.step = lambda obs: seen.append(obs) or step(obs)
    try:
        records = [sim.step() for _ in range(60)]
    finally:
        sim.close()
    sensed = np.array([o.sensed[0] for o in seen])              # (T, slots, modalities)
    present = np.array([o.present[0] for o in seen])
    assert not sensed[~present].any()
    assert sensed[..., 0].any()                                  # the talker is heard
    facing = [k for k, r in enumerate(records)
              if abs(math.degrees(r.head_yaw) - 60.0) < 5.0 and r.focus_track >= 0]
    assert facing and sensed[facing, :, 1].any()                 # and seen when faced
    assert not sensed[:5, :, 1].any()                            # not seen at rest (0°)


def test_an_object_is_present_while_heard_or_seen(short):
    # A track kept through a silence out of view is still an object of the environment,
    # but not present: it cannot hold the focus, as a label-level object outside its
    # presence cannot.
    sim = CoSimulation(short, CosimConfig(camera_every=5), np.random.SeedSequence(0))
    try:
        hangover = sim.config.activity_hangover_s
        tracks = [Track(id=k + 1, azimuth_world=0.5 * k, variance=1e-4, rate=0.0, active=False,
                        front_back_resolved=True, age_s=3.0, silent_s=silent)
                  for k, silent in enumerate([0.0, hangover + 0.02, hangover + 0.02])]
        n = len(tracks)
        audio = (np.ones(n, dtype=np.int64), np.ones(n, dtype=bool))
        visual = (np.array([0, 0, 1]), np.array([False, False, True]))
        obs = sim._observations(tracks, np.arange(n), audio, visual)
    finally:
        sim.close()
    assert obs.present[0, :n].tolist() == [True, False, True]   # heard; neither; seen
    assert obs.active[0, :n].tolist() == [True, False, False]
    assert not obs.sensed[0, 1].any()


def test_a_talker_is_silent_between_phrases_and_heard_with_a_hangover(short):
    # Speech starts with a pause (0.15-0.6 s) and has more between phrases: the ground
    # truth logs them, and the label-level twin hears them through the same hangover as
    # the co-simulation's tracks.
    emitting = np.array([r.emitting for r in play(short, frames=120)])
    talker, other = emitting[:, 0], emitting[:, 1]
    assert not talker[:7].any() and talker.any()
    assert not other[:60].any() and other[60:].any()   # o2 is present from frame 60
    heard = heard_activity(emitting, short.frame_s, 0.1)
    assert (heard >= emitting).all()
    # off once 0.1 s (5 frames) have passed since the source last sounded
    quiet = np.flatnonzero(~talker[8:]) + 8
    for n in quiet:
        last = np.flatnonzero(talker[:n + 1])
        gap = n - last[-1] if last.size else n + 1
        assert heard[n, 0] == (last.size > 0 and gap * short.frame_s <= 0.1)


def test_the_sources_alone_give_the_sound_activity_of_the_loop():
    # The label-level twin of many runs takes each run's pauses from its sources alone:
    # the very frames the loop logs as sounding, up to where an object leaves (o2 at 100,
    # both at the scenario's end: the world has stepped to frame n + 1 when frame n sounds).
    leaving = copy.deepcopy(SHORT)
    leaving["objects"][1]["present"] = [60, 100]
    leaving["objects"][1]["labels"] = {"audio": [[60, 100, "talking"]],
                                       "visual": [[60, 100, "person"]]}
    scenario = parse_scenario(leaving, "leaving.yaml")
    for seed in (2, 5):
        loop = np.array([r.emitting for r in play(scenario, seed=seed, error_rate=0.4)])
        alone = sound_activity(scenario, CosimConfig(error_rate=0.4), np.random.SeedSequence(seed))
        assert alone.shape == (120, 2) and alone.dtype == bool
        np.testing.assert_array_equal(alone, loop)
        assert loop[98, 1] and loop[118, 0]  # sounding up to the frame before they leave


def test_oracle_tracks_follow_the_sources_from_their_first_sound_until_they_leave():
    # One track per object, at its true azimuth, from the first frame it emits while
    # present; measured on the frames it emits, kept through its pauses, ended when it
    # leaves; back again, a new track.
    present = np.array([True, False])
    truth = SimpleNamespace(present=present, azimuth_world=np.array([0.5, -1.0]))
    oracle = OracleTracks(2, 0.02)
    assert oracle.process(truth, np.array([False, True])) == ()       # o2 not there yet
    first = oracle.process(truth, np.array([True, False]))
    assert [(t.id, t.azimuth_world, t.active, t.silent_s) for t in first] == [(1, 0.5, True, 0.0)]
    assert first[0].front_back_resolved and math.isnan(first[0].mirror_world)
    paused = oracle.process(truth, np.array([False, False]))
    assert [(t.id, t.active) for t in paused] == [(1, False)]
    assert paused[0].silent_s == pytest.approx(0.02) and paused[0].age_s == pytest.approx(0.02)
    truth.present = np.array([False, True])
    assert [t.id for t in oracle.process(truth, np.array([True, True]))] == [2]
    truth.present = np.array([True, True])
    again = oracle.process(truth, np.array([True, False]))
    assert [(t.id, t.azimuth_world) for t in again] == [(2, -1.0), (3, 0.5)]


def test_with_oracle_tracks_the_loop_follows_the_sources_exactly(short):
    records = play(short, localiser="oracle", frames=100)
    tracked = [{round(math.degrees(t[1]), 6) for t in r.tracks} for r in records]
    assert set().union(*tracked) == {60.0, 80.0}                  # the talkers, nowhere else
    assert round(math.degrees(records[-1].head_yaw)) in (60, 80)
    with pytest.raises(ValueError, match="CosimConfig.localiser must be one of binaural, oracle"):
        CosimConfig(localiser="perfect")


def test_a_runs_streams_do_not_depend_on_what_was_spawned_from_its_seed():
    seed = np.random.SeedSequence(7)
    first = [s.generate_state(2).tolist() for s in run_streams(seed)]
    assert first == [s.generate_state(2).tolist() for s in np.random.SeedSequence(7).spawn(5)]
    seed.spawn(3)
    assert first == [s.generate_state(2).tolist() for s in run_streams(seed)]
    assert len({tuple(state) for state in first}) == 5


def test_same_seed_same_run(short):
    a = play(short, seed=4, frames=50, error_rate=0.4)
    b = play(short, seed=4, frames=50, error_rate=0.4)
    # repr: a track that is no object has weight NaN, which == would never match
    assert repr([(r.head_yaw, r.focus_track, r.tracks) for r in a]) == \
           repr([(r.head_yaw, r.focus_track, r.tracks) for r in b])


def test_the_ears_are_heard_at_the_yaw_halfway_through_the_frame(short):
    # The renderer moves the ears from the last pose to this one across the frame, so the
    # frame's cues belong to the yaw halfway between: the localiser must get that one,
    # not the pose at the frame's end (a 3.4° bias per frame at full speed).
    sim = CoSimulation(short, CosimConfig(camera_every=5), np.random.SeedSequence(0))
    heard = []
    process = sim.localiser.process
    sim.localiser.process = lambda ears, yaw: heard.append(yaw) or process(ears, yaw)
    try:
        yaws = [sim.step().head_yaw for _ in range(60)]
    finally:
        sim.close()
    turning = np.abs(np.diff(yaws)) > math.radians(1.0)
    assert turning.sum() >= 3                           # the head turns to the talker
    halfway = 0.5 * (np.array(yaws[:-1]) + np.array(yaws[1:]))
    assert np.allclose(heard[1:], halfway, atol=1e-9)
    assert heard[0] == pytest.approx(yaws[0])


def test_a_track_at_the_mirror_image_of_a_source_carries_its_sound(short):
    # A source behind the head is first heard at its image in front; until a head turn
    # tells the sides apart, its sound class is still what the track carries.
    sim = CoSimulation(short, CosimConfig(camera_every=5), np.random.SeedSequence(0))
    sim.close()
    truth = SimpleNamespace(azimuth_world=np.radians([150.0, -60.0]))
    sounding = np.array([True, True])
    front, mirror = np.radians([30.0, 10.0]), np.radians([150.0, 170.0])
    assert sim._followed_objects(front, mirror, truth, sounding).tolist() == [0, -1]
    resolved = np.full(2, np.nan)                       # once resolved, its side only
    assert sim._followed_objects(front, resolved, truth, sounding).tolist() == [-1, -1]
    assert sim._followed_objects(np.radians([150.0, -55.0]), resolved, truth,
                                 sounding).tolist() == [0, 1]


def test_a_mirror_image_does_not_stand_in_for_a_source_a_track_already_follows(short):
    # Traced in a fire run: a new track settled behind the head on the fire while an older,
    # unresolved track kept the fire at its mirror image; both carried "crackling", the
    # fire was two objects of its category, congruent, and the head turned away from it.
    sim = CoSimulation(short, CosimConfig(camera_every=5), np.random.SeedSequence(0))
    sim.close()
    truth = SimpleNamespace(azimuth_world=np.radians([-100.0, 50.0]))
    sounding = np.array([True, True])
    azimuths = np.radians([-102.0, 20.0])              # the fire's track; an older one
    mirrors = np.radians([np.nan, -96.0])               # ... whose other side is the fire
    assert sim._followed_objects(azimuths, mirrors, truth, sounding).tolist() == [0, -1]
    # Without the first track, the image is all that hears the fire.
    assert sim._followed_objects(azimuths[1:], mirrors[1:], truth, sounding).tolist() == [0]


def test_a_track_settled_in_front_hears_the_source_behind_at_its_mirror_image(short):
    # Traced in fire runs: a ghost of the noise had been settled in front at 20°; the fire
    # starts at -100°, the same lateral angle for a head at 50°, and its cues go to that
    # track. The ears hear the fire's crackling there all the same, so the track carries
    # it while no track is at the fire itself.
    def track(azimuth_deg, mirror_deg=math.nan):
        return Track(id=1, azimuth_world=math.radians(azimuth_deg), variance=1e-4, rate=0.0,
                     active=True, front_back_resolved=math.isnan(mirror_deg), age_s=1.0,
                     silent_s=0.0, mirror_world=math.radians(mirror_deg))
    tracks = [track(20.0), track(60.0, mirror_deg=175.0)]
    mirrors = mirror_images(np.array([t.azimuth_world for t in tracks]),
                            [t.mirror_world for t in tracks], math.radians(50.0))
    # settled: through the interaural axis at the yaw now (2 * 50 + 180 - 20 = 260 = -100);
    # unresolved: the tracker's other hypothesis
    assert np.degrees(mirrors) == pytest.approx([-100.0, 175.0])
    sim = CoSimulation(short, CosimConfig(camera_every=5), np.random.SeedSequence(0))
    sim.close()
    truth = SimpleNamespace(azimuth_world=np.radians([-100.0]))
    azimuths = np.radians([20.0, 60.0])
    assert sim._followed_objects(azimuths, mirrors, truth, np.array([True])).tolist() == [0, -1]
    # a track at the fire itself follows it; the settled ghost's image then stands for none
    assert sim._followed_objects(np.radians([20.0, -98.0]), mirrors, truth,
                                 np.array([True])).tolist() == [-1, 0]


def test_a_strategy_added_to_the_registry_runs_in_the_closed_loop(short, monkeypatch):
    """The README's "Extending": a class in dwmod.STRATEGIES can be named in CosimConfig."""
    from dwmod import STRATEGIES, dynamic_weight
    from dwmod.weights import Strategy

    class SlowDynamic(Strategy):
        name = "slow"

        def weights(self, inputs):
            return dynamic_weight(inputs.n / 2.0, inputs.incongruent)

    monkeypatch.setitem(STRATEGIES, "slow", SlowDynamic)
    sim = CoSimulation(short, CosimConfig(strategy="slow", camera_every=5),
                       np.random.SeedSequence(0))
    records = [sim.step() for _ in range(60)]
    sim.close()
    assert isinstance(sim.model.strategy, SlowDynamic)
    assert any(r.triggered for r in records)       # the lone talker is turned to


@pytest.mark.parametrize("field, value, error, message", [
    ("error_rate", "0.3", ValueError, "error_rate must be a number in [0, 1] or None"),
    ("fs", 4000.0, ValueError, "CosimConfig.fs must be at least 8000 Hz"),
    ("snr_db", "x", ValueError, "snr_db must be a finite number"),
    ("model", {"idle": "rest"}, TypeError, "model must be a dwmod.ModelConfig, got dict"),
])
def test_a_bad_config_is_refused_when_made(field, value, error, message):
    with pytest.raises(error, match=re.escape(message)):
        CosimConfig(**{field: value})


def test_a_run_takes_an_integer_seed_and_stops_at_the_scenarios_end(short):
    one = CoSimulation(short, CosimConfig(camera_every=5), 3)
    other = CoSimulation(short, CosimConfig(camera_every=5), np.random.SeedSequence(3))
    for _ in range(short.n_frames):
        a, b = one.step(), other.step()
    assert a.head_yaw == b.head_yaw and repr(a.tracks) == repr(b.tracks)   # NaN weights
    with pytest.raises(RuntimeError, match="the scenario has 120 frames; frame 120 is past"):
        one.step()
    one.close()
    other.close()


def test_the_neck_ignores_orders_within_its_deadband(short):
    from dataclasses import replace

    sim = CoSimulation(short, CosimConfig(camera_every=5), np.random.SeedSequence(0))
    orders = iter(np.radians([40.0, 40.3, 40.6, 40.9, 40.0]))
    step = sim.model.step
    sim.model.step = lambda obs: replace(step(obs), azimuth=np.array([next(orders)]))
    targets = []
    for _ in range(5):
        sim.step()
        targets.append(round(math.degrees(sim.head.target[0]), 3))
    sim.close()
    # 0.3° from the target: kept; 0.6°: taken; 0.3° from that: kept; back to 40°: taken
    assert targets == [40.0, 40.0, 40.6, 40.6, 40.0]
    with pytest.raises(ValueError, match="neck_deadband"):
        CosimConfig(neck_deadband=-0.1)


def test_track_slots_keep_objects_across_track_breaks():
    slots = TrackSlots(3, math.radians(10))
    s, freed = slots.assign([7], np.radians([50.0]), 0)
    assert s.tolist() == [0] and not freed.any()
    # A second track of the same source is not a second object.
    s, _ = slots.assign([7, 8], np.radians([50.0, 53.0]), 1)
    assert s.tolist() == [0, -1]
    # Track 7 dies; track 9 born near where it was: the same object.
    s, _ = slots.assign([9], np.radians([45.0]), 2)
    assert s.tolist() == [0]
    s, _ = slots.assign([9, 10, 11], np.radians([45.0, -90.0, 170.0]), 3)
    assert s.tolist() == [0, 1, 2]
    # All slots held: a new track far from all takes the slot gone the longest.
    s, freed = slots.assign([10, 11, 12], np.radians([-90.0, 170.0, 100.0]), 4)
    assert s.tolist() == [1, 2, 0] and freed.tolist() == [True, False, False]


def test_a_track_nobody_can_label_is_no_object_nor_a_second_one_later():
    slots = TrackSlots(3, math.radians(10))
    # A ghost of the noise (no expert input) takes no slot.
    s, _ = slots.assign([3], np.radians([40.0]), 0, perceived=np.array([False]))
    assert s.tolist() == [-1]
    # A talker starts near it: its track is the object; the ghost, now beside a held
    # track, is its second track and still no object when it is labelled too.
    s, _ = slots.assign([3, 4], np.radians([45.0, 50.0]), 1, perceived=np.array([False, True]))
    assert s.tolist() == [-1, 0]
    s, _ = slots.assign([3, 4], np.radians([47.0, 50.0]), 2, perceived=np.array([True, True]))
    assert s.tolist() == [-1, 0]


def cosim(tmp_path, scenario_path, *args, out="out"):
    return main(["cosim", str(scenario_path), "--out", str(tmp_path / out), *args])


@pytest.fixture
def short_file(tmp_path):
    path = tmp_path / "short.yaml"
    path.write_text(yaml.safe_dump(SHORT))
    return path


def test_cli_outputs(tmp_path, short_file, capsys):
    assert cosim(tmp_path, short_file, "--strategy", "dynamic,reflex", "--camera-every", "5",
                 "--video", "--label-runs", "3") == 0
    table = capsys.readouterr().out
    assert "dynamic  cosim" in table and "label" in table and "real-time factor" in table
    assert "         neck " in table and "robot's neck, 344°/s" in table
    assert "1 run(s) per strategy (label level: 3)" in table
    out = tmp_path / "out"
    names = sorted(p.name for p in out.iterdir())
    assert names == ["audio_dynamic.wav", "audio_reflex.wav", "focus_timeline.png",
                     "head_yaw_dynamic.png", "head_yaw_reflex.png", "log_dynamic.csv",
                     "log_reflex.csv", "metrics.json", "video.mp4"]
    metrics = json.loads((out / "metrics.json").read_text())
    for name in ("dynamic", "reflex"):
        assert {"mean_moves", "var_moves", "on_target_fraction", "fire_turn_within_1s_rate",
                "attended_error_before_deg", "attended_error_after_deg"} <= set(metrics["strategies"][name])
        for level in ("label_level", "label_level_neck"):
            assert set(metrics[level][name]) >= {"mean_moves", "on_target_fraction"}
    assert metrics["label_level_speed_deg_s"] is None          # SHORT: instant turns
    assert metrics["label_level_neck_speed_deg_s"] == pytest.approx(math.degrees(6.0))
    assert "0.3 s activity hangover" in metrics["label_level_sound_activity"]
    assert metrics["runs"] == 1 and metrics["label_runs"] == 3
    from importlib.metadata import version
    assert metrics["dwmod_version"] == version("dwmod")
    assert metrics["realtime_factor"] > 0 and metrics["interrupted"] is False
    rows = list(csv.reader((out / "log_dynamic.csv").read_text().splitlines()))
    assert rows[0][:6] == ["run", "frame", "time_s", "head_yaw_deg", "motor_deg", "focus_slot"]
    assert rows[0][-2:] == ["sounding_o1", "sounding_o2"]
    assert len(rows) == 1 + 120
    sounding = np.array([[int(v) for v in row[-2:]] for row in rows[1:]])
    assert sounding[:60, 1].sum() == 0 and sounding[60:, 1].any()   # o2 from frame 60
    import cv2

    video = cv2.VideoCapture(str(out / "video.mp4"))   # 25 frames/s of the 50 Hz run
    try:
        assert video.get(cv2.CAP_PROP_FRAME_COUNT) == 60
        assert (video.get(cv2.CAP_PROP_FRAME_WIDTH), video.get(cv2.CAP_PROP_FRAME_HEIGHT)) \
            == (3 * 160 + 360, 3 * 120)                # the camera at 3x beside the map
        ok, frame = video.read()
        assert ok and frame[:, 480:].std() > 0          # the map is drawn
    finally:
        video.release()


def test_a_rerun_into_the_same_folder_leaves_none_of_the_earlier_runs_files(tmp_path,
                                                                           short_file):
    common = ["--camera-every", "5", "--label-runs", "1"]
    assert cosim(tmp_path, short_file, "--strategy", "dynamic,reflex", "--video", *common) == 0
    notes = tmp_path / "out" / "notes.txt"
    notes.write_text("mine")
    # a user's file whose name looks like a strategy's log is no strategy's
    (tmp_path / "out" / "log_notes.csv").write_text("mine too")
    # the files of a strategy that the earlier run had (a plugin's) and is not registered
    # now, as its metrics.json names it
    metrics_path = tmp_path / "out" / "metrics.json"
    metrics = json.loads(metrics_path.read_text())
    metrics["strategies"]["slow"] = metrics["strategies"]["dynamic"]
    metrics_path.write_text(json.dumps(metrics))
    for name in ("log_slow.csv", "audio_slow.wav", "head_yaw_slow.png"):
        (tmp_path / "out" / name).write_text("an earlier run's")
    assert cosim(tmp_path, short_file, "--strategy", "dynamic", *common) == 0
    names = sorted(p.name for p in (tmp_path / "out").iterdir())
    assert names == ["audio_dynamic.wav", "focus_timeline.png", "head_yaw_dynamic.png",
                     "log_dynamic.csv", "log_notes.csv", "metrics.json", "notes.txt"]
    assert notes.read_text() == "mine"


@pytest.mark.parametrize("frame_s, fps", [(0.02, 25.0), (0.025, 20.0)])
def test_the_video_plays_in_real_time_whatever_the_frame_length(tmp_path, frame_s, fps):
    import cv2

    from sim.video import write_video

    scenario = parse_scenario(dict(SHORT, frame_s=frame_s), "short.yaml")
    T = scenario.n_frames
    run = SimpleNamespace(yaw=np.zeros(T), motor=np.zeros(T), focus_object=np.zeros(T, int),
                          true_azimuth=np.full((T, 2), 0.5),
                          images=[(0, np.zeros((120, 160, 3), np.uint8))])
    write_video(tmp_path / "v.mp4", scenario, run)
    video = cv2.VideoCapture(str(tmp_path / "v.mp4"))
    try:
        assert video.get(cv2.CAP_PROP_FPS) == pytest.approx(fps)
        assert video.get(cv2.CAP_PROP_FRAME_COUNT) / fps == pytest.approx(T * frame_s)
    finally:
        video.release()


def test_the_video_map_is_oriented_as_the_render_map():
    """+x (forward at rest) to the right and +y (left) up, as ``dwmod render`` draws it."""
    from sim.video import _point

    assert _point(100, 50, 0.0) == (150, 100)
    assert _point(100, 50, math.pi / 2) == (100, 50)          # +90°, the robot's left: up
    assert _point(100, 50, -math.pi / 2) == (100, 150)


def test_cli_runs_the_loop_on_oracle_tracks(tmp_path, short_file, capsys):
    assert cosim(tmp_path, short_file, "--strategy", "dynamic", "--camera-every", "5",
                 "--localiser", "oracle") == 0
    assert "ground-truth tracks (--localiser oracle)" in capsys.readouterr().out
    metrics = json.loads((tmp_path / "out" / "metrics.json").read_text())
    assert metrics["localiser"] == "oracle"
    with pytest.raises(SystemExit):
        cosim(tmp_path, short_file, "--localiser", "perfect", out="bad")
    assert "invalid choice: 'perfect'" in capsys.readouterr().err
    assert not (tmp_path / "bad").exists()


def test_the_command_line_offers_every_localiser(capsys):
    from sim.cosim import LOCALISERS

    with pytest.raises(SystemExit):
        main(["cosim", "--help"])
    assert "--localiser {" + ",".join(LOCALISERS) + "}" in capsys.readouterr().out


def test_interrupted_run_keeps_what_was_logged(tmp_path, short_file, capsys, monkeypatch):
    from sim import cosim as loop

    real_step = loop.CoSimulation.step

    def step(self):
        if self.frame == 40:
            raise KeyboardInterrupt
        return real_step(self)

    monkeypatch.setattr(loop.CoSimulation, "step", step)
    assert cosim(tmp_path, short_file, "--camera-every", "5") == 130
    out = tmp_path / "out"
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["interrupted"] is True
    # the run cut short is logged, but a part of a run is not a run in the statistics
    assert metrics["partial_runs"] == {"dynamic": 1} and metrics["strategies"] == {}
    rows = list(csv.reader((out / "log_dynamic.csv").read_text().splitlines()))
    assert len(rows) == 1 + 40 and all(len(r) == len(rows[0]) for r in rows)
    # the strategies that never started have no (empty) log
    assert not (out / "log_binary.csv").exists() and not (out / "log_reflex.csv").exists()
    table = capsys.readouterr().out
    assert "INTERRUPTED" in table
    assert "cut short by the interruption (in the logs, not in the statistics): dynamic 1" in table


def test_sigterm_stops_the_runs_under_way_and_keeps_what_they_logged(tmp_path, short_file,
                                                                      monkeypatch):
    """With workers, SIGTERM (or Ctrl-C) cancels the queued runs and tells the runs under
    way to stop at their next frame; their rows so far are kept with the finished runs'.
    Threads stand in for the worker processes here, so that the runs can be held."""
    import concurrent.futures
    import os
    import signal
    import threading

    from sim import cosim as loop
    from sim import cosim_run

    local = threading.local()
    simulate, step, completed = cosim_run._simulate_run, loop.CoSimulation.step, \
        concurrent.futures.as_completed

    def simulate_run(scenario, config, strategy, run, seed):
        local.run = run
        return simulate(scenario, config, strategy, run, seed)

    def held_step(self):
        if local.run > 0 and self.frame == 30:     # the other runs wait for the stop
            assert cosim_run._STOP.wait(timeout=60)
        return step(self)

    def pool(workers, stop):
        monkeypatch.setattr(cosim_run, "_STOP", stop)
        return concurrent.futures.ThreadPoolExecutor(workers)

    def as_completed(pending):
        for future in completed(pending):
            yield future
            os.kill(os.getpid(), signal.SIGTERM)   # after run 0, the only one to finish

    monkeypatch.setattr(cosim_run, "_simulate_run", simulate_run)
    monkeypatch.setattr(loop.CoSimulation, "step", held_step)
    monkeypatch.setattr(cosim_run, "_process_pool", pool)
    monkeypatch.setattr(concurrent.futures, "as_completed", as_completed)
    monkeypatch.setattr(cosim_run, "multiprocessing", SimpleNamespace(
        get_context=lambda method: SimpleNamespace(Event=threading.Event)))
    handler = signal.getsignal(signal.SIGTERM)
    assert cosim(tmp_path, short_file, "--strategy", "dynamic", "--camera-every", "5",
                 "--runs", "4", "--workers", "2") == 130
    assert signal.getsignal(signal.SIGTERM) is handler
    out = tmp_path / "out"
    assert json.loads((out / "metrics.json").read_text())["interrupted"] is True
    rows = list(csv.reader((out / "log_dynamic.csv").read_text().splitlines()))
    frames = {}
    for row in rows[1:]:
        assert len(row) == len(rows[0])
        frames[int(row[0])] = frames.get(int(row[0]), 0) + 1
    # Run 1 ends after the frame it was in. Run 2 was queued: cancelled, or taken by the
    # thread that finished run 0 just before the signal, then stopped at its first frame
    # (nothing to keep) or, on a slow machine, a few frames later; run 3 never started.
    assert frames[0] == 120 and frames[1] == 31
    assert set(frames) <= {0, 1, 2} and frames.get(2, 0) <= 31
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["strategies"]["dynamic"]["runs"] == 1       # run 0, the one finished
    assert metrics["partial_runs"] == {"dynamic": len(frames) - 1}


def test_interrupted_label_level_keeps_the_co_simulated_runs(tmp_path, short_file, capsys,
                                                              monkeypatch):
    from sim import cosim_run

    def interrupted(*args):
        raise KeyboardInterrupt

    monkeypatch.setattr(cosim_run, "label_level_activity", interrupted)
    assert cosim(tmp_path, short_file, "--strategy", "dynamic", "--camera-every", "5",
                 "--label-runs", "50") == 130
    out = tmp_path / "out"
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["interrupted"] is True and metrics["label_level"] == {}
    assert metrics["label_level_neck"] == {} and metrics["label_runs"] == 0
    rows = list(csv.reader((out / "log_dynamic.csv").read_text().splitlines()))
    assert len(rows) == 1 + 120
    table = capsys.readouterr().out
    assert "INTERRUPTED" in table and "label level" not in table


def test_a_head_movement_is_a_turn_to_another_object_and_a_tracks_jump_is_counted_apart():
    from sim.cosim_run import _moves

    # rest 0°; slot 0 at 30°, its track jumps to 150° (a side reversal); slot 1 takes the
    # focus there (no turn); its track jumps to 60°; a passing of the focus 5° over
    focus = np.array([0, 0, 0, 1, 1, 2])
    motor = np.radians([30.0, 30.0, 150.0, 150.0, 60.0, 65.0])
    moves, changes, within = _moves(SimpleNamespace(focus_slot=focus, motor=motor), 0.0)
    assert (moves, changes, within) == (1, 3, 2)


@pytest.mark.parametrize("stage", ["label_level_twin", "neck_twin", "cosim_focus"])
def test_a_ctrl_c_after_the_runs_keeps_them(tmp_path, short_file, monkeypatch, stage):
    """Ctrl-C while the label-level twins run, or while the figures are drawn: the runs
    are written all the same, the figures not drawn yet are left out."""
    import os
    import signal

    from sim import cosim_run, figures

    owner = figures if stage == "cosim_focus" else cosim_run
    real = getattr(owner, stage)

    def interrupted(*args, **kwargs):
        os.kill(os.getpid(), signal.SIGINT)     # the user's Ctrl-C arrives now
        return real(*args, **kwargs)

    monkeypatch.setattr(owner, stage, interrupted)
    assert cosim(tmp_path, short_file, "--strategy", "dynamic", "--camera-every", "5",
                 "--label-runs", "2") == 130
    out = tmp_path / "out"
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["interrupted"] is True and metrics["strategies"]["dynamic"]["runs"] == 1
    assert len((out / "log_dynamic.csv").read_text().splitlines()) == 1 + 120
    assert (out / "audio_dynamic.wav").exists()
    if stage == "cosim_focus":
        assert (out / "head_yaw_dynamic.png").exists() and not (out / "focus_timeline.png").exists()
    else:
        assert metrics["label_level"] == {} and (out / "focus_timeline.png").exists()


def test_a_run_interrupted_before_its_first_frame_leaves_the_folder_as_it_was(
        tmp_path, short_file, monkeypatch, capsys):
    from sim import cosim as loop

    assert cosim(tmp_path, short_file, "--strategy", "dynamic", "--camera-every", "5",
                 "--label-runs", "1") == 0
    out = tmp_path / "out"
    before = {p.name: p.read_bytes() for p in out.iterdir()}

    def step(self):
        raise KeyboardInterrupt

    monkeypatch.setattr(loop.CoSimulation, "step", step)
    assert cosim(tmp_path, short_file, "--camera-every", "5") == 130
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before
    assert "nothing written to" in capsys.readouterr().err


def test_the_scenario_sets_the_camera_rate_unless_told_otherwise(tmp_path, capsys):
    every_4 = dict(SHORT, world={"room_size_m": [0, 0], "camera": {"every_n_frames": 4}})
    path = tmp_path / "every_4.yaml"
    path.write_text(yaml.safe_dump(every_4))
    assert cosim(tmp_path, path, "--strategy", "dynamic", "--label-runs", "1") == 0
    assert ", ε = 0, camera every 4 frame(s)" in capsys.readouterr().out
    metrics = json.loads((tmp_path / "out" / "metrics.json").read_text())
    assert metrics["camera_every"] == 4 and metrics["error_rate"] == 0.0

    def counted(render, drawn):
        def draw(**kwargs):
            drawn.append(kwargs)
            return render(**kwargs)
        return draw

    for config, renders in ((CosimConfig(), 2), (CosimConfig(camera_every=2), 4)):
        sim = CoSimulation(parse_scenario(every_4, "every_4.yaml"), config,
                           np.random.SeedSequence(0))
        drawn = []
        sim.world.render = counted(sim.world.render, drawn)
        for _ in range(8):
            sim.step()
        sim.close()
        assert len(drawn) == renders


@pytest.mark.parametrize("args, field", [
    (["--strategy", "dynamic,greedy"], "--strategy: unknown strategy 'greedy'"),
    (["--workers", "0"], "--workers: must be >= 1"),
    (["--label-runs", "0"], "--label-runs: must be >= 1"),
    (["--error-rate", "2"], "--error-rate: must be in [0, 1]"),
    (["--strategy", "dynamic,reflex,dynamic"], "--strategy: strategy 'dynamic' given twice"),
    (["--out", ""], "--out: must name a folder, got an empty string"),
    (["--localisation", "fs=8000"], "--localisation fs: set by the command itself"),
    (["--localisation", "band_hz=1"], "--localisation band_hz: not settable from the command"),
    (["--localisation", "weighting=true"], "--localisation weighting: unknown option; known: "),
    (["--localisation", "min_peak=5"], "--localisation: min_peak must be"),
    (["--tracking", "gate=wide"], "--tracking gate: 'wide' is not a number"),
    (["--tracking", "frame_s=0.01"], "--tracking frame_s: set by the command itself"),
])
def test_bad_command_line_fails_before_any_work(tmp_path, short_file, capsys, args, field):
    assert cosim(tmp_path, short_file, *args) == 2
    assert field in capsys.readouterr().err
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("workers", ["1", "2"])
def test_what_the_robot_cannot_do_is_refused_before_any_run(tmp_path, capsys, workers):
    fast = dict(SHORT, head={"max_speed_deg_s": 1000})
    path = tmp_path / "fast.yaml"
    path.write_text(yaml.safe_dump(fast))
    assert cosim(tmp_path, path, "--runs", "2", "--workers", workers) == 2
    assert f"{path}: head.max_speed_deg_s: 1000°/s is faster than" in capsys.readouterr().err
    assert not (tmp_path / "out").exists()


def _label_level(**changes):
    """SHORT without its world: a label-level scenario, which cosim gives default bodies."""
    raw = copy.deepcopy(SHORT)
    del raw["world"]
    raw.update(changes)
    return raw


@pytest.mark.parametrize("raw, message", [
    # the audio would drift from the frame clock (196.8 samples a frame at 16 kHz)
    (dict(SHORT, frame_s=0.0123), "frame_s: 0.0123 s cannot be co-simulated at 16000 Hz: "
     "frame_s * fs must be a whole number of samples"),
    # beyond the localisation expert's range: a traceback from inside the first run before
    (dict(SHORT, frame_s=2.0), "frame_s: 2 s cannot be co-simulated at 16000 Hz: frame_s "),
    # without world:, the default bodies of two objects 2° apart stand in each other
    (_label_level(objects=[dict(SHORT["objects"][0]), dict(SHORT["objects"][1], azimuth_deg=62)]),
     "objects[1].body (default): overlaps objects[0] (talker) at frame 60"),
])
def test_a_scenario_the_loop_cannot_run_is_refused_before_any_run(tmp_path, capsys, raw, message):
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(raw))
    assert cosim(tmp_path, path, "--runs", "1") == 2
    assert f"{path}: {message}" in capsys.readouterr().err
    assert not (tmp_path / "out").exists()


def test_a_label_level_scenario_takes_its_field_of_view_for_the_camera(tmp_path):
    # refused before: "field_of_view_deg: 90° differs from the head camera's (60°)"
    from sim.world import World

    world = World(parse_scenario(_label_level(field_of_view_deg=90), "wide.yaml"),
                  np.random.default_rng(0))
    try:
        assert world.head.camera.horizontal_fov == pytest.approx(np.radians(90))
    finally:
        world.close()


def test_a_body_beyond_what_the_robot_hears_is_refused_when_read():
    from sim.errors import InputError

    far = copy.deepcopy(SHORT)
    far["objects"][0]["body"] = {"kind": "person", "distance_m": 30.0}
    with pytest.raises(InputError, match=r"objects\[0\]\.body\.distance_m: puts the body "
                                         r"30\.00 m from the robot, farther than the 19\.5 m"):
        parse_scenario(far, "far.yaml")


def test_an_error_made_in_a_worker_process_reaches_the_main_process_whole():
    import pickle

    from sim.errors import InputError

    error = pickle.loads(pickle.dumps(InputError("a.yaml", "objects[1].azimuth_deg", "bad")))
    assert (error.source, error.field, error.problem) == ("a.yaml", "objects[1].azimuth_deg", "bad")
    assert str(error) == "a.yaml: objects[1].azimuth_deg: bad"


def test_a_video_of_a_scenario_without_a_visual_modality_is_refused(tmp_path, capsys):
    deaf = copy.deepcopy(SHORT)
    deaf["modalities"] = deaf["modalities"][:1]
    deaf["error_rates"] = {"audio": 0.0}
    for obj in deaf["objects"]:
        del obj["labels"]["visual"]
    path = tmp_path / "blind.yaml"
    path.write_text(yaml.safe_dump(deaf))
    assert cosim(tmp_path, path, "--video") == 2
    assert f"--video: {path} has no visual modality" in capsys.readouterr().err
    assert not (tmp_path / "out").exists()


def test_scenario_without_objects_and_unwritable_folder(tmp_path, short_file, capsys):
    empty = dict(SHORT, objects=[], ideal=[])
    path = tmp_path / "empty.yaml"
    path.write_text(yaml.safe_dump(empty))
    assert cosim(tmp_path, path) == 2
    assert f"{path}: objects: must list at least one object" in capsys.readouterr().err
    blocker = tmp_path / "file"
    blocker.write_text("")
    assert main(["cosim", str(short_file), "--out", str(blocker / "x")]) == 2
    assert "--out" in capsys.readouterr().err


def test_a_folder_that_refuses_files_is_refused_before_any_work(tmp_path, short_file, capsys,
                                                                 monkeypatch):
    """Permission bits can allow what the file system refuses (as root they allow
    everything; /proc and read-only mounts refuse): the folder is tried with a file."""
    import tempfile

    import sim.cosim_run

    locked = tmp_path / "locked"
    locked.mkdir()
    make = tempfile.mkstemp

    def refuse(*args, dir=None, **kwargs):
        if dir is not None and Path(dir) == locked:
            raise PermissionError(13, "Permission denied")
        return make(*args, dir=dir, **kwargs)

    def no_run(task):
        raise AssertionError("a run started")

    monkeypatch.setattr(tempfile, "mkstemp", refuse)
    monkeypatch.setattr(sim.cosim_run, "simulate_run", no_run)
    assert main(["cosim", str(short_file), "--out", str(locked / "out"), "--workers", "1"]) == 2
    assert f"--out: cannot write to {locked}: Permission denied" in capsys.readouterr().err
    assert list(locked.iterdir()) == []


def test_a_folder_where_an_output_file_goes_is_refused_before_any_work(tmp_path, short_file,
                                                                       capsys, monkeypatch):
    import sim.cosim_run

    def no_run(task):
        raise AssertionError("a run started")

    monkeypatch.setattr(sim.cosim_run, "simulate_run", no_run)
    (tmp_path / "out" / "log_binary.csv").mkdir(parents=True)
    assert cosim(tmp_path, short_file, "--strategy", "dynamic") == 2
    assert (f"--out: cannot write {tmp_path / 'out' / 'log_binary.csv'}: it exists and is not "
            "a file") in capsys.readouterr().err
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == ["log_binary.csv"]


def test_outputs_are_not_moved_in_part_when_one_cannot_be(tmp_path):
    """A folder that appears, after the checks, where one of the files goes: no file is
    moved in, none is left staged, and the error names it."""
    from sim.errors import InputError
    from sim.outputs import OutputDir, atomic_write_text

    with pytest.raises(InputError, match="b.txt: it exists and is not a file"), \
            OutputDir(tmp_path / "out") as out:
        atomic_write_text(out.path("a.txt"), "a")
        atomic_write_text(out.path("b.txt"), "b")
        (tmp_path / "out" / "b.txt").mkdir()
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == ["b.txt"]


def test_a_ctrl_c_while_the_files_are_moved_in_leaves_them_all_in(tmp_path, monkeypatch):
    import os
    import signal

    from sim.outputs import OutputDir, atomic_write_text

    replace = os.replace
    sent = []

    def replace_and_interrupt(source, target):
        if not sent:                                     # Ctrl-C after the first file
            sent.append(os.kill(os.getpid(), signal.SIGINT))
        replace(source, target)

    with pytest.raises(KeyboardInterrupt), OutputDir(tmp_path / "out") as out:
        for name in ("a.txt", "b.txt", "c.txt"):
            atomic_write_text(out.path(name), name)
        monkeypatch.setattr(os, "replace", replace_and_interrupt)   # as they are moved in
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == ["a.txt", "b.txt", "c.txt"]


def test_a_folder_that_fails_at_writing_time_gives_a_clear_error(tmp_path):
    from sim.errors import InputError
    from sim.outputs import OutputDir

    out = OutputDir(tmp_path / "a" / "b")
    (tmp_path / "a").write_text("")              # the folder's parent became a file since
    with pytest.raises(InputError, match=f"--out: cannot write to {tmp_path / 'a' / 'b'}"):
        with out:
            pass


@pytest.mark.slow
def test_results_do_not_depend_on_the_number_of_workers(tmp_path, short_file, capsys):
    common = ["--strategy", "dynamic", "--runs", "2", "--label-runs", "5", "--camera-every", "5",
              "--error-rate", "0.4"]
    assert cosim(tmp_path, short_file, *common, "--workers", "1", out="one") == 0
    assert cosim(tmp_path, short_file, *common, "--workers", "2", out="two") == 0
    one = (tmp_path / "one" / "log_dynamic.csv").read_text()
    two = (tmp_path / "two" / "log_dynamic.csv").read_text()
    assert one == two
    m1 = json.loads((tmp_path / "one" / "metrics.json").read_text())["strategies"]["dynamic"]
    m2 = json.loads((tmp_path / "two" / "metrics.json").read_text())["strategies"]["dynamic"]
    assert m1["mean_moves"] == m2["mean_moves"] and m1["on_target_fraction"] == m2["on_target_fraction"]
    twins = [json.loads((tmp_path / name / "metrics.json").read_text())["label_level"]
             for name in ("one", "two")]
    assert twins[0] == twins[1] and twins[0]["dynamic"]["mean_moves"] > 0


@pytest.mark.slow
def test_the_papers_claim_holds_in_the_closed_loop(tmp_path):
    """The paper's claim at the physical level, on the bundled fire scenario at ε = 0.4: the
    dynamic weighting turns the head less than the binary weighting and the reflex, with a
    smaller variance, at the label level (with and without the neck) as in the closed loop;
    and the attended object's localisation error falls once the head has turned to it
    (§II-C). Six seeded runs per strategy with the camera at 10 Hz: the acceptance command
    of the README runs fifty with the camera every frame."""
    assert main(["cosim", "fire", "--runs", "6", "--label-runs", "6", "--camera-every", "5",
                 "--error-rate", "0.4", "--workers", "2", "--out", str(tmp_path / "out")]) == 0
    metrics = json.loads((tmp_path / "out" / "metrics.json").read_text())
    for level in ("strategies", "label_level", "label_level_neck"):
        stats = metrics[level]
        for other in ("binary", "reflex"):
            assert stats["dynamic"]["mean_moves"] < stats[other]["mean_moves"], (level, other)
            assert stats["dynamic"]["var_moves"] < stats[other]["var_moves"], (level, other)
    dynamic = metrics["strategies"]["dynamic"]
    assert dynamic["attended_turns"] > 0
    assert dynamic["attended_error_after_deg"] < dynamic["attended_error_before_deg"]


def test_a_body_sets_its_own_sound_level_and_a_bad_one_is_named(tmp_path):
    from sim.cosim import SoundScene
    from sim.errors import InputError
    from sim.sources import SOURCE_CLASSES

    raw = yaml.safe_load(yaml.safe_dump(SHORT))
    raw["objects"][0]["body"] = {"levels_db_spl": {"talking": 75}}
    scenario = parse_scenario(raw, "short.yaml")
    sounds = SoundScene(scenario, 16000.0, {k: c.typical_level_db_spl for k, c in SOURCE_CLASSES.items()},
                        np.random.SeedSequence(0).spawn(2))
    # Long-term level: 75 dB SPL is 15 dB above the typical 60 dB of the second talker.
    frames = [sounds.next_frame(n, 320)[0] for n in range(60, 60 + 500)]
    rms = np.sqrt(np.mean(np.concatenate(frames, axis=1) ** 2, axis=1))
    assert 20 * np.log10(rms[0] / rms[1]) == pytest.approx(15.0, abs=3.0)
    raw["objects"][0]["body"] = {"levels_db_spl": {"singing": 75}}
    with pytest.raises(InputError, match=r"objects\[0\]\.body\.levels_db_spl\.singing: not a label"):
        parse_scenario(raw, "short.yaml")
    raw["objects"][0]["body"] = {"levels_db_spl": {"talking": 400}}
    with pytest.raises(InputError, match=r"objects\[0\]\.body\.levels_db_spl\.talking: must be <= 140"):
        parse_scenario(raw, "short.yaml")


def test_a_sound_class_registered_after_import_sounds_at_its_own_level(monkeypatch):
    from sim.cosim import SoundScene
    from sim.sources import SOURCE_CLASSES, Talking

    class LoudTalking(Talking):
        typical_level_db_spl = Talking.typical_level_db_spl + 20.0

    scenario = parse_scenario(yaml.safe_load(yaml.safe_dump(SHORT)), "short.yaml")

    def level_db(seed):
        sounds = SoundScene(scenario, 16000.0, {}, np.random.SeedSequence(seed).spawn(2))
        signal = np.concatenate([sounds.next_frame(n, 320)[0] for n in range(60, 160)], axis=1)
        return 20 * np.log10(np.sqrt(np.mean(signal**2)))

    before = level_db(0)
    monkeypatch.setitem(SOURCE_CLASSES, "talking", LoudTalking)
    assert level_db(0) - before == pytest.approx(20.0, abs=1e-6)


def test_the_localisation_experts_options_reach_the_loop(short):
    from robot.localisation import LocaliserConfig, TrackerConfig

    config = CosimConfig(fs=24000.0, localisation=LocaliserConfig(noise_weighting=True),
                         tracking=TrackerConfig(merge_distance=0.1))
    sim = CoSimulation(short, config, np.random.SeedSequence(0))
    try:
        cues, tracker = sim.localiser.cues.config, sim.localiser.tracker.config
        assert cues.noise_weighting and (cues.fs, cues.frame_s) == (24000.0, short.frame_s)
        assert tracker.merge_distance == 0.1 and tracker.frame_s == short.frame_s
        sim.step()
    finally:
        sim.close()
    with pytest.raises(TypeError, match="CosimConfig.localisation must be a robot.localisation"):
        CosimConfig(localisation={"noise_weighting": True})


def test_the_command_line_sets_the_localisation_experts_options(short_file):
    from sim.cli import build_parser
    from sim.cosim_run import _validate

    argv = ["cosim", str(short_file), "--localisation", "noise_weighting=true",
            "--localisation", "min_peak=0.2", "--tracking", "confirm_hits=2"]
    _, _, config, _ = _validate(build_parser(argv).parse_args(argv))
    assert config.localisation.noise_weighting and config.localisation.min_peak == 0.2
    assert config.tracking.confirm_hits == 2


def test_the_label_level_with_the_neck_counts_the_orders_not_the_yaw():
    # The reflex turns to every onset whatever it sees: the same orders with instant turns
    # and with the neck's, though the neck's head takes a while to follow each.
    fire = load_scenario(Path(__file__).resolve().parents[2] / "data" / "scenarios" / "fire.yaml")
    instant = label_level_twin(fire.with_error_rate(0.0), ["reflex"], 0, 3, None)["reflex"]
    neck, speed = neck_twin(fire.with_error_rate(0.0), ["reflex"], 0, 3, None, None)
    assert speed == 6.0 and neck["reflex"]["mean_moves"] == instant["mean_moves"] > 0
    assert neck["reflex"]["latency_s_mean"] > instant["latency_s_mean"] + 0.1
    assert neck["reflex"]["on_target_fraction"] < instant["on_target_fraction"]


def bundled_fire():
    """The bundled fire scenario, its frames, its objects' true azimuths ``(T, J)``, and
    the fire's index and onset."""
    fire = load_scenario(Path(__file__).resolve().parents[2] / "data" / "scenarios" / "fire.yaml")
    truth = np.broadcast_to(fire.azimuths, (fire.n_frames, fire.n_objects)).astype(float)
    k = next(i for i, o in enumerate(fire.objects) if o.name == "fire")
    return fire, fire.n_frames, truth, k, fire.objects[k].present[0]


def test_the_fire_rate_comes_with_its_interval():
    # 50 runs measure a rate to about ±0.1: the statistics say how far, as the table does.
    fire, T, truth, k, onset = bundled_fire()

    def run(r, faced_after_s):
        yaw = np.zeros(T)
        yaw[onset + round(faced_after_s / fire.frame_s):] = fire.azimuths[k]
        none = np.full(T, -1)
        return RunResult("dynamic", r, yaw, yaw, none, none, np.zeros(T, np.int64),
                         np.zeros(T, bool), truth, np.full(T, np.nan), "", {}, 1.0)

    stats = summarise_runs(fire, [run(r, s) for r, s in enumerate([0.5, 0.9, 0.98, 1.5])])
    assert stats["fire_turn_within_1s_rate"] == 0.75 and stats["fire_ignitions"] == 4
    low, high = stats["fire_turn_within_1s_ci95"]
    assert low < 0.75 < high and (low, high) == tuple(proportion_interval(3, 4))
    assert [round(x, 3) for x in proportion_interval(38, 50)] == [0.626, 0.857]
    table = format_table({"scenario": "fire", "runs": 4, "seed": 0, "camera_every": 1,
                          "interrupted": False, "strategies": {"dynamic": stats},
                          "label_level": {}, "facing_tolerance_deg": 10.0,
                          "realtime_factor": 1.0}, 1.0)
    assert f"interval over 4 ignitions: dynamic {low:.2f}-{high:.2f}" in table


def test_a_head_passing_the_fire_on_a_turn_elsewhere_does_not_face_it():
    fire, T, truth, k, onset = bundled_fire()
    # the head swings from the talkers (50°) to a track at -150°, through the fire's -100°
    yaw = np.clip(np.radians(50.0) - np.radians(7.0) * np.maximum(0, np.arange(T) - onset),
                  np.radians(-150.0), None)
    none = np.full(T, -1)

    def run(motor):
        return RunResult("dynamic", 0, yaw, motor, none, none, np.zeros(T, np.int64),
                         np.zeros(T, bool), truth, np.full(T, np.nan), "", {}, 1.0)

    elsewhere = summarise_runs(fire, [run(np.full(T, np.radians(-150.0)))])
    assert elsewhere["fire_turn_within_1s_rate"] == 0.0
    at_the_fire = summarise_runs(fire, [run(np.full(T, fire.azimuths[k]))])
    assert at_the_fire["fire_turn_within_1s_rate"] == 1.0


@pytest.mark.parametrize("error_rate", [0.0, 0.4])
def test_the_experts_mislabel_at_the_error_rate_in_the_loop(short, error_rate):
    # the audio label of a track that follows a sounding talker is 'talking' (index 1)
    # unless the expert errs, at ε; the visual expert errs too (its labels are 0 out of
    # view, so only its having erred at all is asserted)
    records = play(short, error_rate=error_rate, localiser="oracle")
    audio = [t[3] for r in records for t in r.tracks if t[6] > 0 and r.emitting[t[6] - 1]]
    visual = [t[4] for r in records for t in r.tracks if t[6] > 0]
    assert len(audio) > 100
    wrong = np.mean(np.array(audio) != 1)
    if error_rate == 0.0:
        assert wrong == 0.0 and set(visual) <= {0, 1}
    else:
        assert 0.25 < wrong < 0.55 and 2 in visual        # (0.33 of 116); fire for a person


@pytest.mark.slow
def test_ctrl_c_in_a_terminal_stops_the_worker_processes_and_keeps_the_logs(tmp_path):
    """A terminal's Ctrl-C reaches the whole process group, worker processes included:
    the command exits 130, the queued runs never start, and what the runs under way
    logged is written complete, without a traceback. (Real processes, unlike the threads
    above.)"""
    import os
    import signal
    import subprocess
    import sys
    import time

    long = copy.deepcopy(SHORT)
    long["n_frames"] = 20000                       # 400 s: minutes a run, never done in time
    for obj in long["objects"]:
        obj.pop("present", None)
        for intervals in obj["labels"].values():
            intervals[-1][1] = 20000
    long["ideal"] = [[0, 20000, 1]]
    path = tmp_path / "long.yaml"
    path.write_text(yaml.safe_dump(long))
    out = tmp_path / "out"
    process = subprocess.Popen(
        [sys.executable, "-m", "sim.cli", "cosim", str(path), "--runs", "4", "--workers", "2",
         "--strategy", "dynamic", "--camera-every", "5", "--out", str(out)],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, start_new_session=True)
    time.sleep(8)                                  # start-up, then a few seconds of runs
    os.killpg(process.pid, signal.SIGINT)
    stdout, stderr = process.communicate(timeout=120)
    assert process.returncode == 130, stderr.decode()[-2000:]
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["interrupted"] is True and metrics["partial_runs"] == {"dynamic": 2}
    rows = list(csv.reader((out / "log_dynamic.csv").read_text().splitlines()))
    assert len(rows) > 100 and all(len(r) == len(rows[0]) for r in rows)
    assert {r[0] for r in rows[1:]} == {"0", "1"}  # the two runs under way; none queued ran
    assert b"Traceback" not in stderr
