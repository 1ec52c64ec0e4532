"""Scenario files: the shipped ones, every field settable, strict keys and types, overrides, dump round trip."""

from __future__ import annotations

import dataclasses
import tomllib
import typing
from pathlib import Path
from typing import Any

import pytest

from agent.exchange import POLICIES
from agent.params import GAUGES, FirmwareParams, for_gauge
from base.errors import SwarmfwError
from deploy.config.scenario import (
    Scenario,
    apply_overrides,
    default_scenario,
    dump_scenario,
    firmware_for,
    load_scenario,
    scenario_from_document,
    scenario_tree,
)
from deploy.experiment.records import read_scene, scene_of, write_scene
from worldsim.params import DEAD_BODIES, STARTS, RadioParams, WorldParams
from worldsim.walls import OCCLUSIONS, Wall

SCENARIOS = Path(__file__).resolve().parents[3] / "deploy" / "config" / "scenarios"


def write(tmp_path: Path, text: str, name: str = "s.toml") -> Path:
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


@pytest.mark.parametrize(
    ("name", "pattern", "robots"), [("c9", "c", 9), ("a6", "a", 6), ("b7", "b", 7), ("d9", "d", 9)]
)
def test_shipped_scenarios(name: str, pattern: str, robots: int) -> None:
    scenario = load_scenario(SCENARIOS / f"{name}.toml")
    assert (scenario.pattern, scenario.robots, scenario.steps, scenario.seed) == (pattern, robots, 8000, 1)
    assert (scenario.transport, scenario.clock) == ("inproc", "lockstep")
    assert scenario.firmware == FirmwareParams()
    # the original simulation's battery: the voltage curve and currents jittered by 80-120 % per robot
    assert scenario.world == dataclasses.replace(WorldParams(), battery_curve=True, current_jitter=(0.8, 1.2))


def test_walls_are_segments_and_boxes_and_dump_back(tmp_path: Path) -> None:
    # away from pattern c's edges (a wall across one refuses the tree table: test_a_tree_table_edge_across_a_wall)
    text = (
        '[world.radio]\nocclusion = "walls"\n'
        "[[world.walls]]\nfrom = [400, -50]\nto = [400, 50.5]\n"
        "[[world.walls]]\nmin = [-400, -400]\nmax = [-350, -300]\n"
    )
    scenario = load_scenario(write(tmp_path, text))
    assert scenario.world.walls == (
        Wall("segment", (400.0, -50.0), (400.0, 50.5)),
        Wall("box", (-400.0, -400.0), (-350.0, -300.0)),
    )
    assert scenario.world.radio.occlusion == "walls"
    assert scenario_from_document(tomllib.loads(dump_scenario(scenario)), "dumped") == scenario
    scene = scene_of(scenario)  # what the views draw: every side, a box's four
    assert scene.walls == ((400.0, -50.0, 400.0, 50.5), *Wall("box", (-400.0, -400.0), (-350.0, -300.0)).segments())
    write_scene(tmp_path / "scene.json", scene)
    assert read_scene(tmp_path / "scene.json") == scene
    write_scene(tmp_path / "open.json", scene._replace(walls=()))
    assert "walls" not in (tmp_path / "open.json").read_text(encoding="utf-8")  # the file of a run before walls


def changed(value: Any, hint: Any) -> tuple[Any, str]:
    """A valid value different from ``value`` for a field of type ``hint``, and how TOML spells it."""
    if hint is bool:
        return (not value, "false" if value else "true")
    if hint is int:
        return (value + 1, str(value + 1))
    if hint is float:
        new = value * 0.5 if value else 0.25
        if 0.0 < value <= 1.0:
            new = value * 0.5
        return (new, repr(new))
    if hint == tuple[float, float] | None:
        return ((0.9, 1.1), "[0.9, 1.1]")
    if hint == tuple[tuple[int, ...], ...]:
        return (((1, 2), (3,)), "[[1, 2], [3]]")
    for choices in (DEAD_BODIES, STARTS, POLICIES, OCCLUSIONS, GAUGES):
        if hint is str and value in choices:
            other = next(choice for choice in choices if choice != value)
            return (other, f'"{other}"')
    raise AssertionError(f"no test value for {hint!r}")


