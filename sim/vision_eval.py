"""``dwmod vision-eval``: the visual-label expert against the renderer's ground truth.

Builds small PyBullet scenes (:class:`sim.world.World`, the co-simulation's own bodies in a
16 m × 16 m room), renders the head camera, runs :class:`robot.vision.VisualLabelExpert`
on the RGB image only, and scores it against the segmentation mask, sweeping

- the object: persons in the six default clothing colours and in orange, and fires of two
  colours;
- its distance from the robot's axis, 1 to 6 m;
- its place in the image: azimuth off the head's direction as a fraction of half the field
  of view (0, centre, to 1.05, half out of the image), on alternate sides;
- partial occlusion: a person 2 m away in front of a person or a fire 3.5 m away, the
  azimuth between them swept from 0 (hidden) to 20 degrees (side by side);
- the resolution: 80 × 60, 160 × 120, 320 × 240;
- an orange-clothed person and a fire side by side (the fire must be told apart by more
  than colour).

Ground truth per object: its true visual label when at least ``min_area_fraction`` of the
image shows it (else ∅), its occlusion ``1 − visible / alone`` (pixels in the scene over
pixels when rendered with every other body moved away), whether it is cut by the left or
right image border, its world azimuth from the head centre.

Scores:

- *label accuracy*: the expert's error-free label of each object's track (the true
  azimuths are the tracks) equals its true label (∅ included, for hidden objects);
- *recall*: visible objects with a detection; *precision*: detections that fall on a
  visible object not already detected (a detection falls on the object that covers most
  of its bounding box in the mask);
- *bearing error*: ``wrap(azimuth_detection − azimuth_true)`` of each detection on its
  object, world frame, from the head centre;
- *injected error rate*: the expert at ε(v) = 0.4 over the headline frames, repeated
  until at least 10 000 labels: the fraction that differ from the error-free label.

Headline numbers (``vision.json``) are measured at 160 × 120 on single objects fully in
view (not cut by the side borders) at 1 to 4 m, ε(v) = 0; ``ms_per_frame`` is the mean
over those frames of the fastest of five timed ``VisualLabelExpert.label`` calls (in this
process, OpenCV's threads as they are; ``benchmarks/bench_vision.py`` measures on one core).

References
----------
Cohen-Lhyver, Argentieri, Gas (2015), §III-B.1 and Eq. (11).
"""

from __future__ import annotations

import argparse
import math
import time
from dataclasses import dataclass

import numpy as np

from robot.camera import CameraIntrinsics
from robot.vision import VisionConfig, VisualLabelExpert, wrap_angle
from sim import scene
from sim.outputs import OutputDir, atomic_write_json
from sim.scenario import parse_scenario
from sim.suite import (
    add_suite_arguments,
    check_suite_arguments,
    format_percent,
    format_summary,
)
from sim.world import World

RESOLUTIONS = ((80, 60), (160, 120), (320, 240))
HEADLINE_RESOLUTION = (160, 120)
HEADLINE_DISTANCES_M = (1.0, 4.0)
ORANGE_RGB = (0.9, 0.45, 0.1)
FIRE_COLOURS = (scene.DEFAULT_FIRE_RGB, (0.95, 0.3, 0.05))
#: Error rate of the injected-error measurement, and how many labels it needs at least.
INJECTED_EPSILON = 0.4
INJECTED_MIN_LABELS = 10_000
#: An object is in the headline set when at most this fraction of it is hidden.
FULL_VIEW_MAX_OCCLUSION = 0.02
ROOM_SIZE_M = 16.0
#: ``ms_per_frame`` of a frame is the fastest of this many timed calls (warm caches).
TIMED_REPEATS = 5


@dataclass(frozen=True)
class Placement:
    """One body of a test scene.

    Attributes
    ----------
    kind : str
        ``"person"`` or ``"fire"``.
    rgb : tuple[float, float, float]
        Clothing or flame colour.
    distance : float
        From the robot's axis, m.
    offset : float
        World azimuth minus the head's yaw, rad.
    """

    kind: str
    rgb: tuple[float, float, float]
    distance: float
    offset: float


