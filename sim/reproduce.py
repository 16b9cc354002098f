"""``dwmod reproduce``: the paper's label-level evaluation (§IV-B) of the weighting strategies.

Runs the scenario ``--runs`` times per strategy on the same seeded classification errors,
prints one table (head movements beside the paper's figures, time on target, latency)
and writes, atomically, to ``--out``:

- ``results.json``: settings, the model's options, ideal and per-strategy statistics
  (variances are population variances over runs, as the paper's);
- ``moves.csv``: head movements of every run and strategy;
- ``fig3_weights.png``, ``fig4_timeline.png``, ``fig5_mean_focus.png``;
- with ``--sweep``: ``sweep_moves_vs_error_rate.png`` and the sweep in ``results.json``.
"""

from __future__ import annotations

import csv
import io
import math
import sys
from dataclasses import asdict, fields

import numpy as np

from dwmod import ModelConfig, __version__
from sim.errors import InputError
from sim.options import option_type, parse_pairs
from sim.outputs import (
    OutputDir,
    atomic_write_bytes,
    atomic_write_json,
    atomic_write_text,
    check_writable,
)
from sim.plugins import add_plugin_argument, load_plugins
from sim.scenario import Scenario, bundled_scenario_path, count_moves, load_scenario

#: The paper's figures for Scenario 2 at ε = 40 %, 1000 runs (§IV-B).
PAPER = {"ideal_moves": 6, "binary": {"mean_moves": 10.3, "var_moves": 4.69},
         "dynamic": {"mean_moves": 6.1, "var_moves": 0.23}}
#: The strategies run by default, in the order of the table.
DEFAULT_STRATEGIES = ("binary", "dynamic", "reflex")
SWEEP_RATES = np.round(np.arange(0.0, 0.61, 0.1), 2)
#: Every file ``dwmod reproduce`` may write in its output folder (the last with --sweep).
PRODUCTS = ("results.json", "moves.csv", "fig3_weights.png", "fig4_timeline.png",
            "fig5_mean_focus.png", "sweep_moves_vs_error_rate.png")


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "reproduce", help="the paper's label-level evaluation of the weighting strategies",
        description=__doc__.split("\n\n")[0])
    parser.add_argument("--scenario", default=None, metavar="FILE",
                        help="scenario YAML (default: the bundled fire scenario, "
                             "data/scenarios/fire.yaml)")
    parser.add_argument("--strategy", default=",".join(DEFAULT_STRATEGIES),
                        help="comma-separated strategies, any registered in "
                             "dwmod.STRATEGIES (binary,dynamic,reflex)")
    add_plugin_argument(parser)
    parser.add_argument("--runs", type=int, default=1000, help="runs per strategy (1000)")
    parser.add_argument("--error-rate", type=float, default=None, metavar="E",
                        help="set every expert's error rate to E in [0, 1] "
                             "(default: the scenario's own, 0.4 for fire)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the runs (0)")
    parser.add_argument("--out", default="runs/reproduce", metavar="DIR",
                        help="output folder (runs/reproduce)")
    parser.add_argument("--sweep", action="store_true",
                        help="also sweep the error rate from 0 to 0.6")
    parser.add_argument("--set", action="append", default=[], metavar="OPTION=VALUE",
                        dest="options", help="a model option, e.g. --set idle=rest; "
                        "see `dwmod reproduce --help-options`")
    parser.add_argument("--help-options", action="store_true",
                        help="list the model options and exit")
    parser.add_argument("--batch-size", type=int, default=1000,
                        help="runs computed together; changes speed only (1000)")
    parser.set_defaults(func=run)


def parse_strategies(text: str) -> list[str]:
    """``"dynamic,binary"`` → ``["dynamic", "binary"]``, each registered in
    :data:`dwmod.STRATEGIES` and given once (``--strategy`` of ``reproduce`` and ``cosim``)."""
    from dwmod import STRATEGIES

    strategies = [s.strip() for s in text.split(",") if s.strip()]
    unknown = [s for s in strategies if s not in STRATEGIES]
    if not strategies or unknown:
        raise InputError("command line", "--strategy",
                         f"unknown strategy {unknown[0] if unknown else text!r}; "
                         f"known: {', '.join(STRATEGIES)}")
    repeated = [s for k, s in enumerate(strategies) if s in strategies[:k]]
    if repeated:
        raise InputError("command line", "--strategy", f"strategy {repeated[0]!r} given twice")
    return strategies


