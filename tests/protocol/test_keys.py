"""Zenoh key expressions: golden strings, the robot id read back from every per-robot key, bad input rejected."""

from __future__ import annotations

import inspect
from collections.abc import Callable

import pytest
from hypothesis import given
from hypothesis import strategies as st

from base.errors import SwarmfwError
from protocol import keys

PER_ROBOT: list[Callable[[str, int], str]] = [keys.sensor, keys.actuator, keys.radio_tx, keys.radio_rx, keys.alive]


def test_golden_keys() -> None:
    run = "c9-run_1"
    assert keys.sensor(run, 7) == "swarmfw/c9-run_1/robot/7/sensor"
    assert keys.actuator(run, 7) == "swarmfw/c9-run_1/robot/7/actuator"
    assert keys.radio_tx(run, 7) == "swarmfw/c9-run_1/robot/7/radio/tx"
    assert keys.radio_rx(run, 7) == "swarmfw/c9-run_1/robot/7/radio/rx"
    assert keys.alive(run, 0) == "swarmfw/c9-run_1/robot/0/alive"
    assert keys.alive(run, 65535) == "swarmfw/c9-run_1/robot/65535/alive"
    assert keys.all_alive(run) == "swarmfw/c9-run_1/robot/*/alive"
    assert keys.all_actuators(run) == "swarmfw/c9-run_1/robot/*/actuator"
    assert keys.all_radio_tx(run) == "swarmfw/c9-run_1/robot/*/radio/tx"
    assert keys.telemetry(run) == "swarmfw/c9-run_1/telemetry"
    assert keys.world_alive(run) == "swarmfw/c9-run_1/world/alive"
    assert keys.control(run) == "swarmfw/c9-run_1/world/control"


run_ids = st.from_regex(r"[A-Za-z0-9_-]{1,12}", fullmatch=True)
robot_ids = st.integers(min_value=0, max_value=0xFFFF)


@pytest.mark.parametrize("key_of", PER_ROBOT, ids=lambda f: f.__name__)
@given(run=run_ids, robot_id=robot_ids)
def test_robot_id_reads_back_from_every_per_robot_key(
    key_of: Callable[[str, int], str], run: str, robot_id: int
) -> None:
    assert keys.robot_id_from_key(key_of(run, robot_id)) == robot_id


@pytest.mark.parametrize(
    "key",
    [
        "",
        "swarmfw/run/telemetry",
        "swarmfw/run/world/alive",
        "swarmfw/run/world/control",
        "swarmfw/run/robot/*/alive",
        "swarmfw/run/robot/x/sensor",
        "swarmfw/run/robot/-1/sensor",
        "swarmfw/run/robot/01/sensor",
        "swarmfw/run/robot/65536/sensor",
        "swarmfw/run/robot/1/bogus",
        "swarmfw/run/robot/1/radio",
        "swarmfw/run/robot/1/sensor/extra",
        "swarmfw/run/robot/1/",
        "swarmfw/run/robot/1",
        "swarmfw/bad run/robot/1/sensor",
        "swarmfw//robot/1/sensor",
        "other/run/robot/1/sensor",
        "/swarmfw/run/robot/1/sensor",
        "swarmfw/run/robot/١/sensor",  # a non-ASCII digit
    ],
)
def test_foreign_keys_are_rejected(key: str) -> None:
    with pytest.raises(ValueError):
        keys.robot_id_from_key(key)


@pytest.mark.parametrize("run", ["", "a/b", "a*", "**", "a b", "run$", "ré", "a\n", "a?b", "x#"])
def test_bad_run_ids_are_rejected(run: str) -> None:
    with pytest.raises(SwarmfwError):
        keys.validate_run_id(run)
    for key_of in PER_ROBOT:
        with pytest.raises(SwarmfwError):
            key_of(run, 1)
    for key_of_run in (keys.all_alive, keys.all_actuators, keys.all_radio_tx, keys.telemetry, keys.world_alive):
        with pytest.raises(SwarmfwError):
            key_of_run(run)
    with pytest.raises(SwarmfwError):
        keys.control(run)


@pytest.mark.parametrize("robot_id", [-1, 0x10000])
def test_robot_ids_outside_u16_are_rejected(robot_id: int) -> None:
    for key_of in PER_ROBOT:
        with pytest.raises(ValueError):
            key_of("run", robot_id)


# --- the tables of every key kind (the router's access control is generated from them) ---------------------------


def _builders(arity: int) -> dict[str, Callable[..., str]]:
    """The public key builders of protocol/keys.py taking ``arity`` arguments (the run, and maybe a robot id)."""
    found: dict[str, Callable[..., str]] = {}
    for name, value in vars(keys).items():
        if name.startswith("_") or not inspect.isfunction(value) or value.__module__ != keys.__name__:
            continue
        signature = inspect.signature(value)
        params = list(signature.parameters)
        if params[:1] != ["run"] or len(params) != arity or signature.return_annotation != "str":
            continue
        if value(*["run", 7][:arity]).startswith(f"{keys.ROOT}/"):  # a key (validate_run_id is not one)
            found[name] = value
    return found


def test_every_per_robot_key_builder_is_in_the_robot_key_table() -> None:
    per_robot = _builders(2)
    assert set(per_robot) == {"sensor", "actuator", "radio_tx", "radio_rx", "alive"}
    table = {kind.key("run", 7): kind for kind in keys.ROBOT_KEYS}
    assert {build("run", 7) for build in per_robot.values()} == set(table)
    assert len(table) == len(keys.ROBOT_KEYS)
    assert {kind.suffix: (kind.from_robot, kind.token) for kind in keys.ROBOT_KEYS} == {
        "sensor": (False, False),
        "actuator": (True, False),
        "radio/tx": (True, False),
        "radio/rx": (False, False),
        "alive": (True, True),
    }


def test_every_wildcard_is_a_robot_kind_over_every_robot_and_every_world_key_is_in_its_table() -> None:
    one_arg = _builders(1)
    wildcards = {name for name in one_arg if name.startswith("all_")}
    assert {one_arg[name]("run") for name in wildcards} <= {kind.every("run") for kind in keys.ROBOT_KEYS}
    world = {one_arg[name]("run") for name in set(one_arg) - wildcards}
    assert world == {world_key.build("run") for world_key in keys.WORLD_KEYS}
    assert len(world) == len(keys.WORLD_KEYS)
    for kind in keys.ROBOT_KEYS:
        assert keys.robot_id_from_key(kind.key("run", 65535)) == 65535
