"""Physical fields of a scenario: the world (``world:``) and each object's body (``body:``).

Both are optional. A scenario with neither stays a label-level scenario
(``Scenario.world`` and every ``ObjectSpec.body`` are ``None``); :func:`resolve_scene` still
gives it default bodies so it can be rendered. As soon as a scenario has a ``world:``
mapping or one ``body:``, every object gets a body (the defaults below for those without
one) and the layout is checked: nothing inside the robot, no two bodies overlapping while
both are present.

File format (lengths in metres, angles in degrees, colours as ``[r, g, b]`` in [0, 1] or
``"#rrggbb"``)::

    world:                       # all optional; defaults shown
      robot_x_m: 0.0             # the robot's base on the floor, world frame
      robot_y_m: 0.0
      default_distance_m: 2.0    # distance of a body placed by its azimuth only
      floor_rgb: [0.50, 0.43, 0.36]
      room_size_m: [10.0, 10.0]  # walls (2.8 m high) around the robot; [0, 0]: no walls
      wall_rgb: [0.86, 0.84, 0.79]
      physics_substeps: 5        # physics steps per frame (1/250 s at 20 ms frames)
      camera:
        width_px: 160
        height_px: 120
        horizontal_fov_deg: 60   # the head camera's: field_of_view_deg, its default
        every_n_frames: 1        # render every k-th frame

    objects:
      - id: 4
        azimuth_deg: -60
        ...
        body:                    # all optional
          kind: person           # person | fire | prop; default from the visual labels
          distance_m: 2.0        # at the object's azimuth_deg, from the robot; or
          # x_m: 1.0             # x_m and y_m together: a world position instead,
          # y_m: -1.7            # within 5° of azimuth_deg
          height_m: 1.75         # person 1.75, fire 0.8, prop 0.75
          radius_m: 0.25         # footprint: person 0.25, fire 0.3, prop 0.25
          appearance:
            rgb: [0.16, 0.38, 0.74]   # clothing / flame / prop colour: required for a
                                      # person or a prop (a fire's default: orange)
            flicker_hz: 10            # fire only: how often the flame's colours change,
                                      # in [0, 1 / frame_s]; 0 for a steady flame
            skin_rgb: [0.87, 0.69, 0.56]   # person only, optional
            trousers_rgb: [0.2, 0.22, 0.3] # person only, optional
          levels_db_spl:         # optional: sound level at 1 m per audio label, dB SPL;
            yelling: 85          # unlisted labels sound at their class's typical level
          motion:
            speed_m_s: 1.2       # > 0
            start_frame: 1200    # default: the object's first present frame
            waypoints:           # visited in order from the body's position; the last
              - {x_m: 1.5, y_m: 0.5}   # within 5° of the object's azimuth_deg, which the
              - {azimuth_deg: -60, distance_m: 1.5}   # label level uses

Defaults for an object without ``body:``: a person when its visual labels (the labels of
a modality with ``needs_view: true``) include ``person``, a fire when they include
``fire``, else a prop; standing at its ``azimuth_deg``, ``default_distance_m`` from the
robot; persons get distinct clothing colours in object order. Azimuths are measured
counter-clockwise from +x (+90° is to the robot's left), as everywhere in the scenario.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, replace
from typing import Any, Sequence

import numpy as np

from robot.binaural_model import wrap_angle_float
from robot.geometry import FOOTPRINT_RADIUS_M

BODY_KINDS = ("person", "fire", "prop")
#: Default height, m, and footprint radius, m, per kind.
DEFAULT_HEIGHT_M = {"person": 1.75, "fire": 0.8, "prop": 0.75}
DEFAULT_RADIUS_M = {"person": 0.25, "fire": 0.3, "prop": 0.25}
#: Distinct clothing colours for persons without an appearance, in object order.
CLOTHING_PALETTE = ((0.16, 0.38, 0.74), (0.18, 0.60, 0.34), (0.55, 0.32, 0.70),
                    (0.10, 0.60, 0.65), (0.82, 0.70, 0.15), (0.75, 0.30, 0.55))
DEFAULT_SKIN_RGB = (0.87, 0.69, 0.56)
DEFAULT_TROUSERS_RGB = (0.20, 0.22, 0.30)
DEFAULT_FIRE_RGB = (1.0, 0.42, 0.05)
DEFAULT_PROP_RGB = (0.55, 0.42, 0.30)
#: How often a fire's flame changes colour, Hz: about the 10 Hz at which flames flicker
#: in video, the frequency video flame detectors look for (Töreyin et al., 2006).
DEFAULT_FLICKER_HZ = 10.0
#: Smallest gap allowed between a body and the robot's footprint, m.
ROBOT_CLEARANCE_M = 0.05

_WORLD_FIELDS = {"robot_x_m", "robot_y_m", "default_distance_m", "floor_rgb",
                 "room_size_m", "wall_rgb", "physics_substeps", "camera"}
_CAMERA_FIELDS = {"width_px", "height_px", "horizontal_fov_deg", "every_n_frames"}
#: The widest field of view the head camera can be drawn with, degrees.
MAX_CAMERA_FOV_DEG = 170.0
#: Farthest a body may stand from the robot, m (horizontally): the binaural synthesis
#: hears sources up to 20 m away (``sim.binaural.BinauralConfig.max_distance_m``) and the
#: head camera draws to 20 m; the margin keeps a body's mouth and flames within them.
MAX_BODY_DISTANCE_M = 19.5
_BODY_FIELDS = {"kind", "distance_m", "x_m", "y_m", "height_m", "radius_m", "appearance",
                "motion", "levels_db_spl"}
_APPEARANCE_FIELDS = {"rgb", "skin_rgb", "trousers_rgb"}
_MOTION_FIELDS = {"speed_m_s", "start_frame", "waypoints"}


@dataclass(frozen=True)
class WorldSpec:
    """The physical world of a scenario (seed-independent).

    Attributes
    ----------
    robot_position : tuple[float, float]
        World (x, y) of the robot's base, m.
    default_distance : float
        Distance from the robot of a body placed by its azimuth only, m.
    floor_rgb : tuple[float, float, float]
        Floor colour, each in [0, 1].
    room_size : tuple[float, float]
        Inner size (along x, along y) of the room centred on the robot, m; ``(0, 0)``
        for no walls.
    wall_rgb : tuple[float, float, float]
        Wall colour, each in [0, 1].
    physics_substeps : int
        Physics steps per frame; the step is ``frame_s / physics_substeps``.
    camera_width, camera_height : int
        Head camera image size, pixels.
    camera_horizontal_fov : float
        Head camera horizontal field of view, radians.
    camera_every : int
        The camera renders every ``camera_every``-th frame.
    """

    robot_position: tuple[float, float] = (0.0, 0.0)
    default_distance: float = 2.0
    floor_rgb: tuple[float, float, float] = (0.50, 0.43, 0.36)
    room_size: tuple[float, float] = (10.0, 10.0)
    wall_rgb: tuple[float, float, float] = (0.86, 0.84, 0.79)
    physics_substeps: int = 5
    camera_width: int = 160
    camera_height: int = 120
    camera_horizontal_fov: float = math.radians(60.0)
    camera_every: int = 1

    def __post_init__(self):
        if not self.default_distance > 0:
            raise ValueError(f"WorldSpec.default_distance must be > 0 m, got {self.default_distance}")
        if self.physics_substeps < 1 or self.camera_every < 1:
            raise ValueError("WorldSpec.physics_substeps and camera_every must be >= 1")


@dataclass(frozen=True)
class Appearance:
    """Colours of a body, each ``(r, g, b)`` in [0, 1].

    ``rgb`` is the clothing of a person, the flame of a fire, the colour of a prop.
    ``flicker_hz`` is how many times a second a fire's flame changes colour (held in
    between; 0: never); other kinds ignore it.
    """

    rgb: tuple[float, float, float]
    skin_rgb: tuple[float, float, float] = DEFAULT_SKIN_RGB
    trousers_rgb: tuple[float, float, float] = DEFAULT_TROUSERS_RGB
    flicker_hz: float = DEFAULT_FLICKER_HZ

    def __post_init__(self):
        if not self.flicker_hz >= 0.0 or not math.isfinite(self.flicker_hz):
            raise ValueError(f"Appearance.flicker_hz must be >= 0 Hz, got {self.flicker_hz!r}")


@dataclass(frozen=True)
class Motion:
    """A walk along waypoints at constant speed.

    Attributes
    ----------
    waypoints : tuple[tuple[float, float], ...]
        World (x, y) points visited in order after the body's start position, m.
    speed : float
        Walking speed, m/s, > 0.
    start_s : float
        When the walk starts, s.
    """

    waypoints: tuple[tuple[float, float], ...]
    speed: float
    start_s: float

    def __post_init__(self):
        if not self.speed > 0:
            raise ValueError(f"Motion.speed must be > 0 m/s, got {self.speed}")
        if not self.waypoints:
            raise ValueError("Motion.waypoints must list at least one point")


@dataclass(frozen=True)
class BodySpec:
    """The physical body of one scenario object.

    Attributes
    ----------
    kind : str
        ``"person"``, ``"fire"`` or ``"prop"``.
    position : tuple[float, float]
        World (x, y) of the body's vertical axis at the start, m.
    height : float
        Height above the floor, m.
    radius : float
        Footprint radius, m (used for overlap checks and the map).
    appearance : Appearance
    motion : Motion or None
        ``None`` for a body that stays where it is.
    levels_db_spl : tuple of (str, float)
        Sound level at 1 m, dB SPL, per audio label (sound class) the object emits; a class
        not listed sounds at its typical level (``sim.sources``).
    """

    kind: str
    position: tuple[float, float]
    height: float
    radius: float
    appearance: Appearance
    motion: Motion | None = None
    levels_db_spl: tuple[tuple[str, float], ...] = ()

    def __post_init__(self):
        if self.kind not in BODY_KINDS:
            raise ValueError(f"BodySpec.kind must be one of {', '.join(BODY_KINDS)}, got {self.kind!r}")
        if not (self.height > 0 and self.radius > 0):
            raise ValueError("BodySpec.height and radius must be > 0 m")

    @property
    def source_height(self) -> float:
        """Height of the point a sound comes from, m: a person's head centre (its mouth),
        the middle of a fire or a prop."""
        if self.kind == "person":
            return self.height - person_head_radius(self.height)
        return self.height / 2.0

    def path(self) -> np.ndarray:
        """The start position then every waypoint, world (x, y), m, shape ``(k + 1, 2)``
        (read-only)."""
        return self._path

    def arrival_times(self) -> np.ndarray:
        """When the body is at each point of :meth:`path`, s, shape ``(k + 1,)``
        (read-only)."""
        return self._arrivals

    # computed once: the world asks for them at every frame of a walk
    @functools.cached_property
    def _path(self) -> np.ndarray:
        points = [self.position] + list(self.motion.waypoints if self.motion else ())
        return _read_only(np.array(points, dtype=float))

    @functools.cached_property
    def _arrivals(self) -> np.ndarray:
        if self.motion is None:
            return _read_only(np.zeros(1))
        lengths = np.linalg.norm(np.diff(self._path, axis=0), axis=1)
        # t_k = t_start + (Σ_{i<k} |p_{i+1} − p_i|) / v
        return _read_only(self.motion.start_s
                          + np.concatenate([[0.0], np.cumsum(lengths)]) / self.motion.speed)

    def positions_at(self, times_s: np.ndarray) -> np.ndarray:
        """World (x, y) of the body's axis at each time, m, shape ``times_s.shape + (2,)``.

        Before its walk starts a body is at :attr:`position`; after it ends, at the last
        waypoint.
        """
        times_s = np.asarray(times_s, dtype=float)
        path = self.path()
        if self.motion is None:
            return np.broadcast_to(path[0], times_s.shape + (2,)).copy()
        arrivals = self.arrival_times()
        x = np.interp(times_s, arrivals, path[:, 0])
        y = np.interp(times_s, arrivals, path[:, 1])
        return np.stack([x, y], axis=-1)

    def heading_at(self, time_s: float) -> float | None:
        """Walking direction at ``time_s``, world radians, or ``None`` when standing."""
        if self.motion is None:
            return None
        arrivals = self.arrival_times()
        if not arrivals[0] <= time_s < arrivals[-1]:
            return None
        k = int(np.searchsorted(arrivals, time_s, side="right")) - 1
        step = self.path()[k + 1] - self.path()[k]
        return math.atan2(step[1], step[0])


def _read_only(array: np.ndarray) -> np.ndarray:
    array.flags.writeable = False
    return array


def person_head_radius(height: float) -> float:
    """Head radius of a person of the given height, m (0.065 of the height)."""
    return 0.065 * height


# -- parsing --------------------------------------------------------------------------


def parse_world(raw: dict | None, reader, where: str = "world",
                field_of_view_deg: float | None = None) -> WorldSpec:
    """Validate the optional top-level ``world:`` mapping; ``None`` gives the defaults.

    The camera's ``horizontal_fov_deg`` defaults to the scenario's ``field_of_view_deg``
    (when a camera can have it, at most 170°), so that the label level and the camera see
    one field; a camera field of view other than the scenario's is refused.

    Parameters
    ----------
    raw : dict or None
        The mapping as loaded from YAML.
    reader
        The scenario reader (``sim.scenario._Reader``): typed access that raises
        :class:`sim.errors.InputError` naming the file and the field.
    where : str
        Field path of ``raw`` for messages.
    field_of_view_deg : float, optional
        The scenario's ``field_of_view_deg``.
    """
    defaults = default_world(field_of_view_deg)
    if raw is None:
        return defaults
    reader.mapping(raw, where, _WORLD_FIELDS)
    camera = or_empty(raw.get("camera"))
    reader.mapping(camera, f"{where}.camera", _CAMERA_FIELDS)
    # (the scenario's field_of_view_deg when the camera does not set its own)
    fov_field = (f"{where}.camera.horizontal_fov_deg" if "horizontal_fov_deg" in camera
                 else "field_of_view_deg")
    fov_deg = reader.number(camera.get("horizontal_fov_deg", math.degrees(defaults.camera_horizontal_fov)),
                            fov_field, low=1.0, high=MAX_CAMERA_FOV_DEG)
    if field_of_view_deg is not None and "horizontal_fov_deg" in camera \
            and not math.isclose(fov_deg, field_of_view_deg):
        reader.fail(f"{where}.camera.horizontal_fov_deg",
                    f"{fov_deg:g}° differs from field_of_view_deg ({field_of_view_deg:g}°): the "
                    "label level and the camera would see different fields (leave it out to "
                    "take field_of_view_deg)")
    return WorldSpec(
        robot_position=(reader.number(raw.get("robot_x_m", 0.0), f"{where}.robot_x_m"),
                        reader.number(raw.get("robot_y_m", 0.0), f"{where}.robot_y_m")),
        default_distance=reader.number(raw.get("default_distance_m", defaults.default_distance),
                                       f"{where}.default_distance_m", low=0.5, high=50.0),
        floor_rgb=_colour(reader, raw.get("floor_rgb", defaults.floor_rgb), f"{where}.floor_rgb"),
        room_size=_room_size(reader, raw.get("room_size_m", list(defaults.room_size)),
                             f"{where}.room_size_m"),
        wall_rgb=_colour(reader, raw.get("wall_rgb", defaults.wall_rgb), f"{where}.wall_rgb"),
        physics_substeps=reader.integer(raw.get("physics_substeps", defaults.physics_substeps),
                                        f"{where}.physics_substeps", low=1, high=100),
        camera_width=reader.integer(camera.get("width_px", defaults.camera_width),
                                    f"{where}.camera.width_px", low=8, high=4096),
        camera_height=reader.integer(camera.get("height_px", defaults.camera_height),
                                     f"{where}.camera.height_px", low=6, high=4096),
        camera_horizontal_fov=math.radians(fov_deg),
        camera_every=reader.integer(camera.get("every_n_frames", defaults.camera_every),
                                    f"{where}.camera.every_n_frames", low=1),
    )


def parse_body(raw: dict | None, reader, where: str, *, azimuth: float,
               present: tuple[int, int], frame_s: float, world: WorldSpec,
               default_kind: str, index: int) -> BodySpec | None:
    """Validate an object's optional ``body:`` mapping; ``None`` when there is none.

    Parameters
    ----------
    raw : dict or None
        The mapping as loaded from YAML.
    reader
        The scenario reader (raises :class:`sim.errors.InputError`).
    where : str
        Field path of ``raw``, e.g. ``"objects[2].body"``.
    azimuth : float
        The object's world azimuth ``azimuth_deg``, radians (placement by distance).
    present : tuple[int, int]
        The object's presence interval, frames ``[start, end)`` (default walk start).
    frame_s : float
        Frame length, s.
    world : WorldSpec
        Robot position and default distance.
    default_kind : str
        Kind when the mapping gives none (see :func:`kind_from_labels`).
    index : int
        The object's place in the scenario (picks a default clothing colour).
    """
    if raw is None:
        return None
    reader.mapping(raw, where, _BODY_FIELDS)
    kind = raw.get("kind", default_kind)
    if kind not in BODY_KINDS:
        reader.fail(f"{where}.kind", f"must be one of {', '.join(BODY_KINDS)}, got {kind!r}")
    position, position_field = _position(reader, raw, where, azimuth, world)
    height = reader.number(raw.get("height_m", DEFAULT_HEIGHT_M[kind]), f"{where}.height_m",
                           low=0.05, high=5.0)
    radius = reader.number(raw.get("radius_m", DEFAULT_RADIUS_M[kind]), f"{where}.radius_m",
                           low=0.05, high=3.0)
    appearance = _appearance(reader, raw.get("appearance"), f"{where}.appearance", kind, index,
                             frame_s)
    motion, fields = None, [position_field]
    if raw.get("motion") is not None:
        motion, waypoint_fields = _motion(reader, raw["motion"], f"{where}.motion", position,
                                          present, frame_s, world)
        fields += waypoint_fields
    levels = or_empty(raw.get("levels_db_spl"))
    reader.mapping(levels, f"{where}.levels_db_spl",
                   set(map(str, levels)) if isinstance(levels, dict) else set())
    levels_db_spl = tuple(
        (str(name), reader.number(value, f"{where}.levels_db_spl.{name}", low=0.0, high=140.0))
        for name, value in levels.items())
    body = BodySpec(kind=kind, position=position, height=height, radius=radius,
                    appearance=appearance, motion=motion, levels_db_spl=levels_db_spl)
    _check_clear_of_robot(reader, body, fields, world)
    return body


def kind_from_labels(modalities: Sequence, tracks: Sequence[np.ndarray]) -> str:
    """The default body kind of an object from the labels it ever takes.

    Looks at the modalities with ``needs_view`` (the visual labels), or at all of them when
    none needs the view: ``"person"`` if ``person`` is among them, else ``"fire"`` if
    ``fire`` is, else ``"prop"``.
    """
    visual = [k for k, m in enumerate(modalities) if m.needs_view] or range(len(modalities))
    names = {modalities[k].labels[i] for k in visual for i in np.unique(tracks[k])}
    if "person" in names:
        return "person"
    if "fire" in names:
        return "fire"
    return "prop"


def default_body(kind: str, azimuth: float, world: WorldSpec, index: int) -> BodySpec:
    """The body of an object without ``body:``: standing at its azimuth, at the default
    distance from the robot, with the default size and colours of its kind."""
    x0, y0 = world.robot_position
    position = (x0 + world.default_distance * math.cos(azimuth),
                y0 + world.default_distance * math.sin(azimuth))
    return BodySpec(kind=kind, position=position, height=DEFAULT_HEIGHT_M[kind],
                    radius=DEFAULT_RADIUS_M[kind], appearance=_default_appearance(kind, index))


def complete_scene(reader, world_raw: dict | None, world: WorldSpec, objects: Sequence,
                   modalities: Sequence, n_frames: int, frame_s: float):
    """Give every object a body and check the layout, when the scenario is physical.

    A scenario is physical when it has ``world:`` or at least one ``body:``. Then every
    object without a body gets :func:`default_body`, and no two bodies may overlap during
    frames where both are present.

    Returns
    -------
    world : WorldSpec or None
        ``None`` for a label-level scenario.
    objects : tuple[ObjectSpec, ...]
        The objects, with ``body`` filled when physical.
    """
    if world_raw is None and all(o.body is None for o in objects):
        return None, tuple(objects)
    explicit = [o.body is not None for o in objects]
    completed = tuple(
        o if o.body is not None else replace(o, body=default_body(
            kind_from_labels(modalities, o.labels), o.azimuth, world, k))
        for k, o in enumerate(objects))
    for k, o in enumerate(completed):
        if not explicit[k]:
            _check_clear_of_robot(reader, o.body, [f"objects[{k}] (default body)"], world)
    _check_overlaps(reader, completed, explicit, n_frames, frame_s)
    _check_azimuths(reader, completed, explicit, world, frame_s)
    return world, completed


#: How far, degrees, a body placed by x_m / y_m (or the end of its walk) may stand from the
#: object's azimuth_deg, which the label level uses.
AZIMUTH_TOLERANCE_DEG = 5.0


def _check_azimuths(reader, objects, explicit, world: WorldSpec, frame_s: float) -> None:
    """A body stands, or ends its walk while its object is present, at its object's
    ``azimuth_deg``: the label level and the ideal schedule know the object by that
    azimuth only."""
    x0, y0 = world.robot_position
    for k, o in enumerate(objects):
        if not explicit[k]:
            continue
        motion = o.body.motion
        if motion is not None:
            arrival, leaves = float(o.body.arrival_times()[-1]), o.present[1] * frame_s
            if arrival > leaves + 1e-9:
                reader.fail(f"objects[{k}].body.motion",
                            f"the walk ends at t = {arrival:.1f} s, after the object's "
                            f"presence ends at {leaves:.1f} s: it never reaches its "
                            "azimuth_deg, where the label level puts it (raise speed_m_s or "
                            "start the walk earlier)")
        x, y = motion.waypoints[-1] if motion is not None else o.body.position
        azimuth = math.atan2(y - y0, x - x0)
        if abs(wrap_angle_float(azimuth - o.azimuth)) > math.radians(AZIMUTH_TOLERANCE_DEG):
            where = "ends its walk" if motion is not None else "stands"
            reader.fail(f"objects[{k}].body",
                        f"{where} at azimuth {math.degrees(azimuth):.1f}° from the robot, but "
                        f"the object's azimuth_deg is {math.degrees(o.azimuth):.1f}° (the label "
                        f"level puts it there); they may differ by {AZIMUTH_TOLERANCE_DEG:g}° "
                        "at most")


def or_empty(value):
    """An optional mapping's value: ``{}`` when left out or null, else as written (a 0 or
    a list is then refused as not a mapping, rather than taken for the defaults)."""
    return {} if value is None else value


def default_world(field_of_view_deg: float | None = None) -> WorldSpec:
    """The world of a scenario without ``world:``: the defaults, the camera's field of
    view the scenario's ``field_of_view_deg`` when a camera can have it (at most 170°)."""
    defaults = WorldSpec()
    if field_of_view_deg is not None and field_of_view_deg <= MAX_CAMERA_FOV_DEG:
        defaults = replace(defaults, camera_horizontal_fov=math.radians(field_of_view_deg))
    return defaults


