"""``dwmod render``: the head camera's view beside a top-down map of a scenario's scene.

The picture is for a person to look at: it shows where the scenario puts each body (with
its labels at that time), where the head is and where it looks, its field of view, and
what the head camera sees from there. It is drawn off-screen (matplotlib's Agg canvas,
PyBullet's tiny renderer) into memory and then written atomically.
"""

from __future__ import annotations

import argparse
import io
import math
from pathlib import Path

import numpy as np

from sim.errors import InputError
from sim.outputs import atomic_write_bytes, check_writable

#: Size of the camera picture by default, pixels (the head camera's field of view with
#: more pixels than the robot's own 160 × 120, for a person to look at).
DEFAULT_SIZE = "640x480"


def register(subparsers) -> None:
    """Add the ``render`` sub-command to ``dwmod``."""
    parser = subparsers.add_parser(
        "render", help="draw the head camera's view beside a top-down map of the scene",
        description="Draw, at one moment of a scenario, the head camera's view beside a "
        "top-down map of the scene (bodies with their labels, the head, its direction and "
        "field of view) and write it as a PNG.")
    parser.add_argument("scenario", type=Path, help="scenario file (YAML)")
    parser.add_argument("--time", type=float, default=None, metavar="SECONDS",
                        help="moment to draw, s from the start (default: the first moment "
                        "the ideal schedule faces an object, else 0)")
    parser.add_argument("--yaw", type=float, default=None, metavar="DEG",
                        help="head direction, world degrees counter-clockwise from +x "
                        "(+90 is left); default: towards the object the ideal schedule "
                        "faces at that time, or the rest direction")
    parser.add_argument("--pitch", type=float, default=0.0, metavar="DEG",
                        help="head tilt, degrees, positive looks down (default 0)")
    parser.add_argument("--out", type=Path, default=Path("render.png"), metavar="FILE.png",
                        help="PNG file to write (default render.png)")
    parser.add_argument("--size", default=DEFAULT_SIZE, metavar="WxH",
                        help=f"camera picture size in pixels (default {DEFAULT_SIZE})")
    parser.add_argument("--seed", type=int, default=0,
                        help="seed of the fire flicker (default 0)")
    parser.add_argument("--egl", action="store_true",
                        help="render with PyBullet's EGL plugin instead of the tiny renderer")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Check the arguments, draw, write ``--out``; print where it went."""
    from sim.scenario import load_scenario

    out = _check_out(args.out)
    if args.seed < 0:
        raise InputError("command line", "--seed", f"must be >= 0, got {args.seed}")
    width, height = _parse_size(args.size)
    scenario = load_scenario(args.scenario)
    frame_index = (first_target_frame(scenario) if args.time is None
                   else frame_at(scenario, args.time))
    yaw_deg = args.yaw if args.yaw is not None else math.degrees(default_yaw(scenario, frame_index))
    png = render_png(scenario, frame_index=frame_index, yaw=math.radians(yaw_deg),
                     pitch=math.radians(args.pitch), size=(width, height),
                     rng=np.random.default_rng(np.random.SeedSequence(args.seed)), egl=args.egl)
    atomic_write_bytes(out, png)
    print(f"wrote {out} (t = {frame_index * scenario.frame_s:.2f} s, frame {frame_index}, "
          f"head yaw {yaw_deg:.1f}°)")
    return 0


def frame_at(scenario, time_s: float) -> int:
    """The frame ``n`` showing ``time_s``: ``floor(time_s / frame_s)``.

    Raises
    ------
    InputError
        When ``time_s`` is not within the scenario, naming ``--time``.
    """
    duration = scenario.n_frames * scenario.frame_s
    if not math.isfinite(time_s) or not 0.0 <= time_s < duration:
        raise InputError("command line", "--time", f"must be in [0, {duration:g}) s for this "
                         f"scenario ({scenario.n_frames} frames of {scenario.frame_s:g} s), "
                         f"got {time_s:g}")
    return min(int(math.floor(time_s / scenario.frame_s + 1e-9)), scenario.n_frames - 1)


def first_target_frame(scenario) -> int:
    """The first frame on which the ideal schedule faces an object (0 if it never does):
    at frame 0 a scenario's head often faces an empty wall."""
    targets = np.flatnonzero(np.asarray(scenario.ideal_focus) >= 0)
    return int(targets[0]) if targets.size else 0


