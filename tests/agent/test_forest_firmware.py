"""The firmware in a forest: labels translated at the radio, which tree a robot serves, a charger that is off."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable

import pytest
from hypothesis import given
from hypothesis import strategies as st

from agent.algorithm1 import build_forest
from agent.firmware import Firmware
from agent.forest import Forest, Layout
from agent.forest_firmware import ForestFirmware, joined_state, label_of, make_forest_firmware, relabel
from agent.fsm import NO_LABEL, State
from agent.params import FirmwareParams
from agent.tree import Tree, Vertex
from base.hal import Controller, RadioFrame, TickInputs
from deploy.config.patterns import resolve_pattern
from protocol import radio
from worldsim.params import WorldParams
from worldsim.world import World

FAR_CM = 100_000.0


def two_trees(tree: Tree, far_cm: float = FAR_CM) -> Forest:
    """A forest of ``tree`` at station 0 and a copy of it at station 1, ``far_cm`` away along +x (labels of the
    forest: 0, 1 the stations, 2, 3 their charging spots, then the positions of both, tree 0's first)."""
    vertices = [Vertex(0, -1, -1.0, -1.0), Vertex(1, -1, -1.0, -1.0)]
    n = tree.n_labels
    ids0 = {0: 0, 1: 2}
    ids1 = {0: 1, 1: 3}
    next_label = 4
    for local in range(2, n + 1):
        ids0[local] = next_label
        next_label += 1
    for local in range(2, n + 1):
        ids1[local] = next_label
        next_label += 1
    rows: dict[int, Vertex] = {}
    for ids in (ids0, ids1):
        for local in range(1, n + 1):
            v = tree.vertices[local]
            rows[ids[local]] = Vertex(ids[local], ids[v.pred], v.dist_cm, v.bearing_deg)
    vertices += [rows[label] for label in range(2, next_label)]
    return Forest([(0.0, 0.0), (far_cm, 0.0)], vertices)


def beacon(state: State, label: int, soc: float = 0.8) -> bytes:
    return radio.encode(radio.Beacon(int(state), label, soc))


def frame(sender: int, payload: bytes, range_cm: float = 100.0) -> RadioFrame:
    return RadioFrame(sender, range_cm, 0.0, payload)


# ------------------------------------------------------------------------------------------------ the translation
def test_every_frame_type_has_its_label_where_relabel_rewrites_it() -> None:
    messages: list[radio.Message] = [
        radio.Beacon(int(State.JOINED), 7, 0.5),
        radio.LabelApply(7),
        radio.LabelConfirm(7, 12),
        radio.LabelReject(7, 12),
        radio.Guidance(7, 1.0, 120.0, 0.25),
        radio.ExchangeRequest(7, 0.4),
        radio.ExchangeApprove(7, 12),
        radio.ExchangeDeny(7, 12),
        radio.GoDownApply(7),
        radio.VacancyNotice(7, 2),
    ]
    assert {type(m) for m in messages} == set(radio.FRAME_SIZES)
    for message in messages:
        payload = radio.encode(message)
        assert label_of(payload) == 7
        moved = relabel(payload, {7: 300})
        assert moved is not None and len(moved) == len(payload)
        assert moved == radio.encode(dataclasses.replace(message, label=300))
        assert relabel(payload, {8: 1}) is None  # a label of another tree


@given(st.binary(max_size=12), st.dictionaries(st.integers(0, 0xFFFE), st.integers(0, 0xFFFE), max_size=4))
def test_relabel_never_grows_a_frame_and_leaves_frames_without_a_label_alone(
    payload: bytes, table: dict[int, int]
) -> None:
    moved = relabel(payload, table)
    label = label_of(payload)
    if label == NO_LABEL:
        assert moved == payload
    elif moved is None:
        assert label not in table
    else:
        assert len(moved) == len(payload) and (moved == payload or label_of(moved) == table[label])


def test_a_corrupted_frame_keeps_its_bad_crc() -> None:
    payload = bytearray(radio.encode(radio.LabelApply(7)))
    payload[-1] ^= 0x5A
    assert relabel(bytes(payload), {7: 9}) == bytes(payload)


def test_a_forest_of_one_station_runs_the_trees_own_firmware() -> None:
    tree = resolve_pattern("c")
    firmware = make_forest_firmware(3, Forest.of_tree(tree), FirmwareParams())
    assert type(firmware) is Firmware and firmware.setup.tree == tree


# ------------------------------------------------------------------------------------------------ a tree of a forest
def run(
    make: Callable[[int], Controller], robots: int, steps: int, seed: int = 5
) -> list[tuple[float, float, int, int]]:
    world = World(WorldParams(), robots=robots, seed=seed)
    firmwares = {agent: make(agent) for agent in world.ids}
    for _ in range(steps):
        inputs = world.sense()
        world.advance({agent: firmwares[agent].tick(inp) for agent, inp in inputs.items()})
    columns = world.columns()
    return list(zip(columns.x_cm, columns.y_cm, columns.state, columns.label, strict=True))


def test_a_tree_of_a_forest_moves_as_the_tree_alone_and_announces_forest_labels() -> None:
    """Pattern c at station 0 of a forest whose other tree is out of earshot: the same trajectories bit for bit as
    the tree's firmware alone with the forest's parameters (the world knows one station; its robots 1..9 serve tree
    0), the forest's labels in the telemetry."""
    tree, params = resolve_pattern("c"), FirmwareParams()
    forest = two_trees(tree)
    as_in_a_forest = dataclasses.replace(params, notice_beside_free=True)  # a forest's
    alone = run(lambda agent: Firmware(agent, tree, as_in_a_forest, station=agent == 0), 9, 1500)
    in_forest = run(lambda agent: ForestFirmware(agent, forest, params, station=agent == 0), 9, 1500)
    assert [(x, y, s) for x, y, s, _ in in_forest] == [(x, y, s) for x, y, s, _ in alone]
    to_forest = dict(enumerate(forest.labels(0)))
    assert [label for *_, label in in_forest] == [to_forest.get(label, label) for *_, label in alone]
    assert sum(state == int(State.JOINED) for _, _, state, _ in alone) >= 8


# ------------------------------------------------------------------------------------------------ which tree
def test_a_free_robot_takes_the_tree_it_hears_nearest_and_keeps_it() -> None:
    forest = two_trees(resolve_pattern("c"), far_cm=500.0)
    robot = ForestFirmware(20, forest, FirmwareParams())
    assert robot.tree == -1
    heard = (frame(5, beacon(State.JOINED, 2), 250.0), frame(6, beacon(State.JOINED, 3), 120.0))
    out = robot.tick(TickInputs(0, heard, 0.9))
    assert robot.tree == 1 and all(label_of(p) in (NO_LABEL, *forest.labels(1)) for p in out.broadcasts)
    robot.tick(TickInputs(1, (frame(5, beacon(State.JOINED, 2), 50.0),), 0.9))
    assert robot.tree == 1  # sticky while Free, until the rebind wait


def test_a_free_robot_without_a_label_for_long_takes_the_nearest_other_tree() -> None:
    params = FirmwareParams(forest_rebind_wait=40)
    forest = two_trees(resolve_pattern("c"), far_cm=500.0)
    robot = ForestFirmware(20, forest, params)
    robot.tick(TickInputs(0, (frame(6, beacon(State.JOINED, 3), 120.0),), 0.9))
    assert robot.tree == 1
    for t in range(1, 45):  # both trees heard; tree 1 (the labels heard are held) has no free label for us
        heard = (
            frame(6, beacon(State.JOINED, 3), 120.0),
            frame(5, beacon(State.JOINED, 2), 260.0),
            *(frame(30 + j, beacon(State.JOINED, label), 150.0) for j, label in enumerate(forest.labels(1)[2:])),
        )
        robot.tick(TickInputs(t, heard, 0.9))
    assert robot.tree == 0 and robot.switches == 2
    assert robot.state is State.ASKING and robot.inner.state_value.target_label == 2  # the label after tree 0's spot


def test_a_vacancy_notice_of_another_tree_draws_a_free_robot_there() -> None:
    forest = two_trees(resolve_pattern("c"), far_cm=500.0)
    robot = ForestFirmware(20, forest, FirmwareParams())
    robot.tick(TickInputs(0, (frame(6, beacon(State.JOINED, 3), 120.0),), 0.9))
    notice = radio.encode(radio.VacancyNotice(forest.labels(0)[5], 2))
    robot.tick(TickInputs(1, (frame(6, beacon(State.JOINED, 3), 120.0), frame(9, notice, 280.0)), 0.9))
    assert robot.tree == 0


def test_a_robot_leaves_a_tree_whose_station_says_its_charger_is_off_and_never_takes_it_meanwhile() -> None:
    params = FirmwareParams(station_off_memory=100)
    forest = two_trees(resolve_pattern("c"), far_cm=500.0)
    station1 = ForestFirmware(1, forest, params, station=True)
    off = station1.tick(TickInputs(0, (), 0.0)).broadcasts  # the station's gauge: its charger's supply
    on_beacon = beacon(State.JOINED, 1, 1.0)
    [off_beacon] = [p for p in off if p[0] == int(radio.FrameType.BEACON)]
    assert label_of(off_beacon) == 1 and radio.decode(off_beacon) == radio.Beacon(int(State.JOINED), 1, 0.0)
    robot = ForestFirmware(20, forest, params)
    robot.tick(TickInputs(0, (frame(1, off_beacon, 100.0), frame(6, beacon(State.JOINED, 2), 250.0)), 0.9))
    assert robot.tree == 0  # tree 1 is off, though nearer
    robot.tick(TickInputs(1, (frame(1, on_beacon, 100.0),), 0.9))
    assert robot.tree == 0  # on again, but Free robots keep their tree


def test_a_joined_robot_gives_its_label_up_when_its_station_reports_the_charger_off() -> None:
    tree, params = resolve_pattern("c"), FirmwareParams()
    forest = two_trees(tree, far_cm=FAR_CM)
    world = World(WorldParams(), robots=9, seed=5)
    firmwares = {agent: ForestFirmware(agent, forest, params, station=agent == 0) for agent in world.ids}
    for step in range(1500):
        inputs = world.sense()
        if step >= 1200:  # the world's station input: its charger stops
            inputs[0] = TickInputs(inputs[0].tick, inputs[0].frames, 0.0)
        world.advance({agent: firmwares[agent].tick(inp) for agent, inp in inputs.items()})
        if step == 1199:
            assert sum(f.state is State.JOINED for f in firmwares.values()) >= 9
    near = [f for agent, f in firmwares.items() if agent > 0 and f.tree == -1]
    assert near, "the robots that heard the station left its tree"
    assert all(f.state is State.FREE for f in near)


# ------------------------------------------------------------------------------------------------ a station off
def line_forest() -> Forest:
    """Two stations 500 cm apart on the x axis, positions every 100 cm between and beyond them."""
    points = [(0.0, 0.0), (500.0, 0.0), *((x, 0.0) for x in (100.0, 200.0, 300.0, 400.0, 600.0, 700.0))]
    return build_forest(points, (0, 1))


def test_with_no_station_off_the_layout_is_the_forests_own_trees() -> None:
    forest = line_forest()
    layout = Layout(forest)
    assert layout.labels == tuple(forest.labels(k) for k in range(2)) and layout.trees == forest.trees
    assert layout.dropped == () and [layout.tree_of[g] for g in range(forest.n_labels + 1)] == [
        forest.tree_of(g) for g in range(forest.n_labels + 1)
    ]


def test_an_off_stations_positions_hang_on_the_live_tree_after_its_own_labels_at_their_own_places() -> None:
    forest = line_forest()
    layout = Layout(forest, frozenset({1}), reach_cm=230.0)
    own, grown = forest.labels(0), layout.labels[0]
    assert grown[: len(own)] == own and sorted(grown[len(own) :]) == list(forest.labels(1)[1:])
    assert layout.labels[1] == () and layout.trees[1] is None and layout.dropped == ()
    tree = layout.trees[0]
    assert tree is not None
    for local, label in enumerate(grown[1:], start=1):
        assert tree.position_cm(local) == pytest.approx(forest.position_cm(label), abs=1e-9)
        assert tree.vertices[local].dist_cm <= 230.0 or label in own


def test_positions_out_of_reach_of_every_live_tree_are_dropped() -> None:
    forest = line_forest()
    layout = Layout(forest, frozenset({1}), reach_cm=50.0)
    assert set(layout.dropped) == set(forest.labels(1)[1:]) and layout.labels[0] == forest.labels(0)


def joined_robot(robot_id: int, forest: Forest, tree: int, label: int) -> ForestFirmware:
    """A robot Joined at forest ``label`` of ``tree`` (built through the shell's own state switch)."""
    robot = ForestFirmware(robot_id, forest, FirmwareParams())
    robot._take(tree, 0)  # private: a test puts a robot in place without running a whole deployment
    robot._inner = Firmware(
        robot_id,
        forest.tree(tree),
        FirmwareParams(),
        start=joined_state(FirmwareParams(), forest.local_label(label), robot.inner.state_value, 0),
    )
    return robot


def test_a_robot_of_a_station_gone_off_holds_its_place_in_the_tree_it_is_grafted_on_and_tells_the_others() -> None:
    forest = line_forest()
    label = forest.labels(1)[2]  # a position of tree 1
    robot = joined_robot(20, forest, 1, label)
    off_beacon = radio.encode(radio.Beacon(int(State.JOINED), 1, 0.0))
    out = robot.tick(TickInputs(1, (frame(1, off_beacon, 100.0),), 0.9))
    assert robot.off == {1} and robot.tree == 0 and robot.state is State.JOINED and robot.label == label
    assert out.telemetry.label == label
    notices = [radio.decode(p) for p in out.broadcasts if p[0] == int(radio.FrameType.VACANCY_NOTICE)]
    assert notices == [radio.VacancyNotice(1, FirmwareParams().station_notice_hops)]


def test_a_robot_of_a_live_tree_keeps_its_state_when_its_tree_grows_and_relays_the_notice_with_a_hop_less() -> None:
    forest = line_forest()
    label = forest.labels(0)[3]
    robot = joined_robot(21, forest, 0, label)
    before = robot.inner.state_value
    out = robot.tick(TickInputs(1, (frame(9, radio.encode(radio.VacancyNotice(1, 3)), 150.0),), 0.9))
    assert robot.off == {1} and robot.tree == 0 and robot.label == label
    assert robot.inner.state_value.entered_tick == before.entered_tick
    assert robot.inner.setup.tree.n_labels > forest.tree(0).n_labels
    relayed = [radio.decode(p) for p in out.broadcasts if p[0] == int(radio.FrameType.VACANCY_NOTICE)]
    assert relayed == [radio.VacancyNotice(1, 2)]
    quiet = robot.tick(TickInputs(2, (frame(9, radio.encode(radio.VacancyNotice(1, 3)), 150.0),), 0.9))
    assert not [p for p in quiet.broadcasts if p[0] == int(radio.FrameType.VACANCY_NOTICE)]  # once a period


def test_the_belief_that_a_station_is_off_ends_when_it_is_heard_on_or_its_memory_runs_out() -> None:
    params = FirmwareParams(station_off_memory=30)
    forest = line_forest()
    robot = ForestFirmware(22, forest, params)
    robot.tick(TickInputs(0, (frame(9, radio.encode(radio.VacancyNotice(1, 0)), 150.0),), 0.9))
    assert robot.off == {1}
    robot.tick(TickInputs(31, (), 0.9))
    assert robot.off == frozenset()
    robot.tick(TickInputs(32, (frame(1, radio.encode(radio.Beacon(int(State.JOINED), 1, 0.0)), 90.0),), 0.9))
    assert robot.off == {1}
    robot.tick(TickInputs(33, (frame(1, radio.encode(radio.Beacon(int(State.JOINED), 1, 1.0)), 90.0),), 0.9))
    assert robot.off == frozenset()


def notices_in(out_broadcasts: tuple[bytes, ...]) -> list[radio.Message]:
    return [radio.decode(p) for p in out_broadcasts if p[0] == int(radio.FrameType.VACANCY_NOTICE)]


def test_another_trees_vacancy_notice_is_passed_on_across_the_border_with_a_hop_less() -> None:
    forest = line_forest()
    robot = joined_robot(23, forest, 0, forest.labels(0)[3])
    vacant = forest.labels(1)[3]
    heard = (frame(9, radio.encode(radio.VacancyNotice(vacant, 2)), 150.0),)
    assert notices_in(robot.tick(TickInputs(1, heard, 0.9)).broadcasts) == [radio.VacancyNotice(vacant, 1)]
    assert notices_in(robot.tick(TickInputs(2, heard, 0.9)).broadcasts) == []  # once a period
    spent = (frame(9, radio.encode(radio.VacancyNotice(vacant, 0)), 150.0),)
    period = FirmwareParams().vacancy_notice_period
    assert notices_in(robot.tick(TickInputs(2 + period, spent, 0.9)).broadcasts) == []  # no hops left
    assert robot.tree == 0 and robot.label == forest.labels(0)[3]  # a Joined robot is not drawn away


def test_a_free_robot_moving_on_tries_the_tree_it_tried_longest_ago() -> None:
    params = FirmwareParams(forest_rebind_wait=10)
    points = [(0.0, 0.0), (500.0, 0.0), (0.0, 500.0), (100.0, 0.0), (400.0, 0.0), (0.0, 400.0)]
    forest = build_forest(points, (0, 1, 2))
    robot = ForestFirmware(30, forest, params)
    taken: list[int] = []
    for t in range(0, 60):
        heard = tuple(  # every tree heard, none with a free label: tree 0 nearest, then 1, then 2
            frame(40 + j, beacon(State.JOINED, label), 100.0 + 50.0 * forest.tree_of(label))
            for j, label in enumerate(range(3, forest.n_labels + 1))
        )
        robot.tick(TickInputs(t, heard, 0.9))
        if not taken or taken[-1] != robot.tree:
            taken.append(robot.tree)
    assert taken[:4] == [0, 1, 2, 0]


def test_a_robot_looking_for_a_label_orbits_the_robots_of_other_trees_too() -> None:
    """Drawn to a tree out of earshot, a Free robot still moves: it hears the others' beacons without labels."""
    forest = line_forest()
    robot = ForestFirmware(24, forest, FirmwareParams())
    robot.tick(TickInputs(0, (frame(6, beacon(State.JOINED, forest.labels(1)[2]), 250.0),), 0.9))
    assert robot.tree == 1
    robot._take(0, 1)  # private: bound to tree 0, whose robots it does not hear
    foreign = (frame(6, beacon(State.JOINED, forest.labels(1)[2]), 250.0),)
    out = robot.tick(TickInputs(2, foreign, 0.9))
    assert (out.wheel_left_cm_s, out.wheel_right_cm_s) != (0.0, 0.0)
    heard = robot.inner.state_value.neighbours.get(6)
    assert heard is not None and heard.label == NO_LABEL
    assert robot.tree == 0 and robot.state is State.FREE  # it applies for no label of the tree it hears


def test_a_free_robot_drawn_to_a_vacancy_it_cannot_hear_drives_upstream_and_stays_drawn() -> None:
    forest = line_forest()
    robot = ForestFirmware(25, forest, FirmwareParams())
    tree1 = beacon(State.JOINED, forest.labels(1)[2])
    robot.tick(TickInputs(0, (RadioFrame(6, 250.0, -math.pi / 2, tree1),), 0.9))
    assert robot.tree == 1
    vacant = forest.labels(0)[3]
    heard = (  # robots of tree 1 pass tree 0's notice on: the one to the left heard it nearer the vacancy
        RadioFrame(6, 250.0, -math.pi / 2, tree1),
        RadioFrame(6, 250.0, -math.pi / 2, radio.encode(radio.VacancyNotice(vacant, 1))),
        RadioFrame(7, 250.0, math.pi / 2, radio.encode(radio.VacancyNotice(vacant, 2))),
    )
    out = robot.tick(TickInputs(1, heard, 0.9))
    assert robot.tree == 0  # drawn
    assert out.wheel_right_cm_s > out.wheel_left_cm_s  # turning left, toward the notice with more hops left
    for t in range(2, 400):  # the notices go on: no rebinding meanwhile, however long
        robot.tick(TickInputs(t, heard, 0.9))
    assert robot.tree == 0 and robot.switches == 2


def surrounded(forest: Forest, t: int, ring_cm: float = 120.0) -> tuple[RadioFrame, ...]:
    """Eight Joined robots of tree 0 (not the tree the robot serves) in a ring around it."""
    labels = forest.labels(0)
    ring = tuple(
        RadioFrame(100 + k, ring_cm, -math.pi + k * math.pi / 4, beacon(State.JOINED, labels[1 + k % 3]))
        for k in range(8)
    )
    return ring


def test_a_robot_looking_for_a_label_inside_the_forest_walks_out_where_the_orbit_field_holds_it() -> None:
    """Pattern robots heard all around: the orbit field cancels; the robot walks instead (straight ahead, turning
    at the start of each leg); with walking off (walk_gap_deg 0) it stands where it is."""
    forest = line_forest()
    outputs = {}
    for gap_deg in (150.0, 0.0):
        robot = ForestFirmware(24, forest, FirmwareParams(walk_gap_deg=gap_deg))
        robot.tick(TickInputs(0, (frame(6, beacon(State.JOINED, forest.labels(1)[2]), 250.0),), 0.9))
        assert robot.tree == 1
        outputs[gap_deg] = [robot.tick(TickInputs(t, surrounded(forest, t), 0.9)) for t in range(20, 140)]
        assert robot.tree == 1 and robot.state is State.FREE
    walking, held = outputs[150.0], outputs[0.0]
    assert all(abs(o.wheel_left_cm_s) + abs(o.wheel_right_cm_s) < 1.0 for o in held)
    ahead = [o for o in walking if o.wheel_left_cm_s == o.wheel_right_cm_s]
    assert len(ahead) >= 90 and all(o.wheel_left_cm_s > 20.0 for o in ahead)  # the leg: straight, near full speed
    turning = [o for o in walking if o.wheel_left_cm_s != o.wheel_right_cm_s]
    assert 1 <= len(turning) <= 20  # one turn of walk_turn_ticks at the leg's start


def test_a_robot_looking_for_a_label_at_the_edge_of_the_forest_orbits_as_in_one_tree() -> None:
    forest = line_forest()
    one_side = tuple(f for f in surrounded(forest, 1) if f.sender in (100, 101, 102))  # bearings -180..-90 deg
    walk, no_walk = (ForestFirmware(24, forest, FirmwareParams(walk_gap_deg=g)) for g in (150.0, 0.0))
    for robot in (walk, no_walk):
        robot.tick(TickInputs(0, (frame(6, beacon(State.JOINED, forest.labels(1)[2]), 250.0),), 0.9))
    for t in range(20, 70):
        assert walk.tick(TickInputs(t, one_side, 0.9)) == no_walk.tick(TickInputs(t, one_side, 0.9))
