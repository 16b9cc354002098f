"""``dwmod fire-turns``: the reading of each fire turn from a co-simulation's log."""

import copy
import csv
import io
import json

import numpy as np
import pytest
import yaml

from sim.cli import main
from sim.cosim_run import log_label, time_decimals
from sim.fire_turns import fire_turns, read_log
from sim.scenario import parse_scenario

FIRE = {
    "name": "short fire", "n_frames": 120,
    "modalities": [{"name": "audio", "labels": ["talking", "crackling"]},
                   {"name": "visual", "labels": ["person", "fire"], "needs_view": True}],
    "error_rates": {"audio": 0.0, "visual": 0.0},
    "world": {"room_size_m": [0, 0]},
    "objects": [
        {"id": 1, "name": "talker", "azimuth_deg": 60,
         "labels": {"audio": [[0, 120, "talking"]], "visual": [[0, 120, "person"]]}},
        {"id": 2, "name": "fire", "azimuth_deg": -100, "present": [30, 120],
         "labels": {"audio": [[30, 120, "crackling"]], "visual": [[30, 120, "fire"]]}},
    ],
    "ideal": [[0, 30, 1], [30, 120, 2]],
}
HEADER = ["run", "frame", "time_s", "head_yaw_deg", "motor_deg", "focus_slot", "focus_track",
          "focus_object", "triggered", "tracks (id:azimuth_deg:active:audio:visual:weight:object)",
          "true_azimuth_o1_deg", "true_azimuth_o2_deg", "sounding_o1", "sounding_o2"]


def log_row(run, n, yaw, focus_track, focus_object, tracks, motor=None):
    """A log row; the motor order where the head is unless given."""
    text = " ".join(f"{t}:0.0:1:talking:none:{w}:{obj}" for t, w, obj in tracks)
    motor = yaw if motor is None else motor
    return [run, n, f"{n * 0.02:.2f}", f"{yaw:.2f}", f"{motor:.2f}", 0, focus_track, focus_object, 1,
            text, "60.00", "-100.00" if n >= 30 else "", 1, int(n >= 30)]


def write_log(path, rows):
    text = io.StringIO()
    writer = csv.writer(text, lineterminator="\n")
    writer.writerow(HEADER)
    writer.writerows(rows)
    path.write_text(text.getvalue())


def test_each_reading_of_a_turn(tmp_path):
    scenario = parse_scenario(FIRE, "fire.yaml")
    rows = []
    # run 0: the head held on the talker by a saturated weight; the focus goes to the fire
    # at 0.1 s, which two objects follow from 0.12 s, and back to the talker at 0.3 s;
    # the head faces the fire at 1.2 s: a miss
    for n in range(120):
        tracks = [(5, "1.000", 1)]
        if n >= 30:
            tracks.append((7, "0.990", 2))
        if 36 <= n < 40:
            tracks.append((8, "0.500", 2))
        if n >= 30:
            tracks.append((9, "nan", 2))               # a track holding no model object
        focus = (7, 2) if 35 <= n < 45 else (5, 1)
        rows.append(log_row(0, n, -100.0 if n >= 90 else 60.0, *focus, tracks))
    # run 1: the head at rest, nothing focused until the fire at 0.04 s, faced at 0.5 s
    for n in range(120):
        tracks = [(3, "0.990", 2)] if n >= 30 else []
        focus = (3, 2) if n >= 32 else (-1, 0)
        rows.append(log_row(1, n, -100.0 if n >= 55 else 0.0, *focus, tracks))
    # run 2: the head sweeps past the fire at 0.2 s on its way to a track at -150°, which
    # holds it: it never faces the fire
    for n in range(120):
        yaw = 60.0 - min(210.0, max(0.0, (n - 30) * 7.0))
        rows.append(log_row(2, n, yaw, 4, 0, [(4, "1.000", 0)], motor=-150.0))
    write_log(tmp_path / "log_dynamic.csv", rows)
    miss, hit, passed = fire_turns(scenario, "dynamic",
                                   read_log(tmp_path / "log_dynamic.csv", [1, 2]))
    assert not passed.in_time and passed.faced_s is None
    assert (miss.in_time, miss.faced_s, miss.focus_s) == (False, 1.2, 0.1)
    assert miss.left and miss.focus_at_1s == "o1" and miss.head_on == "o1"
    assert miss.saturated and miss.fire_objects == 2
    assert (hit.in_time, hit.faced_s, hit.focus_s) == (True, 0.5, 0.04)
    assert not hit.left and hit.focus_at_1s == "o2" and hit.head_on == ""
    assert not hit.saturated and hit.fire_objects == 1


