"""``dwmod cosim``: seeded co-simulation runs, their metrics, logs, plots, audio and video.

Each run is one :class:`sim.cosim.CoSimulation` of the scenario, seeded with its own child
of ``np.random.SeedSequence(seed).spawn(runs)``; every strategy runs on the same seeds.
Runs are independent, so they go to ``--workers`` local processes and the results do not
depend on how many there are. Written to ``--out`` (atomically; on Ctrl-C or SIGTERM, what
was logged so far, complete, with ``"interrupted": true`` in ``metrics.json``: the finished
runs, and the runs under way up to the frame they had reached; see :func:`write_outputs`
for an interruption after the runs, and nothing at all before a run's first frame):

- ``log_<strategy>.csv``: one row per run and frame (head yaw, motor order, focus, tracks
  with their labels and weights, ground-truth azimuths, which sources sounded; a label
  with a space or a colon in it is percent-encoded, :func:`log_label`);
- ``metrics.json``: per strategy, head movements (mean, population variance), time on
  target, latency, fire turns within 1 s, localisation error of the attended object before
  and after the head turns to it; the real-time factor; the same scenario at the label
  level for comparison (``--label-runs`` runs, as many as ``--runs`` by default), its
  sounds pausing where the co-simulation run of the same seed's did (a label-level run
  costs a small fraction of a co-simulated one, so it can be given many more runs), once
  with the paper's instant turns and once with the robot's neck (its speed and range);
- ``head_yaw_<strategy>.png`` (run 0: head yaw over the objects' true azimuths),
  ``focus_timeline.png`` (mean focused object over runs, as the paper's Fig. 5);
- ``audio_<strategy>.wav`` (run 0's ears, 32-bit float, left channel first);
- with ``--video``, ``video.mp4`` (run 0 of the first strategy: the camera view beside a
  top-down map).
"""

from __future__ import annotations

import concurrent.futures as futures
import csv
import functools
import io
import json
import math
import multiprocessing
import re
import signal
import sys
import time
from array import array
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from urllib.parse import quote

import numpy as np

from sim.errors import InputError
from sim.evaluation import proportion_interval
from sim.options import add_expert_arguments
from sim.outputs import (
    OutputDir,
    atomic_write_bytes,
    atomic_write_json,
    atomic_write_text,
    check_writable,
    signals_held,
)
from sim.plugins import add_plugin_argument, load_plugins, loaded
from sim.scenario import Scenario, load_scenario

#: Tolerance of "facing" an object in the co-simulation (and in its label-level twin):
#: the head points at a localisation estimate, a few degrees off the true azimuth.
FACING_TOLERANCE = math.radians(10.0)
#: Window before the turn and after the arrival over which the attended object's
#: localisation error is averaged, frames (0.5 s).
ERROR_WINDOW = 25


@dataclass
class RunResult:
    """Per-frame record of one run (arrays over frames ``(T,)`` unless said)."""

    strategy: str
    run: int
    yaw: np.ndarray
    motor: np.ndarray
    focus_slot: np.ndarray
    focus_track: np.ndarray
    focus_object: np.ndarray
    triggered: np.ndarray
    true_azimuth: np.ndarray          # (T, n_objects), NaN when absent
    attended_azimuth: np.ndarray      # the focused track's azimuth, NaN without focus
    log_csv: str                      # this run's rows of the per-frame log, CSV
    track_history: dict               # track id -> (frames, world azimuths rad)
    wall_s: float
    interrupted: bool = False
    audio: np.ndarray | None = None   # (2, n) float32
    images: list | None = None        # [(frame, rgb)]


def simulate_run(task: tuple) -> RunResult:
    """One run; a top-level function so worker processes can take it."""
    from threadpoolctl import threadpool_limits

    scenario, config, strategy, run, seed = task
    # One BLAS thread: the loop's matrix products are small, and runs go to processes.
    with threadpool_limits(limits=1):
        return _simulate_run(scenario, config, strategy, run, seed)


