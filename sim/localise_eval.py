"""``dwmod localise-eval``: the localisation-accuracy suite.

Renders short anechoic runs with :class:`sim.binaural.BinauralRenderer` and feeds them to
:class:`robot.localisation.LocalisationExpert`, sweeping

- the azimuth of the (first) source over the full circle (5 degree steps; 30 with
  ``--quick``),
- the SNR of each source against diffuse noise (0, 10, 20, 40 dB),
- 1 to 3 simultaneous broadband sources (the others placed at random azimuths, at least
  20 degrees apart in lateral angle from every other),
- a still head versus a head that makes one 20 degree turn (left or right, alternately, at
  100 degrees/s, starting 0.2 s into the run),

and, as further rows of the same table (same azimuths; 90 degree steps from -165 with
``--quick``),

- speech-like sources (:class:`sim.sources.Talking`): one talker and three talkers at 10
  and 20 dB, still head and turn, 2 s runs (1 s with ``--quick``), each talker starting at
  a random point 0.6-2 s into its speech (:data:`TALKER_START_S`), so that a run may open
  in a phrase, a gap or a pause (the SNR is that of its long-term level, pauses included);
- a synthesis head other than the one the expert inverts (:data:`SYNTHESIS_HEADS`; the
  expert keeps its defaults): a head 8 % larger (``head_radius_m = 1.08 x 0.0875 m``) and
  Kuhn's low-frequency ITD instead of Woodworth's, one broadband source at 0 and 20 dB
  (20 dB only with ``--quick``), still head and turn;

and scores raw per-frame lateral angles (matched to the true ones) and tracked world
azimuths (from 0.5 s on). It prints a table and writes, through :class:`sim.outputs.OutputDir`,
``localisation.json`` (headline numbers and the full table), ``error_vs_azimuth.png`` (with
the mismatched heads' error against azimuth beside the matched one's) and
``front_back_confusion.png``.

Definitions
-----------
- *Lateral error*: ``|theta_est - theta_true|`` of each GCC-PHAT peak matched to a source
  that sounds in the frame (Hungarian assignment), degrees. A source sounds when it emits
  within 20 dB of its long-term level in the frame (:data:`SOUNDING_MARGIN_DB`): a
  broadband noise always does; a talker's pauses and the gaps between its syllables are
  not scored raw, and a peak in them (of the diffuse noise) is matched to no source.
  *Peaks* (``raw_peak_fraction``): the share of the sounding source-frames given a
  matched peak.
- *Tracked error*: ``|wrap(azimuth_track - azimuth_true)|`` of the track matched to each
  source (Hungarian assignment: the most sources with a track within 30 degrees, then the
  least total error), degrees; a source with no track within 30 degrees counts as
  missed, not as an error. Every frame from 0.5 s on is scored, a talker's pauses
  included: the tracker keeps a track through a silence (``TrackerConfig.max_silence_s``),
  so a talker is *found* in a pause when the track it left is within 30 degrees, and a
  talker not heard yet is missed.
- *Front/back confusion*: at the end of the run, the source's track is nearer the mirror
  image of the source about the head's interaural axis than the source itself. Each
  source's track is found one to one, within 30 degrees of the source or of its mirror
  image: the assignment scores the most sources, then takes a track on a source's side
  before one on its image's (a source that has a track of its own is not scored on a
  ghost at its image), then the least total distance. A source with none is missed, not
  scored, and no source is scored on another's track. Sources within 10 degrees of the
  axis (mirror within 20 degrees) are left out. A track that no
  turn has settled reports the candidate in front of the head, so with a still head every
  source behind is confused and every source in front is not: the still-head figure is
  the share of the sweep's sources behind the head (about half), not chance. Each cell
  gives how many sources it scored (``n``), and ``localisation.json`` the 95 % Wilson
  interval of its rate.
- *Settled*: the share of the scored sources whose track a turn has settled
  (:attr:`robot.localisation.Track.front_back_resolved`);
  *wrong*: of those, the share settled on the mirror image's side. A wrong side
  is either a settled track's wrong decision or an unsettled track's candidate in front
  of a source behind the head; the two columns tell them apart (none is settled with a
  still head).
- *False tracks*: confirmed tracks at the end of a run that are no source's track (as
  assigned for the front/back scoring) and are farther than 30 degrees from every source,
  per run: a ghost at the mirror image of a source that has its own track is one (the
  mirror of a source within 10 degrees of the axis, its neighbour, is not counted). The
  same is counted in runs of the diffuse noise alone
  (``noise_only_false_tracks_per_run``, one value per SNR's noise level): GCC-PHAT is
  level-invariant, and stationary noise is not heard as silence (the level gate learns a
  noise floor only from a change of level), so the noise gives tracks of its own.
- *Intervals of the RMS cells* (``raw_lateral_rms_ci95``, ``tracked_rms_ci95``): 95 %
  percentile bootstrap over the row's runs (:func:`bootstrap_rms_interval`; whole runs
  are resampled, as the frames of a run are correlated), 2000 resamples from a stream of
  the suite's seed: the same for the same ``--seed``.

Summary keys of ``localisation.json`` (each a cell of the table, or a mean of cells):

- ``single_source_snr20_rms_deg``, ``single_source_snr0_rms_deg``: raw lateral RMS of one
  source with a still head, at 20 and 0 dB;
- ``single_source_snr20_tracked_rms_deg``: tracked RMS of one source at 20 dB with the
  turn;
- ``front_back_confusion_static``, ``front_back_confusion_with_turn``: one source, the
  mean over the SNR rows of a still head and of the turn;
- ``three_sources_snr10_rms_deg``, ``three_sources_snr10_found``: tracked RMS and found
  fraction of three sources at 10 dB with the turn; ``..._raw_lateral_rms_deg``: their
  raw lateral RMS with a still head;
- ``talker_snr20_static_rms_deg``: raw lateral RMS of one talker at 20 dB with a still
  head; ``talker_snr20_turn_tracked_rms_deg``, ``talker_snr20_turn_found``: its tracked
  RMS and found fraction with the turn;
- ``three_talkers_snr10_turn_tracked_rms_deg``, ``three_talkers_snr10_turn_found``:
  tracked RMS and found fraction of three talkers at 10 dB with the turn;
- ``mismatch_radius_snr20_static_rms_deg``, ``mismatch_kuhn_snr20_static_rms_deg``: raw
  lateral RMS of one broadband source at 20 dB with a still head, synthesised with the
  8 % larger head and with Kuhn's ITD (compare ``single_source_snr20_rms_deg``);
  ``mismatch_radius_snr20_turn_tracked_rms_deg``,
  ``mismatch_kuhn_snr20_turn_tracked_rms_deg``: their tracked RMS with the turn;
- ``track_survives_2s_silence``: one case (40°, 20 dB, still head; :func:`silence_survival`);
- ``ms_per_frame``, ``ms_per_frame_three_sources``: wall time of synthesis, localisation
  and tracking per 20 ms frame over the broadband grid's trials (matched head) and over
  those with three sources (one BLAS thread; the machine's load shows in it).

Besides the table, ``localisation.json`` has the raw RMS per azimuth of one broadband
source with a still head (``raw_rms_by_azimuth_deg``, per SNR, at ``azimuths_deg``) and
the same at 20 dB for each mismatched head (``mismatch_raw_rms_by_azimuth_deg``, at
``mismatch_azimuths_deg``).

What the figures are: in the grid's rows the synthesis (:mod:`sim.binaural`) and the
localisation expert share one head model (spherical head, Woodworth ITD, Brown & Duda
shadow), so their errors are those of a matched model in an anechoic room with broadband
noise sources. The further rows measure what that leaves out (full sweep, ``dwmod
localise-eval``, seed 0, 16 kHz):

- *Mismatched head*. A head 8 % larger gives ITDs 8 % larger, which the expert reads as a
  source farther from the median plane: one broadband source at 20 dB with a still head,
  5.0° raw lateral RMS against 0.26° matched, 3.8-9.7° per azimuth at 45-85° of lateral
  angle against 0.17-0.48°; 5.1° tracked with the turn. Kuhn's ITD, up to 1.5 times
  Woodworth's, gives 17.7° raw (10-30° at 45-85°: from 59° on it exceeds the expert's
  largest ITD and the source is placed on the axis), 17.1° tracked. At 0 dB the bias
  still outweighs the noise (5.0° and 17.0° raw).
- *Talkers*. One talker at 20 dB: 10.2° raw lateral RMS with a still head (p95 19°; 96 %
  of the frames it sounds in give a peak); with the turn, found in 85 % of the frames from
  0.5 s, tracked to 10.1° RMS, 17 % on the wrong side at the end (no broadband source at
  20 dB is) and 1.7 false tracks per run. The turn settled the side of 49 % of the
  talkers, and 12 % of those wrongly; the other wrong sides are unsettled tracks of
  talkers behind the head (every broadband source at 10-40 dB is settled, none wrongly).
  Three talkers at 10 dB with the turn: 78 % found, 10.3° tracked RMS, 45 % settled. In
  one run read frame by frame (a talker at 40°, 20 dB), the voiced syllables gave low
  GCC-PHAT peaks (0.2-0.35) up to 17° off the source, the fricative onsets high ones
  (0.5-0.75) on it. The diffuse noise makes these errors: the same 65 trials of one talker
  at 20 dB with the turn, without it, give 1.3° raw RMS and 4 talkers on the wrong side
  instead of 11. In a voiced frame the talker outweighs the noise in 13-33 % of the
  100-5000 Hz bins (those below 1 kHz), which GCC-PHAT weights alike with the others, so
  its peak is moved or split; the peaks of 0.2-0.3 are off by 9.8° RMS where the tracker
  models 3.6°. Of the 11 on the wrong side, 4 are settled there and 7 are unsettled
  tracks of talkers behind (the track's ``front_back_resolved`` at the end of the run,
  the table's ``settled``). An earlier trace, under the scoring that took a ghost at the
  source's image for its track when nearer (22 trials counted confused then), counted 14
  of the 22 whose scored track was updated during the turn and settled on the wrong side:
  voiced cues drifting by 20-40° settled it within a few frames, and the fricatives' cues
  on the source did not undo it with the head still after the turn. Weighting each bin
  of the GCC-PHAT by how far it stands above the noise heard in the silences
  (``LocaliserConfig(noise_weighting=True)``) placed one talker at 20 dB with the turn to
  7.5° raw RMS and gave 0.67 false tracks per run instead of 1.7, but left 26 % on the
  wrong side instead of 17 %, and found fewer talkers in every talker row (80 % instead
  of 85 % in that one); the broadband rows, which hear no silence, are unchanged. It is
  off by default.
  Dividing each bin by its magnitude to the power 0.5 instead of 1 (PHAT-β,
  ``LocaliserConfig(phat_beta=0.5)``, ``--localisation phat_beta=0.5``), so that the
  strong bins weigh more, placed one talker at 20 dB with a still head to 5.5° raw RMS
  instead of 10.2°, and left 11 % on the wrong side with the turn instead of 17 %, but
  23 % instead of 18 % at 10 dB; it is off by default too. Nor does the tracker's ITD
  variance, ``itd_noise_s / r`` for a peak of height ``r``, account for it: over 36 trials
  10° apart, a talker's peaks of 0.25-0.3 (20 dB, with the turn) were off by 8.7° RMS and
  a broadband source's of the same height (0 dB) by 2.4°, so the talker's error is not a
  function of the peak's height. A variance growing as ``1 / r^2`` (2-3 µs at r = 1, which
  fits the broadband rows' errors from r = 0.3 to 0.95) left one talker at 20 dB with the
  turn on the wrong side in 40 % of the full sweep's trials at 2 µs and in 34 % at 3 µs,
  as the defaults then (both scored before a track on the source's side came first), and
  found three broadband sources at 10 dB with the turn in 88 % and 72 % of the
  frames instead of 95 %.

The head is a pure-geometry yaw-only head at the origin (:func:`sim.binaural.yaw_head_pose`);
the co-simulation passes the PyBullet poses to the same synthesis API.
"""

