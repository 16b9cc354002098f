"""The PyBullet world of a scenario: floor, robot head and scene bodies, frame by frame.

The world, the scenario and the loop are kept apart (as dm_control keeps ``Physics``,
``Task`` and ``Environment``): a :class:`World` is built from a
:class:`sim.scenario.Scenario` and advanced one 20 ms frame at a time by whoever owns the
loop. The frame rate is not the physics rate: each :meth:`World.step_frame` runs
``physics_substeps`` physics steps (5 steps of 1/250 s by default), then puts the scene
bodies where the scenario says they are at the new frame.

Scene bodies are kinematic (mass 0) and built of parts, each its own static rigid body
in maximal coordinates (a multibody with links would cost microseconds per physics step;
these cost almost nothing): persons (legs, torso and arms in their clothing colour, a
head), fires (embers and seven flame tongues; three of them change colour
``appearance.flicker_hz`` times a second, 10 by default, drawn from the generator given
to the world) and props (a box). A room (four walls and a ceiling) stands around the
robot (``world.room_size_m``); with the tiny renderer it is drawn by ray casting under
the bodies (:mod:`sim.room`). A body that is absent (outside its object's ``present``
interval) is parked 100 m under the floor, out of every view. Ground truth for each
scenario object (azimuth and distance in the world and in the head frame, whether its
source point is in the camera's view) is :meth:`World.ground_truth`; the part of it the
closed loop reads every frame, :meth:`World.bearings`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from robot import camera as camera_module
from robot.bullet import direct_client, pybullet, silenced_c_output
from robot.camera import CameraImage, CameraIntrinsics
from robot.head import Head, HeadFrames, yaw_joint_limits
from sim import scene
from sim.errors import InputError
from sim.room import RoomBackdrop
from sim.scenario import Scenario

GRAVITY_M_S2 = 9.81
#: Where absent bodies wait, world z, m.
PARKING_DEPTH_M = -100.0
#: Half the side of the square floor, m.
FLOOR_HALF_SIZE_M = 15.0
#: Ember colour of fires.
EMBER_RGB = (0.22, 0.10, 0.05)
#: Height of the room's walls, m.
WALL_HEIGHT_M = 2.8
CEILING_RGB = (0.93, 0.93, 0.92)
#: How many flame tongues of a fire change colour as it flickers (the largest ones).
FLICKERING_TONGUES = 3


@dataclass(frozen=True)
class GroundTruth:
    """Where every scenario object is at one frame, seen from the robot head.

    Arrays have one entry per scenario object, in scenario order; entries of absent
    objects are NaN (and ``False`` for ``in_view``). The reference point of an object is
    its *source point*: a person's head centre, the middle of a fire or a prop.

    Attributes
    ----------
    frame_index : int
    time_s : float
    object_ids : np.ndarray
        Scenario object ids, shape ``(n,)``, int.
    present : np.ndarray
        Shape ``(n,)``, bool.
    position_world : np.ndarray
        Source points, world frame, m, shape ``(n, 3)``.
    azimuth_world : np.ndarray
        Direction from the head centre in the world frame, rad, counter-clockwise from +x,
        shape ``(n,)``.
    distance : np.ndarray
        Distance from the head centre, m, shape ``(n,)``.
    azimuth_head, elevation_head : np.ndarray
        Direction in the head frame, rad, shape ``(n,)``: azimuth counter-clockwise from
        the head's +x (+left), elevation up from the head's xy plane.
    in_view : np.ndarray
        Whether the source point is inside the camera's field of view and clipping
        planes, shape ``(n,)``, bool.
    """

    frame_index: int
    time_s: float
    object_ids: np.ndarray
    present: np.ndarray
    position_world: np.ndarray
    azimuth_world: np.ndarray
    distance: np.ndarray
    azimuth_head: np.ndarray
    elevation_head: np.ndarray
    in_view: np.ndarray


class Bearings(NamedTuple):
    """The part of :class:`GroundTruth` the closed loop reads every frame
    (:meth:`World.bearings`): the same arrays, bit for bit, without the rest.

    Attributes
    ----------
    present : np.ndarray
        Shape ``(n,)``, bool.
    position_world : np.ndarray
        Source points, world frame, m, shape ``(n, 3)``; NaN for absent objects.
    azimuth_world : np.ndarray
        Direction from the head centre in the world frame, rad, counter-clockwise from +x,
        shape ``(n,)``; NaN for absent objects.
    """

    present: np.ndarray
    position_world: np.ndarray
    azimuth_world: np.ndarray


class _SceneBody:
    """One scenario object's PyBullet bodies (one per part) and how to place them."""

    def __init__(self, spec: scene.BodySpec, uids: list[int], offsets: np.ndarray,
                 flames: list[tuple[int, np.ndarray]], bounds: tuple[float, float],
                 colours: list[list[float]]):
        self.spec = spec
        self.uids = uids
        self.offsets = offsets  # (n_parts, 3) part centres in the body frame, m
        # the flickering parts, and the colour each flickers about (plain floats: three
        # tongues of three channels are cheaper in Python than in numpy)
        self.flame_uids = [uid for uid, _ in flames]
        self.flame_rgb = [tuple(float(v) for v in rgb) for _, rgb in flames]
        self.flicker_step: int | None = None  # the flicker's step of the colours shown
        # a sphere holding every part whatever the heading: centre height and radius, m
        self.bounds = bounds
        self.placed: tuple | None = None
        self.rgba = {uid: rgba for uid, rgba in zip(uids, colours)}  # each part's colour now
        self.drawn = True  # whether the renderer draws it (see World._cull)

    def sphere(self) -> tuple[tuple[float, float, float], float]:
        """The bounding sphere (world centre, radius) where the body is placed now."""
        x, y, _ = self.placed
        return (x, y, self.bounds[0]), self.bounds[1]