@dataclass(frozen=True)
class Case:
    """One test scene: its group (``single``, ``occlusion``, ``side_by_side``), its bodies,
    the head's yaw (rad), the image size and the sweep value it stands for."""

    group: str
    placements: tuple[Placement, ...]
    yaw: float
    size: tuple[int, int]
    position: float = 0.0


def build_scenario(case: Case):
    """The scenario of one test scene: its bodies, the head facing `case.yaw`, the image size."""
    objects = []
    for k, p in enumerate(case.placements):
        label = "person" if p.kind == "person" else "fire"
        objects.append({
            "id": k + 1, "name": f"{p.kind} {k + 1}",
            "azimuth_deg": math.degrees(float(wrap_angle(case.yaw + p.offset))),
            "labels": {"visual": [[0, 2, label]]},
            "body": {"kind": p.kind, "distance_m": p.distance, "appearance": {"rgb": list(p.rgb)}}})
    width, height = case.size
    return parse_scenario({
        "name": "vision-eval", "n_frames": 2,
        "head": {"rest_azimuth_deg": math.degrees(case.yaw)},
        "modalities": [{"name": "visual", "labels": ["person", "fire"], "needs_view": True}],
        "world": {"room_size_m": [ROOM_SIZE_M, ROOM_SIZE_M],
                  "camera": {"width_px": width, "height_px": height}},
        "objects": objects}, "vision-eval")


def cases(quick: bool, rng: np.random.Generator) -> list[Case]:
    """The scenes of the suite (``quick``: a coarse subset)."""
    half = math.radians(30.0)
    persons = [*scene.CLOTHING_PALETTE, ORANGE_RGB]
    kinds = [("person", rgb) for rgb in persons] + [("fire", rgb) for rgb in FIRE_COLOURS]
    distances = (1.0, 1.5, 2.0, 3.0, 4.0, 5.0, 6.0)
    positions = (0.0, 0.35, 0.7, 0.9, 1.05)
    if quick:
        kinds = [kinds[0], kinds[1], kinds[6], kinds[7]]
        distances, positions = (1.0, 2.0, 4.0, 6.0), (0.0, 0.7, 1.05)
    out = []
    for size in RESOLUTIONS:
        keep = kinds if size == HEADLINE_RESOLUTION or quick else kinds[::2]
        for k, (kind, rgb) in enumerate(keep):
            for i, d in enumerate(distances):
                for j, fraction in enumerate(positions):
                    side = 1.0 if (i + j + k) % 2 == 0 else -1.0
                    out.append(Case("single", (Placement(kind, rgb, d, side * fraction * half),),
                                    float(rng.uniform(-math.pi, math.pi)), size, fraction))
    backs = [("person", scene.CLOTHING_PALETTE[0]), ("fire", FIRE_COLOURS[0]),
             ("person", ORANGE_RGB), ("person", scene.CLOTHING_PALETTE[1])]
    fronts = [scene.CLOTHING_PALETTE[2], scene.CLOTHING_PALETTE[3]]
    separations = np.radians(np.arange(0.0, 21.0, 5.0 if quick else 2.0))
    for k, (kind, rgb) in enumerate(backs[:2] if quick else backs):
        for sep in separations:
            out.append(Case("occlusion", (Placement("person", fronts[k % 2], 2.0, 0.0),
                                          Placement(kind, rgb, 3.5, float(sep))),
                            float(rng.uniform(-math.pi, math.pi)), HEADLINE_RESOLUTION,
                            float(sep)))
    for d in (2.0, 3.0) if quick else (2.0, 3.0, 4.0):
        for side in (1.0, -1.0):
            sep = math.radians(10.0)
            out.append(Case("side_by_side", (Placement("person", ORANGE_RGB, d, side * sep),
                                             Placement("fire", FIRE_COLOURS[0], d, -side * sep)),
                            float(rng.uniform(-math.pi, math.pi)), HEADLINE_RESOLUTION))
    return out


