"""The model: Eq. (4)-(8) and (10), Algorithm 1, the options, the batch axis."""

import warnings
from dataclasses import replace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from dwmod import (STRATEGIES, CategorySpace, DynamicWeighting, ModelConfig, Observations,
                   category_frequencies)
from dwmod.weights import Strategy

# The paper's label sets (Eq. 12), ∅ first: A = {∅, talking, crackling, yelling},
# V = {∅, person, fire}.
LABELS = (4, 3)
TALK, CRACKLE, YELL = 1, 2, 3
PERSON, FIRE = 1, 2


def frame_labels(**options) -> ModelConfig:
    """The literal per-frame reading (each frame's labels are the category), which the
    equation-level tests below pin, with ``options``."""
    return ModelConfig(labelling="frame", **options)


def obs(labels, azimuth=None, present=None, active=None):
    """Observations for one run from a list of per-object label tuples."""
    labels = np.asarray(labels, dtype=np.int64)[None]
    J = labels.shape[1]
    azimuth = np.zeros((1, J)) if azimuth is None else np.asarray(azimuth, float)[None]
    present = np.ones((1, J), bool) if present is None else np.asarray(present, bool)[None]
    active = (labels[..., 0] != 0) if active is None else np.asarray(active, bool)[None]
    return Observations(azimuth=azimuth, labels=labels, present=present, active=active)


def repeat_runs(observations, n_runs):
    """One run's observations given to ``n_runs`` runs alike."""
    return Observations(**{name: np.repeat(getattr(observations, name), n_runs, axis=0)
                           for name in ("azimuth", "labels", "present", "active")})


def run_frames(model, frames):
    return [model.step(o) for o in frames]


# ---------------------------------------------------------------- categories (Eq. 4-6)
def test_category_codes_round_trip_for_three_modalities():
    space = CategorySpace((4, 3, 5))
    labels = np.array([[a, v, g] for a in range(4) for v in range(3) for g in range(5)])
    codes = space.encode(labels)
    assert sorted(codes.tolist()) == list(range(60))
    np.testing.assert_array_equal(space.decode(codes), labels)


@given(st.lists(st.integers(0, 11), min_size=1, max_size=12), st.data())
def test_frequencies_sum_to_one(codes, data):
    counted = data.draw(st.lists(st.booleans(), min_size=len(codes), max_size=len(codes)))
    p = category_frequencies(np.array([codes]), np.array([counted]), 12)
    if any(counted):
        assert p.sum() == pytest.approx(1.0)  # Eq. (6)
        assert ((p >= 0) & (p <= 1)).all()
    else:
        assert p.sum() == 0.0


# ---------------------------------------------------------------- congruence (Eq. 7-8)
def test_eq7_with_objects_counted_as_eq5_writes_it():
    """Three objects, two talking persons and a fire: |C| = 2, K = 1/2,
    p(talking person) = 2/3 (congruent), p(fire) = 1/3 < K (incongruent)."""
    model = DynamicWeighting(LABELS, 3, config=ModelConfig(count="objects"))
    out = model.step(obs([(TALK, PERSON), (TALK, PERSON), (CRACKLE, FIRE)]))
    np.testing.assert_array_equal(out.incongruent[0], [False, False, True])
    p = category_frequencies(out.category, np.ones((1, 3), bool), 12)[0]
    K = 1 / np.count_nonzero(p)
    assert K == 0.5
    assert [p[c] < K for c in out.category[0]] == [False, False, True]


def test_a_lone_object_is_incongruent_only_by_the_papers_definition():
    alone = obs([(TALK, 0)])
    # Eq. (5) as written: p = 1 = K for a lone object, not < K.
    literal = ModelConfig(count="objects", alone_incongruent=False)
    assert not DynamicWeighting(LABELS, 1, config=literal).step(alone).incongruent[0, 0]
    # The paper's definition: no other object shares its category (the defaults).
    assert DynamicWeighting(LABELS, 1).step(alone).incongruent[0, 0]
    assert DynamicWeighting(LABELS, 1, config=ModelConfig(count="others")).step(alone).incongruent[0, 0]
    # A second object of the same category makes both congruent.
    assert not DynamicWeighting(LABELS, 2).step(obs([(TALK, 0), (TALK, 0)])).incongruent.any()


