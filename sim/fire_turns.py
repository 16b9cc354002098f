"""``dwmod fire-turns DIR``: why each fire turn of a ``dwmod cosim`` output folder came
within 1 s of the ignition, or did not, read from its logs.

For every run of every strategy logged in ``DIR`` (``log_<strategy>.csv``) and every
object that carries the ``fire`` label, from its first frame of presence (the ignition,
frame ``f``), it reads:

- **in time**: the head faced the fire (its yaw and its motor order within 10° of the
  fire's true azimuth: a head passing the fire on a turn elsewhere does not face it; as
  ``metrics.json``'s ``fire_turn_within_1s_rate`` counts it) on a frame from ``f`` to
  ``f + 1 s``;
- **faced**: when the head first faced it, s after the ignition (empty: never);
- **focus**: when the model's focus first went to a track that follows the fire or its
  mirror image (the log's ``focus_object``), s after the ignition;
- **left**: the focus went to the fire within the first second, then to something else
  before the head faced the fire, within that second;
- **at 1 s**: where the focus was 1 s after the ignition (an object, ``none`` for a
  track that follows no source, ``-`` for no focus);
- **head on**: the present objects (other than the fire) within 25° of the head on the
  frame before the ignition;
- **saturated**: the focused track's weight was at least 0.999 on the frame before the
  ignition: under Eq. (9) a saturated weight keeps the focus until a newly incongruent
  object's weight has risen to the same value (0.42 s);
- **fire objects**: the most tracks holding a model object that followed the fire (or
  its image) on one frame of the first second: with two, the fire's category holds two
  objects and need not be rare.

Runs cut short by an interruption are left out, as ``metrics.json`` leaves them out, and
so is an ignition less than 1 s before the scenario's end. A
fire present from the first frame counts from frame 0, with nothing on the frame before
it to read (**head on** empty, not **saturated**).

It prints, per strategy, the counts behind ``docs/closed-loop.md``'s reading of the
misses, and with ``--list`` one line per ignition; ``--csv FILE`` writes those lines.
"""

from __future__ import annotations

import csv
import io
import json
import math
from dataclasses import astuple, dataclass, fields
from pathlib import Path

import numpy as np

from sim.errors import InputError

#: The head "on" an object at the ignition: within this of its true azimuth.
HEAD_ON_TOLERANCE = math.radians(25.0)
#: A weight this close to 1 is saturated (Eq. 9 reaches it 21 frames into a state).
SATURATED_WEIGHT = 0.999


@dataclass(frozen=True)
class FireTurn:
    """One ignition of one run, as read from a log (times in s after the ignition)."""

    strategy: str
    run: int
    fire: str                   # the fire object, "o<id>"
    in_time: bool
    faced_s: float | None
    focus_s: float | None
    left: bool
    focus_at_1s: str
    head_on: str                # objects within 25° of the head, "o1 o2", or ""
    saturated: bool
    fire_objects: int


@dataclass
class _Run:
    yaw: list
    motor: list
    focus_track: list
    focus_object: list
    tracks: list                # per frame: [(track id, weight, object id)]
    true: list                  # per frame: true azimuth per object, rad (NaN: absent)


