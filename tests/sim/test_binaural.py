"""Binaural synthesis: ITD against Woodworth, ILD, 1/r, continuity, bad input, WAV, SOFA."""

import sys

import numpy as np
import pytest
from scipy.io import wavfile

from robot import binaural_model as bm
from robot import fft
from sim.binaural import (BinauralConfig, BinauralRenderer, SofaHead, source_geometry,
                          write_wav, yaw_head_pose)
from sim.outputs import OutputDir
from sim.sources import make_source

FS = 16000.0
N = 320


def render(azimuth_deg, distance=2.0, frames=60, config=None, yaw=0.0, seed=1, head=None):
    config = config or BinauralConfig()
    renderer = BinauralRenderer(1, config, np.random.default_rng(0), head=head)
    source = make_source("noise", config.fs, 70.0, np.random.default_rng(seed))
    mics, rotation = yaw_head_pose(yaw)
    a = np.deg2rad(azimuth_deg)
    position = np.array([[distance * np.cos(a), distance * np.sin(a), 0.0]])
    n = config.frame_samples
    return np.concatenate([renderer.render_frame(source.next_frame(n)[None], position, mics, rotation)
                           for _ in range(frames)], axis=1)[:, 4 * n:]


def measured_itd(ears, fs=FS, up=64):
    """ITD t_right - t_left by cross-correlation, FFT-upsampled and parabola-refined, s."""
    left, right = ears
    n = 1 << 16
    cross = np.fft.rfft(right, n) * np.conj(np.fft.rfft(left, n))
    cc = np.fft.irfft(cross, n * up)
    half = 40 * up
    c = np.concatenate([cc[-half:], cc[:half]])
    k = int(np.argmax(c))
    y0, y1, y2 = c[k - 1], c[k], c[k + 1]
    delta = 0.5 * (y0 - y2) / (y0 - 2 * y1 + y2)
    return (k - half + delta) / up / fs


@pytest.mark.parametrize("azimuth_deg", [-90, -60, -30, -10, 0, 15, 45, 75, 90, 120, 160, 180])
def test_synthesised_itd_matches_woodworth_within_10_us(azimuth_deg):
    lateral = np.arcsin(np.sin(np.deg2rad(azimuth_deg)))
    expected = bm.woodworth_itd(lateral)
    assert abs(measured_itd(render(azimuth_deg)) - expected) < 10e-6


def test_kuhn_itd_option_gives_the_larger_low_frequency_itd():
    ears = render(90, config=BinauralConfig(itd_model="kuhn"))
    assert abs(measured_itd(ears) - 3 * bm.HEAD_RADIUS_M / bm.SPEED_OF_SOUND_M_S) < 10e-6


def test_woodworth_worked_numbers():
    assert bm.woodworth_itd(np.pi / 2) == pytest.approx(0.0875 / 343 * (np.pi / 2 + 1), rel=1e-12)
    assert bm.max_itd() == pytest.approx(656.0e-6, abs=0.5e-6)
    assert bm.max_itd("kuhn") == pytest.approx(765.3e-6, abs=0.5e-6)


def _ild(ears):
    return 10 * np.log10(np.mean(ears[0] ** 2) / np.mean(ears[1] ** 2))


def test_ild_is_zero_ahead_and_8_to_20_db_at_the_side():
    assert abs(_ild(render(0))) < 0.05
    assert 8.0 <= _ild(render(90)) <= 20.0
    assert -20.0 <= _ild(render(-90)) <= -8.0
    assert abs(_ild(render(180))) < 0.05


def test_band_ild_follows_the_brown_duda_model():
    """The FIR head shadow against the analytic |H| of Brown & Duda, per band."""
    ears = render(60, frames=120)
    freqs = np.fft.rfftfreq(ears.shape[1], 1 / FS)
    power = np.abs(np.fft.rfft(ears, axis=1)) ** 2
    lateral = np.deg2rad(60.0)
    # below fs/4 the Lagrange fractional delay is flat within 0.2 dB; above, it droops by up
    # to 2 dB depending on the fraction (see sim.binaural), hence the wider tolerance there
    for lo, hi, tolerance in ((500, 1000, 0.5), (1000, 2000, 0.5), (2000, 4000, 0.5), (4000, 6000, 1.5)):
        band = (freqs >= lo) & (freqs < hi)
        measured = 10 * np.log10(power[0, band].sum() / power[1, band].sum())
        inc_l, inc_r = bm.ear_incidence(lateral)
        gl = bm.head_shadow_gain(freqs[band], bm.head_shadow_alpha(inc_l))
        gr = bm.head_shadow_gain(freqs[band], bm.head_shadow_alpha(inc_r))
        expected = 10 * np.log10(np.sum(gl**2) / np.sum(gr**2))
        assert abs(measured - expected) < tolerance, (lo, hi, measured, expected)


