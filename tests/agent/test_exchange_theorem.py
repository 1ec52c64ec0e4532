"""Theorem 1 on a tree-only exchange simulation: the lowest-energy robot drifts to label 1."""

from __future__ import annotations

import random

from hypothesis import given
from hypothesis import strategies as st

from agent.exchange import (
    POLICIES,
    exchange_margin,
    grants_exchange,
    policy_parameters,
    queued_with,
    wants_exchange,
)
from agent.params import GAUGE_DEFAULTS, GAUGES, FirmwareParams, for_gauge
from agent.tree import Tree
from deploy.config.patterns import resolve_pattern

PARAMS = FirmwareParams(exchange_policy="margin")
# the paper's rule: any energy difference starts an exchange, whatever the asker's own energy
EXACT = FirmwareParams(exchange_policy="paper")


def exchange_rounds(tree: Tree, energy: dict[int, float], rounds: int, params: FirmwareParams) -> dict[int, float]:
    """Apply the firmware's exchange rule on every predecessor/successor edge (not the station), repeatedly.

    ``energy`` maps label -> the energy of the robot holding it; an exchange swaps two robots' labels.
    """
    energy = dict(energy)
    for _ in range(rounds):
        changed = False
        for label in range(2, tree.n_labels + 1):
            pred = tree.pred(label)
            asks = wants_exchange(energy[label], energy[pred], tree.depth(label), params)
            # no upper threshold in this model: it only delays the station robot, the order argument is the same
            if asks and grants_exchange(pred if pred != 1 else -1, energy[pred], energy[label], params):
                energy[label], energy[pred] = energy[pred], energy[label]
                changed = True
        if not changed:
            break
    return energy


@given(seed=st.integers(0, 100_000), pattern=st.sampled_from(["a", "b", "c", "d", "fig2"]))
def test_lowest_energy_robot_reaches_label_1(seed: int, pattern: str) -> None:
    tree = resolve_pattern(pattern)
    rng = random.Random(seed)
    energy = {label: rng.uniform(0.05, 1.0) for label in range(1, tree.n_labels + 1)}
    weakest = min(energy.values())
    final = exchange_rounds(tree, energy, rounds=4 * tree.n_labels, params=EXACT)
    assert final[1] == weakest
    assert sorted(final.values()) == sorted(energy.values())  # exchanges only swap robots
    for label in range(2, tree.n_labels + 1):  # Corollary 1.2: energy never falls along a path from the root
        assert final[label] >= final[tree.pred(label)]
    # with the firmware's defaults (a margin; no asking once charged), among robots that need charging label 1 is
    # within one margin per tree level of the weakest
    energy = {label: rng.uniform(0.05, PARAMS.exchange_below_soc - 0.01) for label in energy}
    weakest = min(energy.values())
    final = exchange_rounds(tree, energy, rounds=4 * tree.n_labels, params=PARAMS)
    depth = max(tree.depth(label) for label in range(1, tree.n_labels + 1))
    assert final[1] <= weakest + PARAMS.exchange_margin_soc * depth
    for label in range(2, tree.n_labels + 1):
        assert final[label] >= final[tree.pred(label)] - PARAMS.exchange_margin_soc


def test_station_robot_keeps_charging_until_the_upper_threshold() -> None:
    assert not grants_exchange(1, 0.79, 0.5, PARAMS)
    assert grants_exchange(1, 0.81, 0.5, PARAMS)
    assert grants_exchange(2, 0.6, 0.5, PARAMS)
    assert not grants_exchange(2, 0.5, 0.6, PARAMS)


def test_margin_applies_only_above_the_lower_threshold() -> None:
    m = PARAMS.exchange_margin_soc
    assert not wants_exchange(PARAMS.exchange_below_soc, 1.0, 2, PARAMS)  # a charged robot does not ask
    assert not wants_exchange(0.78, 0.78 + exchange_margin(0.78, PARAMS) - 0.001, 2, PARAMS)
    assert wants_exchange(0.78, 0.78 + exchange_margin(0.78, PARAMS) + 0.001, 2, PARAMS)
    assert wants_exchange(0.40, 0.41, 2, PARAMS)  # below the lower threshold any difference counts
    # the margin shrinks linearly with the asker's energy, to none at the lower threshold
    lower = PARAMS.lower_threshold_soc
    assert exchange_margin(1.0, PARAMS) == m
    assert abs(exchange_margin((1.0 + lower) / 2, PARAMS) - m / 2) < 1e-12
    assert exchange_margin(lower, PARAMS) == 0.0
    socs = [lower + k * (1.0 - lower) / 50 for k in range(51)]
    margins = [exchange_margin(soc, PARAMS) for soc in socs]
    assert margins == sorted(margins)


def test_robots_draining_side_by_side_exchange_before_the_lower_threshold() -> None:
    """A fixed margin would keep a weaker successor below its predecessor for ever; the shrinking one does not."""
    own, pred = 0.95, 0.95 + 0.7 * PARAMS.exchange_margin_soc
    while not wants_exchange(own, pred, 2, PARAMS):
        own, pred = own - 0.001, pred - 0.001
    assert own > PARAMS.lower_threshold_soc


def test_paper_rule_asks_on_any_lead_or_under_the_lower_threshold() -> None:
    lower = EXACT.lower_threshold_soc
    assert wants_exchange(0.99, 0.995, 2, EXACT)  # however well charged, any lead asks
    assert not wants_exchange(0.7, 0.7, 2, EXACT)
    assert not wants_exchange(0.7, 0.6, 2, EXACT)
    assert wants_exchange(lower - 0.01, lower - 0.2, 2, EXACT)  # under the lower threshold: asks even so ...
    assert not grants_exchange(2, lower - 0.2, lower - 0.01, EXACT)  # ... and the weaker predecessor denies
    assert grants_exchange(2, 0.9, 0.8, EXACT)
    assert not grants_exchange(1, EXACT.upper_threshold_soc, 0.1, EXACT)  # the station robot charges first