def _alone_pixels(world: World, object_ids: np.ndarray) -> list[np.ndarray]:
    """Mask of each object rendered with every other body parked, ``(H, W)`` bool."""
    return [world.object_id_image(world.render_alone(object_id).segmentation) == object_id
            for object_id in object_ids]


def evaluate_case(case: Case, expert: VisualLabelExpert, rng: np.random.Generator,
                  flicker: np.random.Generator | None = None) -> dict:
    """Render one scene, run the expert (its errors from ``rng``), score it. Returns the
    frame and per-object rows. ``flicker`` draws the fires' colours (``rng`` if not
    given)."""
    world = World(build_scenario(case), rng if flicker is None else flicker)
    try:
        image = world.render()
        ids = world.object_id_image(image.segmentation)
        truth = world.ground_truth()
        alone = _alone_pixels(world, truth.object_ids)
        position, rotation = world.head.camera_pose_world()
        origin, _ = world.head.head_pose_world()
    finally:
        world.close()
    width, height = case.size
    min_area = expert.config.min_area_fraction * width * height
    frame = expert.label(image.rgb, position, rotation, truth.azimuth_world, rng, origin=origin)
    timing_rng = np.random.default_rng(0)  # the timed repeats leave the error stream alone
    elapsed_ms = math.inf
    for _ in range(TIMED_REPEATS):
        expert.forget_last_image()  # look at the image each time, not give the last labels
        start = time.perf_counter()
        expert.label(image.rgb, position, rotation, truth.azimuth_world, timing_rng, origin=origin)
        elapsed_ms = min(elapsed_ms, 1e3 * (time.perf_counter() - start))
    names = expert.labels
    # which object each detection falls on: the one covering most of its bounding box
    falls_on = []
    for d in frame.detections:
        x, y, w, h = d.bbox
        box = ids[y:y + h, x:x + w].ravel()
        box = box[box > 0]
        falls_on.append(int(np.bincount(box).argmax()) if box.size else 0)
    objects = []
    for j, (object_id, placement) in enumerate(zip(truth.object_ids, case.placements)):
        visible = int(np.count_nonzero(ids == object_id))
        alone_px = int(np.count_nonzero(alone[j]))
        true_label = placement.kind if visible >= min_area else "none"
        hits = [k for k, o in enumerate(falls_on) if o == object_id]
        bearing = [math.degrees(float(wrap_angle(frame.detections[k].azimuth_world
                                                 - truth.azimuth_world[j]))) for k in hits]
        objects.append({
            "kind": placement.kind, "rgb": list(placement.rgb), "distance_m": placement.distance,
            "position": case.position, "true": true_label, "visible_px": visible,
            "occlusion": 1.0 - visible / alone_px if alone_px else 1.0,
            "clipped": bool(alone[j][:, 0].any() or alone[j][:, -1].any()),
            "label": names[int(frame.clean_labels[j])], "detected": bool(hits),
            "bearing_error_deg": bearing[0] if bearing else None})
    visible_ids = {int(o) for o, row in zip(truth.object_ids, objects) if row["true"] != "none"}
    seen, true_positive = set(), 0
    for o in falls_on:
        if o in visible_ids and o not in seen:
            seen.add(o)
            true_positive += 1
    return {"case": case, "objects": objects, "n_detections": len(frame.detections),
            "true_positives": true_positive, "ms": elapsed_ms,
            "inputs": (image.rgb, position, rotation, truth.azimuth_world, origin)}


def _headline(result: dict) -> bool:
    case = result["case"]
    if case.group != "single" or case.size != HEADLINE_RESOLUTION:
        return False
    low, high = HEADLINE_DISTANCES_M
    o = result["objects"][0]
    return (low <= o["distance_m"] <= high and not o["clipped"] and o["true"] != "none"
            and o["occlusion"] <= FULL_VIEW_MAX_OCCLUSION)