def resolve_scene(scenario) -> tuple[WorldSpec, tuple[BodySpec, ...]]:
    """The world and one body per object of any scenario, defaults filled in.

    A label-level scenario's default bodies are checked by :func:`check_default_bodies`,
    not here.
    """
    world = (scenario.world if scenario.world is not None
             else default_world(math.degrees(scenario.field_of_view)))
    bodies = tuple(
        o.body if o.body is not None else default_body(
            kind_from_labels(scenario.modalities, o.labels), o.azimuth, world, k)
        for k, o in enumerate(scenario.objects))
    return world, bodies


def check_default_bodies(scenario) -> None:
    """Refuse a label-level scenario whose default bodies cannot stand where the
    co-simulation would build them: in each other, or in the robot. (A physical
    scenario's bodies are checked when it is read.)

    Raises
    ------
    InputError
        Naming the scenario's file and the object.
    """
    if scenario.world is not None:
        return
    from sim.errors import InputError
    from sim.scenario import _Reader

    reader = _Reader(scenario.source)
    world, bodies = resolve_scene(scenario)
    objects = [replace(o, body=body) for o, body in zip(scenario.objects, bodies)]
    try:
        for k, o in enumerate(objects):
            _check_clear_of_robot(reader, o.body, [f"objects[{k}] (default body)"], world)
        _check_overlaps(reader, objects, [False] * len(objects), scenario.n_frames,
                        scenario.frame_s)
    except InputError as error:
        raise InputError(error.source, error.field, f"{error.problem} (without world: or "
                         f"body:, every object stands {world.default_distance:g} m from the "
                         "robot at its azimuth; give it a body: with distance_m, or move "
                         "it)") from None


