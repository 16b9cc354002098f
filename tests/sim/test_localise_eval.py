"""The localisation-accuracy suite: a small trial, and the --quick command end to end."""

import argparse
import json

import numpy as np
import pytest

from sim import localise_eval
from sim.errors import InputError

KEYS = {"single_source_snr20_rms_deg", "single_source_snr0_rms_deg",
        "front_back_confusion_static", "front_back_confusion_with_turn",
        "three_sources_snr10_rms_deg", "ms_per_frame"}
#: The summary keys of the talker and head-mismatch rows.
NEW_KEYS = {"talker_snr20_static_rms_deg", "talker_snr20_turn_tracked_rms_deg",
            "talker_snr20_turn_found", "three_talkers_snr10_turn_tracked_rms_deg",
            "three_talkers_snr10_turn_found", "mismatch_radius_snr20_static_rms_deg",
            "mismatch_kuhn_snr20_static_rms_deg", "mismatch_radius_snr20_turn_tracked_rms_deg",
            "mismatch_kuhn_snr20_turn_tracked_rms_deg"}


def test_one_trial_is_scored():
    result = localise_eval.run_trial(localise_eval.Trial((np.deg2rad(140.0),), 20.0, 1, 0.8),
                                     np.random.default_rng(0))
    assert result["raw_errors"] and max(result["raw_errors"]) < 3.0
    assert result["confusions"] == 0 and result["scored"] == 1
    assert result["tracked_missed"] == 0
    # the turn settled the side of the source behind the head, rightly
    assert result["settled"] == 1 and result["settled_wrong"] == 0


def test_a_still_head_settles_no_side_and_reports_a_source_behind_on_the_wrong_one():
    result = localise_eval.run_trial(localise_eval.Trial((np.deg2rad(140.0),), 20.0, 0, 0.8),
                                     np.random.default_rng(0))
    assert result["scored"] == 1 and result["settled"] == 0 and result["settled_wrong"] == 0
    assert result["confusions"] == 1    # the unsettled track's candidate in front


def _given_tracks(monkeypatch, tracks_deg):
    """Replace the expert by one that reports the tracks given, settled, every frame."""
    from robot.localisation import FrameEstimate, LocalisationFrame, Track

    class Tracks:
        """An expert that reports the tracks given, settled, every frame."""

        @classmethod
        def with_options(cls, *args, **kwargs):
            return cls()

        def process(self, ears, yaw):
            tracks = tuple(Track(k + 1, np.deg2rad(a), 1e-4, 0.0, True, True, 1.0, 0.0)
                           for k, a in enumerate(tracks_deg))
            empty = np.zeros(0)
            return LocalisationFrame(tracks, FrameEstimate(empty, empty, empty, np.zeros(4),
                                                           np.nan, 60.0))

    monkeypatch.setattr(localise_eval, "LocalisationExpert", Tracks)


@pytest.mark.parametrize("sources_deg, tracks_deg, scored, confusions, false_tracks", [
    ([150.0], [], 0, 0, 0),                   # no track: missed, not scored
    ([150.0], [150.0], 1, 0, 0),
    ([150.0], [30.0], 1, 1, 0),               # its mirror image through the axis
    ([150.0, 60.0], [60.0], 1, 0, 0),         # the source behind is not scored on the other's
    ([150.0, 60.0], [150.0, 60.0], 2, 0, 0),
    ([150.0, 60.0], [100.0], 1, 1, 0),        # 20° from 60°'s image (120°), 50° from 150°'s
    ([150.0, 60.0], [-60.0], 0, 0, 1),        # far from both and their images
    # a track on the source, 7° off, and a ghost 2° from its image: the source is scored
    # on its own track, and the ghost is a false track (it was scored, as the nearer)
    ([150.0], [157.0, 28.0], 1, 0, 1),
    ([88.0], [90.0, 95.0], 0, 0, 0),          # on the axis: not scored, its image no false
])
def test_each_source_is_scored_on_its_own_track(monkeypatch, sources_deg, tracks_deg, scored,
                                                confusions, false_tracks):
    _given_tracks(monkeypatch, tracks_deg)
    trial = localise_eval.Trial(tuple(np.deg2rad(sources_deg)), 20.0, 0, 0.2)
    result = localise_eval.run_trial(trial, np.random.default_rng(0))
    assert (result["scored"], result["confusions"]) == (scored, confusions)
    assert result["settled"] == scored and result["settled_wrong"] == confusions
    assert result["false_tracks"] == false_tracks


