"""Instructions per frame of the closed-loop co-simulation, counted by valgrind.

Run it as ``python benchmarks/count_instructions.py [--camera-every K] [--frames N]``
(valgrind must be on the PATH). It runs the three seeded runs that ``bench_cosim.py``
times (the children of seed 0, fire scenario, ε = 0.4, 16 kHz, 160×120 camera) under
``valgrind --tool=cachegrind``, once for ``--frames`` frames and once with none, and
prints the difference per frame: the loop's instructions, construction excluded.

The count does not depend on what else the machine is doing, where a wall-clock
benchmark on a shared machine can vary by half from run to run; it is the measure to
compare two versions of the code by. Python's string hashing is fixed
(``PYTHONHASHSEED=0``), and the thread pools of the BLAS and OpenCV builds are held to
one thread from the process's start: ``threadpool_limits`` reaches only the libraries
loaded before it, and the worker threads of those loaded after (scipy's and OpenCV's
OpenBLAS) wait by spinning for as long as the machine's load makes them, which valgrind
counts (the count of construction alone varied by up to 150 million instructions, 2 %,
from one count of the same code to the next; a few percent of a short count's frames).
So two counts of the same code agree to about 0.1 %. Each count takes about 5–10 minutes
for the whole scenario (2000 frames), since valgrind runs the code some 50 times slower.
"""

from __future__ import annotations

import argparse
import os
import re
import shutil
import subprocess
import sys

_REFS = re.compile(r"I\s+refs:\s+([\d,]+)")


def run_loop(camera_every: int, frames: int) -> None:
    """The loop alone: three seeded runs of ``frames`` frames, one thread."""
    import numpy as np
    from threadpoolctl import threadpool_limits

    threadpool_limits(limits=1)  # as dwmod cosim runs its loops
    from sim.cosim import CosimConfig, CoSimulation
    from sim.scenario import bundled_scenario_path, load_scenario

    scenario = load_scenario(bundled_scenario_path("fire"))
    for seed in np.random.SeedSequence(0).spawn(3):
        sim = CoSimulation(scenario, CosimConfig(error_rate=0.4, camera_every=camera_every),
                           seed)
        for _ in range(frames):
            sim.step()
        sim.close()


def count(camera_every: int, frames: int) -> int:
    """Instructions valgrind counts for a whole process running ``run_loop``."""
    command = ["valgrind", "--tool=cachegrind", "--cache-sim=no",
               "--cachegrind-out-file=/dev/null", sys.executable, __file__,
               "--camera-every", str(camera_every), "--frames", str(frames), "--inner"]
    # one thread in every pool from the process's start (see the module docstring)
    env = {**os.environ, "PYTHONHASHSEED": "0", "OPENBLAS_NUM_THREADS": "1",
           "OMP_NUM_THREADS": "1", "OPENCV_FOR_THREADS_NUM": "1"}
    done = subprocess.run(command, capture_output=True, text=True, env=env, check=False)
    found = _REFS.search(done.stderr)
    if done.returncode != 0 or found is None:
        raise RuntimeError(f"valgrind failed (exit {done.returncode}):\n{done.stderr[-2000:]}")
    return int(found.group(1).replace(",", ""))


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--camera-every", type=int, default=5,
                        help="render every K-th frame (5: 10 Hz; 1: every frame)")
    parser.add_argument("--frames", type=int, default=2000,
                        help="frames per run (2000: the whole scenario)")
    parser.add_argument("--inner", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.inner:  # the process valgrind counts (0 frames: construction only)
        run_loop(args.camera_every, args.frames)
        return 0
    if args.camera_every < 1 or args.frames < 1:
        parser.error("--camera-every and --frames must be at least 1")
    if shutil.which("valgrind") is None:
        print("count_instructions.py: valgrind is not on the PATH", file=sys.stderr)
        return 1
    loop = count(args.camera_every, args.frames) - count(args.camera_every, 0)
    per_frame = loop / (3 * args.frames)
    print(f"camera every {args.camera_every} frame(s), 3 runs of {args.frames} frames: "
          f"{per_frame / 1e6:.3f} million instructions per frame")
    return 0


if __name__ == "__main__":
    sys.exit(main())