def parse_options(pairs: list[str]) -> ModelConfig:
    """``["idle=rest", "window_frames=20"]`` → a validated :class:`ModelConfig`
    (:func:`sim.options.parse_pairs`).

    ``pool_similar=true`` is refused: it pools the counts of *past* environments, and a
    scenario is one environment (``DynamicWeighting.switch_environment`` is the API's), so
    the commands would record it and run as without it."""
    config = parse_pairs(pairs, ModelConfig, "--set", noun="model option")
    if config.pool_similar:
        raise InputError("command line", "--set pool_similar",
                         "has no effect here: it pools the counts of past environments, and "
                         "a scenario is one environment (in Python, "
                         "DynamicWeighting.switch_environment starts a new one)")
    return config


def options_help() -> str:
    lines = ["Model options (dwmod reproduce --set OPTION=VALUE):"]
    choices = ModelConfig.choices()
    width = max(len(f.name) for f in fields(ModelConfig)) + 1
    for f in fields(ModelConfig):
        parsed = option_type(ModelConfig, f.name)
        if f.name in choices:
            allowed = " | ".join(choices[f.name])
        elif parsed is None:
            allowed = "(not settable from the command line)"
        else:
            allowed = parsed[0].__name__ + (" | none" if parsed[1] else "")
        lines.append(f"  {f.name:<{width}} default {f.default!s:<12} {allowed}")
    lines.append("Each option is documented, with the reason for its default, in "
                 "dwmod/config.py (ModelConfig).")
    return "\n".join(lines)


def _validate(args) -> tuple[Scenario, ModelConfig, list[str]]:
    if isinstance(args.runs, bool) or args.runs < 1:
        raise InputError("command line", "--runs", f"must be >= 1, got {args.runs}")
    if args.batch_size < 1:
        raise InputError("command line", "--batch-size", f"must be >= 1, got {args.batch_size}")
    if args.seed < 0:
        raise InputError("command line", "--seed", f"must be >= 0, got {args.seed}")
    if args.error_rate is not None and not (0.0 <= args.error_rate <= 1.0):
        raise InputError("command line", "--error-rate",
                         f"must be in [0, 1], got {args.error_rate:g}")
    load_plugins(args.plugins)
    strategies = parse_strategies(args.strategy)
    config = parse_options(args.options)
    scenario = load_scenario(args.scenario or bundled_scenario_path("fire"))
    if args.error_rate is not None:
        scenario = scenario.with_error_rate(args.error_rate)
    check_writable(args.out, files=PRODUCTS)
    return scenario, config, strategies


def is_papers_scenario(scenario: Scenario) -> bool:
    """Whether ``scenario`` is the paper's Scenario 2 (the bundled fire scenario) at the
    label level, whatever its name, file or error rates: the same frames, field of view,
    head, modalities, objects (azimuth, presence, labels) and ideal schedule."""
    paper = load_scenario(bundled_scenario_path("fire"))
    keys = ("frame_s", "n_frames", "field_of_view", "rest_azimuth", "max_speed", "modalities")
    if any(getattr(scenario, k) != getattr(paper, k) for k in keys) \
            or scenario.n_objects != paper.n_objects \
            or not np.array_equal(scenario.ideal_focus, paper.ideal_focus):
        return False
    return all(a.azimuth == b.azimuth and a.present == b.present
               and len(a.labels) == len(b.labels)
               and all(np.array_equal(x, y) for x, y in zip(a.labels, b.labels))
               for a, b in zip(scenario.objects, paper.objects))


def _run_strategies(scenario, config, strategies, seeds, batch_size, progress):
    from sim.evaluation import summarise
    from sim.gepe import simulate

    runs = simulate(scenario, strategies, seeds, config=config,
                    batch_size=batch_size, progress=progress)
    stats = {name: summarise(scenario, run.focus, run.yaw) for name, run in runs.items()}
    return runs, stats