def default_yaw(scenario, frame_index: int) -> float:
    """World azimuth of the ideal schedule's target at ``frame_index`` (rad), or the rest
    direction when the schedule rests."""
    target = int(scenario.ideal_focus[frame_index])
    return scenario.rest_azimuth if target < 0 else scenario.objects[target].azimuth


def render_png(scenario, *, frame_index: int, yaw: float, pitch: float = 0.0,
               size: tuple[int, int] = (640, 480), rng: np.random.Generator,
               egl: bool = False) -> bytes:
    """Draw the scene at ``frame_index`` with the head at ``(yaw, pitch)``; return a PNG.

    Parameters
    ----------
    scenario : Scenario
    frame_index : int
        Frame to draw, in ``[0, n_frames)``.
    yaw, pitch : float
        Head direction, rad (world azimuth; positive pitch looks down). The head is put
        there at frame 0 and held while the world runs to ``frame_index``.
    size : tuple[int, int]
        Width and height of the camera picture, pixels.
    rng : np.random.Generator
        The world's generator (fire flicker).
    egl : bool
        Render with the EGL plugin.

    Raises
    ------
    InputError
        When ``yaw`` or ``pitch`` is outside the neck's limits (naming ``--yaw`` or
        ``--pitch``), or the EGL plugin cannot be loaded (naming ``--egl``).
    """
    from robot.bullet import RendererError
    from sim.world import World

    try:
        world = World(scenario, rng, egl=egl)
    except RendererError as error:
        raise InputError("command line", "--egl", str(error)) from None
    with world:
        try:
            world.head.reset(yaw, pitch)
        except ValueError as error:
            option = "--pitch" if "neck_tilt" in str(error) else "--yaw"
            raise InputError("command line", option, str(error)) from None
        world.advance_to(frame_index)
        intrinsics = world.head.camera.with_resolution(*size)
        image = world.render(intrinsics)
        ids = world.object_id_image(image.segmentation)
        return _draw(world, image.rgb, ids, intrinsics, yaw, pitch)


# -- drawing --------------------------------------------------------------------------

_INK = "#22262b"
_MUTED = "#8a9099"


def _draw(world, rgb: np.ndarray, ids: np.ndarray, intrinsics, yaw: float, pitch: float) -> bytes:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    scenario = world.scenario
    figure = Figure(figsize=(15.0, 5.6), dpi=110, layout="constrained")
    FigureCanvasAgg(figure)
    camera_axes, map_axes, list_axes = figure.subplots(1, 3, width_ratios=[1.33, 1.0, 0.5])
    figure.suptitle(f"{scenario.name} — t = {world.time_s:.2f} s (frame {world.frame_index})"
                    f" — head yaw {math.degrees(yaw):.0f}°, pitch {math.degrees(pitch):.0f}°",
                    fontsize=13, color=_INK)
    truth = world.ground_truth()
    _draw_camera(camera_axes, world, rgb, ids, intrinsics, yaw)
    _draw_map(map_axes, world, truth, yaw)
    _draw_list(list_axes, world, truth)
    buffer = io.BytesIO()
    figure.savefig(buffer, format="png", facecolor="white")
    return buffer.getvalue()


def _draw_camera(axes, world, rgb, ids, intrinsics, yaw: float) -> None:
    height, width = rgb.shape[:2]
    axes.imshow(rgb, interpolation="nearest")
    axes.set_title(f"head camera: {math.degrees(intrinsics.horizontal_fov):.0f}° × "
                   f"{math.degrees(intrinsics.vertical_fov):.0f}° view "
                   f"(the robot's own image: {world.head.camera.width}×"
                   f"{world.head.camera.height} px)", fontsize=10, color=_INK)
    # column u (drawn centred at x = u) looks along atan((W/2 − u) / f) from the head's
    # direction: the tiny renderer's optical axis is at column W/2 (robot.vision)
    f = intrinsics.focal_length_px
    half = math.degrees(intrinsics.horizontal_fov / 2)
    relative = np.arange(-math.floor(half / 10) * 10, half + 1e-9, 10.0)
    axes.set_xticks(width / 2 - f * np.tan(np.radians(relative)))
    axes.set_xticklabels([f"{_wrap_deg(math.degrees(yaw) + r):.0f}°" for r in relative],
                         fontsize=8, color=_MUTED)
    axes.set_xlim(-0.5, width - 0.5)
    axes.set_xlabel("world azimuth (counter-clockwise from +x)", fontsize=9, color=_MUTED)
    axes.set_yticks([])
    for object_id in np.unique(ids[ids > 0]):
        rows, columns = np.nonzero(ids == object_id)
        axes.text(np.median(columns), rows.min() + 0.04 * height, f"o{object_id}", ha="center",
                  va="top", fontsize=10, color=_INK, fontweight="bold",
                  bbox=dict(boxstyle="round,pad=0.25", facecolor="white", alpha=0.85,
                            edgecolor="none"))
    if not (ids > 0).any():
        axes.text(width / 2, height / 2, "no scenario object in view", ha="center",
                  va="center", fontsize=11, color=_INK,
                  bbox=dict(boxstyle="round,pad=0.4", facecolor="white", alpha=0.85,
                            edgecolor="none"))


