"""A firmware plug-in: found beside the scenario, built per robot with its params and seed, bad entries one line
at the start, bad outputs counted at run time (never a crash), and the paper's firmware untouched without one."""

from __future__ import annotations

import itertools
import textwrap
from pathlib import Path

import pytest

from base.hal import IDLE_OUTPUTS, Telemetry, TickInputs, TickOutputs
from deploy import cli
from deploy.config.plugin import CheckedFirmware, robot_seed
from deploy.config.scenario import apply_overrides, default_scenario, dump_scenario, firmware_for, load_scenario
from deploy.processes.run import run_inproc

_names = itertools.count()

RECORDER = """
from base.hal import TickInputs, TickOutputs, Telemetry

class Recorder:
    def __init__(self, robot_id, station, params):
        self.robot_id, self.station, self.params = robot_id, station, dict(params)

    def tick(self, inputs: TickInputs) -> TickOutputs:
        return TickOutputs(0.0, 0.0, (bytes([self.robot_id]),), False, Telemetry(1 if self.station else 0, -1))

def make(robot_id, station, params):
    return Recorder(robot_id, station, params)
"""


def plugin(tmp_path: Path, source: str, firmware: str = "", run: str = "robots = 3\nsteps = 20\n") -> Path:
    """A scenario file with a plug-in module of its own (a fresh module name each time: imports are cached)."""
    name = f"plugin_{next(_names)}"
    (tmp_path / f"{name}.py").write_text(textwrap.dedent(source), encoding="utf-8")
    scenario = tmp_path / "s.toml"
    scenario.write_text(f'[run]\n{run}\n[firmware]\nentry = "{name}:make"\n{firmware}', encoding="utf-8")
    return scenario


def test_the_factory_gets_id_station_params_and_a_seed_per_robot(tmp_path: Path) -> None:
    scenario = load_scenario(plugin(tmp_path, RECORDER, 'gain = 2.5\nnames = ["a", "b"]\n'))
    station, robot = firmware_for(scenario, 0, station=True), firmware_for(scenario, 2)
    assert isinstance(robot, CheckedFirmware) and isinstance(station, CheckedFirmware)
    inner = robot.inner
    assert (inner.robot_id, inner.station) == (2, False) and station.inner.station  # type: ignore[attr-defined]
    assert inner.params == {"gain": 2.5, "names": ["a", "b"], "seed": robot_seed(1, 2)}  # type: ignore[attr-defined]
    assert robot_seed(1, 2) != robot_seed(1, 3) != robot_seed(2, 2)


def test_a_plug_in_run_applies_its_outputs(tmp_path: Path) -> None:
    summary = run_inproc(load_scenario(plugin(tmp_path, RECORDER)), tmp_path / "out", progress=False)
    assert summary["radio_frames"] == 20 * 4  # one frame per agent and tick: the plug-in's broadcasts went out
    assert summary["firmware_rejected"] == {}


def test_the_scenario_dumps_to_itself_with_its_plug_in(tmp_path: Path) -> None:
    scenario = load_scenario(plugin(tmp_path, RECORDER, "gain = 2.5\nnested = {a = 1}\n"))
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    (elsewhere / "copy.toml").write_text(dump_scenario(scenario), encoding="utf-8")
    again = load_scenario(elsewhere / "copy.toml")
    assert again == scenario and again.firmware_path == str(tmp_path.resolve())  # the agent process finds it too