def _simulate_run(scenario, config, strategy, run, seed) -> RunResult:
    from sim.cosim import CoSimulation

    sim = CoSimulation(scenario, config, seed)
    T = scenario.n_frames
    yaw = np.full(T, np.nan)
    motor = np.full(T, np.nan)
    focus_slot = np.full(T, -1, dtype=np.int64)
    focus_track = np.full(T, -1, dtype=np.int64)
    focus_object = np.zeros(T, dtype=np.int64)
    triggered = np.zeros(T, dtype=bool)
    true_azimuth = np.full((T, scenario.n_objects), np.nan)
    attended = np.full(T, np.nan)
    # the labels as the tracks column writes them: a space or a colon would split a field
    labels = [[log_label(label) for label in m.labels] for m in scenario.modalities]
    audio_m = scenario.audio_index
    visual_m = scenario.visual_index
    time_format = f".{time_decimals(scenario.frame_s)}f"
    log = io.StringIO()
    writer = csv.writer(log, lineterminator="\n")
    history: dict[int, tuple] = {}
    interrupted = False
    start = time.perf_counter()
    n_done = 0
    try:
        for n in range(T):
            if _STOP is not None and _STOP.is_set():     # the main process was interrupted
                raise KeyboardInterrupt
            r = sim.step()
            yaw[n], motor[n] = r.head_yaw, r.motor
            focus_slot[n], focus_track[n] = r.focus_slot, r.focus_track
            focus_object[n], triggered[n] = r.focus_object, r.triggered
            true_azimuth[n] = r.true_azimuth
            tracks = []
            for track_id, azimuth, active, a, v, w, obj in r.tracks:
                if track_id == r.focus_track:
                    attended[n] = azimuth
                frames, values = history.setdefault(track_id, (array("i"), array("d")))
                frames.append(n)
                values.append(azimuth)
                tracks.append(f"{track_id}:{math.degrees(azimuth):.1f}:{int(active)}:"
                              f"{labels[audio_m][a]}:{labels[visual_m][v] if visual_m is not None else ''}"
                              f":{w:.3f}:{obj}")
            writer.writerow([run, n, format(n * scenario.frame_s, time_format),
                             f"{math.degrees(r.head_yaw):.2f}", f"{math.degrees(r.motor):.2f}",
                             r.focus_slot, r.focus_track, r.focus_object, int(r.triggered),
                             " ".join(tracks),
                             *(f"{math.degrees(a):.2f}" if np.isfinite(a) else ""
                               for a in r.true_azimuth),
                             *(int(e) for e in r.emitting)])
            n_done = n + 1
    except KeyboardInterrupt:
        interrupted = True
    wall = time.perf_counter() - start
    audio = np.concatenate(sim.audio, axis=1) if sim.audio else None
    images = sim.images if config.keep_images else None
    sim.close()
    cut = slice(0, n_done)
    return RunResult(strategy, run, yaw[cut], motor[cut], focus_slot[cut], focus_track[cut],
                     focus_object[cut],
                     triggered[cut], true_azimuth[cut], attended[cut], log.getvalue(),
                     {k: (np.frombuffer(f, dtype=np.int32), np.frombuffer(v)) for k, (f, v) in history.items()},
                     wall,
                     interrupted, audio, images)


def log_label(label: str) -> str:
    """A label as the log's tracks column writes it: percent-encoded where it holds a
    character other than letters, digits and ``_.-~`` (a space or a colon would split
    the column's fields; ``urllib.parse.unquote`` reads it back)."""
    return quote(label, safe="")


def time_decimals(frame_s: float) -> int:
    """Decimals that write every frame's time exactly: 2 for 20 ms frames, 3 for 25 ms."""
    for decimals in range(2, 7):
        if abs(round(frame_s, decimals) - frame_s) < 1e-9:
            return decimals
    return 6


def _absolute(source: str) -> str:
    """A scenario's source as an absolute path when it is a file (else as it is)."""
    path = Path(source)
    return str(path.resolve()) if path.is_file() else source


# ------------------------------------------------------------------ metrics
def facing(scenario: Scenario, yaw: np.ndarray, true_azimuth: np.ndarray, target: np.ndarray,
           tolerance: float = FACING_TOLERANCE) -> np.ndarray:
    """Whether the head faces ``target`` (object index per frame, -1 rest), ``(T,)``."""
    T = yaw.size
    goal = np.where(target >= 0, true_azimuth[np.arange(T), np.maximum(target, 0)],
                    scenario.rest_azimuth)
    with np.errstate(invalid="ignore"):
        return np.cos(yaw - goal) >= math.cos(tolerance)


def facing_turned(scenario: Scenario, yaw: np.ndarray, motor: np.ndarray,
                  true_azimuth: np.ndarray, k: int) -> np.ndarray:
    """Whether the head faces object ``k`` with its motor order aimed at it too, ``(T,)``:
    a head that passes the object on a turn to somewhere else does not face it."""
    target = np.full(yaw.size, k)
    return (facing(scenario, yaw, true_azimuth, target)
            & facing(scenario, motor, true_azimuth, target))


def fire_objects(scenario: Scenario) -> list[int]:
    """Indices of the objects that carry the ``fire`` label in some modality."""
    return [k for k, o in enumerate(scenario.objects)
            if any("fire" in m.labels and (track == m.labels.index("fire")).any()
                   for m, track in zip(scenario.modalities, o.labels))]


def fire_ignitions(scenario: Scenario, T: int) -> list[tuple[int, int, int]]:
    """The fire turns judged in a run of ``T`` frames, ``[(object index, ignition frame,
    end)]``: each fire object's first frame of presence, where a whole second follows it
    within the run and the scenario (an ignition less than 1 s before the end is not
    judged), and the end of the frames it is judged on, ``ignition + 1 s + 1`` (the
    frame 1 s after it included). ``metrics.json`` and ``dwmod fire-turns`` count these."""
    second = round(1.0 / scenario.frame_s)
    last = min(T, scenario.n_frames)
    onsets = [(k, scenario.objects[k].present[0]) for k in fire_objects(scenario)]
    return [(k, onset, onset + second + 1) for k, onset in onsets if onset + second < last]