def test_every_field_of_every_section_can_be_set(tmp_path: Path) -> None:
    sections: dict[str, Any] = {"firmware": FirmwareParams(), "world": WorldParams(), "world.radio": RadioParams()}
    expected: dict[str, dict[str, Any]] = {}
    lines = ['[run]\npattern = "d"\nrobots = 4\nsteps = 12\nseed = 5\ntransport = "zenoh"\nclock = "realtime"']
    for section, defaults in sections.items():
        hints = typing.get_type_hints(type(defaults))
        lines.append(f"[{section}]")
        expected[section] = {}
        for field in dataclasses.fields(defaults):
            if field.name in ("radio", "walls"):  # tables of their own ([[world.walls]]: test_walls_*)
                continue
            value, text = changed(getattr(defaults, field.name), hints[field.name])
            if field.name == "spawn_min_cm":  # must stay <= spawn_max_cm (which halves to 60)
                value, text = 10.0, "10.0"
            expected[section][field.name] = value
            lines.append(f"{field.name} = {text}")
    scenario = load_scenario(write(tmp_path, "\n".join(lines)))
    assert (scenario.pattern, scenario.robots, scenario.steps, scenario.seed) == ("d", 4, 12, 5)
    assert (scenario.transport, scenario.clock) == ("zenoh", "realtime")
    assert scenario.firmware == FirmwareParams(**expected["firmware"])
    assert scenario.world.radio == RadioParams(**expected["world.radio"])
    assert scenario.world == WorldParams(**expected["world"], radio=RadioParams(**expected["world.radio"]))
    assert scenario.firmware != FirmwareParams()
    assert all(getattr(scenario.world, name) != getattr(WorldParams(), name) for name in expected["world"])


@pytest.mark.parametrize(
    ("text", "key"),
    [
        ("[run]\nrobotz = 3", "robotz"),
        ("[firmware]\nupper_threshold = 0.9", "upper_threshold"),
        ("[world]\ncharger_current = 15.0", "charger_current"),
        ("[world.radio]\nrange = 300.0", "range"),
        ("[wrold]\nx = 1", "wrold"),
        ("pattern = 'c'", "pattern"),
    ],
)
def test_unknown_keys_are_one_line_errors_naming_the_key(tmp_path: Path, text: str, key: str) -> None:
    with pytest.raises(SwarmfwError, match=f"'{key}'") as caught:
        load_scenario(write(tmp_path, text))
    assert "\n" not in str(caught.value)
    assert "s.toml" in str(caught.value)


@pytest.mark.parametrize(
    ("text", "key"),
    [
        ("[run]\nrobots = 'nine'", "robots"),
        ("[run]\nsteps = 10.5", "steps"),
        ("[run]\nseed = true", "seed"),
        ("[firmware]\nreply_timeout = 1.5", "reply_timeout"),
        ("[firmware]\nmax_speed_cm_s = 'fast'", "max_speed_cm_s"),
        ("[world]\nbattery_curve = 1", "battery_curve"),
        ("[world]\ncurrent_jitter = [0.8]", "current_jitter"),
        ("[world]\ncurrent_jitter = 0.8", "current_jitter"),
        ("[world.radio]\npartitions = [1, 2]", "partitions"),
        ("[world.radio]\nloss_probability = 2.0", "loss_probability"),
        ("[world]\ncapacity_mah = -5", "capacity_mah"),
        ("[world]\nradio = 3", "radio"),
        ("[run]\ntransport = 'carrier-pigeon'", "transport"),
        ("[run]\nsteps = 0", "steps"),
        ("[run]\npattern = 'zz'", "zz"),
        ("[firmware]\ngauge = 'lead-acid'", "gauge"),
        ("[firmware]\ngauge = 1", "gauge"),
    ],
)
def test_wrong_types_and_values_are_one_line_errors_naming_the_key(tmp_path: Path, text: str, key: str) -> None:
    with pytest.raises(SwarmfwError, match=key) as caught:
        load_scenario(write(tmp_path, text))
    assert "\n" not in str(caught.value)


