"""Figures of the label-level reproduction, in the style of the paper's Fig. 3-5.

Matplotlib with the Agg backend, through the object-oriented API (no pyplot state), so
figures can be drawn from worker processes and tests. Each function returns PNG bytes;
callers write them atomically.
"""

from __future__ import annotations

import io

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.ticker import FuncFormatter

from dwmod.weights import dynamic_weight
from sim.scenario import Scenario

#: Colours per strategy, as in the paper's Fig. 5 (ideal blue, binary red, dynamic green).
STRATEGY_COLOURS = {"ideal": "tab:blue", "binary": "tab:red", "dynamic": "tab:green",
                    "reflex": "tab:orange"}


def plain_log_ticks(axis) -> None:
    """Label a log-scaled matplotlib axis (``ax.yaxis``) in plain numbers (0.2, 1, 50),
    not powers of ten, the minor ticks at 2, 3 and 5 times a power of ten only."""
    axis.set_major_formatter(FuncFormatter(lambda value, _: f"{value:g}"))
    axis.set_minor_formatter(FuncFormatter(
        lambda value, _: f"{value:g}" if f"{value:.0e}"[0] in "235" else ""))


def _png(fig: Figure) -> bytes:
    FigureCanvasAgg(fig)
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=110)
    return buffer.getvalue()


def weight_sigmoids(threshold: float = 0.98, frame_s: float = 0.02, n_max: int = 10) -> bytes:
    """Fig. 3: the two sigmoids of Eq. (9) against the frame index n, dots at the frames,
    and the motor threshold with the first frame an incongruent weight passes it."""
    fig = Figure(figsize=(6.4, 3.6), layout="constrained")
    ax = fig.add_subplot()
    n = np.linspace(0.0, n_max, 400)
    frames = np.arange(0, n_max + 1)
    for incongruent, label, colour in ((True, r"incongruent: $1/(1+100\,e^{-2n})$", "tab:red"),
                                       (False, r"congruent: $1/(1+0.01\,e^{2n}) - 1$",
                                        "tab:blue")):
        ax.plot(n, dynamic_weight(n, np.full(n.shape, incongruent)), color=colour, label=label)
        ax.plot(frames, dynamic_weight(frames, np.full(frames.shape, incongruent)), "o",
                color=colour, markersize=4)
    ax.axhline(threshold, color="0.4", linestyle="--", linewidth=0.8)
    n_cross = first_crossing(threshold, n_max)
    crossed = f"crossed at n = {n_cross}" if n_cross else f"not crossed by n = {n_max}"
    ax.annotate(f"motor threshold {threshold:g} (Eq. 10): {crossed}",
                (n_max, threshold), xytext=(0, -14), textcoords="offset points",
                ha="right", fontsize=8, color="0.3")
    ax.set_xlabel(f"time index n (frames of {1000 * frame_s:g} ms)")
    ax.set_ylabel(r"$w(o_j)[n]$")
    ax.set_ylim(-1.08, 1.08)
    ax.set_title("Dynamic weighting, Eq. (9)")
    ax.legend(loc="center right", fontsize=8)
    ax.grid(alpha=0.3)
    return _png(fig)


def first_crossing(threshold: float, n_max: int) -> int | None:
    """The first frame index n in 1..n_max at which an incongruent object's weight passes
    the motor threshold (Eq. 10: w > threshold), or None."""
    frames = np.arange(1, n_max + 1)
    above = np.flatnonzero(dynamic_weight(frames, np.ones(frames.shape, dtype=bool)) > threshold)
    return int(frames[above[0]]) if above.size else None


