"""The energy rule of the exchange operation (paper Section II-B, Theorem 1), as pure functions.

Theory of operation: a Joined robot charged to ``exchange_below_soc`` or more never asks to swap places. Below
that it asks its predecessor when the predecessor has more energy by more than a margin, the full
``exchange_margin_soc`` on a full battery and shrinking linearly to nothing at the lower threshold (at or below it,
any lead will do), so that a well-charged swarm does not shuffle for nothing. The predecessor agrees when it really
has more energy than the asker and, if it is the robot on the charging station (label 1), only once it has charged
past the upper threshold. The firmware applies these rules one hop at a time;
:mod:`tests.agent.test_exchange_theorem` applies them to whole trees to check Theorem 1. Standard library only.
"""

from __future__ import annotations

from agent.params import FirmwareParams


def wants_exchange(own_soc: float, pred_soc: float, params: FirmwareParams) -> bool:
    """Condition (8): we are below ``exchange_below_soc`` and the predecessor leads us by more than the margin."""
    if own_soc >= params.exchange_below_soc:
        return False
    return pred_soc > own_soc + exchange_margin(own_soc, params)


def exchange_margin(own_soc: float, params: FirmwareParams) -> float:
    """How much more energy the predecessor must have: the full margin on a full battery, shrinking linearly to
    none at the lower threshold. Two robots that drain side by side keep their energy difference; a fixed margin
    would let a slightly weaker robot wait below its predecessor for ever, a shrinking one lets it up in time."""
    lower = params.lower_threshold_soc
    if own_soc <= lower:
        return 0.0
    return params.exchange_margin_soc * min(1.0, (own_soc - lower) / (1.0 - lower))


def grants_exchange(pred_label: int, pred_soc: float, requester_soc: float, params: FirmwareParams) -> bool:
    """The predecessor's side: it has more energy, and the robot on the station has charged enough."""
    if pred_label == 1 and pred_soc <= params.upper_threshold_soc:
        return False
    return requester_soc < pred_soc
