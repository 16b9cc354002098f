"""Real-time factor and memory of the closed-loop co-simulation.

Run it as ``python benchmarks/bench_cosim.py`` (one core: the process pins itself to the
first CPU it may use). On the bundled fire scenario at 16 kHz with the 160×120 head camera
it prints, for the camera rendered every frame (50 Hz) and every 5th frame (10 Hz):

- the real-time factor of the loop (simulated seconds per wall second, construction
  excluded) over ``--runs`` seeded runs (3), each run's, the share of the frames on which
  the camera drew a new image (a run's cost follows its course: the camera draws only
  when the head moved or a changed body is in view), and the cost of each stage;
- the peak resident memory of the process.

``--hour`` also runs one simulated hour (the fire scenario's objects kept present, 180 000
frames, camera at 10 Hz; the loop only, without ``dwmod cosim``'s in-memory log) and prints
the resident memory every simulated 5 minutes, to show it does not grow. It takes about
as long as the hour divided by the real-time factor.

Targets (issue "Closed-loop co-simulation…"): >= 10× real time with the camera every
frame, >= 30× at 10 Hz; peak memory <= 300 MB; no memory growth over an hour.
"""

from __future__ import annotations

import argparse
import os
import resource
import sys
import time
from collections import defaultdict

import numpy as np


def pin_to_one_core() -> int:
    cpu = min(os.sched_getaffinity(0))
    os.sched_setaffinity(0, {cpu})
    return cpu


def rss_mb() -> float:
    with open("/proc/self/statm") as handle:
        pages = int(handle.read().split()[1])
    return pages * os.sysconf("SC_PAGE_SIZE") / 2**20


def timed_stages(sim) -> dict:
    """Wrap the loop's stage objects to time them (seconds, summed)."""
    spent = defaultdict(float)

    def wrap(owner, name, label):
        inner = getattr(owner, name)

        def timed(*args, **kwargs):
            start = time.perf_counter()
            try:
                return inner(*args, **kwargs)
            finally:
                spent[label] += time.perf_counter() - start
        setattr(owner, name, timed)

    wrap(sim.world, "step_frame", "physics")
    wrap(sim.world, "render", "camera render")
    wrap(sim.renderer, "render_frame", "binaural synthesis")
    wrap(sim.localiser, "process", "localisation + tracking")
    if sim.visual_expert is not None:
        wrap(sim.visual_expert, "label", "visual expert")
    wrap(sim.model, "step", "DWmod")
    return spent


def count_drawings() -> list:
    """Count the images the tiny renderer draws (the world gives a kept image again when
    nothing in view changed): one entry per drawing."""
    from robot import camera

    drawn: list = []
    inner = camera.render

    def render(*args, **kwargs):
        drawn.append(1)
        return inner(*args, **kwargs)

    camera.render = render
    return drawn


def measure(scenario, camera_every: int, frames: int, runs: int, drawn: list) -> None:
    """Time ``runs`` seeded runs (the children of seed 0, as ``dwmod cosim`` seeds them):
    what a run costs depends on its course (the camera draws only when the head moved or
    a changed body is in view), so one run is not the measure."""
    from sim.cosim import CoSimulation, CosimConfig

    spent: dict = defaultdict(float)
    wall, rates, draws = 0.0, [], 0
    for seed in np.random.SeedSequence(0).spawn(runs):
        sim = CoSimulation(scenario, CosimConfig(error_rate=0.4, camera_every=camera_every),
                           seed)
        stages = timed_stages(sim)
        del drawn[:]
        start = time.perf_counter()
        for _ in range(frames):
            sim.step()
        run_wall = time.perf_counter() - start
        sim.close()
        draws += len(drawn)
        wall += run_wall
        rates.append(frames * scenario.frame_s / run_wall)
        for stage, seconds in stages.items():
            spent[stage] += seconds
    total = frames * runs
    rate = total * scenario.frame_s / wall
    hz = 1.0 / (camera_every * scenario.frame_s)
    print(f"camera every {camera_every} frame(s) ({hz:.0f} Hz): {rate:5.1f}× real time, "
          f"{1000 * wall / total:.2f} ms per 20 ms frame over {runs} run(s) "
          f"({', '.join(f'{r:.1f}×' for r in rates)}); an image drawn on {draws / total:.0%} "
          "of the frames")
    for stage, seconds in sorted(spent.items(), key=lambda kv: -kv[1]):
        print(f"    {stage:<26}{1000 * seconds / total:7.3f} ms/frame")
    other = wall - sum(spent.values())
    print(f"    {'loop, ground truth, labels':<26}{1000 * other / total:7.3f} ms/frame")


def hour(scenario) -> None:
    import yaml

    from sim.cosim import CoSimulation, CosimConfig
    from sim.scenario import parse_scenario

    raw = yaml.safe_load(open(scenario.source).read())
    n_frames = int(round(3600 / scenario.frame_s))
    raw["n_frames"] = n_frames
    for obj in raw["objects"]:
        obj["present"] = [obj.get("present", [0])[0], n_frames]
        for modality, intervals in obj["labels"].items():
            intervals[-1][1] = n_frames
    raw["ideal"] = []
    long = parse_scenario(raw, scenario.source)
    config = CosimConfig(error_rate=0.4, camera_every=5)
    print(f"one simulated hour ({n_frames} frames), resident memory:")
    start = time.perf_counter()
    checkpoints = {int(m * 60 / scenario.frame_s) for m in range(0, 61, 5)}
    sim = CoSimulation(long, config, np.random.SeedSequence(0))
    for n in range(n_frames):
        sim.step()
        if n in checkpoints:
            print(f"    {n * scenario.frame_s / 60:4.0f} min  {rss_mb():7.1f} MB  "
                  f"({time.perf_counter() - start:6.0f} s wall)", flush=True)
    sim.close()


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--frames", type=int, default=2000,
                        help="frames per measurement (2000: the whole scenario)")
    parser.add_argument("--runs", type=int, default=3,
                        help="seeded runs per measurement (3)")
    parser.add_argument("--hour", action="store_true", help="also run one simulated hour")
    args = parser.parse_args()
    cpu = pin_to_one_core()
    from threadpoolctl import threadpool_limits

    threadpool_limits(limits=1)  # as dwmod cosim runs its loops
    from sim.scenario import bundled_scenario_path, load_scenario

    scenario = load_scenario(bundled_scenario_path("fire"))
    print(f"one core (cpu {cpu}), fire scenario, 16 kHz, 160×120 camera, ε = 0.4")
    drawn = count_drawings()
    for every in (1, 5):
        measure(scenario, every, args.frames, args.runs, drawn)
    print(f"peak resident memory: {resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024:.0f} MB")
    if args.hour:
        hour(scenario)
    return 0


if __name__ == "__main__":
    sys.exit(main())
