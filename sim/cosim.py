"""The closed loop of the co-simulation: DWmod turns the PyBullet head from its own ears
and eyes.

One call of :meth:`CoSimulation.step` is one 20 ms frame, and reads top to bottom as the
data flows, one object per stage:

1. **world** — physics substeps; bodies move, appear, disappear (:class:`sim.world.World`).
   Frame ``n`` reads the world stepped to frame ``n + 1``, its state at the frame's end:
   a body is there a frame before its labels begin, and on the scenario's last frame,
   past its end, no body is (the logs' last row has no tracks);
2. **ears** — each sounding object's source emits a frame, rendered at the two
   microphones from their PyBullet poses (:class:`sim.binaural.BinauralRenderer`);
3. **localisation** — GCC-PHAT/ILD cues and Kalman tracks in world azimuth
   (:class:`robot.localisation.LocalisationExpert`), or, to measure the loop without
   its errors, ground-truth tracks (``localiser="oracle"``, :class:`OracleTracks`);
4. **audio labels** — the sound class behind each track, with errors at ε(a)
   (:class:`robot.audio_labels.AudioLabelExpert`);
5. **eyes** — every ``camera_every`` frames the head camera renders and the visual
   expert labels each track from the image, with errors at ε(v)
   (:class:`robot.vision.VisualLabelExpert`); between renders a track keeps its last
   visual label;
6. **objects** — tracks become DWmod's object slots: a slot per track, a new object at
   track birth (:class:`TrackSlots`), present while its track is heard or seen;
7. **model** — DWmod's motor order, a world azimuth (:class:`dwmod.DynamicWeighting`);
8. **joints** — the order becomes the neck yaw target, reached under the head's velocity
   limit during the next frame's physics (an order within the neck's 0.5° deadband of
   its target leaves it as it is).

The frame rate (20 ms) and the physics step (``physics_substeps`` per frame) stay apart,
as dm_control keeps its control and physics rates. Every random stream is spawned from the
run's seed: world, each source, the background noise, each label expert.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from dwmod import DynamicWeighting, ModelConfig, Observations
from robot import binaural_model as bm
from robot.audio_labels import AudioLabelConfig, AudioLabelExpert
from robot.binaural_model import head_yaw_from_rotation
from robot.localisation import LocalisationExpert, LocaliserConfig, Track, TrackerConfig
from robot.vision import VisionConfig, VisualLabelExpert
from sim.binaural import BinauralConfig, BinauralRenderer
from sim.gepe import wrap_angle, wrap_angle_float
from sim.scenario import Scenario
from sim.sources import SOURCE_CLASSES, check_sampling_rate, make_source
from sim.world import World

#: Where an absent object's (silent) source is parked for the renderer, m, from the head.
_PARKED_OFFSET = np.array([3.0, 0.0, 0.0])
#: Where the loop's tracks can come from (``CosimConfig.localiser``).
LOCALISERS = ("binaural", "oracle")


@dataclass(frozen=True)
class CosimConfig:
    """Settings of one co-simulation run.

    Attributes
    ----------
    strategy : str
        A name registered in :data:`dwmod.STRATEGIES` (``dynamic``, ``binary``,
        ``reflex``, or one a user added).
    model : ModelConfig
        DWmod's options.
    error_rate : float or None
        ε of both label experts for every object; ``None`` keeps the scenario's.
    fs : float
        Audio sampling rate, Hz (>= 8000).
    snr_db : float
        Diffuse background noise level: ``snr_reference_db_spl - snr_db``.
    snr_reference_db_spl : float
        Level the SNR refers to, dB SPL (a talker at 1 m by default).
    camera_every : int or None
        Render the head camera every k-th frame (1: every 20 ms frame; 5: 10 Hz).
        ``None`` (default): the scenario's ``world.camera.every_n_frames`` (1 unless it
        says otherwise).
    n_slots : int
        DWmod object slots; a track that finds none takes the slot of the track gone the
        longest.
    levels_db_spl : dict
        Source level at 1 m per sound class, dB SPL, for the classes whose typical level
        (``typical_level_db_spl`` of their class in :data:`sim.sources.SOURCE_CLASSES`,
        read when the run starts) it overrides; empty by default.
    truth_gate : float
        Largest azimuth difference, rad, for the simulation to say which source a track
        follows (ground truth for the audio-label expert and the evaluation), from the
        track or, while no track is at the source, from its mirror image (see
        :func:`mirror_images`).
    reid_gate : float
        A new track born this close (rad) to where a track now gone was last seen
        continues that track's object (see :class:`TrackSlots`).
    activity_hangover_s : float
        A track counts as sounding until this long after its last measurement, s (for
        the sound onsets the reflex strategy reacts to); an object is present to the
        model while its track sounds or the camera sees it.
    neck_deadband : float
        An order within this of the neck's current yaw target leaves the target as it
        is, rad (0.5° by default; 0 follows every order). While the head holds a talker,
        the order follows the track's estimate, which moves by hundredths to tenths of a
        degree from frame to frame: a servo loop of a real neck ignores such corrections
        (far below the 10° within which the head counts as facing, and below a pixel of
        the 160×120 camera, 0.375°), and a head that does not move keeps its last camera
        image and its ears' filters. On 192 runs at 10 Hz it changed the fire turns within
        1 s from 158 to 154 and the time on target from 0.598 to 0.604 (noise); with the
        camera every frame the loop runs 11.0× real time instead of 9.0×
        (``benchmarks/bench_cosim.py``).
    localiser : {"binaural", "oracle"}
        Where the tracks come from: the localisation expert on the ear signals
        (default), or the ground truth (:class:`OracleTracks`), so that what the rest of
        the loop does with perfect localisation can be measured against it.
    localisation : LocaliserConfig or None
        The localisation expert's cue options (e.g. ``noise_weighting``); its ``fs`` and
        ``frame_s`` are replaced by the loop's. ``None``: the defaults.
    tracking : TrackerConfig or None
        The expert's tracker options; its ``frame_s`` is replaced by the loop's.
        ``None``: the defaults.
    keep_audio : bool
        Keep the ear signals of the run (for the WAV file).
    keep_images : bool
        Keep every rendered camera image (for the video).
    """

    strategy: str = "dynamic"
    model: ModelConfig = field(default_factory=ModelConfig)
    error_rate: float | None = None
    fs: float = 16000.0
    snr_db: float = 20.0
    snr_reference_db_spl: float = SOURCE_CLASSES["talking"].typical_level_db_spl
    camera_every: int | None = None
    n_slots: int = 8
    levels_db_spl: dict = field(default_factory=dict)
    truth_gate: float = math.radians(20.0)
    reid_gate: float = math.radians(10.0)
    activity_hangover_s: float = 0.3
    neck_deadband: float = math.radians(0.5)
    localiser: str = "binaural"
    localisation: LocaliserConfig | None = None
    tracking: TrackerConfig | None = None
    keep_audio: bool = False
    keep_images: bool = False

    def __post_init__(self):
        from dwmod import STRATEGIES

        if self.strategy not in STRATEGIES:
            raise ValueError(f"CosimConfig.strategy must be one of {', '.join(STRATEGIES)}, "
                             f"got {self.strategy!r}")
        if not isinstance(self.model, ModelConfig):
            raise TypeError(f"CosimConfig.model must be a dwmod.ModelConfig, "
                             f"got {type(self.model).__name__}")
        if self.error_rate is not None and (
                isinstance(self.error_rate, bool) or not isinstance(self.error_rate, (int, float))
                or not 0.0 <= self.error_rate <= 1.0):
            raise ValueError(f"CosimConfig.error_rate must be a number in [0, 1] or None, "
                             f"got {self.error_rate!r}")
        check_sampling_rate(self.fs, "CosimConfig.fs")
        for name in ("snr_db", "snr_reference_db_spl"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) \
                    or not math.isfinite(value):
                raise ValueError(f"CosimConfig.{name} must be a finite number, got {value!r}")
        if self.camera_every is not None and (
                isinstance(self.camera_every, bool) or not isinstance(self.camera_every, int)
                or self.camera_every < 1):
            raise ValueError(f"CosimConfig.camera_every must be an integer >= 1 or None, "
                             f"got {self.camera_every!r}")
        if isinstance(self.n_slots, bool) or not isinstance(self.n_slots, int) or self.n_slots < 1:
            raise ValueError(f"CosimConfig.n_slots must be an integer >= 1, got {self.n_slots!r}")
        if not (math.isfinite(self.neck_deadband) and 0.0 <= self.neck_deadband < math.pi):
            raise ValueError(f"CosimConfig.neck_deadband must be in [0, π) rad, "
                             f"got {self.neck_deadband!r}")
        if self.localiser not in LOCALISERS:
            raise ValueError(f"CosimConfig.localiser must be one of {', '.join(LOCALISERS)}, "
                             f"got {self.localiser!r}")
        for name, kind in (("localisation", LocaliserConfig), ("tracking", TrackerConfig)):
            value = getattr(self, name)
            if value is not None and not isinstance(value, kind):
                raise TypeError(f"CosimConfig.{name} must be a robot.localisation."
                                f"{kind.__name__} or None, got {type(value).__name__}")


@dataclass(frozen=True)
class FrameRecord:
    """What one frame of the loop logs.

    Attributes
    ----------
    frame : int
    head_yaw : float
        Neck yaw at the end of the frame's physics, world rad.
    motor : float
        DWmod's motor order θ_m, world rad.
    focus_slot : int
        DWmod object slot the order comes from (the attended object), -1 for none.
    focus_track : int
        Id of the track now in that slot, -1 for none.
    focus_object : int
        Scenario id of the object that track follows (ground truth), 0 for none.
    triggered : bool
    tracks : tuple
        ``(track id, world azimuth rad, active, audio label, visual label, weight,
        object id)`` per confirmed track; the labels are indices into the scenario's
        label sets (0 is ∅), the weight NaN for a track that holds no object, the object
        id the scenario's (0 for none; ground truth).
    true_azimuth : np.ndarray
        World azimuth of every scenario object from the head, rad, NaN when absent,
        ``(n_objects,)``.
    emitting : np.ndarray of bool
        Which scenario objects' sources sounded in this frame (ground truth, ``(n_objects,)``):
        present, their audio label not empty, and not in a pause of their sound (a frame
        of exact silence, such as a talker between phrases).
    """

    frame: int
    head_yaw: float
    motor: float
    focus_slot: int
    focus_track: int
    focus_object: int
    triggered: bool
    tracks: tuple
    true_azimuth: np.ndarray
    emitting: np.ndarray


class SoundScene:
    """The sound every scenario object emits: one seeded source per sound class it uses,
    sounding while the object is present and its true audio label is that class.

    Parameters
    ----------
    scenario : Scenario
    fs : float
        Sampling rate, Hz.
    levels_db_spl : dict
        Level at 1 m per class, dB SPL, for objects whose body does not set it; a class
        not in it sounds at the typical level of its source model.
    seeds : sequence of np.random.SeedSequence
        One per object.
    """

    def __init__(self, scenario: Scenario, fs: float, levels_db_spl: dict, seeds):
        self.audio = scenario.modalities[scenario.audio_index]
        # each object's audio labels as a list: read one item a frame, and a numpy item
        # costs several times a list's
        self._tracks = [o.labels[scenario.audio_index].tolist() for o in scenario.objects]
        self._sources = []
        for obj, track, seq in zip(scenario.objects, self._tracks, seeds):
            classes = sorted(set(track) - {0})
            rngs = seq.spawn(len(classes))
            own = dict(obj.body.levels_db_spl) if obj.body is not None else {}
            sources = {}
            for label, rng_seq in zip(classes, rngs):
                kind = self.audio.labels[label]
                model = kind if kind in SOURCE_CLASSES else "noise"  # no model: noise
                level = own.get(kind, levels_db_spl.get(
                    kind, levels_db_spl.get(model, SOURCE_CLASSES[model].typical_level_db_spl)))
                sources[label] = make_source(model, fs, level, np.random.default_rng(rng_seq))
            self._sources.append(sources)

    def classes_at(self, frame: int) -> list[str | None]:
        """True sound class of each object at ``frame`` (``None`` when silent)."""
        n = min(frame, len(self._tracks[0]) - 1)
        return [self.audio.labels[t[n]] if t[n] else None for t in self._tracks]

    def next_frame(self, frame: int, n_samples: int) -> tuple[np.ndarray, np.ndarray]:
        """Signals ``(n_objects, n_samples)`` in Pa at 1 m, and which objects sound."""
        n = min(frame, len(self._tracks[0]) - 1)
        signals = np.zeros((len(self._sources), n_samples))
        sounding = np.zeros(len(self._sources), dtype=bool)
        for k, (track, sources) in enumerate(zip(self._tracks, self._sources)):
            label = track[n]
            if label:
                signals[k] = sources[label].next_frame(n_samples)
                sounding[k] = True
        return signals, sounding


class TrackSlots:
    """Tracks → DWmod object slots, with object identity kept across track breaks.

    A track becomes an object when an expert first has an input for it (a sound class
    behind it, or a detection in the image): a track that nobody can label — a ghost of
    the diffuse noise, a reflection — takes no slot, so it can neither count in the
    environment nor, brought near a source later, become a second object of it. A track
    keeps its slot for life. A track that would take a slot within ``reid_gate`` of a
    live track holding one is a second track of that object and gets none (it takes the
    slot over if it outlives the first). One within ``reid_gate`` of where a track now
    gone was last seen continues that object (same slot: sources do not jump, and a
    talker's track breaking in a pause, or a track re-born after a head turn, is the
    same object); otherwise it takes an empty slot, a new object. When every slot is
    held, the slot of the track gone the longest is retired from the model (its object
    stays counted in the environment) and reused.

    Parameters
    ----------
    n_slots : int
    reid_gate : float
        rad.
    """

    def __init__(self, n_slots: int, reid_gate: float):
        self.n_slots = n_slots
        self.reid_gate = reid_gate
        self.track_of_slot = np.full(n_slots, -1, dtype=np.int64)
        # per slot, the frame and world azimuth its track was last seen at (lists: written
        # every frame, read as arrays only when a track takes a slot)
        self._last_seen = [-1] * n_slots
        self._last_azimuth = [0.0] * n_slots

    def assign(self, track_ids, azimuths, frame: int,
               perceived=None) -> tuple[np.ndarray, np.ndarray]:
        """Slot of each track ``(n_tracks,)`` (-1 for a track that is no object: a second
        track of an object already held, or one never perceived), and the slots whose
        objects must be retired before the new tracks take them ``(n_slots,)`` bool.

        Parameters
        ----------
        track_ids : sequence of int
        azimuths : np.ndarray
            World azimuth of each track, rad, ``(n_tracks,)``.
        frame : int
        perceived : np.ndarray of bool, optional
            Whether an expert has an input for each track now ``(n_tracks,)``; a track
            without a slot takes one only on such a frame. All by default.
        """
        # The bookkeeping in plain Python: a handful of tracks and slots a frame, and a
        # numpy call costs more than a loop over them; a track that needs a slot is rare.
        perceived = ([True] * len(track_ids) if perceived is None
                     else np.asarray(perceived, dtype=bool).tolist())
        freed = np.zeros(self.n_slots, dtype=bool)
        holders = self.track_of_slot.tolist()
        slot_of: dict[int, int] = {}
        for slot, track in enumerate(holders):
            slot_of.setdefault(track, slot)
        track_ids = [int(track) for track in track_ids]
        held = [slot_of.get(track, -1) for track in track_ids]
        slots = np.array(held, dtype=np.int64)
        # the tracks that take a slot now (rare): the live slots only for them
        needing = [k for k, (slot, seen) in enumerate(zip(held, perceived)) if slot < 0 and seen]
        if needing:
            live = set(track_ids)
            alive = np.array([track in live for track in holders], dtype=bool)
            held_now = any(slot >= 0 for slot in held)
        for k in needing:
            gone = (self.track_of_slot >= 0) & ~alive
            gap = np.abs(wrap_angle(azimuths[k] - np.array(self._last_azimuth)))
            if held_now and ((gap <= self.reid_gate) & alive).any():
                continue                                       # a second track of an object
            nearby = np.flatnonzero(gone & (gap <= self.reid_gate))
            empty = np.flatnonzero(self.track_of_slot < 0)
            if nearby.size:
                slot = nearby[np.argmin(gap[nearby])]         # the same object, re-found
            elif empty.size:
                slot = empty[0]                                # a new object
            else:
                candidates = np.flatnonzero(gone) if gone.any() else np.arange(self.n_slots)
                slot = candidates[np.argmin(np.array(self._last_seen)[candidates])]
                freed[slot] = True                             # a new object, old retired
            self.track_of_slot[slot] = track_ids[k]
            alive[slot] = True
            slots[k] = slot
        last_seen, last_azimuth = self._last_seen, self._last_azimuth
        for slot, azimuth in zip(slots.tolist(), np.asarray(azimuths, dtype=float).tolist()):
            if slot >= 0:
                last_seen[slot] = frame
                last_azimuth[slot] = azimuth
        return slots, freed


class OracleTracks:
    """Ground-truth tracks, in place of the localisation expert's: one per object from the
    first frame it emits while present, at its true world azimuth, measured (``active``)
    on the frames it emits and kept through its pauses until it leaves. An object that
    comes back is a new track. Every other stage of the loop is unchanged, so the
    difference from a run with the expert's tracks is what localisation and tracking do
    to the behaviour.

    Parameters
    ----------
    n_objects : int
    frame_s : float
    """

    def __init__(self, n_objects: int, frame_s: float):
        self.frame_s = frame_s
        self._id = np.zeros(n_objects, dtype=np.int64)        # 0: no track now
        self._born = np.zeros(n_objects, dtype=np.int64)
        self._last = np.zeros(n_objects, dtype=np.int64)
        self._next_id = 1
        self._frame = 0

    def process(self, truth, emitting: np.ndarray) -> tuple[Track, ...]:
        """The tracks of this frame from the world's ground truth (its
        :meth:`sim.world.World.bearings` suffice) and which objects emit sound now
        ``(n_objects,)`` bool, by id."""
        n = self._frame
        self._frame += 1
        self._id[~truth.present] = 0
        heard = np.asarray(emitting, dtype=bool) & truth.present
        for k in np.flatnonzero(heard & (self._id == 0)):
            self._id[k], self._born[k] = self._next_id, n
            self._next_id += 1
        self._last[heard] = n
        dt = self.frame_s
        tracks = [Track(id=int(self._id[k]), azimuth_world=float(truth.azimuth_world[k]),
                        variance=0.0, rate=0.0, active=bool(heard[k]),
                        front_back_resolved=True, age_s=(n - self._born[k]) * dt,
                        silent_s=(n - self._last[k]) * dt)
                  for k in np.flatnonzero(self._id)]
        return tuple(sorted(tracks, key=lambda t: t.id))


class CoSimulation:
    """One co-simulation run of a physical scenario.

    Parameters
    ----------
    scenario : Scenario
        With physical fields, or label-level (default bodies are used).
    config : CosimConfig
    seed : np.random.SeedSequence or int
        The run's seed; every stream of the run is spawned from it (an integer ``s`` is
        ``SeedSequence(s)``; ``dwmod cosim`` gives run ``r`` the ``r``-th child of its
        ``--seed``).
    """

    def __init__(self, scenario: Scenario, config: CosimConfig,
                 seed: np.random.SeedSequence | int):
        if isinstance(seed, (int, np.integer)) and not isinstance(seed, bool):
            seed = np.random.SeedSequence(int(seed))
        if not isinstance(seed, np.random.SeedSequence):
            raise TypeError(f"seed must be a numpy.random.SeedSequence or an integer, "
                             f"got {type(seed).__name__}")
        if config.error_rate is not None:
            scenario = scenario.with_error_rate(config.error_rate)
        self.scenario = scenario
        self.config = config
        world_seed, sound_seed, noise_seed, audio_seed, visual_seed = run_streams(seed)
        self.world = World(scenario, np.random.default_rng(world_seed))
        self.head = self.world.head
        #: Frames between camera images: the config's, else the scenario's.
        self.camera_every = (self.world.spec.camera_every if config.camera_every is None
                             else config.camera_every)
        self.n_samples = frame_samples(scenario, config)
        self.sounds = SoundScene(scenario, config.fs, config.levels_db_spl,
                                 sound_seed.spawn(scenario.n_objects))
        self.renderer = BinauralRenderer(
            scenario.n_objects,
            BinauralConfig(fs=config.fs, frame_s=scenario.frame_s, snr_db=config.snr_db,
                           snr_reference_db_spl=config.snr_reference_db_spl),
            np.random.default_rng(noise_seed))
        self.localiser = self.oracle = None
        if config.localiser == "oracle":
            self.oracle = OracleTracks(scenario.n_objects, scenario.frame_s)
        else:
            self.localiser = LocalisationExpert.with_options(
                config.localisation, config.tracking, fs=config.fs, frame_s=scenario.frame_s)
        self._audio_m = scenario.audio_index
        self._visual_m = scenario.visual_index
        rates = scenario.error_rate_table()                     # (J, M, L)
        self.audio_expert = AudioLabelExpert(AudioLabelConfig(
            labels=scenario.modalities[self._audio_m].labels,
            error_rate=_one_rate(rates[:, self._audio_m], scenario.modalities[self._audio_m])))
        self._audio_rng = np.random.default_rng(audio_seed)
        self.visual_expert = None
        if self._visual_m is not None:
            self.visual_expert = VisualLabelExpert(
                VisionConfig(labels=scenario.modalities[self._visual_m].labels,
                             error_rate=_one_rate(rates[:, self._visual_m],
                                                  scenario.modalities[self._visual_m])),
                self.head.camera)
        self._visual_rng = np.random.default_rng(visual_seed)
        self._visual_of_track: dict[int, int] = {}
        # the last frame's track ids and _visual_labels' arrays for them (read, not written)
        self._visual_arrays: tuple | None = None
        self.slots = TrackSlots(config.n_slots, config.reid_gate)
        label_counts = [len(m.labels) for m in scenario.modalities]
        self.model = DynamicWeighting(label_counts, config.n_slots, 1, config.strategy,
                                      config.model, rest_azimuth=scenario.rest_azimuth)
        self.frame = 0
        self._last_yaw: float | None = None
        self.audio: list[np.ndarray] = []
        self.images: list[tuple[int, np.ndarray]] = []

    def close(self) -> None:
        self.world.close()

    def step(self) -> FrameRecord:
        """One 20 ms frame of the closed loop (see the module docstring).

        Raises
        ------
        RuntimeError
            Past the scenario's last frame.
        """
        cfg, n = self.config, self.frame
        if n >= self.scenario.n_frames:
            raise RuntimeError(f"the scenario has {self.scenario.n_frames} frames; "
                               f"frame {n} is past its end")
        # 1. world: physics substeps; bodies move, appear, disappear.
        self.world.step_frame()
        truth = self.world.bearings()  # the part of the ground truth the loop reads
        # 2. ears: the sounding sources at the microphones' poses.
        signals, sounding = self.sounds.next_frame(n, self.n_samples)
        sounding &= truth.present
        frames = self.world.head_frames()
        rotation = frames.head_rotation
        positions = np.where(truth.present[:, None], truth.position_world,
                             frames.head_position + _PARKED_OFFSET)
        ears = self.renderer.render_frame(signals, positions, frames.microphones, rotation,
                                          active=sounding)
        if cfg.keep_audio:
            self.audio.append(ears.astype(np.float32))
        # 3. localisation: tracks in world azimuth. The ears heard the frame while the head
        # moved from its last pose to this one (the renderer interpolates across the
        # frame), so the cues belong with the yaw halfway through it.
        yaw = head_yaw_from_rotation(rotation)
        previous = yaw if self._last_yaw is None else self._last_yaw
        self._last_yaw = yaw
        # (np.logical_or.reduce: ndarray.any without its Python wrapper)
        emitting = sounding & np.logical_or.reduce(signals, axis=1)
        if self.oracle is not None:
            tracks = self.oracle.process(truth, emitting)
        else:
            heard_from = wrap_angle_float(previous + 0.5 * wrap_angle_float(yaw - previous))
            tracks = self.localiser.process(ears, heard_from).tracks
        azimuths = np.array([t.azimuth_world for t in tracks], dtype=float)
        mirrors = mirror_images(azimuths, [t.mirror_world for t in tracks], yaw)
        followed = self._followed_objects(azimuths, mirrors, truth, sounding)
        # 4. audio labels: the class of the source behind each track.
        audio = self._audio_labels(followed, sounding, n)
        # 5. eyes: render every camera_every frames; labels per track from the image.
        visual, visual_sensed = self._visual_labels(tracks, azimuths, n)
        # 6. objects: a model slot per track.
        slots, freed = self.slots.assign([t.id for t in tracks], azimuths, n,
                                         perceived=audio.sensed | visual_sensed)
        if np.logical_or.reduce(freed):
            self.model.retire(freed[None])
        observations = self._observations(tracks, slots, (audio.labels, audio.sensed),
                                          (visual, visual_sensed))
        # 7. model: the motor order.
        order = self.model.step(observations)
        # 8. joints: the order becomes the neck yaw target, under the velocity limit,
        # unless it is within the neck's deadband of the target it has.
        goal = wrap_angle_float(float(order.azimuth[0]))          # the base faces +x
        held = self.head.target
        if held is None or abs(wrap_angle_float(goal - held[0])) >= cfg.neck_deadband:
            self.head.set_target(goal)
        self.frame += 1
        focus_slot = int(order.focus[0])
        focus_track = int(self.slots.track_of_slot[focus_slot]) if focus_slot >= 0 else -1
        records, focus_object = self._track_records(tracks, slots, followed, audio.labels,
                                                    visual, order.weights[0], focus_track)
        yaw, _ = self.head.joint_angles()
        # the fields in order (a frozen dataclass takes positional arguments faster)
        return FrameRecord(n, float(yaw), float(order.azimuth[0]), focus_slot, focus_track,
                           focus_object, bool(order.triggered[0]), records,
                           np.where(truth.present, truth.azimuth_world, np.nan), emitting)

    # ------------------------------------------------------------------ stages
    def _followed_objects(self, azimuths: np.ndarray, mirrors: np.ndarray, truth,
                          sounding) -> np.ndarray:
        """Ground truth: index of the object each track follows, -1 for none: the nearest
        sounding object within ``truth_gate`` of the track, or of its mirror image
        (:func:`mirror_images`; NaN for none) if no track is within the gate of the object
        itself. A source behind the head is first heard at its image in front; its sound
        class is still heard, and the head turn toward it is what tells the sides apart."""
        # in plain floats: a handful of tracks and sources, and numpy's cost per call
        # would be most of the work
        gate = self.config.truth_gate
        followed = [-1] * azimuths.size
        candidates = [k for k, on in enumerate(sounding.tolist()) if on]
        if not followed or not candidates:
            return np.array(followed, dtype=np.int64)
        azimuth_world = truth.azimuth_world.tolist()
        sources = [azimuth_world[k] for k in candidates]
        gap = [[abs(wrap_angle_float(track - source)) for source in sources]
               for track in azimuths.tolist()]
        # A mirror image stands in for a source only while no track is heard at the source
        # itself: the track that is follows it, and the leftover image of an older track
        # would make the one source two objects of its category.
        covered = [any(row[c] <= gate for row in gap) for c in range(len(sources))]
        for k, (row, image) in enumerate(zip(gap, mirrors.tolist())):
            row = [g if seen else min(g, abs(wrap_angle_float(image - source)))
                   for g, seen, source in zip(row, covered, sources)]
            best = min(range(len(row)), key=row.__getitem__)    # the first nearest
            if row[best] <= gate:
                followed[k] = candidates[best]
        return np.array(followed, dtype=np.int64)

    def _audio_labels(self, followed: np.ndarray, sounding: np.ndarray, n: int):
        """The audio expert's labels of the tracks (:class:`robot.label_errors.LabelFrame`)
        from the sound class of the object each follows (``followed``, -1 for none) and
        whether it sounds now (``sounding``, per object)."""
        classes = self.sounds.classes_at(n)
        heard = sounding.tolist()
        followed = followed.tolist()
        source_class = [classes[k] if k >= 0 else None for k in followed]
        track_sounding = np.array([k >= 0 and heard[k] for k in followed], dtype=bool)
        return self.audio_expert.label(source_class, track_sounding, self._audio_rng)

    def _track_records(self, tracks, slots: np.ndarray, followed: np.ndarray,
                       audio: np.ndarray, visual: np.ndarray, weights: np.ndarray,
                       focus_track: int) -> tuple[tuple, int]:
        """:attr:`FrameRecord.tracks` from each track's slot, followed object, audio and
        visual labels, the weight of every slot ``(n_slots,)``; and the scenario id of the
        object the focus track follows (0 for none)."""
        objects = self.scenario.objects
        weights = weights.tolist()
        focus_object = 0
        records = []
        for track, slot, k, audio_label, visual_label in zip(
                tracks, slots.tolist(), followed.tolist(), audio.tolist(), visual.tolist()):
            obj = objects[k].id if k >= 0 else 0
            if track.id == focus_track:
                focus_object = obj
            records.append((track.id, track.azimuth_world, track.active, audio_label,
                            visual_label, weights[slot] if slot >= 0 else float("nan"), obj))
        return tuple(records), focus_object

    def _visual_labels(self, tracks, azimuths: np.ndarray,
                       n: int) -> tuple[np.ndarray, np.ndarray]:
        """Visual label per track, and whether the camera saw anything for it: from a new
        image every :attr:`camera_every` frames, else the track's from the last image."""
        if self.visual_expert is None:
            return np.zeros(len(tracks), dtype=np.int64), np.zeros(len(tracks), dtype=bool)
        if n % self.camera_every == 0:
            image = self.world.render(segmentation=False)
            if self.config.keep_images:
                self.images.append((n, image.rgb))
            frames = self.world.head_frames()
            frame = self.visual_expert.label(image.rgb, frames.camera_position,
                                             frames.camera_rotation, azimuths,
                                             self._visual_rng, origin=frames.head_position)
            self._visual_of_track = {t.id: (v, seen) for t, v, seen in
                                     zip(tracks, frame.labels.tolist(), frame.sensed.tolist())}
            self._visual_arrays = None
        # between images, the same tracks have the same labels: the last frame's arrays
        ids = tuple(t.id for t in tracks)
        if self._visual_arrays is not None and self._visual_arrays[0] == ids:
            return self._visual_arrays[1:]
        seen = [self._visual_of_track.get(t.id, (0, False)) for t in tracks]
        labels = (np.array([v for v, _ in seen], dtype=np.int64),
                  np.array([s for _, s in seen], dtype=bool))
        self._visual_arrays = (ids, *labels)
        return labels

    def _observations(self, tracks, slots, audio, visual) -> Observations:
        """DWmod's input: per slot, the track's azimuth, labels and whether each expert had
        an input for it (a sounding source; a detection in the image), as GEPE gives them.

        An object is present while it is perceived: heard (a measurement within the
        activity hangover) or seen. A track kept through a silence out of view stays an
        object of the environment, with its category, but cannot hold or take the focus,
        as at the label level an object does not outside its presence. (Traced: the old
        track of a source the head had turned to kept the focus, at full weight, for 0.6 s
        after the cues had moved to a new track of the same source.)"""
        J, M = self.config.n_slots, self.scenario.n_modalities
        azimuth = np.zeros((1, J))
        labels = np.zeros((1, J, M), dtype=np.int64)
        sensed = np.zeros((1, J, M), dtype=bool)
        present = np.zeros((1, J), dtype=bool)
        active = np.zeros((1, J), dtype=bool)
        a, v = self._audio_m, self._visual_m
        hangover = self.config.activity_hangover_s
        # per track as Python objects: numpy items cost more than the loop
        heard_labels, heard = (np.asarray(x).tolist() for x in audio)
        seen_labels, seen = (np.asarray(x).tolist() for x in visual)
        for track, slot, heard_label, heard_k, seen_label, seen_k in zip(
                tracks, np.asarray(slots).tolist(), heard_labels, heard, seen_labels, seen):
            if slot < 0:
                continue
            # Sound activity with a hangover, as voice-activity detectors have: a talker's
            # syllables are one sound, not an onset each.
            sounds = track.silent_s <= hangover
            here = sounds or bool(seen_k)
            azimuth[0, slot] = track.azimuth_world
            labels[0, slot, a] = heard_label
            # no expert input for an object not perceived
            sensed[0, slot, a] = bool(heard_k) and here
            if v is not None:
                labels[0, slot, v] = seen_label
                sensed[0, slot, v] = bool(seen_k) and here
            active[0, slot] = sounds
            present[0, slot] = here
        # (azimuth, labels, present, active, sensed): positional, as for FrameRecord
        return Observations(azimuth, labels, present, active, sensed)


