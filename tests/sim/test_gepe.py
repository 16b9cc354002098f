"""The label-level generator (GEPE) and closed loop."""

import math
import struct

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import stats

from dwmod.config import ModelConfig
from sim.evaluation import ideal_events, summarise
from sim.gepe import (HeadKinematics, LabelGenerator, run_seeds, simulate, wrap_angle,
                      wrap_angle_float)
from sim.scenario import bundled_scenario_path, count_moves, load_scenario, parse_scenario


@pytest.fixture(scope="module")
def fire():
    return load_scenario(bundled_scenario_path("fire"))


def small(error=0.0, fov=60.0, **extra):
    raw = {
        "name": "small", "n_frames": 50, "field_of_view_deg": fov,
        "modalities": [{"name": "audio", "labels": ["talking", "crackling"]},
                       {"name": "visual", "labels": ["person", "fire"], "needs_view": True}],
        "error_rates": {"audio": error, "visual": error},
        "objects": [
            {"id": 1, "azimuth_deg": 10, "labels": {"audio": [[0, 50, "talking"]],
                                                    "visual": [[0, 50, "person"]]}},
            {"id": 2, "azimuth_deg": 120, "present": [10, 50],
             "labels": {"audio": [[10, 50, "crackling"]], "visual": [[10, 50, "fire"]]}},
        ],
    }
    raw.update(extra)
    return parse_scenario(raw, "small.yaml")


def test_visual_label_only_inside_the_field_of_view():
    scenario = small()
    gen = LabelGenerator(scenario, run_seeds(0, 2))
    obs = gen.observe(20, np.radians([0.0, 120.0]))
    # Run 0 faces 0°: o1 (10°) in view, o2 (120°) not; run 1 faces o2.
    np.testing.assert_array_equal(obs.labels[0], [[1, 1], [2, 0]])
    np.testing.assert_array_equal(obs.labels[1], [[1, 0], [2, 2]])
    np.testing.assert_array_equal(obs.present[:, 1], [True, True])
    assert not gen.observe(5, np.zeros(2)).present[:, 1].any()
    np.testing.assert_array_equal(gen.visible(np.radians([40.0, 41.0]))[:, 0], [True, False])


def test_error_rate_and_wrong_labels_follow_eq11():
    """ε = 0.3 on a label of a 3-label set (∅ included): p(true) = 0.7, each of the two
    others 0.15; checked over 1000 runs × 50 frames."""
    scenario = small(error=0.3)
    gen = LabelGenerator(scenario, run_seeds(1, 1000))
    audio = np.stack([gen.observe(n, np.zeros(1000)).labels[:, 0, 0] for n in range(50)])
    counts = np.bincount(audio.ravel(), minlength=3)  # ∅, talking, crackling
    n = counts.sum()
    low, high = stats.binomtest(int(n - counts[1]), int(n), 0.3).proportion_ci(0.99)
    assert low <= 0.3 <= high
    assert stats.chisquare(counts[[0, 2]]).pvalue > 0.001  # wrong labels uniform over the others