def _scores(results: list[dict]) -> dict:
    """Label accuracy, recall, precision, bearing RMS over a set of frames."""
    rows = [o for r in results for o in r["objects"]]
    visible = [o for o in rows if o["true"] != "none"]
    bearings = [o["bearing_error_deg"] for o in rows if o["bearing_error_deg"] is not None]
    detections = sum(r["n_detections"] for r in results)
    tp = sum(r["true_positives"] for r in results)
    return {
        "objects": len(rows),
        "label_accuracy": float(np.mean([o["label"] == o["true"] for o in rows])) if rows else float("nan"),
        "recall": tp / len(visible) if visible else float("nan"),
        "precision": tp / detections if detections else float("nan"),
        "bearing_rms_deg": float(np.sqrt(np.mean(np.square(bearings)))) if bearings else float("nan"),
    }


def _injected_rate(headline: list[dict], expert_config: VisionConfig,
                   intrinsics: CameraIntrinsics, rng: np.random.Generator) -> dict:
    from dataclasses import replace

    noisy = VisualLabelExpert(replace(expert_config, error_rate=INJECTED_EPSILON), intrinsics)
    wrong = total = 0
    while total < INJECTED_MIN_LABELS:
        for r in headline:
            rgb, position, rotation, tracks, origin = r["inputs"]
            frame = noisy.label(rgb, position, rotation, tracks, rng, origin=origin)
            labelled = frame.clean_labels != 0
            wrong += int(np.count_nonzero(frame.labels[labelled] != frame.clean_labels[labelled]))
            total += int(np.count_nonzero(labelled))
        if not headline:
            break
    return {"epsilon": INJECTED_EPSILON, "labels": total,
            "rate": wrong / total if total else float("nan")}


def run_suite(quick: bool, seed: int) -> dict:
    """Run every scene; return the summary, the tables and the raw per-object rows."""
    # the scenes, the expert's errors, the injected-error measure and the fires' flicker
    streams = np.random.SeedSequence(seed).spawn(4)
    scene_rng, error_rng, injected_rng, flicker_rng = (np.random.default_rng(s) for s in streams)
    experts = {}
    results = []
    for case in cases(quick, scene_rng):
        if case.size not in experts:
            experts[case.size] = VisualLabelExpert(VisionConfig(), CameraIntrinsics(*case.size))
        results.append(evaluate_case(case, experts[case.size], error_rng, flicker_rng))
    headline = [r for r in results if _headline(r)]
    summary = _scores(headline)
    summary["ms_per_frame"] = float(np.mean([r["ms"] for r in headline])) if headline else float("nan")
    injected = _injected_rate(headline, VisionConfig(), CameraIntrinsics(*HEADLINE_RESOLUTION),
                              injected_rng)
    summary["injected_error_rate"] = injected["rate"]
    summary["injected_error_labels"] = injected["labels"]
    summary["injected_error_epsilon"] = injected["epsilon"]
    summary["headline_frames"] = len(headline)

    single = [r for r in results if r["case"].group == "single"]
    at_160 = [r for r in single if r["case"].size == HEADLINE_RESOLUTION]
    tables = {
        "distance": [{"distance_m": d, **_scores([r for r in at_160 if r["objects"][0]["distance_m"] == d
                                                   and not r["objects"][0]["clipped"]])}
                     for d in sorted({r["objects"][0]["distance_m"] for r in at_160})],
        "position": [{"position": p, **_scores([r for r in at_160 if r["case"].position == p])}
                     for p in sorted({r["case"].position for r in at_160})],
        "resolution": [{"resolution": f"{w}x{h}",
                        **_scores([r for r in single if r["case"].size == (w, h)
                                   and not r["objects"][0]["clipped"]])}
                       for w, h in RESOLUTIONS],
        "kind": [{"kind": name, **_scores([r for r in at_160 if _kind_name(r["objects"][0]) == name
                                           and not r["objects"][0]["clipped"]])}
                 for name in sorted({_kind_name(r["objects"][0]) for r in at_160})],
    }
    occlusion_rows = [o for r in results if r["case"].group == "occlusion" for o in r["objects"][1:]]
    bins = (0.0, 0.02, 0.25, 0.5, 0.75, 0.98, 1.01)
    tables["occlusion"] = []
    for low, high in zip(bins[:-1], bins[1:]):
        rows = [o for o in occlusion_rows if low <= o["occlusion"] < high]
        if rows:
            tables["occlusion"].append({
                "occlusion": f"[{low:.2f}, {min(high, 1.0):.2f}{')' if high < 1 else ']'}",
                "objects": len(rows),
                "label_accuracy": float(np.mean([o["label"] == o["true"] for o in rows])),
                "recall": float(np.mean([o["detected"] for o in rows if o["true"] != "none"]))
                if any(o["true"] != "none" for o in rows) else float("nan")})
    side = [r for r in results if r["case"].group == "side_by_side"]
    tables["side_by_side"] = _scores(side)
    rows = [{k: v for k, v in o.items()} | {"group": r["case"].group,
                                            "resolution": "{}x{}".format(*r["case"].size)}
            for r in results for o in r["objects"]]
    return {"summary": summary, "tables": tables, "rows": rows, "frames": len(results)}