def run(args) -> int:
    if args.help_options:
        print(options_help())
        return 0
    scenario, config, strategies = _validate(args)
    from tqdm import tqdm

    from sim import figures
    from sim.gepe import run_seeds

    seeds = run_seeds(args.seed, args.runs)
    sweep_rates = SWEEP_RATES if args.sweep else np.array([])
    total = scenario.n_frames * args.runs * len(strategies) * (1 + sweep_rates.size)
    with tqdm(total=total, unit="frame", unit_scale=True, file=sys.stderr, leave=False,
              disable=None, desc="dwmod reproduce") as bar:
        runs, stats = _run_strategies(scenario, config, strategies, seeds, args.batch_size,
                                      bar.update)
        sweep = {name: {"mean_moves": [], "var_moves": [], "on_target_fraction": [],
                        "moves_p10": [], "moves_p90": []}
                 for name in strategies}
        for rate in sweep_rates:
            swept_runs, swept = _run_strategies(scenario.with_error_rate(float(rate)), config,
                                                strategies, seeds, args.batch_size, bar.update)
            for name in strategies:
                for key in ("mean_moves", "var_moves", "on_target_fraction"):
                    sweep[name][key].append(swept[name][key])
                low, high = np.percentile(count_moves(swept_runs[name].focus), [10, 90])
                sweep[name]["moves_p10"].append(float(low))
                sweep[name]["moves_p90"].append(float(high))

    error_rate = scenario.single_error_rate()
    if error_rate is None:
        error_rate = "per object or label"
    results = {
        "dwmod_version": __version__,
        "scenario": scenario.name,
        "scenario_file": scenario.source,
        "runs": args.runs,
        "error_rate": error_rate,
        "seed": args.seed,
        "ideal_moves": scenario.ideal_moves,
        "variance": "population (ddof=0) over runs",
        "model": asdict(config),
        "strategies": stats,
        # the paper's figures are for its Scenario 2 (the bundled fire scenario) at ε = 0.4
        "paper": PAPER if error_rate == 0.4 and is_papers_scenario(scenario) else None,
    }
    if args.sweep:
        results["sweep"] = {"error_rates": sweep_rates.tolist(), "strategies": sweep}

    rate_text = (f"ε = {error_rate:g}" if isinstance(error_rate, float)
                 else "error rates per object or label")
    moves = {name: count_moves(run.focus) for name, run in runs.items()}
    csv_text = io.StringIO()
    writer = csv.writer(csv_text, lineterminator="\n")
    writer.writerow(["run", *strategies])
    for r in range(args.runs):
        writer.writerow([r, *(int(moves[name][r]) for name in strategies)])

    with OutputDir(args.out, products=PRODUCTS) as out:
        atomic_write_json(out.path("results.json"), results)
        atomic_write_text(out.path("moves.csv"), csv_text.getvalue())
        atomic_write_bytes(out.path("fig3_weights.png"),
                           figures.weight_sigmoids(config.threshold, scenario.frame_s))
        atomic_write_bytes(out.path("fig4_timeline.png"), figures.object_timeline(scenario))
        # As in the paper's Fig. 5, without the reflex, which turns to every onset (unless
        # it is the only strategy run).
        shown = [name for name in strategies if name != "reflex"] or strategies
        atomic_write_bytes(out.path("fig5_mean_focus.png"), figures.mean_focus(
            scenario, {name: runs[name].focus for name in shown}, args.runs, rate_text))
        if args.sweep:
            atomic_write_bytes(out.path("sweep_moves_vs_error_rate.png"),
                               figures.moves_versus_error_rate(sweep_rates, sweep,
                                                               scenario.ideal_moves))
    print(format_table(results, rate_text))
    return 0


def format_table(results: dict, rate_text: str) -> str:
    """The printed table: ideal and per-strategy head movements beside the paper's."""
    def fmt(value, spec):
        return "-" if value is None or (isinstance(value, float) and math.isnan(value)) \
            else format(value, spec)

    paper_figures = results["paper"] or {}
    lines = [f"Scenario '{results['scenario']}', {results['runs']} runs, {rate_text}, "
             f"seed {results['seed']}",
             f"{'':<9}{'head movements':>22}{'paper':>16}{'on target':>11}{'latency':>10}"
             f"{'missed':>9}",
             f"{'':<9}{'mean':>11}{'variance':>11}{'mean':>8}{'var':>8}{'fraction':>11}"
             f"{'s':>10}{'events':>9}",
             f"{'ideal':<9}{results['ideal_moves']:>11d}{0:>11.2f}"
             f"{fmt(paper_figures.get('ideal_moves'), 'd'):>8}{'':>8}{1.0:>11.3f}{'':>10}"
             f"{'':>9}"]
    for name, s in results["strategies"].items():
        paper = paper_figures.get(name, {})
        lines.append(f"{name:<9}{s['mean_moves']:>11.2f}{s['var_moves']:>11.2f}"
                     f"{fmt(paper.get('mean_moves'), '.1f'):>8}"
                     f"{fmt(paper.get('var_moves'), '.2f'):>8}"
                     f"{s['on_target_fraction']:>11.3f}{fmt(s['latency_s_mean'], '.3f'):>10}"
                     f"{fmt(s['missed_event_fraction'], '.3f'):>9}")
    lines.append("variance: population, over runs; latency: from an event of the ideal "
                 "schedule to facing it (events never faced are left out: missed events, "
                 "the share of them)")
    return "\n".join(lines)
