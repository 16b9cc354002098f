"""Localisation expert: model inversion, GCC-PHAT accuracy, tracking, front/back, silence."""

import math
import warnings
from dataclasses import replace

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from robot import binaural_model as bm
from scipy.optimize import linear_sum_assignment

from robot.localisation import (AzimuthTracker, CueEstimator, LocalisationExpert, LocaliserConfig,
                                TrackerConfig, gated_assignment, kalman_predict,
                                kalman_update_first_state)
from sim.binaural import BinauralConfig, BinauralRenderer, yaw_head_pose
from sim.sources import make_source

FS = 16000.0
N = 320


@given(st.floats(-np.pi / 2, np.pi / 2))
@settings(max_examples=200, deadline=None)
def test_itd_inversion_round_trips(lateral):
    for model in bm.ITD_MODELS:
        itd = bm.itd(lateral, model)
        assert bm.lateral_from_itd(itd, model) == pytest.approx(lateral, abs=1e-9)


def test_itd_inversion_clips_beyond_the_maximum():
    assert bm.lateral_from_itd(1e-3) == pytest.approx(np.pi / 2)
    assert bm.lateral_from_itd(-1e-3) == pytest.approx(-np.pi / 2)


def run(azimuths_deg, frames=40, snr_db=20.0, yaw_of=lambda k: 0.0, active_of=None, seed=0,
        kind="noise", expert=None):
    rng = np.random.default_rng(seed)
    streams = rng.spawn(len(azimuths_deg) + 1)
    config = BinauralConfig(snr_db=snr_db, snr_reference_db_spl=70.0 - 20 * math.log10(1.5))
    renderer = BinauralRenderer(len(azimuths_deg), config, streams[-1])
    sources = [make_source(kind, FS, 70.0, s) for s in streams[:-1]]
    expert = expert or LocalisationExpert()
    a = np.deg2rad(np.asarray(azimuths_deg, dtype=float))
    positions = 1.5 * np.stack([np.cos(a), np.sin(a), np.zeros_like(a)], axis=1)
    out = []
    for k in range(frames):
        mics, rotation = yaw_head_pose(yaw_of(k))
        active = None if active_of is None else np.array(active_of(k))
        ears = renderer.render_frame(np.stack([s.next_frame(N) for s in sources]), positions, mics,
                                     rotation, active=active)
        out.append(expert.process(ears, yaw_of(k)))
    return out


@pytest.mark.parametrize("azimuth_deg", [-80, -45, -10, 0, 25, 60, 85])
def test_single_source_lateral_within_one_degree(azimuth_deg):
    frames = run([azimuth_deg], frames=20)
    lateral = np.rad2deg([f.estimate.lateral[0] for f in frames[3:]])
    assert np.sqrt(np.mean((lateral - azimuth_deg) ** 2)) < 1.0


@pytest.mark.parametrize("fs", [8000.0, 10000.0, 12000.0])
def test_the_default_bands_fit_a_lower_sampling_rate(fs):
    # the default bands are set for 16 kHz; below 12.6 kHz their top edges pass fs/2
    config = LocaliserConfig(fs=fs)
    assert config.effective_band_hz == (100.0, 5000.0 * fs / 16000.0)
    assert config.effective_ild_band_edges_hz[-1] <= fs / 2
    assert LocaliserConfig(band_hz=(200.0, 3000.0), fs=fs).effective_band_hz == (200.0, 3000.0)
    # a config replaced with another rate fits the default bands to it, not the first rate
    for other in (16000.0, 8000.0):
        moved = replace(config, fs=other)
        assert moved.effective_band_hz == LocaliserConfig(fs=other).effective_band_hz
        assert (moved.effective_ild_band_edges_hz
                == LocaliserConfig(fs=other).effective_ild_band_edges_hz)
    assert replace(LocaliserConfig(band_hz=(200.0, 3000.0), fs=fs),
                   fs=16000.0).effective_band_hz == (200.0, 3000.0)
    # as a simulation gives the expert its rate, and a source at 40 degrees is placed
    expert = LocalisationExpert.with_options(None, None, fs=fs, frame_s=0.02)
    n = round(fs * 0.02)
    rng = np.random.default_rng(0)
    renderer = BinauralRenderer(1, BinauralConfig(fs=fs, snr_db=20.0), rng.spawn(1)[0])
    source = make_source("noise", fs, 70.0, rng)
    position = 1.5 * np.array([[math.cos(math.radians(40)), math.sin(math.radians(40)), 0.0]])
    mics, rotation = yaw_head_pose(0.0)
    lateral = [expert.process(renderer.render_frame(source.next_frame(n)[None], position, mics,
                                                    rotation), 0.0).estimate.lateral
               for _ in range(20)]
    assert np.rad2deg([frame[0] for frame in lateral[3:]]) == pytest.approx(40.0, abs=1.0)


def test_ild_estimate_agrees_with_the_itd_side():
    frames = run([50], frames=10)
    ild_lateral = np.array([f.estimate.lateral_ild for f in frames[3:]])
    assert np.all(np.rad2deg(ild_lateral) > 25.0)
    assert np.all(np.array([f.estimate.ild_db for f in frames[3:]]) > 0.0)


