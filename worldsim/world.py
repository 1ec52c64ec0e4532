"""One world: robots on a floor around charging stations, their batteries, the chargers and the radio medium.

Agents 0..S-1 are the charging stations (S = 1 unless ``stations`` names more), fixed with heading 0 at their spots:
station 0 at the origin, the others where the forest puts them (:attr:`agent.forest.Forest.stations_cm`), so station
0's frame is the shared reference frame of every tree. Agents S..S+N-1 are robots, starting Free in a seeded cluster
around their tree's station (``homes``: the station each robot starts at), or spread over an area at a given density
(``start``). The world knows bodies, batteries and frames, never the firmware's states or the pattern. What a run
achieved (metrics, events, the summary) is measured outside, by the experiment layer (:mod:`deploy.experiment`), from
:meth:`World.columns`.

Theory of operation. Whoever owns the agents drives the world in lockstep (:mod:`deploy.experiment.stepper`):

1. :meth:`World.sense` gives a :class:`base.hal.TickInputs` for every live agent: the step number, the radio frames
   delivered to it during the previous :meth:`World.advance`, and its battery gauge (a station reads its charger's
   supply: 1.0 while it powers, 0.0 while :meth:`World.set_charger` holds it off);
2. the agents tick;
3. :meth:`World.advance` takes their :class:`base.hal.TickOutputs` (a missing agent idles). Wheels are clamped and
   applied, and physics steps. Every robot's battery draws its Table III current, and each powered charger pushes its
   current into the one live robot nearest to its station within ``charger_radius_cm``. A robot whose battery is
   empty dies: it stops where it is, as an obstacle, and no longer senses, sends or receives. Every broadcast goes
   through the radio medium, at the poses after the step, into the receivers' inboxes (at most ``channel_capacity``
   frames each, when that is set). Then ``step`` advances.

Faults that hit a body (:meth:`World.kill`, :meth:`World.empty_battery`) are applied between steps. The telemetry of an
agent is the last one it reported. Randomness comes from the run's seed only, through independent streams for the start
layout, the battery jitter and the radio, so switching on radio noise does not move the robots' starting points. Same
seed and same agents: a bit-identical trajectory.

A heterogeneous swarm gives some robots a body of their own (``bodies``: a whole :class:`WorldParams` per robot, of
which the world reads the battery's capacity, initial charge and currents, the top wheel speed and the radio range
of the robot's frames). Without one, nothing in the step differs from a swarm of equal robots.
"""

from __future__ import annotations

import math
import random
from collections.abc import Mapping, Sequence
from typing import Any, NamedTuple

from base.errors import SwarmfwError
from base.hal import IDLE_OUTPUTS, OFF_TELEMETRY, RadioFrame, Telemetry, TickInputs, TickOutputs
from base.sensing import make_inputs
from worldsim.battery import Battery
from worldsim.links import Pose, Poses
from worldsim.params import WorldParams
from worldsim.physics import Physics, spawn, spawn_forest
from worldsim.proximity import Proximity
from worldsim.radio import Delivery, RadioMedium
from worldsim.walls import Sight, wall_segments

ORIGIN = ((0.0, 0.0),)
"""The stations of a one-station world: station 0 at the origin."""


class RobotColumns(NamedTuple):
    """Every robot's state after the last step, one sequence per column, indexed by robot id - 1. Read only."""

    robot_id: Sequence[int]
    x_cm: Sequence[float]
    y_cm: Sequence[float]
    heading_rad: Sequence[float]
    state: Sequence[int]
    label: Sequence[int]
    soc: Sequence[float]
    alive: Sequence[bool]