def test_strict_versus_inclusive_comparison():
    # Two objects, two categories: p = 1/2 = K. '<' says congruent, '<=' incongruent.
    two = obs([(TALK, 0), (CRACKLE, 0)])
    strict = DynamicWeighting(LABELS, 2, config=ModelConfig(count="objects")).step(two)
    inclusive = DynamicWeighting(LABELS, 2, config=ModelConfig(count="objects",
                                                                comparison="inclusive")).step(two)
    assert not strict.incongruent.any()
    assert inclusive.incongruent.all()


def test_others_reading_with_a_pair_and_a_lone_object():
    # o1, o2 talking persons, o3 fire. Against the others: o1 sees o2 in its category,
    # p = 1/2 = K, congruent; the fire sees no other fire, p = 0, incongruent.
    others = DynamicWeighting(LABELS, 3, config=ModelConfig(count="others"))
    out = others.step(obs([(TALK, PERSON), (TALK, PERSON), (CRACKLE, FIRE)]))
    np.testing.assert_array_equal(out.incongruent[0], [False, False, True])
    # Two pairs: against the others each category has 1/3 < K = 1/2, all incongruent;
    # Eq. (5) as written gives every object p = 1/2 = K, all congruent.
    pairs = obs([(TALK, 0), (TALK, 0), (CRACKLE, 0), (CRACKLE, 0)])
    assert DynamicWeighting(LABELS, 4, config=ModelConfig(count="others")).step(pairs).incongruent.all()
    assert not DynamicWeighting(LABELS, 4).step(pairs).incongruent.any()


def test_an_empty_label_read_as_unknown_agrees_with_any_label():
    """Two talking persons, five talkers heard out of view (talking, ∅) and a fire heard
    out of view (crackling, ∅), N = 8. ∅ as a label: |C| = 3, K = 1/3, the persons' 2/8
    < K (incongruent). ∅ as unknown: the persons' category agrees with the five (7/8),
    (talking, ∅) is refined by (talking, person), so |C| = 2, K = 1/2: only the fire's
    1/8 is below it."""
    objects = [(TALK, PERSON)] * 2 + [(TALK, 0)] * 5 + [(CRACKLE, 0)]
    as_label = DynamicWeighting(LABELS, 8, config=frame_labels()).step(obs(objects))
    np.testing.assert_array_equal(as_label.incongruent[0], [True, True] + [False] * 5 + [True])
    for n_runs in (1, 3):
        model = DynamicWeighting(LABELS, 8, n_runs, config=frame_labels(empty_label="unknown"))
        out = model.step(repeat_runs(obs(objects), n_runs))
        np.testing.assert_array_equal(out.incongruent, [[False] * 7 + [True]] * n_runs)
    # a fire seen as well, (crackling, fire), refines (crackling, ∅): still two categories
    seen = objects[:-1] + [(CRACKLE, FIRE), (CRACKLE, 0)]
    model = DynamicWeighting(LABELS, 9, config=frame_labels(empty_label="unknown"))
    np.testing.assert_array_equal(model.step(obs(seen)).incongruent[0], [False] * 7 + [True] * 2)
    # (talking, ∅) agrees with persons and with (talking, fire): it counts with both
    mixed = [(TALK, PERSON), (TALK, FIRE), (TALK, 0), (TALK, 0), (CRACKLE, FIRE)]
    out = DynamicWeighting(LABELS, 5, config=frame_labels(empty_label="unknown")).step(obs(mixed))
    # |C| = 3 ((talking, ∅) refined); sizes 3, 3, 4, 4, 1 of N = 5: 3*3 < 5 is false, 1*3 < 5
    np.testing.assert_array_equal(out.incongruent[0], [False, False, False, False, True])