from __future__ import annotations

import argparse
import math
import textwrap
import time
from dataclasses import dataclass

import numpy as np
from scipy.optimize import linear_sum_assignment

from robot import binaural_model as bm
from robot.localisation import LocalisationExpert, LocaliserConfig, TrackerConfig
from sim.binaural import BinauralConfig, BinauralRenderer, yaw_head_pose
from sim.evaluation import proportion_interval
from sim.options import add_expert_arguments, expert_configs
from sim.outputs import OutputDir, atomic_write_json
from sim.sources import db_spl_to_pa, make_source
from sim.suite import (
    add_suite_arguments,
    check_suite_arguments,
    format_percent,
    format_summary,
)

#: Source level at 1 m, dB SPL, and distance from the head, metres.
LEVEL_DB_SPL = 70.0
DISTANCE_M = 1.5
#: The head turn: amplitude (radians), speed (rad/s), start (seconds).
TURN = float(np.deg2rad(20.0))
TURN_SPEED = float(np.deg2rad(100.0))
TURN_START_S = 0.2
#: Tracked errors are scored from this time on, seconds.
TRACK_FROM_S = 0.5
#: A track farther than this from every source does not count as finding it, radians.
MATCH_RADIUS = float(np.deg2rad(30.0))
#: Sources this close to the interaural axis are left out of front/back scoring, radians.
AXIS_MARGIN = float(np.deg2rad(10.0))
# Assignment costs: a pair beyond MATCH_RADIUS costs more than any set of pairs within it
# (at most 8 sources of at most pi each, plus their side penalties), and a track on a
# source's mirror-image side more than any on the source's side.
_SIDE_PENALTY = 10.0 * np.pi
_OUT_OF_REACH = 1e3 * np.pi
#: Runs of the diffuse noise alone, per SNR's noise level (the false tracks it gives).
NOISE_ONLY_RUNS = 6
#: A source sounds in a frame when the level it emits in the frame is at most this far
#: below its long-term level, dB (a talker's pauses and the gaps between its syllables
#: do not; a broadband noise always does).
SOUNDING_MARGIN_DB = 20.0
#: A talker starts this far into its speech, seconds (uniform; past the pause that opens
#: it), so that a run starts at a random point of a phrase or of a pause.
TALKER_START_S = (0.6, 2.0)
#: Length of the talker rows' runs, seconds (two or three phrases).
TALKER_DURATION_S = 2.0
#: The synthesis heads of the rows, by their name in the table: fields of
#: :class:`sim.binaural.BinauralConfig` (the expert keeps its defaults throughout).
SYNTHESIS_HEADS = {
    "matched": {},
    "radius +8%": {"head_radius_m": 1.08 * bm.HEAD_RADIUS_M},
    "Kuhn ITD": {"itd_model": "kuhn"},
}
#: Resamples of the bootstrap intervals of the RMS cells.
BOOTSTRAP_RESAMPLES = 2000