def run_streams(seed: np.random.SeedSequence) -> tuple[np.random.SeedSequence, ...]:
    """The seeds of a run's five random streams: the world, the sources, the background
    noise, the audio-label expert and the visual-label expert.

    They are the first five children of ``seed`` (``seed.spawn(5)`` on a new sequence),
    made without spawning from it, so that the same seed gives the same streams however
    often it is asked (:func:`sound_activity` asks again).
    """
    return tuple(np.random.SeedSequence(seed.entropy, spawn_key=(*seed.spawn_key, k),
                                        pool_size=seed.pool_size) for k in range(5))


def frame_samples(scenario: Scenario, config: CosimConfig) -> int:
    """Audio samples per frame."""
    return int(round(config.fs * scenario.frame_s))


def check_frame(scenario: Scenario, config: CosimConfig) -> None:
    """Raise ``ValueError`` when the loop cannot run the scenario's frames at ``config.fs``:
    a frame that is not a whole number of samples (the audio would drift from the frame
    clock), or one outside what the localisation expert takes (1 ms to 1 s, at least 32
    samples). The same checks as :class:`CoSimulation` makes, before any run."""
    BinauralConfig(fs=config.fs, frame_s=scenario.frame_s)
    if config.localiser != "oracle":
        LocalisationExpert.with_options(config.localisation, config.tracking, fs=config.fs,
                                        frame_s=scenario.frame_s)