# ---------------------------------------------------------------- weights and Eq. (10)
def test_dynamic_motor_order_on_the_fifth_frame_and_held_afterwards():
    # Two talkers and a fire: |C| = 2, K = 1/2, p(fire) = 1/3.
    model = DynamicWeighting(LABELS, 3, rest_azimuth=0.0)
    scene = obs([(TALK, 0), (TALK, 0), (CRACKLE, 0)], azimuth=[0.5, 0.7, -1.0])
    outs = run_frames(model, [scene] * 6)
    assert [o.triggered[0] for o in outs] == [False, False, False, False, True, True]
    assert [o.focus[0] for o in outs] == [-1, -1, -1, -1, 2, 2]
    assert outs[3].azimuth[0] == 0.0 and outs[4].azimuth[0] == -1.0
    np.testing.assert_allclose(outs[4].weights[0, 2], 1 / (1 + 100 * np.exp(-10)))
    # The fire becomes congruent (a second fire appears): the order is held (Eq. 10).
    calm = obs([(TALK, 0), (TALK, 0), (CRACKLE, 0), (CRACKLE, 0)], azimuth=[0.5, 0.7, -1.0, 2.0])
    model4 = DynamicWeighting(LABELS, 4, rest_azimuth=0.0)
    run_frames(model4, [obs([(TALK, 0), (TALK, 0), (CRACKLE, 0), (0, 0)],
                            azimuth=[0.5, 0.7, -1.0, 2.0], present=[1, 1, 1, 0])] * 5)
    after = run_frames(model4, [calm] * 3)
    assert not any(o.triggered[0] for o in after)
    assert all(o.azimuth[0] == -1.0 and o.focus[0] == 2 for o in after)


def test_rest_option_returns_to_rest_when_nothing_is_incongruent():
    config = ModelConfig(idle="rest")
    model = DynamicWeighting(LABELS, 4, config=config, rest_azimuth=0.25)
    run_frames(model, [obs([(TALK, 0), (TALK, 0), (CRACKLE, 0), (0, 0)],
                           azimuth=[0.5, 0.7, -1.0, 2.0], present=[1, 1, 1, 0])] * 5)
    out = model.step(obs([(TALK, 0), (TALK, 0), (CRACKLE, 0), (CRACKLE, 0)],
                         azimuth=[0.5, 0.7, -1.0, 2.0]))
    assert out.focus[0] == -1 and out.azimuth[0] == 0.25


def test_binary_reacts_on_the_first_frame():
    model = DynamicWeighting(LABELS, 3, strategy="binary")
    out = model.step(obs([(TALK, 0), (TALK, 0), (CRACKLE, 0)], azimuth=[0.5, 0.7, -1.0]))
    assert out.triggered[0] and out.focus[0] == 2 and out.azimuth[0] == -1.0


def test_time_index_restarts_on_category_change_only_with_that_option():
    # The fire's audio label flickers crackling -> yelling: both categories are unique,
    # so it stays incongruent; only time_index="category" restarts n.
    frames = [obs([(TALK, 0), (TALK, 0), (a, 0)]) for a in (CRACKLE, CRACKLE, YELL, CRACKLE)]
    by_congruence = DynamicWeighting(LABELS, 3, config=frame_labels(time_index="congruence"))
    by_category = DynamicWeighting(LABELS, 3, config=frame_labels(time_index="category"))
    run_frames(by_congruence, frames)
    run_frames(by_category, frames)
    assert by_congruence.n[0, 2] == 4
    assert by_category.n[0, 2] == 1


def test_a_tie_tolerance_lets_a_newer_incongruent_object_take_a_saturated_focus():
    # A fire among two talkers, incongruent for 30 frames (saturated); then a yeller
    # joins: fire and yeller are incongruent (one object each of three categories among
    # four objects), the yeller newer.
    def first_turn_to_yeller(tolerance, threshold=0.98, n_runs=1):
        model = DynamicWeighting(LABELS, 4, n_runs, strategy="dynamic",
                                 config=ModelConfig(tie_tolerance=tolerance,
                                                    threshold=threshold))
        objects = [(CRACKLE, 0), (TALK, 0), (TALK, 0), (YELL, 0)]
        for frame in range(80):
            step = obs(objects, present=[True, True, True, frame >= 30])
            order = model.step(repeat_runs(step, n_runs))
            if frame == 29:
                assert order.focus[0] == 0 and order.weights[0, 0] == 1.0
            if order.focus[0] == 3:
                return frame - 30 + 1                    # the yeller's incongruent frames
        return None

    assert first_turn_to_yeller(0.0) == 21    # Eq. (9) is 1.0 in double precision from n = 21
    assert first_turn_to_yeller(1e-3) == 6    # w(6) = 0.99939 is within 1e-3 of 1
    # a tie is only among weights past the threshold (Eq. 10): w(5) = 0.9955 is within
    # 0.019 of 1 but below 0.999, w(6) is past it; both steps, one run and a batch
    for n_runs in (1, 2):
        assert first_turn_to_yeller(0.019, threshold=0.999, n_runs=n_runs) == 6
    with pytest.raises(ValueError, match=r"tie_tolerance must be a number in \[0, 0.02\)"):
        ModelConfig(tie_tolerance=0.5)


