"""Sound sources: seeded, continuous across frames, calibrated levels, class character."""

import numpy as np
import pytest

from sim.sources import SOURCE_CLASSES, make_source

FS = 16000.0


def _level_db(x):
    return 20.0 * np.log10(np.sqrt(np.mean(x * x)) / 20e-6)


@pytest.mark.parametrize("kind", sorted(SOURCE_CLASSES))
def test_same_seed_same_signal_whatever_the_frame_cuts(kind):
    a = make_source(kind, FS, 60.0, np.random.default_rng(7))
    b = make_source(kind, FS, 60.0, np.random.default_rng(7))
    x = np.concatenate([a.next_frame(320) for _ in range(100)])
    y = np.concatenate([b.next_frame(n) for n in (1, 999, 7, 32000 - 1007)])
    assert np.array_equal(x, y)
    assert np.all(np.isfinite(x))
    c = make_source(kind, FS, 60.0, np.random.default_rng(8))
    assert not np.array_equal(x, c.next_frame(32000))


@pytest.mark.parametrize("kind", sorted(SOURCE_CLASSES))
def test_long_term_level_matches_the_requested_level(kind):
    source = make_source(kind, FS, 72.0, np.random.default_rng(3))
    x = source.next_frame(int(20 * FS))
    assert abs(_level_db(x) - 72.0) < 1.5


@pytest.mark.parametrize("kind", sorted(SOURCE_CLASSES))
def test_every_class_sounds_at_the_lowest_sampling_rate(kind):
    # 8 kHz, the lowest rate the sources accept (a band edge at 4 kHz would be Nyquist's).
    # Within 3 dB: a yelling voice's level over 20 s strays by about 1 dB (sd) from voice
    # to voice (the next test checks the mean).
    source = make_source(kind, 8000.0, 72.0, np.random.default_rng(3))
    x = source.next_frame(20 * 8000)
    assert np.all(np.isfinite(x)) and abs(_level_db(x) - 72.0) < 3.0


@pytest.mark.parametrize("fs", [8000.0, FS])
def test_yelling_voices_sound_at_the_requested_level_on_average(fs):
    # A few long, loud syllables carry much of a yelling voice's energy, so one voice's
    # level over 30 s spreads by about 1 dB; the mean of 16 voices is off by the
    # calibration's error (and about 0.25 dB of spread). Each voice soft-clipping at a
    # drive set by its own first syllable had put the mean 1.1 dB low at 16 kHz.
    levels = [_level_db(make_source("yelling", fs, 72.0, np.random.default_rng(seed))
                        .next_frame(int(30 * fs))) for seed in range(16)]
    assert abs(np.mean(levels) - 72.0) < 0.6


def test_level_scales_pressure_by_20_db_per_decade():
    quiet = make_source("talking", FS, 50.0, np.random.default_rng(1)).next_frame(16000)
    loud = make_source("talking", FS, 70.0, np.random.default_rng(1)).next_frame(16000)
    np.testing.assert_allclose(loud, 10.0 * quiet, rtol=1e-12, atol=0.0)


