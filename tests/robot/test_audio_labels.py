"""The audio-label expert and the Eq. (11) error injection both label experts share."""

import numpy as np
import pytest
from scipy import stats

from robot.audio_labels import AudioLabelConfig, AudioLabelExpert
from robot.label_errors import inject_label_errors

LABELS = ("none", "talking", "crackling", "yelling")


def expert(rate=0.0, **kw):
    return AudioLabelExpert(AudioLabelConfig(labels=LABELS, error_rate=rate, **kw))


def test_each_track_gets_the_class_of_its_source_and_silence_or_no_source_gives_none():
    frame = expert().label(["yelling", None, "crackling", "talking"],
                           np.array([True, True, False, True]), np.random.default_rng(0))
    assert frame.labels.tolist() == [3, 0, 0, 1]
    assert frame.clean_labels.tolist() == [3, 0, 0, 1]
    assert frame.sensed.tolist() == [True, False, False, True]


def test_the_injected_error_rate_matches_epsilon_within_a_99_percent_binomial_interval():
    rate, n = 0.4, 20_000
    rng = np.random.default_rng(1)
    classes = [LABELS[1 + k % 3] for k in range(n)]
    frame = expert(rate).label(classes, np.ones(n, dtype=bool), rng)
    wrong = int(np.count_nonzero(frame.labels != frame.clean_labels))
    low, high = stats.binom.interval(0.99, n, rate)
    assert low <= wrong <= high


def test_wrong_labels_are_uniform_over_the_other_labels_empty_included_chi_square():
    # Eq. (11): a wrong label is drawn uniformly from V \ {v}, ∅ included
    n_labels, true_label, n = 4, 2, 30_000
    out = inject_label_errors(np.full(n, true_label), 0.5, n_labels, np.random.default_rng(2))
    wrong = out[out != true_label]
    counts = np.bincount(wrong, minlength=n_labels)
    assert counts[true_label] == 0
    others = np.delete(counts, true_label)
    assert others.min() > 0  # ∅ (index 0) is among the wrong labels
    assert stats.chisquare(others).pvalue > 1e-3


def test_empty_labels_stay_empty_unless_corrupt_empty_is_asked_for():
    silent = [None] * 5000
    off = np.zeros(5000, dtype=bool)
    plain = expert(0.5).label(silent, off, np.random.default_rng(3))
    assert not plain.labels.any()
    corrupted = expert(0.5, corrupt_empty=True).label(silent, off, np.random.default_rng(3))
    assert 0.45 < np.mean(corrupted.labels != 0) < 0.55


def test_per_label_error_rates_apply_to_the_true_label():
    rates = (0.0, 0.0, 1.0, 0.0)  # only "crackling" is always wrong
    n = 2000
    frame = expert(rates).label(["talking", "crackling"] * (n // 2), np.ones(n, dtype=bool),
                                np.random.default_rng(4))
    assert np.all(frame.labels[0::2] == 1)
    assert np.all(frame.labels[1::2] != 2)


def test_same_seed_same_labels_and_the_stream_advances_one_draw_per_track():
    classes, on = ["talking", "yelling", "crackling"], np.ones(3, dtype=bool)
    a = [expert(0.4).label(classes, on, rng).labels for rng in [np.random.default_rng(7)] * 50]
    b = [expert(0.4).label(classes, on, rng).labels for rng in [np.random.default_rng(7)] * 50]
    assert all(np.array_equal(x, y) for x, y in zip(a, b))
    rng = np.random.default_rng(8)
    expert(0.4).label(classes, on, rng)
    reference = np.random.default_rng(8)
    reference.random(3)
    assert rng.random() == reference.random()


@pytest.mark.parametrize("rate", [-0.1, 1.5, float("nan"), "high", True])
def test_an_error_rate_outside_0_1_is_refused_naming_the_field(rate):
    with pytest.raises(ValueError, match="error_rate"):
        AudioLabelConfig(labels=LABELS, error_rate=rate)


def test_bad_labels_and_inputs_are_refused():
    with pytest.raises(ValueError, match="labels"):
        AudioLabelConfig(labels=("talking", "crackling"))  # no "none" first
    with pytest.raises(ValueError, match="source_classes"):
        expert().label(["barking"], np.ones(1, dtype=bool), np.random.default_rng(0))
    with pytest.raises(ValueError, match="sounding"):
        expert().label(["talking"], np.ones(2, dtype=bool), np.random.default_rng(0))
    with pytest.raises(ValueError, match="rng"):
        expert().label(["talking"], np.ones(1, dtype=bool), 42)
    with pytest.raises(ValueError, match="n_labels"):
        inject_label_errors(np.zeros(3, dtype=int), 0.1, 1, np.random.default_rng(0))
    with pytest.raises(ValueError, match="labels"):
        inject_label_errors(np.array([5]), 0.1, 4, np.random.default_rng(0))