@dataclass(frozen=True)
class Trial:
    """One run of the suite.

    Attributes
    ----------
    azimuths : tuple[float, ...]
        World azimuths of the sources, radians.
    snr_db : float
        SNR of each source against the diffuse noise at the head, dB.
    turn : int
        0 for a still head, +1 or -1 for one turn to the left or right.
    duration_s : float
    fs : float
    kind : str
        Audio class of every source (:func:`sim.sources.make_source`), ``"noise"`` or
        ``"talking"``; a talker starts at a random point of its speech
        (:data:`TALKER_START_S`).
    head_radius_m, itd_model : float, str
        The head the synthesis uses (:class:`sim.binaural.BinauralConfig`); the expert
        inverts its default head whatever these are.
    """

    azimuths: tuple[float, ...]
    snr_db: float
    turn: int
    duration_s: float = 1.0
    fs: float = 16000.0
    kind: str = "noise"
    head_radius_m: float = bm.HEAD_RADIUS_M
    itd_model: str = "woodworth"


def head_yaw_at(t: float, turn: int) -> float:
    """Head yaw at time ``t`` (seconds) of a run, radians."""
    if turn == 0 or t <= TURN_START_S:
        return 0.0
    return turn * min(TURN, TURN_SPEED * (t - TURN_START_S))


def _lateral(azimuth_world, yaw) -> np.ndarray:
    # theta = asin(sin(phi - psi))
    return np.arcsin(np.sin(np.asarray(azimuth_world) - yaw))