def test_newest_selection_prefers_the_latest_incongruent_object():
    # The fire (slot 2) has been incongruent for long; a yell (slot 0) starts: once its
    # weight crosses the threshold it takes the focus under "newest"; under "max_weight"
    # only when its weight reaches the fire's, exactly 1 in double precision from n = 21.
    def play(selection):
        model = DynamicWeighting(LABELS, 4, config=frame_labels(selection=selection))
        calm = obs([(TALK, 0), (TALK, 0), (CRACKLE, 0), (TALK, 0)], azimuth=[1, 2, 3, 4])
        yell = obs([(YELL, 0), (TALK, 0), (CRACKLE, 0), (TALK, 0)], azimuth=[1, 2, 3, 4])
        run_frames(model, [calm] * 30)
        return [o.focus[0] for o in run_frames(model, [yell] * 30)]

    assert play("newest")[4:] == [0] * 26
    assert play("max_weight") == [2] * 20 + [0] * 10


def test_reflex_turns_to_each_sound_onset():
    model = DynamicWeighting(LABELS, 2, strategy="reflex")
    quiet = obs([(0, 0), (0, 0)], azimuth=[1.0, 2.0], active=[0, 0])
    first = obs([(TALK, 0), (0, 0)], azimuth=[1.0, 2.0], active=[1, 0])
    both = obs([(TALK, 0), (TALK, 0)], azimuth=[1.0, 2.0], active=[1, 1])
    outs = run_frames(model, [quiet, first, first, both, both])
    assert [o.focus[0] for o in outs] == [-1, 0, 0, 1, 1]
    assert [bool(o.triggered[0]) for o in outs] == [False, True, False, True, False]


def test_absent_objects_cannot_take_the_focus():
    model = DynamicWeighting(LABELS, 3, strategy="binary")
    out = model.step(obs([(TALK, 0), (TALK, 0), (CRACKLE, 0)], present=[1, 1, 0]))
    assert not out.triggered[0]


# ---------------------------------------------------------------- labelling options
def test_window_labelling_filters_single_frame_errors():
    config = ModelConfig(labelling="window", window_frames=5, count="objects")
    model = DynamicWeighting(LABELS, 3, strategy="binary", config=config)
    normal = obs([(TALK, 0), (TALK, 0), (TALK, 0)])
    glitch = obs([(TALK, 0), (TALK, 0), (YELL, 0)])
    outs = run_frames(model, [normal] * 5 + [glitch] + [normal] * 3)
    assert not any(o.triggered[0] for o in outs)
    frame = DynamicWeighting(LABELS, 3, strategy="binary", config=frame_labels())
    assert any(o.triggered[0] for o in run_frames(frame, [normal] * 5 + [glitch]))


def test_window_labelling_takes_narrow_label_arrays_with_many_runs():
    # GEPE hands int8 labels; the vote index must not be computed in int8
    config = ModelConfig(labelling="window", window_frames=4)
    n_runs = 300
    model = DynamicWeighting(LABELS, 2, n_runs, config=config)
    labels = np.broadcast_to(np.array([TALK, PERSON], dtype=np.int8), (n_runs, 2, 2)).copy()
    frame = Observations(azimuth=np.zeros((n_runs, 2)), labels=labels,
                         present=np.ones((n_runs, 2), bool), active=np.ones((n_runs, 2), bool))
    for _ in range(6):
        out = model.step(frame)
    assert (out.weights == out.weights[0]).all()


