"""Binaural synthesis, frame by frame, from the head's microphone poses.

Each 20 ms frame, :class:`BinauralRenderer` turns the sound pressure that every source emits
at 1 m into the pressure at the two ears, from where the sources and the microphones are
*now* (arrays the PyBullet head provides: ``microphone_positions_world()`` and
``head_pose_world()``). Per source and ear:

1. a propagation delay ``r / c`` plus the ear's share of the interaural time difference
   (Woodworth's spherical head, or Kuhn's low-frequency formula), read from the source's
   emission history by third-order Lagrange interpolation; the delay moves linearly from
   its value at the end of the previous frame to its value now, sample by sample;
2. the ``1 / r`` spreading loss, interpolated the same way;
3. Brown & Duda's head-shadow filter for the ear's angle of incidence, as a linear-phase
   FIR (the magnitude of the model; the ITD is carried by the delay alone, so that the
   localisation expert inverts exactly the model used here); the taps move linearly from
   the previous frame's filter to this frame's across the frame (one overlap-save FFT
   block per frame, filter states carried between frames);
4. an optional diffuse background noise with the interaural coherence of a spherically
   isotropic field, at a set SNR.

Head turns and moving sources therefore change the cues continuously, without clicks.

Known limit: third-order Lagrange interpolation is a low-pass filter whose loss depends
on the fractional part of the delay, worst at one half: up to 0.07 dB at ``fs / 8``,
0.36 dB at ``3 fs / 16``, 1.1 dB at ``fs / 4``, 2.5 dB at ``5 fs / 16`` and 5.3 dB at
``3 fs / 8`` (at 16 kHz: 2, 3, 4, 5 and 6 kHz), with phase-delay errors up to 0.006
samples at ``3 fs / 16`` and 0.018 at ``fs / 4``. The fractional parts differ between the
ears and change as the head or a source moves, so above ``fs / 4`` the ears' levels and
phases carry a small error of their own. At 16 kHz with the head shadow off, a white
source 2 m away is 1.5 dB below its free-field level at both ears straight ahead, and 0.3
and 2.0 dB below it at the two ears at 90° (a level difference of 1.7 dB that the
spherical head does not make); against the diffuse noise a broadband source's SNR is
lower than set by as much. A talker's energy lies mostly below 1 kHz. Render at 32 kHz or
more where the top octave matters; the localisation expert's default band is fitted to
rates below 16 kHz (:class:`robot.localisation.LocaliserConfig`).

Known errors, not corrected yet (each correction changes every closed-loop run, so each
waits for a change that measures all of the closed loop's figures again):

- When a frame's delays move, its reads share one window while the fractional delays
  stay in [-0.5, 1.5), where the interpolator is off its central interval (at ``fs/4``
  +0.68 dB and 0.10 samples of phase delay at the interval's ends); as the whole-sample
  part of a delay moves by one between frames, the same read point jumps from an
  off-centre interpolator to a centred one. A 4 kHz tone at 16 kHz from a source walking
  away at 1.05 m/s steps by up to 1.7 dB at frame boundaries (1.1 dB on average), and by
  up to 0.35 and 0.69 dB from a still source while the head turns at 90 and 200°/s;
  within frames by 0.04 dB. Reading per sample whenever the fractional delays leave
  [0, 1) removes the steps (0.04 dB); tried on the closed loop's 250 seeded runs of the
  fire scenario, it changed the fire turn of 9 of them (181 in time against 182).
- The 16 kHz head-shadow filter's 33 taps leave it up to 0.7 dB off the model at the
  lowest frequencies (:attr:`BinauralConfig.shadow_taps`), and the 65 taps of the noise's
  coherence filters realise a coherence of 0.97 near 0 Hz where the field's is 1.
- :mod:`sim.cosim` places an absent object's source 3 m ahead of the head; on the frame
  it appears and sounds, its delay moves from there to its place across the frame, so
  that frame's ITD is swept (0.51 ms by cross-correlation for a source at 90°, whose ITD
  is 0.66 ms from the next frame on).

Optionally a measured HRIR set read from a SOFA file (:class:`SofaHead`, the ``sofa`` extra)
replaces the spherical head.

All the spherical-head formulas come from :mod:`robot.binaural_model`, which the
localisation expert inverts: one implementation for both.

References
----------
.. [1] R. S. Woodworth, *Experimental Psychology*. New York: Holt, 1938.
.. [2] G. F. Kuhn, "Model for the interaural time differences in the azimuthal plane,"
   *J. Acoust. Soc. Am.* 62(1), 157-167, 1977.
.. [3] C. P. Brown and R. O. Duda, "A structural model for binaural sound synthesis,"
   *IEEE Trans. Speech Audio Process.* 6(5), 476-488, 1998.
.. [4] T. I. Laakso, V. Valimaki, M. Karjalainen and U. K. Laine, "Splitting the unit
   delay," *IEEE Signal Process. Mag.* 13(1), 30-60, 1996 (Lagrange fractional delay).
.. [5] E. A. P. Habets and S. Gannot, "Generating sensor signals in isotropic noise
   fields," *J. Acoust. Soc. Am.* 122(6), 3464-3470, 2007 (coherent diffuse noise).
"""

from __future__ import annotations

import abc
import functools
import io
import math
import os
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from scipy.io import wavfile

from robot import binaural_model as bm
from robot import fft
from robot.checks import all_finite as _all_finite
from robot.checks import is_number as _is_number
from sim.outputs import atomic_write_bytes
from sim.sources import check_sampling_rate, db_spl_to_pa

#: Head-shadow FIR taps up to 16 kHz (:attr:`BinauralConfig.effective_shadow_taps`).
_SHADOW_TAPS_AT_16K = 33