class World:
    """The simulated world of one run (see the module docstring for one step)."""

    def __init__(
        self,
        params: WorldParams,
        robots: int,
        seed: int,
        bodies: Mapping[int, WorldParams] | None = None,
        stations: Sequence[tuple[float, float]] = ORIGIN,
        homes: Sequence[int] | None = None,
    ) -> None:
        if robots < 1:
            raise SwarmfwError(f"robots = {robots}: a run needs at least 1 robot")
        if not stations:
            raise SwarmfwError("a world needs at least one charging station")
        if tuple(stations[0]) != (0.0, 0.0):
            raise SwarmfwError(f"station 0 is the origin of the shared frame, not {tuple(stations[0])}")
        n_stations = len(stations)
        if homes is not None and (len(homes) != robots or not all(0 <= k < n_stations for k in homes)):
            raise SwarmfwError(f"homes: one station 0..{n_stations - 1} per robot, got {list(homes)}")
        self.params = params
        self.n_stations = n_stations
        self.station_ids: tuple[int, ...] = tuple(range(n_stations))
        self.ids: tuple[int, ...] = tuple(range(robots + n_stations))
        self.robot_ids: tuple[int, ...] = self.ids[n_stations:]
        self.step = 0
        self.stations_cm: tuple[tuple[float, float], ...] = tuple((float(x), float(y)) for x, y in stations)
        self._station_poses: dict[int, Pose] = {k: (x, y, 0.0) for k, (x, y) in enumerate(self.stations_cm)}
        self._supply = [1.0] * n_stations  # each charger: 1.0 powers, 0.0 held off (the station_off fault)
        spawn_rng = random.Random(f"{seed}/spawn")
        if n_stations == 1:
            starts = spawn(params, robots, spawn_rng)  # the one-station layout, draw for draw as ever
        else:
            starts = spawn_forest(params, self.stations_cm, list(homes or [0] * robots), spawn_rng)
        self._physics = Physics(params, starts)
        jitter_rng = random.Random(f"{seed}/battery")
        jitter = params.current_jitter
        scales = [jitter_rng.uniform(*jitter) if jitter else 1.0 for _ in self.robot_ids]
        self.current_scale: tuple[float, ...] = tuple(scales)
        body = {robot_id: (bodies or {}).get(robot_id, params) for robot_id in self.robot_ids}
        self._batteries = [
            Battery(body[robot_id], scale) for robot_id, scale in zip(self.robot_ids, scales, strict=True)
        ]
        limits = [body[robot_id].max_wheel_speed_cm_s for robot_id in self.robot_ids]
        # None unless some robot's top speed differs: the default step keeps its one clamp for all
        self._limits = limits if any(limit != params.max_wheel_speed_cm_s for limit in limits) else None
        self._alive = [True] * robots
        self.energy_used_as: list[float] = [0.0] * robots  # each robot's own draw so far (ampere-seconds)
        self._telemetry: list[Telemetry] = [IDLE_OUTPUTS.telemetry] * (robots + n_stations)
        ranges = {rid: p.radio.range_cm for rid, p in body.items() if p.radio.range_cm != params.radio.range_cm}
        self.medium = RadioMedium(params.radio, random.Random(f"{seed}/radio"), ranges)
        self._inbox: dict[int, list[RadioFrame]] = {}
        self._charger2 = params.charger_radius_cm**2
        self._pads = _Pads(self.stations_cm, params.charger_radius_cm) if n_stations > 1 else None
        occlusion = params.radio.occlusion
        self._sight = (
            None
            if occlusion == "none"
            else Sight(
                wall_segments(params.walls),
                occlusion == "walls+bodies",
                params.robot_radius_cm,
                frozenset(self.station_ids),  # a station is a pad robots drive onto: no body blocks there
            )
        )
        self._proximity = (
            Proximity(
                wall_segments(params.walls), params.proximity_rays, params.proximity_range_cm, params.robot_radius_cm
            )
            if params.proximity_rays
            else None
        )
        self._poses = self._live_poses(None)
        self._columns = self._make_columns()

    # --- the step loop ----------------------------------------------------------------------------------------

    def sense(self) -> dict[int, TickInputs]:
        """The inputs of the current step for every live agent, the stations included."""
        # make_inputs is called by name, not through a local alias: compiled, that is a direct call of the C
        # function rather than one through the interpreter's calling convention (so is the medium's deliver_into)
        tick, inbox, empty = self.step, self._inbox, ()
        inputs = {k: make_inputs(tick, tuple(inbox.get(k, empty)), supply) for k, supply in enumerate(self._supply)}
        if self._proximity is not None:
            readings = self.proximity()
            for robot_id, is_alive, battery in zip(self.robot_ids, self._alive, self._batteries, strict=True):
                if is_alive:
                    inputs[robot_id] = make_inputs(
                        tick, tuple(inbox.get(robot_id, empty)), battery.soc, readings[robot_id]
                    )
            return inputs
        for robot_id, is_alive, battery in zip(self.robot_ids, self._alive, self._batteries, strict=True):
            if is_alive:
                inputs[robot_id] = make_inputs(tick, tuple(inbox.get(robot_id, empty)), battery.soc)
        return inputs

    def proximity(self) -> dict[int, tuple[float, ...]]:
        """Every robot's proximity readings now (worldsim.proximity), dead bodies' too; empty without the sensor."""
        if self._proximity is None:
            return {}
        physics = self._physics
        bodies = [
            (robot_id, physics.x_cm[index], physics.y_cm[index], physics.heading_rad[index])
            for index, robot_id in enumerate(self.robot_ids)
        ]
        return self._proximity.read(bodies)

    def advance(self, outputs: Mapping[int, TickOutputs]) -> None:
        """Apply the agents' outputs and move the world on by one step."""
        physics, alive, telemetry, limits = self._physics, self._alive, self._telemetry, self._limits
        # a dict's get and the physics' clamp called as such: compiled, a direct call each, where a Mapping's get or a
        # bound method kept in a local is a call through the interpreter (two a robot a step)
        outputs = outputs if isinstance(outputs, dict) else dict(outputs)
        for station_id in self.station_ids:
            station_out = outputs.get(station_id)
            if station_out is not None:
                telemetry[station_id] = station_out.telemetry
        wheels: list[tuple[float, float]] = []
        loads: list[tuple[bool, bool]] = []  # (driving, processing) per robot
        for index, robot_id in enumerate(self.robot_ids):
            out = outputs.get(robot_id) if alive[index] else None
            if out is None:
                wheels.append((0.0, 0.0))
                loads.append((False, False))
                continue
            telemetry[robot_id] = out.telemetry
            if limits is None:
                left, right = physics.clamp(out.wheel_left_cm_s), physics.clamp(out.wheel_right_cm_s)
            else:  # a heterogeneous swarm: each robot its own top speed
                limit = limits[index]
                left = max(-limit, min(limit, out.wheel_left_cm_s))
                right = max(-limit, min(limit, out.wheel_right_cm_s))
            wheels.append((left, right))
            loads.append((left != 0.0 or right != 0.0, out.processing_load))
        physics.step(wheels)
        self._drain(loads)
        poses = self._poses = self._live_poses(self._poses)
        self._inbox = self._route(outputs, poses)
        self._columns = self._make_columns()
        self.step += 1

    @property
    def poses(self) -> Poses:
        """The live agents' poses now (after the last step), with their links: what the radio stamps frames by."""
        return self._poses

    def deliver(self, sender: int, payload: bytes) -> list[Delivery]:
        """Route one broadcast through the radio medium at the current poses (for a real-time radio proxy)."""
        return self.medium.deliver(sender, payload, self._poses)

    def place(self, robot_id: int, x_cm: float, y_cm: float, heading_rad: float) -> None:
        """Put a robot at a pose, at rest, before or between steps (test set-ups and hand-made scenes)."""
        self._physics.place(self._index(robot_id), x_cm, y_cm, heading_rad)
        self._poses = self._live_poses(self._poses)
        self._columns = self._make_columns()

    def set_charger(self, station_id: int, on: bool) -> None:
        """Power the charger of ``station_id`` or hold it off (the station_off fault): off, it charges nobody, and
        the station's ``battery_soc`` input reads 0.0 (its firmware tells the robots)."""
        self._station(station_id)
        self._supply[station_id] = 1.0 if on else 0.0

    def charger_on(self, station_id: int) -> bool:
        return self._supply[self._station(station_id)] > 0.0

    def kill(self, robot_id: int) -> None:
        """The robot stops where it is, as an obstacle, and no longer senses, sends, receives or draws current;
        it reports the off state (no firmware runs on it) until :meth:`revive`."""
        index = self._index(robot_id)
        self._alive[index] = False
        self._stop_body(index)
        self._telemetry[robot_id] = OFF_TELEMETRY
        self._poses = self._live_poses(self._poses)
        self._columns = self._make_columns()

    def revive(self, robot_id: int) -> bool:
        """A killed robot whose battery is not empty comes back (a fresh firmware boots on it); True if it did."""
        index = self._index(robot_id)
        if self._alive[index] or self._batteries[index].empty:
            return False
        self._alive[index] = True
        self._physics.start(index)  # its body moves again
        self._telemetry[robot_id] = IDLE_OUTPUTS.telemetry
        self._poses = self._live_poses(self._poses)
        self._columns = self._make_columns()
        return True

    def empty_battery(self, robot_id: int) -> None:
        """Drain the robot's battery (an injected fault): it dies at once, as a robot that ran empty, and reports
        the off state."""
        index = self._index(robot_id)
        self._batteries[index].empty_now()
        self._alive[index] = False
        self._stop_body(index)
        self._telemetry[robot_id] = OFF_TELEMETRY
        self._poses = self._live_poses(self._poses)
        self._columns = self._make_columns()

    def _stop_body(self, index: int) -> None:
        """A dead robot's body: by default a passive mass that stays where it stopped unless pushed (wheels 0), so
        a robot that dies on the charger's pad can be pushed off it; ``dead_body = "static"``: immovable."""
        if self.params.dead_body == "static":
            self._physics.stop(index)

    def reset_telemetry(self, robot_id: int) -> None:
        """Forget what the robot last reported (a restarted firmware has said nothing yet)."""
        self._index(robot_id)
        self._telemetry[robot_id] = IDLE_OUTPUTS.telemetry
        self._columns = self._make_columns()

    # --- queries ------------------------------------------------------------------------------------------------

    def columns(self) -> RobotColumns:
        """Every robot's pose, last telemetry and gauge after the last step (for recorders)."""
        return self._columns

    def is_station(self, agent_id: int) -> bool:
        return 0 <= agent_id < self.n_stations

    def pose(self, agent_id: int) -> Pose:
        """(x_cm, y_cm, heading_rad) in the world frame; station 0 is at the origin, every station has heading 0."""
        if agent_id < self.n_stations:
            return self._station_poses[self._station(agent_id)]
        index = self._index(agent_id)
        physics = self._physics
        return (physics.x_cm[index], physics.y_cm[index], physics.heading_rad[index])

    def soc(self, agent_id: int) -> float:
        """The battery gauge reading (a station has no battery and reads its charger's supply, 1.0 or 0.0)."""
        if agent_id < self.n_stations:
            return self._supply[self._station(agent_id)]
        return self._batteries[self._index(agent_id)].soc

    def alive(self, agent_id: int) -> bool:
        return self.is_station(agent_id) or self._alive[self._index(agent_id)]

    def telemetry(self, agent_id: int) -> Telemetry:
        """The last telemetry the agent reported (Free, no label before its first report)."""
        if not self.is_station(agent_id):
            self._index(agent_id)
        return self._telemetry[agent_id]

    # --- internals ----------------------------------------------------------------------------------------------

    def _index(self, agent_id: int) -> int:
        first = self.n_stations
        if not first <= agent_id < len(self.ids):
            raise KeyError(f"no robot {agent_id} in a world of robots {first}..{len(self.ids) - 1}")
        return agent_id - first

    def _station(self, agent_id: int) -> int:
        if not 0 <= agent_id < self.n_stations:
            raise KeyError(f"no station {agent_id} in a world of stations 0..{self.n_stations - 1}")
        return agent_id

    def _make_columns(self) -> RobotColumns:
        physics, telemetry = self._physics, self._telemetry[self.n_stations :]
        return RobotColumns(
            self.robot_ids,
            tuple(physics.x_cm),
            tuple(physics.y_cm),
            tuple(physics.heading_rad),
            [t.state for t in telemetry],
            [t.label for t in telemetry],
            [battery.soc for battery in self._batteries],
            tuple(self._alive),
        )

    def _live_poses(self, previous: Poses | None) -> Poses:
        """The poses of the live agents now (``previous``: those they replace, whose links they may reuse)."""
        physics = self._physics
        # read as objects: compiled, a typed float is unboxed and boxed anew (a new object) to go in the tuple; the
        # very floats of a robot standing still make a pose Poses finds equal to the one before at once (identity)
        x_cm: list[Any] = physics.x_cm
        y_cm: list[Any] = physics.y_cm
        heading_rad: list[Any] = physics.heading_rad
        poses: dict[int, Any] = dict(self._station_poses)
        for index, robot_id in enumerate(self.robot_ids):
            if self._alive[index]:
                poses[robot_id] = (x_cm[index], y_cm[index], heading_rad[index])
        return Poses(poses, previous=previous, sight=self._sight)

    def _on_charger(self) -> int | None:
        """The index of the live robot on the station spot (the nearest one within the radius), if any."""
        physics, best, best2 = self._physics, None, self._charger2
        for index, is_alive in enumerate(self._alive):
            if is_alive:
                x, y = physics.x_cm[index], physics.y_cm[index]
                dist2 = x * x + y * y
                if dist2 <= best2:
                    best, best2 = index, dist2
        return best

    def _charging(self) -> set[int]:
        """The indices of the robots a powered charger charges: on each pad, the nearest live robot within the
        radius (as :meth:`_on_charger` picks the one of a one-station world)."""
        pads = self._pads
        if pads is None:
            if not self._supply[0]:
                return set()
            one = self._on_charger()
            return set() if one is None else {one}
        return pads.charging(self._physics.x_cm, self._physics.y_cm, self._alive, self._supply)

    def _drain(self, loads: list[tuple[bool, bool]]) -> None:
        dt_s, charger_a = self.params.step_s, self.params.charger_current_a
        charging = self._charging()
        used = self.energy_used_as
        for index, battery in enumerate(self._batteries):
            if not self._alive[index]:
                continue
            driving, processing = loads[index]
            draw_a = battery.draw_a(driving, processing)
            used[index] += draw_a * dt_s
            net_a = -draw_a
            if index in charging:
                net_a += charger_a
            battery.step(net_a, dt_s)
            if battery.empty:
                self._alive[index] = False
                self._stop_body(index)

    def _route(self, outputs: dict[int, TickOutputs], poses: Poses) -> dict[int, list[RadioFrame]]:
        inbox: dict[int, list[RadioFrame]] = {agent_id: [] for agent_id in poses.ids}
        medium = self.medium
        for receiver, frame in medium.release(poses):
            inbox[receiver].append(frame)
        for sender in self.ids:
            out = outputs.get(sender)
            if out is not None:
                for payload in out.broadcasts:
                    medium.deliver_into(sender, payload, poses, inbox)
        medium.limit(inbox)
        return inbox


