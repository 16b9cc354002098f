"""The audio-label expert: the sound class behind each audio track, with errors (Eq. 11).

The localisation expert (:mod:`robot.localisation`) says *where* sounds come from; this
expert says *what* they are. In the co-simulation the classifier itself is not modelled
from the signal: the simulation knows which source each track follows and what that
source is emitting, and passes it in; the expert turns it into a label index of the audio
modality and injects the classification errors of Eq. (11) at ε(a). A track that follows
no source, or whose source is silent on this frame, gets the empty label ∅ (index 0).

The interface is the visual expert's (:class:`robot.vision.VisualLabelExpert`): one call
per frame, one label per track, a :class:`LabelFrame` out, errors drawn from the
``np.random.Generator`` passed in.

References
----------
.. [1] B. Cohen-Lhyver, S. Argentieri, B. Gas, "Modulating the Auditory Turn-to Reflex on
   the Basis of Multimodal Feedback Loops: the Dynamic Weighting Model," IEEE ROBIO 2015,
   §III-B.1 (audiovisual experts) and Eq. (11).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np

from robot.label_errors import LabelFrame, check_error_rate, check_label_set, corrupt

@dataclass(frozen=True)
class AudioLabelConfig:
    """Configuration of the audio-label expert.

    Attributes
    ----------
    labels : tuple[str, ...]
        The audio modality's label set, ``labels[0] == "none"`` (the scenario's
        ``Modality.labels``).
    error_rate : float or tuple[float, ...]
        ε(a) in [0, 1] (Eq. 11): one number, or one per true label (``len(labels)``).
    corrupt_empty : bool
        Whether a silent track's ∅ may be corrupted too (default False, as
        :class:`sim.gepe.LabelGenerator`).
    """

    labels: tuple[str, ...]
    error_rate: float | tuple[float, ...] = 0.0
    corrupt_empty: bool = False

    def __post_init__(self):
        object.__setattr__(self, "labels", check_label_set(self.labels, "AudioLabelConfig.labels"))
        rate = check_error_rate(self.error_rate, "AudioLabelConfig.error_rate", len(self.labels))
        object.__setattr__(self, "error_rate",
                           float(rate) if rate.ndim == 0 else tuple(rate.tolist()))


class AudioLabelExpert:
    """Sound class of the source behind each track, with injected errors.

    Parameters
    ----------
    config : AudioLabelConfig

    Examples
    --------
    Per frame, with the tracks of the localisation expert and the simulation's association
    of each track with a source (``None`` for a false track)::

        frame = expert.label(["talking", None, "crackling"], [True, True, False], rng)
        frame.labels  # e.g. array([1, 0, 0]): the third source is silent this frame
    """

    def __init__(self, config: AudioLabelConfig):
        if not isinstance(config, AudioLabelConfig):
            raise ValueError(f"config must be an AudioLabelConfig, got {type(config).__name__}")
        self.config = config
        self.labels = config.labels
        self._error_rate = np.asarray(config.error_rate, dtype=float)
        self._index = {name: k for k, name in enumerate(self.labels)}

    def clean_labels(self, source_classes: Sequence[str | None], sounding) -> np.ndarray:
        """Error-free label of each track, shape ``(n_tracks,)``, int64.

        Parameters
        ----------
        source_classes : sequence of str or None
            Sound class (an audio label name) of the source each track follows, ``None``
            for a track that follows no source; length ``n_tracks``.
        sounding : array_like of bool
            Whether that source emits sound on this frame, shape ``(n_tracks,)``.

        Raises
        ------
        ValueError
            When the lengths differ or a class is not one of :attr:`labels`.
        """
        classes = list(source_classes)
        on = np.asarray(sounding)
        if on.shape != (len(classes),) or on.dtype != bool:
            raise ValueError(f"sounding must be a bool array of shape ({len(classes)},) "
                             f"(one per track), got {on.dtype} of shape {on.shape}")
        out = [0] * len(classes)
        for k, (name, active) in enumerate(zip(classes, on.tolist())):
            if name is None:
                continue
            if name not in self._index:
                raise ValueError(f"source_classes[{k}] = {name!r} is not an audio label; "
                                 f"known: {', '.join(self.labels)}")
            out[k] = self._index[name] if active else 0
        return np.array(out, dtype=np.int64)

    def label(self, source_classes: Sequence[str | None], sounding,
              rng: np.random.Generator) -> LabelFrame:
        """The audio labels of one frame, with errors per Eq. (11) at ε(a).

        Parameters
        ----------
        source_classes : sequence of str or None
            See :meth:`clean_labels`.
        sounding : array_like of bool
            See :meth:`clean_labels`.
        rng : np.random.Generator
            The expert's own error stream (one uniform per track per frame).

        Returns
        -------
        LabelFrame

        References
        ----------
        Cohen-Lhyver et al. (2015), Eq. (11): p(a = a_j) = 1 − ε_j^(a).
        """
        if not isinstance(rng, np.random.Generator):
            raise ValueError(f"rng must be a numpy.random.Generator, got {type(rng).__name__}")
        clean = self.clean_labels(source_classes, sounding)
        labels = corrupt(clean, self._error_rate, len(self.labels), rng, self.config.corrupt_empty)
        return LabelFrame(labels, clean, clean != 0)  # (labels, clean_labels, sensed)
