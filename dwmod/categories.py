"""Audio-visual categories (Eq. 4) for any number of modalities.

An object's labels are a tuple ``(l_1, …, l_M)``, one label index per modality, index 0
being the empty label ∅. A category c(l_1, …, l_M) is the set of objects sharing all M
labels; it is represented by one integer, the mixed-radix number of its labels, so that
counting categories is a ``bincount``.
"""

from __future__ import annotations

import numpy as np


class CategorySpace:
    """Integer codes for label tuples.

    Parameters
    ----------
    label_counts : sequence of int
        Size of each modality's label set, the empty label included (e.g. (4, 3) for the
        paper's 𝒜 = {talking, crackling, yelling, ∅} and 𝒱 = {person, fire, ∅}).

    Examples
    --------
    >>> space = CategorySpace((4, 3))
    >>> int(space.encode(np.array([2, 1])))
    6
    >>> space.decode(np.array(6)).tolist()
    [2, 1]
    """

    def __init__(self, label_counts):
        sizes = np.asarray(tuple(label_counts), dtype=np.int64)
        if sizes.ndim != 1 or sizes.size == 0 or (sizes < 1).any():
            raise ValueError(
                f"label_counts must be a non-empty sequence of positive integers, got {label_counts!r}"
            )
        self.label_counts = tuple(int(s) for s in sizes)
        self.n_modalities = len(self.label_counts)
        # c = sum_m l_m * prod_{k<m} |L_k|
        self.strides = np.concatenate(([1], np.cumprod(sizes[:-1]))).astype(np.int64)
        self.n_categories = int(np.prod(sizes))

    def encode(self, labels: np.ndarray) -> np.ndarray:
        """Category code of label tuples: ``(..., n_modalities)`` ints → ``(...)`` ints."""
        labels = np.asarray(labels)
        if labels.shape[-1:] != (self.n_modalities,):
            raise ValueError(
                f"labels must have {self.n_modalities} modalities on the last axis, "
                f"got shape {labels.shape}"
            )
        return labels.astype(np.int64, copy=False) @ self.strides

    def decode(self, codes: np.ndarray) -> np.ndarray:
        """Label tuples of category codes: ``(...)`` ints → ``(..., n_modalities)`` ints."""
        codes = np.asarray(codes, dtype=np.int64)
        return (codes[..., None] // self.strides) % np.asarray(self.label_counts)


def category_frequencies(codes: np.ndarray, counted: np.ndarray, n_categories: int) -> np.ndarray:
    """Pseudo-probabilities p(c) = |c| / N of Eq. (5), for one environment per row.

    Parameters
    ----------
    codes : np.ndarray of int
        Category code of each object, ``(n_runs, n_objects)``.
    counted : np.ndarray of bool
        Which objects belong to the environment, ``(n_runs, n_objects)``.
    n_categories : int
        Number of possible categories (``CategorySpace.n_categories``).

    Returns
    -------
    np.ndarray
        ``(n_runs, n_categories)``; each row sums to 1 over the categories (Eq. 6), or is
        all zeros for an environment without objects.

    References
    ----------
    Cohen-Lhyver et al. (2015), Eq. (5)-(6).
    """
    codes = np.asarray(codes, dtype=np.int64)
    counted = np.asarray(counted, dtype=bool)
    rows = np.arange(codes.shape[0])[:, None]
    counts = np.zeros((codes.shape[0], n_categories))
    np.add.at(counts, (np.broadcast_to(rows, codes.shape)[counted], codes[counted]), 1.0)
    total = counts.sum(axis=1, keepdims=True)
    # p(c) = |c| / N_i
    return np.divide(counts, total, out=np.zeros_like(counts), where=total > 0)