def test_firmware_flag_names_a_plug_in_in_the_working_directory(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    (tmp_path / "flagged_plugin.py").write_text(textwrap.dedent(RECORDER), encoding="utf-8")
    monkeypatch.chdir(tmp_path)
    scenario = apply_overrides(default_scenario("c"), robots=2, steps=5, firmware_entry="flagged_plugin:make")
    assert isinstance(firmware_for(scenario, 1), CheckedFirmware)


def test_no_entry_is_the_papers_firmware() -> None:
    from agent.firmware import Firmware

    assert isinstance(firmware_for(default_scenario("c"), 1), Firmware)


@pytest.mark.parametrize(
    ("source", "entry", "message"),
    [
        (RECORDER, "no_such_module_xyz:make", "no module 'no_such_module_xyz'"),
        (RECORDER, "{name}:nothing", "has no 'nothing'"),
        (RECORDER + "\nmake = 3\n", "{name}:make", "not a callable factory"),
        ("raise RuntimeError('boom at import')\n", "{name}:make", "raised RuntimeError: boom at import"),
        ("def make(robot_id, station, params):\n    raise ValueError('no gain')\n", "{name}:make", "no gain"),
        ("def make(robot_id, station, params):\n    return 42\n", "{name}:make", "no tick(inputs) method"),
        (RECORDER, "{name}", 'expected "package.module:factory"'),
    ],
    ids=["no-module", "no-factory", "not-callable", "import-raises", "factory-raises", "no-tick", "no-colon"],
)
@pytest.mark.parametrize("transport", ["inproc", "zenoh"])
def test_a_bad_entry_is_one_line_and_exit_2(
    source: str, entry: str, message: str, transport: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    name = f"bad_plugin_{next(_names)}"
    (tmp_path / f"{name}.py").write_text(source, encoding="utf-8")
    scenario = tmp_path / "s.toml"
    scenario.write_text(f'[run]\nrobots = 2\nsteps = 5\n[firmware]\nentry = "{entry.format(name=name)}"\n')
    argv = ["run", "--no-progress", "--scenario", str(scenario), "--transport", transport, "--out", str(tmp_path / "o")]
    code = cli.main(argv)
    err = capsys.readouterr().err
    assert code == 2 and len(err.strip().splitlines()) == 1 and message in err, err
    assert not (tmp_path / "o" / "summary.json").exists()


def test_a_plug_in_path_without_an_entry_or_a_reserved_seed_is_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    for table, message in (('path = "."\n', "only with entry"), ('entry = "x:make"\nseed = 3\n', "reserved")):
        scenario = tmp_path / "s.toml"
        scenario.write_text(f"[firmware]\n{table}", encoding="utf-8")
        code = cli.main(["run", "--no-progress", "--scenario", str(scenario), "--out", str(tmp_path / "o")])
        err = capsys.readouterr().err
        assert code == 2 and len(err.strip().splitlines()) == 1 and message in err, err


class Misbehaving:
    """Each tick a different way to get the outputs wrong."""

    def tick(self, inputs: TickInputs) -> TickOutputs:
        good = TickOutputs(1.0, 1.0, (b"ok",), False, Telemetry(0, -1))
        wrong: list[object] = [
            good,
            "not outputs",
            TickOutputs(1.0, 1.0, (b"eleven byte",), False, Telemetry(0, -1)),
            TickOutputs(99.0, 1.0, (), False, Telemetry(0, -1)),
            TickOutputs(float("nan"), 1.0, (), False, Telemetry(0, -1)),
            TickOutputs(1.0, 1.0, ("str",), False, Telemetry(0, -1)),  # type: ignore[arg-type]
        ]
        if inputs.tick % (len(wrong) + 1) == len(wrong):
            raise ZeroDivisionError("every 7th tick")
        return wrong[inputs.tick % (len(wrong) + 1)]  # type: ignore[return-value]


def test_bad_outputs_are_counted_and_the_robot_idles(capsys: pytest.CaptureFixture[str]) -> None:
    checked = CheckedFirmware(Misbehaving(), 4, 25.0)
    outputs = [checked.tick(TickInputs(tick, (), 1.0)) for tick in range(7)]
    assert outputs[0].broadcasts == (b"ok",) and outputs[1:] == [IDLE_OUTPUTS] * 6
    assert checked.rejected == {"bad_type": 2, "bad_length": 1, "too_fast": 1, "not_finite": 1, "raised": 1}
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "robot 4" in err  # said once, not every tick


def test_a_misbehaving_plug_in_never_crashes_the_run(tmp_path: Path) -> None:
    source = "from tests.deploy.config.test_plugin import Misbehaving\n\ndef make(robot_id, station, params):\n"
    source += "    return Misbehaving()\n"
    summary = run_inproc(load_scenario(plugin(tmp_path, source)), tmp_path / "out", progress=False)
    assert summary["steps"] == 20
    rejected = summary["firmware_rejected"]
    assert rejected["bad_type"] > 0 and rejected["raised"] == 2 * 4 and rejected["bad_length"] > 0
    assert summary["radio_oversize"] == 0  # an 11-byte frame never reached the radio
