"""Sound sources by audio class: seeded generators, continuous across frames.

Each source emits the sound pressure it would make at 1 m, in pascals, frame after frame:
``next_frame(n_samples)`` continues exactly where the previous call stopped (filter states
and event schedules are carried over), so frames can be of any length and the signal has
no seams. Every random draw comes from the ``np.random.Generator`` passed in.

The level ``level_db_spl`` is the long-term equivalent level (Leq) at 1 m, pauses included,
``p_rms = 20 uPa * 10**(L / 20)``. Each class is calibrated once per sampling rate by
measuring the mean power of 30 s of its own unit signal (drawn from a fixed private seed,
so the calibration does not consume the caller's stream).

Classes (the registry :data:`SOURCE_CLASSES` maps the audio labels to them):

- ``talking`` — speech-like: voiced syllables (glottal pulse train at a gliding f0 through
  three formant resonators), a raised-sine envelope at syllable rate (about 4 Hz), short
  fricative onsets, gaps between syllables and pauses between phrases.
- ``yelling`` — the same at a higher pitch, raised first formant, longer and denser
  syllables, and a harsher spectrum (soft clipping and high-frequency emphasis).
- ``crackling`` — sparse random impulses and bursts of impulses, each a short decaying
  crack, over low-level coloured (brown-ish) noise.
- ``footsteps`` — heel and toe strikes at a walking cadence: low thuds and scuff noise.
- ``noise`` — stationary broadband (white Gaussian) noise.

References
----------
.. [1] D. H. Klatt, "Software for a cascade/parallel formant synthesizer," *J. Acoust. Soc.
   Am.* 67(3), 971-995, 1980 (cascade formant resonators, digital resonator coefficients).
.. [2] G. Peterson and H. Barney, "Control methods used in a study of the vowels," *J.
   Acoust. Soc. Am.* 24(2), 175-184, 1952 (formant frequencies of vowels).
"""

from __future__ import annotations

import abc
import functools
import math
from typing import ClassVar

import numpy as np
from scipy import signal as sps

#: Reference sound pressure for dB SPL, pascals.
P_REF_PA = 20e-6
#: Lowest sampling rate the sources and the binaural synthesis accept, Hz.
MIN_SAMPLING_RATE_HZ = 8000.0
#: Length of the signal the yelling voice's clipping drive is measured on, seconds.
_CALIBRATION_S = 30.0
#: Private seed of the calibration signals (kept apart from every caller's stream).
_CALIBRATION_SEED = 20150401

#: Vowel formants F1, F2, F3 of an adult male speaker, Hz (Peterson & Barney 1952).
_VOWEL_FORMANTS_HZ = np.array([
    [730.0, 1090.0, 2440.0],   # /a/
    [530.0, 1840.0, 2480.0],   # /e/
    [270.0, 2290.0, 3010.0],   # /i/
    [570.0, 840.0, 2410.0],    # /o/
    [300.0, 870.0, 2240.0],    # /u/
    [660.0, 1720.0, 2410.0],   # /ae/
])
#: Formant bandwidths B1, B2, B3, Hz (Klatt 1980's defaults for a male voice).
_FORMANT_BANDWIDTHS_HZ = np.array([60.0, 90.0, 150.0])


def db_spl_to_pa(level_db_spl: float) -> float:
    """RMS sound pressure of a level, pascals: ``p = 20 uPa * 10**(L / 20)``."""
    # p_rms = p_ref 10^(L/20)
    return P_REF_PA * 10.0 ** (level_db_spl / 20.0)


def check_sampling_rate(fs, field: str = "fs") -> float:
    """Validate a sampling rate in Hz (a finite number of at least 8 kHz); return it."""
    if isinstance(fs, bool) or not isinstance(fs, (int, float, np.integer, np.floating)):
        raise ValueError(f"{field} must be a number of hertz, got {fs!r}")
    fs = float(fs)
    if not np.isfinite(fs) or fs < MIN_SAMPLING_RATE_HZ:
        raise ValueError(f"{field} must be at least {MIN_SAMPLING_RATE_HZ:.0f} Hz, got {fs!r}")
    return fs