def _position(reader, raw: dict, where: str, azimuth: float, world: WorldSpec):
    has_xy = [key in raw for key in ("x_m", "y_m")]
    if any(has_xy):
        if not all(has_xy):
            missing = "y_m" if has_xy[0] else "x_m"
            reader.fail(f"{where}.{missing}", "x_m and y_m must be given together")
        if "distance_m" in raw:
            reader.fail(f"{where}.distance_m", "give either distance_m or x_m and y_m, not both")
        return ((reader.number(raw["x_m"], f"{where}.x_m"),
                 reader.number(raw["y_m"], f"{where}.y_m")), f"{where}.x_m")
    distance = reader.number(raw.get("distance_m", world.default_distance), f"{where}.distance_m",
                             low=0.0, low_open=True, high=100.0)
    x0, y0 = world.robot_position
    return (x0 + distance * math.cos(azimuth), y0 + distance * math.sin(azimuth)), f"{where}.distance_m"


def _waypoint(reader, raw: Any, where: str, world: WorldSpec) -> tuple[float, float]:
    if isinstance(raw, dict) and ("x_m" in raw or "y_m" in raw):
        reader.mapping(raw, where, {"x_m", "y_m"}, {"x_m", "y_m"})
        return reader.number(raw["x_m"], f"{where}.x_m"), reader.number(raw["y_m"], f"{where}.y_m")
    reader.mapping(raw, where, {"azimuth_deg", "distance_m"}, {"azimuth_deg", "distance_m"})
    azimuth = math.radians(reader.number(raw["azimuth_deg"], f"{where}.azimuth_deg",
                                         low=-180.0, high=180.0))
    distance = reader.number(raw["distance_m"], f"{where}.distance_m", low=0.0, low_open=True,
                             high=100.0)
    x0, y0 = world.robot_position
    return x0 + distance * math.cos(azimuth), y0 + distance * math.sin(azimuth)