def read_log(path: Path, object_ids: list[int]) -> dict[int, _Run]:
    """The runs of a ``log_<strategy>.csv``, by run index.

    Raises
    ------
    InputError
        When the file cannot be read or is not a ``dwmod cosim`` log of these objects.
    """
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as error:
        raise InputError(str(path), "(file)", f"cannot be read: {error}") from None
    rows = csv.reader(io.StringIO(text))
    header = next(rows, None)
    wanted = ["run", "head_yaw_deg", "motor_deg", "focus_track", "focus_object",
              *(f"true_azimuth_o{i}_deg" for i in object_ids)]
    tracks_column = next((c for c in header or () if c.startswith("tracks")), None)
    missing = [c for c in wanted if c not in (header or ())]
    if missing or tracks_column is None:
        raise InputError(str(path), "(header)", "not a dwmod cosim log of this scenario: no "
                         f"column {(missing or ['tracks'])[0]!r}")
    at = {c: header.index(c) for c in [*wanted, tracks_column]}
    truth = [at[f"true_azimuth_o{i}_deg"] for i in object_ids]
    runs: dict[int, _Run] = {}
    for line, row in enumerate(rows, start=2):
        try:
            r = runs.setdefault(int(row[at["run"]]), _Run([], [], [], [], [], []))
            r.yaw.append(math.radians(float(row[at["head_yaw_deg"]])))
            r.motor.append(math.radians(float(row[at["motor_deg"]])))
            r.focus_track.append(int(row[at["focus_track"]]))
            r.focus_object.append(int(row[at["focus_object"]]))
            frame_tracks = []
            for item in row[at[tracks_column]].split():
                parts = item.split(":")       # id:azimuth:active:audio:visual:weight:object
                if len(parts) != 7:
                    raise ValueError(f"track {item!r} has {len(parts)} fields, not 7")
                frame_tracks.append((int(parts[0]), float(parts[5]), int(parts[6])))
            r.tracks.append(frame_tracks)
            r.true.append([math.radians(float(row[c])) if row[c] else math.nan for c in truth])
        except (ValueError, IndexError) as error:
            raise InputError(str(path), f"line {line}", f"cannot be read: {error}") from None
    return runs


def fire_turns(scenario, strategy: str, runs: dict[int, _Run]) -> list[FireTurn]:
    """The fire turns of one strategy's runs (see the module docstring)."""
    from sim.cosim_run import facing_turned, fire_ignitions

    ids = [o.id for o in scenario.objects]
    frame_s = scenario.frame_s
    out = []
    for run, r in sorted(runs.items()):
        T = len(r.yaw)
        if T < scenario.n_frames:
            continue       # cut short by an interruption: metrics.json leaves it out too
        yaw, motor = np.array(r.yaw), np.array(r.motor)
        true = np.array(r.true).reshape(T, len(ids))
        focus_object = np.array(r.focus_object)
        for k, onset, end in fire_ignitions(scenario, T):     # as metrics.json counts them
            # the head on the fire with its order aimed at it
            on_it = facing_turned(scenario, yaw, motor, true, k)
            faced = onset + np.flatnonzero(on_it[onset:])
            faced_at = int(faced[0]) if faced.size else None
            on_fire = onset + np.flatnonzero(focus_object[onset:] == ids[k])
            focus_at = int(on_fire[0]) if on_fire.size else None
            left = False
            if focus_at is not None and focus_at < end:
                stop = end if faced_at is None else min(faced_at, end)
                left = bool((focus_object[focus_at:stop] != ids[k]).any())
            at_1s = end - 1                 # the frame 1 s after the ignition
            held = focus_object[at_1s]
            where = (f"o{held}" if held > 0 else "none" if r.focus_track[at_1s] >= 0 else "-")
            before = onset - 1              # none for a fire burning from the first frame
            near = [f"o{ids[j]}" for j in range(len(ids))
                    if before >= 0 and j != k and np.isfinite(true[before, j])
                    and math.cos(yaw[before] - true[before, j]) >= math.cos(HEAD_ON_TOLERANCE)]
            weights = {t: w for t, w, _ in r.tracks[before]} if before >= 0 else {}
            saturated = (before >= 0 and
                         weights.get(r.focus_track[before], -math.inf) >= SATURATED_WEIGHT)
            split = max((sum(1 for _, w, obj in r.tracks[n] if obj == ids[k] and math.isfinite(w))
                         for n in range(onset, end)), default=0)
            out.append(FireTurn(
                strategy=strategy, run=run, fire=f"o{ids[k]}",
                in_time=bool(on_it[onset:end].any()),
                faced_s=None if faced_at is None else round((faced_at - onset) * frame_s, 4),
                focus_s=None if focus_at is None else round((focus_at - onset) * frame_s, 4),
                left=left, focus_at_1s=where, head_on=" ".join(near), saturated=saturated,
                fire_objects=split))
    return out


