"""Per-frame cost of the PyBullet world: physics stepping and head-camera rendering.

Run it as ``python benchmarks/bench_world.py`` (one core: the process pins itself to the
first CPU it may use). The scene is ``data/scenarios/fire.yaml`` at 27.2 s, when all four
bodies are present, with the head facing the two talkers and the third person.

It prints, per 20 ms frame:

- physics: ``physics_substeps`` bare ``stepSimulation`` calls, and a whole
  ``World.step_frame`` (the same steps plus moving, showing/hiding and flickering the
  scene bodies);
- rendering at 80×60, 160×120 and 320×240: ``World.render`` drawing from a new pose
  (camera pose, matrices, ``getCameraImage`` of the bodies, RGB/depth/segmentation
  arrays, and the room cast and drawn under them by :class:`sim.room.RoomBackdrop`; the
  head alternates between the yaw and 0.01° more), and giving its last image again
  (nothing in view changed); side by side in the same run, a bare ``getCameraImage`` of
  the bodies alone with the same view, projection and options, in a second world whose
  bodies are all drawn as built (ratio = World.render drawing / bare), and then, with the
  room added as six quads for the tiny renderer to draw (as the world did before the
  backdrop), a bare ``getCameraImage`` of the whole scene, and one with shadows on (which
  the world does not use), for reference.
"""

from __future__ import annotations

import argparse
import itertools
import math
import os
import statistics
import time
from pathlib import Path

import numpy as np

from robot import camera
from robot.bullet import pybullet
from sim.scenario import load_scenario
from sim.world import World

ROOT = Path(__file__).resolve().parents[1]
SIZES = ((80, 60), (160, 120), (320, 240))


def per_call_ms(function, calls: int, repeats: int = 7) -> float:
    """Median over ``repeats`` batches of the mean time of one call, ms."""
    batches = []
    for _ in range(repeats):
        start = time.perf_counter()
        for _ in range(calls):
            function()
        batches.append((time.perf_counter() - start) / calls * 1e3)
    return statistics.median(batches)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--scenario", type=Path, default=ROOT / "data" / "scenarios" / "fire.yaml")
    parser.add_argument("--time", type=float, default=27.2, help="moment of the scene, s")
    parser.add_argument("--yaw", type=float, default=45.0, help="head yaw, degrees")
    args = parser.parse_args()
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})

    scenario = load_scenario(args.scenario)
    world = World(scenario, np.random.default_rng(0))
    yaw = math.radians(args.yaw)
    world.head.reset(yaw)
    world.advance_to(round(args.time / scenario.frame_s))
    client = world.client
    # the bare renders in a world of their own, every body drawn as built: World.render
    # leaves the bodies out of view undrawn, and that would speed up bare renders too
    naive = World(scenario, np.random.default_rng(0))
    naive.head.reset(yaw)
    naive.advance_to(world.frame_index)

    def bare(width, height, view, projection, **options):
        return lambda: naive.client.getCameraImage(
            width, height, view, projection, lightDirection=camera.LIGHT_DIRECTION,
            lightAmbientCoeff=camera.LIGHT_COEFFICIENTS[0],
            lightDiffuseCoeff=camera.LIGHT_COEFFICIENTS[1],
            lightSpecularCoeff=camera.LIGHT_COEFFICIENTS[2], renderer=pybullet.ER_TINY_RENDERER,
            **{"shadow": 0, **options})

    cases = []
    for width, height in SIZES:
        intrinsics = world.head.camera.with_resolution(width, height)
        position, rotation = world.head.camera_pose_world()
        view, projection = camera.view_matrix(position, rotation), intrinsics.projection_matrix()
        calls = max(5, int(4000 / (width * height) * 60))
        yaws = itertools.cycle([yaw + math.radians(0.01), yaw])

        def drawing(i=intrinsics, yaws=yaws):
            world.head.reset(next(yaws))
            world.render(i)

        cases.append((f"{width}x{height}", calls, drawing, lambda i=intrinsics: world.render(i),
                      bare(width, height, view, projection),
                      bare(width, height, view, projection, shadow=1)))

    def timed(functions, calls):
        """Best of three interleaved rounds (so that drift hits all alike), ms per call."""
        rounds = [[per_call_ms(f, calls, repeats=3) for f in functions] for _ in range(3)]
        return [min(column) for column in zip(*rounds)]

    rows = [[size, *timed([ours, kept, bodies], calls)]
            for size, calls, ours, kept, bodies, _ in cases]
    naive.backdrop.build_quads(naive.client)  # from here on the tiny renderer draws the room too
    for row, (_, calls, _, _, whole, shadows) in zip(rows, cases):
        row += timed([whole, shadows], calls)

    # physics last: it runs the world thousands of frames on, past the scene's end
    def bare_physics():
        for _ in range(world.physics_substeps):
            client.stepSimulation()

    physics_ms = per_call_ms(bare_physics, 400)
    frame_ms = per_call_ms(world.step_frame, 400)
    world.close()
    naive.close()

    print(f"scene: {args.scenario.name} at {args.time:g} s, {len(scenario.objects)} bodies, "
          f"head yaw {args.yaw:g} deg; one core, pybullet numpy={bool(pybullet.isNumpyEnabled())}")
    print(f"physics per 20 ms frame: {world.physics_substeps} x stepSimulation "
          f"{physics_ms * 1e3:7.1f} us | World.step_frame {frame_ms * 1e3:7.1f} us")
    print()
    print(f"{'render':>9} | {'World.render':>12} | {'kept':>6} | {'bare, bodies':>12} | "
          f"{'ratio':>5} | {'bare, room as':>13} | {'and shadows':>11}")
    print(f"{'':>9} | {'drawing, ms':>12} | {'ms':>6} | {'alone, ms':>12} | {'':>5} | "
          f"{'quads too, ms':>13} | {'on, ms':>11}")
    print("-" * 89)
    for size, ours_ms, kept_ms, bodies_ms, whole_ms, shadows_ms in rows:
        print(f"{size:>9} | {ours_ms:12.3f} | {kept_ms:6.3f} | {bodies_ms:12.3f} | "
              f"{ours_ms / bodies_ms:5.2f} | {whole_ms:13.3f} | {shadows_ms:11.3f}")


if __name__ == "__main__":
    main()
