"""Per-frame cost of the visual-label expert on rendered images, on one core.

Run it as ``python benchmarks/bench_vision.py [--profile]``. The process pins itself to the
first CPU it may use and OpenCV to one thread. Three scenes are rendered at 80×60, 160×120
and 320×240 (one person; an orange-clothed person beside a fire; three persons and a fire),
and for each it prints the median over 7 batches of the mean time of one call of

- ``VisualLabelExpert.detect`` (colour classes, regions, cues, bearings), and
- ``VisualLabelExpert.label`` (the same, plus the association with the tracks — the true
  azimuths — and the Eq. (11) error injection at ε(v) = 0.4),

each on a new image every call (two images one pixel apart, in turn: the expert gives the
last detections again for the same image from the same pose), and ``detect`` given the
same image again.

``--profile`` prints a pyinstrument profile of ``label`` on the busiest scene at 160×120
(pyinstrument must be installed).
"""

from __future__ import annotations

import argparse
import itertools
import os
import statistics
import time

import cv2
import numpy as np

from robot.camera import CameraIntrinsics
from robot.vision import VisionConfig, VisualLabelExpert
from sim import scene
from sim.vision_eval import ORANGE_RGB, Case, Placement, build_scenario
from sim.world import World

SIZES = ((80, 60), (160, 120), (320, 240))
SCENES = {
    "one person": [("person", scene.CLOTHING_PALETTE[0], 2.0, 0.1)],
    "orange person + fire": [("person", ORANGE_RGB, 3.0, 0.17), ("fire", scene.DEFAULT_FIRE_RGB, 3.0, -0.17)],
    "3 persons + fire": [("person", scene.CLOTHING_PALETTE[0], 2.0, 0.35),
                         ("person", scene.CLOTHING_PALETTE[1], 3.0, 0.1),
                         ("person", scene.CLOTHING_PALETTE[2], 4.0, -0.15),
                         ("fire", scene.DEFAULT_FIRE_RGB, 2.5, -0.4)],
}


def per_call_ms(function, calls: int, repeats: int = 7) -> float:
    """Median over ``repeats`` batches of the mean time of one call, ms."""
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        for _ in range(calls):
            function()
        times.append((time.perf_counter() - start) / calls)
    return 1e3 * statistics.median(times)


def frame_inputs(placements, size):
    case = Case("bench", tuple(Placement(*p) for p in placements), 0.3, size)
    with World(build_scenario(case), np.random.default_rng(0)) as world:
        image = world.render()
        position, rotation = world.head.camera_pose_world()
        origin, _ = world.head.head_pose_world()
        tracks = world.ground_truth().azimuth_world
    return image.rgb, position, rotation, tracks, origin


def alternating(rgb: np.ndarray):
    """The image and a copy one pixel apart, in turn, forever."""
    other = rgb.copy()
    other[0, 0, 0] ^= 1
    return itertools.cycle((rgb, other))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--profile", action="store_true", help="pyinstrument profile of label()")
    parser.add_argument("--calls", type=int, default=500, help="calls per batch (default 500)")
    args = parser.parse_args()
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})
    cv2.setNumThreads(1)
    print(f"{'scene':>22} {'size':>8} {'detections':>10} {'detect ms':>9} {'label ms':>8} "
          f"{'same image ms':>13}")
    for name, placements in SCENES.items():
        for width, height in SIZES:
            rgb, position, rotation, tracks, origin = frame_inputs(placements, (width, height))
            expert = VisualLabelExpert(VisionConfig(error_rate=0.4),
                                       CameraIntrinsics(width=width, height=height))
            rng = np.random.default_rng(0)
            found = len(expert.detect(rgb, position, rotation, origin))
            images = alternating(rgb)
            detect = per_call_ms(lambda: expert.detect(next(images), position, rotation, origin),
                                 args.calls)
            label = per_call_ms(lambda: expert.label(next(images), position, rotation, tracks, rng,
                                                     origin=origin), args.calls)
            again = per_call_ms(lambda: expert.detect(rgb, position, rotation, origin), args.calls)
            print(f"{name:>22} {width:>4}x{height:<3} {found:>10d} {detect:>9.3f} {label:>8.3f} "
                  f"{again:>13.3f}")
    if args.profile:
        from pyinstrument import Profiler

        rgb, position, rotation, tracks, origin = frame_inputs(SCENES["3 persons + fire"], (160, 120))
        expert = VisualLabelExpert(VisionConfig(error_rate=0.4), CameraIntrinsics())
        rng = np.random.default_rng(0)
        images = alternating(rgb)
        profiler = Profiler(interval=1e-4)
        profiler.start()
        for _ in range(max(args.calls, 1) * 4):
            expert.label(next(images), position, rotation, tracks, rng, origin=origin)
        profiler.stop()
        print(profiler.output_text(unicode=False, color=False))
    print(f"(pinned to one core of the {os.cpu_count()} of this machine; OpenCV on one thread)")


if __name__ == "__main__":
    main()
