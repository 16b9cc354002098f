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
