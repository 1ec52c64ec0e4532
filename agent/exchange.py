"""The energy rule of the exchange operation (paper Section II-B, Theorem 1), as pure functions, one per policy.

Theory of operation: ``FirmwareParams.exchange_policy`` names the rule a Joined robot uses to decide whether to ask
its predecessor to swap places (condition (8), :func:`wants_exchange`) and the rule the predecessor uses to agree
(:func:`grants_exchange`). The choreography around them (who may be asked, when a predecessor is free to agree) is
the same for every policy (:mod:`agent.decide`). The policies:

- ``"need"`` (the default): swap only when it will matter. Every swap takes two robots out of the pattern for the
  length of a trip, and a robot that can still reach the station later does not need to go now. The energy a swarm
  needs is fixed (its robots' currents); what a policy decides is how many visits to the charger deliver it and
  how far each visitor climbs (one exchange per level, and the charged robot sinks as far, one exchange per robot
  that passes it). So: a robot asks only when it is *in need*, under ``need_soc`` plus ``need_per_hop_soc`` for
  each exchange between its label and the station (``hops``, the depth of its label below label 1: a deeper robot
  has farther to climb and starts earlier), and only when its predecessor leads it by ``need_margin_soc`` (at or
  below the lower threshold, any lead). The robot on the station stays there until it is charged to
  ``charged_soc`` (a full charge: fewer, longer visits), or, past the upper threshold, gives way early to a robot
  under ``urgent_soc``. A charger that holds a full robot delivers nothing, so next to a station robot charged
  to ``charged_soc`` a robot under ``refill_soc`` asks too, in need or not. Other predecessors agree when they
  have more energy, as in the paper. Theorem 1 holds among robots in need: under the lower threshold exactly, above
  it within ``need_margin_soc`` per level (:mod:`tests.agent.test_exchange_theorem`).
- ``"paper"``: the paper's rule (8) as written: a Joined robot asks when its predecessor has more energy, or when
  its own energy is under the lower threshold, and it asks at once, however well charged it is. The predecessor
  agrees when it has more energy than the asker (the exchange operation of Section II-B swaps only then), the robot
  on the charging station (label 1) only once it has charged past the upper threshold. Below the lower threshold
  the second clause adds nothing the first does not: a robot whose predecessor is weaker asks, and is denied (the
  firmware, which checks the predecessor's rule before asking, does not even ask). Any energy difference starts a
  swap, also while the pattern is still forming; the robot on the charger and the one next to it swap back and
  forth (the one charging gains faster than the other loses, so it leads again as soon as it is past the upper
  threshold), the labels below them wait, and robots run empty (README, Results).
- ``"margin"``: a Joined robot charged to ``exchange_below_soc`` or more never asks. Below that it asks when the
  predecessor has more energy by more than a margin, the full ``exchange_margin_soc`` on a full battery and
  shrinking linearly to nothing at the lower threshold (at or below it, any lead will do), so that a well-charged
  swarm does not shuffle for nothing. The predecessor agrees as in ``"paper"``.

The firmware applies these rules one hop at a time; :mod:`tests.agent.test_exchange_theorem` applies them to whole
trees to check Theorem 1 (the lowest-energy robot reaches label 1). :func:`policy_parameters` names the parameters
a policy reads, for the run's summary. Standard library only.
"""

from __future__ import annotations

from agent.params import FirmwareParams

POLICIES = ("need", "margin", "paper")
"""The exchange policies ``FirmwareParams.exchange_policy`` may name."""

_THRESHOLDS = ("upper_threshold_soc", "lower_threshold_soc")
_PARAMETERS: dict[str, tuple[str, ...]] = {
    "need": (
        *_THRESHOLDS,
        "need_soc",
        "need_per_hop_soc",
        "need_margin_soc",
        "charged_soc",
        "refill_soc",
        "urgent_soc",
    ),
    "paper": _THRESHOLDS,
    "margin": (*_THRESHOLDS, "exchange_below_soc", "exchange_margin_soc"),
}


def wants_exchange(own_soc: float, pred_soc: float, hops: int, params: FirmwareParams) -> bool:
    """Condition (8) of the policy in force: should a Joined robot with ``own_soc``, ``hops`` exchanges away from
    the station (the depth of its label below label 1), ask its predecessor?"""
    policy = params.exchange_policy
    if policy == "need":
        if own_soc <= params.lower_threshold_soc:
            return pred_soc > own_soc
        if pred_soc <= own_soc + params.need_margin_soc:
            return False
        in_need = own_soc < params.need_soc + hops * params.need_per_hop_soc  # too little left to wait
        refill = hops == 1 and pred_soc >= params.charged_soc and own_soc < params.refill_soc  # the charger idles
        return in_need or refill
    if policy == "paper":
        return pred_soc > own_soc or own_soc < params.lower_threshold_soc
    if own_soc >= params.exchange_below_soc:
        return False
    return pred_soc > own_soc + exchange_margin(own_soc, params)


def exchange_margin(own_soc: float, params: FirmwareParams) -> float:
    """``"margin"``: how much more energy the predecessor must have: the full margin on a full battery, shrinking
    linearly to none at the lower threshold. Two robots that drain side by side keep their energy difference; a
    fixed margin would let a slightly weaker robot wait below its predecessor for ever, a shrinking one lets it up
    in time."""
    lower = params.lower_threshold_soc
    if own_soc <= lower:
        return 0.0
    return params.exchange_margin_soc * min(1.0, (own_soc - lower) / (1.0 - lower))


def grants_exchange(pred_label: int, pred_soc: float, requester_soc: float, params: FirmwareParams) -> bool:
    """The predecessor's side: it has more energy, and the robot on the station has charged enough (``"need"``: to
    ``charged_soc``, or past the upper threshold for a requester under ``urgent_soc``; else past the upper
    threshold)."""
    if pred_label == 1:
        if params.exchange_policy == "need":
            charged = pred_soc >= params.charged_soc or (
                pred_soc > params.upper_threshold_soc and requester_soc < params.urgent_soc
            )
            if not charged:
                return False
        elif pred_soc <= params.upper_threshold_soc:
            return False
    return requester_soc < pred_soc


def policy_parameters(params: FirmwareParams) -> dict[str, float]:
    """The parameters the policy in force reads, by name (for the run's summary)."""
    return {name: getattr(params, name) for name in _PARAMETERS[params.exchange_policy]}
