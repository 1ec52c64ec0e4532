"""The typed summary: its committed JSON Schema is the generated one, real summaries pass it and broken ones do not,
the parts copied from dataclasses keep their fields, and a summary file reads back or fails in one line."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path
from typing import Any, get_type_hints

import pytest
from jsonschema import Draft202012Validator

from base.errors import SwarmfwError
from deploy.bus.world_shell import WorldStats
from deploy.config.scenario import default_scenario
from deploy.experiment import outputs
from deploy.experiment.metrics import SETTLED_FROM_STEP
from deploy.experiment.summary import (
    FAULT_OUTCOMES,
    ExperimentSummary,
    FaultCounts,
    InProcessSummary,
    MetricsSummary,
    RadioCounts,
    WorldCounts,
    main,
    read_summary,
    schema_text,
    summary_schema,
    zenoh_run,
    zenoh_world,
)
from deploy.processes.run import run_inproc
from tests.helpers.summaries import problems_under, schema_problem, written_by_swarmfw
from worldsim.radio import RadioStats

REPO = Path(__file__).resolve().parents[3]
SCHEMA_FILE = REPO / "docs" / "summary.schema.json"


@pytest.fixture(scope="module")
def faulted() -> InProcessSummary:
    """A short in-process run with a fault of every kind the summary records."""
    radio = ("loss=0.1@5-50", "burst=0.1:3", "delay=1:1@10-20", "partition=20-30:1+2")
    robots = ("pause=3@8-15", "kill=1@30", "restart=1@40", "dead=2@45")
    scenario = dataclasses.replace(default_scenario("d"), robots=4, steps=60, faults=(*radio, *robots))
    return run_inproc(scenario, None, progress=False)


def plain(summary: InProcessSummary) -> dict[str, Any]:
    """The summary as summary.json holds it (a copy to break)."""
    loaded: dict[str, Any] = json.loads(json.dumps(summary))
    return loaded


def test_the_committed_schema_is_the_generated_one() -> None:
    assert SCHEMA_FILE.read_text(encoding="utf-8") == schema_text(), (
        "docs/summary.schema.json is stale: python -m deploy.experiment.summary docs/summary.schema.json"
    )
    Draft202012Validator.check_schema(summary_schema())


def test_the_schema_writer_writes_the_file_and_says_a_bad_path_in_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main([str(tmp_path / "schema.json")]) == 0
    assert (tmp_path / "schema.json").read_text(encoding="utf-8") == schema_text()
    assert main([str(tmp_path / "nowhere" / "schema.json")]) == 2
    assert len(capsys.readouterr().err.strip().splitlines()) == 1


def test_every_part_is_closed_and_described() -> None:
    for name, part in summary_schema()["$defs"].items():
        assert part["additionalProperties"] is False, name
        assert part["description"], name
        assert set(part["required"]) <= set(part["properties"]), name


def test_a_real_summary_is_valid(faulted: InProcessSummary) -> None:
    assert schema_problem(plain(faulted)) is None
    kinds = {record["fault"] for record in faulted["faults"]["faults"]}
    assert kinds == {"loss", "burst", "delay", "partition", "pause", "kill", "restart", "dead"}


@pytest.mark.parametrize(
    ("path", "value", "expected"),
    [
        (("depleted",), "none", "$.depleted: 'none' is not of type 'integer'"),
        (("min_soc",), [0.5], "$.min_soc: [0.5] is not of type 'number', 'null'"),
        (("after_step_2000", "joined", "mean"), None, "$.after_step_2000.joined.mean: None is not of type 'number'"),
        (("faults", "frames", "lost"), 1.5, "$.faults.frames.lost: 1.5 is not of type 'integer'"),
        (("faults", "counts", "killed"), True, "$.faults.counts.killed: True is not of type 'integer'"),
        (("radio",), {}, "$.radio: 'burst_lost' is a required property"),
    ],
)
def test_a_wrong_type_anywhere_is_named_where_it_is(
    faulted: InProcessSummary, path: tuple[str, ...], value: object, expected: str
) -> None:
    broken = plain(faulted)
    *parents, key = path
    place = broken
    for parent in parents:
        place = place[parent]
    place[key] = value
    assert schema_problem(broken) == expected


@pytest.mark.parametrize("path", [(), ("faults",), ("faults", "frames"), ("after_formation",), ("radio",)])
def test_an_unknown_key_anywhere_fails(faulted: InProcessSummary, path: tuple[str, ...]) -> None:
    broken = plain(faulted)
    place = broken
    for parent in path:
        place = place[parent]
    place["note"] = 1
    where = "".join(f".{parent}" for parent in path)
    assert schema_problem(broken) == f"${where}: Additional properties are not allowed ('note' was unexpected)"


def test_a_missing_key_fails_and_a_zenoh_key_in_an_inproc_summary_too(faulted: InProcessSummary) -> None:
    broken = plain(faulted)
    del broken["trajectory_sha256"]
    assert schema_problem(broken) == "$: 'trajectory_sha256' is a required property"
    mixed = plain(faulted) | {"bus_auth": True}  # a launched run's key without the rest of its part
    assert schema_problem(mixed) == "$: Additional properties are not allowed ('bus_auth' was unexpected)"


def test_the_copied_parts_have_their_dataclasses_fields() -> None:
    assert get_type_hints(RadioCounts) == get_type_hints(RadioStats)
    world = get_type_hints(WorldStats)
    assert world.pop("transport") is world.pop("clock") is str  # the experiment's own keys
    assert get_type_hints(WorldCounts) == world
    assert tuple(get_type_hints(FaultCounts)) == FAULT_OUTCOMES  # what the injector counts, as it records them


def test_the_late_window_is_named_for_its_first_step() -> None:
    assert f"after_step_{SETTLED_FROM_STEP}" in get_type_hints(MetricsSummary)


def test_only_what_swarmfw_wrote_is_checked(faulted: InProcessSummary, tmp_path: Path) -> None:
    broken = plain(faulted) | {"note": 1}
    (tmp_path / "by-hand").mkdir()
    (tmp_path / "by-hand" / "summary.json").write_text(json.dumps(broken), encoding="utf-8")
    (tmp_path / "not-json").mkdir()
    (tmp_path / "not-json" / "summary.json").write_text("{", encoding="utf-8")
    assert problems_under(tmp_path) == []  # hand-made: not swarmfw's, left alone
    (tmp_path / "good").mkdir()
    outputs.write_summary(tmp_path / "good" / "summary.json", faulted)
    assert written_by_swarmfw(tmp_path / "good" / "summary.json")
    (tmp_path / "swarmfw").mkdir()
    outputs.write_summary(tmp_path / "swarmfw" / "summary.json", broken)  # type: ignore[arg-type]
    assert problems_under(tmp_path) == [
        f"{tmp_path / 'swarmfw' / 'summary.json'}: $: Additional properties are not allowed ('note' was unexpected)"
    ]
    (tmp_path / "swarmfw" / "summary.json").unlink()  # or this test's own check fails it after it ran


def test_a_summary_reads_back_and_a_bad_one_is_one_line(faulted: InProcessSummary, tmp_path: Path) -> None:
    good = tmp_path / "good.json"
    good.write_text(json.dumps(faulted), encoding="utf-8")
    assert read_summary(good) == json.loads(json.dumps(faulted))
    for text, why in [("{", "not JSON"), ("[1]", "not a JSON object"), ('{"pattern": "c"}', "no 'after_formation'")]:
        (tmp_path / "bad.json").write_text(text, encoding="utf-8")
        with pytest.raises(SwarmfwError, match=why) as err:
            read_summary(tmp_path / "bad.json")
        assert "\n" not in str(err.value)
    with pytest.raises(SwarmfwError, match="cannot read"):
        read_summary(tmp_path / "missing.json")
    assert ExperimentSummary.__required_keys__ <= faulted.keys()


def test_an_inproc_summary_is_neither_a_zenoh_worlds_nor_a_launched_runs(faulted: InProcessSummary) -> None:
    with pytest.raises(SwarmfwError, match="not a Zenoh world's summary \\(transport 'inproc'\\)"):
        zenoh_world(faulted)
    with pytest.raises(SwarmfwError, match="not the summary of a run launched over Zenoh"):
        zenoh_run(faulted)