def test_two_simultaneous_sources_give_two_peaks():
    frames = run([-40, 35], frames=20)
    tracks = frames[-1].tracks
    found = sorted(t.azimuth_world_deg for t in tracks)
    assert len(found) == 2
    assert abs(found[0] + 40) < 3.0 and abs(found[1] - 35) < 3.0


def turn(k):
    """Still for 10 frames, then a 20 degree left turn at 100 degrees/s."""
    return np.deg2rad(min(20.0, max(0.0, (k - 10) * 2.0)))


@pytest.mark.parametrize("azimuth_deg", [150, -120, 30, -30])
def test_a_head_turn_resolves_front_and_back(azimuth_deg):
    still = run([azimuth_deg], frames=40)[-1].tracks
    assert len(still) == 1 and not still[0].front_back_resolved
    mirror = 180.0 - azimuth_deg
    front = azimuth_deg if abs(azimuth_deg) < 90 else mirror
    assert abs(bm.wrap_angle(np.deg2rad(still[0].azimuth_world_deg - front))) < np.deg2rad(2.0)
    turned = run([azimuth_deg], frames=40, yaw_of=turn)[-1].tracks
    assert len(turned) == 1 and turned[0].front_back_resolved
    assert abs(bm.wrap_angle(np.deg2rad(turned[0].azimuth_world_deg - azimuth_deg))) < np.deg2rad(2.0)


@pytest.mark.parametrize("azimuth_deg", [90, -90, 88])
def test_a_source_on_the_interaural_axis_is_resolved_by_a_turn(azimuth_deg):
    # born on the axis, the track's two sides start in one place; each following the
    # candidate nearer to it, they stayed one through any turn and never resolved
    turned = run([azimuth_deg], frames=40, yaw_of=turn)[-1].tracks
    assert len(turned) == 1 and turned[0].front_back_resolved
    assert abs(bm.wrap_angle(np.deg2rad(turned[0].azimuth_world_deg - azimuth_deg))) < np.deg2rad(2.0)


def test_an_unresolved_track_reports_its_mirror_image_until_a_turn_settles_it():
    still = run([150], frames=40)[-1].tracks[0]
    assert abs(still.azimuth_world_deg - 30.0) < 2.0        # heard in front first
    assert abs(math.degrees(still.mirror_world) - 150.0) < 2.0
    turned = run([150], frames=40, yaw_of=turn)[-1].tracks[0]
    assert turned.front_back_resolved and math.isnan(turned.mirror_world)


def feed(tracker, lateral_deg, yaw_deg, frames=1):
    for _ in range(frames):
        tracks = tracker.update([math.radians(lateral_deg)], [1.0], math.radians(yaw_deg))
    return tracks


@pytest.mark.parametrize("birth_min_peak, tracked", [(0.0, True), (0.25, False)])
def test_a_weak_peak_starts_a_track_only_above_the_birth_threshold(birth_min_peak, tracked):
    tracker = AzimuthTracker(TrackerConfig(birth_min_peak=birth_min_peak))
    for _ in range(10):
        tracks = tracker.update([math.radians(30.0)], [0.2], 0.0)
    assert bool(tracks) is tracked


def test_a_track_started_above_the_birth_threshold_is_kept_by_weaker_peaks():
    # the threshold is for starting tracks only: a track started by strong peaks follows
    # its source through peaks below it, as without the threshold
    kept = []
    for birth_min_peak in (0.0, 0.25):
        tracker = AzimuthTracker(TrackerConfig(birth_min_peak=birth_min_peak))
        feed(tracker, 30.0, 0.0, frames=10)
        for k in range(100):
            tracks = tracker.update([math.radians(30.0 + 0.05 * k)], [0.2], 0.0)
        (track,) = tracks
        assert track.active and abs(track.azimuth_world_deg - 35.0) < 1.0
        kept.append((track.id, track.azimuth_world, track.variance))
    assert kept[0] == kept[1]


def test_the_birth_threshold_is_checked():
    with pytest.raises(ValueError, match="birth_min_peak"):
        TrackerConfig(birth_min_peak=1.5)


@pytest.mark.parametrize("clutter, settled_by_one", [(0.2, False), (0.0, True)])
def test_one_stray_measurement_does_not_settle_front_and_back(clutter, settled_by_one):
    # A source at 30° in front, the head still at 0°: front (30°) and back (150°) explain
    # the cues alike. Then the head is at 10° and one measurement (40°) fits the back
    # image only, as a peak of another source or of the noise can: with the clutter
    # mixture one such frame is not enough to settle the side; with the plain Gaussian
    # score it is, wrongly.
    tracker = AzimuthTracker(TrackerConfig(clutter_probability=clutter))
    (track,) = feed(tracker, 30.0, 0.0, frames=10)
    assert not track.front_back_resolved
    (track,) = feed(tracker, 40.0, 10.0)
    assert track.front_back_resolved is settled_by_one
    if not settled_by_one:
        # the frames that follow, all consistent with the front, settle it right
        (track,) = feed(tracker, 20.0, 10.0, frames=5)
        assert track.front_back_resolved and abs(track.azimuth_world_deg - 30.0) < 2.0


