"""Benchmark: binaural synthesis of 3 sources + localisation + tracking per 20 ms frame.

Run on one core (the script pins BLAS threads to 1 before importing numpy)::

    python benchmarks/bench_audio.py [--frames 3000] [--fs 16000] [--profile]

Prints the mean wall time per frame of each stage and of the whole; ``--profile`` also
prints a pyinstrument profile of the run.
"""

from __future__ import annotations

import os

for _name in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_name, "1")

import argparse  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402

from robot.localisation import LocalisationExpert, LocaliserConfig, TrackerConfig  # noqa: E402
from sim.binaural import BinauralConfig, BinauralRenderer, yaw_head_pose  # noqa: E402
from sim.sources import make_source  # noqa: E402


def bench(frames: int, fs: float) -> dict:
    rng = np.random.default_rng(0)
    streams = rng.spawn(4)
    config = BinauralConfig(fs=fs, snr_db=10.0, snr_reference_db_spl=66.5)
    renderer = BinauralRenderer(3, config, streams[3])
    sources = [make_source("noise", fs, 70.0, s) for s in streams[:3]]
    expert = LocalisationExpert(LocaliserConfig(fs=fs, frame_s=config.frame_s),
                                TrackerConfig(frame_s=config.frame_s))
    azimuths = np.deg2rad([30.0, -70.0, 140.0])
    positions = 1.5 * np.stack([np.cos(azimuths), np.sin(azimuths), np.zeros(3)], axis=1)
    n = config.frame_samples
    times = {"sources": 0.0, "synthesis": 0.0, "localisation+tracking": 0.0}
    for k in range(frames + 50):
        yaw = np.deg2rad(20.0) * np.sin(2 * np.pi * 0.25 * k * config.frame_s)  # keeps turning
        mics, rotation = yaw_head_pose(yaw)
        t0 = time.perf_counter()
        signals = np.stack([s.next_frame(n) for s in sources])
        t1 = time.perf_counter()
        ears = renderer.render_frame(signals, positions, mics, rotation)
        t2 = time.perf_counter()
        expert.process(ears, yaw)
        t3 = time.perf_counter()
        if k >= 50:  # after warm-up (plans, tables, tracks confirmed)
            times["sources"] += t1 - t0
            times["synthesis"] += t2 - t1
            times["localisation+tracking"] += t3 - t2
    ms = {key: 1e3 * value / frames for key, value in times.items()}
    ms["synthesis+localisation+tracking"] = ms["synthesis"] + ms["localisation+tracking"]
    return ms


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--frames", type=int, default=3000)
    parser.add_argument("--fs", type=float, default=16000.0)
    parser.add_argument("--profile", action="store_true")
    args = parser.parse_args()
    if args.profile:
        from pyinstrument import Profiler
        profiler = Profiler()
        profiler.start()
    ms = bench(args.frames, args.fs)
    if args.profile:
        profiler.stop()
        print(profiler.output_text(unicode=True, color=False))
    print(f"fs = {args.fs:.0f} Hz, 3 broadband sources, head turning, {args.frames} frames, one core")
    for key, value in ms.items():
        print(f"  {key:34s} {value:.3f} ms / 20 ms frame")


if __name__ == "__main__":
    main()
