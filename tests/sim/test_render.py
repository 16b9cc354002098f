"""``dwmod render``: the camera view beside a top-down map, written atomically."""

import argparse
import io
import math
from pathlib import Path

import numpy as np
import pytest
import yaml

from sim import render
from sim.errors import InputError
from sim.scenario import load_scenario

FIRE = Path(__file__).resolve().parents[2] / "data" / "scenarios" / "fire.yaml"

SCENARIO = {
    "name": "render test", "n_frames": 100,
    "modalities": [{"name": "audio", "labels": ["talking"]},
                   {"name": "visual", "labels": ["person"], "needs_view": True}],
    "objects": [
        {"id": 1, "name": "talker", "azimuth_deg": 40,
         "labels": {"audio": [[0, 100, "talking"]], "visual": [[0, 100, "person"]]}},
        {"id": 2, "azimuth_deg": -60, "present": [50, 100],
         "labels": {"visual": [[50, 100, "person"]]}},
    ],
    "ideal": [[10, 100, 1]],
}


def write_scenario(tmp_path, **changes):
    path = tmp_path / "scene.yaml"
    path.write_text(yaml.safe_dump({**SCENARIO, **changes}), encoding="utf-8")
    return path


def run(*argv):
    parser = argparse.ArgumentParser(prog="dwmod")
    render.register(parser.add_subparsers(dest="command", required=True))
    args = parser.parse_args(["render", *map(str, argv)])
    return args.func(args)


def read_png(path):
    from matplotlib.image import imread

    return imread(io.BytesIO(Path(path).read_bytes()), format="png")


def test_render_writes_a_png_and_says_where(tmp_path, capsys):
    out = tmp_path / "pictures" / "scene.png"
    assert run(write_scenario(tmp_path), "--time", "1.0", "--size", "160x120", "--out", out) == 0
    image = read_png(out)
    assert image.ndim == 3 and image.shape[0] > 400 and image.shape[1] > 1000
    assert image[..., :3].std() > 0.05  # not a blank picture
    printed = capsys.readouterr()
    assert f"wrote {out}" in printed.out and "frame 50" in printed.out
    assert "head yaw 40.0°" in printed.out  # the ideal schedule faces o1 at that time
    assert printed.err == ""
    assert [p.name for p in out.parent.iterdir()] == ["scene.png"]  # no temporary left


def test_the_picture_is_the_same_for_the_same_seed(tmp_path):
    scenario = load_scenario(FIRE)
    frame = render.frame_at(scenario, 20.0)
    pictures = [render.render_png(scenario, frame_index=frame, yaw=math.radians(-100),
                                  size=(160, 120), rng=np.random.default_rng(5))
                for _ in range(2)]
    assert pictures[0][:8] == b"\x89PNG\r\n\x1a\n"
    assert pictures[0] == pictures[1]
    # another seed flickers the flames otherwise
    assert render.render_png(scenario, frame_index=frame, yaw=math.radians(-100),
                             size=(160, 120), rng=np.random.default_rng(6)) != pictures[0]


def _flame_share(path) -> float:
    """The share of flame-coloured pixels (orange to yellow) in the picture's camera panel
    (its left 43 %; the map and the legend are beside it)."""
    rgb = read_png(path)[..., :3]
    camera = rgb[:, : int(0.43 * rgb.shape[1])]
    red, green, blue = camera[..., 0], camera[..., 1], camera[..., 2]
    return float(np.mean((red > 200 / 255) & (green < 190 / 255) & (blue < 60 / 255)))


def test_the_fire_scenario_renders_at_twenty_seconds(tmp_path):
    out = tmp_path / "fire.png"
    assert run(FIRE, "--time", "20", "--yaw", "-100", "--out", out) == 0
    assert read_png(out).shape[1] > 1000
    # the camera faces the burning papers at -100°: flames fill a few % of its panel; it
    # sees none facing the persons at 50°
    assert _flame_share(out) > 0.01
    assert run(FIRE, "--time", "20", "--yaw", "50", "--out", out) == 0
    assert _flame_share(out) == 0.0


def test_by_default_the_picture_shows_the_first_object_the_ideal_schedule_faces(tmp_path,
                                                                                capsys):
    out = tmp_path / "first.png"
    assert run(FIRE, "--size", "160x120", "--out", out) == 0
    # the fire scenario's schedule faces o1 (at 50°) from frame 300, t = 6 s
    assert "(t = 6.00 s, frame 300, head yaw 50.0°)" in capsys.readouterr().out
    assert render.first_target_frame(load_scenario(FIRE)) == 300


def test_frame_and_default_yaw_follow_the_scenario(tmp_path):
    scenario = load_scenario(write_scenario(tmp_path))
    assert render.frame_at(scenario, 0.0) == 0
    assert render.frame_at(scenario, 0.5) == 25
    assert render.frame_at(scenario, 1.999) == 99
    assert render.default_yaw(scenario, 5) == scenario.rest_azimuth
    assert render.default_yaw(scenario, 50) == pytest.approx(math.radians(40))


@pytest.mark.parametrize("argv, field", [
    (["--time", "2.0"], "--time"),
    (["--time", "-1"], "--time"),
    (["--yaw", "200"], "--yaw"),
    (["--pitch", "-40"], "--pitch"),
    (["--size", "big"], "--size"),
    (["--size", "4x3"], "--size"),
    (["--seed", "-1"], "--seed"),
])
def test_bad_options_are_refused_and_nothing_is_written(tmp_path, argv, field):
    out = tmp_path / "scene.png"
    out.write_bytes(b"earlier picture")
    with pytest.raises(InputError) as error:
        run(write_scenario(tmp_path), *argv, "--out", out)
    assert error.value.field == field
    assert out.read_bytes() == b"earlier picture"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["scene.png", "scene.yaml"]


def test_an_output_that_is_not_a_png_is_refused(tmp_path):
    with pytest.raises(InputError, match="must be a .png file") as error:
        run(write_scenario(tmp_path), "--out", tmp_path / "scene.jpg")
    assert error.value.field == "--out"


def test_a_bad_scenario_names_its_field_and_writes_nothing(tmp_path):
    bad = dict(SCENARIO)
    bad["objects"] = [dict(SCENARIO["objects"][0], body={"kind": "person", "distance_m": 0.2})]
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(bad), encoding="utf-8")
    with pytest.raises(InputError) as error:
        run(path, "--out", tmp_path / "x.png")
    assert error.value.field == "objects[0].body.distance_m"
    assert not (tmp_path / "x.png").exists()
