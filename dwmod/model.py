"""The Dynamic Weighting model (DWmod), batched over independent runs.

One :class:`DynamicWeighting` holds ``n_runs`` independent robots, each with up to
``n_objects`` object slots; a single robot is a batch of one (the same steps). Each
call to :meth:`DynamicWeighting.step` is one frame of Algorithm 1:

1. each present object's category from its labels (Eq. 4);
2. category frequencies p(c) = |c| / N_i over the current environment (Eq. 5-6);
3. congruence: incongruent when p(c(a_j, v_j)) < K_i = 1/|𝒞^(i)| (Eq. 7-8);
4. the per-object time index n and the strategy's weight w(o_j)[n] (Eq. 7 or 9);
5. the object of maximal weight, and the motor order θ_m[n] (Eq. 10).

Everything is numpy over arrays shaped ``(n_runs, n_objects)``; nothing here knows about
the simulator or the robot. One robot in one environment (the closed loop's model) takes
the same steps in plain Python over its few slots (:meth:`DynamicWeighting._step_one`),
where numpy's cost per call would be most of the work.

References
----------
Cohen-Lhyver, Argentieri, Gas (2015), "Modulating the Auditory Turn-to Reflex on the Basis
of Multimodal Feedback Loops: the Dynamic Weighting Model", §III-B and Algorithm 1.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np

from dwmod.categories import CategorySpace
from dwmod.config import ModelConfig
from dwmod.weights import (
    BinaryStrategy,
    DynamicStrategy,
    ReflexStrategy,
    Strategy,
    StrategyInputs,
    make_strategy,
)

#: The selection rank of a slot that does not contend for the focus (see step).
_BELOW_ANY_RANK = np.iinfo(np.int64).min

#: The ModelConfig options that the one-robot step (DynamicWeighting._step_one) takes at
#: any value, and those it takes only at the values listed: observation counts,
#: accumulated category sets and pooling need the environments' tables. With any other
#: value, or an option named in neither (one added to ModelConfig later, until the
#: one-robot step takes it), one robot goes through the batched step.
_ONE_ROBOT_ANY_VALUE = frozenset((
    "comparison", "time_index", "idle", "labelling", "window_frames", "members", "selection",
    "unperceived", "alone_incongruent", "threshold", "tie_tolerance"))
_ONE_ROBOT_OPTIONS = {"count": ("objects", "others"), "category_set": ("present",),
                      "pool_similar": (False,), "empty_label": ("label",)}


def _one_robot_step_takes(config: ModelConfig) -> bool:
    """Whether the one-robot step takes every option of ``config`` as it is set."""
    return all(option.name in _ONE_ROBOT_ANY_VALUE
               or getattr(config, option.name) in _ONE_ROBOT_OPTIONS.get(option.name, ())
               for option in fields(config))


@dataclass(frozen=True)
class Observations:
    """What the experts report on one frame, for every run and object slot.

    Attributes
    ----------
    azimuth : np.ndarray
        θ_j, world azimuth of each object, radians, shape ``(n_runs, n_objects)``.
    labels : np.ndarray
        Label index per modality (0 = empty label ∅), shape
        ``(n_runs, n_objects, n_modalities)``, int.
    present : np.ndarray
        Whether the object exists (is perceived) on this frame, ``(n_runs, n_objects)``.
    active : np.ndarray
        Whether the object emits sound on this frame (the low-level activity a sound
        localiser sees, independent of the classifiers), ``(n_runs, n_objects)``.
    sensed : np.ndarray, optional
        Whether each modality's expert had an input for the object (the object in view;
        its sound on), ``(n_runs, n_objects, n_modalities)``. Used by
        ``labelling="window"`` to restart a modality's window when its input comes
        back; ``None`` means every present object is sensed in every modality.
    """

    azimuth: np.ndarray
    labels: np.ndarray
    present: np.ndarray
    active: np.ndarray
    sensed: np.ndarray | None = None


@dataclass(frozen=True)
class MotorOrder:
    """The model's output on one frame.

    Attributes
    ----------
    azimuth : np.ndarray
        θ_m[n], the commanded world azimuth of the head, radians, ``(n_runs,)``.
    focus : np.ndarray
        Index of the object θ_m comes from, -1 for the rest position, ``(n_runs,)``.
    triggered : np.ndarray
        Whether a weight crossed the threshold on this frame, ``(n_runs,)``.
    weights : np.ndarray
        w(o_j)[n] of every object slot, ``(n_runs, n_objects)``, -1 for slots not (yet)
        part of the environment.
    incongruent : np.ndarray
        Congruence test of every slot, ``(n_runs, n_objects)``.
    category : np.ndarray
        Category code of every slot (see :class:`~dwmod.categories.CategorySpace`),
        ``(n_runs, n_objects)``, -1 for slots not part of the environment.
    """

    azimuth: np.ndarray
    focus: np.ndarray
    triggered: np.ndarray
    weights: np.ndarray
    incongruent: np.ndarray
    category: np.ndarray


class DynamicWeighting:
    """Batched DWmod: ``n_runs`` robots, ``n_objects`` object slots each.

    The public arrays (:class:`Observations`, :class:`MotorOrder`) are batch-first,
    ``(n_runs, n_objects, ...)``. Inside, state is kept objects-first with the runs on the
    last axis, ``(n_objects, n_runs)``, so that the per-run reductions over objects and
    categories run along contiguous rows; inputs that are transposed views of such
    arrays (as the label-level generator gives) are used without a copy.

    Parameters
    ----------
    label_counts : sequence of int
        Size of each modality's label set, the empty label (index 0) included.
    n_objects : int
        Object slots per run. Slot j is object o_j of the current environment once it has
        been perceived.
    n_runs : int
        Independent robots computed together (the batch axis).
    strategy : str or Strategy
        ``"dynamic"`` (Eq. 9), ``"binary"`` (Eq. 7) or ``"reflex"``; see
        :data:`dwmod.weights.STRATEGIES`.
    config : ModelConfig
        The options the paper leaves open.
    rest_azimuth : float
        World azimuth of the rest position, radians; the head's initial order.
    n_environments : int
        Environments the robot may visit; each keeps its own category counts.
    """

    def __init__(self, label_counts, n_objects: int, n_runs: int = 1,
                 strategy: str | Strategy = "dynamic", config: ModelConfig | None = None,
                 rest_azimuth: float = 0.0, n_environments: int = 1):
        self.space = CategorySpace(label_counts)
        for name, value in (("n_objects", n_objects), ("n_runs", n_runs),
                            ("n_environments", n_environments)):
            if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
                raise ValueError(f"{name} must be an integer >= 1, got {value!r}")
        self.n_objects = int(n_objects)
        self.n_runs = int(n_runs)
        self.n_environments = int(n_environments)
        if isinstance(strategy, str):
            strategy = make_strategy(strategy)
        elif not isinstance(strategy, Strategy):
            what = (f"the class {strategy.__name__} (give an instance: {strategy.__name__}())"
                    if isinstance(strategy, type) else repr(strategy))
            raise TypeError(f"strategy must be a name of dwmod.STRATEGIES or a Strategy "
                             f"instance, got {what}")
        self.strategy = strategy
        self.config = config or ModelConfig()
        self.rest_azimuth = float(rest_azimuth)
        self._runs = np.arange(self.n_runs)
        self._sizes = np.asarray(self.space.label_counts)                 # (M,)
        # one robot, one environment, options the plain-Python step takes, a strategy of
        # the registry: that step (another strategy needs the arrays it is given; they go
        # through the arrays)
        cfg = self.config
        self._one = (self.n_runs == 1 and self.n_environments == 1
                     and _one_robot_step_takes(cfg)
                     and type(strategy) in (DynamicStrategy, BinaryStrategy, ReflexStrategy))
        self._strides = self.space.strides.tolist()
        if cfg.empty_label == "unknown":
            # (C, C) tables of the categories' labels (∅ = 0 agrees with any label):
            # agree[c, d], c and d agree where both have a label; refines[c, d], d has
            # c's labels and more
            labels = self.space.decode(np.arange(self.space.n_categories))       # (C, M)
            a, b = labels[:, None, :], labels[None, :, :]
            self._agree = ((a == b) | (a == 0) | (b == 0)).all(axis=2).astype(np.int64)
            refines = ((a == 0) | (a == b)).all(axis=2)
            np.fill_diagonal(refines, False)
            self._refines = refines.astype(np.int64)
        self.reset()

    # ------------------------------------------------------------------ state
    def reset(self) -> None:
        """Forget everything: no environment knowledge, head at rest."""
        B, J, M = self.n_runs, self.n_objects, self.space.n_modalities
        C, E = self.space.n_categories, self.n_environments
        self.environment = np.zeros(B, dtype=np.int64)
        # Counts each environment carries from earlier visits (its objects' categories
        # when the robot left) or accumulated observations: (n_environments, C, n_runs).
        self._memory = np.zeros((E, C, B), dtype=np.int64)
        self._seen = np.zeros((E, C, B), dtype=bool)
        self._has_memory = self.config.count == "observations"
        self._member = np.zeros((J, B), dtype=bool)
        self._category = np.full((J, B), -1, dtype=np.int64)
        self._incongruent = np.zeros((J, B), dtype=bool)
        self._n = np.zeros((J, B), dtype=np.int64)
        self._was_active = np.zeros((J, B), dtype=bool)
        self._present = np.zeros((J, B), dtype=bool)
        self.focus = np.full(B, -1, dtype=np.int64)
        self.motor = np.full(B, self.rest_azimuth)
        self.frame = 0
        # the one-robot step's slot state between frames, as lists (member, category,
        # incongruent, n, was_active, present), written into the arrays above when they are
        # read (_sync_one); None: read it from the arrays
        self._one_state: tuple | None = None
        self._one_dirty = False
        self._flat_runs = np.arange(B)                     # + category * B: flat (C, B) index
        self._slot_index = np.arange(J)[:, None]           # == focus: the focus's slot
        if self.config.labelling == "window" and self._one:
            # the window of one robot in lists (see _window_labels_one): per frame of the
            # ring, slot and modality the vote, L for none; per slot and modality the votes
            # per label, L last
            L = int(self._sizes.max())
            W = self.config.window_frames
            self._ring_one = [[[L] * M for _ in range(J)] for _ in range(W)]
            self._votes_one = [[[0] * L + [W] for _ in range(M)] for _ in range(J)]
        elif self.config.labelling == "window":
            L = int(self._sizes.max())
            W = self.config.window_frames
            # Ring of the last W frames' votes; L marks "no vote on that frame".
            # Narrow integers when the vote keys fit (see _window_labels): less to move,
            # and bytes add the one-hot votes (bools as bytes) without a cast.
            keys = (2 * W + 2) * (L + 1)
            self._vote_dtype = (np.uint8 if keys < 2 ** 8 else np.int16 if keys < 2 ** 15
                                else np.int64)
            self._ring = np.full((W, J, M, B), L, dtype=self._vote_dtype)
            # Votes per label, the label axis first: every per-frame array of the vote
            # is contiguous, (L + 1, J, M, B) or a (J, M, B) row of it.
            self._votes = np.zeros((L + 1, J, M, B), dtype=self._vote_dtype)
            self._votes[L] = W
            self._labels_axis = np.arange(L + 1, dtype=self._vote_dtype)[:, None, None, None]
            # the tie-break term of the majority key (see _window_labels)
            self._lower_first = (L - 1) - self._labels_axis[:L]

    # Batch-first views of the state, for users and tests.
    @property
    def n(self) -> np.ndarray:
        """Time index of Eq. (9) per run and slot, ``(n_runs, n_objects)``."""
        self._sync_one()
        return self._n.T

    @property
    def member(self) -> np.ndarray:
        """Whether each slot is an object of the current environment, ``(n_runs, n_objects)``."""
        self._sync_one()
        return self._member.T

    @property
    def category(self) -> np.ndarray:
        """Category code of each slot, -1 if not in the environment, ``(n_runs, n_objects)``."""
        self._sync_one()
        return np.where(self._member, self._category, -1).T

    @property
    def memory(self) -> np.ndarray:
        """Counts carried by each environment, ``(n_runs, n_environments, n_categories)``."""
        return self._memory.transpose(2, 0, 1)

    def switch_environment(self, environment: int, runs: np.ndarray | None = None) -> None:
        """Leave the current environment and enter ``environment`` (index).

        The counts of the environment being left are kept, so coming back to it later
        resumes what was learnt there, and they can be pooled into similar environments
        (``config.pool_similar``). The object slots of the switched runs are emptied: the
        objects of the new environment are new objects, and the focus is lost (the head
        keeps its order, as when :meth:`retire` frees the slot in focus).

        Parameters
        ----------
        environment : int
            Index in ``[0, n_environments)``.
        runs : np.ndarray of bool or int, optional
            Which runs switch (all by default).
        """
        if not 0 <= environment < self.n_environments:
            raise ValueError(
                f"environment must be in [0, {self.n_environments}), got {environment}"
            )
        self._sync_one()
        self._one_state = None
        mask = np.zeros(self.n_runs, dtype=bool)
        mask[self._runs if runs is None else runs] = True
        rows = np.flatnonzero(mask)
        if self.config.count != "observations":
            leaving = self._category_histogram(self._counted_mask())
            self._memory[self.environment[rows], :, rows] += leaving[:, rows].T
        self.environment[rows] = environment
        self._has_memory = True
        self._member[:, rows] = False
        self._category[:, rows] = -1
        self._incongruent[:, rows] = False
        self._n[:, rows] = 0
        self._was_active[:, rows] = False
        self.focus[rows] = -1                  # no slot holds an object; the head keeps its order
        if self.config.labelling == "window" and self._one:
            self._forget_window_one(range(self.n_objects) if rows.size else ())
        elif self.config.labelling == "window":
            L = self._votes.shape[0] - 1
            self._ring[..., rows] = L
            self._votes[..., rows] = 0
            self._votes[L, ..., rows] = self.config.window_frames

    def retire(self, slots: np.ndarray) -> None:
        """Free object slots for new objects, keeping what their objects taught.

        The retired objects stay counted in the current environment (their last
        categories go into its memory, as if they were still there and absent), so a
        closed loop with more objects over time than slots can reuse the slots of objects
        long gone; with ``members="present"``, which counts only the objects present now,
        they are not counted again. A retired slot that holds the focus loses it; the
        head keeps its order.

        Parameters
        ----------
        slots : np.ndarray of bool
            ``(n_runs, n_objects)``: the slots to free.
        """
        self._sync_one()
        self._one_state = None
        mask = np.asarray(slots, dtype=bool).T
        if mask.shape != self._member.shape:
            raise ValueError(f"slots must have shape {(self.n_runs, self.n_objects)}, "
                             f"got {mask.T.shape}")
        # (with members="present" only the objects present now count, and a retired
        # object is gone: it takes nothing into the memory)
        if self.config.count != "observations" and self.config.members != "present" \
                and mask.any():
            self._accumulate(self._memory, self._category_histogram(mask & self._counted_mask()), np.add)
            self._has_memory = True
        self._member[mask] = False
        self._category[mask] = -1
        self._incongruent[mask] = False
        self._n[mask] = 0
        self._was_active[mask] = False
        holding = self.focus >= 0
        lost = holding & mask[np.maximum(self.focus, 0), self._runs]
        self.focus[lost] = -1
        if self.config.labelling == "window" and self._one:
            self._forget_window_one(np.flatnonzero(mask[:, 0]).tolist())
        elif self.config.labelling == "window":
            L = self._votes.shape[0] - 1
            j, b = np.nonzero(mask)
            self._ring[:, j, :, b] = L
            self._votes[:, j, :, b] = 0
            self._votes[L, j, :, b] = self.config.window_frames

    # ------------------------------------------------------------------ one frame
    def step(self, obs: Observations) -> MotorOrder:
        """Advance every run by one frame (Algorithm 1) and return the motor order."""
        if self._one:
            return self._step_one(obs)
        cfg = self.config
        labels, sensed, present, active, azimuth = self._inputs(obs)
        self._present = present

        # Eq. (4): the category of each present object; absent objects keep theirs.
        if cfg.labelling == "window":
            sensed = (np.ones(labels.shape, dtype=bool) if sensed is None
                      else sensed.astype(bool, copy=False).transpose(1, 2, 0))
            labels = self._window_labels(labels, present, sensed)
        observed = self._encode(labels)
        perceived = observed != 0                  # at least one expert gave a label
        present_perceived = present & perceived
        self._member |= present_perceived
        # present & member, less the unperceived: present_perceived, as all of them are members
        update = present_perceived if cfg.unperceived == "keep" else present & self._member
        if cfg.time_index == "category":
            changed = update & (observed != self._category)
        np.copyto(self._category, observed, where=update)

        # Eq. (5): |c| and N_i over the current environment.
        counted = self._counted_mask()
        flat = self._flat_categories()
        if cfg.count == "observations":
            self._accumulate(self._memory, self._category_histogram(update, flat), np.add)
            counts = self._now(self._memory)
        else:
            counts = self._category_histogram(counted, flat)
            if self._has_memory:
                counts = counts + self._now(self._memory)
        if cfg.pool_similar and self._has_memory:
            counts = counts + self._pooled(counts)
        total = np.add.reduce(counts, axis=0)  # ufunc reductions, without the methods' wrappers
        held = counts > 0
        if cfg.category_set == "accumulated":
            self._accumulate(self._seen, held, np.logical_or)
            held = self._now(self._seen)
        if cfg.empty_label == "unknown":
            # |c|: the objects agreeing with c; 𝒞 without the categories refined by another
            counts = self._agree @ counts
            held = held & ~((self._refines @ held.astype(np.int64)) > 0)
        n_categories = np.add.reduce(held, axis=0)

        # Eq. (7)-(8): p(c) < K with K = 1/|C|, i.e. |c| |C| < N (exact, in counts).
        # (a slot without a category, -1, reads category 0: it is no member, masked below)
        size = counts.reshape(-1)[np.maximum(flat, self._flat_runs)]
        if cfg.count == "others":
            # The object against the others: |c| - 1 of the N - 1 other objects.
            size = size - counted
            total = total - counted
        lhs = size * n_categories
        incongruent = (lhs < total) if cfg.comparison == "strict" else (lhs <= total)
        if cfg.count == "others":
            incongruent |= total == 0  # no other object at all: none shares its category
        elif cfg.alone_incongruent and cfg.count == "objects":
            incongruent |= total == 1  # the environment's only object: no other shares it
        incongruent &= self._member

        # Time index n of Eq. (9): frames since the congruence state (or category) began;
        # 0 for slots not in the environment, so a new member starts at 1.
        restart = incongruent != self._incongruent
        if cfg.time_index == "category":
            restart |= changed
        self._n += 1
        self._n[restart] = 1
        self._n *= self._member
        self._incongruent = incongruent

        onset = active & ~self._was_active
        self._was_active = active

        eligible = self._member | onset
        # Strategies see the inputs batch-first, (n_runs, n_objects), as Observations are.
        weights = np.asarray(self.strategy.weights(
            StrategyInputs(self._n.T, incongruent.T, onset.T)))
        if weights.shape != (self.n_runs, self.n_objects):
            raise ValueError(f"{type(self.strategy).__name__}.weights must return shape "
                             f"(n_runs, n_objects) = {(self.n_runs, self.n_objects)}, "
                             f"got {weights.shape}")
        # written as "not within" so that a NaN weight is refused too (the max is NaN)
        if not np.maximum.reduce(np.abs(weights), axis=None) <= 1.0:
            raise ValueError(f"{type(self.strategy).__name__}.weights must be in [-1, 1] "
                             f"(NaN is not)")
        weights = np.where(eligible, weights.T, -1.0)

        # Algorithm 1: the object of maximal weight; Eq. (10): turn if w > threshold.
        candidates = np.where(present & eligible, weights, -np.inf)
        best_weight = np.maximum.reduce(candidates, axis=0)
        triggered = best_weight > cfg.threshold
        if cfg.selection == "newest":
            contenders = candidates > cfg.threshold
        elif cfg.tie_tolerance:
            # tied within the tolerance, and past the threshold (Eq. 10) as the best is
            contenders = ((candidates >= best_weight - cfg.tie_tolerance)
                          & (candidates > cfg.threshold))
        else:
            contenders = candidates >= best_weight
        # The contender whose state began last (smallest n); ties keep the focus, then
        # go to the lowest slot: the largest -2n + [slot holds the focus] (integers, exact),
        # with non-contenders below every contender.
        rank = np.where(contenders, -2 * self._n, _BELOW_ANY_RANK)
        rank += self._slot_index == self.focus           # focus -1 (none) matches no slot
        best = rank.argmax(axis=0)  # the method: np.argmax's wrapper costs more than the work
        target = azimuth[best, self._runs]
        if cfg.idle == "hold":
            # θ_m[n] = θ_j if w(o_j)[n] > 0.98, else θ_m[n-1]
            np.copyto(self.focus, best, where=triggered)
            np.copyto(self.motor, target, where=triggered)
        else:
            self.focus = np.where(triggered, best, -1)
            self.motor = np.where(triggered, target, self.rest_azimuth)
        self.frame += 1
        return MotorOrder(azimuth=self.motor.copy(), focus=self.focus.copy(),
                          triggered=triggered, weights=weights.T, incongruent=incongruent.T,
                          category=np.where(self._member, self._category, -1).T)

    # ------------------------------------------------------------------ helpers
    def _inputs(self, obs: Observations):
        """Validated inputs, objects first: labels ``(J, M, B)``, the rest ``(J, B)``;
        sensed as given, batch-first (``None`` if not given)."""
        labels, present, active, azimuth, sensed = self._checked_shapes(obs)
        # checked batch-first: the caller's array, often contiguous, modalities last
        if np.minimum.reduce(labels, axis=None) < 0 \
                or np.logical_or.reduce(labels >= self._sizes, axis=None):
            raise self._label_range_error()
        if labels.dtype == np.uint64:
            labels = labels.astype(np.int64)  # (uint64 times the int64 strides is float)
        labels = labels.transpose(1, 2, 0)
        present = present.T.astype(bool, copy=False)
        active = present & active.T.astype(bool, copy=False)
        return labels, sensed, present, active, azimuth.T.astype(float, copy=False)

    def _checked_shapes(self, obs: Observations):
        """The observations' arrays, batch-first as given, with their shapes and the labels'
        type checked: labels, present, active, azimuth, and sensed (``None`` if not given)."""
        B, J, M = self.n_runs, self.n_objects, self.space.n_modalities
        labels = np.asarray(obs.labels)
        if labels.shape != (B, J, M):
            raise ValueError(f"labels must have shape {(B, J, M)}, got {labels.shape}")
        arrays = []
        for name in ("present", "active", "azimuth"):
            value = np.asarray(getattr(obs, name))
            if value.shape != (B, J):
                raise ValueError(f"{name} must have shape {(B, J)}, got {value.shape}")
            arrays.append(value)
        # np.issubdtype(labels.dtype, np.integer), without its overhead
        integer_labels = issubclass(labels.dtype.type, np.integer)
        if not integer_labels:
            raise ValueError(f"labels must be integers (label indices), got {labels.dtype}")
        sensed = None if obs.sensed is None else np.asarray(obs.sensed)
        if sensed is not None and sensed.shape != (B, J, M):
            raise ValueError(f"sensed must have shape {(B, J, M)}, got {sensed.shape}")
        return labels, arrays[0], arrays[1], arrays[2], sensed

    def _label_range_error(self) -> ValueError:
        return ValueError(
            f"labels must be in [0, label_counts) = {self.space.label_counts} per modality"
        )

    def _step_one(self, obs: Observations) -> MotorOrder:
        """:meth:`step` of one robot in one environment, slot by slot in plain Python.

        The batched step's operations on each slot's values, in its order: the counts,
        ranks and time indices are integers, and the weights are the strategy's table
        values, so the motor order has the same bits. The slot state is kept in lists between
        frames and written into the arrays only when they are read (:meth:`_sync_one`: the
        properties, :meth:`retire`, :meth:`switch_environment`); the window of votes is
        kept in lists too (:meth:`_window_labels_one`).
        """
        cfg = self.config
        J = self.n_objects
        labels, present, active, azimuth, sensed = self._checked_shapes(obs)
        rows = labels[0].tolist()
        sizes = self.space.label_counts
        for row in rows:
            for label, size in zip(row, sizes):
                if not 0 <= label < size:
                    raise self._label_range_error()
        here = [bool(p) for p in present[0].tolist()]        # (as astype(bool) reads them)
        active = [p and bool(a) for p, a in zip(here, active[0].tolist())]
        azimuth = azimuth[0].tolist()

        # Eq. (4): the category of each present object; absent objects keep theirs.
        if cfg.labelling == "window":
            sensed = ([[True] * len(sizes)] * J if sensed is None
                      else sensed[0].astype(bool, copy=False).tolist())
            rows = self._window_labels_one(rows, here, sensed)
        strides = self._strides
        if self._one_state is None:
            self._one_state = (self._member[:, 0].tolist(), self._category[:, 0].tolist(),
                               self._incongruent[:, 0].tolist(), self._n[:, 0].tolist(),
                               self._was_active[:, 0].tolist(), self._present[:, 0].tolist())
        member, category, was_incongruent, n, was_active, _ = self._one_state
        keep = cfg.unperceived == "keep"
        by_category = cfg.time_index == "category"
        changed = [False] * J
        for j, row in enumerate(rows):
            observed = row[0]
            for label, stride in zip(row[1:], strides[1:]):
                observed += label * stride
            present_perceived = here[j] and observed != 0   # at least one expert gave a label
            if present_perceived:
                member[j] = True
            if present_perceived if keep else here[j] and member[j]:
                changed[j] = observed != category[j]
                category[j] = observed

        # Eq. (5): |c| and N_i over the current environment.
        counted = ([m and p for m, p in zip(member, here)] if cfg.members == "present"
                   else member)
        counts = [0] * self.space.n_categories
        for c, counts_it in zip(category, counted):
            if counts_it:
                counts[c] += 1
        if self._has_memory:
            counts = [a + b for a, b in zip(counts, self._memory[0, :, 0].tolist())]
        total = sum(counts)
        n_categories = sum(count > 0 for count in counts)

        # Eq. (7)-(8): |c| |C| < N; Eq. (9)'s time index; the strategy's weight.
        strict = cfg.comparison == "strict"
        others = cfg.count == "others"
        alone = cfg.alone_incongruent and cfg.count == "objects"
        kind = type(self.strategy)
        table, n_max = DynamicStrategy._TABLE_LIST, DynamicStrategy._N_MAX
        incongruent, weights, candidates = [], [], []
        for j in range(J):
            size, slot_total = counts[max(category[j], 0)], total
            if others:
                # the object against the others: |c| - 1 of the N - 1 other objects
                size -= counted[j]
                slot_total -= counted[j]
            lhs = size * n_categories
            congruence = lhs < slot_total if strict else lhs <= slot_total
            if others:
                congruence = congruence or slot_total == 0
            elif alone:
                congruence = congruence or slot_total == 1
            congruence = congruence and member[j]
            incongruent.append(congruence)
            restart = congruence != was_incongruent[j] or (by_category and changed[j])
            n[j] = (1 if restart else n[j] + 1) if member[j] else 0
            onset = active[j] and not was_active[j]
            eligible = member[j] or onset
            if kind is DynamicStrategy:
                weight = table[min(n[j], n_max)]
                weight = weight if congruence else -weight
            elif kind is BinaryStrategy:
                weight = 1.0 if congruence else -1.0
            else:  # ReflexStrategy
                weight = 1.0 if onset else -1.0
            weight = weight if eligible else -1.0
            weights.append(weight)
            candidates.append(weight if here[j] and eligible else -math.inf)

        # Algorithm 1: the object of maximal weight; Eq. (10): turn if w > threshold.
        best_weight = max(candidates)
        triggered = best_weight > cfg.threshold
        if cfg.selection == "newest":
            floor = cfg.threshold
            contenders = [c > floor for c in candidates]
        elif cfg.tie_tolerance:
            floor, threshold = best_weight - cfg.tie_tolerance, cfg.threshold
            contenders = [c >= floor and c > threshold for c in candidates]
        else:
            contenders = [c >= best_weight for c in candidates]
        # the contender whose state began last, ties to the focus, then to the lowest slot
        focus = int(self.focus[0])
        rank = [(-2 * n_j if contender else _BELOW_ANY_RANK) + (j == focus)
                for j, (n_j, contender) in enumerate(zip(n, contenders))]
        best = rank.index(max(rank))
        if cfg.idle == "hold":
            if triggered:
                self.focus[0], self.motor[0] = best, azimuth[best]
        else:
            self.focus[0] = best if triggered else -1
            self.motor[0] = azimuth[best] if triggered else self.rest_azimuth
        self._one_state = (member, category, incongruent, n, active, here)
        self._one_dirty = True
        self.frame += 1
        # (azimuth, focus, triggered, weights, incongruent, category): a frozen dataclass
        # takes positional arguments faster than keywords
        return MotorOrder(self.motor.copy(), self.focus.copy(), np.array([triggered]),
                          np.array([weights]), np.array([incongruent]),
                          np.array([[c if m else -1 for c, m in zip(category, member)]],
                                   dtype=np.int64))

    def _sync_one(self) -> None:
        """Write the one-robot step's slot state, kept in lists between frames, into the
        arrays (for the properties, :meth:`retire` and :meth:`switch_environment`)."""
        if self._one_dirty:
            (self._member[:, 0], self._category[:, 0], self._incongruent[:, 0], self._n[:, 0],
             self._was_active[:, 0], self._present[:, 0]) = self._one_state
            self._one_dirty = False

    def _window_labels_one(self, rows: list, here: list, sensed: list) -> list:
        """:meth:`_window_labels` of one robot, on its window in lists: the labels ``rows``
        and ``sensed`` per slot and modality, ``here`` per slot; the same integer votes and
        keys, vote by vote."""
        W = self.config.window_frames
        L = len(self._votes_one[0][0]) - 1
        ring = self._ring_one[self.frame % W]
        winners = []
        for j, (row, sensed_row, ring_row, votes_row) in enumerate(
                zip(rows, sensed, ring, self._votes_one)):
            present = here[j]
            slot_winners = []
            for m, (label, seen) in enumerate(zip(row, sensed_row)):
                vote = label if present and seen else L
                votes = votes_row[m]
                votes[vote] += 1
                votes[ring_row[m]] -= 1
                ring_row[m] = vote
                if present and not seen and votes[L] < W:
                    # an expert with no input: its window starts afresh when it comes back
                    for frame in self._ring_one:
                        frame[j][m] = L
                    votes[:] = [0] * L + [W]
                if not seen:
                    slot_winners.append(0)
                    continue
                # the largest key (2 votes + this frame) * L + (L - 1 - label): the most
                # votes, ties to this frame's label (its +1), then to the lowest label
                most = max(votes[:L])
                slot_winners.append(vote if vote < L and votes[vote] == most
                                    else votes.index(most, 0, L))
            winners.append(slot_winners)
        return winners

    def _forget_window_one(self, slots) -> None:
        """Empty the window of one robot's ``slots`` (the state of a new object)."""
        L = len(self._votes_one[0][0]) - 1
        W = self.config.window_frames
        M = self.space.n_modalities
        for j in slots:
            for frame in self._ring_one:
                frame[j] = [L] * M
            self._votes_one[j] = [[0] * L + [W] for _ in range(M)]

    def _encode(self, labels: np.ndarray) -> np.ndarray:
        """Category codes of ``(J, M, B)`` labels, ``(J, B)`` int64 (Eq. 4)."""
        code = labels[:, 0].astype(np.int64)
        for m in range(1, self.space.n_modalities):
            code += labels[:, m] * self.space.strides[m]
        return code

    def _window_labels(self, labels: np.ndarray, present: np.ndarray,
                       sensed: np.ndarray) -> np.ndarray:
        """Per modality, the majority label of the last frames (``labelling="window"``)."""
        W = self.config.window_frames
        L = self._votes.shape[0] - 1
        slot = self.frame % W
        voting = present[:, None] & sensed                           # (J, M, B)
        vote = np.where(voting, labels, L).astype(self._vote_dtype, copy=False)
        # one-hot votes, the bools as 0/1 bytes (a view), (L + 1, J, M, B)
        this_frame = (vote == self._labels_axis).view(np.uint8)
        self._votes += this_frame
        self._votes -= (self._ring[slot] == self._labels_axis).view(np.uint8)
        self._ring[slot] = vote
        # An expert with no input (out of view, silence) reports ∅ at once and its
        # window starts afresh when the input comes back.
        # (A window that holds no vote, all L, has nothing to forget.)
        # present and not sensed: present ^ voting, as voting is within present
        forget = (present[:, None] ^ voting) & (self._votes[L] < W)   # (J, M, B)
        if np.logical_or.reduce(forget, axis=None):
            self._ring[:, forget] = L
            # an empty window: no label voted, all W frames "no vote"
            self._votes[:, forget] = 0
            self._votes[L, forget] = W
        # Majority over the window; a tie goes to this frame's label, then to the lower
        # label: the largest key (2 votes + this frame) * L + (L - 1 - label) wins (a max
        # over the label axis is several times faster than an argmax over it).
        key = self._votes[:L] * 2
        key += this_frame[:L]
        key *= L
        key += self._lower_first
        winner = (L - 1) - np.maximum.reduce(key, axis=0) % L
        winner *= sensed.view(np.uint8)                   # 0 (∅) where not sensed; bytes: no cast
        return winner

    def _now(self, table: np.ndarray) -> np.ndarray:
        """The current environment's row of an ``(E, C, B)`` table, ``(C, B)`` (a view
        when there is one environment)."""
        if self.n_environments == 1:
            return table[0]
        return table[self.environment, :, self._runs].T

    def _accumulate(self, table: np.ndarray, values: np.ndarray, op) -> None:
        """``table[current] = op(table[current], values)`` for ``(C, B)`` values."""
        if self.n_environments == 1:
            op(table[0], values, out=table[0])
        else:
            rows = (self.environment, slice(None), self._runs)
            table[rows] = op(table[rows], values.T)

    def _flat_categories(self) -> np.ndarray:
        """Index of each slot's category in a flat ``(C, B)`` table, ``(J, B)``;
        ``b - B`` for a slot without a category."""
        return self._category * self.n_runs + self._flat_runs

    def _category_histogram(self, mask: np.ndarray, flat: np.ndarray | None = None) -> np.ndarray:
        """Number of masked objects in each category, ``(C, B)`` int; ``flat`` is
        :meth:`_flat_categories` if the caller has it."""
        B, C = self.n_runs, self.space.n_categories
        if flat is None:
            flat = self._flat_categories()
        dump = C * B  # masked-out slots land in one extra bin, dropped
        flat = np.where(mask, flat, dump).ravel()
        return np.bincount(flat, minlength=dump + 1)[:dump].reshape(C, B)

    def _counted_mask(self) -> np.ndarray:
        """Which object slots Eq. (5) counts, ``(J, B)``."""
        if self.config.members == "present":
            return self._member & self._present
        return self._member

    def _pooled(self, counts: np.ndarray) -> np.ndarray:
        """Counts of past environments similar to the current one, summed, ``(C, B)``.

        A past environment is similar when every category held now in the current one
        has been seen there (the authors' later code, HTM).
        """
        held = counts > 0                                        # (C, B)
        past = self._memory > 0                                  # (E, C, B)
        similar = (~held[None] | past).all(axis=1) & past.any(axis=1)   # (E, B)
        similar[self.environment, self._runs] = False
        return np.einsum("eb,ecb->cb", similar.astype(np.int64), self._memory)