@pytest.mark.parametrize("side_frames, settled_by_one", [(1, True), (2, False)])
def test_a_threshold_below_one_frames_bound_needs_two_frames_to_keep_a_stray_peak_out(
        side_frames, settled_by_one):
    # The same stray frame, with the side settled at a log-likelihood ratio of 6: under
    # the ~6.5 that the clutter mixture lets one full-strength measurement move it by, so
    # that frame alone settles the side (wrongly), unless the ratio must stay past the
    # threshold for two updates in a row; then the consistent frames settle it right.
    tracker = AzimuthTracker(TrackerConfig(front_back_llr=6.0, side_frames=side_frames))
    (track,) = feed(tracker, 30.0, 0.0, frames=10)
    (track,) = feed(tracker, 40.0, 10.0)
    assert track.front_back_resolved is settled_by_one
    if not settled_by_one:
        (track,) = feed(tracker, 20.0, 10.0, frames=5)
        assert track.front_back_resolved and abs(track.azimuth_world_deg - 30.0) < 2.0


def test_side_frames_must_be_a_small_positive_integer():
    for value in (0, 21, 1.5, True):
        with pytest.raises(ValueError, match="side_frames"):
            TrackerConfig(side_frames=value)


@pytest.mark.parametrize("azimuth_deg", [150, 30, -120])
def test_a_slow_turn_settles_the_side_only_with_the_still_source_evidence(azimuth_deg):
    # A 20° turn at 10°/s, exact cues: the filters' ratio alone settles nothing (at 20°/s
    # and faster it does). The wrong side's candidates spread over 40° where the right
    # side's stay in one place: the still-source evidence settles it, rightly.
    settled = []
    for still_side_s in (0.0, 1.0):
        tracker = AzimuthTracker(TrackerConfig(still_side_s=still_side_s))
        for k in range(120):
            yaw = min(20.0, 0.2 * k)
            tracks = feed(tracker, _lateral_deg(azimuth_deg, yaw), yaw)
        (track,) = tracks
        settled.append(track.front_back_resolved)
    assert settled == [False, True]
    assert abs(bm.wrap_angle(np.deg2rad(track.azimuth_world_deg - azimuth_deg))) < np.deg2rad(1.0)


def test_the_still_source_evidence_is_nil_with_the_head_still():
    # with the head still a measurement's two candidates are mirror images, so the two
    # sides' candidates scatter alike whatever the cues' errors: no side is settled
    rng = np.random.default_rng(3)
    tracker = AzimuthTracker(TrackerConfig(still_side_s=1.0))
    for _ in range(200):
        # cues off by 3° RMS, as the tracker's variance model has them for peaks of 0.2
        tracks = tracker.update([math.radians(40.0 + 3.0 * rng.standard_normal())], [0.2], 0.0)
    (track,) = tracks
    assert not track.front_back_resolved and abs(track.azimuth_world_deg - 40.0) < 2.0
    assert tracker._still_llr(tracker._tracks[0]) == pytest.approx(0.0, abs=1e-6)


def test_still_side_s_is_checked():
    for value in (-1.0, 0.01, math.nan, "1", True):
        with pytest.raises(ValueError, match="still_side_s"):
            TrackerConfig(still_side_s=value)


def _lateral_deg(source_deg, yaw_deg):
    """The lateral angle a source at ``source_deg`` has for a head at ``yaw_deg``."""
    return math.degrees(math.asin(math.sin(math.radians(source_deg - yaw_deg))))


def test_a_settled_side_is_reversed_when_a_turn_says_otherwise():
    # A track settled in front at 30° (a turn to 20° and back); then a source starts behind,
    # at 150°, which gives the still head the same lateral angle. The head turns toward the
    # track at 300°/s, following it: the track's side reverses within a few frames and the
    # head is led to the source, as one track. (Dropping the losing side for good, the
    # track stays at 30° and the source becomes a second track.)
    tracker = AzimuthTracker()
    yaw = 0.0
    for k in range(60):
        yaw = min(20.0, max(0.0, (k - 10) * 2.0)) if k < 30 else max(0.0, yaw - 2.0)
        tracks = feed(tracker, _lateral_deg(30.0, yaw), yaw)
    (track,) = tracks
    assert track.front_back_resolved and abs(track.azimuth_world_deg - 30.0) < 1.0
    tracks = feed(tracker, _lateral_deg(150.0, yaw), yaw, frames=10)
    for _ in range(40):
        yaw += float(np.clip(tracks[0].azimuth_world_deg - yaw, -6.0, 6.0))
        tracks = feed(tracker, _lateral_deg(150.0, yaw), yaw)
    assert [t.id for t in tracks] == [track.id] and tracks[0].front_back_resolved
    assert abs(tracks[0].azimuth_world_deg - 150.0) < 1.0 and abs(yaw - 150.0) < 1.0


