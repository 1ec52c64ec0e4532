"""The energy budget of a charger: the formula on the paper's currents, a scenario's currents and jitter, edge cases."""

from __future__ import annotations

import pytest

from base.errors import SwarmfwError
from deploy.config.energy_budget import DUTY_CYCLE, MOVING_SHARE, EnergyBudget
from deploy.config.scenario import load_scenario
from worldsim.params import WorldParams


def test_the_papers_currents_keep_ten_robots_per_charger() -> None:
    budget = EnergyBudget.of_world(WorldParams())
    assert (budget.charger_current_a, budget.joined_current_a, budget.travelling_current_a) == (15.0, 1.2, 1.0)
    assert (budget.duty_cycle, budget.moving_share) == (DUTY_CYCLE, MOVING_SHARE) == (0.8, 0.1)
    assert budget.mean_draw_a == pytest.approx(1.18)
    assert budget.robots == 10  # floor(0.8 * 15 / 1.18) = floor(10.17)
    assert budget.worked() == "floor(0.8 * 15 A / (0.9 * 1.2 A + 0.1 * 1 A)) = 10 robots"


def test_the_reference_scenarios_jitter_averages_out() -> None:
    world = load_scenario("c9").world
    assert world.current_jitter == (0.8, 1.2)
    assert EnergyBudget.of_world(world) == EnergyBudget.of_world(WorldParams())


@pytest.mark.parametrize(
    ("world", "robots"),
    [
        (WorldParams(charger_current_a=30.0), 20),  # twice the charger: floor(20.34)
        (WorldParams(current_jitter=(1.0, 1.4)), 8),  # robots draw 1.2 times as much: floor(8.47)
        (WorldParams(processing_current_a=0.0), 42),  # no processing load: 12 / (0.9 * 0.2 + 0.1 * 1.0) = 42.9
        (WorldParams(charger_current_a=0.0), 0),
    ],
)
def test_the_budget_follows_the_currents(world: WorldParams, robots: int) -> None:
    assert EnergyBudget.of_world(world).robots == robots


def test_an_exact_quotient_is_not_lost_to_rounding() -> None:
    # 0.7 * 12 / 1.2 is 6.999999999999999 in binary floating point; the budget is 7.
    assert EnergyBudget(12.0, 1.2, 1.2, duty_cycle=0.7, moving_share=0.0).robots == 7


def test_robots_that_draw_nothing_have_no_limit() -> None:
    budget = EnergyBudget(15.0, 0.0, 0.0)
    assert budget.robots is None
    assert budget.worked().endswith("= no limit")


@pytest.mark.parametrize("field", ["duty_cycle", "moving_share"])
@pytest.mark.parametrize("value", [-0.1, 1.5, float("nan")])
def test_a_share_outside_0_1_is_refused(field: str, value: float) -> None:
    with pytest.raises(SwarmfwError, match=f"energy budget {field} = .*: must be a share in"):
        EnergyBudget(15.0, 1.2, 1.0, **{field: value})
