"""``dwmod reproduce`` end to end, its outputs, determinism and bad input."""

import json
import re
from pathlib import Path

import pytest
import yaml

from sim.cli import main
from sim.errors import InputError
from sim.scenario import bundled_scenario_path

FIRE = bundled_scenario_path("fire")


def reproduce(tmp_path, *args, out="out"):
    return main(["reproduce", "--out", str(tmp_path / out), *args])


def test_table_files_and_results(tmp_path, capsys):
    assert reproduce(tmp_path, "--runs", "20", "--seed", "3") == 0
    printed = capsys.readouterr()
    lines = printed.out.strip().splitlines()
    assert lines[0] == "Scenario 'fire', 20 runs, ε = 0.4, seed 3"
    assert [line.split()[0] for line in lines[3:7]] == ["ideal", "binary", "dynamic", "reflex"]
    assert "10.3" in lines[4] and "6.1" in lines[5]
    out = tmp_path / "out"
    assert sorted(p.name for p in out.iterdir()) == [
        "fig3_weights.png", "fig4_timeline.png", "fig5_mean_focus.png", "moves.csv",
        "results.json"]
    results = json.loads((out / "results.json").read_text())
    assert results["scenario"] == "fire" and results["runs"] == 20
    assert results["error_rate"] == 0.4 and results["seed"] == 3
    assert results["ideal_moves"] == 4
    for name in ("binary", "dynamic", "reflex"):
        assert {"mean_moves", "var_moves", "on_target_fraction",
                "latency_frames_mean"} <= set(results["strategies"][name])
    csv = (out / "moves.csv").read_text().splitlines()
    assert csv[0] == "run,binary,dynamic,reflex" and len(csv) == 21
    assert (out / "fig5_mean_focus.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    # the statistics are those of the runs written beside them: the mean and the
    # population variance (ddof=0, as the paper's) of each strategy's moves per run
    import numpy as np
    moves = np.array([row.split(",")[1:] for row in csv[1:]], dtype=float)
    for k, name in enumerate(("binary", "dynamic", "reflex")):
        stats = results["strategies"][name]
        assert stats["mean_moves"] == pytest.approx(moves[:, k].mean(), abs=1e-12)
        assert stats["var_moves"] == pytest.approx(np.var(moves[:, k]), abs=1e-12)
    assert moves[:, 0].var() > 0 and moves[:, 0].mean() > moves[:, 1].mean()
    # the reflex faces o1 and the fire at their onsets, and never o1 yelling nor the fire
    # after it (no onset): half the ideal events missed, in the table too
    assert results["strategies"]["reflex"]["missed_event_fraction"] == 0.5
    assert lines[6].split()[-1] == "0.500"


def test_strategy_picks_the_rows_and_takes_a_registered_one(tmp_path, capsys, monkeypatch):
    from dwmod import STRATEGIES
    from dwmod.weights import DynamicStrategy

    class Halved(DynamicStrategy):
        """Eq. (9) at half the pace."""
        name = "halved"

        def weights(self, inputs):
            return super().weights(type(inputs)(inputs.n // 2, inputs.incongruent, inputs.onset))

    monkeypatch.setitem(STRATEGIES, "halved", Halved)
    assert reproduce(tmp_path, "--runs", "8", "--strategy", "halved,dynamic") == 0
    lines = capsys.readouterr().out.strip().splitlines()
    assert [line.split()[0] for line in lines[3:6]] == ["ideal", "halved", "dynamic"]
    assert "6.1" in lines[5] and "10.3" not in lines[4]   # the paper's figure by its strategy
    results = json.loads((tmp_path / "out" / "results.json").read_text())
    assert list(results["strategies"]) == ["halved", "dynamic"]
    assert (tmp_path / "out" / "moves.csv").read_text().splitlines()[0] == "run,halved,dynamic"
    # the same runs of dynamic as with the default strategies
    assert reproduce(tmp_path, "--runs", "8", out="all") == 0
    every = json.loads((tmp_path / "all" / "results.json").read_text())["strategies"]
    assert every["dynamic"] == results["strategies"]["dynamic"]


def test_same_seed_identical_results_whatever_the_batch_size(tmp_path, capsys):
    for out, batch in (("a", "16"), ("b", "16"), ("c", "5")):
        assert reproduce(tmp_path, "--runs", "16", "--batch-size", batch, out=out) == 0
    a, b, c = ((tmp_path / o / "results.json").read_bytes() for o in "abc")
    assert a == b == c
    assert reproduce(tmp_path, "--runs", "16", "--seed", "1", out="d") == 0
    assert (tmp_path / "d" / "results.json").read_bytes() != a


def test_sweep_and_model_options(tmp_path, capsys):
    assert reproduce(tmp_path, "--runs", "4", "--sweep", "--set", "idle=rest",
                     "--set", "window_frames=4", "--set", "labelling=window") == 0
    results = json.loads((tmp_path / "out" / "results.json").read_text())
    assert results["sweep"]["error_rates"] == [0.0, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6]
    dynamic = results["sweep"]["strategies"]["dynamic"]
    assert len(dynamic["mean_moves"]) == 7
    # the figure's band: the 10th and 90th percentiles of the runs' head movements
    assert all(low <= high for low, high in zip(dynamic["moves_p10"], dynamic["moves_p90"]))
    assert len(dynamic["moves_p90"]) == 7
    assert results["model"]["idle"] == "rest" and results["model"]["window_frames"] == 4
    assert (tmp_path / "out" / "sweep_moves_vs_error_rate.png").exists()
    # a run without the sweep into the same folder does not leave the old sweep's figure
    assert reproduce(tmp_path, "--runs", "4") == 0
    assert not (tmp_path / "out" / "sweep_moves_vs_error_rate.png").exists()
    assert "sweep" not in json.loads((tmp_path / "out" / "results.json").read_text())


def write_variant(tmp_path, change) -> Path:
    raw = yaml.safe_load(FIRE.read_text())
    change(raw)
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(raw))
    return path


def test_results_json_is_strict_json_when_a_figure_is_undefined(tmp_path, capsys):
    """No ideal target: the latencies are undefined, written as null (not NaN, which
    strict JSON readers refuse)."""
    path = write_variant(tmp_path, lambda raw: raw.update(ideal=[]))
    assert reproduce(tmp_path, "--runs", "3", "--scenario", str(path)) == 0

    def refuse(constant):
        raise ValueError(f"not JSON: {constant}")

    results = json.loads((tmp_path / "out" / "results.json").read_text(),
                         parse_constant=refuse)
    assert results["strategies"]["dynamic"]["latency_s_mean"] is None


def set_label(raw):
    raw["objects"][0]["labels"]["audio"][0][2] = "singing"


def negative_interval(raw):
    raw["objects"][1]["present"] = [-5, 100]


def reversed_interval(raw):
    raw["objects"][2]["labels"]["visual"][0] = [1500, 900, "fire"]


def bad_rate(raw):
    raw["error_rates"]["audio"] = 1.4


def missing_field(raw):
    del raw["objects"][3]["azimuth_deg"]


def wrong_type(raw):
    raw["n_frames"] = "two thousand"


def ideal_before_the_fire(raw):
    raw["ideal"][1][0] = 800          # the fire ignites at 900


def zero_for_a_mapping(raw):
    raw["objects"][0]["error_rates"] = 0    # was taken for "left out": the global rates


def slow_walk(raw):
    raw["objects"][3]["body"]["motion"]["speed_m_s"] = 0.01   # o4 would arrive at 407 s


def number_for_a_name(raw):
    raw["error_rates"] = {"audio": 0.4, 7: 0.4}      # a lookup by name missed it


def huge_azimuth(raw):
    raw["objects"][0]["azimuth_deg"] = 10**400       # float() overflowed: a traceback


def too_many_frames(raw):
    raw["n_frames"] = 10**9                          # a MemoryError in the generator


def narrow_field_of_view(raw):
    raw["field_of_view_deg"] = 0.5          # was named world.camera.horizontal_fov_deg


@pytest.mark.parametrize("change, field, problem", [
    (set_label, "objects[0].labels.audio[0][2] (label)", "unknown label 'singing'"),
    (negative_interval, "objects[1].present[0] (start frame)", "must be >= 0, got -5"),
    (reversed_interval, "objects[2].labels.visual[0]", "interval end 900 must be after its start 1500"),
    (bad_rate, "error_rates.audio", "must be in [0, 1], got 1.4"),
    (missing_field, "objects[3].azimuth_deg", "missing required field"),
    (wrong_type, "n_frames", "must be an integer, got 'two thousand'"),
    (ideal_before_the_fire, "ideal[1]",
     "faces object 3 over [800, 1500), but it is present over [900, 2000) only"),
    (zero_for_a_mapping, "objects[0].error_rates", "must be a mapping, got int"),
    (narrow_field_of_view, "field_of_view_deg", "must be >= 1, got 0.5"),
    (number_for_a_name, "error_rates.7", "a key must be a name, got the int 7"),
    (huge_azimuth, "objects[0].azimuth_deg", "must be a finite number, got an integer of 401 "
     "digits"),
    (too_many_frames, "n_frames", "must be <= 10000000, got 1000000000"),
    (slow_walk, "objects[3].body.motion", "the walk ends at t = 407.4 s, after the object's "
     "presence ends at 40.0 s"),
])
def test_bad_scenario_one_clear_message_exit_2_nothing_written(tmp_path, capsys, change, field, problem):
    path = write_variant(tmp_path, change)
    assert reproduce(tmp_path, "--scenario", str(path), "--runs", "2") == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0
    assert err.startswith(f"dwmod reproduce: error: {path}: {field}: ")
    assert problem in err
    assert not (tmp_path / "out").exists()


def test_not_yaml_and_missing_file(tmp_path, capsys):
    path = tmp_path / "garbage.yaml"
    path.write_text("name: [unclosed\n  - : :\n")
    assert reproduce(tmp_path, "--scenario", str(path)) == 2
    assert f"{path}: (file): is not valid YAML at line" in capsys.readouterr().err
    assert reproduce(tmp_path, "--scenario", str(tmp_path / "nope.yaml")) == 2
    assert "nope.yaml: (file): no such file" in capsys.readouterr().err
    assert not (tmp_path / "out").exists()


def test_a_bundled_scenario_by_name_and_what_yaml_says_is_wrong(tmp_path, capsys):
    assert reproduce(tmp_path, "--scenario", "fire", "--runs", "2") == 0
    assert capsys.readouterr().out.startswith("Scenario 'fire', 2 runs")
    assert reproduce(tmp_path, "--scenario", "kitchen", out="o2") == 2
    assert ("kitchen: (file): no such file (the bundled scenarios can be named: fire)"
            in capsys.readouterr().err)
    path = tmp_path / "tab.yaml"
    path.write_text("name: x\n\tn_frames: 3\n")
    assert reproduce(tmp_path, "--scenario", str(path), out="o3") == 2
    assert (f"{path}: (file): is not valid YAML at line 2, column 1: found character '\\t' "
            "that cannot start any token") in capsys.readouterr().err


def test_a_key_given_twice_is_refused_with_both_lines(tmp_path, capsys):
    text = FIRE.read_text()
    assert "\nn_frames: 2000" in text
    path = tmp_path / "twice.yaml"
    path.write_text(text.replace("\nn_frames: 2000", "\nn_frames: 2000\nn_frames: 1900", 1))
    line = text[:text.index("\nn_frames: 2000")].count("\n") + 2
    assert reproduce(tmp_path, "--scenario", str(path)) == 2
    assert (f"{path}: n_frames: given twice, at lines {line} and {line + 1}"
            in capsys.readouterr().err)
    assert not (tmp_path / "out").exists()


def test_yaml_merge_keys_are_read_and_the_keys_given_beside_them_win(tmp_path):
    # "<<: *anchor" was refused as "not valid YAML" (its key was checked for duplicates)
    import math

    from sim.scenario import load_scenario

    path = tmp_path / "merged.yaml"
    path.write_text("""name: merged
n_frames: 50
modalities:
  - name: audio
    labels: [talking]
error_rates: {audio: 0.0}
objects:
  - &o1
    id: 1
    name: first
    azimuth_deg: 20
    present: [10, 50]
    labels: {audio: [[10, 50, talking]]}
  - <<: *o1
    id: 2
    azimuth_deg: -40
""")
    first, second = load_scenario(path).objects
    assert (second.id, second.name, second.present) == (2, "first", (10, 50))
    assert math.isclose(math.degrees(second.azimuth), -40.0)
    assert first.labels[0].tolist() == second.labels[0].tolist()


def test_the_papers_figures_stand_beside_its_scenario_and_error_rate_only(tmp_path, capsys):
    assert reproduce(tmp_path, "--runs", "4", "--error-rate", "0.2") == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[3].split()[:4] == ["ideal", "4", "0.00", "-"]
    assert lines[4].split()[3:5] == ["-", "-"]
    assert json.loads((tmp_path / "out" / "results.json").read_text())["paper"] is None
    # by what the scenario is, not by its name
    renamed = write_variant(tmp_path, lambda raw: raw.update(name="kitchen"))
    assert reproduce(tmp_path, "--scenario", str(renamed), "--runs", "4") == 0
    assert "10.3" in capsys.readouterr().out
    moved = write_variant(tmp_path, lambda raw: raw["objects"][2].update(azimuth_deg=120))
    assert reproduce(tmp_path, "--scenario", str(moved), "--runs", "4") == 0
    assert "10.3" not in capsys.readouterr().out


def test_a_folder_where_an_output_file_goes_is_refused_before_any_work(tmp_path, capsys):
    (tmp_path / "out" / "results.json").mkdir(parents=True)
    assert reproduce(tmp_path, "--runs", "2") == 2
    assert "results.json: it exists and is not a file" in capsys.readouterr().err
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == ["results.json"]


@pytest.mark.parametrize("args, message", [
    (["--error-rate", "1.5"], "command line: --error-rate: must be in [0, 1], got 1.5"),
    (["--runs", "0"], "command line: --runs: must be >= 1, got 0"),
    (["--strategy", "dynamic,slow"], "command line: --strategy: unknown strategy 'slow'; known: "),
    (["--strategy", "dynamic,dynamic"], "command line: --strategy: strategy 'dynamic' given twice"),
    (["--set", "idle=sleep"], "ModelConfig.idle must be one of 'hold', 'rest', got 'sleep'"),
    (["--set", "speed=3"], "command line: --set speed: unknown model option; known: count,"),
    (["--set", "idle"], "command line: --set: expected OPTION=VALUE, got 'idle'"),
    (["--set", "window_frames=many"], "command line: --set window_frames: 'many' is not an integer"),
    (["--set", "pool_similar=true"], "command line: --set pool_similar: has no effect here"),
])
def test_bad_command_line(tmp_path, capsys, args, message):
    assert reproduce(tmp_path, *args) == 2
    assert message in capsys.readouterr().err
    assert not (tmp_path / "out").exists()


def test_sigterm_is_an_interruption_that_writes_nothing(tmp_path, capsys, monkeypatch):
    """SIGTERM, as Ctrl-C: exit 130, nothing half-written, the handler put back."""
    import os
    import signal

    import sim.reproduce

    def terminated(*args, **kwargs):
        os.kill(os.getpid(), signal.SIGTERM)

    handler = signal.getsignal(signal.SIGTERM)
    monkeypatch.setattr(sim.reproduce, "_run_strategies", terminated)
    assert reproduce(tmp_path, "--runs", "2") == 130
    assert "dwmod reproduce: interrupted" in capsys.readouterr().err
    assert not (tmp_path / "out").exists()
    assert signal.getsignal(signal.SIGTERM) is handler


@pytest.mark.parametrize("before", ["empty", "earlier run"])
def test_a_failure_while_writing_leaves_the_folder_as_it_was(tmp_path, capsys, monkeypatch,
                                                             before):
    """A folder the user made stays, even empty; an earlier run's files stay unchanged."""
    import sim.figures

    out = tmp_path / "out"
    if before == "empty":
        out.mkdir()
    else:
        assert reproduce(tmp_path, "--runs", "3") == 0
    kept = {p.name: p.read_bytes() for p in out.iterdir()}

    def broken(*args, **kwargs):
        raise RuntimeError("a figure failed")

    monkeypatch.setattr(sim.figures, "mean_focus", broken)
    with pytest.raises(RuntimeError, match="a figure failed"):
        reproduce(tmp_path, "--runs", "4", "--seed", "1")
    assert out.is_dir() and {p.name: p.read_bytes() for p in out.iterdir()} == kept


def test_a_failure_removes_only_the_folders_it_made(tmp_path, monkeypatch):
    from sim.outputs import OutputDir, atomic_write_text

    with pytest.raises(RuntimeError), OutputDir(tmp_path / "a" / "b" / "c") as out:
        atomic_write_text(out.path("x.txt"), "x")
        raise RuntimeError
    assert list(tmp_path.iterdir()) == []


def test_fig3_marks_where_the_weight_passes_the_threshold():
    from sim.figures import first_crossing

    # w(n) = 1/(1 + 100 e^{-2n}): 0.968 at n = 4, 0.995 at 5; 0.353 at 2, 0.801 at 3
    assert first_crossing(0.98, 10) == 5 and first_crossing(0.5, 10) == 3
    assert first_crossing(1.0 - 1e-12, 10) is None


def test_unwritable_output_is_refused_before_any_work(tmp_path, capsys):
    blocker = tmp_path / "file"
    blocker.write_text("")
    assert main(["reproduce", "--out", str(blocker / "sub"), "--runs", "2"]) == 2
    assert "--out" in capsys.readouterr().err


def test_an_added_model_option_is_parsed_by_its_annotation(monkeypatch, capsys):
    from dataclasses import dataclass

    from dwmod import ModelConfig
    from sim import reproduce as command

    @dataclass(frozen=True)
    class WithTurnLimit(ModelConfig):
        max_turn_deg: float | None = None

    monkeypatch.setattr(command, "ModelConfig", WithTurnLimit)
    assert command.parse_options(["max_turn_deg=30"]).max_turn_deg == 30.0
    assert isinstance(command.parse_options(["max_turn_deg=30"]).max_turn_deg, float)
    assert command.parse_options(["max_turn_deg=none"]).max_turn_deg is None
    with pytest.raises(InputError, match="'wide' is not a number or none"):
        command.parse_options(["max_turn_deg=wide"])
    assert re.search(r"max_turn_deg +default None +float \| none\n", command.options_help())


def test_help_options_lists_every_option(capsys):
    assert main(["reproduce", "--help-options"]) == 0
    text = capsys.readouterr().out
    for name in ("count", "comparison", "time_index", "idle", "labelling", "selection"):
        assert name in text


def test_version_is_the_installed_packages_and_is_in_the_outputs(tmp_path, capsys):
    from importlib.metadata import version

    with pytest.raises(SystemExit) as stop:
        main(["--version"])
    assert stop.value.code == 0
    assert capsys.readouterr().out == f"dwmod {version('dwmod')}\n"
    assert reproduce(tmp_path, "--runs", "2") == 0
    results = json.loads((tmp_path / "out" / "results.json").read_text())
    assert results["dwmod_version"] == version("dwmod")


@pytest.mark.parametrize("command", ["reproduce", "render", "localise-eval", "vision-eval",
                                     "cosim"])
def test_help_describes_the_command_in_plain_text(command, capsys):
    with pytest.raises(SystemExit) as stop:
        main([command, "--help"])
    assert stop.value.code == 0
    text = capsys.readouterr().out
    assert text.startswith(f"usage: dwmod {command}")
    assert "``" not in text
