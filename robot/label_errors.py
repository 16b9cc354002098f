"""What the two label experts share: their output (:class:`LabelFrame`), the label sets,
and their classification errors as the paper models them (Eq. 11).

Both label experts (:mod:`robot.vision`, :mod:`robot.audio_labels`) first compute the
label they would give without error, then pass it through :func:`inject_label_errors`:
with probability ε the label is replaced by a wrong one, drawn uniformly from the *other*
labels of the modality's set, the empty label ∅ (index 0) included, as the paper's 𝒜 and
𝒱 include ∅ (Eq. 12). By default an expert with no input (its error-free output is ∅: the
object out of view, hidden, or silent) reports ∅ without error, as the label-level
generator :mod:`sim.gepe` does by default (``corrupt_empty=False``); with
``corrupt_empty=True`` Eq. (11) applies to ∅ too.

The arithmetic is the generator's: one uniform ``u`` per label; the label is wrong when
``u < ε``, and then ``u / ε`` (uniform on [0, 1) given ``u < ε``) picks one of the
``|L| - 1`` others, so both simulators err alike for the same draws.

References
----------
.. [1] B. Cohen-Lhyver, S. Argentieri, B. Gas, "Modulating the Auditory Turn-to Reflex on
   the Basis of Multimodal Feedback Loops: the Dynamic Weighting Model," IEEE ROBIO 2015,
   §IV-A, Eq. (11): p(a = a_j) = 1 − ε_j^(a), p(v = v_j) = 1 − ε_j^(v).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np

#: Name of the empty label ∅, index 0 of every label set (as in the scenario files).
EMPTY_LABEL = "none"


@dataclass(frozen=True)
class LabelFrame:
    """One expert's labels for one frame, one entry per track.

    Attributes
    ----------
    labels : np.ndarray
        Output label index into the modality's label tuple (0 = ∅), errors included,
        shape ``(n_tracks,)``, int64.
    clean_labels : np.ndarray
        The label the expert would give without injected errors, ``(n_tracks,)``, int64.
    sensed : np.ndarray
        Whether the expert had an input for the track (a sounding source; a detection in
        the image), ``(n_tracks,)``, bool. For :class:`dwmod.Observations.sensed`.
    """

    labels: np.ndarray
    clean_labels: np.ndarray
    sensed: np.ndarray


def check_label_set(labels: Sequence[str], name: str = "labels") -> tuple[str, ...]:
    """Validate a modality's label tuple: distinct strings, ``labels[0] == "none"``,
    at least one label besides ∅."""
    labels = tuple(labels)
    if len(labels) < 2 or labels[0] != EMPTY_LABEL or not all(isinstance(x, str) for x in labels):
        raise ValueError(f"{name} must be a tuple of label names starting with {EMPTY_LABEL!r} "
                         f"(the empty label) and with at least one other, got {labels!r}")
    if len(set(labels)) != len(labels):
        raise ValueError(f"{name} must be distinct, got {labels!r}")
    return labels


def check_error_rate(error_rate, name: str = "error_rate", n_labels: int | None = None) -> np.ndarray:
    """Validate ε: a number, or one per true label (shape ``(n_labels,)``), each in [0, 1].

    Returns
    -------
    np.ndarray
        ε as float64, shape ``()`` or ``(n_labels,)``.

    Raises
    ------
    ValueError
        Naming ``name`` and the allowed range.
    """
    if isinstance(error_rate, (bool, np.bool_)):
        raise ValueError(f"{name} must be a number in [0, 1], got {error_rate!r}")
    try:
        rate = np.asarray(error_rate, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a number in [0, 1], got {error_rate!r}") from None
    if rate.ndim > 1 or (rate.ndim == 1 and n_labels is not None and rate.shape != (n_labels,)):
        raise ValueError(f"{name} must be a number or one number per label "
                         f"(shape ({n_labels},)), got shape {rate.shape}")
    if not np.all(np.isfinite(rate)) or np.any((rate < 0.0) | (rate > 1.0)):
        raise ValueError(f"{name} must be in [0, 1] (a probability), got {error_rate!r}")
    return rate


def inject_label_errors(labels, error_rate, n_labels: int, rng: np.random.Generator, *,
                        corrupt_empty: bool = False) -> np.ndarray:
    """Replace each label by a wrong one with probability ε (Eq. 11).

    Parameters
    ----------
    labels : array_like of int
        Error-free label indices into the modality's label set, any shape; 0 is ∅.
    error_rate : float or array_like
        ε in [0, 1]: one number, or one per true label, shape ``(n_labels,)``.
    n_labels : int
        Size of the label set, ∅ included (at least 2).
    rng : np.random.Generator
        Draws one uniform per label (always, whatever ε, so the stream advances by
        ``labels.size`` draws per call).
    corrupt_empty : bool
        Whether a ∅ label may be replaced too (default: ∅ stays ∅).

    Returns
    -------
    np.ndarray
        Label indices, same shape as ``labels``, int64. A replaced label is uniform over
        the ``n_labels - 1`` labels other than the true one, ∅ included.

    Raises
    ------
    ValueError
        When ``n_labels < 2``, a label is outside ``[0, n_labels)``, ε is outside [0, 1],
        or ``rng`` is not a ``np.random.Generator``.

    References
    ----------
    Cohen-Lhyver et al. (2015), Eq. (11): p(v = v_j) = 1 − ε_j^(v).
    """
    if isinstance(n_labels, bool) or not isinstance(n_labels, (int, np.integer)) or n_labels < 2:
        raise ValueError(f"n_labels must be an integer >= 2 (∅ and at least one label), "
                         f"got {n_labels!r}")
    if not isinstance(rng, np.random.Generator):
        raise ValueError(f"rng must be a numpy.random.Generator, got {type(rng).__name__}")
    true = np.asarray(labels)
    if true.size and (not np.issubdtype(true.dtype, np.integer)
                      or true.min() < 0 or true.max() >= n_labels):
        raise ValueError(f"labels must be integers in [0, {n_labels}), got {labels!r}")
    true = true.astype(np.int64)
    rate = check_error_rate(error_rate, "error_rate", int(n_labels))
    return corrupt(true, rate, int(n_labels), rng, corrupt_empty)


def corrupt(true: np.ndarray, rate: np.ndarray, n_labels: int, rng: np.random.Generator,
            corrupt_empty: bool = False) -> np.ndarray:
    """:func:`inject_label_errors` without the checks, for inputs already validated.

    Parameters
    ----------
    true : np.ndarray
        Labels in ``[0, n_labels)``, int64, any shape.
    rate : np.ndarray
        ε, float64, shape ``()`` or ``(n_labels,)``, in [0, 1].
    n_labels : int
    rng : np.random.Generator
    corrupt_empty : bool

    Notes
    -----
    Label by label in plain Python: the experts give one label per track, a handful a
    frame, and a dozen numpy calls on them cost several times the loop.

    References
    ----------
    Cohen-Lhyver et al. (2015), Eq. (11).
    """
    uniform = rng.random(true.shape)
    per_label = rate.ndim == 1
    rates = rate.tolist()
    labels = true.ravel().tolist()
    for k, (label, u) in enumerate(zip(labels, uniform.ravel().tolist())):
        eps = rates[label] if per_label else rates
        if u < eps and (corrupt_empty or label != 0):
            # p(label = true) = 1 − ε (Eq. 11); given u < ε, u / ε is uniform on [0, 1) and
            # picks one of the n − 1 other labels: true + 1 + floor((u / ε)(n − 1)) (mod n)
            pick = min(int(u / eps * (n_labels - 1)), n_labels - 2)
            labels[k] = (label + 1 + pick) % n_labels
    return np.array(labels, dtype=np.int64).reshape(true.shape)
