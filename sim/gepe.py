"""GEPE, the generator of environments and perceptual events (paper §IV-A), and the
label-level closed loop that runs it with the model.

Each frame the generator outputs what the experts would: every present object's angle, its
audio label, and its visual label only while the object is inside the field of view of the
current head direction (the empty label otherwise). With probability ε (Eq. 11) an
expert's label is replaced by a wrong one, drawn uniformly from the other labels of the
modality's set (the empty label included, as 𝒜 and 𝒱 of Eq. 12 include ∅).

Randomness: each run has its own stream, spawned from the run's seed with
``np.random.SeedSequence(seed).spawn(n_runs)``, and all of a run's draws are taken from it
up front, one uniform per frame, object and modality. A run's labels therefore depend on
its seed only, never on how many runs are computed together.

References
----------
Cohen-Lhyver et al. (2015), §IV-A, Eq. (11).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from dwmod import DynamicWeighting, ModelConfig, Observations
from dwmod.weights import Strategy
from sim.scenario import Scenario


def wrap_angle(angle: np.ndarray) -> np.ndarray:
    """Wrap radians to [-π, π] (x - 2π round(x / 2π))."""
    angle = np.asarray(angle, dtype=float)
    return angle - (2.0 * np.pi) * np.rint(angle * (0.5 / np.pi))


def wrap_angle_float(angle: float) -> float:
    """:func:`wrap_angle` of one angle, rad, in plain floats, for per-track bookkeeping
    where numpy's cost per call would be most of the work: the same operations (Python's
    ``round``, like ``np.rint``, rounds half to even), so the same bits; NaN for a
    non-finite angle and 0.0 for -0.0, as numpy gives (``round`` returns an int, whose
    product with 2π would keep the sign of -0.0)."""
    if not math.isfinite(angle):
        return math.nan
    if angle == 0.0:
        return 0.0
    return angle - (2.0 * math.pi) * round(angle * (0.5 / math.pi))


def _index_dtype(count: int) -> type:
    """Bytes for indices below ``count`` (labels, objects), wider past 127 of them."""
    return np.int8 if count <= np.iinfo(np.int8).max else np.int32


def run_seeds(seed: int, n_runs: int) -> list[np.random.SeedSequence]:
    """One independent seed sequence per run: ``SeedSequence(seed).spawn(n_runs)``."""
    return np.random.SeedSequence(seed).spawn(n_runs)


class LabelGenerator:
    """The generator for a batch of runs of one scenario.

    All draws are made up front: for every frame, run, object and modality the label the
    expert gives when the object is in view and the one it gives when it is not, so that
    :meth:`observe` only selects by the current head direction.

    Parameters
    ----------
    scenario : Scenario
    seeds : sequence of np.random.SeedSequence
        One per run; the batch size is ``len(seeds)``.
    corrupt_empty : bool
        Whether the experts also err when their true output is the empty label (an
        out-of-view object, a silent one). Default False: an expert with no input reports
        nothing, and Eq. (11) applies to the labels it does produce. With True, a label
        an expert makes up for no input is reported as one it sensed (``sensed``), as the
        model cannot tell it from a real one.
    sound_activity : np.ndarray of bool, optional
        Whether each object's sound is on, ``(n_frames, n_objects, n_runs)``: the sound
        activity whose onsets the reflex strategy reacts to (``Observations.active``).
        Default: on whenever the object's true audio label is not empty, so a sound has one
        onset per labelled stretch. A sound with pauses (a talker between phrases) is
        given here; its labels still follow the scenario.
    """

    def __init__(self, scenario: Scenario, seeds, corrupt_empty: bool = False,
                 sound_activity: np.ndarray | None = None):
        self.scenario = scenario
        seeds = list(seeds)
        self.n_runs = B = len(seeds)
        self.corrupt_empty = bool(corrupt_empty)
        J, M, T = scenario.n_objects, scenario.n_modalities, scenario.n_frames
        true = scenario.true_labels()                                   # (T, J, M)
        self._present = scenario.presence()                             # (T, J)
        self._needs_view = np.array([m.needs_view for m in scenario.modalities])
        sound = scenario.audio_index
        self._sound_needs_view = bool(self._needs_view[sound])
        hidden = np.where(self._needs_view, 0, true)                    # out of view
        # labels in bytes, the model's vote tally's layout; wider for a modality of more
        # than 127 labels
        sizes = [len(m.labels) for m in scenario.modalities]
        self._label_dtype = _index_dtype(max(sizes))
        self._sizes = np.array(sizes, dtype=self._label_dtype)
        # The constants of Eq. (11) laid out as one run's draws, (T, J, M), so that numpy
        # runs each step of the corruption in one loop over a run's draws, not in loops
        # of M elements (the modalities, innermost).
        self._draw_sizes = np.broadcast_to(self._sizes, (T, J, M)).copy()
        self._draw_present = np.broadcast_to(self._present[..., None], (T, J, M)).copy()
        # Stored objects first, runs last, (T, J, [M,] B): the layout the model computes in.
        self._sensed_seen = true != 0                                   # (T, J, M)
        # The same for every run: broadcast views, no memory per run.
        present_tjb = np.broadcast_to(self._present[..., None], (T, J, B))
        self._present_tjb = present_tjb
        self._active_seen = np.broadcast_to(
            self._present[..., None] & self._sensed_seen[..., sound, None], (T, J, B))
        self._active_hidden = np.broadcast_to(
            self._present[..., None] & (hidden[..., sound, None] != 0), (T, J, B))
        if sound_activity is not None:
            on = np.asarray(sound_activity, dtype=bool)
            if on.shape != (T, J, B):
                raise ValueError(f"sound_activity must have shape (n_frames, n_objects, "
                                 f"n_runs) = {(T, J, B)}, got {on.shape}")
            self._active_seen = self._active_seen & on
            self._active_hidden = self._active_hidden & on
        # One uniform per (frame, object, modality) and run, from the run's own stream.
        rate_seen, rate_hidden = self._rates_for(true), self._rates_for(hidden)
        seen = np.empty((B, T, J, M), dtype=self._label_dtype)
        unseen = np.empty((B, T, J, M), dtype=self._label_dtype) if corrupt_empty else None
        chunk = 64  # runs whose draws are corrupted together (speed only)
        for start in range(0, B, chunk):
            rows = slice(start, min(start + chunk, B))
            uniform = np.stack([np.random.default_rng(seq).random((T, J, M), dtype=np.float32)
                                for seq in seeds[rows]])
            seen[rows] = self._corrupt(true, rate_seen, uniform)
            if corrupt_empty:
                unseen[rows] = self._corrupt(hidden, rate_hidden, uniform)
        self._labels_seen = np.ascontiguousarray(seen.transpose(1, 2, 3, 0))
        self._labels_hidden = (None if unseen is None
                               else np.ascontiguousarray(unseen.transpose(1, 2, 3, 0)))
        self._azimuth = np.repeat(scenario.azimuths[:, None], B, axis=1)  # (J, B)
        self._cos = np.cos(scenario.azimuths)[:, None]
        self._sin = np.sin(scenario.azimuths)[:, None]
        self._cos_half_fov = np.cos(0.5 * min(scenario.field_of_view, 2.0 * np.pi)) - 1e-12
        self._view_mask = self._needs_view[:, None]                      # (M, 1)

    def _rates_for(self, true: np.ndarray) -> np.ndarray:
        """ε of each true label, ``(T, J, M)`` float32."""
        rates = self.scenario.error_rate_table()                        # (J, M, L)
        J, M = true.shape[1:]
        return rates[np.arange(J)[:, None], np.arange(M), true].astype(np.float32)

    def _corrupt(self, true: np.ndarray, rate: np.ndarray, uniform: np.ndarray) -> np.ndarray:
        """Eq. (11): labels ``(runs, T, J, M)`` from the true ``(T, J, M)`` and one uniform
        per draw ``(runs, T, J, M)`` (int8, or int32 for a modality of more than 127
        labels)."""
        sizes = self._draw_sizes
        wrong = uniform < rate
        if not self.corrupt_empty:
            wrong &= true != 0
        # p(label = true) = 1 - ε  (Eq. 11); a wrong label is uniform over the others:
        # u / ε is uniform on [0, 1) given u < ε, so it picks one of the |L| - 1 others.
        # (ε = 0 draws are never wrong; dividing them by 1 keeps the arithmetic finite.)
        scaled = uniform / np.where(rate > 0, rate, np.float32(1.0))
        scaled *= (sizes - 1).astype(np.float32)
        pick = np.minimum(scaled.astype(self._label_dtype), sizes - 2)  # floor, as u / ε < 1
        # (true + offset) mod |L|, offset = pick + 1 in [1, |L| - 1] for a wrong label, in
        # the labels' own bytes: true - |L| + offset lies in [-|L|, |L| - 2]
        labels = (true.astype(self._label_dtype) - sizes) + wrong * (pick + 1)
        labels += sizes * (labels < 0)
        return labels * self._draw_present

    def visible(self, head_yaw: np.ndarray) -> np.ndarray:
        """Whether each object is in the field of view, ``(n_runs, n_objects)``.

        |wrap(θ_j - yaw)| <= fov/2  ⇔  cos(θ_j - yaw) >= cos(fov/2), for fov <= 2π.

        Parameters
        ----------
        head_yaw : np.ndarray
            World azimuth the head faces, radians, ``(n_runs,)``.
        """
        return self._visible(head_yaw).T

    def _visible(self, head_yaw: np.ndarray) -> np.ndarray:
        yaw = np.asarray(head_yaw, dtype=float)
        cos_offset = self._cos * np.cos(yaw) + self._sin * np.sin(yaw)   # (J, B)
        return cos_offset >= self._cos_half_fov

    def observe(self, n: int, head_yaw: np.ndarray) -> Observations:
        """The experts' outputs at frame ``n`` for a head facing ``head_yaw`` (``(n_runs,)``,
        world radians). The arrays are batch-first views of objects-first storage."""
        hidden = ~self._visible(head_yaw)                               # (J, B)
        hide = hidden[:, None] & self._view_mask                        # (J, M, B)
        if self._labels_hidden is None:
            labels = self._labels_seen[n] * ~hide
        else:
            labels = np.where(hide, self._labels_hidden[n], self._labels_seen[n])
        sensed = self._sensed_seen[n][..., None] & ~hide
        if self.corrupt_empty:
            sensed = sensed | (labels != 0)    # a made-up label looks sensed to the model
        active = (np.where(hidden, self._active_hidden[n], self._active_seen[n])
                  if self._sound_needs_view else self._active_seen[n])
        return Observations(azimuth=self._azimuth.T, labels=labels.transpose(2, 0, 1),
                            present=self._present_tjb[n].T, active=active.T,
                            sensed=(sensed & self._present_tjb[n][:, None]).transpose(2, 0, 1))


class HeadKinematics:
    """The head's yaw at the label level: instant turns, or a maximum angular velocity.

    Parameters
    ----------
    rest : float
        Initial yaw, world radians.
    max_speed : float or None
        rad/s; ``None`` for instant turns.
    frame_s : float
        Frame length, s.
    n_runs : int
    yaw_range : (float, float), optional
        The range of a neck joint that cannot turn past its stops, rad (the robot's is
        ±180°, so a turn from 150° to -100° goes the long way, through 0°). ``None``
        (default): turns take the shorter way round, as the paper's head does.
    """

    def __init__(self, rest: float, max_speed: float | None, frame_s: float, n_runs: int,
                 yaw_range: tuple[float, float] | None = None):
        self.yaw = np.full(n_runs, float(rest))
        self.max_step = None if max_speed is None else max_speed * frame_s
        self.yaw_range = yaw_range

    def follow(self, order: np.ndarray) -> np.ndarray:
        """Move toward the ordered azimuths for one frame; return the new yaw."""
        if self.yaw_range is None:
            error = wrap_angle(np.asarray(order) - self.yaw)
        else:
            error = np.clip(wrap_angle(np.asarray(order)), *self.yaw_range) - self.yaw
        if self.max_step is not None:
            error = np.clip(error, -self.max_step, self.max_step)
        self.yaw = wrap_angle(self.yaw + error)
        return self.yaw


@dataclass(frozen=True)
class LabelRun:
    """Per-frame record of a batch of label-level runs.

    Attributes
    ----------
    focus : np.ndarray
        Object index the motor order comes from (-1 rest), ``(n_runs, n_frames)``, int8
        (int32 for a scenario of more than 127 objects).
    yaw : np.ndarray
        Head yaw after the frame's movement, radians, ``(n_runs, n_frames)``, float32.
    """

    focus: np.ndarray
    yaw: np.ndarray


def simulate(scenario: Scenario, strategies, seeds, config: ModelConfig | None = None,
             batch_size: int = 1000, corrupt_empty: bool = False,
             progress=None, sound_activity: np.ndarray | None = None,
             yaw_range: tuple[float, float] | None = None) -> dict[str, LabelRun]:
    """Run the label-level closed loop: generator → model → head → what is visible.

    Each strategy runs on the same draws (the same seeds), so strategies are compared on
    identical classification errors.

    Parameters
    ----------
    scenario : Scenario
    strategies : str, Strategy, or a sequence of them
        Names from :data:`dwmod.STRATEGIES`, or :class:`dwmod.weights.Strategy` instances
        (the results are keyed by their ``name``).
    seeds : sequence of np.random.SeedSequence
        One per run (see :func:`run_seeds`).
    config : ModelConfig, optional
    batch_size : int
        Runs computed together. Affects speed and memory only, never the results.
    corrupt_empty : bool
        See :class:`LabelGenerator`.
    progress : callable, optional
        Called with the number of frames just simulated (for a progress bar).
    sound_activity : np.ndarray of bool, optional
        Each run's sound activity, ``(n_runs, n_frames, n_objects)``; see
        :class:`LabelGenerator`.
    yaw_range : (float, float), optional
        See :class:`HeadKinematics`.

    Returns
    -------
    dict
        :class:`LabelRun` per strategy name.
    """
    chosen = [strategies] if isinstance(strategies, (str, Strategy)) else list(strategies)
    names = [s if isinstance(s, str) else s.name for s in chosen]
    if len(set(names)) < len(names):
        raise ValueError(f"strategies must have different names, got {names}")
    seeds = list(seeds)
    if isinstance(batch_size, bool) or not isinstance(batch_size, int) or batch_size < 1:
        raise ValueError(f"batch_size must be an integer >= 1, got {batch_size!r}")
    n_runs, T = len(seeds), scenario.n_frames
    if sound_activity is not None and np.shape(sound_activity) != (n_runs, T, scenario.n_objects):
        raise ValueError(f"sound_activity must have shape (n_runs, n_frames, n_objects) = "
                         f"{(n_runs, T, scenario.n_objects)}, got {np.shape(sound_activity)}")
    if sound_activity is not None:
        sound_activity = np.asarray(sound_activity, dtype=bool)
    # the focus in bytes, wider for a scenario of more than 127 objects
    runs = {name: LabelRun(focus=np.empty((n_runs, T), dtype=_index_dtype(scenario.n_objects)),
                           yaw=np.empty((n_runs, T), dtype=np.float32)) for name in names}
    label_counts = [len(m.labels) for m in scenario.modalities]
    for start in range(0, n_runs, batch_size):
        batch = seeds[start:start + batch_size]
        rows = slice(start, start + len(batch))
        activity = (None if sound_activity is None
                    else np.moveaxis(sound_activity[rows], 0, -1))
        generator = LabelGenerator(scenario, batch, corrupt_empty=corrupt_empty,
                                   sound_activity=activity)
        for name, strategy in zip(names, chosen):
            model = DynamicWeighting(label_counts, scenario.n_objects, len(batch), strategy,
                                     config, rest_azimuth=scenario.rest_azimuth)
            head = HeadKinematics(scenario.rest_azimuth, scenario.max_speed,
                                  scenario.frame_s, len(batch), yaw_range)
            focus, yaw = runs[name].focus, runs[name].yaw
            for n in range(T):
                order = model.step(generator.observe(n, head.yaw))
                focus[rows, n] = order.focus
                yaw[rows, n] = head.follow(order.azimuth)
            if progress is not None:
                progress(T * len(batch))
    return runs
