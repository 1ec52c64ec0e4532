"""A throwaway forest firmware for the world's and the runners' forest tests, until agent/forest_firmware.py lands.

Station k runs the one-station firmware on its own tree; robot r runs it on tree (r - S) mod S. The robots do not
form a forest (they hear every tree's frames), but every run is seeded and deterministic, which is what the tests of
the world, the runners and the transports need. Selected by ``SWARMFW_FOREST_FIRMWARE`` (:data:`STAND_IN`), which
the agent processes of a Zenoh run inherit.
"""

from __future__ import annotations

from agent.firmware import make_firmware
from agent.forest import Forest
from agent.params import FirmwareParams
from agent.sense import DecodeMemo
from base.hal import Controller

STAND_IN = "tests.helpers.forest_stand_in:make_stand_in"


def make_stand_in(
    robot_id: int, forest: Forest, params: FirmwareParams, station: bool = False, decode_memo: DecodeMemo | None = None
) -> Controller:
    n_stations = forest.n_stations
    tree = robot_id if station else (robot_id - n_stations) % n_stations
    # no shared memo: it caches what a payload means in one tree, and these firmwares run different trees
    return make_firmware(robot_id, forest.tree(tree), params, station=station)
