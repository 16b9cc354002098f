"""Eq. (7) and Eq. (9) pinned with worked numbers, and their invariants."""

import math
import warnings

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from dwmod import STRATEGIES, binary_weight, dynamic_weight, make_strategy
from dwmod.weights import DynamicStrategy, Strategy, StrategyInputs

# 1 / (1 + 100 e^{-2n}) worked by hand for n = 1..5 (the authors' code lists
# 0.069, 0.353, 0.801, 0.968, 0.9955).
WORKED = {1: 1 / (1 + 100 * math.exp(-2)), 2: 1 / (1 + 100 * math.exp(-4)),
          3: 1 / (1 + 100 * math.exp(-6)), 4: 1 / (1 + 100 * math.exp(-8)),
          5: 1 / (1 + 100 * math.exp(-10))}


def test_dynamic_weight_worked_numbers():
    n = np.arange(1, 6)
    got = dynamic_weight(n, np.ones(5, dtype=bool))
    np.testing.assert_allclose(got, [WORKED[k] for k in range(1, 6)], rtol=1e-12)
    np.testing.assert_allclose(got, [0.0688, 0.3532, 0.8014, 0.9675, 0.9955], atol=5e-5)


def test_congruent_branch_is_the_second_sigmoid_of_eq9():
    n = np.arange(0, 12)
    expected = 1.0 / (1.0 + 0.01 * np.exp(2.0 * n)) - 1.0
    np.testing.assert_allclose(dynamic_weight(n, np.zeros(12, dtype=bool)), expected,
                               rtol=1e-12, atol=1e-15)


def test_threshold_is_crossed_on_the_fifth_frame():
    w = dynamic_weight(np.arange(1, 8), np.ones(7, dtype=bool))
    first = int(np.argmax(w > 0.98)) + 1
    assert first == 5
    assert w[3] < 0.98 < w[4]


def test_binary_weight_is_eq7():
    np.testing.assert_array_equal(binary_weight(np.array([True, False])), [1.0, -1.0])


@given(st.integers(min_value=0, max_value=10**15), st.booleans())
def test_dynamic_weight_in_range_without_warnings_for_any_n(n, incongruent):
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        w = dynamic_weight(np.array([n]), np.array([incongruent]))
    assert -1.0 <= w[0] <= 1.0
    assert (w[0] > 0) == incongruent


@given(st.floats(min_value=0, max_value=1e300), st.booleans())
def test_dynamic_weight_no_overflow_for_huge_float_n(n, incongruent):
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        w = dynamic_weight(np.array([n]), np.array([incongruent]))
    assert np.isfinite(w).all() and abs(w[0]) <= 1.0


def test_tabulated_strategy_equals_the_formula_bit_for_bit():
    n = np.arange(0, 500).reshape(5, 100)
    inc = (n % 3) == 0
    got = DynamicStrategy().weights(StrategyInputs(n, inc, np.zeros_like(inc)))
    np.testing.assert_array_equal(got, dynamic_weight(n, inc))


def test_registry_and_unknown_strategy():
    assert set(STRATEGIES) == {"dynamic", "binary", "reflex"}
    with pytest.raises(ValueError, match="unknown strategy 'nope'; known: binary, dynamic, reflex"):
        make_strategy("nope")


def test_reflex_reacts_to_onsets_only():
    inputs = StrategyInputs(n=np.array([[7, 1]]), incongruent=np.array([[True, True]]),
                            onset=np.array([[False, True]]))
    np.testing.assert_array_equal(make_strategy("reflex").weights(inputs), [[-1.0, 1.0]])



class SlowDynamic(Strategy):
    """The README's example: Eq. (9) at half the pace."""

    name = "slow"

    def weights(self, inputs):
        return dynamic_weight(inputs.n / 2.0, inputs.incongruent)


def test_a_strategy_of_ones_own_runs_in_the_model():
    """As the README's "Extending" says: an instance goes to DynamicWeighting."""
    from dwmod import DynamicWeighting, Observations

    labels = np.zeros((3, 3, 2), dtype=int)
    labels[:, 0] = (1, 1)
    labels[:, 1:] = (2, 2)                     # o2, o3 share a category: o1 is rare
    obs = Observations(azimuth=np.array([[0.5, -0.5, 1.0]] * 3), labels=labels,
                       present=np.ones((3, 3), bool), active=np.ones((3, 3), bool))
    first = {}
    for name, strategy in (("dynamic", "dynamic"), ("slow", SlowDynamic())):
        model = DynamicWeighting([3, 3], n_objects=3, n_runs=3, strategy=strategy)
        orders = [model.step(obs) for _ in range(12)]
        first[name] = [bool(o.triggered[0]) for o in orders].index(True)
        assert all(o.focus.tolist() == [0, 0, 0] for o in orders[first[name]:])
    # the threshold crossed on the 5th incongruent frame, at half the pace on the 9th
    # (Eq. 9 at n = 4.5: 0.988)
    assert first == {"dynamic": 4, "slow": 8}