def test_window_restarts_when_the_expert_loses_its_input():
    config = ModelConfig(labelling="window", window_frames=9)
    model = DynamicWeighting(LABELS, 1, config=config)
    seen = Observations(azimuth=np.zeros((1, 1)), labels=np.array([[[TALK, PERSON]]]),
                        present=np.ones((1, 1), bool), active=np.ones((1, 1), bool),
                        sensed=np.array([[[True, True]]]))
    unseen = Observations(azimuth=np.zeros((1, 1)), labels=np.array([[[TALK, 0]]]),
                          present=np.ones((1, 1), bool), active=np.ones((1, 1), bool),
                          sensed=np.array([[[True, False]]]))
    space = CategorySpace(LABELS)
    run_frames(model, [seen] * 8)
    assert model.step(unseen).category[0, 0] == space.encode(np.array([TALK, 0]))


# ---------------------------------------------------------------- environments
def test_environment_switch_keeps_counts_and_pools_similar_ones():
    config = ModelConfig(pool_similar=True)
    model = DynamicWeighting(LABELS, 4, config=config, n_environments=3)
    # Environment 0: three talkers and a crackling fire.
    model.step(obs([(TALK, 0), (TALK, 0), (TALK, 0), (CRACKLE, 0)]))
    model.switch_environment(1)
    assert model.memory[0, 0].sum() == 4 and model.member.sum() == 0
    # Environment 1 holds a talker and a fire, both known in environment 0, so the two
    # are similar and pooled: p(crackle) = 2/6 < K = 1/2. Alone, p = 1/2 = K.
    pair = obs([(TALK, 0), (CRACKLE, 0), (0, 0), (0, 0)], present=[1, 1, 0, 0])
    np.testing.assert_array_equal(model.step(pair).incongruent[0], [False, True, False, False])
    unpooled = DynamicWeighting(LABELS, 4, n_environments=3)
    unpooled.step(obs([(TALK, 0), (TALK, 0), (TALK, 0), (CRACKLE, 0)]))
    unpooled.switch_environment(1)
    assert not unpooled.step(pair).incongruent.any()
    # Environment 2 has a yell, never heard in 0 or 1: nothing to pool, p = 1/2 = K.
    model.switch_environment(2)
    yell = obs([(TALK, 0), (YELL, 0), (0, 0), (0, 0)], present=[1, 1, 0, 0])
    assert not model.step(yell).incongruent.any()
    # Back to environment 0: what was learnt there is still there.
    model.switch_environment(0)
    assert model.memory[0, 0].sum() == 4 and model.memory[0, 1].sum() == 2
    with pytest.raises(ValueError, match=r"environment must be in \[0, 3\)"):
        model.switch_environment(3)


@pytest.mark.parametrize("n_runs", [1, 2])
def test_an_environment_switch_loses_the_focus_and_the_head_keeps_its_order(n_runs):
    model = DynamicWeighting(LABELS, 2, n_runs, strategy="binary", n_environments=2)
    fire = obs([(TALK, 0), (CRACKLE, 0)], azimuth=[0.1, 0.5], present=[0, 1])
    assert (model.step(repeat_runs(fire, n_runs)).focus == 1).all()
    model.switch_environment(1)
    assert (model.focus == -1).all() and (model.motor == 0.5).all()
    # a new object in slot 0 is a head movement: the focus goes to it from none
    talker = obs([(TALK, 0), (0, 0)], azimuth=[-2.0, 0.0], present=[1, 0])
    order = model.step(repeat_runs(talker, n_runs))
    assert (order.focus == 0).all() and (order.azimuth == -2.0).all()


def test_observation_counting_accumulates_frames():
    model = DynamicWeighting(LABELS, 2, config=ModelConfig(count="observations"))
    run_frames(model, [obs([(TALK, 0), (0, 0)], present=[1, 0])] * 10)
    out = model.step(obs([(TALK, 0), (YELL, 0)]))
    # p(yell) = 1/12 < 1/2: incongruent; p(talk) = 11/12.
    np.testing.assert_array_equal(out.incongruent[0], [False, True])