def _motion(reader, raw: Any, where: str, start: tuple[float, float], present: tuple[int, int],
            frame_s: float, world: WorldSpec):
    reader.mapping(raw, where, _MOTION_FIELDS, {"speed_m_s", "waypoints"})
    speed = reader.number(raw["speed_m_s"], f"{where}.speed_m_s", low=0.0, low_open=True,
                          high=20.0)
    start_frame = reader.integer(raw.get("start_frame", present[0]), f"{where}.start_frame",
                                 low=0)
    if start_frame >= present[1]:
        reader.fail(f"{where}.start_frame", f"the walk would start at frame {start_frame}, "
                    f"after the object has left (present until frame {present[1]})")
    items = reader.sequence(raw["waypoints"], f"{where}.waypoints")
    if not items:
        reader.fail(f"{where}.waypoints", "must list at least one waypoint")
    points, fields, previous = [], [], start
    for k, item in enumerate(items):
        here = f"{where}.waypoints[{k}]"
        point = _waypoint(reader, item, here, world)
        if math.dist(point, previous) < 1e-6:
            reader.fail(here, "is where the body already is (the start position or the "
                        "previous waypoint)")
        points.append(point)
        fields.append(here)
        previous = point
    return Motion(waypoints=tuple(points), speed=speed, start_s=start_frame * frame_s), fields