def run_metrics(scenario: Scenario, result: RunResult) -> dict:
    """Metrics of one run; see :func:`summarise_runs`."""
    from sim.evaluation import ideal_events

    T = result.yaw.size
    ideal = np.asarray(scenario.ideal_focus)[:T]
    on = facing(scenario, result.yaw, result.true_azimuth, ideal)
    events = ideal_events(ideal)
    latency = []
    for onset, end in zip(events.onset, events.end):
        hit = np.flatnonzero(on[onset:end])
        latency.append(hit[0] * scenario.frame_s if hit.size else np.nan)
    fire_turns = []
    for k, onset, end in fire_ignitions(scenario, T):
        on_it = facing_turned(scenario, result.yaw, result.motor, result.true_azimuth, k)
        fire_turns.append(bool(on_it[onset:end].any()))
    before, after = attended_errors(scenario, result)
    moves, focus_changes, within = _moves(result, scenario.rest_azimuth)
    return {"moves": moves, "focus_changes": focus_changes, "turns_within_object": within,
            "on_target_fraction": float(on.mean()) if T else float("nan"),
            "latency_s": latency, "fire_turns": fire_turns,
            "attended_error_before": before, "attended_error_after": after,
            "realtime_factor": T * scenario.frame_s / result.wall_s if result.wall_s > 0 else float("nan")}


def _moves(result: RunResult, rest_azimuth: float) -> tuple[int, int, int]:
    """Head movements, changes of the attended object, and turns within one object.

    A head movement is a change of the attended object (the model's focus slot) that
    moves the motor order by more than ``FACING_TOLERANCE``: passing the focus between two
    tracks of one talker, or between neighbours a few degrees apart, does not turn the
    head. At the label level the objects of a scenario stand further apart than that, so
    the two counts agree there. A turn within one object is a frame on which the motor
    order moves by more than ``FACING_TOLERANCE`` with the focus on the same slot (its
    track jumped, as when a side reversal carries it to the mirror image): the head
    turns, but not to another object, so it is not a head movement of the paper's
    count; it is counted apart.
    """
    from sim.gepe import wrap_angle

    focus = result.focus_slot
    changes = np.flatnonzero(np.diff(focus, prepend=-1) != 0)
    motor = np.concatenate(([rest_azimuth], result.motor))
    jumps = np.abs(wrap_angle(result.motor[changes] - motor[changes])) > FACING_TOLERANCE
    steps = np.abs(wrap_angle(np.diff(motor))) > FACING_TOLERANCE          # per frame
    held = np.concatenate(([False], (focus[1:] == focus[:-1]) & (focus[1:] >= 0)))
    return int(np.count_nonzero(jumps)), int(changes.size), int(np.count_nonzero(steps & held))


def attended_errors(scenario: Scenario, result: RunResult) -> tuple[list, list]:
    """Localisation error of the attended object before and after the head turns to it.

    For every turn to an object o that was out of sight (outside the field of view when
    the order came, the case of the paper's §II-C), the mean |wrap(track azimuth - true
    azimuth of o)| over the ``ERROR_WINDOW`` frames before the order, and over the
    ``ERROR_WINDOW`` frames after the head has arrived (within 2° of the order), while the
    object is still the focus; radians.
    """
    from sim.gepe import wrap_angle

    T = result.yaw.size
    changes = np.flatnonzero(np.diff(result.focus_slot, prepend=-1) != 0)
    before, after = [], []
    track_azimuth = _track_azimuths(result)
    for start in changes:
        track, obj = result.focus_track[start], result.focus_object[start]
        if track < 0 or obj <= 0:
            continue
        k = next(i for i, o in enumerate(scenario.objects) if o.id == obj)
        estimate = track_azimuth.get(int(track))
        heading = result.yaw[start - 1] if start > 0 else scenario.rest_azimuth
        out_of_sight = abs(wrap_angle(heading - result.true_azimuth[start, k])) \
            > 0.5 * scenario.field_of_view
        if estimate is None or not out_of_sight:
            continue
        pre = slice(max(0, start - ERROR_WINDOW), start)
        err_pre = np.abs(wrap_angle(estimate[pre] - result.true_azimuth[pre, k]))
        arrived = np.flatnonzero(np.abs(wrap_angle(result.yaw[start:] - result.motor[start:]))
                                 < math.radians(2.0))
        if not arrived.size:
            continue
        first = start + arrived[0]
        post = slice(first, min(first + ERROR_WINDOW, T))
        held = result.focus_slot[post] == result.focus_slot[start]
        err_post = np.abs(wrap_angle(estimate[post] - result.true_azimuth[post, k]))[held]
        err_pre = err_pre[np.isfinite(err_pre)]
        err_post = err_post[np.isfinite(err_post)]
        if err_pre.size >= 5 and err_post.size >= 5:
            before.append(float(err_pre.mean()))
            after.append(float(err_post.mean()))
    return before, after


def _track_azimuths(result: RunResult) -> dict[int, np.ndarray]:
    """World azimuth of every track over the run, NaN where it was not reported."""
    T = result.yaw.size
    out: dict[int, np.ndarray] = {}
    for track_id, (frames, values) in result.track_history.items():
        series = np.full(T, np.nan)
        keep = frames < T
        series[frames[keep]] = values[keep]
        out[int(track_id)] = series
    return out