# ---------------------------------------------------------------- batch axis
def random_frames(rng, n_frames, n_runs, J):
    for _ in range(n_frames):
        labels = np.stack([rng.integers(0, 4, (n_runs, J)), rng.integers(0, 3, (n_runs, J))], -1)
        present = rng.random((n_runs, J)) < 0.8
        yield Observations(azimuth=rng.uniform(-3, 3, (n_runs, J)), labels=labels,
                           present=present, active=present & (labels[..., 0] != 0))


@pytest.mark.parametrize("strategy", ["dynamic", "binary", "reflex"])
@pytest.mark.parametrize("config", [ModelConfig(), ModelConfig(count="objects", idle="rest"),
                                    ModelConfig(labelling="window", window_frames=4),
                                    ModelConfig(count="observations", category_set="accumulated"),
                                    ModelConfig(empty_label="unknown")])
def test_batch_equals_runs_one_by_one(strategy, config):
    frames = list(random_frames(np.random.default_rng(3), 60, 5, 4))
    batch = DynamicWeighting(LABELS, 4, 5, strategy, config)
    singles = [DynamicWeighting(LABELS, 4, 1, strategy, config) for _ in range(5)]
    for o in frames:
        out = batch.step(o)
        for r, single in enumerate(singles):
            one = single.step(Observations(o.azimuth[r:r + 1], o.labels[r:r + 1],
                                           o.present[r:r + 1], o.active[r:r + 1]))
            assert one.focus[0] == out.focus[r]
            assert one.azimuth[0] == out.azimuth[r]
            np.testing.assert_array_equal(one.weights[0], out.weights[r])


@pytest.mark.parametrize("strategy", ["dynamic", "binary", "reflex"])
@pytest.mark.parametrize("config", [
    ModelConfig(), ModelConfig(window_frames=3), frame_labels(), ModelConfig(count="others"),
    ModelConfig(comparison="inclusive", alone_incongruent=False),
    ModelConfig(time_index="category", idle="rest"), ModelConfig(members="present"),
    ModelConfig(selection="newest", unperceived="category"), ModelConfig(tie_tolerance=0.01)])
def test_one_robot_steps_as_a_batch_does(strategy, config):
    # One robot in one environment is stepped slot by slot in plain Python; in a batch of
    # two (the arrays' path) its run gives the same orders, weights, congruence,
    # categories and state to the bit, with the experts' inputs coming and going (sensed),
    # slots retired and the environment entered anew on the way.
    rng = np.random.default_rng(11)
    J = 5
    single = DynamicWeighting(LABELS, J, 1, strategy, config, rest_azimuth=0.4)
    batch = DynamicWeighting(LABELS, J, 2, strategy, config, rest_azimuth=0.4)
    assert single._one and not batch._one
    for frame in range(300):
        labels = np.stack([rng.integers(0, 4, (2, J)), rng.integers(0, 3, (2, J))], -1)
        present = rng.random((2, J)) < 0.8
        sensed = rng.random((2, J, 2)) < 0.9
        o = Observations(azimuth=rng.uniform(-3, 3, (2, J)), labels=labels, present=present,
                         active=present & (labels[..., 0] != 0), sensed=sensed)
        one = single.step(Observations(o.azimuth[:1], o.labels[:1], o.present[:1],
                                       o.active[:1], o.sensed[:1]))
        both = batch.step(o)
        for name in ("azimuth", "focus", "triggered", "weights", "incongruent", "category"):
            ours, theirs = getattr(one, name), getattr(both, name)[:1]
            assert ours.dtype == theirs.dtype and ours.tobytes() == np.ascontiguousarray(
                theirs).tobytes(), (frame, name)
        for name in ("n", "member", "category"):
            assert np.array_equal(getattr(single, name), getattr(batch, name)[:1]), (frame, name)
        if frame % 37 == 36:
            retired = rng.random(J) < 0.4
            single.retire(retired[None])
            batch.retire(np.stack([retired, ~retired]))
        if frame == 150:  # coming back to the one environment: its objects are new
            single.switch_environment(0)
            batch.switch_environment(0, runs=np.array([True, False]))