def test_cues_heard_during_a_head_turn_point_at_the_source():
    # The renderer moves the ears across each frame; the expert gets the yaw halfway
    # through it. The averaged correlation lags the turn (a lagging cue looks like a source
    # behind), so while the head turns each peak is located on the frame's own correlation.
    rng = np.random.default_rng(3)
    renderer = BinauralRenderer(1, BinauralConfig(snr_db=20.0), rng.spawn(1)[0])
    source = make_source("noise", FS, 70.0, rng.spawn(1)[0])
    position = np.array([[1.5 * math.cos(math.radians(60)), 1.5 * math.sin(math.radians(60)), 0]])
    yaw = [min(60.0, max(0.0, (k - 10) * 6.9)) for k in range(30)]  # 345°/s, as the head
    expert, errors = LocalisationExpert(), []
    for k in range(30):
        mics, rotation = yaw_head_pose(math.radians(yaw[k]))
        ears = renderer.render_frame(source.next_frame(N)[None], position, mics, rotation)
        frame = expert.process(ears, math.radians(0.5 * (yaw[k] + yaw[max(k - 1, 0)])))
        front = math.degrees(frame.estimate.head_yaw + frame.estimate.lateral[0])
        errors.append(front - 60.0)
    assert max(abs(e) for e in errors[11:20]) < 2.0              # while turning
    assert abs(frame.tracks[0].azimuth_world_deg - 60.0) < 1.5


@pytest.mark.parametrize("max_elevation_deg, n_tracks", [(35.0, 1), (0.0, 2)])
def test_a_source_below_the_ears_is_followed_through_a_turn(max_elevation_deg, n_tracks):
    # Burning papers on the floor 2 m away, 0.7 m below the ears (19°), behind the robot at
    # -100°; the head, at 50°, turns to it at 345°/s. Two ears hear the source on its cone
    # of confusion, up to 19° nearer the median plane than it is, and by a different
    # amount as the head turns. Fitting each track's cone, one track follows it through the
    # turn; taking every source in the ears' plane, the track drifts off during the turn
    # and a second one is born at the source.
    rng = np.random.default_rng(3)
    renderer = BinauralRenderer(1, BinauralConfig(snr_db=20.0), rng.spawn(1)[0])
    source = make_source("noise", FS, 70.0, rng.spawn(1)[0])
    a = math.radians(-100.0)
    position = np.array([[2.0 * math.cos(a), 2.0 * math.sin(a), -0.7]])
    expert = LocalisationExpert(tracker=TrackerConfig(max_elevation=math.radians(max_elevation_deg)))
    yaw = [50.0 - min(150.0, max(0.0, (k - 50) * 6.9)) for k in range(100)]
    azimuths = []
    for k in range(100):
        mics, rotation = yaw_head_pose(math.radians(yaw[k]))
        ears = renderer.render_frame(source.next_frame(N)[None], position, mics, rotation)
        tracks = expert.process(ears, math.radians(0.5 * (yaw[k] + yaw[max(k - 1, 0)]))).tracks
        azimuths.append(tracks[0].azimuth_world_deg if tracks else math.nan)
    assert len(tracks) == n_tracks
    if n_tracks == 1:
        assert tracks[0].front_back_resolved
        # within 2° of the source from 0.16 s into the turn (a fifth of it) on
        assert max(abs(azimuths[k] + 100.0) for k in range(58, 100)) < 2.0
        assert abs(math.degrees(tracks[0].elevation) - 19.3) < 3.0


def test_wrap_around_at_180_degrees():
    tracks = run([179.0], frames=40, yaw_of=turn)[-1].tracks
    assert len(tracks) == 1
    assert abs(bm.wrap_angle(tracks[0].azimuth_world - np.deg2rad(179.0))) < np.deg2rad(2.0)
    assert -np.pi <= tracks[0].azimuth_world < np.pi


def test_a_track_survives_two_seconds_of_silence_with_growing_variance():
    frames = run([40], frames=150, active_of=lambda k: [not 30 <= k < 130])
    before, during, after = frames[29].tracks, frames[128].tracks, frames[-1].tracks
    assert len(before) == len(during) == len(after) == 1
    assert before[0].id == during[0].id == after[0].id
    assert not during[0].active and after[0].active
    assert during[0].variance > before[0].variance
    assert abs(after[0].azimuth_world_deg - 40.0) < 2.0
    assert frames[128].estimate.lateral.size == 0  # the noise alone is heard as silence


def test_a_track_dies_after_max_silence():
    expert = LocalisationExpert(tracker=TrackerConfig(max_silence_s=0.5))
    frames = run([40], frames=80, active_of=lambda k: [k < 20], expert=expert)
    assert frames[30].tracks and not frames[-1].tracks


def test_digital_silence_gives_no_tracks_and_no_warnings():
    expert = LocalisationExpert()
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        for _ in range(50):
            frame = expert.process(np.zeros((2, N)), 0.0)
            assert frame.tracks == () and frame.estimate.lateral.size == 0