def taps_spanning(taps_at_16k: int, fs: float) -> int:
    """An odd FIR length: ``taps_at_16k`` up to 16 kHz, above it the fewest odd taps
    spanning at least as long (a filter's low-frequency accuracy follows its length in
    time)."""
    if fs <= 16000.0:
        return int(taps_at_16k)
    taps = int(math.ceil(taps_at_16k * fs / 16000.0 - 1e-9))
    return taps if taps % 2 else taps + 1


@dataclass(frozen=True)
class BinauralConfig:
    """Configuration of the binaural synthesis.

    Attributes
    ----------
    fs : float
        Sampling rate, Hz, at least 8000.
    frame_s : float
        Frame length, seconds, in (0, 1]; ``fs * frame_s`` must be a whole number of samples.
    head_radius_m : float
        Radius ``a`` of the spherical head, metres, in [0.03, 0.3].
    speed_of_sound_m_s : float
        ``c``, m/s, in [200, 2000].
    itd_model : str
        ``"woodworth"`` (broadband, Woodworth 1938) or ``"kuhn"`` (low-frequency, Kuhn 1977).
    head_shadow : bool
        Apply Brown & Duda's head-shadow filter (the ILD); ``False`` leaves only delays and
        ``1 / r``.
    shadow_taps : int or None
        Length of the linear-phase head-shadow FIR, odd, in [9, 511]. ``None`` (default):
        :attr:`effective_shadow_taps`, 33 up to 16 kHz and as many as span the same
        2.06 ms above it (67 at 32 kHz, 99 at 48 kHz): a filter as short in time at a
        higher rate smears the shelf of the shadow further down in frequency (33 taps at
        48 kHz gave a 100 Hz tone from 90° an ILD of 4.1 dB, where the model's is 0.1).
        Even at 16 kHz the 33 taps leave the filter up to 0.7 dB off the model at the
        lowest frequencies (the facing ear; 0.3 dB in the deepest shadow): 129 taps bring
        that under 0.1 dB.
    snr_db : float or None
        Diffuse background noise ``snr_db`` below ``snr_reference_db_spl`` at each ear;
        ``None`` for none.
    snr_reference_db_spl : float
        The signal level the SNR is relative to, dB SPL at the head (for one source of
        level ``L`` at 1 m and distance ``r``: ``L - 20 log10 r``).
    max_distance_m : float
        Farthest source distance the delay lines hold, metres.
    """

    fs: float = 16000.0
    frame_s: float = 0.02
    head_radius_m: float = bm.HEAD_RADIUS_M
    speed_of_sound_m_s: float = bm.SPEED_OF_SOUND_M_S
    itd_model: str = "woodworth"
    head_shadow: bool = True
    shadow_taps: int | None = None
    snr_db: float | None = None
    snr_reference_db_spl: float = 60.0
    max_distance_m: float = 20.0

    def __post_init__(self):
        object.__setattr__(self, "fs", check_sampling_rate(self.fs, "fs"))
        if not _is_number(self.frame_s) or not 0.0 < self.frame_s <= 1.0:
            raise ValueError(f"frame_s must be a number of seconds in (0, 1], got {self.frame_s!r}")
        samples = self.fs * self.frame_s
        if abs(samples - round(samples)) > 1e-6:
            raise ValueError(f"frame_s * fs must be a whole number of samples, got {samples!r}")
        if not _is_number(self.head_radius_m) or not 0.03 <= self.head_radius_m <= 0.3:
            raise ValueError(f"head_radius_m must be in [0.03, 0.3] m, got {self.head_radius_m!r}")
        if not _is_number(self.speed_of_sound_m_s) or not 200.0 <= self.speed_of_sound_m_s <= 2000:
            raise ValueError("speed_of_sound_m_s must be in [200, 2000] m/s, "
                             f"got {self.speed_of_sound_m_s!r}")
        if self.itd_model not in bm.ITD_MODELS:
            raise ValueError(f"itd_model must be one of {bm.ITD_MODELS}, got {self.itd_model!r}")
        if not isinstance(self.head_shadow, bool):
            raise ValueError(f"head_shadow must be true or false, got {self.head_shadow!r}")
        if self.shadow_taps is not None and (
                isinstance(self.shadow_taps, bool)
                or not isinstance(self.shadow_taps, (int, np.integer))
                or not 9 <= self.shadow_taps <= 511 or self.shadow_taps % 2 == 0):
            raise ValueError("shadow_taps must be an odd integer in [9, 511] or None, "
                             f"got {self.shadow_taps!r}")
        if self.snr_db is not None and (not _is_number(self.snr_db) or not math.isfinite(self.snr_db)):
            raise ValueError(f"snr_db must be a finite number of dB or None, got {self.snr_db!r}")
        if not _is_number(self.snr_reference_db_spl) or not -20 <= self.snr_reference_db_spl <= 160:
            raise ValueError("snr_reference_db_spl must be in [-20, 160] dB SPL, "
                             f"got {self.snr_reference_db_spl!r}")
        if not _is_number(self.max_distance_m) or not 2 * self.head_radius_m < self.max_distance_m <= 1000:
            raise ValueError("max_distance_m must be in (2 head_radius_m, 1000] m, "
                             f"got {self.max_distance_m!r}")

    @property
    def frame_samples(self) -> int:
        """Samples per frame."""
        return int(round(self.fs * self.frame_s))

    @property
    def effective_shadow_taps(self) -> int:
        """:attr:`shadow_taps`, or for ``None`` 33 taps up to 16 kHz and the same time span
        above it."""
        if self.shadow_taps is not None:
            return int(self.shadow_taps)
        return taps_spanning(_SHADOW_TAPS_AT_16K, self.fs)