def check_physical(scenario: Scenario, spec: scene.WorldSpec | None) -> None:
    """Refuse, naming the scenario's field, what the label level takes and the robot
    cannot do: a head faster than the neck's velocity limit, default bodies that would
    stand in each other or in the robot (:func:`sim.scene.check_default_bodies`), and
    (``spec``: the camera the world would build) a field of view other than the
    camera's."""
    limit = yaw_joint_limits().velocity
    if scenario.max_speed is not None and scenario.max_speed > limit:
        raise InputError(scenario.source, "head.max_speed_deg_s",
                         f"{math.degrees(scenario.max_speed):g}°/s is faster than the "
                         f"robot's neck turns (at most {math.degrees(limit):.0f}°/s, the URDF's "
                         "velocity limit); the label level takes any speed, the "
                         "co-simulation's head at most that")
    scene.check_default_bodies(scenario)
    if spec is not None and not math.isclose(scenario.field_of_view, spec.camera_horizontal_fov):
        fov, camera = math.degrees(scenario.field_of_view), math.degrees(spec.camera_horizontal_fov)
        why = (f"is wider than the head camera can be drawn with (at most "
               f"{scene.MAX_CAMERA_FOV_DEG:g}°)" if fov > scene.MAX_CAMERA_FOV_DEG
               else f"differs from the head camera's ({camera:g}°)")
        raise InputError(scenario.source, "field_of_view_deg",
                         f"{fov:g}° {why}: the label level and the camera would see different "
                         "fields; the label level takes it, the co-simulation does not")