def _kind_name(row: dict) -> str:
    if row["kind"] == "fire":
        return "fire"
    return "person orange" if tuple(row["rgb"]) == ORANGE_RGB else "person"


def format_table(tables: dict) -> str:
    """The tables as fixed-width text."""
    lines = []

    def block(title: str, key: str, rows: list[dict]) -> None:
        header = f"{title:>14} {'objects':>7} {'accuracy':>8} {'recall':>7} {'precision':>9} {'bearing RMS':>11}"
        lines.extend([header, "-" * len(header)])
        for r in rows:
            value = r[key]
            text = f"{value:g} m" if key == "distance_m" else (
                f"{value:.2f}" if isinstance(value, float) else str(value))
            bearing = "-" if math.isnan(r["bearing_rms_deg"]) else f"{r['bearing_rms_deg']:.2f}°"
            lines.append(f"{text:>14} {r['objects']:>7d} {format_percent(r['label_accuracy'], 8)} "
                         f"{format_percent(r['recall'], 7)} {format_percent(r['precision'], 9)} "
                         f"{bearing:>11}")
        lines.append("")

    block("distance", "distance_m", tables["distance"])
    block("image position", "position", tables["position"])
    block("resolution", "resolution", tables["resolution"])
    block("object", "kind", tables["kind"])
    header = f"{'occlusion':>14} {'objects':>7} {'accuracy':>8} {'recall':>7}"
    lines.extend([header, "-" * len(header)])
    for r in tables["occlusion"]:
        lines.append(f"{r['occlusion']:>14} {r['objects']:>7d} {format_percent(r['label_accuracy'], 8)} "
                     f"{format_percent(r['recall'], 7)}")
    s = tables["side_by_side"]
    lines.extend(["", f"orange person beside a fire: {s['objects']} objects, label accuracy "
                  f"{s['label_accuracy']:.1%}"])
    return "\n".join(lines)


def _percent_lines(ax, rows: list, x_key: str, keys: tuple, xlabel: str, title: str) -> None:
    """One line per score in ``keys`` (a fraction, drawn in %) against ``x_key``."""
    x = [r[x_key] for r in rows]
    for key in keys:
        ax.plot(x, [100 * r[key] for r in rows], marker="o", label=key.replace("_", " "))
    ax.set_xlabel(xlabel)
    ax.set_ylabel("%")
    ax.set_title(title)
    ax.grid(True, alpha=0.3)
    ax.legend()