def summary(strategy: str, turns: list[FireTurn]) -> str:
    """The counts of one strategy's fire turns, as ``docs/closed-loop.md`` reads them."""
    if not turns:
        return f"{strategy}: no ignition in the logs"
    hits = [t for t in turns if t.in_time]
    misses = [t for t in turns if not t.in_time]
    n = len(turns)

    def median(values):
        values = [v for v in values if v is not None]
        return f"{np.median(values):.2f} s" if values else "-"

    focused = sum(1 for t in turns if t.focus_s is not None and t.focus_s <= 1.0)
    lines = [f"{strategy}: the fire faced within 1 s of its ignition in {len(hits)} of {n}",
             (f"  the focus on the fire (or its image) within 1 s: {focused} of {n}; in the "
              f"runs in time, a median {median(t.focus_s for t in hits)} after the ignition, "
              f"and the head faced it a median {median(t.faced_s for t in hits)} after")]
    if misses:
        late = sorted(t.faced_s for t in misses if t.faced_s is not None)
        never = sum(1 for t in misses if t.faced_s is None)
        at_1s: dict[str, int] = {}
        for t in misses:
            if t.left:
                at_1s[t.focus_at_1s] = at_1s.get(t.focus_at_1s, 0) + 1
        where = ", ".join(f"{'a track of no source' if k == 'none' else 'no focus' if k == '-' else k}"
                          f" {v}" for k, v in sorted(at_1s.items()))
        lines += [f"  the misses faced the fire at: {', '.join(f'{s:.2f}' for s in late) or '-'} s"
                  + (f"; never: {never}" if never else ""),
                  f"  misses whose focus reached the fire and left it before the head faced it: "
                  f"{sum(1 for t in misses if t.left)} of {len(misses)}"
                  + (f" (at the 1 s mark on: {where})" if where else "")]
    cases = (("the head on another object at the ignition", lambda t: bool(t.head_on)),
             ("a saturated weight held the focus", lambda t: t.saturated),
             ("two or more objects followed the fire", lambda t: t.fire_objects >= 2))
    lines.append(f"  {'case':<44}{'runs':>6}{'in time':>9}{'missed':>8}")
    for label, case in cases:
        with_case = [t for t in turns if case(t)]
        lines.append(f"  {label:<44}{len(with_case):>6}"
                     f"{sum(t.in_time for t in with_case):>9}"
                     f"{sum(not t.in_time for t in with_case):>8}")
    return "\n".join(lines)


def _row(turn: FireTurn) -> list[str]:
    return ["" if v is None else int(v) if isinstance(v, bool) else v for v in astuple(turn)]


# ------------------------------------------------------------------ CLI
def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "fire-turns", help="why each fire turn of a dwmod cosim folder came in time or not",
        description=__doc__.split("\n\n")[0])
    parser.add_argument("folder", metavar="DIR", help="a dwmod cosim output folder")
    parser.add_argument("--strategy", default=None,
                        help="comma-separated strategies (default: every log in DIR)")
    parser.add_argument("--scenario", default=None, metavar="SCENARIO",
                        help="the scenario the runs were made with (default: metrics.json's)")
    parser.add_argument("--list", action="store_true", help="one line per ignition")
    parser.add_argument("--csv", default=None, metavar="FILE",
                        help="write one row per ignition to FILE")
    parser.set_defaults(func=run)