def test_head_shadow_worked_numbers():
    assert bm.head_shadow_alpha(0.0) == pytest.approx(2.0)
    assert bm.head_shadow_alpha(np.deg2rad(150.0)) == pytest.approx(bm.ALPHA_MIN)
    # corner at omega = 2c/a: |H|^2 = (1 + alpha^2) / 2 there
    corner_hz = 2 * 343.0 / 0.0875 / (2 * np.pi)
    assert bm.head_shadow_gain([corner_hz], 2.0)[0] == pytest.approx(np.sqrt(2.5))
    assert bm.head_shadow_gain([0.0], 0.3)[0] == pytest.approx(1.0)
    h = bm.head_shadow_response([1e7], 0.3)[0]
    assert abs(h) == pytest.approx(0.3, rel=1e-4)


def _low_band_rms(ears, cutoff_hz=4000.0):
    spectrum = np.fft.rfft(ears, axis=1)
    freqs = np.fft.rfftfreq(ears.shape[1], 1 / FS)
    return np.sqrt(np.sum(np.abs(spectrum[:, freqs < cutoff_hz]) ** 2))


def test_levels_follow_one_over_r():
    """Below fs/4, where the fractional-delay interpolation is flat."""
    rms = [_low_band_rms(render(30, distance=d)) for d in (1.0, 2.0, 4.0)]
    assert rms[0] / rms[1] == pytest.approx(2.0, rel=0.03)
    assert rms[1] / rms[2] == pytest.approx(2.0, rel=0.03)


def test_propagation_delay_is_r_over_c_plus_the_constant_latency():
    config = BinauralConfig(head_shadow=False)
    renderer = BinauralRenderer(1, config, np.random.default_rng(0))
    mics, rotation = yaw_head_pose(0.0)
    impulse = np.zeros((1, N))
    impulse[0, 10] = 1.0
    out = [renderer.render_frame(impulse, [[3.43, 0.0, 0.0]], mics, rotation)]
    out += [renderer.render_frame(np.zeros((1, N)), [[3.43, 0.0, 0.0]], mics, rotation) for _ in range(4)]
    out = np.concatenate(out, axis=1)
    arrival = (np.argmax(out[0]) - 10) / FS
    assert arrival == pytest.approx(0.01 + renderer.latency_s, abs=0.5 / FS)
    assert out[0].max() == pytest.approx(1 / 3.43, rel=0.01)


def _roughness_at_boundaries(ears, n):
    second = np.abs(np.diff(ears, 2, axis=1))
    boundary = np.arange(n - 1, ears.shape[1] - 2, n)
    inside = np.setdiff1d(np.arange(second.shape[1]), np.concatenate([boundary - 1, boundary]))
    return second[:, boundary].max(), np.percentile(second[:, inside], 99.9)


def test_no_click_at_frame_boundaries_while_the_head_turns_and_the_source_moves():
    config = BinauralConfig()
    renderer = BinauralRenderer(1, config, np.random.default_rng(0))
    t = np.arange(60 * N) / FS
    tone = 0.1 * np.sin(2 * np.pi * 700.0 * t)
    frames = []
    for k in range(60):
        yaw = np.deg2rad(100.0) * k * 0.02  # 100 degrees/s
        mics, rotation = yaw_head_pose(yaw)
        a = np.deg2rad(40.0 - 50.0 * k * 0.02)  # source moving at 50 degrees/s
        position = [[1.5 * np.cos(a), 1.5 * np.sin(a), 0.2]]
        frames.append(renderer.render_frame(tone[None, k * N:(k + 1) * N], position, mics, rotation))
    ears = np.concatenate(frames, axis=1)[:, 4 * N:]
    at_boundary, inside = _roughness_at_boundaries(ears, N)
    assert at_boundary <= 1.05 * inside


def test_same_seed_gives_identical_output_with_noise():
    a = render(30, config=BinauralConfig(snr_db=10.0), frames=10)
    b = render(30, config=BinauralConfig(snr_db=10.0), frames=10)
    assert np.array_equal(a, b)