def _labelled_bars(ax, rows: list, colour: str) -> None:
    """Label accuracy per row as bars, each marked with its value and its number of
    objects (a 0 % bar is otherwise indistinguishable from a missing one)."""
    bars = ax.bar(range(len(rows)), [100 * r["label_accuracy"] for r in rows], color=colour)
    ax.bar_label(bars, [f"{100 * r['label_accuracy']:.0f} % (n = {r['objects']})" for r in rows],
                 fontsize=8)


def _plot(result: dict, out: OutputDir) -> None:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    tables = result["tables"]
    figure = Figure(figsize=(10.0, 7.5), layout="constrained")
    FigureCanvasAgg(figure)
    axes = figure.subplots(2, 2)
    _percent_lines(axes[0, 0], tables["distance"], "distance_m",
                   ("label_accuracy", "recall", "precision"), "distance from the robot (m)",
                   "160×120, not cut by the image sides")
    _percent_lines(axes[0, 1], tables["position"], "position", ("label_accuracy", "recall"),
                   "azimuth off the head's direction / half field of view",
                   "Position in the image (1 = the edge)")
    ax = axes[1, 0]
    rows = tables["occlusion"]
    _labelled_bars(ax, rows, "tab:blue")
    ax.set_xticks(range(len(rows)), [r["occlusion"] for r in rows], rotation=20)
    ax.set_xlabel("fraction of the back object hidden")
    ax.set_ylabel("label accuracy (%), ∅ when hidden")
    ax.set_title("Partial occlusion")
    ax = axes[1, 1]
    rows = tables["resolution"]
    _labelled_bars(ax, rows, "tab:green")
    ax.set_xticks(range(len(rows)), [r["resolution"] for r in rows])
    ax.set_ylabel("label accuracy (%)")
    ax.set_title("Resolution (1-6 m, not cut by the sides)")
    for axis in axes.ravel():
        axis.set_ylim(0, 110)
    figure.savefig(out.path("vision_eval.png"), dpi=110)

    figure = Figure(figsize=(6.0, 4.0), layout="constrained")
    FigureCanvasAgg(figure)
    ax = figure.subplots()
    errors = [r["bearing_error_deg"] for r in result["rows"]
              if r["bearing_error_deg"] is not None and r["group"] == "single"
              and r["resolution"] == "160x120" and not r["clipped"]]
    ax.hist(errors, bins=40, color="tab:purple")
    ax.set_xlabel("bearing error (degrees, world azimuth from the head centre)")
    ax.set_ylabel("detections")
    ax.set_title("Bearing error, 160×120, 1-6 m, not cut by the sides")
    figure.savefig(out.path("bearing_error.png"), dpi=110)


def register(subparsers) -> None:
    """Add the ``vision-eval`` sub-command."""
    parser = subparsers.add_parser(
        "vision-eval", help="visual-label expert against the rendered ground truth",
        description=__doc__.split("\n\n")[0])
    add_suite_arguments(parser, "runs/vision-eval", "a coarse sweep of a few seconds")
    parser.set_defaults(func=main)


#: The files the suite writes in its output folder.
PRODUCTS = ("vision.json", "vision_eval.png", "bearing_error.png")


def main(args: argparse.Namespace) -> int:
    """Run the suite, print the tables, write ``vision.json`` and the plots."""
    check_suite_arguments(args, PRODUCTS)
    start = time.perf_counter()
    result = run_suite(args.quick, args.seed)
    elapsed = time.perf_counter() - start
    with OutputDir(args.out, products=PRODUCTS) as out:
        atomic_write_json(out.path("vision.json"), {**result["summary"], "tables": result["tables"],
                                                    "objects": result["rows"]})
        _plot(result, out)
    print(format_table(result["tables"]))
    print()
    print(format_summary(result["summary"]))
    print(f"wrote {args.out}/{', '.join(PRODUCTS)} "
          f"({result['frames']} frames, {elapsed:.1f} s)")
    return 0