class World:
    """A scenario's physical world in an off-screen PyBullet client.

    Parameters
    ----------
    scenario : Scenario
        Any scenario; label-level ones get default bodies (:func:`sim.scene.resolve_scene`).
    rng : np.random.Generator
        Draws the fire flicker, at each change of a flame's colours; the same seed gives
        the same images.
    egl : bool
        Render with the EGL plugin instead of the tiny renderer (loaded first, before any
        body).
    camera : CameraIntrinsics, optional
        Head camera intrinsics; default from the scenario's ``world.camera``.

    Attributes
    ----------
    client : BulletClient
    head : robot.head.Head
    frame_index : int
        The current frame ``n``; the world is built at frame 0.
    frame_s, physics_dt : float
        Frame length and physics step, s.
    physics_substeps : int
    object_ids : np.ndarray
        Scenario object ids in scenario order, shape ``(n,)``.
    body_uids : dict[int, tuple[int, ...]]
        PyBullet body ids of each object's parts, by object id.
    backdrop : sim.room.RoomBackdrop or None
        What draws the floor, the walls and the ceiling under the tiny renderer's bodies;
        ``None`` with the EGL plugin, which draws them as bodies.
    images_drawn : int
        How many of the :meth:`render` calls so far drew an image (the others gave the
        last one again).

    Raises
    ------
    InputError
        When the scenario's head speed exceeds what the head can do, or its field of view
        is wider than the camera can be drawn with.
    RendererError
        When ``egl`` is asked for and the plugin cannot be loaded.
    """

    def __init__(self, scenario: Scenario, rng: np.random.Generator, *, egl: bool = False,
                 camera: CameraIntrinsics | None = None):
        self.scenario = scenario
        self.spec, specs = scene.resolve_scene(scenario)
        check_physical(scenario, self.spec if camera is None else None)
        self.frame_s = scenario.frame_s
        self.physics_substeps = self.spec.physics_substeps
        self.physics_dt = self.frame_s / self.physics_substeps
        self.egl = egl
        self._rng = rng
        self.frame_index = 0
        self._last_image: CameraImage | None = None
        self._last_render: tuple | None = None  # (what it depended on, the image)
        self._frames: tuple | None = None  # (frame index and head resets, HeadFrames)
        self.images_drawn = 0
        # the bounding spheres of the bodies changed since; None: too many to keep
        self._changed: list[tuple[np.ndarray, float]] | None = []
        # each object's frames [start, end) in the world (see present)
        self._spans = [(int(o.present[0]), int(o.present[1])) for o in scenario.objects]

        self.client = direct_client(egl=egl)
        self.client.setGravity(0.0, 0.0, -GRAVITY_M_S2)
        self.client.setTimeStep(self.physics_dt)
        with silenced_c_output():  # PyBullet's warnings about shapes go to C-level stdout
            self._build_room()
        intrinsics = camera or CameraIntrinsics(
            width=self.spec.camera_width, height=self.spec.camera_height,
            horizontal_fov=self.spec.camera_horizontal_fov)
        x0, y0 = self.spec.robot_position
        try:
            self.head = Head(self.client, (x0, y0, 0.0), max_yaw_speed=scenario.max_speed,
                             max_pitch_speed=scenario.max_speed, camera=intrinsics)
            self.head.reset(scenario.rest_azimuth, 0.0)
        except ValueError as error:
            self.close()
            raise InputError(scenario.source, "head", str(error)) from None

        # the head's links its camera cannot see, and their colours (see _cull)
        self._head_rgba = {shape[1]: list(shape[7])
                           for shape in self.client.getVisualShapeData(self.head.body_id)
                           if shape[1] in self.head.links_behind_camera}
        self._head_drawn = True
        with silenced_c_output():
            self._bodies = [self._build_body(spec) for spec in specs]
        self.object_ids = np.array([o.id for o in scenario.objects], dtype=np.int64)
        self.body_uids = {int(o.id): tuple(b.uids) for o, b in zip(scenario.objects, self._bodies)}
        self._uid_to_object = np.zeros(self.client.getNumBodies() + 1, dtype=np.int64)
        for object_id, uids in self.body_uids.items():
            self._uid_to_object[np.asarray(uids) + 1] = object_id
        self._place_bodies()

    # -- time -------------------------------------------------------------------------

    @property
    def time_s(self) -> float:
        """Time of the current frame, s (``frame_index * frame_s``)."""
        return self.frame_index * self.frame_s

    def step_frame(self) -> None:
        """Advance one frame: ``physics_substeps`` physics steps, then the scene bodies
        move, appear or disappear, and fires flicker, as the scenario says at the new
        frame."""
        for _ in range(self.physics_substeps):
            self.client.stepSimulation()
        self.frame_index += 1
        self._place_bodies()

    def advance_to(self, frame_index: int) -> None:
        """Step frames until ``frame_index`` (no-op when already there).

        Raises
        ------
        ValueError
            When ``frame_index`` is in the past.
        """
        if frame_index < self.frame_index:
            raise ValueError(f"frame_index {frame_index} is before the current frame "
                             f"{self.frame_index}; build a new World to go back")
        while self.frame_index < frame_index:
            self.step_frame()

    # -- scene ------------------------------------------------------------------------

    @property
    def bodies(self) -> tuple[scene.BodySpec, ...]:
        """The body of every scenario object, in scenario order."""
        return tuple(b.spec for b in self._bodies)

    def present(self) -> np.ndarray:
        """Whether each scenario object exists at the current frame, shape ``(n,)``."""
        # one array from the spans (a handful of objects): fewer numpy calls than comparing
        # arrays of the starts and ends
        frame = self.frame_index
        return np.array([start <= frame < end for start, end in self._spans], dtype=bool)

    def labels(self) -> dict[int, dict[str, str]]:
        """The true label of every object in every modality at the current frame
        (``"none"`` when it has none), keyed by object id then modality name. Past the
        scenario's last frame, the labels of the last frame."""
        n = min(self.frame_index, self.scenario.n_frames - 1)
        return {int(o.id): {m.name: m.labels[int(track[n])]
                            for m, track in zip(self.scenario.modalities, o.labels)}
                for o in self.scenario.objects}

    def source_positions_world(self) -> np.ndarray:
        """Source point of every object at the current frame, world frame, m, shape
        ``(n, 3)``; NaN for absent objects."""
        nowhere = (math.nan,) * 3
        # where _place_bodies put each body for this frame
        return np.array([nowhere if body.placed is None
                         else (body.placed[0], body.placed[1], body.spec.source_height)
                         for body in self._bodies], dtype=float).reshape(-1, 3)

    def head_frames(self) -> HeadFrames:
        """The head's link frames at the current frame (:meth:`robot.head.Head.link_frames`),
        computed once per frame and again after each ``head.reset``. After stepping
        :attr:`client` from outside, use ``head.link_frames()``."""
        key = (self.frame_index, self.head.resets)
        if self._frames is None or self._frames[0] != key:
            self._frames = (key, self.head.link_frames())
        return self._frames[1]

    def bearings(self) -> Bearings:
        """Presence, source point and world azimuth of every object at the current frame:
        those fields of :meth:`ground_truth`, bit for bit, at a fraction of its cost (the
        closed loop reads nothing else of it, every frame; the head-frame angles, the
        distance and the view test are most of the work)."""
        sources = self.source_positions_world()
        offset = sources - self.head_frames().head_position
        return Bearings(self.present(), sources, np.arctan2(offset[:, 1], offset[:, 0]))

    def ground_truth(self) -> GroundTruth:
        """Azimuth, distance and visibility of every object at the current frame."""
        present, sources, azimuth_world = self.bearings()  # the loop's part, the same bits
        frames = self.head_frames()
        offset = sources - frames.head_position
        local = offset @ frames.head_rotation  # rows: Rᵀ (p − p_head), the head frame
        in_view = camera_module.in_view(frames.camera_position, frames.camera_rotation,
                                        self.head.camera, sources)  # absent: NaN, not in view
        return GroundTruth(
            frame_index=self.frame_index, time_s=self.time_s, object_ids=self.object_ids.copy(),
            present=present, position_world=sources, azimuth_world=azimuth_world,
            distance=np.sqrt(np.add.reduce(offset * offset, axis=1)),  # as np.linalg.norm
            azimuth_head=np.arctan2(local[:, 1], local[:, 0]),
            elevation_head=np.arctan2(local[:, 2], np.hypot(local[:, 0], local[:, 1])),
            in_view=in_view)

    # -- camera -----------------------------------------------------------------------

    def render(self, intrinsics: CameraIntrinsics | None = None, *,
               segmentation: bool = True) -> CameraImage:
        """Render the head camera now.

        The last image is kept, and given again (copied) when nothing it showed can have
        changed: the camera has the same pose, intrinsics and options, and every scene
        body the world moved, showed, hid or flickered since is out of the view frustum
        (by its bounding sphere). The tiny renderer draws each body alone (no shadows, no
        reflections), so the image is the one it would draw. For the same reason, the
        tiny renderer is given only the bodies whose bounding sphere can be in view
        (:meth:`_cull`). Bodies added to :attr:`client` from outside are seen; after
        changing bodies from outside, call :meth:`forget_last_image`. The world owns its
        scene bodies' colours.

        Parameters
        ----------
        intrinsics : CameraIntrinsics, optional
            Render with these instead of the head camera's (e.g. a larger image for a
            person to look at).
        segmentation : bool
            Also return the segmentation mask (PyBullet body ids, -1 for the room and
            for nothing; see :meth:`object_id_image`).
        """
        frames = self.head_frames()
        position, rotation = frames.camera_position, frames.camera_rotation
        intrinsics = intrinsics or self.head.camera
        key = (position.tobytes(), rotation.tobytes(), intrinsics, segmentation,
               self.client.getNumBodies())
        changed, self._changed = self._changed, []
        keep = self._last_render is not None and self._last_render[0] == key and changed is not None
        if keep and changed:  # by the bounding spheres of the bodies changed since
            centres, radii = zip(*changed)
            keep = not camera_module.in_view(position, rotation, intrinsics, centres, radii).any()
        if keep:
            image = self._last_render[1]
        else:
            if not self.egl:
                self._cull(position, rotation, intrinsics)
            image = camera_module.render(self.client, position, rotation, intrinsics,
                                         segmentation=segmentation, egl=self.egl)
            if self.backdrop is not None:
                self.backdrop.draw_under(image, position, rotation, intrinsics)
            self._last_render = (key, image)
            self.images_drawn += 1
        return CameraImage(rgb=image.rgb.copy(), depth=image.depth.copy(),
                           segmentation=None if image.segmentation is None
                           else image.segmentation.copy(),
                           frame_index=self.frame_index)

    def render_alone(self, object_id: int, intrinsics: CameraIntrinsics | None = None, *,
                     segmentation: bool = True) -> CameraImage:
        """Render the head camera with every scene body but ``object_id``'s parked, then
        put them back (to measure how much of an object the others hide).

        Raises
        ------
        KeyError
            When no scenario object has that id.
        """
        index = {int(o): k for k, o in enumerate(self.object_ids)}[int(object_id)]
        others = [(body, body.placed) for k, body in enumerate(self._bodies)
                  if k != index and body.placed is not None]
        for body, _ in others:
            self._note_change(body)
            self._move(body, None)
        try:
            return self.render(intrinsics, segmentation=segmentation)
        finally:
            for body, placement in others:
                self._move(body, placement)
                self._note_change(body)

    def _cull(self, position: np.ndarray, rotation: np.ndarray,
              intrinsics: CameraIntrinsics) -> None:
        """Have the tiny renderer draw only the scene bodies that can be in view (by their
        bounding spheres): it transforms and clips every triangle of every body, in view
        or not, parked or not. A body out of view is drawn transparent (alpha 0), which
        the tiny renderer skips; its image is the same. So are the head's own links behind
        the camera (``Head.links_behind_camera``), at any pose."""
        if self._head_drawn:
            self._set_head_drawn(False)
        placed = [k for k, body in enumerate(self._bodies) if body.placed is not None]
        seen = np.zeros(len(self._bodies), dtype=bool)
        if placed:
            centres, radii = zip(*(self._bodies[k].sphere() for k in placed))
            seen[placed] = camera_module.in_view(position, rotation, intrinsics, centres, radii)
        for body, drawn in zip(self._bodies, seen.tolist()):
            if drawn != body.drawn:
                self._set_drawn(body, drawn)

    def _set_drawn(self, body: _SceneBody, drawn: bool) -> None:
        for uid in body.uids:
            rgba = body.rgba[uid] if drawn else [*body.rgba[uid][:3], 0.0]
            self.client.changeVisualShape(uid, -1, rgbaColor=rgba)
        body.drawn = drawn

    def _set_head_drawn(self, drawn: bool) -> None:
        for link, rgba in self._head_rgba.items():
            self.client.changeVisualShape(self.head.body_id, link,
                                          rgbaColor=rgba if drawn else [*rgba[:3], 0.0])
        self._head_drawn = drawn

    def _draw_every_body(self) -> None:
        """Have the renderer draw every scene body, and the head's links behind the camera,
        until the next :meth:`render` draws (for tests that check that what it leaves out
        changes nothing)."""
        for body in self._bodies:
            self._set_drawn(body, True)
        self._set_head_drawn(True)

    def forget_last_image(self) -> None:
        """Make the next :meth:`render` draw, whatever changed or did not."""
        self._last_render = None

    def camera_image(self) -> CameraImage:
        """The head camera's image for the current frame, rendered every
        ``world.camera.every_n_frames`` frames; in between, the last one rendered (its
        ``frame_index`` says when)."""
        due = self.frame_index % self.spec.camera_every == 0
        if self._last_image is None or (due and self._last_image.frame_index != self.frame_index):
            self._last_image = self.render()
        return self._last_image

    def object_id_image(self, segmentation: np.ndarray) -> np.ndarray:
        """Scenario object id seen at each pixel, 0 for none (floor, walls, robot, sky).

        Parameters
        ----------
        segmentation : np.ndarray
            A :class:`CameraImage` segmentation mask, shape ``(H, W)``, int.

        Returns
        -------
        np.ndarray
            Shape ``(H, W)``, int64.
        """
        return self._uid_to_object[np.asarray(segmentation) + 1]

    # -- lifetime ---------------------------------------------------------------------

    def close(self) -> None:
        """Disconnect the PyBullet client (silently). The world cannot be used after."""
        if getattr(self, "client", None) is not None:
            with silenced_c_output():
                try:
                    self.client.disconnect()
                except pybullet.error:
                    pass
            self.client._client = -1  # so that BulletClient.__del__ does not disconnect again
            self.client = None

    def __enter__(self) -> "World":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # -- building ---------------------------------------------------------------------

    def _build_room(self) -> None:
        """The floor (a plane to collide with, and to see), the walls and the ceiling.

        With the tiny renderer they are not bodies: a :class:`sim.room.RoomBackdrop` draws
        them under the rasterized bodies, in the colours the tiny renderer gives them
        (measured here), for about half the cost of a render. The EGL plugin draws them as
        thin boxes (it cannot draw meshes given by vertices).
        """
        c = self.client
        x0, y0 = self.spec.robot_position
        size_x, size_y = self.spec.room_size
        walls = size_x > 0
        hx, hy = (size_x / 2, size_y / 2) if walls else (FLOOR_HALF_SIZE_M,) * 2
        if self.egl:
            self.backdrop = None
            self._build_room_boxes(hx, hy, walls)
        else:
            self.backdrop = RoomBackdrop.measured(
                c, (x0 - hx, y0 - hy, 0.0), (x0 + hx, y0 + hy, WALL_HEIGHT_M), walls=walls,
                floor_rgb=self.spec.floor_rgb, wall_rgb=self.spec.wall_rgb,
                ceiling_rgb=CEILING_RGB)
        # after the surfaces: made first, it crashed the EGL plugin on these machines
        plane = c.createMultiBody(0.0, c.createCollisionShape(pybullet.GEOM_PLANE), -1,
                                  [x0, y0, 0.0], useMaximalCoordinates=True)
        if not self.egl:
            # the tiny renderer draws a body without a visual shape as its collision shape
            c.changeVisualShape(plane, -1, rgbaColor=[1.0, 1.0, 1.0, 0.0])

    def _build_room_boxes(self, hx: float, hy: float, walls: bool) -> None:
        """The floor, and the walls and the ceiling, as boxes 1 cm thick outside the room."""
        c = self.client
        x0, y0 = self.spec.robot_position
        h, t = WALL_HEIGHT_M, 0.01

        def box(low, high, rgb) -> None:
            low, high = np.asarray(low, dtype=float), np.asarray(high, dtype=float)
            visual = c.createVisualShape(pybullet.GEOM_BOX, halfExtents=((high - low) / 2).tolist(),
                                         visualFramePosition=((low + high) / 2).tolist(),
                                         rgbaColor=[*rgb, 1.0])
            c.createMultiBody(0.0, -1, visual, [x0, y0, 0.0], useMaximalCoordinates=True)

        box((-hx, -hy, -t), (hx, hy, 0.0), self.spec.floor_rgb)
        if not walls:
            return
        box((hx, -hy, 0.0), (hx + t, hy, h), self.spec.wall_rgb)
        box((-hx - t, -hy, 0.0), (-hx, hy, h), self.spec.wall_rgb)
        box((-hx, hy, 0.0), (hx, hy + t, h), self.spec.wall_rgb)
        box((-hx, -hy - t, 0.0), (hx, -hy, h), self.spec.wall_rgb)
        box((-hx, -hy, h), (hx, hy, h + t), CEILING_RGB)

    def _build_body(self, spec: scene.BodySpec) -> _SceneBody:
        c = self.client
        builder = {"person": _person_parts, "fire": _fire_parts, "prop": _prop_parts}[spec.kind]
        parts = builder(spec, meshes=not self.egl)
        uids, offsets, flames, extents, colours = [], [], [], [], []
        for k, part in enumerate(parts):
            if part.shape == pybullet.GEOM_MESH:
                vertices, indices, normals = part.size
                size = {"vertices": vertices, "indices": indices, "normals": normals}
            elif part.shape == pybullet.GEOM_BOX:
                size = {"halfExtents": part.size}
            elif part.shape in (pybullet.GEOM_CYLINDER, pybullet.GEOM_CAPSULE):
                size = {"radius": part.size[0], "length": part.size[1]}
            else:
                size = {"radius": part.size[0]}
            colours.append([*part.rgb, 1.0])
            visual = c.createVisualShape(part.shape, rgbaColor=colours[-1], **size)
            # the first part carries the body's collision cylinder (for ray tests)
            collision = -1 if k else c.createCollisionShape(
                pybullet.GEOM_CYLINDER, radius=spec.radius, height=spec.height,
                collisionFramePosition=[0.0, 0.0, spec.height / 2 - part.z])
            uid = c.createMultiBody(0.0, collision, visual, [0.0, 0.0, PARKING_DEPTH_M],
                                    useMaximalCoordinates=True)
            uids.append(uid)
            offsets.append((*part.offset, part.z))
            extents.append(_part_extent(part))
            if part.flame and len(flames) < FLICKERING_TONGUES:
                flames.append((uid, np.array(part.rgb)))
        # every part within the cylinder |offset| + its horizontal reach, z from low to high
        reach = max(math.hypot(*part.offset) + e[0] for part, e in zip(parts, extents))
        low = min(part.z + e[1] for part, e in zip(parts, extents))
        high = max(part.z + e[2] for part, e in zip(parts, extents))
        bounds = ((low + high) / 2, math.hypot(reach, (high - low) / 2))
        return _SceneBody(spec, uids, np.array(offsets, dtype=float), flames, bounds, colours)

    def _place_bodies(self) -> None:
        robot = self.spec.robot_position
        t = self.time_s
        before = (self.frame_index - 1) * self.frame_s  # the last frame's time_s
        # present(), in plain Python: the bodies are a handful, and a frame's placing reads
        # them one by one
        frame = self.frame_index
        for body, (start, end) in zip(self._bodies, self._spans):
            here = start <= frame < end
            if not here:
                placement = None
            elif body.placed is not None and (body.spec.motion is None
                                              or before >= body.spec.arrival_times()[-1]):
                placement = body.placed  # standing still, or standing since its walk ended
            else:
                x, y = body.spec.positions_at(t)
                heading = body.spec.heading_at(t)
                if heading is None:  # standing: face the robot
                    heading = math.atan2(robot[1] - y, robot[0] - x)
                placement = (float(x), float(y), heading)
            if placement != body.placed:
                if body.placed is not None:
                    self._note_change(body)
                self._move(body, placement)
                if placement is not None:
                    self._note_change(body)
            if not here:
                body.flicker_step = None  # a flame that comes back is drawn anew
            elif body.flame_uids and (rate := body.spec.appearance.flicker_hz) > 0.0:
                # the colours change flicker_hz times a second and are held in between (the
                # first change at the frame the fire appears); the 1e-9 keeps a product
                # such as 29 × 0.02 s × 50 Hz = 28.999… in its step
                step = math.floor(frame * self.frame_s * rate + 1e-9)
                if step != body.flicker_step:
                    body.flicker_step = step
                    self._flicker(body)

    def _flicker(self, body: _SceneBody) -> None:
        """Draw new colours for a fire's flickering tongues: brightness in [0.75, 1], a
        little more or less yellow."""
        self._note_change(body)
        draws = self._rng.random((len(body.flame_uids), 2)).tolist()
        for uid, (r, g, b), (bright, yellow) in zip(body.flame_uids, body.flame_rgb, draws):
            scale = 0.75 + 0.25 * bright
            colour = (r * scale, g * scale + (0.24 * yellow - 0.12), b * scale)
            body.rgba[uid] = [min(max(v, 0.0), 1.0) for v in colour] + [1.0]  # clipped
            if body.drawn:  # else shown in this colour when it comes into view
                self.client.changeVisualShape(uid, -1, rgbaColor=body.rgba[uid])

    def _note_change(self, body: _SceneBody) -> None:
        """Keep where a body changed, for :meth:`render`; past 64 changes (a world stepped
        without rendering), only that something did."""
        if self._changed is not None:
            self._changed.append(body.sphere())
            if len(self._changed) > 64:
                self._changed = None

    def _move(self, body: _SceneBody, placement: tuple | None) -> None:
        """Put every part of ``body`` at ``(x, y, heading)``, or park it when ``None``."""
        if placement is None:
            positions = np.zeros_like(body.offsets)
            positions[:, 2] = PARKING_DEPTH_M
            heading = 0.0
        else:
            x, y, heading = placement
            cos, sin = math.cos(heading), math.sin(heading)
            # p = (x, y, 0) + R_z(heading) · offset
            positions = np.column_stack([
                x + cos * body.offsets[:, 0] - sin * body.offsets[:, 1],
                y + sin * body.offsets[:, 0] + cos * body.offsets[:, 1],
                body.offsets[:, 2]])
        orientation = [0.0, 0.0, math.sin(heading / 2), math.cos(heading / 2)]
        for uid, position in zip(body.uids, positions.tolist()):
            self.client.resetBasePositionAndOrientation(uid, position, orientation)
        body.placed = placement