def summarise_runs(scenario: Scenario, results: list[RunResult]) -> dict:
    """Statistics over runs of one strategy (population variance, as the paper's)."""
    per_run = [run_metrics(scenario, r) for r in results]
    moves = np.array([m["moves"] for m in per_run], dtype=float)
    focus_changes = np.array([m["focus_changes"] for m in per_run], dtype=float)
    within = np.array([m["turns_within_object"] for m in per_run], dtype=float)
    latency = np.array([x for m in per_run for x in m["latency_s"]], dtype=float)
    fire = [x for m in per_run for x in m["fire_turns"]]
    before = [x for m in per_run for x in m["attended_error_before"]]
    after = [x for m in per_run for x in m["attended_error_after"]]

    def deg(values):
        return float(np.degrees(np.mean(values))) if values else None

    return {
        "runs": len(results),
        "mean_moves": float(moves.mean()),
        "var_moves": float(moves.var()),
        "mean_focus_changes": float(focus_changes.mean()),
        "mean_turns_within_object": float(within.mean()),
        "on_target_fraction": float(np.mean([m["on_target_fraction"] for m in per_run])),
        "latency_s_mean": float(np.nanmean(latency)) if np.isfinite(latency).any() else None,
        "missed_event_fraction": float(np.mean(~np.isfinite(latency))) if latency.size else 0.0,
        "fire_turn_within_1s_rate": float(np.mean(fire)) if fire else None,
        "fire_ignitions": len(fire),
        "fire_turn_within_1s_ci95": proportion_interval(sum(fire), len(fire)) if fire else None,
        "attended_error_before_deg": deg(before),
        "attended_error_after_deg": deg(after),
        "attended_turns": len(before),
        "realtime_factor": float(np.mean([m["realtime_factor"] for m in per_run])),
    }


def heard_activity(emitting: np.ndarray, frame_s: float, hangover_s: float) -> np.ndarray:
    """Sound activity with the co-simulation's hangover: on while the source sounded within
    the last ``hangover_s`` (a track is active while ``Track.silent_s <= hangover_s``).

    Parameters
    ----------
    emitting : np.ndarray of bool
        Whether each source sounded, frames on axis -2: ``(..., n_frames, n_objects)``.
    frame_s, hangover_s : float
        Frame length and hangover, s.

    Returns
    -------
    np.ndarray of bool
        Same shape as ``emitting``.
    """
    emitting = np.asarray(emitting, dtype=bool)
    T = emitting.shape[-2]
    frames = np.arange(T).reshape(T, 1)
    last = np.maximum.accumulate(np.where(emitting, frames, -T - 1), axis=-2)
    return (last >= 0) & ((frames - last) * frame_s <= hangover_s)


def label_level_twin(scenario: Scenario, strategies, seed: int, runs: int, model,
                     sound_activity: np.ndarray | None = None,
                     yaw_range: tuple[float, float] | None = None) -> dict:
    """The same scenario, strategies and error rates at the label level (GEPE).

    ``sound_activity`` (``(runs, n_frames, n_objects)`` bool), when given, is each run's
    sound activity as the co-simulation heard it (see :func:`heard_activity`), so that the
    twin's sounds pause where the co-simulation's did and the reflex strategy meets the
    same onsets; its labels follow the scenario either way. The head turns as the
    scenario's does (``max_speed``; instant in the paper), within ``yaw_range`` if given
    (:class:`sim.gepe.HeadKinematics`).
    """
    from sim.gepe import run_seeds, simulate

    twin = {}
    label = simulate(scenario, strategies, run_seeds(seed, runs), config=model,
                     sound_activity=sound_activity, yaw_range=yaw_range)
    true_azimuth = np.broadcast_to(scenario.azimuths, (scenario.n_frames, scenario.n_objects))
    for name, run in label.items():
        results = []
        for r in range(runs):
            focus = run.focus[r].astype(np.int64)
            # the order, not the yaw: a head with a finite speed moves a little each frame
            results.append(RunResult(name, r, run.yaw[r].astype(float),
                                     scenario.order_azimuth(focus),
                                     focus, focus, np.zeros(scenario.n_frames, np.int64),
                                     np.zeros(scenario.n_frames, bool), true_azimuth,
                                     np.full(scenario.n_frames, np.nan), "", {}, 1.0))
        stats = summarise_runs(scenario, results)
        twin[name] = {key: stats[key] for key in ("mean_moves", "var_moves", "on_target_fraction",
                                                  "latency_s_mean", "fire_turn_within_1s_rate")}
    return twin


def neck_twin(scenario: Scenario, strategies, seed: int, runs: int, model,
              sound_activity: np.ndarray | None = None) -> tuple[dict, float]:
    """The label-level twin with the robot's neck: turns at the speed the co-simulation's
    head has (the scenario's, or the URDF's velocity limit) and within the yaw joint's
    range, so that its latency and fire turns include the turn itself, as the
    co-simulation's do. Returns the twin and the speed, rad/s."""
    from robot.head import yaw_joint_limits

    limits = yaw_joint_limits()
    speed = limits.velocity if scenario.max_speed is None else scenario.max_speed
    neck = replace(scenario, max_speed=speed)
    return (label_level_twin(neck, strategies, seed, runs, model, sound_activity,
                             yaw_range=(limits.lower, limits.upper)), speed)