def test_a_still_scene_reuses_its_cues_and_renders_what_a_new_computation_would():
    # still, then one source walking, then the head turning, then still again
    config = BinauralConfig(snr_db=20.0)
    kept, fresh = (BinauralRenderer(2, config, np.random.default_rng(0)) for _ in range(2))
    sources = [make_source("noise", FS, 70.0, np.random.default_rng(s)) for s in (1, 2)]
    for k in range(40):
        signals = np.stack([s.next_frame(N) for s in sources])
        walk = 0.05 * min(max(k - 10, 0), 10)
        mics, rotation = yaw_head_pose(np.deg2rad(3.0) * min(max(k - 20, 0), 10))
        positions = [[2.0, 0.5 + walk, 0.0], [0.0, -1.5, 0.3]]
        fresh._previous_where = None  # computes the cues every frame
        a = kept.render_frame(signals, positions, mics, rotation)
        b = fresh.render_frame(signals, positions, mics, rotation)
        assert np.array_equal(a, b), k


@pytest.mark.parametrize("snr_db", [20.0, None])
def test_silent_sources_left_out_of_the_fft_change_no_bit_of_the_ears(snr_db):
    # a source gated off (its signal not zero), one absent (zero), and a noise with a
    # pause, while the head turns and the noise walks: the ears are those of the full
    # sums over every source, bit for bit
    config = BinauralConfig(snr_db=snr_db)
    skips, full = (BinauralRenderer(3, config, np.random.default_rng(0)) for _ in range(2))
    full._heard = lambda channels: np.ones(3, dtype=bool)  # every row in the FFT
    sources = [make_source("noise", FS, 70.0, np.random.default_rng(s)) for s in (1, 2)]
    for k in range(40):
        signals = np.stack([s.next_frame(N) for s in sources] + [np.zeros(N)])
        if 10 <= k < 20:
            signals[0] = 0.0  # a pause: for some frames nothing but the noise is heard
        mics, rotation = yaw_head_pose(np.deg2rad(2.0) * min(max(k - 5, 0), 20))
        positions = [[2.0, 0.5 + 0.02 * k, 0.1], [0.0, 1.5, 0.0], [-2.0, -1.0, 0.0]]
        active = [True, False, False]
        a = skips.render_frame(signals, positions, mics, rotation, active=active)
        b = full.render_frame(signals, positions, mics, rotation, active=active)
        assert a.tobytes() == b.tobytes(), k


def test_diffuse_noise_level_and_coherence():
    config = BinauralConfig(snr_db=20.0, snr_reference_db_spl=60.0)
    renderer = BinauralRenderer(0, config, np.random.default_rng(3))
    mics, rotation = yaw_head_pose(0.0)
    noise = np.concatenate([renderer.render_frame(np.zeros((0, N)), np.zeros((0, 3)), mics, rotation)
                            for _ in range(100)], axis=1)[:, N:]
    level = 20 * np.log10(np.sqrt(np.mean(noise**2, axis=1)) / 20e-6)
    np.testing.assert_allclose(level, 40.0, atol=0.3)
    from scipy.signal import coherence
    f, c = coherence(noise[0], noise[1], fs=FS, nperseg=512)
    assert c[(f > 50) & (f < 200)].mean() > 0.8  # coherent at low frequencies
    assert c[f > 3000].mean() < 0.1  # incoherent at high frequencies


def test_source_geometry_uses_the_microphones_and_the_head_rotation():
    mics, rotation = yaw_head_pose(np.pi / 2)  # facing +y: a source at +y is ahead
    g = source_geometry([[0.0, 2.0, 0.0], [-2.0, 0.0, 0.0]], mics, rotation)
    np.testing.assert_allclose(g.distance, [2.0, 2.0])
    np.testing.assert_allclose(g.lateral, [0.0, np.pi / 2], atol=1e-12)
    np.testing.assert_allclose(g.direction_head, [[1, 0, 0], [0, 1, 0]], atol=1e-12)


@pytest.mark.parametrize("kwargs, field", [
    ({"fs": 4000.0}, "fs"), ({"snr_db": "ten"}, "snr_db"), ({"snr_db": float("nan")}, "snr_db"),
    ({"frame_s": 0.0}, "frame_s"), ({"itd_model": "cone"}, "itd_model"), ({"shadow_taps": 32}, "shadow_taps"),
])
def test_bad_configuration_is_named(kwargs, field):
    with pytest.raises(ValueError, match=field):
        BinauralConfig(**kwargs)