@dataclass(frozen=True)
class _Part:
    """One visual part of a scene body.

    ``size`` is the half extents of a box, ``(radius, length)`` of a cylinder, ``(radius,)``
    of a sphere, ``(vertices, indices, normals)`` of a mesh; ``z`` the height of its
    origin (the centre of a box, cylinder or sphere; the bottom of a mesh) above the
    floor, m; ``offset`` its (x, y) in the body frame, m (bodies face their local +x);
    ``flame`` whether it flickers.
    """

    shape: int
    size: tuple
    z: float
    rgb: tuple
    offset: tuple = (0.0, 0.0)
    flame: bool = False


def _person_parts(spec: scene.BodySpec, meshes: bool = True) -> list[_Part]:
    h, width = spec.height, spec.radius / 0.25
    head_r = scene.person_head_radius(h)
    leg_top = 0.47 * h
    torso_top = h - 2 * head_r - 0.017 * h
    shoulder = 0.19 * width
    look = spec.appearance
    legs = _Part(pybullet.GEOM_BOX, (0.09 * width, 0.15 * width, leg_top / 2), leg_top / 2,
                 look.trousers_rgb)
    torso = _Part(pybullet.GEOM_BOX, (0.11 * width, shoulder, (torso_top - leg_top) / 2),
                  (torso_top + leg_top) / 2, look.rgb)
    arm_length = 0.34 * h
    arms = [_Part(pybullet.GEOM_BOX, (0.045 * width, 0.045 * width, arm_length / 2),
                  torso_top - arm_length / 2, look.rgb, (0.0, side * (shoulder + 0.05 * width)))
            for side in (1, -1)]
    head = _Part(pybullet.GEOM_SPHERE, (head_r,), h - head_r, look.skin_rgb)
    return [legs, torso, *arms, head]


