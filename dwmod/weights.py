"""Weighting functions (Eq. 7, Eq. 9) and the strategies that use them.

A strategy turns, for every object, its congruence state into a weight ``w(o_j)`` in
[-1, 1]; the motor stage (Eq. 10) is shared by all strategies. Strategies sit in the
registry :data:`STRATEGIES`:

``dynamic``
    The paper's dynamic weighting (Eq. 9): two symmetric sigmoids of the per-object
    time index n; an incongruent object reaches 0.98 on its 5th frame (100 ms).
``binary``
    The naive weighting of Eq. 7: +1 for incongruent objects, -1 otherwise, at once.
``reflex``
    The basic low-level turn-to reflex the paper says DWmod outperforms: +1 on the frame a
    sound starts (an object's sound activity goes from off to on), -1 otherwise. It
    ignores labels altogether.

References
----------
Cohen-Lhyver, Argentieri, Gas (2015), "Modulating the Auditory Turn-to Reflex on the Basis
of Multimodal Feedback Loops: the Dynamic Weighting Model", Eq. (7), (9), (10).
"""

from __future__ import annotations

import abc
import math
from dataclasses import dataclass

import numpy as np

#: ln(100): Eq. (9) written as logistic functions, 1/(1 + 100 e^{-2n}) = expit(2n - ln 100).
_LN100 = math.log(100.0)


def dynamic_weight(n: np.ndarray, incongruent: np.ndarray) -> np.ndarray:
    """Dynamic weight of Eq. (9).

    Parameters
    ----------
    n : np.ndarray
        Per-object time index (frames since the object's congruence state began, starting
        at 1), any shape, integer or float.
    incongruent : np.ndarray of bool
        Same shape as ``n``: whether p(c(a_j, v_j)) < K for the object.

    Returns
    -------
    np.ndarray
        ``1/(1 + 100 e^{-2n})`` where incongruent, ``1/(1 + 0.01 e^{2n}) - 1`` elsewhere;
        in [-1, 1]. Written as a numerically stable logistic, so no overflow for any n.

    References
    ----------
    Cohen-Lhyver et al. (2015), Eq. (9).
    """
    # 1/(1+100e^{-2n}) = logistic(x) with x = 2n - ln100, and the congruent branch mirrors
    # it: 1/(1+0.01e^{2n}) - 1 = -0.01e^{2n}/(1+0.01e^{2n}) = -1/(1+100e^{-2n}).
    x = 2.0 * np.asarray(n, dtype=float) - _LN100
    e = np.exp(-np.abs(x))  # in (0, 1]: no overflow for any n
    s = np.where(x >= 0.0, 1.0 / (1.0 + e), e / (1.0 + e))
    return np.where(incongruent, s, -s)


def binary_weight(incongruent: np.ndarray) -> np.ndarray:
    """Binary weight of Eq. (7): 1 where incongruent, -1 elsewhere.

    References
    ----------
    Cohen-Lhyver et al. (2015), Eq. (7).
    """
    return np.where(incongruent, 1.0, -1.0)


@dataclass(frozen=True)
class StrategyInputs:
    """What a strategy may look at, per run and object; every array ``(n_runs, n_objects)``,
    as :class:`dwmod.Observations` are.

    Attributes
    ----------
    n : np.ndarray of int
        Time index of Eq. (9): frames since the object's congruence state last began (1 on
        the first frame), 0 for objects not yet detected.
    incongruent : np.ndarray of bool
        p(c) < K (or <=, as configured), Eq. (7)-(8).
    onset : np.ndarray of bool
        The object's sound became active on this frame.
    """

    n: np.ndarray
    incongruent: np.ndarray
    onset: np.ndarray


class Strategy(abc.ABC):
    """Interface: ``weights(inputs)`` gives every object's weight in [-1, 1], in the
    shape of the inputs' arrays. An instance can be given to
    :class:`dwmod.DynamicWeighting`; a class added to :data:`STRATEGIES` under its
    ``name`` can be named wherever a strategy is (``CosimConfig.strategy``)."""

    name = "strategy"

    @abc.abstractmethod
    def weights(self, inputs: StrategyInputs) -> np.ndarray:
        """Weight of every object, the shape of ``inputs.n``, ``(n_runs, n_objects)``, in
        [-1, 1] (the model refuses any other shape or value)."""


class DynamicStrategy(Strategy):
    """Eq. (9): reaches the 0.98 motor threshold on the 5th incongruent frame.

    The sigmoid is tabulated from :func:`dynamic_weight` up to the n where it reaches 1
    in double precision; larger n reuse the last entry, so the values are those of the
    formula, bit for bit.
    """

    name = "dynamic"
    _N_MAX = 64
    _TABLE = dynamic_weight(np.arange(_N_MAX + 1), np.ones(_N_MAX + 1, dtype=bool))
    #: The table as Python floats, for the model's one-robot step.
    _TABLE_LIST = _TABLE.tolist()

    def weights(self, inputs: StrategyInputs) -> np.ndarray:
        s = self._TABLE.take(np.minimum(inputs.n, self._N_MAX))   # the method: cheaper than []
        return np.where(inputs.incongruent, s, -s)


class BinaryStrategy(Strategy):
    """Eq. (7): reacts on the first incongruent frame."""

    name = "binary"

    def weights(self, inputs: StrategyInputs) -> np.ndarray:
        return binary_weight(inputs.incongruent)


class ReflexStrategy(Strategy):
    """Turn toward every new sound onset, whatever its labels."""

    name = "reflex"

    def weights(self, inputs: StrategyInputs) -> np.ndarray:
        return np.where(inputs.onset, 1.0, -1.0)


#: Registry of weighting strategies by name.
STRATEGIES: dict[str, type[Strategy]] = {
    cls.name: cls for cls in (DynamicStrategy, BinaryStrategy, ReflexStrategy)
}


def make_strategy(name: str) -> Strategy:
    """The strategy registered as ``name``; ``ValueError`` listing the known ones otherwise."""
    try:
        return STRATEGIES[name]()
    except KeyError:
        raise ValueError(
            f"unknown strategy {name!r}; known: {', '.join(sorted(STRATEGIES))}"
        ) from None