def test_bad_frames_are_named():
    renderer = BinauralRenderer(1, BinauralConfig(), np.random.default_rng(0))
    mics, rotation = yaw_head_pose(0.0)
    ok = np.zeros((1, N))
    with pytest.raises(ValueError, match="NaN or infinite samples"):
        renderer.render_frame(np.full((1, N), np.nan), [[1.0, 0, 0]], mics, rotation)
    with pytest.raises(ValueError, match="NaN or infinite samples"):
        renderer.render_frame(np.full((1, N), np.inf), [[1.0, 0, 0]], mics, rotation)
    with pytest.raises(ValueError, match=r"source_positions_world\[0\] is inside the head"):
        renderer.render_frame(ok, [[0.05, 0, 0]], mics, rotation)
    with pytest.raises(ValueError, match="source_positions_world"):
        renderer.render_frame(ok, [[np.nan, 0, 0]], mics, rotation)
    with pytest.raises(ValueError, match="mic_positions_world"):
        renderer.render_frame(ok, [[1.0, 0, 0]], mics[:1], rotation)
    with pytest.raises(ValueError, match="source_signals"):
        renderer.render_frame(np.zeros((2, N)), [[1.0, 0, 0]], mics, rotation)
    with pytest.raises(ValueError, match="rng"):
        BinauralRenderer(1, BinauralConfig(snr_db=10.0), None)


def test_wav_export_is_atomic_and_keeps_left_as_channel_one(tmp_path):
    ears = render(90, frames=10)
    with OutputDir(tmp_path / "run") as out:
        write_wav(out.path("ears.wav"), ears, FS)
        assert not (tmp_path / "run" / "ears.wav").exists()  # staged until the block ends
    rate, data = wavfile.read(tmp_path / "run" / "ears.wav")
    assert rate == 16000 and data.shape == (ears.shape[1], 2)
    np.testing.assert_allclose(data.T, ears, rtol=1e-6, atol=1e-9)
    assert np.mean(data[:, 0] ** 2) > np.mean(data[:, 1] ** 2)  # source on the left
    with pytest.raises(ValueError, match="NaN"):
        write_wav(tmp_path / "bad.wav", np.full((2, 10), np.nan), FS)


def test_missing_sofar_names_the_extra(monkeypatch, tmp_path):
    monkeypatch.setitem(sys.modules, "sofar", None)
    with pytest.raises(ImportError, match=r"dwmod\[sofa\]"):
        SofaHead(tmp_path / "none.sofa", BinauralConfig())


