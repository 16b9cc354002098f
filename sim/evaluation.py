"""Attention metrics against a scenario's ideal schedule.

- **head movements**: changes of the motor order's target (another object, or the rest
  position), counted per run (:func:`sim.scenario.count_moves`);
- **on-target fraction**: the fraction of frames on which the head faces the ideal
  target, i.e. its yaw is within ``tolerance`` of the target's azimuth (the rest azimuth
  where the ideal is to rest);
- **latency**: for each event of the ideal schedule (a frame where its target becomes an
  object), the frames from the event's onset to the first frame the head faces it, within
  that segment of the schedule; events never faced count as misses;
- **intervals**: the Wilson score interval of a rate measured over runs
  (:func:`proportion_interval`), for the co-simulation's fire turns and the
  localisation suite's front/back confusions.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from sim.scenario import Scenario, count_moves

#: Default on-target tolerance, radians: half the 10° separating the closest objects one
#: would want to tell apart.
ON_TARGET_TOLERANCE = math.radians(5.0)


@dataclass(frozen=True)
class Events:
    """Onsets of the ideal schedule's targets: frame, segment end, object index."""

    onset: np.ndarray
    end: np.ndarray
    target: np.ndarray


def ideal_events(ideal_focus: np.ndarray) -> Events:
    """The segments of an ideal schedule whose target is an object."""
    focus = np.asarray(ideal_focus)
    change = np.flatnonzero(np.diff(focus, prepend=-1) != 0)
    ends = np.append(change[1:], focus.size)
    keep = focus[change] >= 0
    return Events(onset=change[keep], end=ends[keep], target=focus[change][keep])


def facing_ideal(scenario: Scenario, yaw: np.ndarray,
                 tolerance: float = ON_TARGET_TOLERANCE) -> np.ndarray:
    """Whether the head faces the ideal target, ``(n_runs, n_frames)`` bool.

    Parameters
    ----------
    yaw : np.ndarray
        Head yaw, world radians, ``(n_runs, n_frames)``.
    """
    target = scenario.order_azimuth(scenario.ideal_focus)
    # |wrap(yaw - θ)| <= tol  ⇔  cos(yaw - θ) >= cos(tol), for tol <= π
    return np.cos(np.asarray(yaw, dtype=float) - target) >= np.cos(tolerance) - 1e-12


def latencies(scenario: Scenario, facing: np.ndarray) -> np.ndarray:
    """Frames from each ideal event's onset to facing it, ``(n_runs, n_events)`` float,
    NaN where the head never faced the target during the event's segment."""
    events = ideal_events(scenario.ideal_focus)
    out = np.full((facing.shape[0], events.onset.size), np.nan)
    for k, (onset, end) in enumerate(zip(events.onset, events.end)):
        window = facing[:, onset:end]
        hit = window.any(axis=1)
        out[hit, k] = np.argmax(window[hit], axis=1)
    return out


def summarise(scenario: Scenario, focus: np.ndarray, yaw: np.ndarray,
              tolerance: float = ON_TARGET_TOLERANCE) -> dict:
    """Per-strategy statistics of a batch of runs.

    Variances are population variances (``ddof=0``) over runs, as the paper reports.

    Returns
    -------
    dict
        ``mean_moves``, ``var_moves``, ``on_target_fraction``, ``latency_frames_mean``,
        ``latency_s_mean``, ``missed_event_fraction``.
    """
    moves = count_moves(focus)
    facing = facing_ideal(scenario, yaw, tolerance)
    lat = latencies(scenario, facing)
    hits = lat[np.isfinite(lat)]
    mean_latency = float(hits.mean()) if hits.size else float("nan")
    return {
        "mean_moves": float(np.mean(moves)),
        "var_moves": float(np.var(moves)),
        "on_target_fraction": float(facing.mean()),
        "latency_frames_mean": mean_latency,
        "latency_s_mean": mean_latency * scenario.frame_s,
        "missed_event_fraction": float(np.mean(~np.isfinite(lat))) if lat.size else 0.0,
    }


def proportion_interval(successes: int, trials: int, confidence: float = 0.95) -> list[float]:
    """Wilson score interval of a rate, ``[low, high]``: how far a rate measured on a few
    dozen runs can be from the rate itself (38 of 50 gives 0.63-0.86)."""
    from scipy.stats import binomtest

    ci = binomtest(int(successes), int(trials)).proportion_ci(confidence, method="wilson")
    return [float(ci.low), float(ci.high)]
