"""The localisation expert: where the sound sources are, from the two ear signals.

Each 20 ms frame, :class:`LocalisationExpert` takes the ear signals and the head's yaw and

1. estimates the interaural time difference of up to ``max_sources`` sources by GCC-PHAT
   over +-1 ms lags (a fine grid of lags evaluated directly from the whitened cross-spectrum,
   then parabolic interpolation between grid points, several peaks for simultaneous
   sources), and the interaural level difference per frequency band;
2. maps both to a lateral angle by inverting the spherical-head model used for synthesis
   (:mod:`robot.binaural_model`: Woodworth ITD, Brown & Duda head shadow);
3. turns each lateral angle into the two world azimuths it allows, in front of and behind
   the interaural axis (``yaw + lateral`` and ``yaw + pi - lateral``), and tracks them with
   Kalman filters (state: world azimuth and its rate; innovations wrapped to +-pi;
   filterpy's predict and update written out in closed form for the 2 x 2 case, on plain
   floats, cross-checked against filterpy's own in the tests), with gating, global-nearest-neighbour
   assignment, track birth, confirmation and death, and a variance per track.

Front and back are told apart by the head's own rotation: each unresolved track keeps one
Kalman filter per hypothesis; when the head turns, the true source stays put in world
coordinates while its mirror image moves at twice the head's angular velocity, so the
filter of the wrong hypothesis accumulates large innovations. Each scores a measurement
against clutter as well (a stray peak of the noise or of another source cannot settle the
side alone) and moves by the probability that the measurement is its source's. Once the
log-likelihood ratio of the two exceeds a threshold, the side is settled: the track reports
the winner. The other side is kept as a hypothesis that the settled side is the mirror
image (the source at the measurement's other candidate, standing still), and a later turn
that says otherwise reopens it: with its deficit capped at the threshold, the other side
takes over when it leads by the threshold in turn. A side settled on one sound need not
hold for the next one at the same lateral angle (a source starting behind where a ghost
of the noise had been settled in front), and the head turning toward such a track is
what reverses it. With a still head both hypotheses explain the data equally and an
unresolved track reports the one in front (and its mirror image, ``Track.mirror_world``).
While the head turns, cues are located on the frame's own correlation, not on the average
over frames, which lags.

Sources need not be at the ears' height. Two ears measure the lateral angle, and for a
source at elevation e, ``sin(lateral) = cos(e) sin(azimuth - yaw)``: heard in the ears'
plane, a talker's mouth above the ears or a fire on the floor is placed nearer the median
plane than it is, by up to e near the interaural axis, and by an amount that changes as
the head turns, which looks like motion and leads the track off the source in mid-turn.
Each track therefore fits ``cos(e)`` to its measurements, which a yaw turn makes
observable (for a still source ``sin(lateral)`` is a sinusoid of the yaw whose amplitude
is ``cos(e)``), and places its lateral angles on that cone.

Tracks are kept through silences of up to ``max_silence_s`` (5 s by default): the rate
relaxes to zero and the variance grows, but the track and its id remain.

This module takes signals and poses as arguments and imports nothing from :mod:`sim`.

References
----------
.. [1] C. H. Knapp and G. C. Carter, "The generalized correlation method for estimation of
   time delay," *IEEE Trans. Acoust., Speech, Signal Process.* 24(4), 320-327, 1976.
.. [2] R. S. Woodworth, *Experimental Psychology*. New York: Holt, 1938.
.. [3] C. P. Brown and R. O. Duda, "A structural model for binaural sound synthesis,"
   *IEEE Trans. Speech Audio Process.* 6(5), 476-488, 1998.
.. [4] Y. Bar-Shalom, X. R. Li and T. Kirubarajan, *Estimation with Applications to
   Tracking and Navigation*. Wiley, 2001 (gating, GNN assignment, track management).
.. [5] F. L. Wightman and D. J. Kistler, "Resolution of front-back ambiguity in spatial
   hearing by listener and source movement," *J. Acoust. Soc. Am.* 105(5), 2841-2853, 1999.
"""

from __future__ import annotations

import bisect
import functools
import math
from dataclasses import dataclass, field, replace
from operator import attrgetter

import numpy as np
from filterpy.common import Q_discrete_white_noise
from filterpy.kalman import KalmanFilter
from scipy.optimize import linear_sum_assignment

from robot import binaural_model as bm
from robot import fft
from robot.checks import is_integer as _is_integer
from robot.checks import is_number as _is_number

#: Reference sound pressure for dB SPL, pascals.
_P_REF_PA = 20e-6
#: Lateral angle beyond which an ILD of the other side contradicts the ITD, radians.
_CONTRADICTION_RAD = float(np.deg2rad(30.0))
#: :attr:`LocaliserConfig.band_hz` and :attr:`LocaliserConfig.ild_band_edges_hz` by
#: default, Hz, at 16 kHz and above; fitted to a lower sampling rate (see their docs).
DEFAULT_BAND_HZ = (100.0, 5000.0)
DEFAULT_ILD_BAND_EDGES_HZ = (1000.0, 1600.0, 2500.0, 4000.0, 6300.0)
_DEFAULT_BAND_FS_HZ = 16000.0


#: Fewest samples per ear in a frame the cue estimator takes.
MIN_FRAME_SAMPLES = 32


def _check_range(name: str, value, low: float, high: float) -> None:
    if not _is_number(value) or not low <= value <= high:
        raise ValueError(f"{name} must be a number in [{low}, {high}], got {value!r}")


def _check_integer(name: str, value, low: int, high: int) -> None:
    if not _is_integer(value) or not low <= value <= high:
        raise ValueError(f"{name} must be an integer in [{low}, {high}], got {value!r}")