#: Flame tongues of a fire: (x, y) offset and radius as fractions of the footprint
#: radius, height as a fraction of the fire's height, and how yellow (0: the fire's colour,
#: 1: yellow). The tongues at +x face the robot.
_TONGUES = ((0.0, 0.0, 0.55, 1.0, 0.35), (0.0, 0.57, 0.40, 0.70, 0.0),
            (0.0, -0.57, 0.40, 0.75, 0.0), (-0.40, 0.0, 0.40, 0.80, 0.1),
            (0.33, 0.27, 0.35, 0.55, 0.7), (0.33, -0.27, 0.33, 0.50, 0.7),
            (0.57, 0.0, 0.25, 0.35, 1.0))
_FLAME_YELLOW = np.array([1.0, 0.85, 0.25])


def _part_extent(part: _Part) -> tuple[float, float, float]:
    """How far a part reaches from its origin: horizontally (any heading), and down and up
    (z below and above the origin), m."""
    if part.shape == pybullet.GEOM_BOX:
        hx, hy, hz = part.size
        return math.hypot(hx, hy), -hz, hz
    if part.shape == pybullet.GEOM_MESH:
        vertices = np.asarray(part.size[0], dtype=float)
        return (float(np.hypot(vertices[:, 0], vertices[:, 1]).max()),
                float(vertices[:, 2].min()), float(vertices[:, 2].max()))
    if part.shape in (pybullet.GEOM_CYLINDER, pybullet.GEOM_CAPSULE):
        radius, length = part.size
        cap = radius if part.shape == pybullet.GEOM_CAPSULE else 0.0
        return radius, -length / 2 - cap, length / 2 + cap
    radius = part.size[0]  # a sphere
    return radius, -radius, radius