def _colour(reader, raw: Any, where: str) -> tuple[float, float, float]:
    if isinstance(raw, str):
        text = raw.strip().lstrip("#")
        if len(text) == 6:
            try:
                return tuple(int(text[i:i + 2], 16) / 255.0 for i in (0, 2, 4))
            except ValueError:
                pass
        reader.fail(where, f"must be [r, g, b] in [0, 1] or \"#rrggbb\", got {raw!r}")
    if not isinstance(raw, (list, tuple)) or len(raw) != 3:
        reader.fail(where, f"must be [r, g, b] in [0, 1] or \"#rrggbb\", got {raw!r}")
    return tuple(reader.number(c, f"{where}[{i}]", low=0.0, high=1.0) for i, c in enumerate(raw))


def _room_size(reader, raw: Any, where: str) -> tuple[float, float]:
    if not isinstance(raw, (list, tuple)) or len(raw) != 2:
        reader.fail(where, f"must be [size_x, size_y] in m, got {raw!r}")
    size = tuple(reader.number(v, f"{where}[{i}]", low=0.0, high=100.0) for i, v in enumerate(raw))
    if (size[0] == 0) != (size[1] == 0):
        reader.fail(where, "both sizes must be 0 (no walls) or both > 0")
    if 0 < min(size) < 2 * (FOOTPRINT_RADIUS_M + ROBOT_CLEARANCE_M):
        reader.fail(where, f"a room of {size[0]:g} x {size[1]:g} m is too small for the robot")
    return size