class SourceGeometry(NamedTuple):
    """Where the sources are relative to the head (one frame).

    Attributes
    ----------
    distance : np.ndarray
        Distance from the head centre (midpoint of the microphones), metres, shape ``(S,)``.
    lateral : np.ndarray
        Lateral angle, radians, ``(S,)``, + towards the left ear.
    incidence : np.ndarray
        Angle of incidence at the left and right ears, radians, ``(S, 2)``.
    direction_head : np.ndarray
        Unit direction of each source in head coordinates (x forward, y left, z up),
        ``(S, 3)``.
    """

    distance: np.ndarray
    lateral: np.ndarray
    incidence: np.ndarray
    direction_head: np.ndarray


def _as_array(value, shape: tuple, name: str) -> np.ndarray:
    array = np.asarray(value, dtype=float)
    if array.shape != shape:
        raise ValueError(f"{name} must have shape {shape}, got {array.shape}")
    if not _all_finite(array):
        raise ValueError(f"{name} contains NaN or infinite values")
    return array


def source_geometry(source_positions_world, mic_positions_world, head_rotation,
                    head_radius_m: float = bm.HEAD_RADIUS_M) -> SourceGeometry:
    """Distance and direction of each source relative to the head.

    Parameters
    ----------
    source_positions_world : array_like
        Source positions, metres, world frame, shape ``(S, 3)``.
    mic_positions_world : array_like
        Microphone positions, metres, shape ``(2, 3)``, index 0 the left ear.
    head_rotation : array_like
        Head-to-world rotation matrix, shape ``(3, 3)``.
    head_radius_m : float
        A source closer than this to the head centre is inside the head: ``ValueError``.

    Returns
    -------
    SourceGeometry

    Notes
    -----
    The head centre is the midpoint of the microphones and the interaural axis points from
    the right to the left microphone; ``sin(lateral) = u . e`` with ``u`` the unit
    direction to the source and ``e`` the interaural axis, and the incidence at the left
    ear is ``arccos(u . e)``, at the right ``pi - arccos(u . e)``.
    """
    mics = _as_array(mic_positions_world, (2, 3), "mic_positions_world")
    rotation = _as_array(head_rotation, (3, 3), "head_rotation")
    sources = np.asarray(source_positions_world, dtype=float)
    if sources.ndim != 2 or sources.shape[1] != 3:
        raise ValueError(f"source_positions_world must have shape (S, 3), got {sources.shape}")
    if not _all_finite(sources):
        raise ValueError("source_positions_world contains NaN or infinite values")
    centre = (mics[0] + mics[1]) / 2.0
    axis = mics[0] - mics[1]
    span = math.sqrt(axis.dot(axis))  # |e|, as np.linalg.norm computes it
    if span <= 0.0:
        raise ValueError("mic_positions_world: the two microphones coincide")
    axis = axis / span
    offset = sources - centre
    # r = sqrt(sum_i offset_i^2), as np.linalg.norm(offset, axis=1) computes it
    distance = np.sqrt(np.add.reduce(offset * offset, axis=1))
    if distance.size and np.minimum.reduce(distance) <= head_radius_m:
        i = int(np.flatnonzero(distance <= head_radius_m)[0])
        raise ValueError(f"source_positions_world[{i}] is inside the head: {distance[i]:.4f} m "
                         f"from its centre, radius {head_radius_m} m")
    direction = offset / distance[:, None]
    cos_left = np.minimum(np.maximum(direction @ axis, -1.0), 1.0)
    lateral = np.arcsin(cos_left)  # sin(lateral) = u . e
    incidence = np.empty((cos_left.size, 2))
    incidence[:, 0] = np.arccos(cos_left)  # cos(incidence_L) = u . e
    incidence[:, 1] = np.pi - incidence[:, 0]
    return SourceGeometry(distance, lateral, incidence, direction @ rotation)


def yaw_head_pose(yaw: float, position=(0.0, 0.0, 0.0),
                  ear_offset_m: float = bm.HEAD_RADIUS_M) -> tuple[np.ndarray, np.ndarray]:
    """Microphone positions and rotation of a head that only turns in yaw (pure geometry).

    Parameters
    ----------
    yaw : float
        Head yaw, radians, counter-clockwise from world +x.
    position : array_like
        Head centre, metres, shape ``(3,)``.
    ear_offset_m : float
        Microphones at ``+-ear_offset_m`` on the head's y axis, metres.

    Returns
    -------
    mic_positions_world : np.ndarray
        Shape ``(2, 3)``, metres, index 0 the left ear.
    rotation : np.ndarray
        Head-to-world rotation ``Rz(yaw)``, shape ``(3, 3)``.
    """
    c, s = math.cos(yaw), math.sin(yaw)
    rotation = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    centre = np.asarray(position, dtype=float)
    left = rotation[:, 1] * ear_offset_m
    return np.stack([centre + left, centre - left]), rotation


class HeadModel(abc.ABC):
    """How a head turns source geometry into per-ear delays and filters.

    A head model provides ``taps`` (FIR length), ``latency_samples`` (the constant delay it
    adds) and :meth:`cues`.
    """

    taps: int
    latency_samples: float

    @abc.abstractmethod
    def cues(self, geometry: SourceGeometry, n_fft: int) -> tuple[np.ndarray, np.ndarray]:
        """Per-ear delays (seconds, ``(S, 2)``) and FIR spectra (``(S, 2, n_fft//2+1)``)."""