def _tongue_mesh(radius: float, height: float, segments: int = 10, rings: int = 7):
    """A teardrop of revolution: widest at 30 % of its height, pointed at the top.

    Returns ``(vertices, indices, normals)`` for ``createVisualShape(GEOM_MESH, ...)``;
    vertices in m, the bottom at z = 0.
    """
    vertices, normals = [], []
    for i in range(rings):
        u = i / (rings - 1)
        if u < 0.3:
            profile = max(math.sin(0.5 * math.pi * u / 0.3), 0.15)
        else:
            profile = (1.0 - (u - 0.3) / 0.7) ** 1.3
        for k in range(segments):
            angle = 2.0 * math.pi * k / segments
            vertices.append([radius * profile * math.cos(angle),
                             radius * profile * math.sin(angle), u * height])
            # normals point up, towards the overhead light: the flame is evenly bright,
            # as if it gave light rather than took it
            normals.append([0.0, 0.0, 1.0])
    vertices.append([0.0, 0.0, 0.0])
    normals.append([0.0, 0.0, -1.0])
    indices = []
    for i in range(rings - 1):
        for k in range(segments):
            a, b = i * segments + k, i * segments + (k + 1) % segments
            indices += [a, b, b + segments, a, b + segments, a + segments]
    bottom = len(vertices) - 1
    for k in range(segments):
        indices += [(k + 1) % segments, k, bottom]
    return vertices, indices, normals