def test_a_fire_from_the_first_frame_counts_and_a_run_cut_short_does_not(tmp_path):
    early = copy.deepcopy(FIRE)
    fire = early["objects"][1]
    fire["present"] = [0, 120]
    fire["labels"] = {"audio": [[0, 120, "crackling"]], "visual": [[0, 120, "fire"]]}
    early["ideal"] = [[0, 120, 2]]
    scenario = parse_scenario(early, "early.yaml")
    rows = [log_row(0, n, -100.0 if n >= 20 else 0.0, 3, 2, [(3, "0.990", 2)]) for n in range(120)]
    rows += [log_row(1, n, 0.0, -1, 0, []) for n in range(60)]     # interrupted at 1.2 s
    for row in rows:
        row[11] = "-100.00"
    write_log(tmp_path / "log_dynamic.csv", rows)
    turns = fire_turns(scenario, "dynamic", read_log(tmp_path / "log_dynamic.csv", [1, 2]))
    assert len(turns) == 1
    turn, = turns
    assert (turn.run, turn.in_time, turn.faced_s) == (0, True, 0.4)
    assert turn.head_on == "" and not turn.saturated


def test_labels_are_written_so_that_the_tracks_column_splits_into_its_fields():
    assert [log_label(label) for label in ("talking", "none", "yelling loud", "a:b")] == \
        ["talking", "none", "yelling%20loud", "a%3Ab"]


def test_the_logs_time_column_writes_every_frames_time_exactly():
    assert [time_decimals(frame_s) for frame_s in (0.02, 0.025, 0.01, 0.0125, 0.1)] == \
        [2, 3, 2, 4, 2]


@pytest.fixture
def cosim_folder(tmp_path):
    # a label with a space in it, which the log must keep within its track's field
    spaced = copy.deepcopy(FIRE)
    spaced["modalities"][0]["labels"][0] = "small talk"
    spaced["objects"][0]["labels"]["audio"][0][2] = "small talk"
    path = tmp_path / "fire.yaml"
    path.write_text(yaml.safe_dump(spaced))
    out = tmp_path / "out"
    assert main(["cosim", str(path), "--runs", "3", "--strategy", "dynamic,reflex",
                 "--camera-every", "5", "--label-runs", "1", "--out", str(out)]) == 0
    return out


def test_the_turns_in_time_are_those_metrics_json_counts(cosim_folder, tmp_path, capsys,
                                                           monkeypatch):
    capsys.readouterr()
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    monkeypatch.chdir(elsewhere)        # metrics.json names the scenario's file in full
    table = tmp_path / "turns" / "turns.csv"
    assert main(["fire-turns", str(cosim_folder), "--list", "--csv", str(table)]) == 0
    printed = capsys.readouterr().out
    metrics = json.loads((cosim_folder / "metrics.json").read_text())
    rows = list(csv.DictReader(table.read_text().splitlines()))
    assert len(rows) == 6 and {r["strategy"] for r in rows} == {"dynamic", "reflex"}
    for name in ("dynamic", "reflex"):
        stats = metrics["strategies"][name]
        in_time = sum(int(r["in_time"]) for r in rows if r["strategy"] == name)
        assert in_time == round(stats["fire_turn_within_1s_rate"] * stats["fire_ignitions"])
        assert f"{name}: the fire faced within 1 s of its ignition in {in_time} of 3" in printed
    assert "two or more objects followed the fire" in printed


def test_a_scenario_file_that_is_gone_is_named_not_replaced_by_a_bundled_namesake(tmp_path,
                                                                                 capsys):
    (tmp_path / "metrics.json").write_text(json.dumps(
        {"scenario": "fire", "scenario_file": str(tmp_path / "my_fire.yaml")}))
    write_log(tmp_path / "log_dynamic.csv", [])
    assert main(["fire-turns", str(tmp_path)]) == 2
    assert "my_fire.yaml is not found from here; give --scenario" in capsys.readouterr().err