@pytest.mark.parametrize("n_labels", [3, 100, 126, 130])
def test_a_wrong_label_is_any_other_label_of_a_large_set(n_labels):
    """ε = 1: every label wrong, none out of the set, each of the others drawn; the
    labels are bytes up to 127 (∅ included), where the true label plus an offset would
    not fit."""
    labels = [f"sound {k}" for k in range(n_labels)]
    truth = [labels[0], labels[n_labels // 2], labels[-1]]
    raw = {
        "name": "many labels", "n_frames": 200,
        "modalities": [{"name": "audio", "labels": labels}],
        "error_rates": {"audio": 1.0},
        "objects": [{"id": k + 1, "azimuth_deg": 40 * k, "labels": {"audio": [[0, 200, t]]}}
                    for k, t in enumerate(truth)],
    }
    gen = LabelGenerator(parse_scenario(raw, "many.yaml"), run_seeds(0, 100))
    drawn = np.stack([gen.observe(n, np.zeros(100)).labels[:, :, 0] for n in range(200)])
    for k, t in enumerate(truth):
        got = drawn[:, :, k].ravel().astype(int)
        true_index = labels.index(t) + 1            # 0 is ∅
        assert set(np.unique(got)) == set(range(n_labels + 1)) - {true_index}


def test_out_of_view_and_silent_labels_are_not_corrupted_by_default():
    scenario = small(error=0.5)
    empty = LabelGenerator(scenario, run_seeds(2, 200))
    labels = np.stack([empty.observe(n, np.zeros(200)).labels for n in range(50)])
    assert (labels[:, :, 1, 1] == 0).all()          # o2 never in view
    assert (labels[:10, :, 1, :] == 0).all()        # o2 absent before frame 10
    hallucinating = LabelGenerator(scenario, run_seeds(2, 200), corrupt_empty=True)
    frames = [hallucinating.observe(n, np.zeros(200)) for n in range(10, 50)]
    labels = np.stack([frame.labels for frame in frames])
    assert 0.4 < np.mean(labels[:, :, 1, 1] != 0) < 0.6
    # a made-up label reaches the model as a sensed one (its label vote takes it)
    sensed = np.stack([frame.sensed for frame in frames])
    np.testing.assert_array_equal(sensed[:, :, 1, 1], labels[:, :, 1, 1] != 0)


def test_labels_made_up_for_no_input_change_the_runs(fire):
    seeds = run_seeds(0, 20)
    plain = simulate(fire, "dynamic", seeds)["dynamic"]
    made_up = simulate(fire, "dynamic", seeds, corrupt_empty=True)["dynamic"]
    assert not np.array_equal(plain.focus, made_up.focus)


def test_results_do_not_depend_on_the_batch_size(fire):
    seeds = run_seeds(5, 12)
    scenario = fire.with_error_rate(0.4)
    reference = simulate(scenario, ["dynamic", "binary"], seeds, batch_size=12)
    for batch_size in (1, 5):
        other = simulate(scenario, ["dynamic", "binary"], seeds, batch_size=batch_size)
        for name in reference:
            np.testing.assert_array_equal(other[name].focus, reference[name].focus)
            np.testing.assert_array_equal(other[name].yaw, reference[name].yaw)


def test_a_strategy_instance_runs_by_its_name(fire):
    from dwmod.weights import DynamicStrategy

    seeds = run_seeds(5, 4)
    scenario = fire.with_error_rate(0.4)
    by_name = simulate(scenario, "dynamic", seeds)
    by_instance = simulate(scenario, DynamicStrategy(), seeds)
    assert list(by_instance) == ["dynamic"]
    np.testing.assert_array_equal(by_instance["dynamic"].focus, by_name["dynamic"].focus)
    with pytest.raises(ValueError, match="strategies must have different names"):
        simulate(scenario, ["dynamic", DynamicStrategy()], seeds)


def test_same_seed_same_runs_and_other_seed_other_runs(fire):
    scenario = fire.with_error_rate(0.4)
    a = simulate(scenario, "binary", run_seeds(3, 4))["binary"]
    b = simulate(scenario, "binary", run_seeds(3, 4))["binary"]
    c = simulate(scenario, "binary", run_seeds(4, 4))["binary"]
    np.testing.assert_array_equal(a.focus, b.focus)
    assert not np.array_equal(a.focus, c.focus)


LITERAL = ModelConfig(labelling="frame", selection="newest")


@settings(max_examples=6, deadline=None)
@given(st.integers(0, 2**31), st.sampled_from(["dynamic", "binary"]),
       st.sampled_from(["literal", "default"]))
def test_without_errors_a_run_follows_the_ideal_schedule(fire, seed, strategy, reading):
    scenario = fire.with_error_rate(0.0)
    config = LITERAL if reading == "literal" else ModelConfig()
    run = simulate(scenario, strategy, run_seeds(seed, 1), config=config)[strategy]
    assert count_moves(run.focus[0]) == scenario.ideal_moves
    # Off the ideal only during the decision time after each event: 5 frames (Eq. 9) in
    # the literal reading. By default a changed label first wins its vote (half the
    # window), and an object newly incongruent takes the focus from one that has been
    # incongruent for long only when its own weight reaches 1 (n = 21).
    if reading == "literal":
        decision = 5
    else:
        decision = config.window_frames // 2 + 21
    off = run.focus[0] != scenario.ideal_focus
    events = ideal_events(scenario.ideal_focus)
    allowed = np.zeros_like(off)
    for onset in events.onset:
        allowed[onset:onset + decision] = True
    assert not (off & ~allowed).any()


def test_head_speed_limit_delays_facing(fire):
    raw_speed = np.radians(60.0)
    from dataclasses import replace
    slow = replace(fire.with_error_rate(0.0), max_speed=raw_speed)
    run = simulate(slow, "binary", run_seeds(0, 1))["binary"]
    steps = np.abs(wrap_angle(np.diff(run.yaw[0].astype(float))))
    assert steps.max() <= raw_speed * fire.frame_s + 1e-6
    instant = simulate(fire.with_error_rate(0.0), "binary", run_seeds(0, 1))["binary"]
    slow_stats = summarise(slow, run.focus, run.yaw)
    fast_stats = summarise(fire, instant.focus, instant.yaw)
    # o1 at 50° from rest needs 50/60 s ≈ 42 frames more than an instant turn.
    assert slow_stats["latency_frames_mean"] > fast_stats["latency_frames_mean"] + 20


def test_a_neck_with_stops_turns_the_long_way_round():
    # From 150° to -100°: 110° through 180° if the head can turn past it, 250° through 0°
    # if the joint stops at ±180°, as the robot's neck does.
    start, order, step = np.radians(150.0), np.radians(-100.0), np.radians(10.0)
    free = HeadKinematics(start, step / 0.02, 0.02, 1)
    stops = HeadKinematics(start, step / 0.02, 0.02, 1, yaw_range=(-np.pi, np.pi))
    path_free = [float(np.degrees(free.follow(order)[0])) for _ in range(30)]
    path_stops = [float(np.degrees(stops.follow(order)[0])) for _ in range(30)]
    assert path_free[0] == pytest.approx(160.0) and path_free[10] == pytest.approx(-100.0)
    assert path_stops[0] == pytest.approx(140.0) and path_stops[24] == pytest.approx(-100.0)
    assert path_stops[23] == pytest.approx(-90.0) and path_stops[-1] == pytest.approx(-100.0)
    assert all(-100.0 - 1e-9 <= y <= 150.0 for y in path_stops)
    instant = HeadKinematics(start, None, 0.02, 1, yaw_range=(-np.pi / 2, np.pi / 2))
    assert float(instant.follow(order)[0]) == pytest.approx(-np.pi / 2)   # held at its stop


def test_a_turn_that_takes_time_lets_the_binary_weighting_cut_it_short(fire):
    # With the neck's 6 rad/s the view sweeps across the persons mid-turn, their
    # categories change one by one, and Eq. (7) passes the focus at each change: most of
    # the binary weighting's moves then start before the head has reached its last order.
    # Eq. (9) filters those changes out; instant turns leave no time for them.
    from dataclasses import replace
    scenario = fire.with_error_rate(0.4)
    neck = replace(scenario, max_speed=6.0)

    def moves_and_cut_short(scenario, strategy, yaw_range):
        run = simulate(scenario, strategy, run_seeds(0, 100), yaw_range=yaw_range)[strategy]
        focus = run.focus.astype(int)
        motor = fire.order_azimuth(focus)
        moves = np.abs(wrap_angle(np.diff(motor, axis=1))) > np.radians(10.0)
        behind = np.abs(wrap_angle(run.yaw[:, :-1] - motor[:, :-1])) > np.radians(10.0)
        return moves.sum() / 100, (moves & behind).sum() / 100

    instant_moves, instant_cut = moves_and_cut_short(scenario, "binary", None)
    neck_moves, neck_cut = moves_and_cut_short(neck, "binary", (-np.pi, np.pi))
    assert instant_cut == 0 and neck_moves > 2 * instant_moves and neck_cut > neck_moves / 2
    dynamic_moves, dynamic_cut = moves_and_cut_short(neck, "dynamic", (-np.pi, np.pi))
    assert dynamic_moves < instant_moves / 3 and dynamic_cut < 0.5


def test_summary_counts_moves_and_time_on_target(fire):
    focus = np.asarray(fire.ideal_focus)[None].astype(np.int8)
    yaw = np.where(focus >= 0, fire.azimuths[np.maximum(focus, 0)], fire.rest_azimuth)
    result = summarise(fire, focus, yaw)
    assert result["mean_moves"] == fire.ideal_moves == 4
    assert result["on_target_fraction"] == 1.0
    assert result["latency_frames_mean"] == 0.0


def test_a_pause_in_a_sound_gives_the_reflex_another_onset():
    # o1 talks from frame 0 and o2 crackles from frame 10; with o1 silent over frames
    # 20-29 its sound starts again at 30, and the reflex turns back to it.
    scenario = small()
    pause = np.ones((1, 50, 2), dtype=bool)
    pause[0, 20:30, 0] = False
    plain = simulate(scenario, "reflex", run_seeds(0, 1))["reflex"].focus[0]
    paused = simulate(scenario, "reflex", run_seeds(0, 1), sound_activity=pause)["reflex"].focus[0]
    assert count_moves(plain) == 2 and plain[-1] == 1
    assert count_moves(paused) == 3 and paused[-1] == 0 and paused[29] == 1
    # the pause changes what the reflex hears, not the labels the experts give
    seeds = run_seeds(0, 1)
    a = LabelGenerator(scenario, seeds).observe(25, np.zeros(1))
    b = LabelGenerator(scenario, seeds, sound_activity=np.moveaxis(pause, 0, -1)).observe(25, np.zeros(1))
    np.testing.assert_array_equal(a.labels, b.labels)
    assert a.active[0].tolist() == [True, True] and b.active[0].tolist() == [False, True]
    with pytest.raises(ValueError, match="sound_activity must have shape"):
        simulate(scenario, "reflex", run_seeds(0, 2), sound_activity=pause)


@pytest.mark.slow
def test_paper_direction_of_effect_at_40_percent(fire):
    """The paper's claim at ε = 0.4 over 1000 runs: the dynamic weighting moves the head far
    less than the binary one, with a far smaller variance; the reflex is on target less."""
    runs = simulate(fire.with_error_rate(0.4), ["dynamic", "binary", "reflex"], run_seeds(0, 1000))
    s = {name: summarise(fire, r.focus, r.yaw) for name, r in runs.items()}
    assert s["binary"]["mean_moves"] >= 1.5 * fire.ideal_moves
    assert s["binary"]["var_moves"] >= 2
    assert s["dynamic"]["mean_moves"] < s["binary"]["mean_moves"] / 2
    assert s["dynamic"]["var_moves"] < s["binary"]["var_moves"] / 10
    assert s["reflex"]["on_target_fraction"] < s["dynamic"]["on_target_fraction"]


def test_a_scenario_with_a_third_modality_runs_through_the_loop():
    raw = {
        "name": "three", "n_frames": 40,
        "modalities": [{"name": "audio", "labels": ["talking"]},
                       {"name": "visual", "labels": ["person"], "needs_view": True},
                       {"name": "action", "labels": ["standing", "falling"]}],
        "objects": [
            {"id": k, "azimuth_deg": 10 * k,
             "labels": {"audio": [[0, 40, "talking"]], "visual": [[0, 40, "person"]],
                        "action": [[0, 40, "falling" if k == 3 else "standing"]]}}
            for k in (1, 2, 3)],
        "ideal": [[0, 40, 3]],
    }
    scenario = parse_scenario(raw, "three.yaml")
    run = simulate(scenario, "dynamic", run_seeds(0, 1))["dynamic"]
    assert run.focus[0, -1] == 2  # the falling person
    assert count_moves(run.focus[0]) == 1


def test_more_objects_and_labels_than_a_byte_holds_run_through_the_loop():
    # 130 talkers in a ring and a 130th label: the stored labels and focus are bytes
    # (int8) up to 127 of them, wider past it
    labels = [f"sound {k}" for k in range(130)]
    raw = {
        "name": "crowd", "n_frames": 30,
        "modalities": [{"name": "audio", "labels": labels}],
        "objects": [{"id": k + 1, "azimuth_deg": -179 + 2.5 * k,
                     "labels": {"audio": [[0, 30, "sound 0" if k < 129 else "sound 129"]]}}
                    for k in range(130)],
        "ideal": [[0, 30, 130]],
    }
    scenario = parse_scenario(raw, "crowd.yaml")
    run = simulate(scenario, "binary", run_seeds(0, 2))["binary"]
    assert (run.focus[:, -1] == 129).all()    # the one rare sound, the 130th object
    assert run.yaw[0, -1] == pytest.approx(math.radians(-179 + 2.5 * 129), abs=1e-6)


@given(st.one_of(st.floats(-50.0, 50.0), st.sampled_from([0.0, -0.0, math.pi, -math.pi, 3 * math.pi,
                                                         math.inf, -math.inf, math.nan])))
@settings(max_examples=300, deadline=None)
def test_wrap_angle_float_is_wrap_angle_bit_for_bit(angle):
    """The loop's per-track wraps stand in for the array version: the same bits."""
    with np.errstate(invalid="ignore"):                 # inf - inf, for the infinities
        expected = float(wrap_angle(angle))
    got = wrap_angle_float(angle)
    assert struct.pack("<d", got) == struct.pack("<d", expected) or (
        math.isnan(got) and math.isnan(expected))