def test_one_robot_takes_the_batched_step_for_options_its_own_step_does_not_know(monkeypatch):
    # every option is named as taken by the one-robot step, or taken at some values only
    from dataclasses import fields

    from dwmod import model as model_module
    names = {option.name for option in fields(ModelConfig)}
    assert names == model_module._ONE_ROBOT_ANY_VALUE | set(model_module._ONE_ROBOT_OPTIONS)
    assert DynamicWeighting(LABELS, 3)._one
    assert not DynamicWeighting(LABELS, 3, config=ModelConfig(count="observations"))._one
    assert not DynamicWeighting(LABELS, 3, config=ModelConfig(pool_similar=True))._one
    assert not DynamicWeighting(LABELS, 3, n_runs=2)._one
    # an option added to ModelConfig and not yet to the one-robot step: the batched one
    monkeypatch.setattr(model_module, "_ONE_ROBOT_ANY_VALUE",
                        model_module._ONE_ROBOT_ANY_VALUE - {"threshold"})
    assert not DynamicWeighting(LABELS, 3)._one


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 2**32 - 1), st.sampled_from(["dynamic", "binary", "reflex"]))
def test_weights_in_range_and_no_warnings_for_random_inputs(seed, strategy):
    model = DynamicWeighting(LABELS, 4, 3, strategy)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        for o in random_frames(np.random.default_rng(seed), 40, 3, 4):
            out = model.step(o)
            assert ((out.weights >= -1) & (out.weights <= 1)).all()
            assert ((out.focus >= -1) & (out.focus < 4)).all()


# ---------------------------------------------------------------- validation
def test_bad_inputs_are_rejected_with_the_field_named():
    model = DynamicWeighting(LABELS, 2)
    with pytest.raises(ValueError, match="labels must have shape"):
        model.step(obs([(TALK, 0)]))
    with pytest.raises(ValueError, match=r"labels must be in \[0, label_counts\)"):
        model.step(obs([(TALK, 5), (TALK, 0)]))
    with pytest.raises(ValueError, match="ModelConfig.idle must be one of"):
        ModelConfig(idle="sleep")
    for threshold in (1.5, "0.9"):
        with pytest.raises(ValueError, match=r"ModelConfig.threshold must be a number in \(0, 1\)"):
            ModelConfig(threshold=threshold)
    with pytest.raises(ValueError, match="n_runs must be an integer >= 1"):
        DynamicWeighting(LABELS, 2, n_runs=0)
    with pytest.raises(ValueError, match="labels must be integers"):
        model.step(replace(obs([(TALK, 0), (TALK, 0)]),
                           labels=np.full((1, 2, 2), 1.5)))
    with pytest.raises(ValueError, match=r"sensed must have shape \(1, 2, 2\)"):
        model.step(replace(obs([(TALK, 0), (TALK, 0)]), sensed=np.ones((1, 2), bool)))
    with pytest.raises(TypeError, match=r"the class BinaryStrategy \(give an instance"):
        DynamicWeighting(LABELS, 2, strategy=STRATEGIES["binary"])


def test_a_strategy_that_breaks_the_interface_is_named():
    class Transposed(Strategy):
        def weights(self, inputs):
            return np.zeros(inputs.n.shape[::-1])

    class TooLarge(Strategy):
        def weights(self, inputs):
            return np.full(inputs.n.shape, 5.0)

    class NotANumber(Strategy):
        def weights(self, inputs):
            return np.full(inputs.n.shape, np.nan)

    frame = obs([(TALK, 0), (TALK, 0), (CRACKLE, 0)])
    with pytest.raises(ValueError, match=r"Transposed.weights must return shape "
                                         r"\(n_runs, n_objects\) = \(1, 3\), got \(3, 1\)"):
        DynamicWeighting(LABELS, 3, strategy=Transposed()).step(frame)
    with pytest.raises(ValueError, match=r"TooLarge.weights must be in \[-1, 1\]"):
        DynamicWeighting(LABELS, 3, strategy=TooLarge()).step(frame)
    with pytest.raises(ValueError, match=r"NotANumber.weights must be in \[-1, 1\] \(NaN"):
        DynamicWeighting(LABELS, 3, strategy=NotANumber()).step(frame)