def test_bad_input_is_named(tmp_path, capsys):
    assert main(["fire-turns", str(tmp_path / "nowhere")]) == 2
    assert "DIR: " in capsys.readouterr().err
    assert main(["fire-turns", str(tmp_path)]) == 2
    assert "metrics.json: (file): no such file" in capsys.readouterr().err
    (tmp_path / "fire.yaml").write_text(yaml.safe_dump(FIRE))
    write_log(tmp_path / "log_dynamic.csv", [])
    assert main(["fire-turns", str(tmp_path), "--scenario", str(tmp_path / "fire.yaml"),
                 "--strategy", "binary"]) == 2
    assert "no log_binary.csv" in capsys.readouterr().err
    (tmp_path / "log_dynamic.csv").write_text("run,frame\n0,0\n")
    assert main(["fire-turns", str(tmp_path), "--scenario", str(tmp_path / "fire.yaml")]) == 2
    assert "log_dynamic.csv: (header): not a dwmod cosim log" in capsys.readouterr().err
    write_log(tmp_path / "log_dynamic.csv", [log_row(0, 0, 0.0, -1, 0, [])[:-3]])
    assert main(["fire-turns", str(tmp_path), "--scenario", str(tmp_path / "fire.yaml")]) == 2
    assert "log_dynamic.csv: line 2: cannot be read" in capsys.readouterr().err


def test_logs_of_another_scenario_are_refused(tmp_path, capsys):
    """Runs longer than the scenario, or none as long in runs not interrupted: the logs
    are another scenario's, and their ignitions would be judged at the wrong frames or
    not at all."""
    (tmp_path / "fire.yaml").write_text(yaml.safe_dump(FIRE))
    given = ["--scenario", str(tmp_path / "fire.yaml")]
    write_log(tmp_path / "log_dynamic.csv",
              [log_row(0, n, 0.0, -1, 0, []) for n in range(150)])
    assert main(["fire-turns", str(tmp_path), *given]) == 2
    assert "log_dynamic.csv: run 0: has 150 frames, the scenario 120" in capsys.readouterr().err
    write_log(tmp_path / "log_dynamic.csv", [log_row(0, n, 0.0, -1, 0, []) for n in range(80)])
    (tmp_path / "metrics.json").write_text(json.dumps({"interrupted": False}))
    assert main(["fire-turns", str(tmp_path), *given]) == 2
    assert "no run has the scenario's 120 frames (the longest 80)" in capsys.readouterr().err
    # interrupted runs: the one cut short is left out, as metrics.json leaves it out
    (tmp_path / "metrics.json").write_text(json.dumps({"interrupted": True}))
    assert main(["fire-turns", str(tmp_path), *given]) == 0
    assert "no ignition in the logs" in capsys.readouterr().out
    assert main(["fire-turns", str(tmp_path), *given, "--strategy", ""]) == 2
    assert "--strategy: no log_<strategy>.csv" in capsys.readouterr().err


def test_an_ignition_in_the_scenarios_last_second_is_not_judged(tmp_path):
    from sim.cosim_run import RunResult, summarise_runs

    late = copy.deepcopy(FIRE)
    fire = late["objects"][1]
    fire["present"] = [80, 120]                        # 0.8 s before the end
    fire["labels"] = {"audio": [[80, 120, "crackling"]], "visual": [[80, 120, "fire"]]}
    late["ideal"] = [[0, 80, 1], [80, 120, 2]]
    scenario = parse_scenario(late, "late.yaml")
    write_log(tmp_path / "log_dynamic.csv", [log_row(0, n, 60.0, 5, 1, [(5, "1.000", 1)])
                                             for n in range(120)])
    assert fire_turns(scenario, "dynamic", read_log(tmp_path / "log_dynamic.csv", [1, 2])) == []
    T = scenario.n_frames
    none = np.full(T, -1)
    run = RunResult("dynamic", 0, np.zeros(T), np.zeros(T), none, none, np.zeros(T, np.int64),
                    np.zeros(T, bool), np.broadcast_to(scenario.azimuths, (T, 2)).astype(float),
                    np.full(T, np.nan), "", {}, 1.0)
    stats = summarise_runs(scenario, [run])
    assert stats["fire_ignitions"] == 0 and stats["fire_turn_within_1s_rate"] is None