@functools.lru_cache(maxsize=16)
def _shadow_table(fs: float, taps: int, radius: float, speed_of_sound: float, head_shadow: bool,
                  n_alpha: int, n_fft: int) -> np.ndarray:
    """Spectra (``n_fft``-point rfft) of linear-phase head-shadow FIRs for ``n_alpha`` values
    of alpha in ``[alpha_min, 2]``: shape ``(n_alpha, n_fft//2+1)``, delay ``(taps-1)/2``."""
    alpha = np.linspace(bm.ALPHA_MIN, 2.0, n_alpha)
    n_design = 8 * taps
    freqs = np.fft.rfftfreq(n_design, 1.0 / fs)
    if head_shadow:
        gain = bm.head_shadow_gain(freqs, alpha, radius, speed_of_sound)
    else:
        gain = np.ones((alpha.size, freqs.size))
    zero_phase = np.fft.irfft(gain, n_design, axis=-1)
    fir = np.roll(zero_phase, (taps - 1) // 2, axis=-1)[:, :taps] * np.hanning(taps + 2)[1:-1]
    table = np.fft.rfft(fir, n_fft, axis=-1)
    table.setflags(write=False)
    return table


class SphericalHead(HeadModel):
    """Woodworth (or Kuhn) ITD and Brown & Duda head shadow on a rigid sphere.

    Parameters
    ----------
    config : BinauralConfig

    Notes
    -----
    The head-shadow filter is the magnitude ``|H(omega, theta)|`` of Brown & Duda's Eq. (2)
    (time constant ``a / (2 c)``), made a linear-phase FIR of ``config.effective_shadow_taps`` taps by
    frequency sampling and a Hann window, tabulated over ``alpha`` in ``[alpha_min, 2]``
    (1024 values) and linearly interpolated in between.

    References
    ----------
    Woodworth (1938); Kuhn (1977); Brown & Duda (1998), Eqs. (2)-(3).
    """

    _N_ALPHA = 1024

    def __init__(self, config: BinauralConfig):
        self.config = config
        self.taps = config.effective_shadow_taps
        self.half = (self.taps - 1) // 2
        # shift all delays so that the leading ear's delay stays >= 2 samples near the head
        self.lead_samples = math.ceil(bm.max_itd(config.itd_model, config.head_radius_m,
                                                 config.speed_of_sound_m_s) / 2 * config.fs) + 2
        self.latency_samples = float(self.lead_samples + self.half)
        self._tables: dict[int, np.ndarray] = {}

    def _table(self, n_fft: int) -> np.ndarray:
        table = self._tables.get(n_fft)
        if table is None:
            cfg = self.config
            table = _shadow_table(cfg.fs, self.taps, cfg.head_radius_m, cfg.speed_of_sound_m_s,
                                  cfg.head_shadow, self._N_ALPHA, n_fft)
            self._tables[n_fft] = table
        return table

    def cues(self, geometry: SourceGeometry, n_fft: int) -> tuple[np.ndarray, np.ndarray]:
        cfg = self.config
        itd = bm.itd(geometry.lateral, cfg.itd_model, cfg.head_radius_m, cfg.speed_of_sound_m_s)
        alpha = bm.head_shadow_alpha(geometry.incidence)
        # per source and ear in Python floats (a few values: numpy's call overhead would
        # dominate), by the same operations as on arrays
        lead_s = self.lead_samples / cfg.fs
        top = self._N_ALPHA - 2
        delays, low, frac = [], [], []
        for distance, tau, ears in zip(geometry.distance.tolist(), itd.tolist(), alpha.tolist()):
            travel = distance / cfg.speed_of_sound_m_s + lead_s
            # t_left = r/c - ITD/2, t_right = r/c + ITD/2
            delays.append((travel - tau / 2, travel + tau / 2))
            for value in ears:
                # table position of alpha on the grid [alpha_min, 2] of N_alpha values
                position = (value - bm.ALPHA_MIN) / (2.0 - bm.ALPHA_MIN) * (self._N_ALPHA - 1)
                k = min(max(math.floor(position), 0), top)
                low.append(k)
                frac.append(position - k)
        n_sources = len(delays)
        low = np.array(low, dtype=np.intp).reshape(n_sources, 2)
        frac = np.array(frac).reshape(n_sources, 2, 1)
        table = self._table(n_fft)
        spectra = (1.0 - frac) * table[low] + frac * table[low + 1]
        return np.array(delays).reshape(n_sources, 2), spectra


class SofaHead(HeadModel):
    """Measured head-related impulse responses from a SOFA file (the ``sofa`` extra).

    Each frame, every source is rendered through the HRIR pair measured nearest to its
    direction in head coordinates (largest dot product); the filter cross-fades from the
    previous frame's pair across the frame. The propagation delay ``r / c`` and ``1 / r``
    are added; the measurement distance of the file is not compensated.

    Parameters
    ----------
    path : str or os.PathLike
        A SOFA file of convention ``SimpleFreeFieldHRIR`` (receiver 0 the left ear).
    config : BinauralConfig
        Its ``fs`` must equal the file's sampling rate.

    Raises
    ------
    ImportError
        When ``sofar`` is not installed (``pip install 'dwmod[sofa]'``).
    ValueError
        When the file's sampling rate, receivers or positions do not fit.

    References
    ----------
    AES69-2022, AES standard for file exchange - Spatial acoustic data file format (SOFA).
    """

    def __init__(self, path: str | os.PathLike, config: BinauralConfig):
        try:
            import sofar
        except ImportError as error:
            raise ImportError("reading SOFA HRIR files needs the 'sofa' extra: "
                              "pip install 'dwmod[sofa]'") from error
        self.config = config
        sofa = sofar.read_sofa(os.fspath(path), verbose=False)
        fs_file = float(np.asarray(sofa.Data_SamplingRate).ravel()[0])
        if abs(fs_file - config.fs) > 1e-6:
            raise ValueError(f"SOFA file {path}: sampling rate {fs_file} Hz differs from "
                             f"fs = {config.fs} Hz")
        ir = np.asarray(sofa.Data_IR, dtype=float)
        if ir.ndim != 3 or ir.shape[1] != 2:
            raise ValueError(f"SOFA file {path}: Data_IR must have shape (M, 2, N), got {ir.shape}")
        positions = np.atleast_2d(np.asarray(sofa.SourcePosition, dtype=float))
        kind = str(getattr(sofa, "SourcePosition_Type", "spherical")).lower()
        if kind.startswith("cartesian"):
            directions = positions / np.linalg.norm(positions, axis=1, keepdims=True)
        else:
            azimuth, elevation = np.deg2rad(positions[:, 0]), np.deg2rad(positions[:, 1])
            directions = np.stack([np.cos(elevation) * np.cos(azimuth),
                                   np.cos(elevation) * np.sin(azimuth), np.sin(elevation)], axis=1)
        if directions.shape[0] != ir.shape[0]:
            raise ValueError(f"SOFA file {path}: {directions.shape[0]} source positions for "
                             f"{ir.shape[0]} impulse responses")
        self.directions = directions
        self.hrir = ir
        self.taps = ir.shape[2]
        self.lead_samples = 2
        self.latency_samples = float(self.lead_samples)
        self._tables: dict[int, np.ndarray] = {}

    def cues(self, geometry: SourceGeometry, n_fft: int) -> tuple[np.ndarray, np.ndarray]:
        cfg = self.config
        table = self._tables.get(n_fft)
        if table is None:
            table = np.fft.rfft(self.hrir, n_fft, axis=-1)
            self._tables[n_fft] = table
        nearest = np.argmax(geometry.direction_head @ self.directions.T, axis=1)
        travel = geometry.distance / cfg.speed_of_sound_m_s + self.lead_samples / cfg.fs
        return np.repeat(travel[:, None], 2, axis=1), table[nearest]


class _DelayRead(NamedTuple):
    """How one frame reads the delay lines (:meth:`BinauralRenderer._read_plan`).

    ``contiguous``: ``index`` holds flat indices of windows of ``n + 3`` samples,
    ``(S, 2, n + 3)``; otherwise the sample ``x_0`` read at each output sample,
    ``(S, 2, n)``. ``mu`` is the fractional delay, ``(S, 2, 1)`` or ``(S, 2, n)``, with
    ``mu + 1``, ``mu - 1``, ``mu - 2`` and the Lagrange products
    ``p = mu (mu - 1)``, ``q = (mu + 1)(mu - 2)``.
    """

    contiguous: bool
    index: np.ndarray
    mu: np.ndarray
    mu_plus_1: np.ndarray
    mu_minus_1: np.ndarray
    mu_minus_2: np.ndarray
    p: np.ndarray
    q: np.ndarray


class BinauralRenderer:
    """Frame-by-frame binaural synthesis of ``n_sources`` sources at the two ears.

    Parameters
    ----------
    n_sources : int
        Number of sources rendered (fixed for the renderer's life; silence one with
        ``active``).
    config : BinauralConfig
    rng : np.random.Generator
        Stream of the diffuse background noise.
    head : HeadModel, optional
        :class:`SphericalHead` (default) or :class:`SofaHead`.

    Notes
    -----
    Per frame and per source: the emitted signal (gated by ``active``, ramped linearly
    across a frame when it changes) is appended to a delay line; each ear reads it at
    ``n - d(n) fs`` with ``d(n)`` moving linearly across the frame from the previous
    frame's delay to this one's, by third-order Lagrange interpolation
    ``y = sum_k h_k(mu) x[i + k]``, ``k = -1..2``; the ``1 / r`` gain moves the same way;
    then the head filter ``y = (1 - w) h_prev * x + w h_now * x``, ``w = (j + 1) / n``, is
    applied in one overlap-save FFT block, the last ``taps - 1`` input samples being
    carried to the next frame. The output lags the physical arrival by
    ``latency_s`` (the same for both ears).

    References
    ----------
    Woodworth (1938); Brown & Duda (1998); Laakso et al. (1996); Habets & Gannot (2007).
    """

    #: Taps of the diffuse noise's coherence filters up to 16 kHz; the same time span above
    #: it (:func:`taps_spanning`): as few taps at 48 kHz realised a coherence of 0.74 at
    #: 0 Hz where it is 1 (0.97 at 16 kHz).
    _NOISE_TAPS = 65

    def __init__(self, n_sources: int, config: BinauralConfig | None = None,
                 rng: np.random.Generator | None = None, head: HeadModel | None = None):
        if isinstance(n_sources, bool) or not isinstance(n_sources, (int, np.integer)) \
                or n_sources < 0:
            raise ValueError(f"n_sources must be a non-negative integer, got {n_sources!r}")
        self.config = config if config is not None else BinauralConfig()
        if self.config.snr_db is not None and not isinstance(rng, np.random.Generator):
            raise ValueError("rng must be a numpy.random.Generator when snr_db is set")
        self.rng = rng
        self.n_sources = int(n_sources)
        self.head = head if head is not None else SphericalHead(self.config)
        cfg = self.config
        self._max_delay = int(math.ceil((cfg.max_distance_m / cfg.speed_of_sound_m_s)
                                        * cfg.fs + 2 * self.head.latency_samples)) + 4
        self._history = np.zeros((self.n_sources, self._max_delay))
        self._noise_taps = taps_spanning(self._NOISE_TAPS, cfg.fs)
        self._context_length = max(self.head.taps, self._noise_taps) - 1
        n_rows = 2 * self.n_sources + (2 if self.config.snr_db is not None else 0)
        self._context = np.zeros((n_rows, self._context_length))
        self._ramps: dict[int, np.ndarray] = {}
        self._all_active = np.ones(self.n_sources)
        self._all_active.setflags(write=False)
        self._window_indices: dict[tuple[int, int], np.ndarray] = {}
        # the sources heard, their block rows and indices, per pattern (see _selection)
        self._selections: dict[tuple[bytes, int], tuple[int, np.ndarray, np.ndarray]] = {}
        # the read plan of the last still frame, with the delays and line shape it is for
        self._still_read: tuple | None = None
        self._previous: tuple | None = None  # geometry, gate and cues at the last frame's end
        self._previous_where: tuple | None = None  # the poses they were computed from
        self._noise_context: np.ndarray | None = None
        self._noise_filters: dict[int, np.ndarray] = {}

    @property
    def latency_s(self) -> float:
        """Constant output latency added by the renderer, seconds (both ears alike)."""
        return self.head.latency_samples / self.config.fs

    def _noise_spectra(self, n_fft: int) -> np.ndarray:
        """FIR spectra of the coherent-noise mixing, shape ``(3, n_fft//2+1)``, scaled to the
        noise level: left ``h_1``, right ``h_Gamma`` and ``h_sqrt(1 - Gamma^2)``."""
        spectra = self._noise_filters.get(n_fft)
        if spectra is None:
            cfg = self.config
            taps = self._noise_taps
            n_design = 8 * taps
            freqs = np.fft.rfftfreq(n_design, 1.0 / cfg.fs)
            spacing = 2.0 * cfg.head_radius_m
            # Gamma(f) = sin(2 pi f d / c) / (2 pi f d / c) (spherically isotropic field)
            coherence = np.sinc(2.0 * freqs * spacing / cfg.speed_of_sound_m_s)
            gains = np.stack([np.ones_like(freqs), coherence,
                              np.sqrt(np.clip(1.0 - coherence**2, 0.0, None))])
            firs = np.roll(np.fft.irfft(gains, n_design, axis=-1), taps // 2, axis=-1)[:, :taps]
            firs *= np.hanning(taps + 2)[1:-1]
            level = db_spl_to_pa(cfg.snr_reference_db_spl - cfg.snr_db)
            spectra = level * np.fft.rfft(firs, n_fft, axis=-1)
            self._noise_filters[n_fft] = spectra
        return spectra

    def render_frame(self, source_signals, source_positions_world, mic_positions_world,
                     head_rotation, active=None) -> np.ndarray:
        """Render one frame at the two ears.

        Parameters
        ----------
        source_signals : array_like
            Pressure each source emits, at 1 m, pascals, shape ``(S, n)``.
        source_positions_world : array_like
            Source positions now (end of the frame), metres, shape ``(S, 3)``.
        mic_positions_world : array_like
            Microphone positions now, metres, shape ``(2, 3)``, index 0 the left ear.
        head_rotation : array_like
            Head-to-world rotation matrix now, shape ``(3, 3)``.
        active : array_like of bool, optional
            Which sources sound in this frame, shape ``(S,)``; default all.

        Returns
        -------
        np.ndarray
            Pressure at the ears, pascals, shape ``(2, n)``, index 0 the left ear.

        Raises
        ------
        ValueError
            On wrong shapes, NaN or infinite samples or positions, or a source inside the
            head.
        """
        cfg = self.config
        signals = np.asarray(source_signals, dtype=float)
        if signals.ndim != 2 or signals.shape[0] != self.n_sources or signals.shape[1] < 1:
            raise ValueError(f"source_signals must have shape ({self.n_sources}, n), "
                             f"got {signals.shape}")
        if not _all_finite(signals):
            raise ValueError("source_signals contains NaN or infinite samples")
        n = signals.shape[1]
        if active is None:
            gate = self._all_active
        else:
            gate = np.asarray(active, dtype=bool).astype(float)
            if gate.shape != (self.n_sources,):
                raise ValueError(f"active must have shape ({self.n_sources},), got {gate.shape}")
        positions = np.asarray(source_positions_world, dtype=float)
        if positions.shape != (self.n_sources, 3):
            raise ValueError(f"source_positions_world must have shape ({self.n_sources}, 3), "
                             f"got {positions.shape}")
        context = self._context_length
        n_fft = 1 << int(math.ceil(math.log2(n + context)))
        mics = np.asarray(mic_positions_world, dtype=float)
        rotation = np.asarray(head_rotation, dtype=float)
        where = (positions.tobytes(), mics.shape, mics.tobytes(), rotation.shape,
                 rotation.tobytes(), n_fft)
        if self._previous is not None and where == self._previous_where:
            # sources and head where they were at the last frame's end (a still scene):
            # the same geometry and cues
            geometry, _, _, delays, gains, spectra = self._previous
        else:
            geometry = source_geometry(positions, mics, rotation, cfg.head_radius_m)
            if self.n_sources and np.maximum.reduce(geometry.distance) > cfg.max_distance_m:
                i = int(np.argmax(geometry.distance))
                raise ValueError(f"source_positions_world[{i}] is {geometry.distance[i]:.1f} m "
                                 f"from the head, beyond max_distance_m = {cfg.max_distance_m} m")
            delays_s, spectra = self.head.cues(geometry, n_fft)
            delays = delays_s * cfg.fs
            gains = 1.0 / geometry.distance  # p(r) = p(1 m) / r
        if self._previous is None:
            self._previous = (geometry, gate, n_fft, delays, gains, spectra)
        geometry0, gate0, n_fft0, delays0, gains0, spectra0 = self._previous
        if n_fft0 != n_fft:
            spectra0 = self.head.cues(geometry0, n_fft)[1]
        self._previous = (geometry, gate, n_fft, delays, gains, spectra)
        self._previous_where = where

        ramp = self._ramp(n)  # w_j = (j + 1) / n
        n_channels = 2 * self.n_sources
        n_rows = self._context.shape[0]
        if n_rows == 0:
            return np.zeros((2, n))
        # one block of all channels (each source at each ear, then the white noises), the
        # last input samples of the previous frame in front
        block = np.empty((n_rows, context + n))
        block[:, :context] = self._context
        if self.n_sources:
            # the delay line: the history, then this frame's emitted signal
            line = np.empty((self.n_sources, self._max_delay + n))
            line[:, :self._max_delay] = self._history
            # (S values: lists compare them faster than np.array_equal)
            if gate is gate0 or gate.tolist() == gate0.tolist():
                np.multiply(signals, gate[:, None], out=line[:, self._max_delay:])
            else:
                np.multiply(signals, gate0[:, None] + (gate - gate0)[:, None] * ramp,
                            out=line[:, self._max_delay:])
            self._history = line[:, n:]
            delayed = block[:n_channels, context:].reshape(self.n_sources, 2, n)
            self._delay_lines(line, delays0, delays, ramp, out=delayed)
            delayed *= gains0[:, None, None] if gains is gains0 else \
                gains0[:, None, None] + (gains - gains0)[:, None, None] * ramp
        if cfg.snr_db is not None:
            # the two white noises drawn straight into their rows, one row after the other:
            # the numbers one (2, n) draw gives, without its array and the copy from it
            for row in block[n_channels:, context:]:
                self.rng.standard_normal(out=row)
        self._context = block[:, n:] if context else block[:, :0]
        # the previous filters are the current ones in a still scene: one set, no cross-fade
        same = spectra0 is spectra
        # A source whose two rows are all zero (absent, in a pause, its last sound past
        # the ears and out of the filters' context) adds only zeros to the ears' spectra:
        # its FFT and its products are left out (its delay line and context are kept as
        # ever, above). The sums over the others, in the same order, are the same bits:
        # adding a zero leaves any non-zero sum as it is, and only a sum that is zero
        # could change sign, so a frame with nothing at all to hear, and no noise, is
        # done in full.
        rows, filters0, filters, heard = block, spectra0, spectra, self.n_sources
        if self.n_sources:
            heard, kept_rows, kept_sources = self._selection(self._heard(block[:n_channels]),
                                                             n_rows)
            if heard < self.n_sources and (heard or cfg.snr_db is not None):
                rows = block.take(kept_rows, axis=0)
                filters0 = spectra0.take(kept_sources, axis=0)
                filters = filters0 if same else spectra.take(kept_sources, axis=0)
        # the frame's transforms by scipy's pocketfft (robot.fft): the same transform as
        # numpy's (with numpy 2, the same pocketfft, to the bit), with its plans kept where
        # numpy's computes the twiddle factors anew on every call
        spectrum = fft.rfft(rows, n_fft)
        # (previous/current filters, ear, bin)
        shape = (1 if same else 2, 2, spectrum.shape[1])
        # einsum writes every filter set's sums (no need to clear them first), unless there
        # are no sources to sum
        ears = np.empty(shape, dtype=complex) if heard else np.zeros(shape, dtype=complex)
        if heard:
            per_source = spectrum[:2 * heard].reshape(heard, 2, -1)
            # E_k,e = sum_s X_s,e H_k,s,e for the previous (k = 0) and current (k = 1) filters
            np.einsum("seb,seb->eb", per_source, filters0, out=ears[0])
            if not same:
                np.einsum("seb,seb->eb", per_source, filters, out=ears[1])
        if cfg.snr_db is not None:
            noise = self._noise_spectra(n_fft)
            white = spectrum[2 * heard:]
            # left = h_1 * n_1; right = h_Gamma * n_1 + h_sqrt(1 - Gamma^2) * n_2
            ears[:, 0] += white[0] * noise[0]
            ears[:, 1] += white[0] * noise[1] + white[1] * noise[2]
        filtered = fft.irfft(ears, n_fft)[..., context:context + n]
        if same:
            return filtered[0]
        # y = (1 - w) h_prev * x + w h_now * x
        return filtered[0] + (filtered[1] - filtered[0]) * ramp

    def _heard(self, channels: np.ndarray) -> np.ndarray:
        """Which sources have a sample other than zero in their two rows of the block
        (``channels``, shape ``(2 S, m)``): shape ``(S,)``, bool."""
        # (ndarray.any is this reduction behind a Python wrapper)
        return np.logical_or.reduce(channels.reshape(self.n_sources, -1), axis=1)

    def _selection(self, sounding: np.ndarray, n_rows: int) -> tuple[int, np.ndarray, np.ndarray]:
        """For the sources heard (``sounding``, shape ``(S,)``, bool): how many they are,
        the rows of the block of ``n_rows`` they and the noises take, and their indices.

        Kept per pattern of sources heard: a scene has few (its sources come, go and
        pause), and a lookup costs a fraction of building the index arrays anew.
        """
        key = (sounding.tobytes(), n_rows)
        selection = self._selections.get(key)
        if selection is None:
            sources = np.flatnonzero(sounding)
            rows = np.concatenate([np.stack([2 * sources, 2 * sources + 1], axis=1).ravel(),
                                   np.arange(2 * self.n_sources, n_rows)])
            if len(self._selections) >= 64:  # many sources: keep the memory bounded
                self._selections.clear()
            selection = (int(sources.size), rows, sources)
            self._selections[key] = selection
        return selection

    def _ramp(self, n: int) -> np.ndarray:
        ramp = self._ramps.get(n)
        if ramp is None:
            ramp = np.arange(1, n + 1) / n
            self._ramps[n] = ramp
        return ramp

    def _delay_lines(self, line: np.ndarray, delays0: np.ndarray, delays: np.ndarray,
                     ramp: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """Read every source's delay line at each ear: shape ``(S, 2, n)``, into ``out`` if
        given.

        ``line`` holds the emitted samples, shape ``(S, H + n)``; the delay (samples) moves
        linearly from ``delays0`` to ``delays`` (``(S, 2)``) across the frame.
        """
        n = ramp.size
        if delays is delays0:
            # a still scene reads where the last still frame read: the same plan
            still = self._still_read
            if still is None or still[0] is not delays or still[1] != line.shape:
                still = (delays, line.shape, self._read_plan(delays0, delays, ramp, line.shape[1]))
                self._still_read = still
            plan = still[2]
        else:
            plan = self._read_plan(delays0, delays, ramp, line.shape[1])
        if plan.contiguous:
            window = line.take(plan.index)
            taps = [window[..., k:k + n] for k in range(4)]
        else:
            source = np.arange(self.n_sources)[:, None, None]
            taps = [line[source, plan.index + k] for k in (-1, 0, 1, 2)]
        # Lagrange, order 3, points -1..2: y = p ((mu+1) x_2 - (mu-2) x_-1) / 6
        #     + q ((mu-1) x_0 - mu x_1) / 2, with p = mu (mu-1), q = (mu+1)(mu-2)
        outer = plan.mu_plus_1 * taps[3]
        outer -= plan.mu_minus_2 * taps[0]
        outer *= plan.p
        outer /= 6.0
        inner = plan.mu_minus_1 * taps[1]
        inner -= plan.mu * taps[2]
        inner *= plan.q
        inner /= 2.0
        return np.add(outer, inner, out=out)

    def _read_plan(self, delays0: np.ndarray, delays: np.ndarray, ramp: np.ndarray,
                   length: int) -> _DelayRead:
        """Where a frame reads delay lines of ``length`` samples, and the Lagrange factors of
        its fractional delays (see :meth:`_delay_lines`)."""
        n = ramp.size
        # offset(j) = H - d(j), d(j) = d_prev + (d_now - d_prev) w_j; read at j + offset(j)
        if delays is delays0:  # a still scene: one offset, and one mu, across the frame
            offset = (self._max_delay - delays0)[:, :, None]
            middle = np.floor(offset[:, :, 0])
        else:
            offset = (self._max_delay - delays0)[:, :, None] - (delays - delays0)[:, :, None] * ramp
            middle = np.floor(offset[:, :, n // 2])
        mu = offset - middle[:, :, None]
        contiguous = bool(np.minimum.reduce(mu, axis=None) >= -0.5
                          and np.maximum.reduce(mu, axis=None) < 1.5)
        if contiguous:
            # contiguous reads: one window of n + 3 samples per source and ear, gathered from
            # the flattened lines at s L + start + (0 .. n + 2)
            start = middle.astype(np.intp) - 1
            index = self._window_index(n, length) + start[:, :, None]
        else:
            read = np.arange(n) + offset
            base = np.floor(read)
            mu = read - base
            index = base.astype(np.intp)
        mu_plus_1, mu_minus_1, mu_minus_2 = mu + 1.0, mu - 1.0, mu - 2.0
        return _DelayRead(contiguous, index, mu, mu_plus_1, mu_minus_1, mu_minus_2,
                          mu * mu_minus_1, mu_plus_1 * mu_minus_2)

    def _window_index(self, n: int, length: int) -> np.ndarray:
        """Flat indices ``s length + j``, ``j = 0 .. n + 2``, shape ``(S, 1, n + 3)``."""
        key = (n, length)
        index = self._window_indices.get(key)
        if index is None:
            index = (np.arange(self.n_sources)[:, None, None] * length + np.arange(n + 3))
            self._window_indices[key] = index
        return index


def write_wav(path: str | os.PathLike, signals, fs: float, peak_normalise: bool = False) -> None:
    """Write a binaural run to a WAV file, atomically.

    Parameters
    ----------
    path : str or os.PathLike
        Destination (e.g. ``OutputDir.path("run.wav")``); written through a temporary file
        and ``os.replace`` (:func:`sim.outputs.atomic_write_bytes`).
    signals : array_like
        Ear signals, pascals, shape ``(2, n)``, index 0 the left ear (written as channel 1).
    fs : float
        Sampling rate, Hz.
    peak_normalise : bool
        Scale to a peak of 0.99 (for listening); by default the samples are pascals, as
        32-bit floats.
    """
    fs = check_sampling_rate(fs)
    data = np.asarray(signals, dtype=float)
    if data.ndim != 2 or data.shape[0] != 2:
        raise ValueError(f"signals must have shape (2, n), got {data.shape}")
    if not np.all(np.isfinite(data)):
        raise ValueError("signals contains NaN or infinite samples")
    if peak_normalise:
        peak = float(np.max(np.abs(data))) if data.size else 0.0
        if peak > 0.0:
            data = data * (0.99 / peak)
    buffer = io.BytesIO()
    wavfile.write(buffer, int(round(fs)), np.ascontiguousarray(data.T, dtype=np.float32))
    atomic_write_bytes(path, buffer.getvalue())