def test_a_source_with_a_track_beside_it_is_found(monkeypatch):
    # sources at 0° and 40°, tracks at 39° and 100°: the pairing of least total distance
    # (39° → 0°, 100° → 40°: 99°) found neither; 39° → 40° finds one
    _given_tracks(monkeypatch, [39.0, 100.0])
    trial = localise_eval.Trial(tuple(np.deg2rad([0.0, 40.0])), 20.0, 0, 0.8)   # 0.5 s on
    result = localise_eval.run_trial(trial, np.random.default_rng(0))
    assert result["tracked_total"] > 0
    assert result["tracked_missed"] == result["tracked_total"] // 2
    np.testing.assert_allclose(result["tracked_errors"], 1.0, atol=1e-9)


def test_the_noise_alone_is_scored_for_its_false_tracks():
    # every track the diffuse noise alone gives is a false one; nothing else is scored
    result = localise_eval.run_trial(localise_eval.Trial((), 20.0, 0, 0.8),
                                     np.random.default_rng(0))
    assert result["scored"] == 0 and result["raw_errors"] == [] and result["tracked_total"] == 0
    assert result["false_tracks"] >= 1


def test_a_mismatched_synthesis_head_gives_a_larger_lateral_error():
    # the same trial (source 60° off the median plane, 20 dB, still head), synthesised
    # with the head the expert inverts and with two others; the expert keeps its own
    errors = {}
    for name, head in localise_eval.SYNTHESIS_HEADS.items():
        trial = localise_eval.Trial((np.deg2rad(60.0),), 20.0, 0, 0.8, **head)
        errors[name] = localise_eval._rms(localise_eval.run_trial(trial, np.random.default_rng(3))
                                          ["raw_errors"])
    assert errors["matched"] < 1.0
    # an 8 % larger head: an ITD 8 % larger, read as a source a few degrees farther out
    assert errors["radius +8%"] > errors["matched"] + 2.0
    # Kuhn's low-frequency ITD is up to 1.5 times Woodworth's
    assert errors["Kuhn ITD"] > errors["radius +8%"]


def test_a_talker_is_scored_raw_while_it_sounds_and_tracked_through_its_pauses():
    trial = localise_eval.Trial((np.deg2rad(40.0),), 20.0, 1, 2.0, kind="talking")
    result = localise_eval.run_trial(trial, np.random.default_rng(0))
    scored_frames = result["frames"] - 2
    # the talker's pauses and gaps: frames in which it does not sound are not scored raw
    assert 0 < result["raw_sounding"] < scored_frames
    assert 0 < len(result["raw_errors"]) <= result["raw_sounding"]
    # tracked: every frame from 0.5 s counts, and the track is kept through the pauses
    assert result["tracked_total"] == round((2.0 - localise_eval.TRACK_FROM_S) / 0.02) + 1
    assert result["tracked_missed"] == 0


def test_a_trial_scores_the_experts_options():
    from robot.localisation import LocaliserConfig

    trial = localise_eval.Trial((np.deg2rad(50.0),), 10.0, 0, 2.0, kind="talking")
    plain = localise_eval.run_trial(trial, np.random.default_rng(4))
    again = localise_eval.run_trial(trial, np.random.default_rng(4),
                                    localisation=LocaliserConfig())
    weighted = localise_eval.run_trial(trial, np.random.default_rng(4),
                                       localisation=LocaliserConfig(noise_weighting=True))
    assert again["raw_errors"] == plain["raw_errors"]       # the defaults, as without
    assert weighted["raw_errors"] != plain["raw_errors"]