def _scenario(folder: Path, given: str | None):
    from sim.scenario import bundled_scenario_names, bundled_scenario_path, load_scenario

    if given is not None:
        return load_scenario(given)
    metrics_path = folder / "metrics.json"
    try:
        metrics = json.loads(metrics_path.read_text(encoding="utf-8"))
        source, name = metrics["scenario_file"], metrics["scenario"]
    except FileNotFoundError:
        raise InputError(str(metrics_path), "(file)", "no such file: is DIR a dwmod cosim "
                         "output folder? (or give --scenario)") from None
    except (OSError, ValueError, KeyError, TypeError) as error:
        raise InputError(str(metrics_path), "scenario_file", f"cannot be read: {error}") from None
    if Path(source).is_file():
        return load_scenario(source)
    # a bundled scenario's file, from another installation: this one's, if it is the same file
    if name in bundled_scenario_names() and \
            Path(source).name == bundled_scenario_path(name).name:
        return load_scenario(name)
    raise InputError(str(metrics_path), "scenario_file", f"{source} is not found from here; "
                     "give --scenario")


def _was_interrupted(folder: Path) -> bool:
    """Whether the folder's ``metrics.json`` says its runs were interrupted (False when it
    cannot tell)."""
    try:
        return json.loads((folder / "metrics.json").read_text(encoding="utf-8")) \
            .get("interrupted") is True
    except (OSError, ValueError, AttributeError):
        return False


def _check_lengths(path: Path, runs: dict, scenario, interrupted: bool) -> None:
    """Refuse a log whose runs cannot be the scenario's: a run longer than the scenario,
    or none as long as it in runs that were not interrupted (ignitions would be judged at
    the wrong frames, or every run taken for one cut short)."""
    if not runs:
        return
    n = scenario.n_frames
    lengths = {run: len(r.yaw) for run, r in runs.items()}
    longest = max(lengths.values())
    hint = f"were the runs made with another scenario than {scenario.source}? (--scenario)"
    if longest > n:
        run = max(lengths, key=lengths.get)
        raise InputError(str(path), f"run {run}", f"has {longest} frames, the scenario {n}: "
                         + hint)
    if longest < n and not interrupted:
        raise InputError(str(path), "(runs)", f"no run has the scenario's {n} frames (the "
                         f"longest {longest}), and metrics.json does not say they were "
                         "interrupted: " + hint)


def run(args) -> int:
    from sim.outputs import atomic_write_text, check_writable

    folder = Path(args.folder)
    if not folder.is_dir():
        raise InputError("command line", "DIR", f"{folder} is not a folder")
    if args.csv is not None:
        if not args.csv:
            raise InputError("command line", "--csv", "an empty file name")
        check_writable(Path(args.csv).parent, field="--csv", files=(Path(args.csv).name,))
    scenario = _scenario(folder, args.scenario)
    logs = {p.name[len("log_"):-len(".csv")]: p for p in sorted(folder.glob("log_*.csv"))}
    names = list(logs) if args.strategy is None else \
        [s.strip() for s in args.strategy.split(",") if s.strip()]
    unknown = [s for s in names if s not in logs]
    if unknown or not names:
        raise InputError("command line", "--strategy" if args.strategy is not None else "DIR",
                         f"no log_{unknown[0] if unknown else '<strategy>'}.csv in {folder}"
                         + (f" (there are: {', '.join(logs)})" if logs else ""))
    ids = [o.id for o in scenario.objects]
    interrupted = _was_interrupted(folder)
    turns = {}
    for name in names:
        runs = read_log(logs[name], ids)
        _check_lengths(logs[name], runs, scenario, interrupted)
        turns[name] = fire_turns(scenario, name, runs)
    columns = [f.name for f in fields(FireTurn)]
    if args.csv is not None:
        text = io.StringIO()
        writer = csv.writer(text, lineterminator="\n")
        writer.writerow(columns)
        writer.writerows(_row(t) for name in names for t in turns[name])
        atomic_write_text(args.csv, text.getvalue())
    for name in names:
        print(summary(name, turns[name]))
        if args.list:
            print("  " + "  ".join(columns[1:]))
            for t in turns[name]:
                print("  " + "  ".join(str(v) for v in _row(t)[1:]))
    return 0
