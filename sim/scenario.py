"""Scenario files: YAML read at the edge (PyYAML's safe loader, refusing a key given
twice), validated into frozen dataclasses.

A scenario describes one environment at the label level, as the paper's generator of
environments and perceptual events (GEPE, §IV-A) does: the label sets of each modality,
the frame length, the field of view, the head's turn speed, the experts' error rates, and
the objects with their labels over time. It also holds the *ideal attention schedule*:
which object the robot should face, frame by frame (the paper's blue dashed line, Fig. 5).

Conventions of the file format (see ``data/scenarios/fire.yaml`` for a complete example):

- Times are frame indices ``n`` (``frame_s`` seconds each, 20 ms by default); every
  interval is ``[start, end)``: ``start`` included, ``end`` excluded, ``0 <= start < end
  <= n_frames``.
- Angles are degrees in the file (``azimuth_deg``), radians inside. Azimuth is measured
  counter-clockwise from the robot's forward direction (+x), so +90 degrees is to the left
  (REP-103, as in the Two!Ears framework).
- Each modality has a label set; the empty label ``none`` (the paper's ∅: silence, out of
  view, occlusion) is implicit and is index 0 of every set.
- Error rates ε (Eq. 11) are given globally per modality, optionally per true label, and
  optionally per object; the most specific one applies (object > label > global).

Every problem is reported as :class:`sim.errors.InputError` naming the file, the field and
what is wrong.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from sim import scene
from sim.errors import InputError

#: Name of the empty label (the paper's ∅) in files; index 0 of every label set.
EMPTY_LABEL = "none"
#: Name of the rest position in the ideal schedule.
REST = "rest"


@dataclass(frozen=True)
class Modality:
    """One perceptual modality: its label set and whether it needs the object in view.

    ``labels[0]`` is always the empty label ``"none"``.
    """

    name: str
    labels: tuple[str, ...]
    needs_view: bool = False

    def index(self, label: str) -> int:
        return self.labels.index(label)


def audio_modality(modalities) -> int:
    """Index of the modality whose labels are sound classes: the one named ``audio``, else
    the first (the one the generator's sound and the co-simulation's ears stand for)."""
    return next((k for k, m in enumerate(modalities) if m.name == "audio"), 0)


@dataclass(frozen=True)
class ObjectSpec:
    """One perceptual object o_j of the environment (Eq. 3), as the generator plays it.

    Attributes
    ----------
    id : int
        The scenario's object number (1, 2, …; 0 is the rest position).
    name : str
        A human-readable name.
    azimuth : float
        World azimuth θ_j, radians, counter-clockwise from +x.
    present : tuple[int, int]
        Frames ``[start, end)`` during which the object exists.
    labels : tuple[np.ndarray, ...]
        Per modality, the true label index for every frame, shape ``(n_frames,)``, int;
        0 (empty) outside the labelled intervals and inside ``no_label`` intervals.
    error_rates : np.ndarray
        ε per modality and true label, shape ``(n_modalities, max_labels)``, in [0, 1].
    body : Any
        Physical description for the co-simulation, or ``None`` at the label level.
    """

    id: int
    name: str
    azimuth: float
    present: tuple[int, int]
    labels: tuple[np.ndarray, ...]
    error_rates: np.ndarray
    body: Any = None


@dataclass(frozen=True)
class Scenario:
    """A validated scenario. Build it with :func:`load_scenario` or :func:`parse_scenario`.

    Attributes
    ----------
    name, description : str
    source : str
        The file it was read from (for messages).
    frame_s : float
        Frame length T_w, seconds (the paper's 20 ms).
    n_frames : int
    field_of_view : float
        Full horizontal field of view, radians; an object is in view when
        ``|wrap(θ_j - head_yaw)| <= field_of_view / 2``.
    rest_azimuth : float
        Head direction at rest, world radians.
    max_speed : float or None
        Head's maximum angular velocity, rad/s; ``None`` for instant turns (the paper).
    modalities : tuple[Modality, ...]
    objects : tuple[ObjectSpec, ...]
    ideal_focus : np.ndarray
        Index into ``objects`` of the object the robot should face at each frame, or -1
        for the rest position; shape ``(n_frames,)``, int.
    world : Any
        Physical description of the scene for the co-simulation, or ``None``.
    """

    name: str
    description: str
    source: str
    frame_s: float
    n_frames: int
    field_of_view: float
    rest_azimuth: float
    max_speed: float | None
    modalities: tuple[Modality, ...]
    objects: tuple[ObjectSpec, ...]
    ideal_focus: np.ndarray
    world: Any = None

    @property
    def n_objects(self) -> int:
        return len(self.objects)

    @property
    def n_modalities(self) -> int:
        return len(self.modalities)

    @property
    def audio_index(self) -> int:
        """Index of the audio modality (:func:`audio_modality`)."""
        return audio_modality(self.modalities)

    @property
    def visual_index(self) -> int | None:
        """Index of the first modality that needs the object in view (the camera's), or
        ``None`` when no modality does."""
        return next((k for k, m in enumerate(self.modalities) if m.needs_view), None)

    @property
    def azimuths(self) -> np.ndarray:
        """World azimuth of every object, radians, shape ``(n_objects,)``."""
        return np.array([o.azimuth for o in self.objects], dtype=float)

    def order_azimuth(self, focus) -> np.ndarray:
        """The motor order of a focus at the label level: the focused object's azimuth,
        the rest azimuth where the focus is -1; radians, the shape of ``focus``."""
        focus = np.asarray(focus)
        return np.where(focus >= 0, self.azimuths[np.maximum(focus, 0)], self.rest_azimuth)

    @property
    def ideal_moves(self) -> int:
        """Head movements of the ideal schedule: the number of changes of target."""
        return count_moves(self.ideal_focus)

    def true_labels(self) -> np.ndarray:
        """True labels, shape ``(n_frames, n_objects, n_modalities)``, int."""
        return np.stack(
            [np.stack(o.labels, axis=-1) for o in self.objects], axis=1
        ).astype(np.int64)

    def presence(self) -> np.ndarray:
        """Whether each object exists at each frame, shape ``(n_frames, n_objects)``."""
        n = np.arange(self.n_frames)[:, None]
        start = np.array([o.present[0] for o in self.objects])
        end = np.array([o.present[1] for o in self.objects])
        return (n >= start) & (n < end)

    def error_rate_table(self) -> np.ndarray:
        """ε per object, modality and true label, shape ``(n_objects, n_modalities, L)``."""
        return np.stack([o.error_rates for o in self.objects])

    def single_error_rate(self) -> float | None:
        """The ε of every object, modality and label when they are all one, else ``None``."""
        values = np.unique(self.error_rate_table())
        return float(values[0]) if values.size == 1 else None

    def with_error_rate(self, rate: float) -> "Scenario":
        """The same scenario with every error rate (all objects, modalities, labels) = rate."""
        check_rate(rate, self.source, "error rate")
        objects = tuple(
            replace(o, error_rates=np.full_like(o.error_rates, rate)) for o in self.objects
        )
        return replace(self, objects=objects)


def count_moves(focus: np.ndarray) -> np.ndarray | int:
    """Number of head movements in a focus sequence: frames where the target changes.

    Parameters
    ----------
    focus : np.ndarray
        Target per frame (object index, -1 for rest), shape ``(..., n_frames)``. The head
        starts at rest, so a first target other than rest counts as a movement.
    """
    focus = np.asarray(focus)
    start = np.full(focus.shape[:-1] + (1,), -1, dtype=focus.dtype)
    changes = np.count_nonzero(np.diff(focus, axis=-1, prepend=start), axis=-1)
    return int(changes) if np.ndim(changes) == 0 else changes


def check_rate(value: Any, source: str, where: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise InputError(source, where, f"must be a number in [0, 1], got {value!r}")
    if not (0.0 <= float(value) <= 1.0) or math.isnan(float(value)):
        raise InputError(source, where, f"must be in [0, 1], got {value!r}")
    return float(value)


class _Reader:
    """Typed access to a YAML mapping that reports the file and the field path."""

    def __init__(self, source: str):
        self.source = source

    def fail(self, where: str, problem: str):
        raise InputError(self.source, where, problem)

    def mapping(self, value: Any, where: str, allowed: set[str], required: set[str] = set()):
        if not isinstance(value, dict):
            self.fail(where or "(top level)", f"must be a mapping, got {type(value).__name__}")
        # every field and name is a string: YAML reads 1: as an integer, which a lookup by
        # name would then miss
        for key in value:
            if not isinstance(key, str):
                self.fail(_join(where, str(key)), f"a key must be a name, got the "
                          f"{type(key).__name__} {key!r} (quote it in the file: '{key}')")
        unknown = sorted(set(map(str, value)) - allowed)
        if unknown:
            self.fail(_join(where, unknown[0]),
                      f"unknown field; allowed: {', '.join(sorted(allowed))}")
        for key in sorted(required):
            if key not in value:
                self.fail(_join(where, key), "missing required field")
        return value

    def number(self, value: Any, where: str, low=None, high=None, low_open=False) -> float:
        if isinstance(value, int) and not isinstance(value, bool) and abs(value) > 1e300:
            self.fail(where, f"must be a finite number, got an integer of {len(str(value))} "
                      "digits")                   # (float() would overflow)
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            self.fail(where, f"must be a finite number, got {value!r}")
        value = float(value)
        if low is not None and (value < low or (low_open and value == low)):
            self.fail(where, f"must be {'>' if low_open else '>='} {low:g}, got {value:g}")
        if high is not None and value > high:
            self.fail(where, f"must be <= {high:g}, got {value:g}")
        return value

    def integer(self, value: Any, where: str, low=None, high=None) -> int:
        if isinstance(value, bool) or not isinstance(value, int):
            self.fail(where, f"must be an integer, got {value!r}")
        if low is not None and value < low:
            self.fail(where, f"must be >= {low}, got {value}")
        if high is not None and value > high:
            got = str(value) if value < 10**20 else f"an integer of {len(str(value))} digits"
            self.fail(where, f"must be <= {high}, got {got}")
        return value

    def string(self, value: Any, where: str) -> str:
        if not isinstance(value, str) or not value.strip():
            self.fail(where, f"must be a non-empty string, got {value!r}")
        return value

    def sequence(self, value: Any, where: str) -> list:
        if not isinstance(value, list):
            self.fail(where, f"must be a list, got {type(value).__name__}")
        return value

    def interval(self, value: Any, where: str, n_frames: int, n_extra: int = 0) -> tuple:
        """``[start, end]`` (plus ``n_extra`` trailing items) with 0 <= start < end <= n_frames."""
        if not isinstance(value, list) or len(value) != 2 + n_extra:
            shape = "[start, end" + ", label" * n_extra + "]"
            self.fail(where, f"must be a list {shape}, got {value!r}")
        start = self.integer(value[0], f"{where}[0] (start frame)", low=0)
        end = self.integer(value[1], f"{where}[1] (end frame)")
        if end <= start:
            self.fail(where, f"interval end {end} must be after its start {start}")
        if end > n_frames:
            self.fail(where, f"interval end {end} is past the scenario's n_frames = {n_frames}")
        return (start, end, *value[2:])


def _join(where: str, key: str) -> str:
    return f"{where}.{key}" if where else str(key)


#: Most frames a scenario may have (55.6 h of 20 ms frames): its label tracks are held in
#: memory, one integer a frame per object and modality.
MAX_FRAMES = 10_000_000

_TOP_FIELDS = {"name", "description", "frame_s", "n_frames", "field_of_view_deg", "head",
               "modalities", "error_rates", "objects", "ideal", "world"}
_OBJECT_FIELDS = {"id", "name", "azimuth_deg", "present", "labels", "no_label",
                  "error_rates", "body"}


def bundled_scenario_names() -> list[str]:
    """Names of the scenarios shipped with the package."""
    from importlib.resources import files

    return sorted(p.name[:-5] for p in files("sim").joinpath("scenarios").iterdir()
                  if p.name.endswith(".yaml"))


def bundled_scenario_path(name: str) -> Path:
    """Path of a scenario shipped with the package (``data/scenarios/NAME.yaml``).

    The repository's ``data/scenarios`` folder is installed as ``sim/scenarios``, so the
    bundled scenarios are found wherever ``dwmod`` is run from.
    """
    from importlib.resources import files

    path = Path(str(files("sim") / "scenarios" / f"{name}.yaml"))
    if not path.is_file():
        raise InputError(str(path), "(file)", f"no bundled scenario named {name!r}")
    return path


class _DuplicateKey(Exception):
    def __init__(self, key, first_line: int, line: int):
        super().__init__(key)
        self.key, self.first_line, self.line = key, first_line, line


class _UniqueKeyLoader(yaml.SafeLoader):
    """``yaml.SafeLoader`` that refuses a mapping with a key given twice: YAML forbids it,
    and PyYAML would keep the last one silently (a second ``n_frames:`` lower in the file
    would change the scenario without a word)."""


def _unique_mapping(loader: _UniqueKeyLoader, node, deep: bool = False):
    lines: dict = {}
    for key_node, _ in node.value:
        if key_node.tag == "tag:yaml.org,2002:merge":
            continue     # "<<: *anchor": merged by construct_mapping, the keys given here win
        key = loader.construct_object(key_node, deep=deep)
        try:
            if key in lines:
                raise _DuplicateKey(key, lines[key], key_node.start_mark.line + 1)
            lines[key] = key_node.start_mark.line + 1
        except TypeError:          # an unhashable key: construct_mapping says so
            pass
    return loader.construct_mapping(node, deep)


_UniqueKeyLoader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG, _unique_mapping)


def load_scenario(path: str | Path) -> Scenario:
    """Read and validate a scenario file. A bare name that is no file (``"fire"``) is the
    bundled scenario of that name (:func:`bundled_scenario_names`).

    Raises
    ------
    InputError
        When the file cannot be read, is not YAML, or any field is missing, of the wrong
        type or out of range. The message names the file and the field.
    """
    path = Path(path)
    if not path.exists() and path.name == str(path) and not path.suffix:
        try:
            path = bundled_scenario_path(path.name)       # a bundled scenario, by name
        except InputError:
            pass
    source = str(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise InputError(source, "(file)", "no such file (the bundled scenarios can be "
                         f"named: {', '.join(bundled_scenario_names())})") from None
    except (OSError, UnicodeDecodeError) as error:
        raise InputError(source, "(file)", f"cannot be read: {error}") from None
    try:
        raw = yaml.load(text, Loader=_UniqueKeyLoader)   # a yaml.SafeLoader: no objects
    except _DuplicateKey as error:
        raise InputError(source, str(error.key),
                         f"given twice, at lines {error.first_line} and {error.line}") from None
    except yaml.YAMLError as error:
        mark = getattr(error, "problem_mark", None)
        at = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        problem = getattr(error, "problem", None)
        raise InputError(source, "(file)",
                         f"is not valid YAML{at}" + (f": {problem}" if problem else "")) from None
    return parse_scenario(raw, source)


def parse_scenario(raw: Any, source: str = "<scenario>") -> Scenario:
    """Validate a scenario already loaded from YAML (a plain ``dict``)."""
    r = _Reader(source)
    r.mapping(raw, "", _TOP_FIELDS, {"name", "n_frames", "modalities", "objects"})
    name = r.string(raw["name"], "name")
    description = str(raw.get("description", ""))
    frame_s = r.number(raw.get("frame_s", 0.02), "frame_s", low=0.0, low_open=True)
    n_frames = r.integer(raw["n_frames"], "n_frames", low=1, high=MAX_FRAMES)
    fov_deg = r.number(raw.get("field_of_view_deg", 60.0), "field_of_view_deg",
                       low=0.0, high=360.0, low_open=True)

    head = scene.or_empty(raw.get("head"))
    r.mapping(head, "head", {"rest_azimuth_deg", "max_speed_deg_s"})
    rest = math.radians(r.number(head.get("rest_azimuth_deg", 0.0), "head.rest_azimuth_deg",
                                 low=-180.0, high=180.0))
    speed = head.get("max_speed_deg_s")
    if speed is not None:
        speed = math.radians(r.number(speed, "head.max_speed_deg_s", low=0.0, low_open=True))

    modalities = _parse_modalities(r, raw["modalities"])
    global_rates = _parse_error_rates(r, scene.or_empty(raw.get("error_rates")), modalities)
    world = scene.parse_world(raw.get("world"), r, field_of_view_deg=fov_deg)

    objects_raw = r.sequence(raw["objects"], "objects")
    if not objects_raw:
        r.fail("objects", "must list at least one object")
    objects = []
    seen_ids: dict[int, int] = {}
    for k, obj in enumerate(objects_raw):
        spec = _parse_object(r, obj, f"objects[{k}]", n_frames, modalities, global_rates,
                             frame_s, world, k)
        if spec.id in seen_ids:
            r.fail(f"objects[{k}].id", f"id {spec.id} is already used by objects[{seen_ids[spec.id]}]")
        seen_ids[spec.id] = k
        objects.append(spec)

    ideal = _parse_ideal(r, raw.get("ideal"), n_frames, seen_ids, objects)
    world, objects = scene.complete_scene(r, raw.get("world"), world, objects, modalities,
                                          n_frames, frame_s)
    return Scenario(name=name, description=description, source=source, frame_s=frame_s,
                    n_frames=n_frames, field_of_view=math.radians(fov_deg),
                    rest_azimuth=rest, max_speed=speed, modalities=modalities,
                    objects=tuple(objects), ideal_focus=ideal, world=world)


def _parse_modalities(r: _Reader, raw: Any) -> tuple[Modality, ...]:
    items = r.sequence(raw, "modalities")
    if not items:
        r.fail("modalities", "must list at least one modality")
    modalities = []
    for k, item in enumerate(items):
        where = f"modalities[{k}]"
        r.mapping(item, where, {"name", "labels", "needs_view"}, {"name", "labels"})
        name = r.string(item["name"], f"{where}.name")
        if any(m.name == name for m in modalities):
            r.fail(f"{where}.name", f"modality {name!r} is listed twice")
        labels = r.sequence(item["labels"], f"{where}.labels")
        if not labels:
            r.fail(f"{where}.labels", "must list at least one label")
        for i, label in enumerate(labels):
            r.string(label, f"{where}.labels[{i}]")
            if label == EMPTY_LABEL:
                r.fail(f"{where}.labels[{i}]",
                       f"{EMPTY_LABEL!r} is the implicit empty label; do not list it")
        if len(set(labels)) != len(labels):
            r.fail(f"{where}.labels", "labels must be distinct")
        needs_view = item.get("needs_view", False)
        if not isinstance(needs_view, bool):
            r.fail(f"{where}.needs_view", f"must be true or false, got {needs_view!r}")
        modalities.append(Modality(name, (EMPTY_LABEL, *labels), needs_view))
    return tuple(modalities)


def _parse_error_rates(r: _Reader, raw: Any, modalities, where: str = "error_rates",
                       base: np.ndarray | None = None) -> np.ndarray:
    """ε per modality and true label, shape ``(n_modalities, max_labels)``.

    Accepted forms per modality: a number (all labels), or a mapping
    ``{default: ε, per_label: {label: ε}}``.
    """
    names = {m.name: i for i, m in enumerate(modalities)}
    width = max(len(m.labels) for m in modalities)
    table = np.zeros((len(modalities), width)) if base is None else base.copy()
    r.mapping(raw, where, set(names))
    for name, value in raw.items():
        m = names[name]
        here = f"{where}.{name}"
        if isinstance(value, dict):
            r.mapping(value, here, {"default", "per_label"})
            if "default" in value:
                table[m, :] = check_rate(value["default"], r.source, f"{here}.default")
            per_label = scene.or_empty(value.get("per_label"))
            r.mapping(per_label, f"{here}.per_label", set(modalities[m].labels[1:]))
            for label, rate in per_label.items():
                table[m, modalities[m].index(label)] = check_rate(
                    rate, r.source, f"{here}.per_label.{label}")
        else:
            table[m, :] = check_rate(value, r.source, here)
    return table


def _label_track(r: _Reader, raw: Any, where: str, n_frames: int, modality: Modality,
                 track: np.ndarray) -> None:
    """Fill ``track`` from ``[[start, end, label], ...]``; intervals may not overlap."""
    owner = np.full(n_frames, -1)
    for k, item in enumerate(r.sequence(raw, where)):
        here = f"{where}[{k}]"
        start, end, label = r.interval(item, here, n_frames, n_extra=1)
        if not isinstance(label, str) or label not in modality.labels:
            r.fail(f"{here}[2] (label)", f"unknown label {label!r} for modality "
                   f"{modality.name!r}; known: {', '.join(modality.labels)}")
        clash = owner[start:end]
        if (clash >= 0).any():
            r.fail(here, f"overlaps {where}[{int(clash[clash >= 0][0])}]")
        owner[start:end] = k
        track[start:end] = modality.index(label)


def _parse_object(r: _Reader, raw: Any, where: str, n_frames: int, modalities,
                  global_rates: np.ndarray, frame_s: float, world: "scene.WorldSpec",
                  index: int) -> ObjectSpec:
    r.mapping(raw, where, _OBJECT_FIELDS, {"id", "azimuth_deg", "labels"})
    obj_id = r.integer(raw["id"], f"{where}.id", low=1)
    name = str(raw.get("name", f"o{obj_id}"))
    azimuth = math.radians(r.number(raw["azimuth_deg"], f"{where}.azimuth_deg",
                                    low=-180.0, high=180.0))
    present = raw.get("present", [0, n_frames])
    start, end = r.interval(present, f"{where}.present", n_frames)

    names = {m.name for m in modalities}
    labels_raw = r.mapping(raw["labels"], f"{where}.labels", names)
    no_label_raw = r.mapping(scene.or_empty(raw.get("no_label")), f"{where}.no_label", names)
    tracks = []
    for modality in modalities:
        track = np.zeros(n_frames, dtype=np.int64)
        _label_track(r, labels_raw.get(modality.name, []), f"{where}.labels.{modality.name}",
                     n_frames, modality, track)
        for k, item in enumerate(r.sequence(no_label_raw.get(modality.name, []),
                                            f"{where}.no_label.{modality.name}")):
            s, e = r.interval(item, f"{where}.no_label.{modality.name}[{k}]", n_frames)
            track[s:e] = 0
        track[:start] = 0
        track[end:] = 0
        track.setflags(write=False)
        tracks.append(track)

    rates = _parse_error_rates(r, scene.or_empty(raw.get("error_rates")), modalities,
                               f"{where}.error_rates", base=global_rates)
    rates.setflags(write=False)
    body = scene.parse_body(raw.get("body"), r, f"{where}.body", azimuth=azimuth,
                            present=(start, end), frame_s=frame_s, world=world,
                            default_kind=scene.kind_from_labels(modalities, tracks), index=index)
    if body is not None and body.levels_db_spl:
        audio = modalities[audio_modality(modalities)]
        for label, _ in body.levels_db_spl:
            if label not in audio.labels[1:]:
                r.fail(f"{where}.body.levels_db_spl.{label}",
                       f"not a label of the {audio.name!r} modality; known: "
                       f"{', '.join(audio.labels[1:])}")
    return ObjectSpec(id=obj_id, name=name, azimuth=azimuth, present=(start, end),
                      labels=tuple(tracks), error_rates=rates, body=body)


def _parse_ideal(r: _Reader, raw: Any, n_frames: int, ids: dict[int, int],
                 objects) -> np.ndarray:
    """The ideal schedule ``[[start, end, target], ...]``, target an object id or ``rest``.

    Frames not covered face the rest position. A target must be present for the whole of
    its interval (the robot cannot be asked to face an object that is not there).
    """
    focus = np.full(n_frames, -1, dtype=np.int64)
    if raw is None:
        focus.setflags(write=False)
        return focus
    owner = np.full(n_frames, -1)
    for k, item in enumerate(r.sequence(raw, "ideal")):
        here = f"ideal[{k}]"
        start, end, target = r.interval(item, here, n_frames, n_extra=1)
        if target == REST:
            index = -1
        elif isinstance(target, int) and not isinstance(target, bool) and target in ids:
            index = ids[target]
        else:
            r.fail(f"{here}[2] (target)", f"must be an object id ({', '.join(map(str, ids))}) "
                   f"or {REST!r}, got {target!r}")
        if index >= 0:
            first, last = objects[index].present
            if start < first or end > last:
                r.fail(here, f"faces object {target} over [{start}, {end}), but it is present "
                       f"over [{first}, {last}) only")
        clash = owner[start:end]
        if (clash >= 0).any():
            r.fail(here, f"overlaps ideal[{int(clash[clash >= 0][0])}]")
        owner[start:end] = k
        focus[start:end] = index
    focus.setflags(write=False)
    return focus