class _Pads:
    """The charging pads of a world of several stations, found by grid cell: a robot within the radius of a pad
    lies in one of the 3 x 3 cells around the pad's, so a robot costs one dict look-up, however many stations."""

    __slots__ = ("_cell_cm", "_near", "_radius2", "_stations")

    def __init__(self, stations: Sequence[tuple[float, float]], radius_cm: float) -> None:
        self._stations = tuple(stations)
        self._radius2 = radius_cm * radius_cm
        self._cell_cm = radius_cm * 1.001  # a little wider: rounding never hides a pad
        self._near: dict[tuple[int, int], list[int]] = {}
        for k, (x, y) in enumerate(stations):
            cx, cy = math.floor(x / self._cell_cm), math.floor(y / self._cell_cm)
            for dx in (-1, 0, 1):
                for dy in (-1, 0, 1):
                    self._near.setdefault((cx + dx, cy + dy), []).append(k)

    def charging(
        self, x_cm: Sequence[float], y_cm: Sequence[float], alive: Sequence[bool], supply: Sequence[float]
    ) -> set[int]:
        """The robot each powered pad charges (ties: the later index, as in a one-station world)."""
        best: dict[int, tuple[float, int]] = {}
        near, cell_cm, radius2, stations, floor = self._near, self._cell_cm, self._radius2, self._stations, math.floor
        for index, is_alive in enumerate(alive):
            if not is_alive:
                continue
            x, y = x_cm[index], y_cm[index]
            pads = near.get((floor(x / cell_cm), floor(y / cell_cm)))
            if pads is None:
                continue
            for k in pads:
                sx, sy = stations[k]
                dx, dy = x - sx, y - sy
                dist2 = dx * dx + dy * dy
                if dist2 <= radius2 and supply[k] and dist2 <= best.get(k, (radius2, -1))[0]:
                    best[k] = (dist2, index)
        return {index for _, index in best.values()}