@dataclass(frozen=True)
class LocaliserConfig:
    """Configuration of the per-frame cue estimation.

    Attributes
    ----------
    fs : float
        Sampling rate, Hz, at least 8000.
    head_radius_m, speed_of_sound_m_s : float
        The spherical-head model inverted (must match the synthesis or the real head).
    itd_model : str
        ``"woodworth"`` or ``"kuhn"``.
    max_lag_s : float
        GCC-PHAT lags searched, +-seconds, in [0.5 ms, 2 ms], and beyond the head model's
        largest ITD by two lag steps (a peak is an interior maximum of the grid).
    lag_points : int
        Lag grid points over ``[-max_lag_s, max_lag_s]``, odd, in [33, 1025]; parabolic
        interpolation refines between them.
    band_hz : tuple[float, float] or None
        Frequency band of the GCC-PHAT, Hz, at least ``2 / frame_s`` wide (two FFT bins);
        the upper edge is tapered over its top 20 %.
        ``None`` (default): the default band for ``fs``, :attr:`effective_band_hz`:
        (100, 5000), ending at 5/16 of ``fs`` below 16 kHz (2.5 kHz at 8 kHz): the
        synthesis's fractional delays droop and err above ``fs/4`` (:mod:`sim.binaural`):
        with the band to the Nyquist frequency a broadband source at 8 kHz is placed 2-3°
        nearer the median plane, with this one 0.3-0.5°. (Being ``None``, the default
        follows ``fs`` when a config is replaced with another rate.)
    max_sources : int
        Most GCC-PHAT peaks (sources) per frame, in [1, 8].
    min_peak : float
        Smallest GCC-PHAT peak accepted (1 = one fully coherent source), in (0, 1).
    relative_peak : float
        A secondary peak must reach this fraction of the highest, in (0, 1].
    ild_band_edges_hz : tuple[float, ...] or None
        Edges of the ILD bands, Hz, increasing. ``None`` (default): the default edges for
        ``fs``, :attr:`effective_ild_band_edges_hz`: 1, 1.6, 2.5, 4 and 6.3 kHz, those
        above ``fs/2`` giving way to ``fs/2`` for a sampling rate below 12.6 kHz.
    min_level_db_spl : float
        Frames quieter than this (mean of both ears) give no estimate: silence.
    noise_floor_s : float
        Window of the noise-floor estimate (the minimum frame level over it), seconds.
    noise_margin_db : float
        A frame within this much of the noise floor is silence, once the window has seen
        more than twice this much of level range (i.e. once a silence has been heard).
    frame_s : float
        Frame length, seconds: the noise-floor window is counted in it, and a frame given
        to :meth:`LocalisationExpert.process` has ``fs frame_s`` samples per ear, at least
        32.
    smoothing : float
        Recursive averaging of the GCC-PHAT function over frames, ``r <- s r + (1 - s)
        r_now``, in [0, 1): steadier peaks for simultaneous sources. The average lags the
        head while it turns, and a cue that lags a turn looks like a source behind the
        head (its lateral angle changes as a mirror image's would): see ``turn_locate``.
    turn_locate : float
        When the head turned by more than this since the last frame, radians, each peak
        found in the averaged correlation is located on the frame's own correlation, at
        its highest point within ``locate_window_s`` of the averaged peak, and paired with
        the frame's yaw. Otherwise the averaged peak is kept and paired with the yaw
        averaged as the correlation is (:attr:`FrameEstimate.head_yaw`).
    locate_window_s : float
        Half-width of that search, seconds of ITD (at full head speed a source's ITD
        moves about 60 µs per 20 ms frame).
    noise_weighting : bool
        Weight each bin of the whitened cross-spectrum by ``max(0, 1 - N_k / |X_L X_R*|)``,
        where ``N_k`` is ``|X_L X_R*|`` of the frames the level gate calls silence (a
        leaky mean over ``noise_memory_s``), so that the bins the diffuse noise dominates
        do not move the peak; it applies once a silence has been heard. GCC-PHAT weights
        every bin alike, and a talker's voiced frames outweigh the noise mostly below
        1 kHz (``sim/localise_eval.py`` gives the trace). Default False.
    noise_memory_s : float
        Time constant of that mean, seconds of silent frames.
    fresh_after_silence : bool
        After a silence during which the head turned (by more than ``turn_locate``), start
        the averaged correlation anew instead of averaging the frame with the one from
        before the silence, whose peaks lie where the sources were relative to the head
        then. Default False: the average carries over. (A source at 40°, silent for 1 s
        while the head turns 60°: the first frame after the pause reports the source where
        it was before the turn as its strongest peak, 0.49 against 0.37 at the source, and
        the track dips to 34°; with the option it has the one peak, and the track stays
        within 1° and settles 3 frames sooner. In ``dwmod localise-eval`` and in the
        closed loop's fire turn the option changes no figure by more than a reshuffle of
        the runs gives: ``docs/cosim-variants.md``.)
    phat_beta : float
        Exponent of the whitening, in [0, 1]: each bin of the cross-spectrum is divided
        by ``|X_L X_R*|^β`` (PHAT-β), the correlation normalised so that one fully
        coherent source still peaks at 1. 1 (default) is GCC-PHAT, every bin weighted
        alike; below 1 the bins where the ears' signals are strong weigh more, as a
        talker's voiced bins below 1 kHz are against the diffuse noise
        (``sim/localise_eval.py`` gives what 0.5 does to a talker's cues and tracks).
    """

    fs: float = 16000.0
    head_radius_m: float = bm.HEAD_RADIUS_M
    speed_of_sound_m_s: float = bm.SPEED_OF_SOUND_M_S
    itd_model: str = "woodworth"
    max_lag_s: float = 1e-3
    lag_points: int = 129
    band_hz: tuple[float, float] | None = None
    max_sources: int = 3
    min_peak: float = 0.12
    relative_peak: float = 0.25
    ild_band_edges_hz: tuple[float, ...] | None = None
    min_level_db_spl: float = 0.0
    noise_floor_s: float = 5.0
    noise_margin_db: float = 3.0
    frame_s: float = 0.02
    smoothing: float = 0.5
    turn_locate: float = float(np.deg2rad(1.0))
    locate_window_s: float = 1.25e-4
    noise_weighting: bool = False
    noise_memory_s: float = 0.2
    fresh_after_silence: bool = False
    phat_beta: float = 1.0

    def __post_init__(self):
        if not _is_number(self.fs) or not math.isfinite(self.fs) or self.fs < 8000.0:
            raise ValueError(f"fs must be at least 8000 Hz, got {self.fs!r}")
        # bands given as lists or arrays held as tuples: the frozen config is a cache key
        for name in ("band_hz", "ild_band_edges_hz"):
            value = getattr(self, name)
            if isinstance(value, (list, np.ndarray)):
                object.__setattr__(self, name, tuple(float(v) for v in np.ravel(value)))
        _check_range("head_radius_m", self.head_radius_m, 0.03, 0.3)
        _check_range("speed_of_sound_m_s", self.speed_of_sound_m_s, 200.0, 2000.0)
        if self.itd_model not in bm.ITD_MODELS:
            raise ValueError(f"itd_model must be one of {bm.ITD_MODELS}, got {self.itd_model!r}")
        _check_range("max_lag_s", self.max_lag_s, 0.5e-3, 2e-3)
        if (not _is_integer(self.lag_points) or not 33 <= self.lag_points <= 1025
                or self.lag_points % 2 == 0):
            raise ValueError(f"lag_points must be an odd integer in [33, 1025], got {self.lag_points!r}")
        # a peak is an interior maximum of the lag grid: the largest ITD of the head model
        # needs a lag step or two inside it, or sources on the interaural axis give none
        step = 2.0 * self.max_lag_s / (self.lag_points - 1)
        widest = bm.max_itd(self.itd_model, self.head_radius_m, self.speed_of_sound_m_s)
        if self.max_lag_s < widest + 2.0 * step:
            raise ValueError(
                f"max_lag_s must exceed the head model's largest ITD ({1e3 * widest:.3f} ms "
                f"for head_radius_m = {self.head_radius_m:g}, {self.itd_model}) by two lag "
                f"steps ({1e3 * step:.4f} ms each), got {1e3 * self.max_lag_s:g} ms: "
                "sources near the interaural axis would give no peak")
        band = self.effective_band_hz
        if not (isinstance(band, tuple) and len(band) == 2):
            raise ValueError(f"band_hz must be (low, high) in Hz, got {self.band_hz!r}")
        low, high = band
        if not (_is_number(low) and _is_number(high) and 0.0 <= low < high <= self.fs / 2):
            raise ValueError(f"band_hz must be (low, high) with 0 <= low < high <= fs/2, "
                             f"got {self.band_hz!r}")
        _check_integer("max_sources", self.max_sources, 1, 8)
        if not _is_number(self.min_peak) or not 0.0 < self.min_peak < 1.0:
            raise ValueError(f"min_peak must be in (0, 1), got {self.min_peak!r}")
        if not _is_number(self.relative_peak) or not 0.0 < self.relative_peak <= 1.0:
            raise ValueError(f"relative_peak must be in (0, 1], got {self.relative_peak!r}")
        try:
            edges = np.asarray(self.effective_ild_band_edges_hz, dtype=float)
        except (TypeError, ValueError):
            edges = np.zeros(0)
        if edges.ndim != 1 or edges.size < 2 or np.any(np.diff(edges) <= 0) or edges[0] <= 0 \
                or edges[-1] > self.fs / 2:
            raise ValueError("ild_band_edges_hz must be at least two increasing frequencies in "
                             f"(0, fs/2], got {self.ild_band_edges_hz!r}")
        _check_range("min_level_db_spl", self.min_level_db_spl, -100.0, 100.0)
        _check_range("noise_floor_s", self.noise_floor_s, 0.0, 600.0)
        _check_range("noise_margin_db", self.noise_margin_db, 0.0, 40.0)
        _check_range("frame_s", self.frame_s, 1e-3, 1.0)
        if self.fs * self.frame_s < MIN_FRAME_SAMPLES:
            raise ValueError(f"frame_s must hold at least {MIN_FRAME_SAMPLES} samples at fs = "
                             f"{self.fs:g} Hz, got {self.frame_s!r} s "
                             f"({self.fs * self.frame_s:g} samples)")
        # the FFT's bins are at most 1/frame_s apart: a narrower band may hold none
        if high - low < 2.0 / self.frame_s:
            raise ValueError(f"band_hz must span at least two FFT bins, 2/frame_s = "
                             f"{2.0 / self.frame_s:g} Hz, got {self.band_hz!r}")
        if not _is_number(self.smoothing) or not 0.0 <= self.smoothing < 1.0:
            raise ValueError(f"smoothing must be in [0, 1), got {self.smoothing!r}")
        _check_range("turn_locate", self.turn_locate, 0.0, math.pi)
        _check_range("locate_window_s", self.locate_window_s, 0.0, self.max_lag_s)
        if not isinstance(self.noise_weighting, bool):
            raise ValueError(f"noise_weighting must be true or false, got {self.noise_weighting!r}")
        if not isinstance(self.fresh_after_silence, bool):
            raise ValueError("fresh_after_silence must be true or false, got "
                             f"{self.fresh_after_silence!r}")
        _check_range("noise_memory_s", self.noise_memory_s, 1e-3, 600.0)
        _check_range("phat_beta", self.phat_beta, 0.0, 1.0)

    @property
    def effective_band_hz(self) -> tuple[float, float]:
        """:attr:`band_hz`, or for ``None`` the default band fitted to ``fs``."""
        if self.band_hz is not None:
            return self.band_hz
        if self.fs >= _DEFAULT_BAND_FS_HZ:
            return DEFAULT_BAND_HZ
        return (DEFAULT_BAND_HZ[0], DEFAULT_BAND_HZ[1] * self.fs / _DEFAULT_BAND_FS_HZ)

    @property
    def effective_ild_band_edges_hz(self) -> tuple[float, ...]:
        """:attr:`ild_band_edges_hz`, or for ``None`` the default edges fitted to ``fs``."""
        if self.ild_band_edges_hz is not None:
            return self.ild_band_edges_hz
        nyquist = self.fs / 2
        if DEFAULT_ILD_BAND_EDGES_HZ[-1] <= nyquist:
            return DEFAULT_ILD_BAND_EDGES_HZ
        return (*(edge for edge in DEFAULT_ILD_BAND_EDGES_HZ if edge < nyquist), nyquist)