# ------------------------------------------------------------------ CLI
def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "cosim", help="closed-loop co-simulation: DWmod turns the PyBullet head",
        description=__doc__.split("\n\n")[0])
    parser.add_argument("scenario", metavar="SCENARIO", help="scenario YAML")
    parser.add_argument("--strategy", default="dynamic,binary,reflex",
                        help="comma-separated strategies (dynamic,binary,reflex)")
    add_plugin_argument(parser)
    parser.add_argument("--error-rate", type=float, default=None, metavar="E",
                        help="ε of both label experts (default: the scenario's)")
    parser.add_argument("--seed", type=int, default=0,
                        help="root seed: run r is seeded with its r-th child (0)")
    parser.add_argument("--runs", type=int, default=1, help="runs per strategy (1)")
    parser.add_argument("--label-runs", type=int, default=None, metavar="N",
                        help="runs of the label-level twin in the table (default: --runs)")
    parser.add_argument("--workers", type=int, default=1, help="local processes (1)")
    parser.add_argument("--camera-every", type=int, default=None, metavar="K",
                        help="render the camera every K frames (1: 50 Hz; 5: 10 Hz; default: "
                             "the scenario's world.camera.every_n_frames, else 1)")
    # sim.cosim.LOCALISERS, spelled out: the parser is built without importing PyBullet
    parser.add_argument("--localiser", choices=("binaural", "oracle"), default="binaural",
                        help="where the tracks come from: the localisation expert on the ears "
                             "(binaural, the default) or the ground truth (oracle), to measure "
                             "the loop without localisation errors")
    parser.add_argument("--out", default="runs/cosim", metavar="DIR",
                        help="output folder (runs/cosim)")
    parser.add_argument("--video", action="store_true",
                        help="write video.mp4 of run 0 of the first strategy")
    parser.add_argument("--set", action="append", default=[], metavar="OPTION=VALUE",
                        dest="options", help="a model option (see dwmod reproduce --help-options)")
    add_expert_arguments(parser)
    parser.set_defaults(func=run)


def _validate(args):
    from sim.cosim import CosimConfig
    from sim.options import expert_configs
    from sim.reproduce import parse_options, parse_strategies

    load_plugins(args.plugins)
    strategies = parse_strategies(args.strategy)
    if args.label_runs is None:
        args.label_runs = args.runs
    for name, value, low in (("--runs", args.runs, 1), ("--label-runs", args.label_runs, 1),
                             ("--workers", args.workers, 1),
                             ("--camera-every", args.camera_every, 1), ("--seed", args.seed, 0)):
        if value is not None and value < low:
            raise InputError("command line", name, f"must be >= {low}, got {value}")
    if args.error_rate is not None and not 0.0 <= args.error_rate <= 1.0:
        raise InputError("command line", "--error-rate", f"must be in [0, 1], got {args.error_rate:g}")
    model = parse_options(args.options)
    # the sampling rate and the frame length are the loop's
    localisation, tracking = expert_configs(args)
    scenario = load_scenario(args.scenario)
    if args.error_rate is not None:
        scenario = scenario.with_error_rate(args.error_rate)
    from sim.scene import resolve_scene
    from sim.world import check_physical

    spec = resolve_scene(scenario)[0]
    check_physical(scenario, spec)   # what the robot cannot do, before any run starts
    if args.camera_every is None:
        args.camera_every = spec.camera_every
    if args.video and scenario.visual_index is None:
        raise InputError("command line", "--video", f"{scenario.source} has no visual modality: "
                         "without a visual expert the loop draws no camera images to show")
    check_writable(args.out, files=_products(args.out))
    from sim.cosim import _one_rate, check_frame

    config = CosimConfig(model=model, camera_every=args.camera_every, localiser=args.localiser,
                         localisation=localisation, tracking=tracking)
    try:
        rates = scenario.error_rate_table()
        for m, modality in enumerate(scenario.modalities):
            _one_rate(rates[:, m], modality)
    except ValueError as error:
        raise InputError(scenario.source, "error_rates", str(error)) from None
    try:
        check_frame(scenario, config)
    except ValueError as error:
        raise InputError(scenario.source, "frame_s", f"{scenario.frame_s:g} s cannot be "
                         f"co-simulated at {config.fs:g} Hz: {error}") from None
    return scenario, strategies, config, model


#: Set in a worker process to the main process's stop event (:func:`_process_pool`).
_STOP = None


def _init_worker(stop, plugins) -> None:
    """Workers are deaf to Ctrl-C and to SIGTERM, which the main process handles: it sets
    ``stop``, and the runs under way end at their next frame (:func:`_simulate_run`).
    They load the main process's ``plugins`` (:mod:`sim.plugins`), as they start afresh."""
    global _STOP
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    _STOP = stop
    load_plugins(plugins)


def _process_pool(workers: int, stop=None) -> futures.ProcessPoolExecutor:
    """Local worker processes, started afresh (``spawn``); ``stop`` is a
    ``multiprocessing`` event of the same context that ends their runs early."""
    return futures.ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("spawn"),
                                       initializer=_init_worker, initargs=(stop, loaded()))