def sound_activity(scenario: Scenario, config: CosimConfig,
                   seed: np.random.SeedSequence) -> np.ndarray:
    """Which objects' sources sound on each frame of a run, ``(n_frames, n_objects)``
    bool: the ``FrameRecord.emitting`` of every frame of :class:`CoSimulation` with this
    seed, computed from the sources alone.

    What the sources emit depends on the run's seed and the scenario only, not on the
    head, the experts or the strategy, so the label-level twin of many runs gets each
    run's pauses at a small fraction of a run's cost (``dwmod cosim --label-runs``). As in
    :meth:`CoSimulation.step`, frame ``n`` sounds while its object is present in the world
    stepped to frame ``n + 1``.
    """
    sound_seed = run_streams(seed)[1]
    sounds = SoundScene(scenario, config.fs, config.levels_db_spl,
                        sound_seed.spawn(scenario.n_objects))
    n_samples = frame_samples(scenario, config)
    present = np.zeros((scenario.n_frames, scenario.n_objects), dtype=bool)
    present[:-1] = scenario.presence()[1:]           # in the world stepped to frame n + 1
    emitting = np.zeros_like(present)
    for n in range(scenario.n_frames):
        signals, sounding = sounds.next_frame(n, n_samples)
        emitting[n] = sounding & present[n] & signals.any(axis=1)
    return emitting


