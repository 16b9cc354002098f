"""Throughput of the batched model with the label-level generator, and the wall time of
the default ``dwmod reproduce``.

Run it as ``python benchmarks/bench_model.py`` (one core: the process pins itself, and
the ``dwmod reproduce`` child it starts, to the first CPU it may use). It prints:

- object-frame updates per second of the closed label-level loop (generator → model →
  head) on the bundled fire scenario, 1000 runs in one batch, each strategy, counting
  ``n_runs × n_objects × n_frames`` per strategy; the generator's set-up (all of a run's
  draws) is included, the figures are not;
- the wall time of ``dwmod reproduce`` with its defaults (1000 runs, every strategy,
  figures included, start-up included), best of ``--repeat`` runs, output to a
  temporary folder.

Targets (issue "DWmod core…"): >= 20 million object-frame updates per second; the default
``dwmod reproduce`` under 3 s.
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time


def pin_to_one_core() -> int:
    cpu = min(os.sched_getaffinity(0))
    os.sched_setaffinity(0, {cpu})
    return cpu


def loop_throughput(runs: int, repeat: int) -> dict[str, float]:
    from sim.gepe import run_seeds, simulate
    from sim.scenario import bundled_scenario_path, load_scenario

    scenario = load_scenario(bundled_scenario_path("fire"))
    seeds = run_seeds(0, runs)
    updates = runs * scenario.n_objects * scenario.n_frames
    rates = {}
    for name in ("dynamic", "binary", "reflex"):
        best = float("inf")
        for _ in range(repeat):
            start = time.perf_counter()
            simulate(scenario, name, seeds, batch_size=runs)
            best = min(best, time.perf_counter() - start)
        rates[name] = updates / best
    return rates


def reproduce_wall_time(repeat: int) -> float:
    dwmod = shutil.which("dwmod") or ""
    command = [dwmod] if dwmod else [sys.executable, "-m", "sim.cli"]
    best = float("inf")
    for _ in range(repeat):
        with tempfile.TemporaryDirectory() as out:
            start = time.perf_counter()
            subprocess.run([*command, "reproduce", "--out", out], check=True,
                           stdout=subprocess.DEVNULL)
            best = min(best, time.perf_counter() - start)
    return best


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--runs", type=int, default=1000)
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    cpu = pin_to_one_core()
    print(f"one core (cpu {cpu}), fire scenario, {args.runs} runs per batch, best of {args.repeat}")
    for name, rate in loop_throughput(args.runs, args.repeat).items():
        print(f"  {name:<8} {rate / 1e6:6.1f} million object-frame updates/s")
    print(f"  dwmod reproduce (defaults, figures and start-up included): "
          f"{reproduce_wall_time(args.repeat):.2f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