def object_timeline(scenario: Scenario) -> bytes:
    """Fig. 4 style: every object's presence with its labels over time, per modality,
    and the ideal attention schedule beneath."""
    M = scenario.n_modalities
    fig = Figure(figsize=(10, 1.0 + 0.9 * (scenario.n_objects + 1)), layout="constrained")
    ax = fig.add_subplot()
    cmap = {}
    palette = ["#4c72b0", "#dd8452", "#c44e52", "#55a868", "#8172b3", "#937860",
               "#da8bc3", "#8c8c8c", "#ccb974", "#64b5cd"]
    T = scenario.n_frames
    height = 0.8 / M
    for row, obj in enumerate(scenario.objects):
        y0 = scenario.n_objects - row
        for m, modality in enumerate(scenario.modalities):
            track = obj.labels[m]
            edges = np.flatnonzero(np.diff(track, prepend=-1, append=-1) != 0)
            for start, end in zip(edges[:-1], edges[1:]):
                label = int(track[start])
                if label == 0:
                    continue
                key = (modality.name, label)
                colour = cmap.setdefault(key, palette[len(cmap) % len(palette)])
                y = y0 + 0.4 - (m + 1) * height
                ax.broken_barh([(start, end - start)], (y, height * 0.92), color=colour)
                if end - start > T * 0.04:
                    ax.text((start + end) / 2, y + height * 0.45, modality.labels[label],
                            ha="center", va="center", fontsize=7, color="white")
        ax.broken_barh([(obj.present[0], obj.present[1] - obj.present[0])],
                       (y0 - 0.42, 0.84), facecolor="none", edgecolor="0.3", linewidth=0.8)
    ideal = scenario.ideal_focus
    edges = np.flatnonzero(np.diff(ideal, prepend=-2, append=-2) != 0)
    for start, end in zip(edges[:-1], edges[1:]):
        target = int(ideal[start])
        name = "rest" if target < 0 else f"o{scenario.objects[target].id}"
        ax.broken_barh([(start, end - start)], (-0.4, 0.8),
                       color="0.85" if target < 0 else STRATEGY_COLOURS["ideal"], alpha=0.8)
        ax.text((start + end) / 2, 0, name, ha="center", va="center", fontsize=8)
    ticks = [scenario.n_objects - r for r in range(scenario.n_objects)] + [0]
    names = [f"o{o.id} {o.name}" for o in scenario.objects] + ["ideal focus"]
    ax.set_yticks(ticks, names, fontsize=8)
    ax.set_xlim(0, T)
    ax.set_xlabel(f"frame n ({scenario.frame_s * 1000:g} ms each)")
    modality_names = " / ".join(m.name for m in scenario.modalities)
    ax.set_title(f"Scenario '{scenario.name}': objects and their labels "
                 f"(bars top to bottom: {modality_names}), without errors")
    ax.grid(axis="x", alpha=0.3)
    return _png(fig)


def _focus_figure(scenario: Scenario, curves: dict[str, np.ndarray], title: str,
                  ylabel: str, none_label: str) -> bytes:
    """The ideal schedule's object number over frames, dashed, and one curve per entry of
    ``curves`` (name → mean object number per frame, 0 for none)."""
    ids = np.array([0] + [o.id for o in scenario.objects])
    fig = Figure(figsize=(10, 4.2), layout="constrained")
    ax = fig.add_subplot()
    frames = np.arange(scenario.n_frames)
    ax.plot(frames, ids[scenario.ideal_focus + 1], "--", color=STRATEGY_COLOURS["ideal"],
            linewidth=2, label="ideal")
    for name, mean in curves.items():
        ax.plot(frames[:mean.size], mean, color=STRATEGY_COLOURS.get(name.split()[0]),
                linewidth=1.2, label=name)
    ax.set_yticks(ids, [none_label] + [f"o{i}" for i in ids[1:]])
    ax.set_xlabel(f"frame n ({scenario.frame_s * 1000:g} ms each)")
    ax.set_ylabel(ylabel)
    ax.set_xlim(0, scenario.n_frames)
    ax.set_title(title)
    ax.legend(loc="upper left", fontsize=8)
    ax.grid(alpha=0.3)
    return _png(fig)


