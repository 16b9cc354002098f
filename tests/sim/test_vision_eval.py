"""``dwmod vision-eval``: the suite runs, scores what it claims, and writes its files."""

import json

import numpy as np
import pytest

from robot.camera import CameraIntrinsics
from robot.vision import VisionConfig, VisualLabelExpert
from sim import vision_eval
from sim.cli import main


@pytest.fixture(scope="module")
def quick_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("vision-eval")
    assert main(["vision-eval", "--quick", "--out", str(out)]) == 0
    return out


def test_the_quick_run_writes_vision_json_and_the_plots(quick_run):
    assert (quick_run / "vision_eval.png").stat().st_size > 0
    assert (quick_run / "bearing_error.png").stat().st_size > 0
    result = json.loads((quick_run / "vision.json").read_text())
    for key in ("label_accuracy", "bearing_rms_deg", "recall", "precision",
                "injected_error_rate", "ms_per_frame"):
        assert np.isfinite(result[key])
    assert not list(quick_run.glob(".staging-*"))  # committed atomically


def test_the_headline_numbers_meet_the_acceptance(quick_run):
    result = json.loads((quick_run / "vision.json").read_text())
    assert result["label_accuracy"] >= 0.99
    assert result["bearing_rms_deg"] <= 1.0
    assert result["recall"] >= 0.99 and result["precision"] >= 0.99
    assert result["injected_error_labels"] >= 10_000
    # ε = 0.4 within a 99 % binomial interval over that many labels (± 3.3 σ)
    n = result["injected_error_labels"]
    assert abs(result["injected_error_rate"] - 0.4) <= 2.58 * np.sqrt(0.4 * 0.6 / n) + 1e-9


def test_the_headline_set_is_what_the_docs_say(quick_run):
    result = json.loads((quick_run / "vision.json").read_text())
    rows = [o for o in result["objects"] if o["group"] == "single" and o["resolution"] == "160x120"
            and 1.0 <= o["distance_m"] <= 4.0 and not o["clipped"] and o["true"] != "none"
            and o["occlusion"] <= vision_eval.FULL_VIEW_MAX_OCCLUSION]
    assert len(rows) == result["headline_frames"] > 0
    assert np.mean([o["label"] == o["true"] for o in rows]) == result["label_accuracy"]


def test_an_object_hidden_behind_another_is_scored_as_the_empty_label(quick_run):
    result = json.loads((quick_run / "vision.json").read_text())
    hidden = [o for o in result["objects"] if o["group"] == "occlusion" and o["occlusion"] > 0.99]
    assert hidden and all(o["true"] == "none" for o in hidden)


def test_partly_hidden_objects_are_measured_as_partly_hidden(quick_run):
    # each object's pixels alone (the others parked) against those the scene shows
    result = json.loads((quick_run / "vision.json").read_text())
    behind = [o["occlusion"] for o in result["objects"] if o["group"] == "occlusion"]
    assert any(0.1 < occlusion < 0.9 for occlusion in behind)


def test_each_timed_call_looks_at_the_image(monkeypatch):
    expert = VisualLabelExpert(VisionConfig(), CameraIntrinsics(160, 120))
    looks = []
    look = expert._look
    monkeypatch.setattr(expert, "_look", lambda *args: looks.append(1) or look(*args))
    case = next(c for c in vision_eval.cases(True, np.random.default_rng(0))
                if c.group == "single" and c.size == (160, 120))
    vision_eval.evaluate_case(case, expert, np.random.default_rng(0))
    assert len(looks) == 1 + vision_eval.TIMED_REPEATS


def test_a_bad_seed_is_refused_before_anything_is_written(tmp_path, capsys):
    out = tmp_path / "never"
    assert main(["vision-eval", "--quick", "--seed", "-1", "--out", str(out)]) == 2
    assert "--seed" in capsys.readouterr().err
    assert not out.exists()


def test_a_bin_with_nothing_to_score_reads_as_a_dash():
    """A fully hidden object has no detection to count for recall: "-", not "nan%"."""
    row = {"objects": 1, "label_accuracy": 1.0, "recall": float("nan"),
           "precision": float("nan"), "bearing_rms_deg": float("nan")}
    tables = {key: [dict(row, **{field: value})] for key, field, value in (
        ("distance", "distance_m", 2.0), ("position", "position", "centre"),
        ("resolution", "resolution", "160x120"), ("kind", "kind", "person"),
        ("occlusion", "occlusion", "[0.98, 1.00]"))}
    tables["side_by_side"] = {"objects": 2, "label_accuracy": 1.0}
    text = vision_eval.format_table(tables)
    assert "nan" not in text
    assert text.splitlines()[2].split() == ["2", "m", "1", "100.0%", "-", "-", "-"]
    assert "[0.98, 1.00]       1   100.0%       -" in text