def test_an_ear_that_drops_out_for_a_frame_does_not_deafen_the_expert():
    # one frame of one ear all zeros (a microphone drop-out): its whitened cross-spectrum
    # was 0/0, and the NaN stayed in the correlation averaged over frames for good
    rng = np.random.default_rng(1)
    config = BinauralConfig(snr_db=20.0, snr_reference_db_spl=70.0 - 20 * math.log10(1.5))
    renderer = BinauralRenderer(1, config, rng.spawn(1)[0])
    source = make_source("noise", FS, 70.0, rng.spawn(1)[0])
    expert = LocalisationExpert()
    position = 1.5 * np.array([[math.cos(math.radians(40.0)), math.sin(math.radians(40.0)), 0.0]])
    mics, rotation = yaw_head_pose(0.0)
    frames = []
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        for k in range(40):
            ears = renderer.render_frame(source.next_frame(N)[None], position, mics, rotation)
            if k == 20:
                ears[1] = 0.0
            frames.append(expert.process(ears, 0.0))
    after = [f.estimate.lateral for f in frames[25:]]
    assert all(lateral.size == 1 and abs(math.degrees(lateral[0]) - 40.0) < 2.0
               for lateral in after)
    assert len(frames[-1].tracks) == 1 and frames[-1].tracks[0].active


@pytest.mark.filterwarnings("ignore:overflow encountered:RuntimeWarning")
def test_pressures_whose_squares_overflow_are_refused():
    with pytest.raises(ValueError, match="too large"):
        LocalisationExpert().process(np.full((2, N), 1e200), 0.0)


def test_same_input_same_output():
    a = run([20, -60], frames=15)
    b = run([20, -60], frames=15)
    assert [f.tracks for f in a] == [f.tracks for f in b]
    # ... and they are tracks of the two sources, not two empty lists
    for source in (20, -60):
        assert any(abs(t.azimuth_world_deg - source) < 3 for t in a[-1].tracks)
    other = run([20, -60], frames=15, seed=1)
    assert [f.tracks for f in other] != [f.tracks for f in a]


def test_talking_source_is_tracked():
    frames = run([-25], frames=100, kind="talking")
    assert any(abs(t.azimuth_world_deg + 25.0) < 3.0 for t in frames[-1].tracks)


def test_a_fresh_average_after_a_silence_spanning_a_turn():
    # a source at 40°, silent for 1 s (frames 30-80) while the head turns 60°
    def yaw(k):
        return math.radians(min(60.0, max(0.0, (k - 35) * 60.0 / 35)))

    def silent_between(k):
        return [not 30 <= k < 80]

    stale, fresh = (run([40], frames=100, yaw_of=yaw, active_of=silent_between,
                        expert=LocalisationExpert(LocaliserConfig(fresh_after_silence=option)))
                    for option in (False, True))
    # carried over, the average's strongest peak is the source where it was before the
    # turn (lateral 38°); anew, the one peak is the source now (40° - 60°)
    assert abs(np.rad2deg(stale[80].estimate.lateral[0]) - 38.2) < 1.0
    np.testing.assert_allclose(np.rad2deg(fresh[80].estimate.lateral), [-21.0], atol=1.5)
    worst = max(abs(t.azimuth_world_deg - 40.0) for f in fresh[80:] for t in f.tracks)
    assert worst < 1.5 < max(abs(t.azimuth_world_deg - 40.0) for f in stale[80:] for t in f.tracks)


def test_merge_mirrors_takes_a_phantom_at_a_settled_tracks_image_into_it():
    # a still source at -165°, a 20° turn, and three frames of a second peak 6° off: the
    # second track, never settled, reports the front candidate (about 25°), its other
    # candidate on the first track; by default it lives on, with the option it is merged
    def last_tracks(merge_mirrors):
        tracker = AzimuthTracker(TrackerConfig(merge_mirrors=merge_mirrors))
        rng, source = np.random.default_rng(0), np.deg2rad(-165.0)
        for k in range(150):
            yaw = min(np.deg2rad(20.0), max(0.0, np.deg2rad(100.0) * ((k + 0.5) * 0.02 - 0.2)))
            lateral = float(np.arcsin(np.sin(source - yaw))) + np.deg2rad(0.5) * rng.normal()
            laterals, strengths = [lateral], [0.8]
            if k in (12, 13, 14):
                laterals, strengths = [lateral, lateral + np.deg2rad(6.0)], [0.8, 0.5]
            tracks = tracker.update(np.clip(laterals, -np.pi / 2, np.pi / 2), strengths, yaw)
        return tracks

    phantom = last_tracks(False)
    assert len(phantom) == 2 and abs(phantom[1].azimuth_world_deg - 24.6) < 2.0
    assert abs(np.degrees(phantom[1].mirror_world) + 165.0) < 2.0
    merged = last_tracks(True)
    assert len(merged) == 1 and merged[0].front_back_resolved
    assert abs(merged[0].azimuth_world_deg + 165.0) < 1.0


