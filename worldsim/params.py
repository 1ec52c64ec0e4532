"""World parameters: the physical robot, its battery, the charger, the radio medium and the metric tolerances.

Everything the world simulates is set here, in frozen dataclasses, and every field can be set from a scenario file
(``[world]`` and ``[world.radio]``). Defaults reproduce the paper's original simulations (Table III and the reference
parameters): foot-bot-like robots, 0.1 s steps, a 200 mAh cell, a 15 A charger, and a 3 m range-and-bearing radio with
10-byte frames. Values are checked when a dataclass is built; a bad value raises :class:`base.errors.SwarmfwError` with
one line naming the field.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from base.errors import SwarmfwError
from protocol.radio import MTU_BYTES, PROXIMITY_RAYS_MAX
from worldsim.walls import OCCLUSIONS, Wall


def _fail(owner: str, name: str, value: object, rule: str) -> SwarmfwError:
    return SwarmfwError(f"{owner}.{name} = {value!r}: must be {rule}")


def _check_positive(owner: object, names: tuple[str, ...]) -> None:
    for name in names:
        value = getattr(owner, name)
        if not (math.isfinite(value) and value > 0):
            raise _fail(type(owner).__name__, name, value, "a finite number > 0")


def _check_non_negative(owner: object, names: tuple[str, ...]) -> None:
    for name in names:
        value = getattr(owner, name)
        if not (math.isfinite(value) and value >= 0):
            raise _fail(type(owner).__name__, name, value, "a finite number >= 0")


def _check_probability(owner: object, names: tuple[str, ...]) -> None:
    for name in names:
        value = getattr(owner, name)
        if not 0.0 <= value <= 1.0:
            raise _fail(type(owner).__name__, name, value, "a probability in [0, 1]")


DEAD_BODIES = ("pushable", "static")
STARTS = ("cluster", "spread")
SPREAD_DENSITY_MAX_PER_M2 = 10.0  # about a third of the floor covered by bodies: random placement still fits


@dataclass(frozen=True, slots=True)
class RadioParams:
    """The range-and-bearing radio medium: reach, frame size, measurement noise and injected faults.

    Faults are all off by default and all drawn from the medium's seeded rng; they hold for the whole run (a
    step driver may change them between steps through :meth:`worldsim.radio.RadioMedium.set_faults`, which
    takes a :class:`worldsim.radio_faults.RadioFaults`). ``partitions`` lists groups of robot ids: a frame crosses no
    group boundary, and every id listed in no group belongs to one more, implicit group (so ``[[1, 2, 3]]`` cuts
    robots 1-3 off from the station and the other robots). Burst loss is a Gilbert-Elliott chain per directed
    link: ``burst_probability`` is the long-run share of the link's frames lost in bursts, ``burst_length`` the
    mean number of frames a burst lasts (so the share can be at most L / (L + 1)).

    ``channel_capacity`` (off by default) models a shared channel: a receiver hears at most that many frames in
    one step, and the rest collide (see :meth:`worldsim.radio.RadioMedium.limit`).
    """

    range_cm: float = 300.0  # foot-bot range-and-bearing default
    mtu_bytes: int = MTU_BYTES  # longer frames are refused and counted
    range_noise_cm: float = 0.0  # standard deviation of Gaussian noise on each measured range
    bearing_noise_rad: float = 0.0  # standard deviation of Gaussian noise on each measured bearing
    loss_probability: float = 0.0  # per receiver: the frame is lost
    duplicate_probability: float = 0.0  # per receiver: the frame is handed over twice
    corrupt_probability: float = 0.0  # per receiver: one payload byte is flipped
    delay_probability: float = 0.0  # per receiver: the frame arrives delay_ticks (+ jitter) steps late
    delay_ticks: int = 1  # >= 0 (0 and no jitter: on time)
    delay_jitter_ticks: int = 0  # a delayed frame arrives 0..delay_jitter_ticks more steps late (uniform)
    burst_probability: float = 0.0  # per link: the stationary share of frames lost in bursts
    burst_length: float = 10.0  # per link: the mean burst, in frames (>= 1)
    partitions: tuple[tuple[int, ...], ...] = ()
    channel_capacity: int = 0  # frames one receiver hears in one step at most, the rest collide (0: no limit)
    occlusion: str = "none"  # what blocks a frame's line of sight: "none", "walls", "walls+bodies"

    def __post_init__(self) -> None:
        _check_positive(self, ("range_cm",))
        if self.occlusion not in OCCLUSIONS:
            raise _fail("RadioParams", "occlusion", self.occlusion, f"one of {', '.join(OCCLUSIONS)}")
        if not (isinstance(self.channel_capacity, int) and self.channel_capacity >= 0):
            raise _fail("RadioParams", "channel_capacity", self.channel_capacity, "an integer >= 0 (0: no limit)")
        _check_non_negative(self, ("range_noise_cm", "bearing_noise_rad"))
        RadioParams.check_faults(self)
        if self.mtu_bytes < 1:
            raise _fail("RadioParams", "mtu_bytes", self.mtu_bytes, "an integer >= 1")
        seen: set[int] = set()
        for group in self.partitions:
            for robot_id in group:
                if robot_id < 0 or robot_id in seen:
                    raise _fail("RadioParams", "partitions", self.partitions, "groups of distinct ids >= 0")
                seen.add(robot_id)

    @staticmethod
    def check_faults(owner: object) -> None:
        """Check the fault fields (probabilities, delay, burst) of ``owner``: this class or a RadioFaults."""
        probabilities = ("loss_probability", "duplicate_probability", "corrupt_probability", "delay_probability")
        _check_probability(owner, (*probabilities, "burst_probability"))
        name = type(owner).__name__
        for ticks in ("delay_ticks", "delay_jitter_ticks"):
            value = getattr(owner, ticks)
            if not (isinstance(value, int) and value >= 0):
                raise _fail(name, ticks, value, "an integer >= 0")
        share, length = (float(getattr(owner, field)) for field in ("burst_probability", "burst_length"))
        if not (math.isfinite(length) and length >= 1.0):
            raise _fail(name, "burst_length", length, "a finite number >= 1 (frames)")
        if share > length / (length + 1.0):
            raise _fail(name, "burst_probability", share, f"<= L / (L + 1) = {length / (length + 1.0):.6g}")

    @property
    def faulty(self) -> bool:
        """True when any noise, fault or partition is switched on."""
        return bool(
            self.range_noise_cm
            or self.bearing_noise_rad
            or self.loss_probability
            or self.duplicate_probability
            or self.corrupt_probability
            or self.delay_probability
            or self.burst_probability
            or self.partitions
        )


@dataclass(frozen=True, slots=True)
class WorldParams:
    """The physical world of one run (units: cm, rad, s, A, mAh)."""

    # --- time ---
    step_s: float = 0.1  # one control tick
    physics_substeps: int = 1  # pymunk steps per tick (more: robots stop closer to each other on contact)
    # --- robot body (foot-bot-like differential drive) ---
    robot_radius_cm: float = 8.5
    wheel_base_cm: float = 14.0
    max_wheel_speed_cm_s: float = 25.0
    dead_body: str = "pushable"  # a dead robot's body: "pushable" (a passive mass, wheels 0) or "static" (immovable)
    # --- start: robots start Free, non-overlapping, in a seeded layout ---
    start: str = "cluster"  # "cluster": in the ring below; "spread": spread_density_per_m2 over a square
    spawn_min_cm: float = 30.0  # the cluster's ring; no robot starts closer than this to the station either way
    spawn_max_cm: float = 120.0
    spawn_clearance_cm: float = 2.0  # free space between two robots' bodies at the start
    spread_density_per_m2: float = 0.25  # "spread": robots per square metre (0.25: about 7 within a 3 m range)
    # --- battery (Table III) ---
    capacity_mah: float = 200.0
    initial_soc: float = 1.0
    idle_current_a: float = 0.2  # on-board electronics, always
    drive_current_a: float = 0.8  # added while the commanded wheel speed is non-zero
    processing_current_a: float = 1.0  # added while the firmware reports processing load (Joined)
    battery_curve: bool = False  # gauge SoC from the voltage curve instead of charge / capacity
    current_jitter: tuple[float, float] | None = None  # each robot's currents scaled once by U(lo, hi)
    # --- charger ---
    charger_current_a: float = 15.0
    charger_radius_cm: float = 8.0  # the nearest robot whose centre is this close to the station charges
    # --- metrics ---
    in_place_tolerance_cm: float = 10.0  # a Joined robot this close to its label's position is in place
    network_tolerance_cm: float = 30.0  # a label is covered when some robot is this close to its position
    # --- static obstacles: [[world.walls]] (worldsim.walls) ---
    walls: tuple[Wall, ...] = ()
    # --- the proximity sensor (worldsim.proximity): TickInputs.proximity_cm, empty with 0 rays ---
    proximity_rays: int = 0  # rays around each robot, ray 0 straight ahead; 0: no sensor
    proximity_range_cm: float = 100.0  # a ray reads at most this, from the robot's rim
    # --- radio ---
    radio: RadioParams = field(default_factory=RadioParams)

    def __post_init__(self) -> None:
        if self.dead_body not in DEAD_BODIES:
            raise _fail("WorldParams", "dead_body", self.dead_body, f"one of {', '.join(DEAD_BODIES)}")
        if self.start not in STARTS:
            raise _fail("WorldParams", "start", self.start, f"one of {', '.join(STARTS)}")
        density = self.spread_density_per_m2
        if not (math.isfinite(density) and 0.0 < density <= SPREAD_DENSITY_MAX_PER_M2):
            raise _fail("WorldParams", "spread_density_per_m2", density, f"in (0, {SPREAD_DENSITY_MAX_PER_M2:g}]")
        _check_positive(
            self,
            (
                "step_s",
                "robot_radius_cm",
                "wheel_base_cm",
                "max_wheel_speed_cm_s",
                "spawn_max_cm",
                "capacity_mah",
                "charger_radius_cm",
                "in_place_tolerance_cm",
                "network_tolerance_cm",
            ),
        )
        _check_non_negative(
            self,
            (
                "spawn_min_cm",
                "spawn_clearance_cm",
                "idle_current_a",
                "drive_current_a",
                "processing_current_a",
                "charger_current_a",
            ),
        )
        if self.physics_substeps < 1:
            raise _fail("WorldParams", "physics_substeps", self.physics_substeps, "an integer >= 1")
        if not 0 <= self.proximity_rays <= PROXIMITY_RAYS_MAX:
            raise _fail("WorldParams", "proximity_rays", self.proximity_rays, f"an integer in 0..{PROXIMITY_RAYS_MAX}")
        if not (math.isfinite(self.proximity_range_cm) and self.proximity_range_cm > 0.0):
            raise _fail("WorldParams", "proximity_range_cm", self.proximity_range_cm, "a finite number > 0")
        if self.spawn_min_cm > self.spawn_max_cm:
            raise _fail("WorldParams", "spawn_min_cm", self.spawn_min_cm, "<= spawn_max_cm")
        if not 0.0 < self.initial_soc <= 1.0:
            raise _fail("WorldParams", "initial_soc", self.initial_soc, "in (0, 1]")
        jitter = self.current_jitter
        if jitter is not None and not (len(jitter) == 2 and 0.0 < jitter[0] <= jitter[1]):
            raise _fail("WorldParams", "current_jitter", jitter, "a pair [lo, hi] with 0 < lo <= hi")