def _check_level(level_db_spl, field: str = "level_db_spl") -> float:
    if isinstance(level_db_spl, bool) or not isinstance(
            level_db_spl, (int, float, np.integer, np.floating)):
        raise ValueError(f"{field} must be a number of dB SPL, got {level_db_spl!r}")
    level = float(level_db_spl)
    if not np.isfinite(level) or not -20.0 <= level <= 160.0:
        raise ValueError(f"{field} must be between -20 and 160 dB SPL, got {level_db_spl!r}")
    return level


def _resonator_sos(frequency_hz: np.ndarray, bandwidth_hz: np.ndarray, fs: float) -> np.ndarray:
    """Second-order sections of two-pole resonators with unit gain at DC (Klatt 1980).

    ``frequency_hz``, ``bandwidth_hz``: shape ``(k,)``; returns shape ``(k, 6)``.
    """
    r = np.exp(-np.pi * bandwidth_hz / fs)  # pole radius r = exp(-pi B / fs)
    a1 = -2.0 * r * np.cos(2.0 * np.pi * frequency_hz / fs)  # a1 = -2 r cos(2 pi F / fs)
    a2 = r * r  # a2 = r^2
    b0 = 1.0 + a1 + a2  # unit DC gain: b0 = 1 + a1 + a2
    zeros = np.zeros_like(r)
    return np.stack([b0, zeros, zeros, np.ones_like(r), a1, a2], axis=-1)


class SoundSource(abc.ABC):
    """A sound source of one audio class: pressure at 1 m, pascals, frame after frame.

    Parameters
    ----------
    fs : float
        Sampling rate, Hz, at least 8 kHz.
    level_db_spl : float
        Long-term equivalent level at 1 m, dB SPL (re 20 uPa).
    rng : np.random.Generator
        The stream every random draw of this source comes from.

    Notes
    -----
    Subclasses generate their unit signal in *segments* (a syllable, a pause, one step),
    with filter states carried from segment to segment; :meth:`next_frame` serves frames of
    any length from those segments, so the signal does not depend on how it is cut.
    """

    kind: ClassVar[str] = ""
    #: A typical level of the class at 1 m, dB SPL (for scenario writers).
    typical_level_db_spl: ClassVar[float] = 60.0
    #: Length of the signal the level is calibrated on, seconds: long enough that the
    #: class's long-term RMS is known within a few tenths of a dB.
    calibration_s: ClassVar[float] = 30.0

    def __init__(self, fs: float, level_db_spl: float, rng: np.random.Generator):
        if not isinstance(rng, np.random.Generator):
            raise ValueError(f"rng must be a numpy.random.Generator, got {type(rng).__name__}")
        self.fs = check_sampling_rate(fs)
        self.level_db_spl = _check_level(level_db_spl)
        self.rng = rng
        self._buffer = np.zeros(0)
        self._setup()
        self._gain = db_spl_to_pa(self.level_db_spl) / _unit_rms(type(self), self.fs)

    def _setup(self) -> None:
        """Initialise the class's state (filter states, schedules)."""

    @abc.abstractmethod
    def _segment(self) -> np.ndarray:
        """The next segment of the unit-level signal, shape ``(m,)``, ``m >= 1``."""

    def _unit(self, n_samples: int) -> np.ndarray:
        parts = [self._buffer]
        have = self._buffer.size
        while have < n_samples:
            segment = self._segment()
            parts.append(segment)
            have += segment.size
        joined = np.concatenate(parts) if len(parts) > 1 else self._buffer
        self._buffer = joined[n_samples:]
        return joined[:n_samples]

    def next_frame(self, n_samples: int) -> np.ndarray:
        """The next ``n_samples`` of sound pressure at 1 m.

        Parameters
        ----------
        n_samples : int
            Number of samples, at least 1.

        Returns
        -------
        np.ndarray
            Pressure, pascals, shape ``(n_samples,)``, float64.
        """
        if isinstance(n_samples, bool) or not isinstance(n_samples, (int, np.integer)) \
                or n_samples < 1:
            raise ValueError(f"n_samples must be a positive integer, got {n_samples!r}")
        return self._gain * self._unit(int(n_samples))