@dataclass(frozen=True)
class TrackerConfig:
    """Configuration of the Kalman tracking of world azimuths.

    Attributes
    ----------
    frame_s : float
        Time between updates, seconds.
    itd_noise_s : float
        Standard deviation of a per-frame ITD estimate of a fully coherent source, seconds;
        divided by the GCC-PHAT peak height for weaker ones.
    acceleration_noise : float
        Standard deviation of the azimuthal acceleration of a source, rad/s^2 (process
        noise, discrete white-noise acceleration model).
    rate_decay_s : float
        Time constant with which the estimated rate relaxes to zero, seconds (so that a
        silent track stays put).
    gate : float
        Gate on the normalised innovation, standard deviations.
    confirm_hits : int
        Updates a new track needs within its first ``confirm_window`` frames to be
        confirmed (reported); otherwise it is dropped.
    confirm_window : int
        Frames.
    max_silence_s : float
        A confirmed track without update for longer than this is deleted, seconds.
    front_back_llr : float
        Log-likelihood ratio at which a track's side is settled; a settled side is reversed
        when the other leads by as much (its deficit is capped at this value, so reversing
        a settled side takes twice the evidence).
    clutter_probability : float
        Probability that a measurement given to a track is clutter (a peak of the diffuse
        noise, another source's) rather than the track's source; in [0, 1). Each front/
        back hypothesis scores a measurement by the mixture ``(1 - q) N(v; 0, S) + q /
        (2 pi)``, so one stray peak moves the log-likelihood ratio by a few units at most
        and a side is settled by several consistent frames, not by one outlier; and each
        hypothesis moves by the probability that the measurement is its source's
        (probabilistic data association). 0: the plain Kalman filter.
    llr_memory_s : float
        Time constant of the leaky sum of log-likelihood ratios, seconds.
    merge_distance : float
        Confirmed tracks closer than this (radians) are merged into the older one.
    merge_mirrors : bool
        Also merge a confirmed track whose side no turn has settled into an older one
        that stands at its other candidate (within ``merge_distance``): the two are one
        source heard on both sides, the newer reporting its image. Default False: only
        the reported azimuths are compared, and such a phantom can outlive the turn that
        settled the older track (traced: a still source at -165°, a 20° turn with three
        frames of a second peak 6° off, left a track at 25° in front for 6 s).
    max_elevation : float
        Largest elevation, above or below the ears' plane, a track's cone of confusion is
        fitted for, radians, in [0, pi/2). Two ears measure the lateral angle, and a source
        at elevation e and azimuth a relative to the head has ``sin(lateral) = cos(e)
        sin(a)``: a talker's mouth 0.5 m above the ears at 2 m is heard up to 15° nearer
        the median plane than it is, a fire on the floor up to 19°, and as the head turns
        that error changes, as if the source moved. Each track fits ``cos(e)`` (its cone
        scale) from the measurements of head turns (:meth:`AzimuthTracker._fit_cone`),
        within ``[cos(max_elevation), 1]``; until a turn shows it, a track is taken in the
        ears' plane. 0 assumes every source there. The fit is a still source's: a source
        that moves while the head keeps still after a turn changes its lateral angle as an
        elevation would, and the fit reads it so (a broadband source moving at 30°/s after
        a 20° turn: the fit at the 35° bound within 0.6 s and the track up to 10° behind
        the source, against 1.4° with the fit off). Two guards that keep such motion out
        were tried. Fitting only while the head turns loses the measurements made with
        the head still before a turn, which fix one combination of the fit; fitting only
        while the track's rate is below 3-10°/s loses a source's apparent motion mid-turn,
        which is what the fit explains. With either, a source 0.7 m below the ears that
        the head turns to (the fire on the floor) ends the turn with two tracks, as with
        the fit off (``tests/robot/test_localisation.py``), so neither is used.
    elevation_memory_s : float
        Time constant of that fit's forgetting, seconds of updates.
    birth_min_peak : float
        Lowest GCC-PHAT peak height, in [0, 1], from which a measurement that no track
        takes starts a new one; a track once started is updated by any peak the cue
        estimator gives (``LocaliserConfig.min_peak``). A higher threshold to start a
        track than to keep one, as in the track initiation of multi-target trackers,
        keeps the diffuse noise's peaks (0.17 in the median frame of the co-simulation's
        noise, 0.21 at the 90th percentile) from starting tracks of their own, without
        losing a weaker source's peaks once its track exists. 0 (default): every
        measurement may start one.
    side_frames : int
        Updates in a row, in [1, 20], on which the log-likelihood ratio must be past
        ``front_back_llr`` (for the same side) before a track's side is settled or
        reversed. The clutter mixture bounds what one measurement moves the ratio by
        (about 6.5 for a full-strength peak at ``clutter_probability`` 0.2), so with a
        threshold below that bound one stray peak settles a side; at 2 it does so only if
        the next update leaves the ratio past the threshold too (a frame that contradicts
        it keeps the side open). 1 (default): the ratio's crossing settles it.
    still_side_s : float
        Memory, seconds (of 20 ms updates), of a second front/back evidence added to the
        filters' log-likelihood ratio: where each side's candidates go. The two
        candidates of a measurement are mirror images about the interaural axis, so with
        the head still they scatter alike, and a source's own motion moves both alike;
        as the head turns by d the wrong side's candidates move by 2 d, the right side's
        not at all. Each side keeps the leaky weighted mean and variance of its
        candidates (each weighted by the larger of the two sides' probabilities that the
        measurement is the source's, times its precision against a GCC-PHAT peak of
        height 0.3 ahead), and ``(W / 2) log(v_reported / v_other)``, two Gaussian fits of
        variance ``v`` (the weighted mean measurement variance added) over the weight
        ``W``, is added to the ratio (the filters' part keeps its cap on a settled side). In
        ``dwmod localise-eval`` (full sweep, seeds 0 and 1) 1 s finds two and three
        broadband sources more often with the turn and puts about as many talkers on
        the wrong side (within a few trials); in the closed loop it faces the fire within
        1 s about as often (``docs/cosim-variants.md``). 0 (default): the filters' ratio alone.
    """

    frame_s: float = 0.02
    itd_noise_s: float = 6e-6
    acceleration_noise: float = 3.0
    rate_decay_s: float = 0.5
    gate: float = 4.0
    confirm_hits: int = 3
    confirm_window: int = 5
    max_silence_s: float = 5.0
    front_back_llr: float = 12.0
    clutter_probability: float = 0.2
    llr_memory_s: float = 4.0
    merge_distance: float = float(np.deg2rad(4.0))
    max_elevation: float = float(np.deg2rad(35.0))
    elevation_memory_s: float = 2.0
    birth_min_peak: float = 0.0
    side_frames: int = 1
    still_side_s: float = 0.0
    merge_mirrors: bool = False

    def __post_init__(self):
        _check_range("frame_s", self.frame_s, 1e-3, 1.0)
        _check_range("itd_noise_s", self.itd_noise_s, 1e-7, 1e-3)
        _check_range("acceleration_noise", self.acceleration_noise, 1e-3, 100.0)
        _check_range("rate_decay_s", self.rate_decay_s, 1e-3, 100.0)
        _check_range("gate", self.gate, 1.0, 20.0)
        _check_integer("confirm_hits", self.confirm_hits, 1, 100)
        _check_integer("confirm_window", self.confirm_window, 1, 100)
        if self.confirm_hits > self.confirm_window:
            raise ValueError("confirm_hits must not exceed confirm_window, "
                             f"got {self.confirm_hits} > {self.confirm_window}")
        _check_range("max_silence_s", self.max_silence_s, 0.0, 3600.0)
        _check_range("front_back_llr", self.front_back_llr, 0.5, 1000.0)
        _check_range("clutter_probability", self.clutter_probability, 0.0, 0.99)
        _check_range("llr_memory_s", self.llr_memory_s, 0.05, 3600.0)
        _check_range("merge_distance", self.merge_distance, 0.0, 1.0)
        _check_range("max_elevation", self.max_elevation, 0.0, 1.5)
        _check_range("elevation_memory_s", self.elevation_memory_s, 0.05, 3600.0)
        _check_range("birth_min_peak", self.birth_min_peak, 0.0, 1.0)
        _check_integer("side_frames", self.side_frames, 1, 20)
        if not (_is_number(self.still_side_s) and self.still_side_s == 0.0):
            _check_range("still_side_s", self.still_side_s, 0.05, 3600.0)
        if not isinstance(self.merge_mirrors, bool):
            raise ValueError(f"merge_mirrors must be true or false, got {self.merge_mirrors!r}")


@dataclass(frozen=True)
class FrameEstimate:
    """The cues of one frame, before tracking.

    Attributes
    ----------
    itd_s : np.ndarray
        ITD ``t_right - t_left`` of each detected source, seconds, shape ``(K,)``, strongest
        first; ``K = 0`` in silence.
    lateral : np.ndarray
        Lateral angle from the ITD, radians, ``(K,)`` (+ = left).
    strength : np.ndarray
        GCC-PHAT peak heights, ``(K,)``, in (0, 1].
    ild_db : np.ndarray
        ILD left over right per band, dB, ``(B,)``; NaN in silence.
    lateral_ild : float
        Lateral angle from the band ILDs (median over bands), radians; NaN in silence or
        when more than one source is detected.
    level_db_spl : float
        Frame level, mean of both ears, dB SPL (-inf for digital silence).
    noise_floor_db_spl : float
        Current noise-floor estimate, dB SPL.
    head_yaw : float
        The head yaw the cues belong to, radians: with ``smoothing``, the same recursive
        average of the yaws of the frames averaged, or the frame's own while the head
        turns (see ``LocaliserConfig.turn_locate``); NaN when none was given.
    """

    itd_s: np.ndarray
    lateral: np.ndarray
    strength: np.ndarray
    ild_db: np.ndarray
    lateral_ild: float
    level_db_spl: float
    noise_floor_db_spl: float = -math.inf
    head_yaw: float = math.nan


@dataclass(frozen=True)
class Track:
    """One tracked source, as reported for a frame.

    Attributes
    ----------
    id : int
        Stable identifier (1, 2, ... in order of confirmation).
    azimuth_world : float
        World azimuth, radians, in ``[-pi, pi)``, counter-clockwise from +x.
    variance : float
        Variance of the azimuth, rad^2.
    rate : float
        Azimuthal rate, rad/s.
    active : bool
        Whether a measurement was assigned to the track in this frame.
    front_back_resolved : bool
        Whether a head turn has settled which side of the interaural axis it is on (a
        later turn can still reverse it).
    age_s : float
        Time since the track was born, seconds.
    silent_s : float
        Time since its last measurement, seconds.
    mirror_world : float
        While unresolved, the other azimuth its cues allow, behind the interaural axis (the
        mirror image of ``azimuth_world``), world radians; NaN once resolved.
    elevation : float
        How far above or below the ears' plane the source is, radians, as fitted from head
        turns (``TrackerConfig.max_elevation``); 0 until a turn shows otherwise. Its sign
        is not observable with two ears and yaw turns.
    """

    id: int
    azimuth_world: float
    variance: float
    rate: float
    active: bool
    front_back_resolved: bool
    age_s: float
    silent_s: float
    mirror_world: float = math.nan
    elevation: float = 0.0

    @property
    def azimuth_world_deg(self) -> float:
        """World azimuth in degrees (for display)."""
        return float(np.rad2deg(self.azimuth_world))


@dataclass(frozen=True)
class LocalisationFrame:
    """The expert's output for one frame: confirmed tracks and the raw cues."""

    tracks: tuple[Track, ...]
    estimate: FrameEstimate


@functools.lru_cache(maxsize=64)
def _estimation_plan(cfg: LocaliserConfig, n: int, lags_bytes: bytes) -> tuple:
    """FFT size, band bins (a slice), GCC steering matrix, window, ILD bands (``(start, stop)`` bin
    ranges) and ILD tables for frames of ``n``."""
    lags = np.frombuffer(lags_bytes)
    n_fft = 1 << int(math.ceil(math.log2(n + int(math.ceil(cfg.max_lag_s * cfg.fs)) + 1)))
    freqs = np.fft.rfftfreq(n_fft, 1.0 / cfg.fs)
    low, high = cfg.effective_band_hz
    band = np.flatnonzero((freqs >= low) & (freqs <= high) & (freqs > 0))
    f_band = freqs[band]
    band = slice(int(band[0]), int(band[-1]) + 1)  # contiguous: freqs increase
    taper_start = high - 0.2 * (high - low)
    weight = np.where(f_band <= taper_start, 1.0,
                      0.5 + 0.5 * np.cos(np.pi * (f_band - taper_start) / (high - taper_start)))
    # r(tau) = sum_k w_k Re(G_k exp(-j omega_k tau)) / sum_k w_k (peak at tau = ITD)
    steering = weight[:, None] * np.exp(-2j * np.pi * f_band[:, None] * lags[None, :])
    steering /= weight.sum()
    weight = weight / weight.sum()  # for PHAT-β's normalisation
    window = np.hanning(n + 2)[1:-1]
    edges = np.asarray(cfg.effective_ild_band_edges_hz)
    ild_bins = [np.flatnonzero((freqs >= lo) & (freqs < hi)) for lo, hi in zip(edges[:-1], edges[1:])]
    ild_bins = [b for b in ild_bins if b.size]
    ild_bands = tuple((int(b[0]), int(b[-1]) + 1) for b in ild_bins)  # contiguous: freqs increase
    # model ILD per band on a lateral grid (flat source spectrum within a band)
    lateral_grid = np.linspace(-np.pi / 2, np.pi / 2, 721)
    tables = []
    for bins in ild_bins:
        inc_left, inc_right = bm.ear_incidence(lateral_grid)
        g_left = bm.head_shadow_gain(freqs[bins], bm.head_shadow_alpha(inc_left),
                                     cfg.head_radius_m, cfg.speed_of_sound_m_s)
        g_right = bm.head_shadow_gain(freqs[bins], bm.head_shadow_alpha(inc_right),
                                      cfg.head_radius_m, cfg.speed_of_sound_m_s)
        # ILD_b = 10 log10(sum |H_L|^2 / sum |H_R|^2)
        model = 10.0 * np.log10((g_left**2).sum(axis=1) / (g_right**2).sum(axis=1))
        peak = int(np.argmax(model))  # monotonic on [-lateral_peak, lateral_peak]
        mirror = lateral_grid.size - 1 - peak
        model, grid = model[mirror:peak + 1], lateral_grid[mirror:peak + 1]
        if np.all(model[1:] > model[:-1]):  # strictly increasing: read in plain floats
            model, grid = model.tolist(), grid.tolist()
        tables.append((model, grid))
    return n_fft, band, weight, steering, window, ild_bands, tuple(tables)