def _appearance(reader, raw: Any, where: str, kind: str, index: int,
                frame_s: float) -> Appearance:
    if raw is None:
        return _default_appearance(kind, index)
    if kind == "fire":  # the flame's colour has a default, its flicker too
        reader.mapping(raw, where, {"rgb", "flicker_hz"})
        flicker = reader.number(raw.get("flicker_hz", DEFAULT_FLICKER_HZ), f"{where}.flicker_hz",
                                low=0.0)
        if flicker > 1.0 / frame_s:
            reader.fail(f"{where}.flicker_hz", f"must be <= {1.0 / frame_s:g} Hz, got {flicker:g}: "
                        f"the flame can change colour once a frame at most ({frame_s * 1e3:g} ms)")
        rgb = _colour(reader, raw["rgb"], f"{where}.rgb") if "rgb" in raw else DEFAULT_FIRE_RGB
        return Appearance(rgb=rgb, flicker_hz=flicker)
    allowed = _APPEARANCE_FIELDS if kind == "person" else {"rgb"}
    reader.mapping(raw, where, allowed, {"rgb"})
    extra = {key: _colour(reader, raw[key], f"{where}.{key}")
             for key in ("skin_rgb", "trousers_rgb") if key in raw}
    return Appearance(rgb=_colour(reader, raw["rgb"], f"{where}.rgb"), **extra)