class BroadbandNoise(SoundSource):
    """Stationary white Gaussian noise (flat spectrum up to ``fs / 2``)."""

    kind = "noise"
    typical_level_db_spl = 70.0

    def _segment(self) -> np.ndarray:
        return self.rng.standard_normal(int(0.1 * self.fs))


class Talking(SoundSource):
    """Speech-like sound: voiced syllables through formants, syllable-rate modulation, pauses.

    A phrase is 3 to 8 syllables separated by 20-70 ms gaps; phrases are separated by
    pauses of 0.15-0.6 s. Each syllable (120-300 ms) has one vowel, a raised-sine envelope,
    an f0 that glides by up to +-15 % around the speaker's f0 with a declination over the
    phrase, and, one time in two, a 30-60 ms fricative onset (high-passed noise).

    References
    ----------
    Klatt (1980) for the cascade formant synthesis; Peterson & Barney (1952) for formants.
    """

    kind = "talking"
    typical_level_db_spl = 60.0
    #: Mean fundamental frequency of the voice, Hz.
    f0_hz: ClassVar[float] = 120.0
    #: Scale of the first formant (a raised jaw in loud voices).
    f1_scale: ClassVar[float] = 1.0
    #: Syllable duration range, seconds.
    syllable_s: ClassVar[tuple[float, float]] = (0.12, 0.30)
    #: Syllables per phrase, inclusive range.
    phrase_syllables: ClassVar[tuple[int, int]] = (3, 8)
    #: Pause between phrases, seconds.
    pause_s: ClassVar[tuple[float, float]] = (0.15, 0.6)

    def _setup(self) -> None:
        self._syllables_left = 0
        self._phase = 0.0
        # one cascade: the glottal section, then the three formant resonators
        self._voice_zi = np.zeros((4, 2))
        self._fricative_zi = np.zeros((1, 2))
        # glottal source spectrum: two real poles, about -12 dB/octave above 100 Hz
        pole = np.exp(-2.0 * np.pi * 100.0 / self.fs)
        self._glottal_sos = np.array([[(1 - pole) ** 2, 0.0, 0.0, 1.0, -2 * pole, pole * pole]])
        self._fricative_sos = sps.butter(2, 2500.0 / (self.fs / 2), "highpass", output="sos")
        self._voiced_scale = 1.0

    def _pause(self, duration_s: float) -> np.ndarray:
        return np.zeros(max(1, int(duration_s * self.fs)))

    def _color(self, voiced: np.ndarray) -> np.ndarray:
        """The class's final spectral shaping of a voiced segment (identity for talking)."""
        return voiced

    def _segment(self) -> np.ndarray:
        rng = self.rng
        if self._syllables_left == 0:
            lo, hi = self.phrase_syllables
            self._syllables_left = int(rng.integers(lo, hi + 1))
            self._phrase_length = self._syllables_left
            return self._pause(rng.uniform(*self.pause_s))
        position = 1.0 - self._syllables_left / self._phrase_length  # 0 .. 1 over the phrase
        self._syllables_left -= 1
        n = max(2, int(rng.uniform(*self.syllable_s) * self.fs))
        # f0 glide around the speaker's f0, with a declination of 10 % over the phrase
        f0_start = self.f0_hz * rng.uniform(0.85, 1.15) * (1.0 - 0.1 * position)
        f0_end = f0_start * rng.uniform(0.9, 1.1)
        f0 = np.linspace(f0_start, f0_end, n)
        phase = self._phase + np.cumsum(f0) / self.fs  # cycles
        pulses = np.diff(np.floor(np.concatenate([[self._phase], phase]))) > 0
        self._phase = float(phase[-1] % 1.0)
        excitation = pulses.astype(float) * np.sqrt(self.fs / f0)
        excitation += 0.05 * rng.standard_normal(n)  # aspiration noise
        formants = _VOWEL_FORMANTS_HZ[rng.integers(len(_VOWEL_FORMANTS_HZ))] * rng.uniform(
            0.95, 1.05, 3)
        formants[0] *= self.f1_scale
        formants = np.minimum(formants, 0.45 * self.fs)
        sos = _resonator_sos(formants, _FORMANT_BANDWIDTHS_HZ, self.fs)
        # glottal spectrum, then the formants: sosfilt runs the sections in turn on each
        # sample, as two calls would, without a second call's overhead
        voiced, self._voice_zi = sps.sosfilt(np.concatenate([self._glottal_sos, sos]),
                                             excitation, zi=self._voice_zi)
        # syllable-rate amplitude modulation: raised sine over the syllable
        envelope = np.sin(np.pi * (np.arange(n) + 0.5) / n)
        out = self._color(voiced) * envelope
        if rng.random() < 0.5:
            m = min(n, int(rng.uniform(0.03, 0.06) * self.fs))
            hiss, self._fricative_zi = sps.sosfilt(self._fricative_sos, rng.standard_normal(m),
                                                   zi=self._fricative_zi)
            out[:m] += 0.3 * hiss * np.hanning(m)
        gap = self._pause(rng.uniform(0.02, 0.07))
        return np.concatenate([out, gap])