def test_the_firmware_is_tuned_for_the_worlds_gauge_unless_the_file_names_one(tmp_path: Path) -> None:
    linear, reference = for_gauge("linear"), for_gauge("reference")
    assert linear != reference
    assert load_scenario(write(tmp_path, "")).firmware == linear == default_scenario().firmware  # the world's own
    assert load_scenario(SCENARIOS / "c9.toml").firmware == reference  # battery_curve = true
    curve = "[world]\nbattery_curve = true\n"
    assert load_scenario(write(tmp_path, f'[firmware]\ngauge = "linear"\n{curve}')).firmware == linear
    # a field the file sets beats the gauge's default; a group's own firmware follows the world's gauge too
    text = '[firmware]\nneed_per_queued_soc = 0.03\n[[robots]]\nids = "1-2"\n[robots.firmware]\nneed_soc = 0.6\n'
    scenario = load_scenario(write(tmp_path, text))
    assert scenario.firmware == for_gauge("linear", need_per_queued_soc=0.03)
    assert scenario.groups[0].firmware == for_gauge("linear", need_soc=0.6)


def test_bad_toml_and_missing_files_are_user_errors(tmp_path: Path) -> None:
    with pytest.raises(SwarmfwError, match="not valid TOML"):
        load_scenario(write(tmp_path, "[run\n"))
    with pytest.raises(SwarmfwError, match="cannot read"):
        load_scenario(tmp_path / "missing.toml")


def test_integers_are_accepted_for_floats(tmp_path: Path) -> None:
    scenario = load_scenario(write(tmp_path, "[world]\ncharger_current_a = 20\n[world.radio]\nrange_cm = 3000"))
    assert scenario.world.charger_current_a == 20.0
    assert isinstance(scenario.world.charger_current_a, float)
    assert scenario.world.radio.range_cm == 3000.0


def test_robots_default_to_one_per_label(tmp_path: Path) -> None:
    scenario = load_scenario(write(tmp_path, '[run]\npattern = "b"'))
    assert scenario.robots == 8
    assert load_scenario(write(tmp_path, "")).robots == 9  # pattern c
    assert default_scenario().robots == 9


def test_overrides_beat_the_file(tmp_path: Path) -> None:
    scenario = load_scenario(SCENARIOS / "a6.toml")
    same = apply_overrides(scenario)
    assert same == scenario
    over = apply_overrides(scenario, steps=50, seed=9, transport="zenoh", clock="realtime")
    assert (over.steps, over.seed, over.transport, over.clock, over.robots) == (50, 9, "zenoh", "realtime", 6)
    assert apply_overrides(scenario, pattern="d").robots == 6  # the file said 6 robots
    assert apply_overrides(scenario, pattern="d", robots=2).robots == 2
    defaulted = load_scenario(write(tmp_path, '[run]\npattern = "b"'))
    assert apply_overrides(defaulted, pattern="fig2").robots == 9  # one per label of the new pattern
    with pytest.raises(SwarmfwError, match="robots"):
        apply_overrides(scenario, robots=0)
    with pytest.raises(SwarmfwError, match="clock"):
        apply_overrides(scenario, clock="sundial")
    with pytest.raises(SwarmfwError, match="nope"):
        apply_overrides(scenario, pattern="nope")


def test_a_csv_pattern_is_found_beside_the_scenario_file(tmp_path: Path) -> None:
    (tmp_path / "tiny.tree.csv").write_text("label,pred,dist_cm,bearing_deg\n0,-1,-1,-1\n1,0,0,0\n2,1,100,90\n")
    scenario = load_scenario(write(tmp_path, '[run]\npattern = "tiny.tree.csv"'))
    assert Path(scenario.pattern) == tmp_path / "tiny.tree.csv"
    assert scenario.robots == 2


