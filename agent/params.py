"""Firmware parameters: thresholds, timeouts, speeds and navigation gains, each overridable from a scenario.

Defaults reproduce the paper's original simulations; every field can be set in a scenario file's ``[firmware]`` table.
Timeouts are in control ticks (``tick_s`` each). No constant that shapes behaviour lives anywhere else in the firmware.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

GAUGES = ("reference", "linear")
"""The battery gauges the ``"need"`` policy's defaults are tuned for (``FirmwareParams.gauge``): the reference
battery's voltage curve with per-robot current jitter, or the world's own linear gauge with every robot alike."""


@dataclass(frozen=True, slots=True)
class FirmwareParams:
    # --- energy (Section II-B, IV-C) ---
    exchange_policy: str = "need"  # the energy rule of condition (8), one of agent.exchange.POLICIES
    # the gauge the "need" defaults are tuned for, one of GAUGES: the field defaults here are "reference"; "linear"
    # lays GAUGE_DEFAULTS["linear"] over them (for_gauge). A scenario picks it from [world] battery_curve.
    gauge: str = "reference"
    upper_threshold_soc: float = 0.80  # the robot on the station refuses exchanges until its SoC exceeds this
    lower_threshold_soc: float = 0.50  # at or below this a Joined robot asks once its predecessor has more energy
    # "margin" policy
    exchange_below_soc: float = 0.80  # a robot charged to this (the upper threshold) does not ask to exchange
    exchange_margin_soc: float = 0.08  # lead a full predecessor needs; shrinks to 0 at the lower threshold
    # "need" policy (agent/exchange.py)
    need_soc: float = 0.55  # a robot is in need below this plus need_per_hop_soc per exchange between it and the
    need_per_hop_soc: float = 0.02  # station (the depth of its label below label 1)
    need_margin_soc: float = 0.02  # lead the predecessor needs before a robot in need asks (none at the lower one)
    # ... plus need_per_queued_soc for each robot heard in the pattern (below label 1) within need_queue_window_soc
    # of its SoC: they need the charger about when it does, one visit each (robots that drain in step, as on the
    # linear gauge); 0 (the reference battery's jitter spreads the robots out) skips the count
    need_per_queued_soc: float = 0.0
    need_queue_window_soc: float = 0.05
    charged_soc: float = 0.99  # the robot on the station gives way once charged to this ...
    urgent_soc: float = 0.53  # ... or, past the upper threshold, to a robot below this
    refill_soc: float = 0.65  # next to a station robot charged to charged_soc, a robot below this asks
    # --- timeouts in ticks (Table II conditions 2, 4, 9) ---
    reply_timeout: int = 15  # Asking / UpAsking: no reply for this long counts as rejected / denied
    label_search_wait: int = 15  # Free: ticks between two label applications
    refused_label_wait: int = 100  # Free: a label refused to us is not asked for again for this long
    retry_jitter_modulus: int = 7  # Free: the back-off on entering Free grows by robot_id % this, to stagger retries
    predecessor_lost_timeout: int = 50  # Joining / GoUp: predecessor unheard "for a while"
    godown_wait: int = 50  # GoDown: the robot taking our place unheard for this long -> Free
    godown_timeout_factor: int = 10  # GoDown: after this many godown_wait in all, give up (-> Free) even if heard
    request_period: int = 5  # ticks between two repeats of an application or exchange request
    neighbour_expiry: int = 10  # a neighbour unheard for this many ticks is forgotten
    # --- healing (agent/healing.py): a label whose holder is gone ---
    vacancy_timeout: int = 100  # a label once heard held and unheard for longer than this is vacant
    vacancy_earshot_cm: float = 230.0  # ... judged only this near: the radio's 300 cm range less a margin
    # a successor label unheld for longer than this (local healing had its chance; a burst of lost frames this long
    # is rare) is noticed beyond earshot: its predecessor sends a vacancy notice every vacancy_notice_period ticks,
    # relayed at most vacancy_notice_hops times; a Joined leaf with a higher label that hears it goes Free
    vacancy_notice_after: int = 200
    vacancy_notice_period: int = 20
    vacancy_notice_hops: int = 3
    # a robot leaving its label for a vacancy counts it held until then, so the hole it leaves is noticed from its new
    # label (chaos: label 8 unheld for ever after its holder moved up to label 6)
    record_label_left: bool = True
    # a robot that loses its way going up keeps the label it came from aside and takes it back when refused (chaos:
    # the weakest robot went Free and healing closed its label)
    back_when_lost_going_up: bool = True
    # a Joined robot that has heard its predecessor's label held by nobody for this long is not where it thinks it is
    # (chaos: a robot Joined 330 cm from its label, out of its predecessor's range, ran empty there): it goes Free
    # and finds a label again (0: never). In a forest it also frees a robot whose tree came back after its station was
    # off (chaos, forest25: the charging spot stayed empty, its successor never heard it held and ran down to 0.10)
    predecessor_gone_timeout: int = 600
    # a robot that moved for a vacancy (healing) or went up, and finds the label it moved to held by a robot that keeps
    # it, goes back to the label it left instead of going Free (chaos: robot 6 moved up in a burst of lost frames, met
    # the holder it had not heard, went Free and re-entered at a leaf 300 steps later: min SoC 0.239)
    back_when_move_duplicated: bool = True
    notice_beside_free: bool = False  # a vacancy noticed beside Free robots too (in a forest they may look elsewhere)
    # a leaf gone Free for a notice leaves its label alone this long: time to orbit into earshot of the vacant label's
    # predecessor (with refused_label_wait it took its label back again and again, and the hole stayed open for 1500
    # steps and more)
    noticed_leave_wait: int = 600
    duplicate_margin_soc: float = 0.05  # two robots claim label 1: the one with less energy by this much keeps it
    blocked_wait: int = 100  # ticks without getting closer to the target that count as blocked
    blocked_arrive_cm: float = 25.0  # Joining / GoUp: blocked this near the target counts as arrived
    progress_cm: float = 1.0  # getting this much closer to the target counts as progress
    pushed_away_cm: float = 10.0  # pushed this much farther from the target than the closest yet: a new attempt
    tick_s: float = 0.1  # the control tick period in seconds (turns distances at full speed into ticks)
    # --- motion (foot-bot-like differential drive) ---
    max_speed_cm_s: float = 25.0
    wheel_base_cm: float = 14.0
    arrive_tolerance_cm: float = 6.0  # per axis, in the shared reference frame
    settle_tolerance_cm: float = 3.0  # a Joined robot farther than this from its target keeps closing in
    safety_distance_cm: float = 40.0  # collision avoidance around Joined robots
    repulsion_gain: float = 1.5  # cm of push per cm a Joined robot is inside the safety distance
    godown_sidestep_cm: float = 25.0  # how far a GoDown robot steps aside for its successor
    godown_make_room_cm: float = 120.0  # GoDown: holds its place until the robot going up is this close
    taking_place_cm: float = 95.0  # GoUp: this near its target it is taking the place: its partner may go down
    godown_sidestep_slack_ticks: int = 10  # ticks it keeps stepping aside beyond the time to cover that at full speed
    # --- Free / Asking orbit (Section IV-B force field) ---
    orbit_distance_cm: float = 200.0  # d_o: preferred distance to robots in the pattern
    orbit_tangential: float = 0.6  # d_m relative to the radial term: strength of the orbiting term
    # --- control ---
    heading_gain: float = 2.0  # rad/s of turn per rad of heading error
    distance_gain: float = 2.0  # cm/s of forward speed per cm of distance
    min_pred_range_cm: float = 0.5  # below this range a bearing is too ill-conditioned to update error angles
    guidance_fresh_ticks: int = 0  # the target is steered to only on guidance this old: after a turn it is stale
    # --- radio duty: a robot that holds still needs to say so less often ---
    beacon_period: int = 1  # ticks between two state beacons of a moving robot (any state change is sent at once)
    beacon_period_still: int = 5  # ... of a robot holding its place (Joined, UpAsking, the station)
    # ... of a Free robot. Nobody steers by a Free robot's range and bearing (the orbit, the avoidance and the guidance
    # read robots in the pattern); that it is there counts (deployment, healing), and at 5 it stays in every table
    # (neighbour_expiry) with one beacon of two lost: a crowd of Free robots sends 5 times fewer frames. Left at 1 (as
    # before) until the sweeps and chaos batches are run on 5: a GoDown robot's side and other reads of a Free
    # robot's bearing move some runs (docs/performance.md, Free robots' beacons)
    beacon_period_free: int = 1
    guidance_period: int = 1  # ticks between two guidance frames to a moving successor (Joining, GoUp)
    guidance_period_still: int = 5  # ... to a successor holding its place
    # --- forests (agent/forest_firmware.py): which tree a robot serves ---
    forest_rebind_wait: int = 200  # Free this long in one tree (no free label there): take another tree heard
    station_off_memory: int = 300  # a station heard off counts as off this long from the last beacon or notice of it
    station_notice_period: int = 50  # a robot that hears that a station is off tells the others once a period ...
    station_notice_hops: int = 8  # ... relayed this many times (robots of the trees around need to know)
    graft_reach_cm: float = 230.0  # an off station's positions hang on a live tree's position this near (or drop)
    # a robot looking for a label inside a forest (pattern robots heard all around it: the orbit field cancels) walks
    # instead: straight ahead, turning every walk_leg_ticks by an angle drawn from its id (no gap wider than
    # walk_gap_deg between the bearings of the pattern robots it hears counts as inside)
    walk_leg_ticks: int = 100
    walk_turn_ticks: int = 10
    walk_gap_deg: float = 150.0
    # --- implementation ---
    decode_cache_size: int = 256  # decoded payloads remembered per robot (beacons and guidance repeat byte for byte)

    @property
    def sidestep_ticks(self) -> int:
        """How many ticks a GoDown robot steps aside: the sidestep at full speed, plus the slack."""
        return round(self.godown_sidestep_cm / self.max_speed_cm_s / self.tick_s) + self.godown_sidestep_slack_ticks


GAUGE_DEFAULTS: dict[str, dict[str, Any]] = {
    "reference": {},  # the field defaults: tuned on the reference battery (curve, currents jittered 80-120 %)
    # the world's linear gauge, every robot alike: the robots drain in step and queue for the charger together, so a
    # robot counts the robots it hears queueing with it, each worth a little more than what it drains while the
    # charger serves one (0.04: a visit of some 250 steps at 1.2 A on 200 mAh); docs/exchange-rule.md, the gauge
    "linear": {"need_per_queued_soc": 0.05, "need_queue_window_soc": 0.07},
}
"""Per gauge, the ``"need"`` defaults that differ from the field defaults."""


def for_gauge(gauge: str, **fields: Any) -> FirmwareParams:
    """The firmware parameters tuned for ``gauge`` (one of :data:`GAUGES`), with ``fields`` laid over them."""
    return FirmwareParams(**{**GAUGE_DEFAULTS[gauge], "gauge": gauge, **fields})