class Yelling(Talking):
    """A yelling voice: higher pitch, raised F1, longer syllables, harsher spectrum.

    The voiced signal is soft-clipped (``tanh``), which adds harmonics, and given a
    first-difference high-frequency emphasis (+6 dB/octave above about 100 Hz).
    """

    kind = "yelling"
    typical_level_db_spl = 82.0
    f0_hz = 300.0
    f1_scale = 1.3
    syllable_s = (0.2, 0.5)
    phrase_syllables = (2, 5)
    pause_s = (0.1, 0.35)
    # A few long, loud syllables carry much of a yelling voice's energy: its level over
    # 30 s spreads by 1 dB from voice to voice (talking: 0.2 dB), over 300 s by about 0.3.
    calibration_s = 300.0

    def _setup(self) -> None:
        super()._setup()
        self._emphasis_zi = np.zeros(1)
        # One drive for every yelling voice at a rate, so that the calibration's voice is
        # driven as every other: a scale taken from each voice's own first syllable put
        # the voices' long-term levels 1.1 dB below the requested one on average.
        self._clip_scale = _yelling_clip_scale(self.fs)

    def _color(self, voiced: np.ndarray) -> np.ndarray:
        harsh = np.tanh(4.0 * self._clip_scale * voiced)
        # y[n] = x[n] - 0.95 x[n-1]: high-frequency emphasis
        emphasised, self._emphasis_zi = sps.lfilter([1.0, -0.95], [1.0], harsh,
                                                    zi=self._emphasis_zi)
        return emphasised


class _YellingVoiceProbe(Yelling):
    """A yelling voice without its colouring, noting each syllable's voiced spread."""

    def _setup(self) -> None:
        Talking._setup(self)
        self.syllable_std: list[float] = []

    def _color(self, voiced: np.ndarray) -> np.ndarray:
        self.syllable_std.append(float(np.std(voiced)))
        return voiced


def _calibration_probe(cls: type[SoundSource], fs: float) -> SoundSource:
    """A source of class ``cls`` at ``fs`` on the calibration's private stream, before any
    gain (its unit signal is what a calibration measures)."""
    probe = cls.__new__(cls)
    probe.fs = fs
    probe.rng = np.random.default_rng(_CALIBRATION_SEED)
    probe._buffer = np.zeros(0)
    probe._setup()
    return probe