def run_trial(trial: Trial, rng: np.random.Generator, *,
              localisation: LocaliserConfig | None = None,
              tracking: TrackerConfig | None = None) -> dict:
    """Render one trial, localise it frame by frame, and score it.

    Parameters
    ----------
    trial : Trial
    rng : np.random.Generator
        Spawned into the sources' and the noise's streams.
    localisation, tracking : LocaliserConfig, TrackerConfig, optional
        The expert's options (default: its defaults); their ``fs`` and ``frame_s`` are
        replaced by the trial's.

    Returns
    -------
    dict
        ``raw_errors`` (degrees, per matched peak and frame, the peaks matched to the
        sources sounding in the frame), ``raw_sounding`` (source-frames in which the
        source sounds, :data:`SOUNDING_MARGIN_DB`), ``tracked_errors`` (degrees, per
        source and frame from 0.5 s on, pauses included), ``tracked_missed`` and
        ``tracked_total`` (source-frames), ``confusions`` and ``scored`` (front/back, per
        source at the end), ``settled`` (of the scored sources, those whose track a turn
        has settled) and ``settled_wrong`` (of those, the confused), ``false_tracks`` (at
        the end; see the module docstring), ``seconds`` (wall time of synthesis +
        localisation + tracking) and ``frames``. A trial may have no source (the diffuse
        noise alone).
    """
    streams = rng.spawn(len(trial.azimuths) + 1)
    level_at_head = LEVEL_DB_SPL - 20.0 * math.log10(DISTANCE_M)
    config = BinauralConfig(fs=trial.fs, snr_db=trial.snr_db, snr_reference_db_spl=level_at_head,
                            head_radius_m=trial.head_radius_m, itd_model=trial.itd_model)
    renderer = BinauralRenderer(len(trial.azimuths), config, streams[-1])
    sources = [make_source(trial.kind, trial.fs, LEVEL_DB_SPL, s) for s in streams[:-1]]
    if trial.kind != "noise":
        for source, start_s in zip(sources, rng.uniform(*TALKER_START_S, len(sources))):
            source.next_frame(int(start_s * trial.fs))
    # a frame's mean square pressure at 1 m at which its source sounds
    sounding_ms = db_spl_to_pa(LEVEL_DB_SPL - SOUNDING_MARGIN_DB) ** 2
    silence = np.zeros((0, config.frame_samples))
    expert = LocalisationExpert.with_options(localisation, tracking, fs=trial.fs,
                                             frame_s=config.frame_s)
    azimuths = np.asarray(trial.azimuths, dtype=float)
    positions = DISTANCE_M * np.stack([np.cos(azimuths), np.sin(azimuths), np.zeros_like(azimuths)],
                                      axis=1)
    n = config.frame_samples
    n_frames = int(round(trial.duration_s / config.frame_s))
    skip = 2  # the delay lines fill during the first frames
    raw_errors: list[float] = []
    tracked_errors: list[float] = []
    missed = total = sounding_frames = 0
    seconds = 0.0
    frame = None
    yaw = 0.0
    for k in range(n_frames):
        t_end = (k + 1) * config.frame_s
        yaw = head_yaw_at(t_end, trial.turn)
        mics, rotation = yaw_head_pose(yaw, ear_offset_m=trial.head_radius_m)
        signals = np.stack([s.next_frame(n) for s in sources]) if sources else silence
        start = time.perf_counter()
        ears = renderer.render_frame(signals, positions, mics, rotation)
        frame = expert.process(ears, head_yaw_at(t_end - config.frame_s / 2, trial.turn))
        seconds += time.perf_counter() - start
        if k < skip:
            continue
        truth = _lateral(azimuths, head_yaw_at(t_end - config.frame_s / 2, trial.turn))
        sounding = np.mean(signals * signals, axis=1) >= sounding_ms
        if not sounding.all():
            truth = truth[sounding]
        sounding_frames += truth.size
        estimated = frame.estimate.lateral
        if estimated.size and truth.size:
            cost = np.abs(estimated[:, None] - truth[None, :])
            rows, cols = linear_sum_assignment(cost)
            raw_errors.extend(np.rad2deg(cost[rows, cols]).tolist())
        if t_end >= TRACK_FROM_S:
            errors, n_missed = _match_tracks(frame.tracks, azimuths)
            tracked_errors.extend(errors)
            missed += n_missed
            total += azimuths.size
    confusions = scored = settled = settled_wrong = false_tracks = 0
    if frame is not None:
        on_axis = np.array([abs(abs(_lateral(a, yaw)) - np.pi / 2) < AXIS_MARGIN
                            for a in azimuths], dtype=bool)
        # each source's track: one each, within MATCH_RADIUS of the source or its mirror
        # image (a source without one is missed, not scored: it has no side to be on)
        scorable = [a for a, axis in zip(azimuths, on_axis) if not axis]
        sources_track = np.zeros(len(frame.tracks), dtype=bool)
        if scorable and frame.tracks:
            sources = np.array(scorable)
            mirrors = bm.mirror_azimuth(sources, yaw)
            estimates = np.array([tr.azimuth_world for tr in frame.tracks])
            to_source = np.abs(bm.wrap_angle(estimates[:, None] - sources[None, :]))
            to_mirror = np.abs(bm.wrap_angle(estimates[:, None] - mirrors[None, :]))
            nearer = np.minimum(to_source, to_mirror)
            wrong_side = to_mirror < to_source
            # the most sources scored, then a track on the source's side before one on its
            # mirror image's (a source with a track of its own is not scored on a ghost at
            # its image), then the least distance
            cost = np.where(nearer <= MATCH_RADIUS, nearer + _SIDE_PENALTY * wrong_side,
                            _OUT_OF_REACH)
            for k, j in zip(*linear_sum_assignment(cost)):
                if nearer[k, j] > MATCH_RADIUS:
                    continue
                scored += 1
                sources_track[k] = True
                confused = bool(wrong_side[k, j])
                confusions += confused
                if frame.tracks[k].front_back_resolved:
                    settled += 1
                    settled_wrong += confused
        # false: a track that is no source's (by the assignment above) and is farther than
        # MATCH_RADIUS from every source (a ghost at the mirror image of a source that has
        # its own track is one), or from the mirror of a source on the axis (left out of
        # the scoring above: its image is its neighbour)
        places = np.concatenate([azimuths, bm.mirror_azimuth(azimuths[on_axis], yaw)])
        for track, own in zip(frame.tracks, sources_track):
            if not own and not (np.abs(bm.wrap_angle(track.azimuth_world - places))
                                <= MATCH_RADIUS).any():
                false_tracks += 1
    return {"raw_errors": raw_errors, "raw_sounding": sounding_frames,
            "tracked_errors": tracked_errors, "tracked_missed": missed, "tracked_total": total,
            "confusions": confusions, "scored": scored, "settled": settled,
            "settled_wrong": settled_wrong, "false_tracks": false_tracks,
            "seconds": seconds, "frames": n_frames}


def _match_tracks(tracks, azimuths: np.ndarray) -> tuple[list[float], int]:
    """The error of each source's track, one to one within :data:`MATCH_RADIUS` (the most
    sources found, then the least total error), degrees; and how many sources have none."""
    if not tracks:
        return [], azimuths.size
    estimates = np.array([tr.azimuth_world for tr in tracks])
    error = np.abs(bm.wrap_angle(estimates[:, None] - azimuths[None, :]))
    # pairs beyond the radius cost more than any set of pairs within it: an assignment
    # of least total distance could otherwise leave a source 0.3° from a track unfound
    cost = np.where(error <= MATCH_RADIUS, error, _OUT_OF_REACH)
    rows, cols = linear_sum_assignment(cost)
    errors = [float(np.rad2deg(error[r, c])) for r, c in zip(rows, cols)
              if error[r, c] <= MATCH_RADIUS]
    return errors, azimuths.size - len(errors)


def _other_azimuths(first: float, count: int, rng: np.random.Generator) -> list[float]:
    """``count`` more azimuths, each >= 20 degrees in lateral angle from all the others."""
    chosen = [first]
    separation = np.deg2rad(20.0)
    while len(chosen) < count + 1:
        candidate = float(rng.uniform(-np.pi, np.pi))
        if np.all(np.abs(_lateral(candidate, 0.0) - _lateral(np.array(chosen), 0.0)) >= separation):
            chosen.append(candidate)
    return chosen[1:]