def test_dump_loads_back_to_the_same_scenario(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    (tmp_path / "tiny.tree.csv").write_text("label,pred,dist_cm,bearing_deg\n0,-1,-1,-1\n1,0,0,0\n2,1,100,90\n")
    monkeypatch.chdir(tmp_path)
    world = WorldParams(
        current_jitter=(0.8, 1.2),
        battery_curve=True,
        step_s=0.05,
        radio=RadioParams(partitions=((1, 2), (3,)), range_noise_cm=1e-05, loss_probability=0.125),
    )
    scenario = Scenario(
        pattern="tiny.tree.csv",
        robots=3,
        steps=77,
        seed=4,
        transport="zenoh",
        firmware=FirmwareParams(reply_timeout=3, orbit_distance_cm=123.456),
        world=world,
    )
    path = write(tmp_path / "..", dump_scenario(scenario), name="dumped.toml")
    monkeypatch.chdir(SCENARIOS)  # the dumped pattern path works from anywhere
    loaded = load_scenario(path)
    assert Path(loaded.pattern) == tmp_path / "tiny.tree.csv"
    assert dataclasses.replace(loaded, pattern=scenario.pattern) == scenario
    assert load_scenario(write(tmp_path, dump_scenario(default_scenario()))) == default_scenario()


def test_firmware_for_builds_the_scenarios_firmware() -> None:
    scenario = default_scenario("d")
    station = firmware_for(scenario, 0, station=True)
    robot = firmware_for(scenario, 3)
    assert hasattr(station, "tick") and hasattr(robot, "tick")


def test_a_built_in_scenario_is_found_by_name_and_at_its_old_place(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    from deploy.config import scenario as scenario_module

    monkeypatch.chdir(tmp_path)  # no deploy/ folder here: only the built-ins can answer
    monkeypatch.setattr(scenario_module, "_moved_said", [])
    by_name = scenario_module.load_scenario("c9")
    assert by_name == scenario_module.load_scenario(SCENARIOS / "c9.toml")
    assert capsys.readouterr().err == ""
    old = [scenario_module.load_scenario("deploy/scenarios/c9.toml") for _ in range(2)]
    assert old == [by_name, by_name]
    assert capsys.readouterr().err.count("deploy/scenarios/c9.toml is now") == 1  # said once
    with pytest.raises(SwarmfwError, match="cannot read scenario"):
        scenario_module.load_scenario("c10")


CLOUD_BEHIND_A_WALL = "x_cm,y_cm\n0,0\n100,0\n150,80\n"  # the third point hangs on label 2 without the wall
WALL_AT_Y_40 = "[[world.walls]]\nfrom = [100, 40]\nto = [200, 40]\n"


def test_the_run_hangs_the_tree_around_the_scenarios_walls(tmp_path: Path) -> None:
    (tmp_path / "cloud.csv").write_text(CLOUD_BEHIND_A_WALL, encoding="utf-8")
    open_run = load_scenario(write(tmp_path, '[run]\npattern = "cloud.csv"\n'))
    walled = load_scenario(write(tmp_path, '[run]\npattern = "cloud.csv"\n' + WALL_AT_Y_40))
    assert scenario_tree(open_run).pred(3) == 2
    assert scenario_tree(walled).pred(3) == 1
    assert scenario_tree(walled).position_cm(3) == pytest.approx((150.0, 80.0))


def test_a_tree_table_edge_across_a_wall_is_refused(tmp_path: Path) -> None:
    # pattern c's label 2 at (100, 0) hangs on label 1 at the station: the wall at x = 50 stands between them
    with pytest.raises(SwarmfwError, match="label 2 hangs on label 1 across a wall"):
        load_scenario(write(tmp_path, "[[world.walls]]\nfrom = [50, -20]\nto = [50, 20]\n"))


def test_a_plug_in_run_only_draws_its_pattern_and_so_hangs_it_without_the_walls(tmp_path: Path) -> None:
    examples = Path(__file__).resolve().parents[3] / "examples" / "gradient"
    text = (
        f'[firmware]\nentry = "gradient:make"\npath = "{examples}"\n[[world.walls]]\nfrom = [50, -20]\nto = [50, 20]\n'
    )
    scenario = load_scenario(write(tmp_path, text))  # the wall cuts pattern c's edge 1-2: no agent runs on it
    assert scenario_tree(scenario) == scenario_tree(default_scenario("c"))