@functools.lru_cache(maxsize=None)
def _yelling_clip_scale(fs: float) -> float:
    """The soft clipping's input scale of the yelling voice at ``fs``: the inverse of the
    median standard deviation of its voiced syllables before clipping, over the
    calibration's 30 s (so ``tanh`` is driven at 4 times a typical syllable's spread)."""
    probe = _calibration_probe(_YellingVoiceProbe, fs)
    probe._unit(int(_CALIBRATION_S * fs))
    return 1.0 / max(float(np.median(probe.syllable_std)), 1e-12)


class Crackling(SoundSource):
    """Fire-like crackling: sparse impulses and bursts over coloured noise.

    Single cracks arrive as a Poisson process (25 per second) with heavy-tailed (Pareto, shape 3.5)
    amplitudes; bursts of 5-20 cracks within 40-150 ms arrive at 1.5 per second. Each crack
    is a short (0.5-1 ms) decaying high-passed click. Underneath, brown-ish noise (white
    noise through a one-pole low-pass at 200 Hz), which carries more of the power than the
    cracks: +2.8 dB re them at 16 kHz (+2.4 at 8 kHz, +3.0 at 48 kHz, measured over
    100 s), so that most of the fire's calibrated level lies below a few hundred hertz,
    and the cracks stand out above it.
    """

    kind = "crackling"
    typical_level_db_spl = 65.0
    segment_s: ClassVar[float] = 0.25

    def _setup(self) -> None:
        self._crack_zi = np.zeros(1)
        self._noise_zi = np.zeros(1)
        self._decay = np.exp(-1.0 / (0.0007 * self.fs))  # crack decay time 0.7 ms
        self._noise_pole = np.exp(-2.0 * np.pi * 200.0 / self.fs)

    def _segment(self) -> np.ndarray:
        rng = self.rng
        n = int(self.segment_s * self.fs)
        impulses = np.zeros(n)
        count = rng.poisson(25.0 * self.segment_s)
        where = rng.integers(0, n, count)
        np.add.at(impulses, where, (rng.pareto(3.5, count) + 1.0) * rng.choice([-1.0, 1.0], count))
        for _ in range(rng.poisson(1.5 * self.segment_s)):
            start = int(rng.integers(0, n))
            length = int(rng.uniform(0.04, 0.15) * self.fs)
            k = int(rng.integers(5, 21))
            at = np.minimum(start + rng.integers(0, length, k), n - 1)
            np.add.at(impulses, at, 0.7 * (rng.pareto(3.5, k) + 1.0) * rng.choice([-1.0, 1.0], k))
        # crack: y[n] = x[n] - x[n-1] + d y[n-1] (differentiated exponential decay)
        cracks, self._crack_zi = sps.lfilter([1.0, -1.0], [1.0, -self._decay], impulses,
                                             zi=self._crack_zi)
        # brown-ish noise: y[n] = (1-p) x[n] + p y[n-1]
        bed, self._noise_zi = sps.lfilter([1.0 - self._noise_pole], [1.0, -self._noise_pole],
                                          rng.standard_normal(n), zi=self._noise_zi)
        return cracks + 0.5 * bed