def _draw_map(axes, world, truth, yaw: float) -> None:
    from matplotlib.patches import Circle, FancyArrow, Rectangle, Wedge

    spec, scenario = world.spec, world.scenario
    robot = np.array(spec.robot_position, dtype=float)
    paths = [b.path() for b in world.bodies]
    if spec.room_size[0] > 0:
        half = np.array(spec.room_size) / 2
        low, high = robot - half, robot + half
    else:
        points = np.vstack([robot[None]] + paths)
        low, high = points.min(axis=0) - 1.0, points.max(axis=0) + 1.0
    floor = Rectangle(low, *(high - low), facecolor=_tint(spec.floor_rgb, 0.75),
                      edgecolor=_INK, linewidth=2.0 if spec.room_size[0] > 0 else 0.0,
                      zorder=0)
    axes.add_patch(floor)
    for r in range(1, int(np.min(np.minimum(high - robot, robot - low))) + 1):
        axes.add_patch(Circle(robot, r, fill=False, edgecolor="white", linewidth=0.8,
                              linestyle=(0, (4, 4)), zorder=1))
        axes.text(robot[0] + r * math.cos(math.radians(-60)), robot[1] + r * math.sin(math.radians(-60)),
                  f"{r} m", fontsize=7, color=_MUTED, ha="left", va="top", zorder=1)
    fov = world.head.camera.horizontal_fov
    reach = float(np.linalg.norm(high - low))
    wedge = Wedge(robot, reach, math.degrees(yaw - fov / 2), math.degrees(yaw + fov / 2),
                  facecolor="#ffd54a", alpha=0.35, edgecolor="#d99a00", linewidth=1.0,
                  zorder=2)
    axes.add_patch(wedge)
    wedge.set_clip_path(floor)
    # the robot: its base, where it looks, its head
    axes.add_patch(Circle(robot, 0.20, facecolor="#c9ccd1", edgecolor=_INK, zorder=5))
    axes.add_patch(FancyArrow(*robot, 0.8 * math.cos(yaw), 0.8 * math.sin(yaw), width=0.05,
                              head_width=0.2, head_length=0.18, length_includes_head=True,
                              color=_INK, zorder=6))
    axes.add_patch(Circle(robot, 0.0875, facecolor="white", edgecolor=_INK, zorder=6))

    for k, (o, body) in enumerate(zip(scenario.objects, world.bodies)):
        here = bool(truth.present[k])
        path = paths[k]
        if len(path) > 1:
            axes.plot(path[:, 0], path[:, 1], linestyle=(0, (1.5, 2.5)), color=_INK,
                      linewidth=1.2, zorder=3)
            axes.plot(path[1:, 0], path[1:, 1], "o", markersize=3.5, color=_INK, zorder=3)
        if here:
            position = truth.position_world[k, :2]
            axes.add_patch(Circle(position, body.radius, facecolor=body.appearance.rgb,
                                  edgecolor=_INK, linewidth=2.0 if truth.in_view[k] else 0.8,
                                  zorder=4))
            if body.kind == "fire":
                axes.plot(*position, marker="*", markersize=11, color="#ffe066",
                          markeredgecolor="#b33a00", zorder=5)
        else:
            moment = max(o.present[0], world.frame_index) * world.frame_s
            position = body.positions_at(moment)
            axes.add_patch(Circle(position, body.radius, fill=False, edgecolor=_MUTED,
                                  linestyle="--", linewidth=1.0, zorder=4))
        # the tag sits on the far side of the body, seen from the robot
        away = position - robot
        away = away / max(np.linalg.norm(away), 1e-9)
        tag = position + (body.radius + 0.12) * away
        axes.text(*tag, f"o{o.id}", fontsize=9, fontweight="bold", zorder=7, clip_on=False,
                  color=_INK if here else _MUTED,
                  ha="left" if away[0] > 0.3 else ("right" if away[0] < -0.3 else "center"),
                  va="bottom" if away[1] > 0.3 else ("top" if away[1] < -0.3 else "center"))
    axes.set_xlim(low[0] - 0.3, high[0] + 0.3)
    axes.set_ylim(low[1] - 0.3, high[1] + 0.3)
    axes.set_aspect("equal")
    axes.set_xlabel("x (m), forward at rest", fontsize=9, color=_MUTED)
    axes.set_ylabel("y (m), left", fontsize=9, color=_MUTED)
    axes.tick_params(labelsize=8, colors=_MUTED)
    axes.set_title("top-down map: field of view in yellow, walks dotted", fontsize=10,
                   color=_INK)