def _rms(values) -> float:
    values = np.asarray(values, dtype=float)
    return float(np.sqrt(np.mean(values**2))) if values.size else math.nan


def bootstrap_rms_interval(sum_squares, counts, rng: np.random.Generator,
                           resamples: int = BOOTSTRAP_RESAMPLES,
                           confidence: float = 0.95) -> list[float] | None:
    """Percentile bootstrap interval of an RMS pooled over runs, resampling whole runs.

    The frames of one run share its source, noise and track, so they are not independent:
    each resample draws as many runs as there are, with replacement, and pools their
    errors, ``sqrt(sum of squares / count)``.

    Parameters
    ----------
    sum_squares, counts : array_like
        Per run, the sum of the squared errors and how many errors, shape ``(R,)``.
    rng : np.random.Generator
        The resamples' stream (the interval is the same for the same stream).
    resamples : int
    confidence : float
        In (0, 1).

    Returns
    -------
    list[float] or None
        ``[low, high]``, or ``None`` when no run has an error. Resamples that draw only runs
        without errors are left out.
    """
    sum_squares = np.asarray(sum_squares, dtype=float)
    counts = np.asarray(counts, dtype=float)
    if sum_squares.shape != counts.shape or sum_squares.ndim != 1:
        raise ValueError("sum_squares and counts must be arrays of one value per run, "
                         f"got shapes {sum_squares.shape} and {counts.shape}")
    if not 0.0 < confidence < 1.0:
        raise ValueError(f"confidence must be in (0, 1), got {confidence!r}")
    if not counts.sum() > 0:
        return None
    picks = rng.integers(0, counts.size, size=(resamples, counts.size))
    total = counts[picks].sum(axis=1)
    kept = total > 0
    rms = np.sqrt(sum_squares[picks].sum(axis=1)[kept] / total[kept])
    tail = 50.0 * (1.0 - confidence)
    low, high = np.percentile(rms, [tail, 100.0 - tail])
    return [float(low), float(high)]


@dataclass(frozen=True)
class Condition:
    """One row of the table: the condition its runs share.

    Attributes
    ----------
    sources : int
        Simultaneous sources (the first at the row's azimuth, the others at random ones).
    snr_db : float
    turn : bool
        One head turn (alternately left and right) or a still head.
    kind : str
        Audio class of the sources, ``"noise"`` or ``"talking"``.
    synthesis : str
        The synthesis head, a key of :data:`SYNTHESIS_HEADS`.
    """

    sources: int
    snr_db: float
    turn: bool
    kind: str = "noise"
    synthesis: str = "matched"


def conditions(quick: bool) -> tuple[list[Condition], list[Condition]]:
    """The rows of the suite: the broadband grid, then the talker and head-mismatch rows."""
    snrs = (0.0, 10.0, 20.0) if quick else (0.0, 10.0, 20.0, 40.0)
    counts = (1, 3) if quick else (1, 2, 3)
    grid = [Condition(c, snr, turn) for c in counts for snr in snrs for turn in (False, True)]
    talkers = [Condition(c, snr, turn, "talking") for c in (1, 3) for snr in (10.0, 20.0)
               for turn in (False, True)]
    mismatch_snrs = (20.0,) if quick else (0.0, 20.0)
    heads = [Condition(1, snr, turn, "noise", head) for head in SYNTHESIS_HEADS if head != "matched"
             for snr in mismatch_snrs for turn in (False, True)]
    return grid, talkers + heads


def _run_row(condition: Condition, azimuths_deg: np.ndarray, duration: float, seeds,
             progress, experts: dict) -> tuple[dict, dict]:
    """Run one row's trials (one per azimuth, each from the next of ``seeds``);
    ``experts`` holds :func:`run_trial`'s ``localisation`` and ``tracking``."""
    raw, tracked, errors_by_azimuth = [], [], []
    raw_runs, tracked_runs = [], []  # per run: sum of squares, count
    missed = tracked_total = sounding = confusions = scored = false_tracks = 0
    settled = settled_wrong = 0
    seconds = 0.0
    frames = 0
    head = SYNTHESIS_HEADS[condition.synthesis]
    for i, az_deg in enumerate(azimuths_deg):
        rng = np.random.default_rng(next(seeds))
        first = float(np.deg2rad(az_deg))
        azimuths = (first, *_other_azimuths(first, condition.sources - 1, rng))
        direction = (1 if i % 2 == 0 else -1) if condition.turn else 0
        result = run_trial(Trial(azimuths, condition.snr_db, direction, duration,
                                 kind=condition.kind, **head), rng, **experts)
        raw += result["raw_errors"]
        tracked += result["tracked_errors"]
        for errors, runs in ((result["raw_errors"], raw_runs),
                             (result["tracked_errors"], tracked_runs)):
            values = np.asarray(errors, dtype=float)
            runs.append((float(np.sum(values**2)), values.size))
        sounding += result["raw_sounding"]
        missed += result["tracked_missed"]
        tracked_total += result["tracked_total"]
        confusions += result["confusions"]
        scored += result["scored"]
        settled += result["settled"]
        settled_wrong += result["settled_wrong"]
        false_tracks += result["false_tracks"]
        errors_by_azimuth.append(_rms(result["raw_errors"]))
        seconds += result["seconds"]
        frames += result["frames"]
        progress()
    row = {
        "sources": condition.sources, "snr_db": condition.snr_db,
        "head": "turn" if condition.turn else "static",
        "kind": condition.kind, "synthesis": condition.synthesis,
        "raw_lateral_rms_deg": _rms(raw),
        "raw_lateral_p95_deg": float(np.percentile(raw, 95)) if raw else math.nan,
        "raw_peak_fraction": len(raw) / sounding if sounding else math.nan,
        "tracked_rms_deg": _rms(tracked),
        "tracked_found": 1.0 - missed / tracked_total if tracked_total else math.nan,
        "front_back_confusion": confusions / scored if scored else math.nan,
        "front_back_scored": scored,
        "front_back_confusion_ci95": proportion_interval(confusions, scored) if scored else None,
        "front_back_settled": settled / scored if scored else math.nan,
        # None (null in localisation.json) where no track was settled, as with a still head
        "front_back_settled_wrong": settled_wrong / settled if settled else None,
        "false_tracks_per_run": false_tracks / azimuths_deg.size,
        "runs": int(azimuths_deg.size),
        "duration_s": duration,
    }
    details = {"raw_runs": raw_runs, "tracked_runs": tracked_runs,
               "errors_by_azimuth": errors_by_azimuth, "seconds": seconds, "frames": frames}
    return row, details