class Footsteps(SoundSource):
    """Footsteps at a walking cadence: a heel thud, then a toe strike, with scuff noise.

    Steps are 0.5-0.6 s apart (about 1.8 steps per second). A heel strike excites a
    low resonator (100-160 Hz, decay about 25 ms) and a burst of band-passed (0.5-4 kHz)
    scuff noise with a 40 ms decay; the toe strikes 60-100 ms later at 40-60 % of the
    heel's amplitude.
    """

    kind = "footsteps"
    typical_level_db_spl = 55.0

    def _setup(self) -> None:
        self._thud_zi = np.zeros((1, 2))
        self._scuff_zi = np.zeros((2, 2))
        # the band's top below the Nyquist frequency at the lowest rates (3.6 kHz at 8 kHz)
        top = min(4000.0, 0.45 * self.fs)
        self._scuff_sos = sps.butter(2, [500.0 / (self.fs / 2), top / (self.fs / 2)],
                                     "bandpass", output="sos")

    def _segment(self) -> np.ndarray:
        rng = self.rng
        n = int(rng.uniform(0.5, 0.6) * self.fs)
        heel = int(rng.integers(0, max(1, n // 10)))
        toe = min(n - 1, heel + int(rng.uniform(0.06, 0.1) * self.fs))
        strength = rng.uniform(0.7, 1.3)
        toe_strength = strength * rng.uniform(0.4, 0.6)
        impulses = np.zeros(n)
        impulses[heel] += strength
        impulses[toe] += toe_strength
        frequency = rng.uniform(100.0, 160.0)
        bandwidth = 1.0 / (np.pi * 0.025)  # decay time 25 ms: B = 1 / (pi T)
        sos = _resonator_sos(np.array([frequency]), np.array([bandwidth]), self.fs)
        sos[:, 0] *= 30.0
        thud, self._thud_zi = sps.sosfilt(sos, impulses, zi=self._thud_zi)
        t = np.arange(n) / self.fs
        envelope = np.zeros(n)
        for at, amplitude in ((heel, strength), (toe, toe_strength)):
            after = t >= t[at]
            envelope[after] += amplitude * np.exp(-(t[after] - t[at]) / 0.04)
        scuff, self._scuff_zi = sps.sosfilt(self._scuff_sos, rng.standard_normal(n) * envelope,
                                            zi=self._scuff_zi)
        return thud + 0.5 * scuff


#: Audio label -> source class.
SOURCE_CLASSES: dict[str, type[SoundSource]] = {
    "talking": Talking,
    "yelling": Yelling,
    "crackling": Crackling,
    "footsteps": Footsteps,
    "noise": BroadbandNoise,
}


def make_source(kind: str, fs: float, level_db_spl: float,
                rng: np.random.Generator) -> SoundSource:
    """A new source of audio class ``kind``.

    Parameters
    ----------
    kind : str
        One of :data:`SOURCE_CLASSES` (``"talking"``, ``"yelling"``, ``"crackling"``,
        ``"footsteps"``, ``"noise"``).
    fs : float
        Sampling rate, Hz, at least 8 kHz.
    level_db_spl : float
        Long-term equivalent level at 1 m, dB SPL.
    rng : np.random.Generator
        The source's own random stream.

    Returns
    -------
    SoundSource
    """
    try:
        cls = SOURCE_CLASSES[kind]
    except (KeyError, TypeError):
        raise ValueError(f"kind must be one of {sorted(SOURCE_CLASSES)}, got {kind!r}") from None
    return cls(fs, level_db_spl, rng)


@functools.lru_cache(maxsize=None)
def _unit_rms(cls: type[SoundSource], fs: float) -> float:
    """Long-term RMS of a class's unit signal at ``fs``, measured on
    ``cls.calibration_s`` of it."""
    if cls is BroadbandNoise:
        return 1.0  # unit-variance white noise
    probe = _calibration_probe(cls, fs)
    return math.sqrt(_sum_of_squares(probe._unit, int(cls.calibration_s * fs))
                     / int(cls.calibration_s * fs))


#: Samples a calibration holds at once (8 MB of float64).
_CALIBRATION_CHUNK = 1 << 20


def _sum_of_squares(draw, n: int) -> float:
    """The sum of the squares of the next ``n`` samples ``draw(k)`` gives, to the bit what
    ``np.add.reduce(x * x)`` gives on all of them at once, without holding them all (a 300 s
    calibration at 16 kHz would take 100 MB): numpy's pairwise summation splits a sum of
    more than 128 terms at half its length rounded down to a multiple of 8, so the two
    halves are summed here the same way, the first drawn first."""
    if n <= _CALIBRATION_CHUNK:
        x = draw(n)
        return float(np.add.reduce(x * x))
    half = n // 2
    half -= half % 8
    first = _sum_of_squares(draw, half)
    return first + _sum_of_squares(draw, n - half)