def _default_appearance(kind: str, index: int) -> Appearance:
    if kind == "person":
        return Appearance(rgb=CLOTHING_PALETTE[index % len(CLOTHING_PALETTE)])
    return Appearance(rgb=DEFAULT_FIRE_RGB if kind == "fire" else DEFAULT_PROP_RGB)


def _segment_distance(point: np.ndarray, a: np.ndarray, b: np.ndarray) -> float:
    """Distance from ``point`` to the segment ``ab`` (all shape ``(2,)``), m."""
    ab = b - a
    length2 = float(ab @ ab)
    s = 0.0 if length2 == 0 else min(max(float((point - a) @ ab) / length2, 0.0), 1.0)
    return float(np.linalg.norm(point - (a + s * ab)))


def _check_clear_of_robot(reader, body: BodySpec, fields: list[str], world: WorldSpec) -> None:
    """Every point of the body's path inside the room, and every segment clear of the robot."""
    robot = np.asarray(world.robot_position, dtype=float)
    path = body.path()
    keep_out = FOOTPRINT_RADIUS_M + ROBOT_CLEARANCE_M + body.radius
    half_room = np.asarray(world.room_size, dtype=float) / 2 - body.radius
    for k, field in enumerate(fields):
        far = float(np.hypot(*(path[k] - robot)))
        if far > MAX_BODY_DISTANCE_M:
            reader.fail(field, f"puts the body {far:.2f} m from the robot, farther than the "
                        f"{MAX_BODY_DISTANCE_M:g} m the robot hears and sees (its ears take "
                        "sources up to 20 m away, its camera draws to 20 m)")
        if world.room_size[0] > 0 and (np.abs(path[k] - robot) > half_room).any():
            reader.fail(field, f"puts the body (radius {body.radius:g} m) at x = {path[k][0]:.2f} "
                        f"m, y = {path[k][1]:.2f} m, through the walls of the "
                        f"{world.room_size[0]:g} x {world.room_size[1]:g} m room "
                        "(world.room_size_m)")
        a = path[max(k - 1, 0)]
        distance = _segment_distance(robot, a, path[k])
        if distance < keep_out:
            what = "the body" if k == 0 else "its walk to this waypoint"
            reader.fail(field, f"{what} comes within {distance:.2f} m of the robot's axis: "
                        f"the body (radius {body.radius:g} m) would be inside the robot head; "
                        f"keep it at least {keep_out:.2f} m away")


def _check_overlaps(reader, objects: Sequence, explicit: Sequence[bool], n_frames: int,
                    frame_s: float) -> None:
    times = np.arange(n_frames) * frame_s
    tracks = [o.body.positions_at(times) for o in objects]
    for j, b in enumerate(objects):
        for i in range(j):
            a = objects[i]
            both = np.zeros(n_frames, dtype=bool)
            both[max(a.present[0], b.present[0]):min(a.present[1], b.present[1])] = True
            gap = np.linalg.norm(tracks[i] - tracks[j], axis=-1)
            clash = both & (gap < a.body.radius + b.body.radius)
            if clash.any():
                n = int(np.argmax(clash))
                # name the body written in the file (the later one when both are)
                here, other = (j, i) if explicit[j] or not explicit[i] else (i, j)
                field = f"objects[{here}].body" + ("" if explicit[here] else " (default)")
                reader.fail(field,
                            f"overlaps objects[{other}] ({objects[other].name}) at frame {n} "
                            f"(t = {times[n]:.2f} s): their axes are {gap[n]:.2f} m apart, "
                            f"closer than their radii {a.body.radius:g} + {b.body.radius:g} m")
