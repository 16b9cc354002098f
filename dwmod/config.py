"""The model's options: every choice the paper leaves open is a named field here.

Each default is the reading closest to the paper's text, with one exception: labels are
voted over a short window (``labelling``) before they make a category, because with the
paper's 40 % per-frame errors the literal per-frame reading almost never lets a weight
reach the motor threshold in time (the fire is faced within 1 s of ignition in 1 % of
label-level runs), while the paper's Fig. 5 shows the dynamic strategy following the
ideal schedule. The docstring of each field says why, and what the authors' later public
code (the Head Turning Modulation model, HTM) chose instead.
"""

from __future__ import annotations

from dataclasses import dataclass

_CHOICES = {
    "count": ("objects", "others", "observations"),
    "category_set": ("present", "accumulated"),
    "comparison": ("strict", "inclusive"),
    "time_index": ("congruence", "category"),
    "idle": ("hold", "rest"),
    "labelling": ("window", "frame"),
    "members": ("environment", "present"),
    "selection": ("max_weight", "newest"),
    "unperceived": ("keep", "category"),
    "empty_label": ("label", "unknown"),
}


@dataclass(frozen=True)
class ModelConfig:
    """Options of the Dynamic Weighting model.

    Attributes
    ----------
    count : {"objects", "others", "observations"}
        What the frequency of Eq. (5) counts. ``"objects"`` (default): Eq. (5) as written,
        |c| the number of objects of the environment whose category is c and N_i the
        number of objects (Eq. 2 and 4 define c as a set of objects and N_i as "the
        number of detected objects"; the authors' later code, HTM, does the same).
        ``"others"``: the object is compared with the *other* objects,
        p = (|c| - 1) / (N_i - 1), a literal reading of the paper's sentence "an
        audiovisual object o_j will be classified as incongruent if other objects
        belonging to the same category c(a_j, v_j) have not been detected". It makes
        an object incongruent more readily (two pairs of categories are all incongruent).
        ``"observations"``: object-frames accumulated since the environment began, so a
        category's frequency is how often it has been perceived.
    alone_incongruent : bool
        With ``count="objects"``, whether the only object of an environment is
        incongruent (default True). Eq. (5) gives it p = 1 = K, congruent under ``<``;
        the paper's definition above calls it incongruent (no other object shares its
        category), and its Fig. 5 shows the robot turning to the first person it hears.
    category_set : {"present", "accumulated"}
        What 𝒞 of Eq. (8) holds. ``"present"`` (default): the categories that at least
        one object of the environment has now, so Eq. (6) sums to 1 over 𝒞 and
        K = 1/|𝒞| compares with an even share (HTM). ``"accumulated"``: every category
        ever perceived in the environment, as the last lines of Algorithm 1 add them.
    comparison : {"strict", "inclusive"}
        Eq. (7) reads ``p < K`` (default, the paper); HTM uses ``p <= K``.
    time_index : {"congruence", "category"}
        What restarts the time index n of Eq. (9) at 1. ``"congruence"`` (default): n
        counts the frames since the object's congruence last changed, i.e. since the
        function of Eq. (9) now in use was selected (Fig. 3: "depending on the object
        congruence, one of the two functions is selected"). ``"category"``: also restart
        when the object's category changes (HTM), which filters spurious categories
        harder but delays true detections when labels are noisy.
    idle : {"hold", "rest"}
        Motor order when no object crosses the threshold. ``"hold"`` (default): Eq. (10),
        θ_m[n] = θ_m[n-1]. ``"rest"``: return to the rest azimuth, as HTM does and as the
        "resting state 0" of the paper's Fig. 5 suggests.
    labelling : {"window", "frame"}
        How noisy per-frame labels become an object's category. ``"window"`` (default):
        per modality, the most frequent label the expert gave over the last
        ``window_frames`` frames (frames the object was absent, or the expert had no
        input for it, give no vote; a window whose expert has no input now starts afresh
        when the input comes back). HTM likewise averages classifier outputs over 10
        frames.
        ``"frame"``: the category is the frame's labels (a_j, v_j) as the generator of
        §IV-A gives them, the literal reading. At ε = 40 % both labels of an object are
        right on only 36 % of frames, so with three or four objects some category changes
        on nearly every frame, congruence flickers, n restarts and Eq. (9) seldom reaches
        0.98: on the bundled scenario the events of the ideal schedule are faced 2.6 s
        late on average and the fire within 1 s of its ignition in 1 % of runs
        (``dwmod reproduce --set labelling=frame --set selection=newest``), not after
        the ~100 ms of §III-B.2.
    window_frames : int
        Window length for ``labelling="window"``, frames, >= 1. Default 20 (400 ms): at
        ε = 40 % with four labels (∅ included) a wrong label wins a 10-frame vote on 4 %
        of frames and a 20-frame vote on 0.6 %; each such flip can restart an object's n.
        The cost is latency on a true change of label (about ``window_frames / 2``
        frames); a new object's first frames vote alone, so its first decision still
        comes on its 5th frame.
    members : {"environment", "present"}
        Which objects are counted in Eq. (5). ``"environment"`` (default): every object
        detected in the environment so far, with the last category it had (Eq. 2: the
        environment is the set of its detected objects). ``"present"``: only objects
        present on this frame.
    selection : {"max_weight", "newest"}
        Which object takes the focus when several weights exceed the threshold.
        ``"max_weight"`` (default): Algorithm 1's max_j w(o_j), ties to the smallest n.
        Eq. (9) reaches exactly 1 in double precision from n = 21 (0.42 s), so among
        objects incongruent for longer than that the newest wins: §IV-B's robot turns to
        o1 when it starts yelling although the fire o3 is still incongruent. An object
        whose incongruence has just (re)started has the smaller weight and cannot take
        the focus from a settled one for those 0.42 s, which keeps a brief category flip
        from turning the head. ``"newest"``: the one whose incongruence began last
        (smallest n) at once, as one HTM version does. Ties keep the current focus in
        both.
    tie_tolerance : float
        With ``selection="max_weight"``, weights within this of the largest and above the
        threshold are tied for the focus, so the smallest n among them takes it; in
        [0, 0.02). 0 (default): the literal max_j w(o_j), under which a newer
        incongruent object ties with a saturated one only once its own weight is 1.0 in
        double precision, 21 frames (0.42 s) after its incongruence began, and an older
        incongruent object holds the focus meanwhile. 1e-3 ties it on its 6th incongruent frame (w = 0.99939), a frame
        after it crosses the 0.98 threshold; what that did at the label level and in the
        closed loop is in ``docs/cosim-variants.md``.
    unperceived : {"keep", "category"}
        A frame on which every expert reports ∅ for a present object (silent and out of
        view, or an error to ∅ while unseen). ``"keep"`` (default): it carries no
        category information and the object keeps the category it had; one HTM version
        leaves such (none, none) objects out of the counts likewise. ``"category"``: the
        all-empty tuple is a category like any other (𝒜 and 𝒱 of Eq. 12 include ∅), so
        a person falling silent out of view becomes the only object of its category.
    empty_label : {"label", "unknown"}
        What the empty label ∅ of a modality means in a category. ``"label"`` (default):
        a label like the others (𝒜 and 𝒱 of Eq. 12 include it), so a person heard out of
        view, (talking, ∅), is of another category than one heard and seen, (talking,
        person). ``"unknown"``: the expert does not know, so ∅ agrees with any label: |c|
        of Eq. (5) counts the objects whose categories agree with c in every modality in
        which both have a label (an object agrees with its own category), and 𝒞 of Eq. (8)
        leaves out a held category that another held category refines (has its labels
        and more). A (talking, ∅) object then counts with the persons talking, and a
        (crackling, ∅) fire stays rare.
    threshold : float
        Motor threshold of Eq. (10), in (0, 1); 0.98 in the paper.
    pool_similar : bool
        Add to the current environment's counts those of past environments that are
        similar to it: every category now held by the current environment's objects has
        been seen in the past one (HTM's rule). Default False (the paper has one
        environment).
    """

    count: str = "objects"
    category_set: str = "present"
    comparison: str = "strict"
    time_index: str = "congruence"
    idle: str = "hold"
    labelling: str = "window"
    window_frames: int = 20
    members: str = "environment"
    selection: str = "max_weight"
    unperceived: str = "keep"
    empty_label: str = "label"
    alone_incongruent: bool = True
    threshold: float = 0.98
    pool_similar: bool = False
    tie_tolerance: float = 0.0

    def __post_init__(self):
        for name, allowed in _CHOICES.items():
            value = getattr(self, name)
            if value not in allowed:
                raise ValueError(
                    f"ModelConfig.{name} must be one of {', '.join(map(repr, allowed))}, "
                    f"got {value!r}"
                )
        if isinstance(self.window_frames, bool) or not isinstance(self.window_frames, int) \
                or self.window_frames < 1:
            raise ValueError(
                f"ModelConfig.window_frames must be an integer >= 1, got {self.window_frames!r}"
            )
        if isinstance(self.threshold, bool) or not isinstance(self.threshold, (int, float)) \
                or not (0.0 < self.threshold < 1.0):
            raise ValueError(f"ModelConfig.threshold must be a number in (0, 1), "
                             f"got {self.threshold!r}")
        if isinstance(self.tie_tolerance, bool) or not isinstance(self.tie_tolerance, (int, float)) \
                or not (0.0 <= self.tie_tolerance < 0.02):
            raise ValueError(f"ModelConfig.tie_tolerance must be a number in [0, 0.02), "
                             f"got {self.tie_tolerance!r}")
        if not isinstance(self.alone_incongruent, bool):
            raise ValueError("ModelConfig.alone_incongruent must be true or false, "
                             f"got {self.alone_incongruent!r}")
        if not isinstance(self.pool_similar, bool):
            raise ValueError(
                f"ModelConfig.pool_similar must be true or false, got {self.pool_similar!r}"
            )

    @classmethod
    def choices(cls) -> dict[str, tuple[str, ...]]:
        """The allowed values of every multiple-choice option."""
        return dict(_CHOICES)