def test_the_bootstrap_resamples_whole_runs():
    rng = np.random.default_rng
    # two runs of 100 errors each, one of 1° and one of 10°: a resample draws both runs
    # (RMS 7.1°), the first twice (1°) or the second twice (10°), a quarter of the time
    # each; resampling frames instead would give an interval close around 7.1°
    sums, counts = [100 * 1.0, 100 * 100.0], [100, 100]
    low, high = localise_eval.bootstrap_rms_interval(sums, counts, rng(0))
    assert (low, high) == (pytest.approx(1.0), pytest.approx(10.0))
    # several runs: it holds the point estimate, and one seed gives one interval
    errors = [rng(k).normal(0.0, 1.0 + k, 50) for k in range(8)]
    sums = [float(np.sum(e**2)) for e in errors]
    counts = [e.size for e in errors]
    point = localise_eval._rms(np.concatenate(errors))
    interval = localise_eval.bootstrap_rms_interval(sums, counts, rng(1))
    assert interval[0] < point < interval[1]
    assert interval == localise_eval.bootstrap_rms_interval(sums, counts, rng(1))
    assert interval != localise_eval.bootstrap_rms_interval(sums, counts, rng(2))
    # no errors at all (a source never found): no interval
    assert localise_eval.bootstrap_rms_interval([0.0, 0.0], [0, 0], rng(0)) is None
    with pytest.raises(ValueError, match="one value per run"):
        localise_eval.bootstrap_rms_interval([1.0, 2.0], [1], rng(0))


def test_the_grid_comes_first_and_is_the_sweep():
    grid, extra = localise_eval.conditions(quick=False)
    assert len(grid) == 3 * 4 * 2 and {c.kind for c in grid} == {"noise"}
    assert {c.synthesis for c in grid} == {"matched"}
    assert grid[0] == localise_eval.Condition(1, 0.0, False)
    talkers = [c for c in extra if c.kind == "talking"]
    assert {(c.sources, c.snr_db, c.turn) for c in talkers} == {
        (n, snr, turn) for n in (1, 3) for snr in (10.0, 20.0) for turn in (False, True)}
    heads = {(c.synthesis, c.snr_db) for c in extra if c.synthesis != "matched"}
    assert heads == {(h, snr) for h in ("radius +8%", "Kuhn ITD") for snr in (0.0, 20.0)}


def test_head_turn_profile():
    assert localise_eval.head_yaw_at(0.1, 1) == 0.0
    assert localise_eval.head_yaw_at(0.3, -1) == pytest.approx(-np.deg2rad(10.0))
    assert localise_eval.head_yaw_at(1.0, 1) == pytest.approx(np.deg2rad(20.0))


def _args(out, quick=True, seed=0, options=()):
    parser = argparse.ArgumentParser()
    sub = parser.add_subparsers(dest="command")
    localise_eval.register(sub)
    argv = ["localise-eval", "--out", str(out), "--seed", str(seed)] + (["--quick"] if quick else [])
    return parser.parse_args(argv + list(options))