def test_sofa_hrirs_render_the_measured_delays(tmp_path):
    import sofar  # the test extra installs it
    azimuths = np.arange(0, 360, 5.0)
    delays = np.round(10 * np.sin(np.deg2rad(azimuths))).astype(int)  # right-ear lag, samples
    ir = np.zeros((azimuths.size, 2, 64))
    for m, d in enumerate(delays):
        ir[m, 0, 20 - max(d, 0) // 2 + max(d, 0)] = 0.0
        ir[m, 0, 20] = 1.0
        ir[m, 1, 20 + d] = 0.5
    sofa = sofar.Sofa("SimpleFreeFieldHRIR")
    sofa.Data_IR = ir
    sofa.Data_SamplingRate = FS
    sofa.SourcePosition = np.stack([azimuths, np.zeros_like(azimuths), np.ones_like(azimuths)], axis=1)
    path = tmp_path / "tiny.sofa"
    sofar.write_sofa(str(path), sofa)
    head = SofaHead(path, BinauralConfig())
    for azimuth_deg, lag in ((30.0, 5), (-90.0, -10), (0.0, 0)):
        ears = render(azimuth_deg, head=head, frames=30)
        assert measured_itd(ears) == pytest.approx(lag / FS, abs=2e-6)
        assert _ild(ears) == pytest.approx(20 * np.log10(2.0), abs=0.1)
    with pytest.raises(ValueError, match="sampling rate"):
        SofaHead(path, BinauralConfig(fs=32000.0))


def test_noise_drawn_row_by_row_is_one_draw_of_both_rows():
    # the renderer draws its two white noises straight into their rows of the block, one
    # row after the other: the numbers of one (2, n) draw, in the same order (numpy's)
    rows = np.empty((2, N))
    drawn = np.random.default_rng(3)
    for row in rows:
        drawn.standard_normal(out=row)
    assert rows.tobytes() == np.random.default_rng(3).standard_normal((2, N)).tobytes()
    # and the renderer's stream gives one (2, n) draw a frame to its noise, nothing else,
    # with or without a source: the same seed, the same noise, whatever the scene
    for n_sources in (0, 1):
        rng = np.random.default_rng(3)
        renderer = BinauralRenderer(n_sources, BinauralConfig(snr_db=20.0), rng)
        mics, rotation = yaw_head_pose(0.0)
        signals, positions = np.ones((n_sources, N)), np.tile([[2.0, 0.0, 0.0]], (n_sources, 1))
        ears = [renderer.render_frame(signals, positions, mics, rotation) for _ in range(3)]
        reference = np.random.default_rng(3)
        for _ in range(3):
            reference.standard_normal((2, N))
        assert rng.bit_generator.state == reference.bit_generator.state
        assert np.all(np.std(ears[-1], axis=1) > 0) and not np.allclose(*ears[-1])


@pytest.mark.parametrize("rows, samples, n_fft", [(2, 320, 512), (6, 384, 512), (10, 384, 512),
                                                  (3, 700, 1024)])
def test_scipy_fft_of_a_frame_is_numpys(rows, samples, n_fft):
    # The renderer and the cue estimator transform their frames by scipy's pocketfft
    # (robot.fft), which keeps its plans, where numpy's computes them anew: the same
    # transform, zero-padded to n_fft along the last axis. (With numpy 2.4 and scipy 1.17
    # both run the same pocketfft and the numbers are the same to the bit, which the project
    # checked on the loop's whole output; other versions may differ in the last bits, so
    # that is not asserted here.)
    rng = np.random.default_rng(rows)
    for scale in (1e-6, 1.0, 1e3):
        block = scale * rng.standard_normal((rows, samples))
        block[0] = 0.0  # a row of zeros, as a silent source's
        spectrum = np.fft.rfft(block, n_fft, axis=-1)
        ours = fft.rfft(block, n_fft)
        assert ours.shape == spectrum.shape and not ours[0].any()
        np.testing.assert_allclose(ours, spectrum, rtol=0, atol=1e-12 * np.abs(spectrum).max())
        ears = spectrum[:2] * spectrum[-1]
        back = fft.irfft(ears[None], n_fft)
        expected = np.fft.irfft(ears[None], n_fft, axis=-1)
        assert back.shape == expected.shape
        np.testing.assert_allclose(back, expected, rtol=0, atol=1e-12 * np.abs(expected).max())


def _low_tone_ild_db(fs, shadow_taps=None):
    """ILD of a 100 Hz tone from 90° (left), 2 m away, over 45 frames."""
    config = BinauralConfig(fs=fs, shadow_taps=shadow_taps)
    renderer = BinauralRenderer(1, config)
    mics, rotation = yaw_head_pose(0.0)
    n = config.frame_samples
    tone = np.sin(2 * np.pi * 100.0 * np.arange(50 * n) / fs)[None]
    ears = np.concatenate([renderer.render_frame(tone[:, k * n:(k + 1) * n], [[0.0, 2.0, 0.0]],
                                                 mics, rotation) for k in range(50)], axis=1)
    rms = np.sqrt(np.mean(ears[:, 5 * n:] ** 2, axis=1))
    return 20 * np.log10(rms[0] / rms[1])


def test_the_head_shadow_at_low_frequencies_does_not_worsen_with_the_rate():
    """The shadow filter spans the same time at any rate above 16 kHz (a filter as short in
    time smears its shelf down to 0 Hz: 33 taps at 48 kHz gave this tone a 4.1 dB ILD);
    129 taps follow the model's 0.1 dB within 0.2."""
    model = bm.ild_db(np.pi / 2, [100.0])[0]
    at_16k = _low_tone_ild_db(16000.0)
    assert abs(at_16k - model) < 1.0                     # the default's 33 taps
    for fs in (32000.0, 48000.0):
        assert abs(_low_tone_ild_db(fs) - at_16k) < 0.1
    assert abs(_low_tone_ild_db(16000.0, shadow_taps=129) - model) < 0.2


@pytest.mark.parametrize("fs", [16000.0, 48000.0])
def test_the_diffuse_noise_keeps_its_low_frequency_coherence_at_any_rate(fs):
    renderer = BinauralRenderer(0, BinauralConfig(fs=fs, snr_db=0.0), np.random.default_rng(1))
    h1, h_gamma, h_rest = renderer._noise_spectra(8192)[:, 3]       # about 6-18 Hz
    coherence = abs(h_gamma * np.conj(h1)) / np.sqrt(abs(h1) ** 2 * (abs(h_gamma) ** 2
                                                                    + abs(h_rest) ** 2))
    assert coherence > 0.95                                # the field's: 1.00