def _draw_list(axes, world, truth) -> None:
    """One entry per object: its colour, name, labels now, and where it is."""
    axes.set_axis_off()
    axes.set_xlim(0, 1)
    axes.set_ylim(0, 1)
    axes.set_title("objects (true labels now;\ndistances from the head)", fontsize=10, color=_INK)
    labels = world.labels()
    step = min(0.2, 0.96 / max(len(world.bodies), 1))
    for k, (o, body) in enumerate(zip(world.scenario.objects, world.bodies)):
        y = 0.97 - k * step
        here = bool(truth.present[k])
        colour = _INK if here else _MUTED
        axes.add_patch(_swatch(0.0, y - 0.035, body.appearance.rgb, here))
        name = o.name if o.name != f"o{o.id}" else body.kind
        axes.text(0.12, y, f"o{o.id}  {name}", fontsize=9, fontweight="bold", color=colour,
                  va="top")
        if here:
            words = " · ".join(v for v in labels[int(o.id)].values() if v != "none")
            # the source point (a person's head centre) from the head centre, in 3-D (a
            # scenario's distance_m is on the floor, from the robot's axis)
            where = (f"{math.degrees(truth.azimuth_world[k]):.0f}°, "
                     f"{truth.distance[k]:.1f} m" + (", in view" if truth.in_view[k] else ""))
        else:
            start, end = (n * world.frame_s for n in o.present)
            words = ""
            where = (f"comes in at {start:.1f} s" if world.frame_index < o.present[0]
                     else f"gone since {end:.1f} s")
        axes.text(0.12, y - 0.045, words or "no label", fontsize=8.5, color=colour, va="top")
        axes.text(0.12, y - 0.085, where, fontsize=8.5, color=_MUTED, va="top")


def _swatch(x: float, y: float, rgb, filled: bool):
    from matplotlib.patches import FancyBboxPatch

    return FancyBboxPatch((x, y), 0.07, 0.035, boxstyle="round,pad=0.005",
                          facecolor=rgb if filled else "none", edgecolor=_INK if filled else _MUTED,
                          linestyle="-" if filled else "--", linewidth=0.8)


def _tint(rgb, amount: float) -> tuple[float, float, float]:
    """``rgb`` mixed with white: ``amount`` 0 keeps it, 1 is white."""
    return tuple((1 - amount) * c + amount for c in rgb)


def _wrap_deg(angle: float) -> float:
    return (angle + 180.0) % 360.0 - 180.0


def _check_out(out: Path) -> Path:
    if out.suffix.lower() != ".png":
        raise InputError("command line", "--out", f"must be a .png file, got {out}")
    if out.is_dir():
        raise InputError("command line", "--out", f"{out} is a folder")
    check_writable(out.parent if str(out.parent) else Path("."), "--out")
    return out


def _parse_size(text: str) -> tuple[int, int]:
    try:
        width, height = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise InputError("command line", "--size", f"must be WIDTHxHEIGHT, e.g. 640x480, "
                         f"got {text!r}") from None
    if not (16 <= width <= 2048 and 12 <= height <= 2048):
        raise InputError("command line", "--size", f"width must be in [16, 2048] and height in "
                         f"[12, 2048] pixels, got {width}x{height}")
    return width, height