def run_suite(quick: bool, seed: int = 0, progress=None, *,
              localisation: LocaliserConfig | None = None,
              tracking: TrackerConfig | None = None) -> dict:
    """Run the whole sweep; return the table rows and the headline numbers.

    Parameters
    ----------
    quick : bool
        30 degree azimuth steps, SNR 0/10/20 dB, 1 and 3 sources, 0.8 s runs; the talker
        and head-mismatch rows at 90 degree steps (-165, -75, 15 and 105 degrees), 1 s
        talker runs, and the mismatched heads at 20 dB only.
    seed : int
        Seed of the whole suite (one ``SeedSequence``, spawned per trial: the grid's trials,
        then the diffuse noise's, then the talker and mismatch rows', then one stream per
        row for its bootstrap intervals).
    progress : callable, optional
        Called with ``(done, total)`` after each trial.
    localisation, tracking : LocaliserConfig, TrackerConfig, optional
        The expert's options in every trial (default: its defaults), as in
        :func:`run_trial`.

    Returns
    -------
    dict
        ``{"rows": [...], "summary": {...}, "per_azimuth": {...}, "azimuths_deg": [...],
        "mismatch_per_azimuth": {...}, "mismatch_azimuths_deg": [...]}``.
    """
    step_deg = 30 if quick else 5
    snrs = (0.0, 10.0, 20.0) if quick else (0.0, 10.0, 20.0, 40.0)
    duration = 0.8 if quick else 1.0
    talker_duration = 1.0 if quick else TALKER_DURATION_S
    azimuths_deg = np.arange(-180, 180, step_deg)
    extra_azimuths_deg = np.arange(-165, 180, 90) if quick else azimuths_deg
    grid, extra = conditions(quick)
    experts = {"localisation": localisation, "tracking": tracking}
    total = len(grid) * azimuths_deg.size
    total_extra = len(extra) * extra_azimuths_deg.size
    root = np.random.SeedSequence(seed)
    trial_seeds = iter(root.spawn(total))
    noise_seeds = iter(root.spawn(NOISE_ONLY_RUNS * len(snrs)))  # after the sweep's
    extra_seeds = iter(root.spawn(total_extra))  # after the noise's
    bootstrap_seeds = root.spawn(len(grid) + len(extra))
    rows = []
    per_azimuth: dict[str, list] = {}
    mismatch_per_azimuth: dict[str, list] = {}
    seconds = frames = 0.0
    seconds_three = frames_three = 0.0
    done = 0

    def advance():
        nonlocal done
        done += 1
        if progress is not None:
            progress(done, total + total_extra)

    for index, condition in enumerate(grid + extra):
        is_grid = index < len(grid)
        row, details = _run_row(condition, azimuths_deg if is_grid else extra_azimuths_deg,
                                duration if condition.kind == "noise" else talker_duration,
                                trial_seeds if is_grid else extra_seeds, advance, experts)
        bootstrap = np.random.default_rng(bootstrap_seeds[index])
        for key, runs in (("raw_lateral_rms_ci95", details["raw_runs"]),
                          ("tracked_rms_ci95", details["tracked_runs"])):
            sums, counts = np.array(runs, dtype=float).reshape(-1, 2).T
            row[key] = bootstrap_rms_interval(sums, counts, bootstrap)
        rows.append(row)
        if is_grid:
            seconds += details["seconds"]
            frames += details["frames"]
            if condition.sources == 3:
                seconds_three += details["seconds"]
                frames_three += details["frames"]
            if condition.sources == 1 and not condition.turn:
                per_azimuth[f"snr{condition.snr_db:g}"] = details["errors_by_azimuth"]
        elif condition.synthesis != "matched" and condition.snr_db == 20.0 and not condition.turn:
            mismatch_per_azimuth[condition.synthesis] = details["errors_by_azimuth"]

    noise_only = {}
    for snr in snrs:
        false_tracks = [run_trial(Trial((), snr, 0, duration),
                                  np.random.default_rng(next(noise_seeds)), **experts)["false_tracks"]
                        for _ in range(NOISE_ONLY_RUNS)]
        noise_only[f"snr{snr:g}"] = round(float(np.mean(false_tracks)), 3)

    def pick(count, snr, head, key, kind="noise", synthesis="matched"):
        for row in rows:
            if (row["sources"], row["snr_db"], row["head"], row["kind"], row["synthesis"]) == \
                    (count, snr, head, kind, synthesis):
                return row[key]
        return math.nan

    def confusion(head):
        values = [r["front_back_confusion"] for r in rows if r["sources"] == 1 and r["head"] == head
                  and r["kind"] == "noise" and r["synthesis"] == "matched"]
        return float(np.mean(values))

    summary = {
        "single_source_snr20_rms_deg": pick(1, 20.0, "static", "raw_lateral_rms_deg"),
        "single_source_snr0_rms_deg": pick(1, 0.0, "static", "raw_lateral_rms_deg"),
        "single_source_snr20_tracked_rms_deg": pick(1, 20.0, "turn", "tracked_rms_deg"),
        "front_back_confusion_static": confusion("static"),
        "front_back_confusion_with_turn": confusion("turn"),
        "three_sources_snr10_rms_deg": pick(3, 10.0, "turn", "tracked_rms_deg"),
        "three_sources_snr10_found": pick(3, 10.0, "turn", "tracked_found"),
        "three_sources_snr10_raw_lateral_rms_deg": pick(3, 10.0, "static", "raw_lateral_rms_deg"),
        "talker_snr20_static_rms_deg": pick(1, 20.0, "static", "raw_lateral_rms_deg", "talking"),
        "talker_snr20_turn_tracked_rms_deg": pick(1, 20.0, "turn", "tracked_rms_deg", "talking"),
        "talker_snr20_turn_found": pick(1, 20.0, "turn", "tracked_found", "talking"),
        "three_talkers_snr10_turn_tracked_rms_deg": pick(3, 10.0, "turn", "tracked_rms_deg",
                                                         "talking"),
        "three_talkers_snr10_turn_found": pick(3, 10.0, "turn", "tracked_found", "talking"),
        "mismatch_radius_snr20_static_rms_deg": pick(1, 20.0, "static", "raw_lateral_rms_deg",
                                                     synthesis="radius +8%"),
        "mismatch_kuhn_snr20_static_rms_deg": pick(1, 20.0, "static", "raw_lateral_rms_deg",
                                                   synthesis="Kuhn ITD"),
        "mismatch_radius_snr20_turn_tracked_rms_deg": pick(1, 20.0, "turn", "tracked_rms_deg",
                                                           synthesis="radius +8%"),
        "mismatch_kuhn_snr20_turn_tracked_rms_deg": pick(1, 20.0, "turn", "tracked_rms_deg",
                                                         synthesis="Kuhn ITD"),
        "noise_only_false_tracks_per_run": noise_only,
        "track_survives_2s_silence": silence_survival(**experts),
        "ms_per_frame": 1e3 * seconds / frames,
        "ms_per_frame_three_sources": 1e3 * seconds_three / frames_three if frames_three else math.nan,
        "azimuth_step_deg": step_deg,
        "quick": quick,
        "seed": seed,
    }
    return {"summary": summary, "rows": rows, "per_azimuth": per_azimuth,
            "azimuths_deg": azimuths_deg.tolist(), "mismatch_per_azimuth": mismatch_per_azimuth,
            "mismatch_azimuths_deg": extra_azimuths_deg.tolist()}


