"""Small validation helpers shared by the robot's configurations (and by :mod:`sim`)."""

from __future__ import annotations

import numpy as np


def is_number(value) -> bool:
    """Whether ``value`` is a real number (int or float, numpy's included), not a bool."""
    return not isinstance(value, (bool, np.bool_)) and isinstance(
        value, (int, float, np.integer, np.floating))


def is_integer(value) -> bool:
    """Whether ``value`` is an integer (int or numpy's), not a bool."""
    return not isinstance(value, bool) and isinstance(value, (int, np.integer))


def all_finite(array: np.ndarray) -> bool:
    """Whether every element of ``array`` is finite (the ufunc reductions themselves:
    ``np.all`` and ``ndarray.all`` add Python-level wrappers, microseconds in a loop)."""
    return bool(np.logical_and.reduce(np.isfinite(array), axis=None))