def test_policies_name_the_parameters_they_read() -> None:
    assert set(policy_parameters(EXACT)) == {"upper_threshold_soc", "lower_threshold_soc"}
    assert policy_parameters(PARAMS)["exchange_margin_soc"] == PARAMS.exchange_margin_soc
    assert set(POLICIES) == {"need", "paper", "margin"}


NEED = FirmwareParams(exchange_policy="need")


@given(seed=st.integers(0, 100_000), pattern=st.sampled_from(["a", "b", "c", "d", "fig2"]))
def test_need_policy_brings_the_lowest_energy_robot_in_need_to_label_1(seed: int, pattern: str) -> None:
    tree = resolve_pattern(pattern)
    rng = random.Random(seed)
    labels = range(1, tree.n_labels + 1)
    # every robot under the lower threshold: any lead starts a swap, Theorem 1 and Corollary 1.2 hold exactly
    energy = {label: rng.uniform(0.05, NEED.lower_threshold_soc) for label in labels}
    final = exchange_rounds(tree, energy, rounds=4 * tree.n_labels, params=NEED)
    assert final[1] == min(energy.values())
    assert sorted(final.values()) == sorted(energy.values())
    assert all(final[label] >= final[tree.pred(label)] for label in labels if label > 1)
    # every robot in need (under the need of a robot next to the station): within the margin per level
    energy = {label: rng.uniform(0.05, NEED.need_soc) for label in labels}
    final = exchange_rounds(tree, energy, rounds=4 * tree.n_labels, params=NEED)
    depth = max(tree.depth(label) for label in labels)
    assert final[1] <= min(energy.values()) + NEED.need_margin_soc * depth
    assert all(final[label] >= final[tree.pred(label)] - NEED.need_margin_soc for label in labels if label > 1)


def test_need_policy_asks_only_in_need_and_sooner_the_farther_from_the_station() -> None:
    need, per_hop = NEED.need_soc, NEED.need_per_hop_soc
    for hops in (1, 2, 4):
        below, above = need + hops * per_hop - 0.005, need + hops * per_hop + 0.005
        assert wants_exchange(below, below + 0.1, hops, NEED)
        assert not wants_exchange(above, 0.9, hops, NEED)  # it can still reach the station later
    assert not wants_exchange(need - 0.01, need - 0.01 + NEED.need_margin_soc, 2, NEED)  # the lead is too small
    lower = NEED.lower_threshold_soc
    assert wants_exchange(lower - 0.01, lower - 0.005, 2, NEED)  # under the lower threshold any lead counts
    # next to a station robot charged full, a robot under refill_soc asks (the charger would idle)
    assert wants_exchange(NEED.refill_soc - 0.01, NEED.charged_soc, 1, NEED)
    assert not wants_exchange(NEED.refill_soc + 0.01, NEED.charged_soc, 1, NEED)
    assert not wants_exchange(NEED.refill_soc - 0.01, NEED.charged_soc, 2, NEED)  # not next to it


def test_need_policy_on_the_linear_gauge_asks_sooner_for_each_robot_queued_with_it() -> None:
    """Robots that drain in step all need the charger at once: each one queued with a robot raises its need."""
    linear = for_gauge("linear")
    window, per_queued = linear.need_queue_window_soc, linear.need_per_queued_soc
    own = 0.7
    # those within the window of its energy, above or below, queue with it; one far below is served long before
    assert queued_with(own, [0.5, own - window + 0.01, own, own + window - 0.01, own + window + 0.01], linear) == 3
    hops, queued = 2, 4  # in need four visits sooner
    threshold = linear.need_soc + hops * linear.need_per_hop_soc + queued * per_queued
    below, above = threshold - 0.005, threshold + 0.005
    assert wants_exchange(below, 0.99, hops, linear, queued) and not wants_exchange(below, 0.99, hops, linear)
    assert not wants_exchange(above, 0.99, hops, linear, queued)
    assert not wants_exchange(below, below + linear.need_margin_soc, hops, linear, queued)  # still needs the lead
    assert not wants_exchange(below, 0.99, hops, NEED, queued)  # the reference tuning: no queue term


def test_each_gauge_names_itself_and_only_fields_of_the_firmware() -> None:
    assert for_gauge("reference") == FirmwareParams() == NEED
    for gauge in GAUGES:
        params = for_gauge(gauge, need_soc=0.6)
        assert (params.gauge, params.need_soc) == (gauge, 0.6)  # a field given beats the gauge's default
        tuned = {name: value for name, value in GAUGE_DEFAULTS[gauge].items() if name != "need_soc"}
        assert {name: getattr(params, name) for name in tuned} == tuned
    assert for_gauge("linear").need_per_queued_soc > 0.0 == NEED.need_per_queued_soc


def test_need_policy_station_robot_charges_full_unless_a_requester_is_urgent() -> None:
    upper = NEED.upper_threshold_soc
    assert not grants_exchange(1, NEED.charged_soc - 0.01, 0.55, NEED)  # past the upper threshold, not yet full
    assert grants_exchange(1, NEED.charged_soc, 0.55, NEED)
    assert grants_exchange(1, upper + 0.01, NEED.urgent_soc - 0.01, NEED)  # an urgent requester
    assert not grants_exchange(1, upper, NEED.urgent_soc - 0.01, NEED)  # ... once past the upper threshold
    assert grants_exchange(3, 0.7, 0.6, NEED) and not grants_exchange(3, 0.6, 0.7, NEED)