def silence_survival(fs: float = 16000.0, seed: int = 0, *,
                     localisation: LocaliserConfig | None = None,
                     tracking: TrackerConfig | None = None) -> bool:
    """A source sounds for 0.6 s, is silent for 2 s, sounds again: is its track kept?

    True when the same track id is reported before the silence, through all of it, and
    after it, within 5 degrees of the source. ``localisation`` and ``tracking``: the
    expert's options, as in :func:`run_trial`.
    """
    rng = np.random.default_rng(seed)
    streams = rng.spawn(2)
    level_at_head = LEVEL_DB_SPL - 20.0 * math.log10(DISTANCE_M)
    config = BinauralConfig(fs=fs, snr_db=20.0, snr_reference_db_spl=level_at_head)
    renderer = BinauralRenderer(1, config, streams[1])
    source = make_source("noise", fs, LEVEL_DB_SPL, streams[0])
    expert = LocalisationExpert.with_options(localisation, tracking, fs=fs,
                                             frame_s=config.frame_s)
    azimuth = np.deg2rad(40.0)
    position = DISTANCE_M * np.array([[math.cos(azimuth), math.sin(azimuth), 0.0]])
    mics, rotation = yaw_head_pose(0.0)
    ids = []
    n = config.frame_samples
    for k in range(int(3.2 / config.frame_s)):
        t = k * config.frame_s
        active = not 0.6 <= t < 2.6
        ears = renderer.render_frame(source.next_frame(n)[None], position, mics, rotation,
                                     active=np.array([active]))
        tracks = expert.process(ears, 0.0).tracks
        if t >= 0.3:
            near = [tr.id for tr in tracks
                    if abs(bm.wrap_angle(tr.azimuth_world - azimuth)) < np.deg2rad(5.0)]
            ids.append(near[0] if near else None)
    return len(ids) > 0 and all(i is not None for i in ids) and len(set(ids)) == 1


def format_table(rows: list[dict]) -> str:
    """The table as fixed-width text, a rule between groups of rows of another source kind
    or synthesis head."""
    header = (f"{'sources':>7} {'SNR dB':>6} {'head':>6} {'kind':>7} {'synthesis':>10} "
              f"{'raw RMS':>8} {'raw p95':>7} {'peaks':>6} {'tracked':>7} {'found':>6} "
              f"{'front/back':>10} {'n':>3} {'settled':>7} {'wrong':>5} {'false/run':>9}")
    lines = [header, "-" * len(header)]
    group = None
    for r in rows:
        if group is not None and (r["kind"], r["synthesis"]) != group:
            lines.append("-" * len(header))
        group = (r["kind"], r["synthesis"])
        lines.append(f"{r['sources']:>7d} {r['snr_db']:>6.0f} {r['head']:>6} {r['kind']:>7} "
                     f"{r['synthesis']:>10} "
                     f"{r['raw_lateral_rms_deg']:>7.2f}° {r['raw_lateral_p95_deg']:>6.2f}° "
                     f"{r['raw_peak_fraction']:>6.1%} "
                     f"{r['tracked_rms_deg']:>6.2f}° {r['tracked_found']:>6.1%} "
                     f"{r['front_back_confusion']:>10.1%} {r['front_back_scored']:>3d} "
                     f"{r['front_back_settled']:>7.0%} "
                     f"{format_percent(r['front_back_settled_wrong'], 5, 0)} "
                     f"{r['false_tracks_per_run']:>9.2f}")
    lines += textwrap.wrap(
        "raw RMS, raw p95: lateral error of the GCC-PHAT peaks matched to the sources that "
        "sound in each frame; peaks: the share of those source-frames given a peak (a talker's "
        "pauses and the gaps between its syllables are not scored raw). tracked (RMS error), "
        "found: the track matched to each source in every frame from 0.5 s, pauses included "
        "(the tracker keeps a track through a pause); a source is found when a track is within "
        "30°. front/back: tracks nearer the source's mirror image than the source at the end "
        "of the run, of n sources with a track within 30° of them or their image, one each, "
        "a track on the source's side first "
        "(with a still head, the share behind it); settled: the share "
        "of them whose track a turn has settled, wrong: of those, the share on the wrong side "
        "(the other wrong sides are unsettled tracks of sources behind). false/run: tracks at the "
        "end of a run that are no source's and 30° from every source (a ghost at a source's "
        "image included). synthesis: the head the ear "
        "signals are made with (the expert inverts the matched one throughout). Anechoic; the "
        "RMS cells' 95 % intervals are in localisation.json.", width=len(header))
    return "\n".join(lines)