def _fire_parts(spec: scene.BodySpec, meshes: bool = True) -> list[_Part]:
    """Embers and flame tongues; ``meshes=False`` (for the EGL plugin, which cannot draw
    meshes given by vertices) makes the tongues capsules."""
    h, r, rgb = spec.height, spec.radius, np.array(spec.appearance.rgb)
    ember_height = 0.06 * h
    embers = _Part(pybullet.GEOM_BOX, (0.9 * r, 0.9 * r, ember_height / 2), ember_height / 2,
                   EMBER_RGB)
    def tongue(f, hf):
        if meshes:
            return pybullet.GEOM_MESH, _tongue_mesh(f * r, hf * h), 0.5 * ember_height
        radius, length = f * r * 0.7, max(hf * h - 1.4 * f * r, 0.01)
        return pybullet.GEOM_CAPSULE, (radius, length), 0.5 * ember_height + hf * h / 2

    flames = [_Part(*tongue(f, hf),
                    tuple(np.clip((1.0 - mix) * rgb + mix * _FLAME_YELLOW, 0.0, 1.0)),
                    offset=(dx * r, dy * r), flame=True)
              for dx, dy, f, hf, mix in _TONGUES]
    return [embers, *flames]


def _prop_parts(spec: scene.BodySpec, meshes: bool = True) -> list[_Part]:
    h, r = spec.height, spec.radius
    return [_Part(pybullet.GEOM_BOX, (0.7 * r, 0.7 * r, h / 2), h / 2, spec.appearance.rgb)]