def mirror_images(azimuths: np.ndarray, tracker_mirrors, head_yaw: float) -> np.ndarray:
    """The other world azimuth each track's cues allow, rad, ``(n_tracks,)``.

    While a track's side is unresolved, the tracker's other hypothesis
    (``Track.mirror_world``, NaN once settled); once settled, the track's mirror image
    through the interaural axis at ``head_yaw``
    (:func:`robot.binaural_model.mirror_azimuth`). Two ears hear a source and its mirror
    image alike, so a track settled in front, where a ghost of the noise had been, still
    receives the cues, and hears the sound class, of a source that starts behind the
    robot at the same lateral angle.
    """
    # per track in plain floats (mirror_azimuth's operations): a handful of tracks
    return np.array([_mirror(azimuth, head_yaw) if math.isnan(other) else other
                     for azimuth, other in zip(np.asarray(azimuths, dtype=float).tolist(),
                                               np.asarray(tracker_mirrors, dtype=float).tolist())],
                    dtype=float)


def _mirror(azimuth: float, head_yaw: float) -> float:
    """:func:`robot.binaural_model.mirror_azimuth` of one angle, rad, in plain floats (its
    operations, so its bits)."""
    return bm.wrap_angle_float(2.0 * head_yaw + math.pi - azimuth)


def _one_rate(rates: np.ndarray, modality) -> float | tuple[float, ...]:
    """The ε the physical expert of a modality takes: one, or one per true label.

    Parameters
    ----------
    rates : np.ndarray
        The scenario's ε per object and true label, ``(n_objects, max_labels)``.

    Raises
    ------
    ValueError
        When objects have different rates: the physical experts do not know which object
        they are looking at, so per-object rates exist at the label level only.
    """
    rates = rates[:, :len(modality.labels)]
    if not np.all(rates == rates[:1]):
        raise ValueError(f"error rates of the {modality.name!r} modality differ between "
                         "objects; the co-simulation's experts take one rate per label "
                         "(use --error-rate, or per-label rates)")
    row = rates[0]
    return float(row[0]) if np.all(row == row[0]) else tuple(float(x) for x in row)