def _group_label(row: dict) -> str:
    """A bar group's label in the front/back figure."""
    if row["kind"] == "talking":
        what = "1 talker" if row["sources"] == 1 else f"{row['sources']} talkers"
    else:
        what = f"{row['sources']} src"
    label = f"{what}\n{row['snr_db']:g} dB"
    return label if row["synthesis"] == "matched" else f"{label}\n{row['synthesis']}"


def _plot(result: dict, out: OutputDir) -> None:
    import matplotlib
    matplotlib.use("Agg")
    from matplotlib import pyplot as plt

    from sim.figures import plain_log_ticks

    azimuths = np.asarray(result["azimuths_deg"])
    fig, (ax, right) = plt.subplots(1, 2, figsize=(11, 4.5))
    for label, errors in result["per_azimuth"].items():
        ax.plot(azimuths, errors, marker=".", label=label.replace("snr", "SNR ") + " dB")
    ax.set_xlabel("source azimuth (degrees, +90 = left)")
    ax.set_ylabel("raw lateral RMS error (degrees)")
    ax.set_title("One broadband source, still head, matched head")
    ax.set_yscale("log")
    plain_log_ticks(ax.yaxis)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.16), ncol=4, fontsize=8)  # off the lines
    # the synthesis head against the one the expert inverts, 20 dB (linear: a head whose
    # ITD reaches the expert's largest on the axis is placed there exactly, error 0)
    if "snr20" in result["per_azimuth"]:
        right.plot(azimuths, result["per_azimuth"]["snr20"], marker=".", label="matched")
    for label, errors in result["mismatch_per_azimuth"].items():
        right.plot(result["mismatch_azimuths_deg"], errors, marker=".", label=label)
    right.set_xlabel("source azimuth (degrees, +90 = left)")
    right.set_ylabel("raw lateral RMS error (degrees)")
    right.set_title("Synthesis head vs the expert's, 20 dB, still head")
    right.grid(True, alpha=0.3)
    right.legend(loc="upper center", bbox_to_anchor=(0.5, -0.16), ncol=3, fontsize=8)
    fig.tight_layout()
    fig.savefig(out.path("error_vs_azimuth.png"), dpi=120)
    plt.close(fig)

    rows = result["rows"]
    labels = list(dict.fromkeys(_group_label(r) for r in rows))
    fig, ax = plt.subplots(figsize=(max(7.0, 0.75 * len(labels) + 2.0), 4.5))
    x = np.arange(len(labels))
    for offset, head in ((-0.2, "static"), (0.2, "turn")):
        values = [next((r["front_back_confusion"] for r in rows
                        if _group_label(r) == lab and r["head"] == head), math.nan)
                  for lab in labels]
        bars = ax.bar(x + offset, np.asarray(values) * 100, width=0.4,
                      label="still head" if head == "static" else "one 20° turn")
        ax.bar_label(bars, fmt="%.0f", fontsize=7)  # a 0 shows as 0, not as a missing bar
    ax.set_xticks(x, labels, fontsize=8)
    ax.set_ylabel("front/back confusions (%)")
    ax.set_title("Front/back confusion of tracked azimuths")
    ax.legend(loc="upper left", bbox_to_anchor=(1.0, 1.0))   # off the bars' labels
    fig.tight_layout()
    fig.savefig(out.path("front_back_confusion.png"), dpi=120)
    plt.close(fig)


def register(subparsers) -> None:
    """Add the ``localise-eval`` sub-command."""
    parser = subparsers.add_parser(
        "localise-eval", help="localisation-accuracy suite (ITD/ILD synthesis, GCC-PHAT, Kalman)",
        description=__doc__.split("\n\n")[0])
    add_suite_arguments(parser, "runs/localise-eval",
                        "coarse sweep that runs in a few seconds: 30° azimuth steps, SNR "
                        "0/10/20 dB, 1 and 3 sources, 0.8 s runs, and the talker and "
                        "mismatched-head rows at 4 azimuths, 1 s talker runs (the full "
                        "sweep: 5°, 0-40 dB, 1-3 sources, 1 s, 2 s talker runs), so its "
                        "figures differ from the full sweep's")
    add_expert_arguments(parser)
    parser.set_defaults(func=main)


#: The files the suite writes in its output folder.
PRODUCTS = ("localisation.json", "error_vs_azimuth.png", "front_back_confusion.png")


def main(args: argparse.Namespace) -> int:
    """Run the suite, print the table, write the files."""
    from threadpoolctl import threadpool_limits

    check_suite_arguments(args, PRODUCTS)
    localisation, tracking = expert_configs(args)
    options = {"localisation": list(args.localisation), "tracking": list(args.tracking)}
    given = [*options["localisation"], *options["tracking"]]
    start = time.perf_counter()
    # One BLAS thread, as dwmod cosim runs: the products are small, and with two threads
    # the GCC-PHAT's matrix product sums in another order, which moved a few figures in
    # their last digit from one machine's core count to another's.
    with threadpool_limits(limits=1):
        result = run_suite(args.quick, args.seed, localisation=localisation, tracking=tracking)
    elapsed = time.perf_counter() - start
    with OutputDir(args.out, products=PRODUCTS) as out:
        atomic_write_json(out.path("localisation.json"),
                          {**result["summary"], "expert_options": options,
                           "table": result["rows"],
                           "raw_rms_by_azimuth_deg": result["per_azimuth"],
                           "azimuths_deg": result["azimuths_deg"],
                           "mismatch_raw_rms_by_azimuth_deg": result["mismatch_per_azimuth"],
                           "mismatch_azimuths_deg": result["mismatch_azimuths_deg"]})
        _plot(result, out)
    if given:
        print(f"the localisation expert's options: {', '.join(given)} (the others its defaults)")
    print(format_table(result["rows"]))
    print()
    print(format_summary(result["summary"]))
    print(f"wrote {args.out}/{', '.join(PRODUCTS)} ({elapsed:.1f} s)")
    return 0