def test_bad_input_is_named():
    expert = LocalisationExpert()
    with pytest.raises(ValueError, match="NaN or infinite"):
        expert.process(np.full((2, N), np.nan), 0.0)
    with pytest.raises(ValueError, match="NaN or infinite"):
        expert.process(np.full((2, N), np.inf), 0.0)
    with pytest.raises(ValueError, match="ear_signals"):
        expert.process(np.zeros((3, N)), 0.0)
    with pytest.raises(ValueError, match="head_yaw"):
        expert.process(np.zeros((2, N)), float("nan"))
    # 48 kHz audio into the 16 kHz expert found no cue at all, silently
    with pytest.raises(ValueError, match="960 samples per ear; a frame of 0.02 s at 16000 Hz has 320"):
        expert.process(np.zeros((2, 3 * N)), 0.0)
    tracker = AzimuthTracker()
    with pytest.raises(ValueError, match=r"radians in \[-pi/2, pi/2\], got 45.0"):
        tracker.update([45.0], [0.5], 0.0)                      # degrees by mistake
    with pytest.raises(ValueError, match=r"\(0, 1\], got 5.0"):
        tracker.update([0.5], [5.0], 0.0)
    with pytest.raises(ValueError, match="frame_s .* differ"):
        LocalisationExpert(LocaliserConfig(frame_s=0.01))
    assert LocalisationExpert(LocaliserConfig(frame_s=0.01), TrackerConfig(frame_s=0.01)) \
        .process(np.zeros((2, N // 2)), 0.0).tracks == ()
    with pytest.raises(ValueError, match="fs"):
        LocaliserConfig(fs=4000.0)
    with pytest.raises(ValueError, match="max_sources"):
        LocaliserConfig(max_sources=0)
    with pytest.raises(ValueError, match="confirm_hits"):
        TrackerConfig(confirm_hits=6, confirm_window=5)


@pytest.mark.parametrize("option, message", [
    # a source on the interaural axis (0.656 ms) would give no interior peak, silently
    ({"max_lag_s": 0.5e-3}, r"largest ITD \(0.656 ms for head_radius_m = 0.0875"),
    ({"head_radius_m": 0.15}, r"largest ITD \(1.124 ms"),
    # no FFT bin in the band: an IndexError at the first frame
    ({"band_hz": (100.0, 120.0)}, "at least two FFT bins, 2/frame_s = 100 Hz"),
    # 16 samples a frame: every frame refused at process()
    ({"frame_s": 1e-3}, "at least 32 samples at fs = 16000 Hz, got 0.001 s"),
    ({"band_hz": (100.0, 2000.0, 4000.0)}, r"band_hz must be \(low, high\)"),
])
def test_a_config_that_cannot_work_is_refused_when_made(option, message):
    with pytest.raises(ValueError, match=message):
        LocaliserConfig(**option)


def test_bands_given_as_lists_are_held_as_tuples():
    # the frozen config is a cache key: a list made it unhashable at the first frame
    config = LocaliserConfig(band_hz=[200, 4000], ild_band_edges_hz=np.array([500.0, 2000.0]))
    assert config.band_hz == (200.0, 4000.0) and config.ild_band_edges_hz == (500.0, 2000.0)
    assert LocalisationExpert(config).process(np.zeros((2, N)), 0.0).tracks == ()


def test_estimator_is_independent_of_the_tracker():
    # the expert's cues are its cue estimator's alone: a standalone estimator given the
    # same ears and yaws (the head turning) gives the same estimates to the bit
    expert = LocalisationExpert()
    heard = []
    inner = expert.process

    def process(ears, yaw):
        heard.append((np.array(ears), yaw))
        return inner(ears, yaw)

    expert.process = process
    frames = run([10, -50], frames=12, yaw_of=lambda k: 0.02 * k, expert=expert)
    estimator = CueEstimator()
    for (ears, yaw), frame in zip(heard, frames, strict=True):
        alone = estimator.estimate(ears, yaw)
        for field in ("itd_s", "lateral", "strength", "ild_db"):
            np.testing.assert_array_equal(getattr(alone, field), getattr(frame.estimate, field))
    assert frames[-1].estimate.itd_s.size == 2
    assert estimator.estimate(np.zeros((2, N))).itd_s.size == 0


def test_ild_tables_are_read_as_numpy_interpolates_them():
    # the ILD-to-lateral tables are read in plain floats: numpy's values to the bit, inside,
    # at and beyond the ends and on the grid's own points
    from robot.localisation import _interp
    tables = CueEstimator(LocaliserConfig())._plan(N)[-1]
    rng = np.random.default_rng(0)
    for model, grid in tables:
        assert isinstance(model, list)
        values = [*rng.uniform(model[0] - 3.0, model[-1] + 3.0, 5000), *model[::7],
                  model[0], model[-1], -0.0, 0.0]
        for value in values:
            assert _interp(value, model, grid) == float(np.interp(value, model, grid))


@pytest.mark.parametrize("seed", range(4))
def test_noise_floor_kept_from_frame_to_frame_is_the_windows_minimum(seed):
    # the window's extremes are kept between frames and found anew when one leaves it:
    # the floor is the one of the extremes over the whole window, frame by frame
    rng = np.random.default_rng(seed)
    cfg = LocaliserConfig(noise_floor_s=0.2)                # a window of 10 frames
    estimator = CueEstimator(cfg)
    window = []
    for _ in range(400):
        level = -math.inf if rng.random() < 0.1 else float(rng.choice([20.0, 30.0, 40.0])
                                                            + rng.normal(scale=rng.choice([0.0, 3.0])))
        window = (window + [level])[-10:]
        finite = [x for x in window if math.isfinite(x)]
        expected = (-math.inf if len(finite) < 2 or max(finite) - min(finite) <= 2 * cfg.noise_margin_db
                    else min(finite))
        assert estimator._noise_floor(level) == expected


def _filterpy_reference(x0, p0, F, Q):
    from filterpy.kalman import KalmanFilter
    kf = KalmanFilter(dim_x=2, dim_z=1)
    kf.x = np.array(x0, dtype=float).reshape(2, 1)
    kf.P = np.array(p0, dtype=float)
    kf.F, kf.Q, kf.H = np.array(F, dtype=float), np.array(Q, dtype=float), np.array([[1.0, 0.0]])
    return kf


@pytest.mark.parametrize("seed", range(5))
def test_closed_form_kalman_steps_match_filterpy(seed):
    """The closed-form 2-state predict/update against filterpy's KalmanFilter (as filterpy
    tests its class against its functional form): same x and P after 200 steps."""
    rng = np.random.default_rng(seed)
    tracker = AzimuthTracker(TrackerConfig())
    generic = rng.normal(size=(2, 2))  # any 2 x 2 transition, scaled to stay bounded
    generic /= 1.01 * np.max(np.abs(np.linalg.eigvals(generic)))
    for F, Q in ((tracker._F, tracker._Q), (generic, tracker._Q * 3.0)):
        x0, p0 = [rng.normal(), rng.normal()], np.diag(rng.uniform(1e-4, 1.0, 2))
        reference, fast = _filterpy_reference(x0, p0, F, Q), _filterpy_reference(x0, p0, F, Q)
        transition, noise = tuple(np.ravel(F).tolist()), tuple(np.ravel(Q).tolist())
        for _ in range(200):
            reference.predict()
            kalman_predict(fast, transition, noise)
            assert np.allclose(fast.x, reference.x, rtol=0, atol=1e-12)
            assert np.allclose(fast.P, reference.P, rtol=0, atol=1e-12)
            if rng.random() < 0.7:
                z, r = reference.x[0, 0] + rng.normal(scale=0.1), rng.uniform(1e-5, 1e-1)
                reference.update(np.array([[z]]), R=np.array([[r]]))
                kalman_update_first_state(fast, z, r)
                assert np.allclose(fast.x, reference.x, rtol=0, atol=1e-12)
                assert np.allclose(fast.P, reference.P, rtol=0, atol=1e-12)


@pytest.mark.parametrize("seed", range(5))
def test_tracker_hypotheses_in_plain_floats_step_as_the_filters_on_arrays(seed):
    """A track hypothesis holds its filter in plain floats: its predict and (weighted)
    update give the bits of kalman_predict and kalman_update_first_state on filterpy's
    arrays, and stay with filterpy's own steps."""
    rng = np.random.default_rng(seed)
    tracker = AzimuthTracker(TrackerConfig())
    azimuth, variance = rng.uniform(-np.pi, np.pi), rng.uniform(1e-4, 0.1)
    hypothesis = tracker._new_hypothesis(azimuth, variance)
    p0 = np.diag([variance, tracker._rate_variance])
    arrays = _filterpy_reference([azimuth, 0.0], p0, tracker._F, tracker._Q)
    reference = _filterpy_reference([azimuth, 0.0], p0, tracker._F, tracker._Q)
    for _ in range(200):
        hypothesis.predict(tracker._transition, tracker._process_noise)
        kalman_predict(arrays, tracker._transition, tracker._process_noise)
        reference.predict()
        if rng.random() < 0.7:
            z, r = hypothesis.azimuth + rng.normal(scale=0.1), rng.uniform(1e-5, 1e-1)
            weight = 1.0 if rng.random() < 0.5 else rng.uniform(0.0, 1.0)
            hypothesis.update(z, r, weight)
            kalman_update_first_state(arrays, z, r, weight)
            if weight == 1.0:
                reference.update(np.array([[z]]), R=np.array([[r]]))
            else:
                reference.x[:], reference.P[:] = arrays.x, arrays.P
        state = [hypothesis.azimuth, hypothesis.rate,
                 hypothesis.p00, hypothesis.p01, hypothesis.p10, hypothesis.p11]
        assert state == arrays.x.ravel().tolist() + arrays.P.ravel().tolist()
        assert np.allclose(arrays.x, reference.x, rtol=0, atol=1e-12)
        assert np.allclose(arrays.P, reference.P, rtol=0, atol=1e-12)


@pytest.mark.parametrize("weight", [0.0, 0.3, 0.9])
def test_weighted_update_is_the_data_association_mixture(weight):
    """With weight b, the update is the PDA mixture of 'the measurement is the source's'
    (the Kalman update, probability b) and 'it is clutter' (no update): its mean and
    covariance are those of the two-component mixture."""
    x0, p0 = [0.3, -0.1], np.array([[0.02, 0.004], [0.004, 0.05]])
    z, r = 0.45, 0.01
    updated = _filterpy_reference(x0, p0, np.eye(2), np.zeros((2, 2)))
    updated.update(np.array([[z]]), R=np.array([[r]]))
    prior = np.array(x0)[:, None]
    mean = weight * updated.x + (1 - weight) * prior
    spread = sum(w * (m - mean) @ (m - mean).T for w, m in ((weight, updated.x), (1 - weight, prior)))
    expected_P = weight * updated.P + (1 - weight) * p0 + spread
    fast = _filterpy_reference(x0, p0, np.eye(2), np.zeros((2, 2)))
    kalman_update_first_state(fast, z, r, weight)
    assert np.allclose(fast.x, mean, rtol=0, atol=1e-12)
    assert np.allclose(fast.P, expected_P, rtol=0, atol=1e-12)


@given(st.lists(st.lists(st.one_of(st.floats(0.0, 30.0), st.just(math.inf)), min_size=1,
                         max_size=4), min_size=1, max_size=5))
# one track or one measurement, with tied least costs (the solver decides those) and not
@example([[1.0, 1.0, 20.0]])
@example([[2.0], [2.0], [3.0]])
@example([[5.0, 3.0, math.inf]])
@settings(max_examples=300, deadline=None)
def test_gated_assignment_is_the_gated_linear_sum_assignment(rows):
    width = len(rows[0])
    cost = [(row * width)[:width] for row in rows]
    gate2 = 16.0
    matrix = np.array(cost)
    t, m = linear_sum_assignment(np.where(matrix < gate2, matrix, 1e6 * gate2))
    expected = [(int(a), int(b)) for a, b in zip(t, m) if matrix[a, b] < gate2]
    assert gated_assignment(cost, gate2) == expected


@given(st.floats(-50.0, 50.0))
def test_wrap_angle_float_is_wrap_angle(angle):
    assert bm.wrap_angle_float(angle) == float(bm.wrap_angle(angle))
    assert -np.pi <= bm.wrap_angle_float(angle) < np.pi


def test_small_and_large_itd_arrays_invert_alike():
    """Small arrays take the per-value path of lateral_from_itd, large ones the vectorised:
    the same values, bit for bit."""
    itd = np.random.default_rng(3).uniform(-8e-4, 8e-4, 3000)
    whole = bm.lateral_from_itd(itd)
    pieces = np.concatenate([bm.lateral_from_itd(itd[i:i + 3]) for i in range(0, itd.size, 3)])
    assert np.array_equal(whole, pieces)
    assert bm.lateral_from_itd(np.zeros((2, 0))).shape == (2, 0)
    assert bm.lateral_from_itd(0.0) == 0.0


def talker_lateral_rms(config: LocaliserConfig) -> tuple[float, LocalisationExpert]:
    """RMS lateral error (degrees) of a talker at 50° and 10 dB SNR against the diffuse
    noise, over 5.5 s after 0.5 s of the noise alone (so that the level gate knows the
    noise's level and the talker's pauses give no cues); and the expert."""
    expert = LocalisationExpert(config)
    frames = run([50], frames=300, snr_db=10.0, kind="talking", expert=expert,
                 active_of=lambda k: [k >= 25])
    errors = [abs(math.degrees(f.estimate.lateral[0]) - 50.0) for f in frames[25:]
              if f.estimate.lateral.size]
    return math.sqrt(np.mean(np.square(errors))), expert


def test_the_noise_weighting_discounts_the_bins_the_noise_heard_in_silences_dominates():
    # A talker's voiced frames outweigh the noise in few bins, which GCC-PHAT weights like
    # every other.
    plain, plain_expert = talker_lateral_rms(LocaliserConfig())
    weighted, expert = talker_lateral_rms(LocaliserConfig(noise_weighting=True))
    # the noise of the first 0.5 s was learned
    assert expert.cues._noise_cross is not None and plain_expert.cues._noise_cross is None
    assert weighted < 0.8 * plain


def test_phat_beta_keeps_a_coherent_source_at_one_and_weighs_a_talkers_strong_bins_more():
    # One source and no noise: the ears' signals are a delay and a filter of one another,
    # so every bin is coherent and PHAT-β's normalisation still gives a peak of 1, at the
    # ITD GCC-PHAT finds.
    def clean(beta):
        frames = run([40], frames=10, snr_db=120.0,
                     expert=LocalisationExpert(LocaliserConfig(phat_beta=beta)))
        return [(f.estimate.itd_s[0], f.estimate.strength[0]) for f in frames[3:]]

    for (itd_phat, peak_phat), (itd_beta, peak_beta) in zip(clean(1.0), clean(0.5)):
        assert peak_beta == pytest.approx(1.0, abs=0.02) and peak_phat == pytest.approx(1.0, abs=0.02)
        assert abs(itd_beta - itd_phat) < 2e-6

    # A talker against the diffuse noise: its voiced frames outweigh the noise in the few
    # bins below 1 kHz, which PHAT-β weighs more than GCC-PHAT's every-bin-alike.
    beta, _ = talker_lateral_rms(LocaliserConfig(phat_beta=0.5))
    plain, _ = talker_lateral_rms(LocaliserConfig())
    assert beta < 0.8 * plain
    with pytest.raises(ValueError, match="phat_beta must be a number in"):
        LocaliserConfig(phat_beta=1.5)
