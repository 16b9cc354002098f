"""``--plugin FILE.py``: a user's strategy run by the commands, and bad plugins named."""

import json

import pytest
import yaml

from dwmod import STRATEGIES
from sim import plugins
from sim.cli import main

SLOW = """\
from dwmod import STRATEGIES, dynamic_weight
from dwmod.weights import Strategy


class SlowDynamic(Strategy):
    name = "slow"

    def weights(self, inputs):
        return dynamic_weight(inputs.n / 2.0, inputs.incongruent)


STRATEGIES["slow"] = SlowDynamic
"""

#: One talker, heard from the start, 1.2 s.
TALKER = {
    "name": "talker", "n_frames": 60,
    "modalities": [{"name": "audio", "labels": ["talking"]},
                   {"name": "visual", "labels": ["person"], "needs_view": True}],
    "error_rates": {"audio": 0.0, "visual": 0.0},
    "world": {"room_size_m": [0, 0]},
    "objects": [{"id": 1, "name": "talker", "azimuth_deg": 40,
                 "labels": {"audio": [[0, 60, "talking"]], "visual": [[0, 60, "person"]]}}],
    "ideal": [[0, 60, 1]],
}


@pytest.fixture
def registry():
    """The registries and the loaded plugins as they were before the test."""
    strategies, loaded = dict(STRATEGIES), list(plugins._LOADED)
    yield
    STRATEGIES.clear()
    STRATEGIES.update(strategies)
    plugins._LOADED[:] = loaded


def test_a_plugins_strategy_runs_at_the_label_level(tmp_path, capsys, registry):
    (tmp_path / "slow.py").write_text(SLOW)
    out = tmp_path / "out"
    assert main(["reproduce", "--plugin", str(tmp_path / "slow.py"), "--strategy",
                 "dynamic,slow", "--runs", "8", "--out", str(out)]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert [line.split()[0] for line in lines[4:6]] == ["dynamic", "slow"]
    slow = json.loads((out / "results.json").read_text())["strategies"]["slow"]
    dynamic = json.loads((out / "results.json").read_text())["strategies"]["dynamic"]
    assert slow["latency_s_mean"] > dynamic["latency_s_mean"]   # 9 frames to 0.98, not 5


def test_a_plugins_strategy_runs_in_the_worker_processes(tmp_path, capsys, registry):
    (tmp_path / "slow.py").write_text(SLOW)
    (tmp_path / "talker.yaml").write_text(yaml.safe_dump(TALKER))
    out = tmp_path / "out"
    assert main(["cosim", str(tmp_path / "talker.yaml"), "--plugin", str(tmp_path / "slow.py"),
                 "--strategy", "slow", "--runs", "2", "--workers", "2", "--camera-every", "5",
                 "--out", str(out)]) == 0
    metrics = json.loads((out / "metrics.json").read_text())
    assert list(metrics["strategies"]) == ["slow"]
    assert metrics["strategies"]["slow"]["mean_moves"] >= 1     # it turned to the talker
    assert (out / "log_slow.csv").stat().st_size > 0


@pytest.mark.parametrize("text, message", [
    (None, "command line: --plugin: {path}: no such file"),
    ("x = 1\ny = undefined_name\n",
     "{path}: line 2: NameError: name 'undefined_name' is not defined"),
    ("def broken(:\n", "{path}: line 1: SyntaxError: "),
])
def test_a_bad_plugin_is_named_before_any_work(tmp_path, capsys, registry, text, message):
    path = tmp_path / "plugin.py"
    if text is not None:
        path.write_text(text)
    out = tmp_path / "out"
    assert main(["reproduce", "--plugin", str(path), "--runs", "2", "--out", str(out)]) == 2
    assert message.format(path=path) in capsys.readouterr().err
    assert not out.exists()


def test_a_plugin_that_is_not_python_is_refused(tmp_path, capsys, registry):
    (tmp_path / "slow.txt").write_text(SLOW)
    assert main(["reproduce", "--plugin", str(tmp_path / "slow.txt"), "--runs", "2",
                 "--out", str(tmp_path / "out")]) == 2
    assert f"--plugin: {tmp_path / 'slow.txt'}: not a .py file" in capsys.readouterr().err


FAILING = """\
import os

from dwmod import STRATEGIES, dynamic_weight
from dwmod.weights import Strategy


class Failing(Strategy):
    name = "failing"

    def weights(self, inputs):
        raise RuntimeError("a strategy that fails")


class Counted(Strategy):
    name = "counted"

    def __init__(self):
        with open(os.environ["DWMOD_TEST_STARTED"], "a") as started:
            started.write("a run\\n")

    def weights(self, inputs):
        return dynamic_weight(inputs.n, inputs.incongruent)


STRATEGIES["failing"] = Failing
STRATEGIES["counted"] = Counted
"""


def test_a_failing_run_stops_the_others_and_writes_nothing(tmp_path, registry, monkeypatch):
    # the failing strategy's runs are queued first: once one fails, no run of the
    # counted strategy starts, and the error goes on with nothing written
    (tmp_path / "failing.py").write_text(FAILING)
    (tmp_path / "talker.yaml").write_text(yaml.safe_dump(TALKER))
    started = tmp_path / "started.txt"
    monkeypatch.setenv("DWMOD_TEST_STARTED", str(started))
    with pytest.raises(RuntimeError, match="a strategy that fails"):
        main(["cosim", str(tmp_path / "talker.yaml"), "--plugin", str(tmp_path / "failing.py"),
              "--strategy", "failing,counted", "--runs", "6", "--workers", "2",
              "--camera-every", "5", "--out", str(tmp_path / "out")])
    assert not started.exists()
    assert not (tmp_path / "out").exists()