@pytest.mark.slow
def test_quick_suite_writes_its_files_and_meets_the_goals(tmp_path, capsys):
    args = _args(tmp_path / "eval")
    assert args.func(args) == 0
    data = json.loads((tmp_path / "eval" / "localisation.json").read_text())
    assert KEYS | NEW_KEYS <= set(data) and data["table"]
    assert data["expert_options"] == {"localisation": [], "tracking": []}
    for key in NEW_KEYS:
        assert np.isfinite(data[key]), key
    assert (tmp_path / "eval" / "error_vs_azimuth.png").stat().st_size > 0
    assert (tmp_path / "eval" / "front_back_confusion.png").stat().st_size > 0
    assert data["single_source_snr20_rms_deg"] <= 2.0
    assert data["front_back_confusion_with_turn"] <= 0.01
    assert data["front_back_confusion_static"] >= 0.3
    assert data["track_survives_2s_silence"] is True
    assert set(data["noise_only_false_tracks_per_run"]) == {"snr0", "snr10", "snr20"}
    # a mismatched head does worse than the matched one (the same 20 dB, still head)
    assert data["mismatch_radius_snr20_static_rms_deg"] > 2 * data["single_source_snr20_rms_deg"]
    assert data["mismatch_kuhn_snr20_static_rms_deg"] > 2 * data["single_source_snr20_rms_deg"]
    kinds = {(row["kind"], row["synthesis"]): row["runs"] for row in data["table"]}
    assert kinds == {("noise", "matched"): 12, ("talking", "matched"): 4,
                     ("noise", "radius +8%"): 4, ("noise", "Kuhn ITD"): 4}
    assert data["mismatch_azimuths_deg"] == [-165, -75, 15, 105]
    assert set(data["mismatch_raw_rms_by_azimuth_deg"]) == {"radius +8%", "Kuhn ITD"}
    for row in data["table"]:
        low, high = row["front_back_confusion_ci95"]
        assert low <= row["front_back_confusion"] <= high and row["front_back_scored"] > 0
        assert row["false_tracks_per_run"] >= 0
        for key in ("raw_lateral_rms", "tracked_rms"):
            low, high = row[f"{key}_ci95"]
            assert low <= row[f"{key}_deg"] <= high, (row, key)
        assert 0.0 < row["raw_peak_fraction"] <= 1.0
        # no side is settled with a still head; a wrongly settled side is a confusion
        if row["head"] == "static":
            assert row["front_back_settled"] == 0.0 and row["front_back_settled_wrong"] is None
        elif row["front_back_settled_wrong"] is not None:
            wrong = row["front_back_settled"] * row["front_back_settled_wrong"]
            assert wrong <= row["front_back_confusion"] + 1e-12
    printed = capsys.readouterr().out
    assert "front/back" in printed and "false/run" in printed and "radius +8%" in printed
    table = printed.split("\n\n")[0]
    assert max(len(line) for line in table.splitlines()) <= 120


def test_bad_seed_is_an_input_error(tmp_path):
    with pytest.raises(InputError, match="--seed"):
        localise_eval.main(_args(tmp_path / "x", seed=-1))


@pytest.mark.parametrize("options, message", [
    (["--localisation", "phat_beta=2"], "--localisation: phat_beta must be a number in"),
    (["--localisation", "fs=8000"], "--localisation fs: set by the command itself"),
    (["--tracking", "gate=wide"], "--tracking gate: 'wide' is not a number"),
    (["--tracking", "phat_beta=0.5"], "--tracking phat_beta: unknown option"),
])
def test_a_bad_expert_option_is_an_input_error_before_any_work(tmp_path, options, message):
    with pytest.raises(InputError, match=message):
        localise_eval.main(_args(tmp_path / "x", options=options))
    assert not (tmp_path / "x").exists()


def test_the_suite_gives_every_trial_the_experts_options():
    from robot.localisation import LocaliserConfig, TrackerConfig

    def row(experts):
        seeds = iter(np.random.SeedSequence(0).spawn(2))
        return localise_eval._run_row(localise_eval.Condition(1, 10.0, True, "talking"),
                                      np.array([40.0, -120.0]), 1.0, seeds, lambda: None,
                                      experts)[0]

    plain = row({})
    assert row({"localisation": None, "tracking": None}) == plain
    beta = row({"localisation": LocaliserConfig(phat_beta=0.5)})
    assert beta["raw_lateral_rms_deg"] != plain["raw_lateral_rms_deg"]
    # the tracking options reach the silence test too: a track kept through at most 1 s
    # of silence does not survive the test's 2 s
    assert localise_eval.silence_survival()
    assert not localise_eval.silence_survival(tracking=TrackerConfig(max_silence_s=1.0))