def mean_focus(scenario: Scenario, focus: dict[str, np.ndarray], runs: int,
               error_rate_text: str) -> bytes:
    """Fig. 5 style: the mean focused object number (0 = rest) over runs, per strategy.

    ``focus`` maps a strategy to its object indices (-1 rest), ``(n_runs, n_frames)``.
    """
    ids = np.array([0] + [o.id for o in scenario.objects])
    curves = {name: ids[values.astype(np.int64) + 1].mean(axis=0) for name, values in focus.items()}
    return _focus_figure(scenario, curves, f"Mean focused object over {runs} runs, {error_rate_text}",
                         "focused object (mean over runs)", "rest")


def moves_versus_error_rate(rates: np.ndarray, stats: dict[str, dict[str, list]],
                            ideal_moves: int) -> bytes:
    """Head movements against the error rate: the mean over runs, and the band from the
    10th to the 90th percentile of the runs (the counts are skewed: at ε = 0.1 most
    binary-weighting runs make the ideal number and a few make dozens, so a mean ± sd band
    would reach below zero)."""
    fig = Figure(figsize=(6.4, 4.0), layout="constrained")
    ax = fig.add_subplot()
    for name, values in stats.items():
        colour = STRATEGY_COLOURS.get(name)
        ax.plot(rates, values["mean_moves"], "o-", color=colour, label=name)
        ax.fill_between(rates, values["moves_p10"], values["moves_p90"], color=colour,
                        alpha=0.15, linewidth=0)
    ax.axhline(ideal_moves, color="black", linestyle=(0, (4, 3)), linewidth=1.2, zorder=3,
               label=f"ideal ({ideal_moves})")
    ax.set_yscale("log")
    plain_log_ticks(ax.yaxis)
    ax.set_xlabel("error rate ε of both experts")
    ax.set_ylabel("head movements per run")
    ax.set_title("Head movements versus classification error rate\n"
                 "line: mean over runs; band: 10th to 90th percentile", fontsize=10)
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3, which="both")
    return _png(fig)


def head_yaw_over_truth(scenario: Scenario, run, strategy: str) -> bytes:
    """Co-simulation, one run: the head's yaw and DWmod's order over the objects' true
    azimuths (which move for walking bodies), with the ideal target shaded."""
    fig = Figure(figsize=(10, 4.2), layout="constrained")
    ax = fig.add_subplot()
    T = run.yaw.size
    t = np.arange(T) * scenario.frame_s
    for k, obj in enumerate(scenario.objects):
        ax.plot(t, np.degrees(run.true_azimuth[:, k]), linewidth=6, alpha=0.25,
                label=f"o{obj.id} {obj.name} (true)")
    ax.plot(t, np.degrees(run.motor), color="0.3", linewidth=0.8, linestyle="--",
            label="motor order θ_m")
    ax.plot(t, np.degrees(run.yaw), color="black", linewidth=1.4, label="head yaw")
    ax.set_xlim(0, T * scenario.frame_s)
    ax.set_ylim(-180, 180)
    ax.set_yticks(range(-180, 181, 45))
    ax.set_xlabel("time (s)")
    ax.set_ylabel("world azimuth (deg, +left)")
    ax.set_title(f"Co-simulation, {strategy}: head yaw over the objects' true azimuths (run 0)")
    ax.legend(loc="lower left", fontsize=7, ncol=3)
    ax.grid(alpha=0.3)
    return _png(fig)


def cosim_focus(scenario: Scenario, runs_by_strategy: dict) -> bytes:
    """Co-simulation: the mean focused object number (0 = none) over runs, per strategy,
    beside the ideal schedule (Fig. 5 style)."""
    curves = {}
    for name, runs in runs_by_strategy.items():
        if runs:
            count = f"{len(runs)} run" + ("s" if len(runs) > 1 else "")
            # each frame's mean over the runs that reached it (interrupted ones are shorter)
            padded = np.full((len(runs), max(r.focus_object.size for r in runs)), np.nan)
            for row, r in zip(padded, runs):
                row[:r.focus_object.size] = r.focus_object
            curves[f"{name} ({count})"] = np.nanmean(padded, axis=0)
    return _focus_figure(scenario, curves, "Co-simulation: focused object over time",
                         "object behind the focused track (mean)", "none")