def _collect(pending: list, results: list, bar, stop) -> None:
    """Append the results of the runs as they finish. On Ctrl-C or SIGTERM, the queued
    runs are cancelled, and the runs under way, told to ``stop``, give what they logged so
    far; then the interruption goes on. When a run fails, the others are cancelled or
    stopped likewise and its error goes on."""
    collected = set()
    try:
        for future in futures.as_completed(pending):
            results.append(future.result())
            collected.add(future)
            bar.update()
    except BaseException as error:
        # the queued runs are not started, and the runs under way end at their next frame
        stop.set()
        for future in pending:
            future.cancel()
        if isinstance(error, KeyboardInterrupt):    # keep what they logged; a failure
            for future in pending:                  # goes on with nothing written
                if future not in collected and not future.cancelled():
                    result = future.result()
                    if result.yaw.size:     # a run stopped before its first frame: nothing
                        results.append(result)
        raise


def run(args) -> int:
    scenario, strategies, config, model = _validate(args)
    from tqdm import tqdm

    seeds = np.random.SeedSequence(args.seed).spawn(args.runs)
    tasks = []
    for s_index, name in enumerate(strategies):
        for r in range(args.runs):
            keep = r == 0
            cfg = replace(config, strategy=name, keep_audio=keep,
                          keep_images=keep and args.video and s_index == 0)
            tasks.append((scenario, cfg, name, r, seeds[r]))
    results: list[RunResult] = []
    interrupted = False
    started = time.perf_counter()
    bar = tqdm(total=len(tasks), unit="run", file=sys.stderr, leave=False, disable=None,
               desc="dwmod cosim")
    try:
        if args.workers == 1:
            for task in tasks:
                result = simulate_run(task)
                if result.yaw.size:         # a run stopped before its first frame: nothing
                    results.append(result)
                bar.update()
                if result.interrupted:
                    raise KeyboardInterrupt
        else:
            stop = multiprocessing.get_context("spawn").Event()
            with _process_pool(args.workers, stop) as pool:
                _collect([pool.submit(simulate_run, task) for task in tasks], results, bar, stop)
    except KeyboardInterrupt:              # Ctrl-C, or SIGTERM (see sim.cli)
        interrupted = True
    finally:
        bar.close()
    activity = None
    if not interrupted:
        try:
            activity = label_level_activity(scenario, config, args.seed, args.label_runs,
                                            args.workers)
        except KeyboardInterrupt:
            interrupted = True
    elapsed = time.perf_counter() - started
    if interrupted and not results:
        # nothing to keep: the folder's earlier results stay as they are
        print(f"dwmod cosim: interrupted before any run logged a frame; nothing written to "
              f"{args.out}", file=sys.stderr)
        return 130
    results.sort(key=lambda r: (strategies.index(r.strategy), r.run))
    interrupted = write_outputs(args, scenario, strategies, model, config, results,
                                interrupted, elapsed, activity)
    return 130 if interrupted else 0