def test_talking_has_pauses_and_syllable_rate_modulation():
    x = make_source("talking", FS, 60.0, np.random.default_rng(2)).next_frame(int(10 * FS))
    frames = x[: x.size // 320 * 320].reshape(-1, 320)
    level = 10 * np.log10(np.mean(frames**2, axis=1) + 1e-20)
    assert np.mean(level < level.max() - 30) > 0.05  # pauses
    envelope = np.sqrt(np.mean(frames**2, axis=1))
    spectrum = np.abs(np.fft.rfft(envelope - envelope.mean()))
    freqs = np.fft.rfftfreq(envelope.size, 0.02)
    assert 1.5 < freqs[np.argmax(spectrum[1:]) + 1] < 8.0  # syllable-rate modulation


def _centroid(x):
    p = np.abs(np.fft.rfft(x)) ** 2
    f = np.fft.rfftfreq(x.size, 1 / FS)
    return np.sum(f * p) / np.sum(p)


def _f0(x):
    """Median f0 of the loud frames, by autocorrelation (60-500 Hz), Hz."""
    frames = x[: x.size // 640 * 640].reshape(-1, 640)
    loud = frames[np.mean(frames**2, axis=1) > 0.3 * np.max(np.mean(frames**2, axis=1))]
    f0 = []
    for frame in loud:
        ac = np.correlate(frame, frame, "full")[639:]
        lo, hi = int(FS / 500), int(FS / 60)
        f0.append(FS / (lo + np.argmax(ac[lo:hi])))
    return np.median(f0)


def test_yelling_is_higher_and_harsher_than_talking():
    talk = make_source("talking", FS, 60.0, np.random.default_rng(4)).next_frame(int(8 * FS))
    yell = make_source("yelling", FS, 60.0, np.random.default_rng(4)).next_frame(int(8 * FS))
    assert _f0(yell) > 1.5 * _f0(talk)
    assert _centroid(yell) > 1.3 * _centroid(talk)


def test_crackling_is_impulsive_and_noise_is_not():
    crack = make_source("crackling", FS, 60.0, np.random.default_rng(5)).next_frame(int(5 * FS))
    noise = make_source("noise", FS, 60.0, np.random.default_rng(5)).next_frame(int(5 * FS))

    def kurtosis(x):
        x = x - x.mean()
        return np.mean(x**4) / np.mean(x**2) ** 2

    assert kurtosis(crack) > 10.0
    assert abs(kurtosis(noise) - 3.0) < 0.2


def test_footsteps_come_at_a_walking_cadence():
    x = make_source("footsteps", FS, 60.0, np.random.default_rng(6)).next_frame(int(10 * FS))
    frames = x[: x.size // 160 * 160].reshape(-1, 160)
    envelope = np.sqrt(np.mean(frames**2, axis=1))
    spectrum = np.abs(np.fft.rfft(envelope - envelope.mean()))
    freqs = np.fft.rfftfreq(envelope.size, 0.01)
    assert 1.5 < freqs[np.argmax(spectrum[1:]) + 1] < 2.2


@pytest.mark.parametrize("kwargs, field", [
    ({"fs": 4000.0}, "fs"), ({"fs": float("nan")}, "fs"), ({"fs": "16k"}, "fs"),
    ({"level_db_spl": float("nan")}, "level_db_spl"), ({"level_db_spl": 500.0}, "level_db_spl"),
    ({"kind": "whistling"}, "kind"), ({"rng": 3}, "rng"),
])
def test_bad_input_is_named(kwargs, field):
    args = {"kind": "talking", "fs": FS, "level_db_spl": 60.0, "rng": np.random.default_rng(0)}
    args.update(kwargs)
    with pytest.raises(ValueError, match=field):
        make_source(args["kind"], args["fs"], args["level_db_spl"], args["rng"])


def test_bad_frame_length_is_named():
    source = make_source("noise", FS, 60.0, np.random.default_rng(0))
    with pytest.raises(ValueError, match="n_samples"):
        source.next_frame(0)


@pytest.mark.parametrize("n", [1, 1000, 1001, 4099, 50_000])
def test_the_calibration_sums_in_parts_to_the_bit_of_one_sum(monkeypatch, n):
    # a long calibration is summed as drawn, in parts, to the bit what numpy's pairwise
    # summation gives on the whole signal (a 300 s one at 16 kHz would take 100 MB)
    from sim import sources

    monkeypatch.setattr(sources, "_CALIBRATION_CHUNK", 1000)
    stream = np.random.default_rng(n).standard_normal(n)
    position = [0]

    def draw(k):
        start = position[0]
        position[0] += k
        return stream[start:start + k]

    assert sources._sum_of_squares(draw, n) == np.add.reduce(stream * stream)
    assert position[0] == n          # every sample drawn once, in order