def test_retired_slots_are_free_and_their_objects_still_counted():
    model = DynamicWeighting(LABELS, 3, strategy="binary")
    model.step(obs([(TALK, 0), (TALK, 0), (CRACKLE, 0)], azimuth=[0.1, 0.2, 0.3]))
    assert model.focus[0] == 2
    model.retire(np.array([[False, False, True]]))
    assert not model.member[0, 2] and model.focus[0] == -1 and model.motor[0] == 0.3
    # The slot now holds a new crackling object: with the old fire still counted,
    # p(crackle) = 2/4 = K, congruent; a fresh model would call it incongruent (1/3 < 1/2).
    out = model.step(obs([(TALK, 0), (TALK, 0), (CRACKLE, 0)], azimuth=[0.1, 0.2, -0.5]))
    assert not out.incongruent[0, 2]
    fresh = DynamicWeighting(LABELS, 3, strategy="binary")
    assert fresh.step(obs([(TALK, 0), (TALK, 0), (CRACKLE, 0)])).incongruent[0, 2]


@pytest.mark.parametrize("n_runs", [1, 2])
def test_unsigned_labels_make_the_same_categories(n_runs):
    labels = [(TALK, PERSON), (CRACKLE, FIRE)]
    categories = []
    for dtype in (np.int64, np.uint8, np.uint64):
        model = DynamicWeighting(LABELS, 2, n_runs, config=frame_labels())
        step = repeat_runs(obs(labels), n_runs)
        model.step(Observations(step.azimuth, step.labels.astype(dtype), step.present,
                                step.active))
        categories.append(model.category.tolist())
    assert categories[0] == categories[1] == categories[2]


@pytest.mark.parametrize("n_runs", [1, 2])
def test_a_retired_object_is_not_counted_when_only_present_objects_are(n_runs):
    # two talkers and a fire; the fire's slot retired and given to a third talker: with
    # members="present" the old fire is gone, and the new talker's category is common
    model = DynamicWeighting(LABELS, 3, n_runs, strategy="binary",
                             config=ModelConfig(members="present"))
    model.step(repeat_runs(obs([(TALK, 0), (TALK, 0), (CRACKLE, 0)]), n_runs))
    model.retire(np.tile([False, False, True], (n_runs, 1)))
    out = model.step(repeat_runs(obs([(TALK, 0), (TALK, 0), (CRACKLE, 0)]), n_runs))
    assert out.incongruent[:, 2].all()   # 1 of 3 crackling: rare, the old fire uncounted
    assert not model.memory.any()


def test_a_frame_with_no_label_at_all_keeps_the_category_by_default():
    # Two talkers and a third that falls silent while unseen: (∅, ∅) carries no category
    # information by default; read as a category, it makes the silent one unique.
    talk = obs([(TALK, 0), (TALK, 0), (TALK, 0)])
    silent = obs([(TALK, 0), (TALK, 0), (0, 0)])
    keep = DynamicWeighting(LABELS, 3, config=frame_labels())
    run_frames(keep, [talk] * 3)
    assert not keep.step(silent).incongruent.any()
    assert keep.category[0, 2] == CategorySpace(LABELS).encode(np.array([TALK, 0]))
    literal = DynamicWeighting(LABELS, 3, config=frame_labels(unperceived="category"))
    run_frames(literal, [talk] * 3)
    assert literal.step(silent).incongruent[0, 2]


def test_three_modalities_make_finer_categories():
    # Audio, visual and a third label (e.g. an action: 1 walking, 2 falling): two talking
    # persons, one of them falling. With two modalities both share one category; the third
    # modality makes the falling one unique, hence incongruent.
    two = DynamicWeighting((4, 3), 3).step(obs([(TALK, PERSON), (TALK, PERSON), (TALK, PERSON)]))
    three = DynamicWeighting((4, 3, 3), 3).step(
        obs([(TALK, PERSON, 1), (TALK, PERSON, 1), (TALK, PERSON, 2)]))
    assert not two.incongruent.any()
    np.testing.assert_array_equal(three.incongruent[0], [False, False, True])