def label_level_activity(scenario, config, seed: int, runs: int, workers: int) -> np.ndarray:
    """The sound activity of each run of the label-level twin, ``(runs, n_frames,
    n_objects)`` bool: what the sources of the co-simulation run of the same seed emit
    (:func:`sim.cosim.sound_activity`, run ``r`` of ``--label-runs`` has the seed of
    co-simulation run ``r``), heard through the tracks' activity hangover."""
    from tqdm import tqdm

    from sim.cosim import sound_activity

    seeds = np.random.SeedSequence(seed).spawn(runs)
    one = functools.partial(sound_activity, scenario, config)
    bar = {"total": runs, "unit": "run", "file": sys.stderr, "leave": False, "disable": None,
           "desc": "dwmod cosim: label level"}
    if workers == 1:
        emitting = list(tqdm(map(one, seeds), **bar))
    else:
        with _process_pool(workers) as pool:
            try:
                emitting = list(tqdm(pool.map(one, seeds, chunksize=max(1, runs // (8 * workers))),
                                     **bar))
            except KeyboardInterrupt:
                pool.shutdown(wait=False, cancel_futures=True)
                raise
    return heard_activity(np.stack(emitting), scenario.frame_s, config.activity_hangover_s)


_VIDEO, _FOCUS_PLOT = "video.mp4", "focus_timeline.png"


def _strategy_files(name: str) -> tuple[str, str, str]:
    """The files of one strategy: its log, run 0's audio and run 0's head-yaw plot."""
    return f"log_{name}.csv", f"audio_{name}.wav", f"head_yaw_{name}.png"


def _products(directory=None) -> tuple[str, ...]:
    """Every file ``dwmod cosim`` may write in its output folder: those of every strategy
    registered now and, in ``directory``, those of every strategy an earlier run there
    wrote (one registered then, perhaps not now), as its ``metrics.json`` names them, so
    that a run leaves no other run's strategy files beside its own. A file of the user's
    whose name only looks like a strategy's (``log_notes.csv``) is not one."""
    from dwmod import STRATEGIES

    names = dict.fromkeys(STRATEGIES)
    earlier = None if directory is None else Path(directory) / "metrics.json"
    if earlier is not None and earlier.is_file():
        try:
            metrics = json.loads(earlier.read_text(encoding="utf-8"))
            for key in ("strategies", "partial_runs"):
                # (a name that could reach outside the folder is no strategy's)
                names.update(dict.fromkeys(name for name in metrics.get(key) or {}
                                           if isinstance(name, str)
                                           and re.fullmatch(r"[\w.-]+", name)
                                           and not name.startswith(".")))
        except (OSError, ValueError, AttributeError, TypeError):
            pass                    # not an earlier run's metrics: the registered only
    return ("metrics.json", _VIDEO, _FOCUS_PLOT,
            *(f for name in names for f in _strategy_files(name)))


def write_outputs(args, scenario, strategies, model, config, results, interrupted, elapsed,
                  activity=None):
    """Write the logs, metrics, figures, audio and video of the runs, and print the table;
    ``activity`` is the label-level twin's sound activity (:func:`label_level_activity`),
    ``None`` for a run without the twin (interrupted). Returns whether the command was
    interrupted, now or before.

    A Ctrl-C or SIGTERM while the label-level twin runs leaves it out; one while the
    logs, the audio or ``metrics.json`` are written waits until they are; one while the
    figures or the video are drawn leaves the rest of them out. Either way what is
    written goes into the folder, and ``metrics.json`` says the command was interrupted.
    """
    from dwmod import __version__
    from sim import figures
    from sim.binaural import write_wav

    by_strategy = {name: [r for r in results if r.strategy == name] for name in strategies}
    # A run cut short by an interruption is in the logs, not in the statistics: its moves
    # are a part of a run's, and an ignition it stopped within 1 s of is no miss.
    finished = {name: [r for r in runs if not r.interrupted] for name, runs in by_strategy.items()}
    stats = {name: summarise_runs(scenario, runs) for name, runs in finished.items() if runs}
    partial = {name: len(runs) - len(finished[name]) for name, runs in by_strategy.items()
               if len(runs) > len(finished[name])}
    complete = not interrupted
    twin, neck, neck_speed = {}, {}, None
    if complete and activity is not None:
        try:
            twin = label_level_twin(scenario, strategies, args.seed, len(activity), model,
                                    activity)
            neck, neck_speed = neck_twin(scenario, strategies, args.seed, len(activity),
                                         model, activity)
        except KeyboardInterrupt:
            interrupted, twin, neck, neck_speed = True, {}, {}, None
    frames = sum(r.yaw.size for r in results)
    wall = sum(r.wall_s for r in results)
    error_rate = scenario.single_error_rate()
    metrics = {
        "dwmod_version": __version__,
        # the file's absolute path, so that dwmod fire-turns finds it from anywhere
        "scenario": scenario.name, "scenario_file": _absolute(scenario.source),
        "runs": args.runs,
        "label_runs": len(activity) if twin else 0,
        "seed": args.seed, "camera_every": args.camera_every,
        # --error-rate, else the scenario's own (one ε, or "per label")
        "error_rate": error_rate if error_rate is not None else "per label",
        "localiser": config.localiser,
        "workers": args.workers, "interrupted": interrupted, "partial_runs": partial,
        "variance": "population (ddof=0) over runs",
        "facing_tolerance_deg": math.degrees(FACING_TOLERANCE),
        "model": asdict(model), "strategies": stats, "label_level": twin,
        "label_level_sound_activity": ("each co-simulation run's sources, with the tracks' "
                                       f"{config.activity_hangover_s:g} s activity hangover"),
        "label_level_speed_deg_s": (None if scenario.max_speed is None
                                    else math.degrees(scenario.max_speed)),
        "label_level_neck": neck,
        "label_level_neck_speed_deg_s": None if neck_speed is None else math.degrees(neck_speed),
        "realtime_factor": frames * scenario.frame_s / wall if wall > 0 else None,
    }
    header = ["run", "frame", "time_s", "head_yaw_deg", "motor_deg", "focus_slot", "focus_track",
              "focus_object", "triggered",
              "tracks (id:azimuth_deg:active:audio:visual:weight:object)",
              *(f"true_azimuth_o{o.id}_deg" for o in scenario.objects),
              *(f"sounding_o{o.id}" for o in scenario.objects)]
    stopped: list = []          # a Ctrl-C or SIGTERM while the outputs are written
    with OutputDir(args.out, products=_products(args.out)) as out:
        with signals_held(stopped):             # the runs' record, written whole
            for name, runs in by_strategy.items():
                if not runs:                       # not started before an interruption
                    continue
                log, audio, _ = _strategy_files(name)
                text = io.StringIO()
                writer = csv.writer(text, lineterminator="\n")
                writer.writerow(header)
                for r in runs:
                    text.write(r.log_csv)
                atomic_write_text(out.path(log), text.getvalue())
                if runs[0].audio is not None and runs[0].audio.size:
                    write_wav(out.path(audio), runs[0].audio, config.fs, peak_normalise=True)
        if not stopped:                         # the figures and the video, until a stop
            try:
                for name, runs in by_strategy.items():
                    if runs and runs[0].yaw.size:
                        atomic_write_bytes(out.path(_strategy_files(name)[2]),
                                           figures.head_yaw_over_truth(scenario, runs[0], name))
                if results:
                    atomic_write_bytes(out.path(_FOCUS_PLOT),
                                       figures.cosim_focus(scenario, by_strategy))
                if args.video and results and results[0].images:
                    from sim.video import write_video
                    write_video(out.path(_VIDEO), scenario, results[0])
            except KeyboardInterrupt:
                stopped.append(signal.SIGINT)
        interrupted = interrupted or bool(stopped)
        metrics["interrupted"] = interrupted
        with signals_held(stopped):
            atomic_write_json(out.path("metrics.json"), metrics)
    print(format_table(metrics, elapsed))
    return interrupted


def format_table(metrics: dict, elapsed: float) -> str:
    def f(value, spec):
        return "-" if value is None or (isinstance(value, float) and math.isnan(value)) \
            else format(value, spec)

    label_runs = metrics.get("label_runs", metrics["runs"])
    rate = metrics.get("error_rate")            # a float, "per label", or absent
    if isinstance(rate, float):
        rate = f", ε = {rate:g}"
    elif rate:
        rate = f", ε {rate}"
    else:
        rate = ""
    lines = [f"Scenario '{metrics['scenario']}', {metrics['runs']} run(s) per strategy"
             + (f" (label level: {label_runs})"
                if metrics["label_level"] and label_runs != metrics["runs"] else "")
             + f", seed {metrics['seed']}{rate}"
             + f", camera every {metrics['camera_every']} frame(s)"
             + (", ground-truth tracks (--localiser oracle)"
                if metrics.get("localiser") == "oracle" else "")
             + (" — INTERRUPTED, partial results" if metrics["interrupted"] else ""),
             f"{'':<9}{'level':<7}{'moves':>9}{'variance':>11}{'on target':>11}"
             f"{'latency s':>11}{'fire<1s':>9}{'err before':>12}{'err after':>11}"]
    for name, s in metrics["strategies"].items():
        lines.append(f"{name:<9}{'cosim':<7}{s['mean_moves']:>9.2f}{s['var_moves']:>11.2f}"
                     f"{s['on_target_fraction']:>11.3f}{f(s['latency_s_mean'], '.2f'):>11}"
                     f"{f(s['fire_turn_within_1s_rate'], '.2f'):>9}"
                     f"{f(s['attended_error_before_deg'], '.1f'):>11}°"
                     f"{f(s['attended_error_after_deg'], '.1f'):>10}°")
        for level, key in (("label", "label_level"), ("neck", "label_level_neck")):
            t = metrics.get(key, {}).get(name)
            if t:
                lines.append(f"{'':<9}{level:<7}{t['mean_moves']:>9.2f}{t['var_moves']:>11.2f}"
                             f"{t['on_target_fraction']:>11.3f}"
                             f"{f(t['latency_s_mean'], '.2f'):>11}"
                             f"{f(t['fire_turn_within_1s_rate'], '.2f'):>9}")
    intervals = {name: (s["fire_turn_within_1s_ci95"], s["fire_ignitions"])
                 for name, s in metrics["strategies"].items() if s.get("fire_turn_within_1s_ci95")}
    if intervals:
        counts = {count for _, count in intervals.values()}
        same = len(counts) == 1
        over = f" over {min(counts)} ignitions" if same else ""
        lines.append(f"fire<1s, 95 % Wilson interval{over}: "
                     + ", ".join(f"{name} {low:.2f}-{high:.2f}" + ("" if same else f" ({count})")
                                 for name, ((low, high), count) in intervals.items()))
    if metrics.get("partial_runs"):
        lines.append("cut short by the interruption (in the logs, not in the statistics): "
                     + ", ".join(f"{name} {count} run(s)"
                                 for name, count in metrics["partial_runs"].items()))
    if metrics.get("label_level_neck"):
        speed = metrics.get("label_level_speed_deg_s")
        head = "instant turns (the paper's)" if speed is None else f"turns at {speed:.0f}°/s"
        lines.append(f"label: the label level, {head}; neck: the label level with the "
                     f"robot's neck, {metrics['label_level_neck_speed_deg_s']:.0f}°/s within "
                     "its joint range")
    within = {name: s["mean_turns_within_object"] for name, s in metrics["strategies"].items()
              if s.get("mean_turns_within_object") is not None}
    if within:
        lines.append("turns within one object (a track's jump, not counted in moves), per run: "
                     + ", ".join(f"{name} {value:.2f}" for name, value in within.items()))
    lines.append(f"moves: changes of the attended object that turn the motor order by more "
                 f"than {metrics['facing_tolerance_deg']:.0f}°; variance: population; facing: "
                 f"within {metrics['facing_tolerance_deg']:.0f}° (fire<1s: the order too); "
                 "errors: localisation of the attended object before / after the turn to it")
    lines.append(f"real-time factor {f(metrics['realtime_factor'], '.1f')}× per run; "
                 f"wall time {elapsed:.0f} s")
    return "\n".join(lines)
