"""Two robots that claim one label, in any state, leave it to one of them (healing's condition 17).

Found by ``swarmfw chaos`` (issue 22): on c-9, seed 8210, ``partition=2921-3039:0+9`` cut robot 9 off with the
station; the station confirmed it label 1 while robot 4 went up to label 1 outside. After the heal robot 9 (Joining
label 1) and robot 4 (GoUp label 1) stood on either side of the charger for the rest of the run. Pattern c (see
:mod:`tests.agent.builders`).
"""

from __future__ import annotations

from dataclasses import replace

from hypothesis import given
from hypothesis import strategies as st

from agent import healing
from agent.decide import decide
from agent.fsm import NO_LABEL, Condition, Conditions, State
from agent.neighbours import Neighbour
from agent.sense import Heard
from agent.state import FirmwareState, GuidanceFix
from tests.agent.builders import ME, PARAMS, beacon, firmware, neighbour, setup, state_of, table, tick

T = 1000
MARGIN = PARAMS.duplicate_margin_soc


def claiming(state: State, label: int, *neighbours: Neighbour) -> FirmwareState:
    """A robot in ``state`` with ``label`` as its own, guided just now, hearing ``neighbours``."""
    fix = GuidanceFix(T, 0, 10.0, 0.0, 3.14, 0.0)
    return FirmwareState(
        neighbours=table(*neighbours),
        state=state,
        label=label,
        error_angle_rad=0.0,
        fix=fix,
        last_guidance_tick=T,
        progress_tick=T,
    )


def conditions(s: FirmwareState, soc: float, robot_id: int = ME) -> Conditions:
    return decide(setup(robot_id), s, Heard(), T, soc).conditions


DUPLICATE = Conditions.of(Condition.DUPLICATE_LABEL)


def test_the_livelock_at_the_charger_the_one_with_more_energy_gives_label_1_up() -> None:
    # robot 9 Joining label 1 (charged), robot 4 going up to label 1 (in need): robot 9 yields, robot 4 keeps it
    nine = claiming(State.JOINING, 1, neighbour(4, State.GO_UP, 1, soc=0.53, heard_tick=T))
    four = claiming(State.GO_UP, 1, neighbour(9, State.JOINING, 1, soc=0.96, heard_tick=T))
    assert conditions(nine, 0.96, robot_id=9) == DUPLICATE
    assert conditions(four, 0.53, robot_id=4) != DUPLICATE


def test_a_robot_in_place_keeps_its_label_from_one_on_its_way_whatever_the_ids() -> None:
    for moving in (State.JOINING, State.GO_UP):
        on_its_way = claiming(moving, 3, neighbour(ME + 1, State.JOINED, 3, heard_tick=T))
        assert conditions(on_its_way, 1.0) == DUPLICATE
        in_place = claiming(State.JOINED, 3, neighbour(ME - 1, moving, 3, heard_tick=T))
        assert conditions(in_place, 1.0) != DUPLICATE


def test_at_any_label_the_one_with_less_energy_keeps_it() -> None:
    # chaos, c-9 seed 38002: after a partition robot 9 (0.40, Joined at label 2, next in line for the charger) and
    # robot 6 (Joined at label 2 outside) claimed label 2; by id robot 9 yielded and went to the tail (min SoC 0.21)
    for label in (1, 2, 7):
        weaker = claiming(State.JOINED, label, neighbour(ME - 1, State.JOINED, label, soc=0.6, heard_tick=T))
        stronger = claiming(State.JOINED, label, neighbour(ME + 1, State.JOINED, label, soc=0.4, heard_tick=T))
        assert conditions(weaker, 0.4) != DUPLICATE
        assert conditions(stronger, 0.6) == DUPLICATE


def test_with_energies_alike_the_higher_id_yields() -> None:
    for label in (1, 3):
        other_soc = 1.0 - MARGIN / 2
        higher = claiming(State.JOINING, label, neighbour(ME - 1, State.JOINING, label, soc=other_soc, heard_tick=T))
        lower = claiming(State.JOINING, label, neighbour(ME + 1, State.JOINING, label, soc=other_soc, heard_tick=T))
        assert conditions(higher, 1.0) == DUPLICATE
        assert conditions(lower, 1.0) != DUPLICATE


def test_an_up_asking_robot_is_in_place_and_yields_to_a_lower_id_in_place() -> None:
    s = claiming(State.UP_ASKING, 3, neighbour(ME - 1, State.JOINED, 3, heard_tick=T))
    assert conditions(s, 1.0) == DUPLICATE
    s = claiming(State.UP_ASKING, 3, neighbour(ME - 1, State.JOINING, 3, heard_tick=T))
    assert conditions(s, 1.0) != DUPLICATE


def test_applicants_do_not_claim_a_label() -> None:
    # Asking and GoDown announce the label they apply for: nobody yields to them, and they yield to nobody
    for applying in (State.ASKING, State.GO_DOWN):
        s = claiming(State.JOINING, 3, neighbour(ME - 1, applying, 3, heard_tick=T))
        assert not healing.duplicated(setup(), s, 1.0)
    s = claiming(State.GO_DOWN, NO_LABEL, neighbour(ME - 1, State.JOINED, 3, heard_tick=T))
    assert not healing.duplicated(setup(), s, 1.0)


claim = st.tuples(st.booleans(), st.integers(0, 255).map(lambda q: q / 255), st.integers(1, 60))


@given(st.integers(1, 9), claim, claim)
def test_of_two_claimants_exactly_one_keeps_the_label(
    label: int, a: tuple[bool, float, int], b: tuple[bool, float, int]
) -> None:
    if a[2] == b[2]:
        b = (b[0], b[1], b[2] + 1)
    assert healing.keeps_label(label, a, b, MARGIN) != healing.keeps_label(label, b, a, MARGIN)


def test_the_firmware_that_yields_goes_free_and_stops_answering_for_the_label() -> None:
    fw = firmware(claiming(State.JOINING, 1), robot_id=9)
    out = tick(fw, T + 1, beacon(4, State.GO_UP, 1, soc=0.5), soc=0.95)
    assert state_of(fw) is State.FREE and out.telemetry.label == NO_LABEL


def test_a_robot_going_up_does_not_yield_to_its_partners_stale_beacon() -> None:
    # the partner held the label we go up to; until its GoDown beacon gets through we may still hear it Joined there
    s = replace(claiming(State.GO_UP, 3, neighbour(ME - 1, State.JOINED, 3, heard_tick=T)), partner_id=ME - 1)
    assert not healing.duplicated(setup(), s, 1.0)
    assert healing.duplicated(setup(), replace(s, partner_id=ME - 2), 1.0)
