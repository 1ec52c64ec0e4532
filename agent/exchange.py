"""The energy rule of the exchange operation (paper Section II-B, Theorem 1), as pure functions, one per policy.

:func:`wants_exchange` is condition (8), a Joined robot asking its predecessor to swap places; :func:`grants_exchange`
is the predecessor agreeing; :func:`policy_parameters` names the parameters a policy reads, for the run's summary.
The policies and the reasoning behind them are explained in one place: docs/exchange-rule.md. Standard library only.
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
        "need_per_queued_soc",
        "need_queue_window_soc",
        "charged_soc",
        "refill_soc",
        "urgent_soc",
    ),
    "paper": _THRESHOLDS,
    "margin": (*_THRESHOLDS, "exchange_below_soc", "exchange_margin_soc"),
}


def wants_exchange(own_soc: float, pred_soc: float, hops: int, params: FirmwareParams, queued: int = 0) -> bool:
    """Condition (8) of the policy in force: should a Joined robot with ``own_soc``, ``hops`` exchanges away from
    the station (the depth of its label below label 1), ask its predecessor? ``queued`` (``"need"`` only): how many
    robots it hears in the pattern need the charger about when it does (:func:`queued_with`)."""
    policy = params.exchange_policy
    if policy == "need":
        if own_soc <= params.lower_threshold_soc:
            return pred_soc > own_soc
        if pred_soc <= own_soc + params.need_margin_soc:
            return False
        # too little left to wait: for the climb, and for the charger to serve each robot in the same queue first
        in_need = own_soc < params.need_soc + hops * params.need_per_hop_soc + queued * params.need_per_queued_soc
        refill = hops == 1 and pred_soc >= params.charged_soc and own_soc < params.refill_soc  # the charger idles
        return in_need or refill
    if policy == "paper":
        return pred_soc > own_soc or own_soc < params.lower_threshold_soc
    if own_soc >= params.exchange_below_soc:
        return False
    return pred_soc > own_soc + exchange_margin(own_soc, params)


def queued_with(own_soc: float, others_soc: list[float], params: FirmwareParams) -> int:
    """How many of the robots heard in the pattern (their SoC ``others_soc``) queue for the charger with a robot that
    has ``own_soc``: those within ``need_queue_window_soc`` of it, above or below. They need the charger about when
    it does (robots that drain in step: all at once); one far below is served long before."""
    window = params.need_queue_window_soc
    return sum(1 for soc in others_soc if abs(soc - own_soc) <= window)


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