def _interp(x: float, xp, fp) -> float:
    """:func:`numpy.interp` of one finite value; for ``xp`` and ``fp`` given as lists (``xp``
    strictly increasing), in plain floats: numpy's interval ``xp[j] <= x < xp[j + 1]``, its
    ends and its formula, so its bits, without its call."""
    if not isinstance(xp, list):
        return float(np.interp(x, xp, fp))
    if x > xp[-1]:
        return fp[-1]
    if x < xp[0]:
        return fp[0]
    j = bisect.bisect_right(xp, x) - 1
    if j == len(xp) - 1 or xp[j] == x:
        return fp[j]
    slope = (fp[j + 1] - fp[j]) / (xp[j + 1] - xp[j])
    value = slope * (x - xp[j]) + fp[j]
    if math.isnan(value):  # numpy then tries from the other end
        value = slope * (x - xp[j + 1]) + fp[j + 1]
        if math.isnan(value) and fp[j] == fp[j + 1]:
            value = fp[j]
    return value


class CueEstimator:
    """Per-frame ITD (GCC-PHAT) and ILD estimation, inverted to lateral angles.

    Parameters
    ----------
    config : LocaliserConfig

    Notes
    -----
    With ``X_L``, ``X_R`` the spectra of the Hann-windowed frame, the whitened
    cross-spectrum is ``G = X_L X_R^* / |X_L X_R^*|`` and the GCC-PHAT at ITD ``tau`` is
    ``r(tau) = sum_k w_k Re(G_k exp(-j omega_k tau)) / sum_k w_k`` over the band's bins
    (``w_k`` the band taper): 1 at the ITD of a single coherent source. It is evaluated on
    ``lag_points`` ITDs by one matrix product, and each local maximum is refined by a
    parabola through it and its neighbours.

    References
    ----------
    Knapp & Carter (1976); Woodworth (1938); Brown & Duda (1998).
    """

    def __init__(self, config: LocaliserConfig | None = None):
        self.config = config if config is not None else LocaliserConfig()
        self._plans: dict[int, tuple] = {}
        cfg = self.config
        self.lags = np.linspace(-cfg.max_lag_s, cfg.max_lag_s, cfg.lag_points)
        self.max_itd = bm.max_itd(cfg.itd_model, cfg.head_radius_m, cfg.speed_of_sound_m_s)
        self._lag_step = float(self.lags[1] - self.lags[0])
        self._lags = self.lags.tolist()
        # the window of frame levels, NaN for none (a ring, in a list)
        self._levels = [math.nan] * max(1, int(round(cfg.noise_floor_s / cfg.frame_s)))
        self._level_index = 0
        self._levels_seen = 0  # finite entries of _levels
        self._level_range: tuple[float, float] | None = None  # their extremes, if known
        self._correlation: np.ndarray | None = None
        self._silence_since = False   # a silent frame since the average was last updated
        self._yaw = math.nan          # the yaw the averaged correlation belongs to
        self._given_yaw = math.nan    # the last frame's
        self._locate_points = int(round(cfg.locate_window_s / self._lag_step))
        # per-bin |X_L X_R^*| of the frames heard as silence (the noise), once one is heard
        self._noise_cross: np.ndarray | None = None
        self._noise_leak = math.exp(-cfg.frame_s / cfg.noise_memory_s)

    def _plan(self, n: int) -> tuple:
        plan = self._plans.get(n)
        if plan is None:
            plan = _estimation_plan(self.config, n, self.lags.tobytes())
            self._plans[n] = plan
        return plan

    def estimate(self, ear_signals, head_yaw: float = math.nan) -> FrameEstimate:
        """Estimate the cues of one frame.

        Parameters
        ----------
        ear_signals : array_like
            Pressure at the ears, pascals, shape ``(2, n)``, index 0 the left ear, ``n >= 32``.
        head_yaw : float, optional
            Head yaw during the frame, radians, averaged as the correlation is
            (``FrameEstimate.head_yaw``).

        Returns
        -------
        FrameEstimate

        Raises
        ------
        ValueError
            On a wrong shape, NaN or infinite samples, or samples whose squares overflow.
        """
        cfg = self.config
        x = np.asarray(ear_signals, dtype=float)
        if x.ndim != 2 or x.shape[0] != 2 or x.shape[1] < MIN_FRAME_SAMPLES:
            raise ValueError(f"ear_signals must have shape (2, n) with n >= {MIN_FRAME_SAMPLES}, "
                             f"got {x.shape}")
        # mean square (as np.mean sums); finite unless a sample is not (or squares overflow)
        power = float(np.add.reduce(x * x, axis=None)) / x.size
        if not math.isfinite(power):
            if not np.isfinite(x).all():
                raise ValueError("ear_signals contains NaN or infinite samples")
            raise ValueError("ear_signals are too large to be pressures in pascals (their "
                             "squares overflow)")
        n_fft, band, weight, steering, window, ild_bands, tables = self._plan(x.shape[1])
        level = 10.0 * math.log10(power / _P_REF_PA**2) if power > 0.0 else -math.inf
        floor = self._noise_floor(level)
        if level < cfg.min_level_db_spl or level < floor + cfg.noise_margin_db:
            empty = np.zeros(0)
            if cfg.noise_weighting and math.isfinite(floor) and math.isfinite(level):
                spectra = fft.rfft(x * window, n_fft)
                noise = np.abs(spectra[0, band] * np.conj(spectra[1, band]))
                if self._noise_cross is None or self._noise_cross.shape != noise.shape:
                    self._noise_cross = noise
                else:
                    self._noise_cross = (self._noise_leak * self._noise_cross
                                         + (1.0 - self._noise_leak) * noise)
            self._silence_since = True
            return FrameEstimate(empty, empty, empty, np.full(len(ild_bands), np.nan), math.nan,
                                 level, floor, head_yaw)
        # scipy's pocketfft (robot.fft): the same transform as numpy's (with numpy 2, the same
        # pocketfft, to the bit), with its plans kept where numpy's computes the twiddle
        # factors anew each call
        spectra = fft.rfft(x * window, n_fft)
        cross = spectra[0, band] * np.conj(spectra[1, band])
        magnitude = np.abs(cross)
        # a floor for the bins that are (nearly) zero; positive even when every bin is, as
        # when one ear's frame is all zeros (a drop-out): G is then 0, not 0/0, and the
        # correlation averaged over frames is not lost to NaN
        tiny = 1e-30 * np.maximum.reduce(magnitude) + 1e-300
        # G = X_L X_R^* / |X_L X_R^*|
        whitened = cross / np.maximum(magnitude, tiny)
        if cfg.phat_beta != 1.0:
            # PHAT-β: G_k |X_L X_R^*|^(1 - β), normalised by sum_k w_k |X_L X_R^*|^(1 - β)
            emphasis = np.maximum(magnitude, tiny) ** (1.0 - cfg.phat_beta)
            whitened = whitened * (emphasis / float(weight @ emphasis))
        if cfg.noise_weighting and self._noise_cross is not None \
                and self._noise_cross.shape == magnitude.shape and math.isfinite(floor):
            # Wiener-like weight of each bin, 1 - N_k / |X_L X_R^*| (0 where the noise heard
            # in the silences is as strong): the bins the noise dominates do not move the peak
            whitened = whitened * np.maximum(
                1.0 - self._noise_cross / np.maximum(magnitude, tiny), 0.0)
        correlation = (whitened @ steering).real
        own, given = correlation, head_yaw
        turned = abs(bm.wrap_angle_float(head_yaw - self._given_yaw)) > cfg.turn_locate
        self._given_yaw = head_yaw
        if cfg.fresh_after_silence and self._silence_since and turned:
            self._correlation = None
        self._silence_since = False
        if cfg.smoothing > 0.0:
            if self._correlation is not None and self._correlation.shape == correlation.shape:
                # r <- s r + (1 - s) r_now, and the yaw the average belongs to alike
                correlation = cfg.smoothing * self._correlation + (1.0 - cfg.smoothing) * correlation
                if math.isfinite(self._yaw):
                    head_yaw = bm.wrap_angle_float(
                        self._yaw + (1.0 - cfg.smoothing) * bm.wrap_angle_float(head_yaw - self._yaw))
            self._correlation = correlation
            self._yaw = head_yaw
        if turned and own is not correlation:
            itd, strength = self._peaks(correlation, own)
            head_yaw = given
        else:
            itd, strength = self._peaks(correlation)
        lateral = bm.lateral_from_itd(itd, cfg.itd_model, cfg.head_radius_m, cfg.speed_of_sound_m_s)
        power_spectra = (spectra * np.conj(spectra)).real
        ild = []
        for start, stop in ild_bands:
            left, right = np.add.reduce(power_spectra[:, start:stop], axis=1).tolist()
            # ILD_b = 10 log10(E_L / E_R)
            ild.append(10.0 * math.log10(left / right) if left > 0.0 and right > 0.0 else math.nan)
        lateral_ild = math.nan
        if itd.size == 1:
            lateral_bands = sorted(_interp(value, model, grid)
                                   for value, (model, grid) in zip(ild, tables)
                                   if math.isfinite(value))
            if lateral_bands:
                middle = len(lateral_bands) // 2
                # median: the middle value, or the mean of the middle two
                lateral_ild = (lateral_bands[middle] if len(lateral_bands) % 2 else
                               (lateral_bands[middle - 1] + lateral_bands[middle]) / 2.0)
        return FrameEstimate(itd, lateral, strength, np.array(ild), lateral_ild, level, floor,
                             head_yaw)

    def _noise_floor(self, level: float) -> float:
        """Minimum frame level over the window, once the window spans a level range of more
        than twice the margin (otherwise ``-inf``: no silence heard yet); dB SPL."""
        levels, index = self._levels, self._level_index
        finite = math.isfinite(level)
        leaving = levels[index]
        self._levels_seen += finite - math.isfinite(leaving)
        levels[index] = level if finite else math.nan
        self._level_index = (index + 1) % len(levels)
        if self._levels_seen < 2:
            self._level_range = None
            return -math.inf
        # extremes over the finite entries, kept from frame to frame: found anew only when
        # one of them leaves the window (the values are the same: a minimum is exact)
        extremes = self._level_range
        if extremes is None or leaving in extremes:
            finite_levels = [x for x in levels if not math.isnan(x)]
            low, high = min(finite_levels), max(finite_levels)
        else:
            low, high = extremes
            if finite:
                low, high = min(low, level), max(high, level)
        self._level_range = (low, high)
        return low if high - low > 2.0 * self.config.noise_margin_db else -math.inf

    def _peaks(self, correlation: np.ndarray,
               locate: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """ITDs (seconds) and heights of the highest local maxima of the GCC-PHAT, ``(K,)``;
        with ``locate``, each maximum's ITD is read from that correlation instead, at its
        highest point within ``locate_window_s`` of the maximum.

        The few peaks are refined in Python floats: numpy's per-call overhead would exceed
        the arithmetic on 1-3 values many times over. Only the values they need leave the
        arrays (the maxima, and three points around each peak kept).
        """
        cfg = self.config
        inner = correlation[1:-1]
        is_peak = (inner > correlation[:-2]) & (inner >= correlation[2:]) & (inner >= cfg.min_peak)
        lags = is_peak.nonzero()[0] + 1
        if not lags.size:
            return np.zeros(0), np.zeros(0)
        # highest first (ties: the later lag first)
        peaks = sorted(zip(correlation[lags].tolist(), lags.tolist()), reverse=True)
        lowest = cfg.relative_peak * peaks[0][0]
        where = correlation if locate is None else locate
        last = correlation.size - 2
        itd, height = [], []
        for peak, c in peaks[:cfg.max_sources]:
            if peak < lowest:
                break
            if locate is not None:
                lo, hi = max(1, c - self._locate_points), min(last, c + self._locate_points)
                c = lo + int(np.argmax(locate[lo:hi + 1]))  # the first of equal maxima
            y0, y1, y2 = where[c - 1:c + 2].tolist()
            curvature = y0 - 2.0 * y1 + y2
            # parabola vertex: delta = (y0 - y2) / (2 (y0 - 2 y1 + y2))
            delta = 0.5 * (y0 - y2) / curvature if curvature < 0.0 else 0.0
            lag = self._lags[c] + delta * self._lag_step
            itd.append(min(max(lag, -self.max_itd), self.max_itd))
            if locate is None:
                peak = y1 - 0.25 * (y0 - y2) * delta  # parabola value at its vertex
            height.append(min(max(peak, 0.0), 1.0))
        return np.array(itd), np.array(height)


def kalman_predict(kf: KalmanFilter, transition: tuple[float, float, float, float],
                   process_noise: tuple[float, float, float, float]) -> None:
    """:meth:`filterpy.kalman.KalmanFilter.predict` of a 2-state filter, in closed form.

    The same equations as filterpy's (no control input, fading memory ``alpha = 1``),
    written out for 2 x 2 matrices in the order filterpy's matrix products evaluate them:
    a few scalar operations instead of four numpy products on tiny arrays.

    Parameters
    ----------
    kf : filterpy.kalman.KalmanFilter
        A filter with ``dim_x = 2``; its state ``x`` (shape ``(2, 1)``) and covariance ``P``
        (``(2, 2)``) are replaced in place (``x_prior`` and ``P_prior`` are not kept).
    transition : tuple of float
        The state transition ``F``, row by row: ``(F00, F01, F10, F11)``.
    process_noise : tuple of float
        The process noise ``Q``, row by row.

    References
    ----------
    R. R. Labbe, filterpy, ``KalmanFilter.predict`` (``x = Fx``, ``P = FPF' + Q``).
    """
    _set_filter_state(kf, predicted_state(*_filter_state(kf), transition, process_noise))


def _filter_state(kf: KalmanFilter) -> tuple[float, ...]:
    """A 2-state filter's ``(x0, x1, p00, p01, p10, p11)`` as plain floats."""
    (x0,), (x1,) = kf.x.tolist()
    (p00, p01), (p10, p11) = kf.P.tolist()
    return x0, x1, p00, p01, p10, p11


def _set_filter_state(kf: KalmanFilter, state: tuple[float, ...]) -> None:
    """Write ``(x0, x1, p00, p01, p10, p11)`` into a 2-state filter's ``x`` and ``P``."""
    x0, x1, p00, p01, p10, p11 = state
    kf.x[0, 0], kf.x[1, 0] = x0, x1
    kf.P[0, 0], kf.P[0, 1], kf.P[1, 0], kf.P[1, 1] = p00, p01, p10, p11


def predicted_state(x0: float, x1: float, p00: float, p01: float, p10: float, p11: float,
                    transition: tuple[float, float, float, float],
                    process_noise: tuple[float, float, float, float]) -> tuple[float, ...]:
    """:func:`kalman_predict` of a state held in plain floats: the same operations in the
    same order, so the same bits.

    Parameters
    ----------
    x0, x1 : float
        The state ``x``.
    p00, p01, p10, p11 : float
        The covariance ``P``, row by row.
    transition, process_noise : tuple of float
        ``F`` and ``Q``, row by row.

    Returns
    -------
    tuple of float
        The predicted ``(x0, x1, p00, p01, p10, p11)``.
    """
    f00, f01, f10, f11 = transition
    q00, q01, q10, q11 = process_noise
    # P = FPF' + Q, with A = FP
    a00, a01 = f00 * p00 + f01 * p10, f00 * p01 + f01 * p11
    a10, a11 = f10 * p00 + f11 * p10, f10 * p01 + f11 * p11
    # x = Fx
    return (f00 * x0 + f01 * x1, f10 * x0 + f11 * x1,
            a00 * f00 + a01 * f01 + q00, a00 * f10 + a01 * f11 + q01,
            a10 * f00 + a11 * f01 + q10, a10 * f10 + a11 * f11 + q11)


def kalman_update_first_state(kf: KalmanFilter, z: float, r: float, weight: float = 1.0) -> None:
    """:meth:`filterpy.kalman.KalmanFilter.update` of a 2-state filter that measures its
    first state (``H = [1, 0]``, scalar ``z``), in closed form; with ``weight < 1``, the
    probabilistic-data-association update of one measurement that is the source's with
    that probability.

    Parameters
    ----------
    kf : filterpy.kalman.KalmanFilter
        A filter with ``dim_x = 2``, ``dim_z = 1``; its ``x`` (``(2, 1)``) and ``P``
        (``(2, 2)``) are replaced in place (``y``, ``K``, ``S`` and the posterior copies are
        not kept).
    z : float
        The measurement of the first state.
    r : float
        Its variance ``R``.
    weight : float
        Probability ``b`` that the measurement comes from the filter's source, in [0, 1].

    Notes
    -----
    With ``H = [1, 0]``: ``y = z - x_0``, ``S = P_00 + R``, ``K = P H' / S = [P_00, P_10] /
    S``, and the covariance in Joseph's form, as filterpy computes it. With ``b < 1``
    (PDA): ``x = x + b K y`` and ``P = (1 - b) P + b P_updated + b (1 - b) y^2 K K'``.

    References
    ----------
    R. R. Labbe, filterpy, ``KalmanFilter.update``; Bar-Shalom, Li & Kirubarajan (2001)
    (the Joseph form of the covariance update).
    """
    _set_filter_state(kf, updated_state(*_filter_state(kf), z, r, weight))


def updated_state(x0: float, x1: float, p00: float, p01: float, p10: float, p11: float,
                  z: float, r: float, weight: float = 1.0) -> tuple[float, ...]:
    """:func:`kalman_update_first_state` of a state held in plain floats: the same operations
    in the same order, so the same bits.

    Parameters
    ----------
    x0, x1 : float
        The state ``x``.
    p00, p01, p10, p11 : float
        The covariance ``P``, row by row.
    z, r, weight : float
        As for :func:`kalman_update_first_state`.

    Returns
    -------
    tuple of float
        The updated ``(x0, x1, p00, p01, p10, p11)``.
    """
    y = z - x0  # y = z - Hx
    si = 1.0 / (p00 + r)  # S = HPH' + R
    k0, k1 = p00 * si, p10 * si  # K = PH' inv(S)
    # P = (I-KH)P(I-KH)' + KRK', with I - KH = [[1 - k0, 0], [-k1, 1]] and M = (I-KH)P
    g = 1.0 - k0
    m00, m01 = g * p00, g * p01
    m10, m11 = p10 - k1 * p00, p11 - k1 * p01
    k0r, k1r = k0 * r, k1 * r
    q00, q01 = m00 * g + k0r * k0, m01 - m00 * k1 + k0r * k1
    q10, q11 = m10 * g + k1r * k0, m11 - m10 * k1 + k1r * k1
    if weight >= 1.0:
        # x = x + Ky
        return x0 + k0 * y, x1 + k1 * y, q00, q01, q10, q11
    # PDA: x = x + b K y, P = (1 - b) P + b P_updated + b (1 - b) y^2 K K'
    b, c = weight, 1.0 - weight
    spread = b * c * y * y
    return (x0 + b * k0 * y, x1 + b * k1 * y,
            c * p00 + b * q00 + spread * k0 * k0, c * p01 + b * q01 + spread * k0 * k1,
            c * p10 + b * q10 + spread * k1 * k0, c * p11 + b * q11 + spread * k1 * k1)


def gated_assignment(cost: list[list[float]], gate2: float) -> list[tuple[int, int]]:
    """Global-nearest-neighbour assignment of measurements to tracks within a gate.

    Parameters
    ----------
    cost : list of list of float
        Normalised squared innovation of measurement ``m`` for track ``t``, ``cost[t][m]``,
        shape ``(T, M)``; ``inf`` where no hypothesis of the track reaches the measurement.
    gate2 : float
        Squared gate: pairs with ``cost >= gate2`` are never assigned.

    Returns
    -------
    list of (int, int)
        The assigned ``(track, measurement)`` pairs, by track.

    Notes
    -----
    The assignment minimises the total cost with every pair outside the gate at a penalty
    of ``1e6 gate2`` (:func:`scipy.optimize.linear_sum_assignment`), then drops those pairs:
    it first maximises the number of gated pairs, then minimises their cost. When no track
    and no measurement is in more than one gated pair (well-separated sources), that
    optimum is exactly the set of gated pairs, which is returned without the solver; so is
    the one pair of least cost when there is one track or one measurement (a source heard
    by several tracks), unless another pair has the same cost.

    References
    ----------
    Bar-Shalom, Li & Kirubarajan (2001) (GNN assignment).
    """
    allowed = [(t, m) for t, row in enumerate(cost) for m, d2 in enumerate(row) if d2 < gate2]
    if not allowed:
        return []
    rows = [t for t, _ in allowed]
    cols = [m for _, m in allowed]
    if len(set(rows)) == len(rows) and len(set(cols)) == len(cols):
        return allowed
    if len(cost) == 1 or len(cost[0]) == 1:
        # one track or one measurement: the solver's one row is this row or this column,
        # whose costs it compares as they are (no penalty added in): its pair is the gated
        # one of least cost, when no other has the same
        costs = [cost[t][m] for t, m in allowed]
        least = min(costs)
        if costs.count(least) == 1:
            return [allowed[costs.index(least)]]
    penalty = 1e6 * gate2
    rows, cols = linear_sum_assignment(np.array(
        [[d2 if d2 < gate2 else penalty for d2 in row] for row in cost]))
    return [(t, m) for t, m in zip(rows.tolist(), cols.tolist()) if cost[t][m] < gate2]


@dataclass(slots=True)
class _Hypothesis:
    """One side of a track: its 2-state Kalman filter (world azimuth and rate, rad and
    rad/s; covariance row by row) in plain floats, as a handful of scalar operations on
    them cost less than numpy's item access to ``(2, 1)`` and ``(2, 2)`` arrays, and the
    leaky sum of its log-likelihoods."""

    azimuth: float
    rate: float
    p00: float
    p01: float
    p10: float
    p11: float
    log_likelihood: float = 0.0

    def predict(self, transition: tuple[float, ...], process_noise: tuple[float, ...]) -> None:
        """:func:`kalman_predict` of this filter (:func:`predicted_state`)."""
        (self.azimuth, self.rate, self.p00, self.p01, self.p10, self.p11) = predicted_state(
            self.azimuth, self.rate, self.p00, self.p01, self.p10, self.p11, transition,
            process_noise)

    def update(self, z: float, r: float, weight: float) -> None:
        """:func:`kalman_update_first_state` of this filter (:func:`updated_state`)."""
        (self.azimuth, self.rate, self.p00, self.p01, self.p10, self.p11) = updated_state(
            self.azimuth, self.rate, self.p00, self.p01, self.p10, self.p11, z, r, weight)


@dataclass
class _TrackState:
    hypotheses: list[_Hypothesis]    # [the side reported, the other side]
    born_frame: int
    last_update_frame: int
    hits: int = 1
    id: int = 0
    llr: float = 0.0
    resolved: bool = False
    past: int = 0  # updates in a row with the ratio past the threshold (signed)
    active: bool = True
    # cone scale cos(elevation), and the sums of its weighted least-squares fit
    # (see AzimuthTracker._fit_cone): [Scc, Scs, Sss, bc, bs]
    cone: float = 1.0
    fit: list = field(default_factory=lambda: [0.0] * 5)
    # TrackerConfig.still_side_s: per side (reported, other), the leaky sums of the
    # weights, of the candidates' offsets from the side's first candidate and of their
    # squares, and of the weighted measurement variances, and that first candidate
    # [W, S1, S2, SR, reference]; None while the option is off
    still: list | None = None


class AzimuthTracker:
    """Kalman tracking of world azimuths from lateral angles and the head's yaw.

    Parameters
    ----------
    config : TrackerConfig
    head_radius_m, speed_of_sound_m_s : float
        The head model (for the measurement variance of a lateral angle).
    itd_model : str

    Notes
    -----
    Each hypothesis is a Kalman filter, held in plain floats, with state
    ``[azimuth, rate]``, ``F = [[1, dt], [0, exp(-dt / rate_decay_s)]]``, discrete
    white-noise acceleration ``Q`` and ``H = [1, 0]``; its predict and update steps are
    :func:`predicted_state` and :func:`updated_state`, filterpy's equations written out
    for 2 x 2 matrices (:func:`kalman_predict` and :func:`kalman_update_first_state` on a
    filterpy filter). A lateral angle ``theta`` measured
    at head yaw ``psi`` gives the candidates ``psi + r`` (front) and ``psi + pi - r``
    (back), ``r = asin(sin(theta) / cos(e))`` on the cone of confusion of the track's
    elevation ``e`` (``r = theta`` in the ears' plane); each hypothesis is updated with the
    candidate nearer to its prediction, the innovation wrapped to ``[-pi, pi)``, unless
    the two are in about one place, as on the interaural axis, and nearer to the same
    one: they then take one candidate each (:meth:`_paired_innovations`). The
    measurement variance follows from the ITD noise through the slope of Woodworth's
    formula, ``sigma_theta = sigma_ITD / ((a/c)(1 + cos theta))``, carried through ``r``.
    ``cos(e)`` is fitted per track by weighted least squares from the turns
    (:meth:`_fit_cone`); 1 until a turn shows it.

    References
    ----------
    Bar-Shalom, Li & Kirubarajan (2001); Wightman & Kistler (1999).
    """

    def __init__(self, config: TrackerConfig | None = None,
                 head_radius_m: float = bm.HEAD_RADIUS_M,
                 speed_of_sound_m_s: float = bm.SPEED_OF_SOUND_M_S, itd_model: str = "woodworth"):
        self.config = config if config is not None else TrackerConfig()
        cfg = self.config
        self.head_radius_m = head_radius_m
        self.speed_of_sound_m_s = speed_of_sound_m_s
        self.itd_model = itd_model
        dt = cfg.frame_s
        self._F = np.array([[1.0, dt], [0.0, math.exp(-dt / cfg.rate_decay_s)]])
        self._Q = Q_discrete_white_noise(dim=2, dt=dt, var=cfg.acceleration_noise**2)
        self._transition = tuple(self._F.ravel().tolist())
        self._process_noise = tuple(self._Q.ravel().tolist())
        self._leak = math.exp(-dt / cfg.llr_memory_s)
        q = cfg.clutter_probability
        # log(1 - q) and log(q / 2 pi) of the source-or-clutter mixture (see _score)
        self._log_source = math.log1p(-q)
        self._log_clutter = math.log(q / (2.0 * math.pi)) if q > 0.0 else -math.inf
        self._rate_variance = float(np.deg2rad(30.0)) ** 2
        self._max_sigma = float(np.deg2rad(20.0))
        self._min_cone = math.cos(cfg.max_elevation)
        self._cone_leak = math.exp(-dt / cfg.elevation_memory_s)
        # the variance of sin(lateral) for a full-strength peak ahead: the fit's unit weight
        self._cone_unit = (cfg.itd_noise_s * speed_of_sound_m_s / (2.0 * head_radius_m)) ** 2
        # the fit replaces a track's scale once its standard deviation is below this
        self._cone_variance = 0.015 ** 2
        # still_side_s: the sums' forgetting per update (None: off), the weight a side's fit
        # needs before it counts, and the measurement variance that weighs 1
        self._still_leak = math.exp(-dt / cfg.still_side_s) if cfg.still_side_s else None
        self._still_min_weight = 3.0
        self._still_unit = self._lateral_variance(0.0, 0.3)
        self._tracks: list[_TrackState] = []
        self._frame = 0
        self._next_id = 1

    def reset(self) -> None:
        """Forget every track (ids start again at 1)."""
        self._tracks = []
        self._frame = 0
        self._next_id = 1

    def _new_hypothesis(self, azimuth: float, variance: float) -> _Hypothesis:
        """A hypothesis at rest at ``azimuth``, with that variance."""
        return _Hypothesis(azimuth, 0.0, variance, 0.0, 0.0, self._rate_variance)

    def _lateral_variance(self, lateral: float, strength: float) -> float:
        ratio = self.head_radius_m / self.speed_of_sound_m_s
        sigma_itd = self.config.itd_noise_s / max(strength, 0.05)
        if self.itd_model == "kuhn":
            slope = 3.0 * self.head_radius_m / self.speed_of_sound_m_s * math.cos(lateral)
        else:
            # d ITD / d theta = (a/c)(1 + cos theta)
            slope = ratio * (1.0 + math.cos(lateral))
        sigma = sigma_itd / max(slope, 0.05 * self.head_radius_m / self.speed_of_sound_m_s)
        return min(sigma, self._max_sigma) ** 2

    def _score(self, innovation: float, S: float) -> tuple[float, float]:
        """The log-likelihood of an innovation under the source-or-clutter mixture,
        ``log((1 - q) N(v; 0, S) + q / (2 pi))`` (q = ``clutter_probability``), and the
        probability that it is the source's."""
        gaussian = -0.5 * (innovation * innovation / S + math.log(2.0 * math.pi * S))
        if self._log_clutter == -math.inf:
            return gaussian, 1.0
        a, b = self._log_source + gaussian, self._log_clutter
        top = max(a, b)
        total = top + math.log(math.exp(a - top) + math.exp(b - top))
        return total, math.exp(a - total)

    @staticmethod
    def _innovation(azimuth: float, candidates: tuple[float, float]) -> float:
        """The wrapped innovation of the candidate (front, back) nearer to ``azimuth``."""
        front = bm.wrap_angle_float(candidates[0] - azimuth)
        back = bm.wrap_angle_float(candidates[1] - azimuth)
        return front if abs(front) <= abs(back) else back

    def update(self, lateral, strength, head_yaw: float) -> tuple[Track, ...]:
        """Advance one frame: predict, associate, update, manage tracks.

        Parameters
        ----------
        lateral : array_like
            Lateral angles measured in this frame, radians, shape ``(K,)`` (``K = 0`` in
            silence).
        strength : array_like
            Their GCC-PHAT peak heights, shape ``(K,)``, in (0, 1].
        head_yaw : float
            Head yaw during the frame, world radians.

        Returns
        -------
        tuple[Track, ...]
            The confirmed tracks, by id.
        """
        lateral = np.asarray(lateral, dtype=float).reshape(-1)
        strength = np.asarray(strength, dtype=float).reshape(-1)
        if lateral.shape != strength.shape:
            raise ValueError(f"lateral and strength must have the same shape, got "
                             f"{lateral.shape} and {strength.shape}")
        if not _is_number(head_yaw) or not math.isfinite(head_yaw):
            raise ValueError(f"head_yaw must be a finite number of radians, got {head_yaw!r}")
        lateral, strength, head_yaw = lateral.tolist(), strength.tolist(), float(head_yaw)
        half_pi = 0.5 * math.pi
        # one pass over the values in range (NaN and inf are not); the checks that name the
        # fault only for a frame that fails it
        for theta, s in zip(lateral, strength):
            if not (-half_pi <= theta <= half_pi and 0.0 < s <= 1.0):
                self._check_measurements(lateral, strength)
        self._frame += 1
        transition, process_noise = self._transition, self._process_noise
        for track in self._tracks:
            for h in track.hypotheses:
                h.predict(transition, process_noise)
            track.active = False
        variances = [self._lateral_variance(theta, s) for theta, s in zip(lateral, strength)]
        # candidates per measurement: front psi + theta, back psi + pi - theta
        candidates = [(head_yaw + theta, head_yaw + math.pi - theta) for theta in lateral]
        per_track = [self._candidates(track.cone, lateral, variances, head_yaw, candidates)
                     for track in self._tracks]
        assigned = self._associate(per_track, len(lateral))
        for t, m in assigned:
            track = self._tracks[t]
            track_candidates, track_variances = per_track[t]
            weight = self._correct(track, track_candidates[m], track_variances[m])
            self._fit_cone(track, lateral[m], variances[m], head_yaw, weight)
        # new tracks from the measurements no track took, strongest first (none, on most
        # frames), from the peaks high enough to start one
        unassigned = [] if len(assigned) == len(lateral) else sorted(
            set(range(len(lateral))) - {m for _, m in assigned}, key=lambda m: -strength[m])
        birth = self.config.birth_min_peak
        for m in unassigned:
            if strength[m] < birth:
                continue
            self._tracks.append(_TrackState(
                hypotheses=[self._new_hypothesis(bm.wrap_angle_float(c), variances[m])
                            for c in candidates[m]],
                born_frame=self._frame, last_update_frame=self._frame))
        self._manage()
        return self.tracks()

    @staticmethod
    def _check_measurements(lateral: list[float], strength: list[float]) -> None:
        """Raise the ``ValueError`` that names what is wrong with a frame's measurements."""
        if not all(map(math.isfinite, lateral + strength)):
            raise ValueError("lateral and strength must be finite")
        if any(abs(theta) > 0.5 * math.pi for theta in lateral):
            raise ValueError(f"lateral angles must be radians in [-pi/2, pi/2], got "
                             f"{max(lateral, key=abs)!r}")
        if any(not 0.0 < s <= 1.0 for s in strength):
            raise ValueError(f"strength must be GCC-PHAT peak heights in (0, 1], got "
                             f"{next(s for s in strength if not 0.0 < s <= 1.0)!r}")

    def _candidates(self, cone: float, lateral: list[float], variances: list[float],
                    head_yaw: float, horizontal: list[tuple[float, float]]):
        """A track's (front, back) candidates and their variances for this frame's lateral
        angles, on the cone of confusion of its elevation: a lateral angle ``theta`` is the
        azimuth ``asin(sin(theta) / cone)`` relative to the head (90° at and beyond the
        cone's edge), its variance scaled by that function's slope."""
        if cone >= 1.0:
            return horizontal, variances
        out, scaled = [], []
        cap = self._max_sigma * self._max_sigma
        for theta, variance in zip(lateral, variances):
            s = math.sin(theta) / cone
            if abs(s) >= 1.0:
                relative, variance = math.copysign(0.5 * math.pi, s), cap
            else:
                relative = math.asin(s)
                slope = math.cos(theta) / (cone * math.cos(relative))
                variance = min(variance * slope * slope, cap)
            out.append((head_yaw + relative, head_yaw + math.pi - relative))
            scaled.append(variance)
        return out, scaled

    def _fit_cone(self, track: _TrackState, theta: float, variance: float, head_yaw: float,
                  weight: float) -> None:
        """Refit a track's cone scale ``cos(e)`` to its measurements.

        A still source at azimuth ``a`` and elevation ``e`` gives ``sin(theta) = cos(e)
        sin(a - psi) = A cos(psi) + B sin(psi)`` at head yaw ``psi``, with ``(A, B) =
        cos(e) (sin a, -cos a)``: linear in ``(A, B)``, so weighted least squares (weights
        ``1 / var(sin theta)`` times the probability that the measurement is the source's,
        forgotten with ``elevation_memory_s``) fit it, and ``cos(e) = |(A, B)|``. While the
        head keeps still every measurement constrains the same combination and the scale is
        not observable; the fit replaces the track's scale only once its standard deviation
        is below 0.015 (the yaw has spread enough). When the scale changes, the track's
        hypotheses move with this measurement's reading on the new cone (the lateral angles
        heard so far were placed on the old one).
        """
        if self.config.max_elevation == 0.0:
            return
        leak = self._cone_leak
        sin_theta, cos_theta = math.sin(theta), math.cos(theta)
        w = weight * self._cone_unit / max(cos_theta * cos_theta * variance, 1e-12)
        c, k = math.cos(head_yaw), math.sin(head_yaw)
        f = track.fit
        f[0] = leak * f[0] + w * c * c
        f[1] = leak * f[1] + w * c * k
        f[2] = leak * f[2] + w * k * k
        f[3] = leak * f[3] + w * sin_theta * c
        f[4] = leak * f[4] + w * sin_theta * k
        m11, m12, m22 = f[0], f[1], f[2]
        det = m11 * m22 - m12 * m12
        if det <= 1e-12 * (m11 + m22) ** 2:
            return                                  # one yaw only: the scale is not seen
        a, b = (m22 * f[3] - m12 * f[4]) / det, (m11 * f[4] - m12 * f[3]) / det
        scale = math.hypot(a, b)
        if scale == 0.0:
            return
        # the variance of |(A, B)|: u' Cov u, Cov = unit variance x inverse normal matrix
        ua, ub = a / scale, b / scale
        variance = self._cone_unit * (m22 * ua * ua - 2.0 * m12 * ua * ub + m11 * ub * ub) / det
        if variance > self._cone_variance:
            return                                  # the turns so far do not show it
        cone = min(1.0, max(self._min_cone, scale))
        if cone != track.cone and abs(sin_theta) < cone and abs(sin_theta) < track.cone:
            # this measurement read on the new cone: the hypotheses move with it
            shift = math.asin(sin_theta / cone) - math.asin(sin_theta / track.cone)
            for hypothesis in track.hypotheses:
                front = abs(bm.wrap_angle_float(hypothesis.azimuth - head_yaw)) <= 0.5 * math.pi
                hypothesis.azimuth = bm.wrap_angle_float(
                    hypothesis.azimuth + (shift if front else -shift))
        track.cone = cone

    @staticmethod
    def _paired_innovations(track: _TrackState, candidates: tuple[float, float],
                            variance: float) -> tuple[float, float]:
        """The wrapped innovations of a track's two hypotheses (the reported side, the
        other side), each with one of the measurement's two candidates (front, back).

        Each hypothesis takes the candidate nearer to it, except when the two hypotheses
        are within two standard deviations of each other (their azimuth variances
        summed) and nearer to the same candidate: then they take one candidate each, in
        the pairing of the smaller sum of normalised squared innovations. A track born
        on or near the interaural axis has its two candidates, and so its two
        hypotheses, in about one place; were both to follow the nearer candidate as the
        head turns, they would stay one, and the turn could never tell the sides apart.
        Hypotheses apart keep the nearer candidate each: a stray measurement nearer to
        both (clutter, another source) does not count against the other side.
        """
        wrap = bm.wrap_angle_float
        (a, b), (front, back) = track.hypotheses, candidates
        a_azimuth, b_azimuth = a.azimuth, b.azimuth
        a_front, a_back = wrap(front - a_azimuth), wrap(back - a_azimuth)
        b_front, b_back = wrap(front - b_azimuth), wrap(back - b_azimuth)
        a_takes_front, b_takes_front = abs(a_front) <= abs(a_back), abs(b_front) <= abs(b_back)
        nearer = ((a_front if a_takes_front else a_back), (b_front if b_takes_front else b_back))
        if a_takes_front != b_takes_front:
            return nearer
        a_p, b_p = a.p00, b.p00
        gap = wrap(a_azimuth - b_azimuth)
        if gap * gap >= 4.0 * (a_p + b_p):
            return nearer
        a_s, b_s = a_p + variance, b_p + variance
        straight = a_front * a_front / a_s + b_back * b_back / b_s
        crossed = a_back * a_back / a_s + b_front * b_front / b_s
        if straight < crossed or (straight == crossed and a_takes_front):
            return a_front, b_back
        return a_back, b_front

    def _associate(self, per_track, n_meas: int) -> list[tuple[int, int]]:
        """Global-nearest-neighbour assignment of the ``n_meas`` measurements to tracks,
        each track scored on its own candidates (``per_track``, from :meth:`_candidates`)."""
        if not self._tracks or n_meas == 0:
            return []
        gate2 = self.config.gate**2
        pi, two_pi = math.pi, 2.0 * math.pi
        cost = []
        for track, (candidates, variances) in zip(self._tracks, per_track):
            row = [math.inf] * n_meas
            for hypothesis in track.hypotheses:
                azimuth, p00 = hypothesis.azimuth, hypothesis.p00
                for m, (front, back) in enumerate(candidates):
                    # the innovations wrapped as bm.wrap_angle_float does, written out: the
                    # innermost loop of the tracker
                    v_front = (front - azimuth + pi) % two_pi - pi
                    v_back = (back - azimuth + pi) % two_pi - pi
                    v_front, v_back = v_front * v_front, v_back * v_back
                    # d^2 = min(v^2) / (P_00 + R), the normalised innovation of the nearer
                    d2 = min(v_front, v_back) / (p00 + variances[m])
                    if d2 < row[m]:
                        row[m] = d2
            cost.append(row)
        return gated_assignment(cost, gate2)

    def _correct(self, track: _TrackState, candidates: tuple[float, float],
                 variance: float) -> float:
        """Update a track with one measurement; returns the probability that it is the
        reported side's source (its data-association weight)."""
        paired = self._paired_innovations(track, candidates, variance)
        # each side's score and association weight, before either side's filter update
        scored = [self._score(innovation, hypothesis.p00 + variance)
                  for hypothesis, innovation in zip(track.hypotheses, paired)]
        reported = scored[0][1]
        if self._still_leak is not None:
            self._still_update(track, paired, variance, max(w for _, w in scored))
        for h, (hypothesis, innovation, (score, weight)) in enumerate(
                zip(track.hypotheses, paired, scored)):
            azimuth = hypothesis.azimuth
            hypothesis.log_likelihood = self._leak * hypothesis.log_likelihood + score
            if h and track.resolved:
                continue  # the other side of a settled track is placed anew below
            hypothesis.update(azimuth + innovation, variance, weight)
            hypothesis.azimuth = bm.wrap_angle_float(hypothesis.azimuth)
        a, b = track.hypotheses
        threshold = self.config.front_back_llr
        track.llr = b.log_likelihood - a.log_likelihood
        if self._still_leak is not None:
            track.llr += self._still_llr(track)
        if track.resolved:
            # the other side: where the source is if the settled side is its mirror image,
            # the measurement's other candidate, standing still
            nearer = a.azimuth + self._innovation(a.azimuth, candidates)
            b.azimuth = bm.wrap_angle_float(candidates[0] + candidates[1] - nearer)
            b.rate = 0.0
            b.p00, b.p01, b.p10, b.p11 = a.p00, a.p01, a.p10, a.p11
        # +1 past the threshold for the other side, -1 for the reported side of a track not
        # settled yet; counted over updates in a row, for the same side
        past = 1 if track.llr >= threshold else (
            -1 if not track.resolved and track.llr <= -threshold else 0)
        track.past = track.past + past if past and (track.past > 0) == (past > 0) else past
        if past and abs(track.past) >= self.config.side_frames:
            track.past = 0
            if track.llr > 0:
                track.hypotheses = [b, a]
                if track.still is not None:
                    track.still.reverse()
                track.llr = -track.llr
            track.resolved = True
        if track.resolved:
            # hysteresis: the settled side's lead in the filters' part of the ratio (all of
            # it unless still_side_s adds its part, which is not a sum) is capped, so that a
            # turn reverses it
            a, b = track.hypotheses
            if b.log_likelihood - a.log_likelihood < -threshold:
                b.log_likelihood = a.log_likelihood - threshold
                if self._still_leak is None:
                    track.llr = -threshold
        track.hits += 1
        track.last_update_frame = self._frame
        track.active = True
        return reported

    def _still_update(self, track: _TrackState, paired: tuple[float, float],
                      variance: float, association: float) -> None:
        """Add one measurement to each side's still-source fit (``still_side_s``):
        ``paired`` are the two sides' innovations (:meth:`_paired_innovations`), before
        their filters' updates, and ``association`` the likelier side's probability that
        the measurement is the source's."""
        leak = self._still_leak
        # weighted by its precision against a peak of height 0.3 ahead: weak peaks count less
        weight = association * self._still_unit / variance
        if track.still is None:
            track.still = [[0.0, 0.0, 0.0, 0.0, None], [0.0, 0.0, 0.0, 0.0, None]]
        for sums, hypothesis, innovation in zip(track.still, track.hypotheses, paired):
            candidate = hypothesis.azimuth + innovation
            if sums[4] is None:
                sums[4] = candidate
            offset = bm.wrap_angle_float(candidate - sums[4])
            sums[0] = leak * sums[0] + weight
            sums[1] = leak * sums[1] + weight * offset
            sums[2] = leak * sums[2] + weight * offset * offset
            sums[3] = leak * sums[3] + weight * variance

    def _still_llr(self, track: _TrackState) -> float:
        """The still-source evidence for the other side over the reported one,
        ``(W / 2) log(v_reported / v_other)``; 0 until both fits have weight."""
        if track.still is None:
            return 0.0
        (w_a, s1_a, s2_a, sr_a, _), (w_b, s1_b, s2_b, _, _) = track.still
        if w_a < self._still_min_weight or w_b < self._still_min_weight:
            return 0.0
        floor = sr_a / w_a  # the weighted mean measurement variance
        v_a = max(s2_a / w_a - (s1_a / w_a) ** 2, 0.0) + floor
        v_b = max(s2_b / w_b - (s1_b / w_b) ** 2, 0.0) + floor
        return 0.5 * w_a * math.log(v_a / v_b)

    def _manage(self) -> None:
        cfg = self.config
        kept = []
        max_silent = cfg.max_silence_s / cfg.frame_s
        for track in self._tracks:
            age = self._frame - track.born_frame
            if track.id == 0:
                if track.hits >= cfg.confirm_hits:
                    track.id = self._next_id
                    self._next_id += 1
                elif age >= cfg.confirm_window or self._frame - track.last_update_frame >= 2:
                    continue
            elif self._frame - track.last_update_frame > max_silent:
                continue
            kept.append(track)
        # merge confirmed tracks that have converged onto one source: the confirmed come
        # first, oldest first, and each is compared with the azimuths of those kept before it
        kept.sort(key=lambda track: (track.id == 0, track.born_frame))
        self._tracks, confirmed = [], []
        merge_distance = cfg.merge_distance
        for track in kept:
            if track.id:
                azimuth = track.hypotheses[0].azimuth
                image = (track.hypotheses[1].azimuth
                         if cfg.merge_mirrors and not track.resolved else None)
                for other in confirmed:
                    if abs(bm.wrap_angle_float(azimuth - other)) < merge_distance:
                        break           # converged onto an older track: merged into it
                    if image is not None and \
                            abs(bm.wrap_angle_float(image - other)) < merge_distance:
                        break           # the older track's source, heard at its image
                else:
                    confirmed.append(azimuth)
                    self._tracks.append(track)
                continue
            self._tracks.append(track)

    def tracks(self) -> tuple[Track, ...]:
        """The confirmed tracks now, by id."""
        dt = self.config.frame_s
        out = []
        for track in sorted([t for t in self._tracks if t.id], key=attrgetter("id")):
            reported, other = track.hypotheses
            # the fields in order (id, azimuth_world, variance, rate, active,
            # front_back_resolved, age_s, silent_s, mirror_world, elevation): a frozen
            # dataclass takes positional arguments faster than keywords
            out.append(Track(track.id, bm.wrap_angle_float(reported.azimuth), reported.p00,
                             reported.rate, track.active, track.resolved,
                             (self._frame - track.born_frame) * dt,
                             (self._frame - track.last_update_frame) * dt,
                             bm.wrap_angle_float(other.azimuth) if not track.resolved else math.nan,
                             math.acos(track.cone)))
        return tuple(out)


class LocalisationExpert:
    """The localisation expert: ear signals and head yaw in, tracked world azimuths out.

    Parameters
    ----------
    config : LocaliserConfig, optional
    tracker : TrackerConfig, optional
        Both with the same ``frame_s``: the tracker advances by one frame per call.

    Raises
    ------
    ValueError
        When the two configurations' frame lengths differ.

    Examples
    --------
    Once per 20 ms frame, with the ear signals ``(2, n)`` and the head yaw (radians)::

        expert = LocalisationExpert(LocaliserConfig(fs=16000.0))
        frame = expert.process(ear_signals, head_yaw)
        for track in frame.tracks:
            track.id, track.azimuth_world, track.variance, track.active
    """

    def __init__(self, config: LocaliserConfig | None = None, tracker: TrackerConfig | None = None):
        self.config = config if config is not None else LocaliserConfig()
        self.cues = CueEstimator(self.config)
        self.tracker = AzimuthTracker(tracker, self.config.head_radius_m,
                                      self.config.speed_of_sound_m_s, self.config.itd_model)
        if self.tracker.config.frame_s != self.config.frame_s:
            raise ValueError(f"LocaliserConfig.frame_s ({self.config.frame_s} s) and "
                             f"TrackerConfig.frame_s ({self.tracker.config.frame_s} s) differ")
        self._frame_samples = round(self.config.fs * self.config.frame_s)

    @classmethod
    def with_options(cls, config: LocaliserConfig | None, tracker: TrackerConfig | None, *,
                     fs: float, frame_s: float) -> LocalisationExpert:
        """An expert with the options of ``config`` and ``tracker`` (their defaults for
        ``None``) at the caller's sampling rate ``fs`` and frame length ``frame_s``, which
        replace theirs: how a simulation gives the expert a user's options."""
        return cls(replace(config or LocaliserConfig(), fs=fs, frame_s=frame_s),
                   replace(tracker or TrackerConfig(), frame_s=frame_s))

    def process(self, ear_signals, head_yaw: float) -> LocalisationFrame:
        """Estimate and track the sources of one frame.

        Parameters
        ----------
        ear_signals : array_like
            Pressure at the ears, pascals, shape ``(2, n)``, index 0 the left ear, ``n =
            fs frame_s`` of the configuration (one frame: the tracker's clock counts calls).
        head_yaw : float
            Head yaw during the frame, world radians (see
            :func:`robot.binaural_model.head_yaw_from_rotation`).

        Returns
        -------
        LocalisationFrame

        Raises
        ------
        ValueError
            On bad ear signals (see :meth:`CueEstimator.estimate`), a frame of another
            length than ``fs frame_s`` (another sampling rate or frame length than the
            configuration's), or a yaw that is not a finite number.
        """
        if not _is_number(head_yaw) or not math.isfinite(head_yaw):
            raise ValueError(f"head_yaw must be a finite number of radians, got {head_yaw!r}")
        shape = np.shape(ear_signals)    # other shapes: the estimator says what is wrong
        if len(shape) == 2 and shape[1] != self._frame_samples:
            raise ValueError(f"ear_signals has {shape[1]} samples per ear; a frame of "
                             f"{self.config.frame_s} s at {self.config.fs:g} Hz has "
                             f"{self._frame_samples} (another sampling rate or frame length "
                             "than LocaliserConfig's?)")
        estimate = self.cues.estimate(ear_signals, float(head_yaw))
        lateral, strength = estimate.lateral, estimate.strength
        if lateral.size == 1 and math.isfinite(estimate.lateral_ild) \
                and abs(estimate.lateral_ild) > _CONTRADICTION_RAD \
                and abs(lateral[0]) > _CONTRADICTION_RAD \
                and np.sign(estimate.lateral_ild) != np.sign(lateral[0]):
            # the level difference contradicts the time difference: a spurious peak
            lateral, strength = lateral[:0], strength[:0]
        tracks = self.tracker.update(lateral, strength, estimate.head_yaw)
        return LocalisationFrame(tracks, estimate)
