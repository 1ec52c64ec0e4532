"""A firmware of the user's own: ``[firmware] entry = "package.module:factory"`` (docs/firmware-api.md).

:func:`load_factory` finds the factory: the module is imported from the scenario's directory (``path``, searched
first) or the Python path. :func:`plugin_firmware` calls it for one robot, as
``factory(robot_id, station, params)``, and wraps what it returns in a :class:`CheckedFirmware`. Everything that can go
wrong before the first tick (no such module, a module that fails to import, no such factory, a factory that is not
callable, raises, or returns no controller) is a one-line :class:`base.errors.SwarmfwError`, so a run with a bad entry
exits with status 2 at its start, in process and over Zenoh alike.

At run time nothing a plug-in does crashes the world. :class:`CheckedFirmware` applies the world's own check
(:func:`protocol.checks.check_outputs`) to every :class:`base.hal.TickOutputs` the plug-in returns: outputs of the
wrong type, frames over the radio's 10 bytes, wheel speeds beyond the robot's limit, or a tick that raised, are
dropped and counted by reason (``firmware_rejected`` in the summary), and the robot idles that tick.

A module may name its states: ``STATE_NAMES = {0: "unreached", 1: "reached"}`` beside the factory
(:func:`module_state_names`); the events, the Rerun view and the monitor then say those names instead of the paper's.
"""

from __future__ import annotations

import importlib
import sys
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

from base.errors import SwarmfwError
from base.hal import IDLE_OUTPUTS, Controller, TickInputs, TickOutputs
from protocol.checks import BAD_TYPE, check_outputs
from protocol.radio import STATE_MAX

ENTRY_KEYS = ("entry", "path")
"""The keys of ``[firmware]`` that name the plug-in; the rest of the table is its params."""
SEED_KEY = "seed"
"""The key the factory's params always carry: :func:`robot_seed` of the run's seed and the robot's id."""
RAISED = "raised"
"""The rejection reason of a tick that raised an exception."""
STATE_NAMES_ATTR = "STATE_NAMES"
"""The module attribute that names a plug-in's states: a mapping of state (0..6) to name."""
STATE_NAME_MAX = 40
"""The longest state name (characters): it is written next to every robot in the view."""

Factory = Callable[[int, bool, Mapping[str, object]], Controller]


def robot_seed(run_seed: int, robot_id: int) -> int:
    """The seed a plug-in gets for one robot: distinct for every robot (ids are u16) and every run seed."""
    return run_seed * 65536 + robot_id


def check_entry(entry: str, where: str) -> tuple[str, str]:
    """The module and attribute of ``"package.module:factory"`` (one-line error for any other form)."""
    module, colon, name = entry.partition(":")
    if not colon or not module or not name or not all(part.isidentifier() for part in (*module.split("."), name)):
        raise SwarmfwError(f'{where} entry = {entry!r}: expected "package.module:factory"')
    return module, name


def load_factory(entry: str, path: str | None) -> Factory:
    """The factory ``entry`` names; ``path`` (a directory, the scenario's) is searched before the Python path."""
    where = f"firmware {entry!r}:"
    module_name, name = check_entry(entry, "[firmware]")
    if path is not None and path not in sys.path:
        sys.path.insert(0, path)
    try:
        module = importlib.import_module(module_name)
    except ModuleNotFoundError as err:
        searched = f"{path} and the Python path" if path is not None else "the Python path"
        missing = err.name or module_name
        raise SwarmfwError(f"{where} no module {missing!r} (searched {searched})") from None
    except Exception as err:  # the user's module failed while importing: say how, in one line
        raise SwarmfwError(f"{where} importing {module_name!r} raised {_one_line(err)}") from None
    factory = getattr(module, name, None)
    if factory is None:
        raise SwarmfwError(f"{where} module {module_name!r} has no {name!r}")
    if not callable(factory):
        raise SwarmfwError(f"{where} {name!r} is a {type(factory).__name__}, not a callable factory")
    checked: Factory = factory
    return checked


def module_state_names(entry: str, path: str | None) -> dict[int, str]:
    """The names the module of ``entry`` gives its states (its :data:`STATE_NAMES_ATTR`), checked; empty when it
    names none. A bad mapping is a one-line :class:`SwarmfwError`."""
    load_factory(entry, path)  # imports the module (a bad entry: its one line) and leaves it in sys.modules
    module_name, _ = check_entry(entry, "[firmware]")
    names = getattr(sys.modules[module_name], STATE_NAMES_ATTR, None)
    if names is None:
        return {}
    where = f"firmware {entry!r}: {module_name}.{STATE_NAMES_ATTR}"
    if not isinstance(names, Mapping):
        raise SwarmfwError(f"{where} is a {type(names).__name__}, not a mapping of state to name")
    checked: dict[int, str] = {}
    for state, name in names.items():
        if type(state) is not int or not 0 <= state <= STATE_MAX:
            raise SwarmfwError(f"{where}: state {state!r} is not an int in 0..{STATE_MAX} (the telemetry's states)")
        if not isinstance(name, str) or not name.isprintable() or not 0 < len(name) <= STATE_NAME_MAX:
            raise SwarmfwError(f"{where}: the name of state {state} must be 1..{STATE_NAME_MAX} printable characters")
        checked[state] = name
    return dict(sorted(checked.items()))


def plugin_firmware(
    factory: Factory,
    entry: str,
    robot_id: int,
    station: bool,
    params: Mapping[str, object],
    max_speed_cm_s: float,
) -> CheckedFirmware:
    """``factory(robot_id, station, params)``, checked, in a :class:`CheckedFirmware`."""
    try:
        controller = factory(robot_id, station, params)
    except Exception as err:
        raise SwarmfwError(f"firmware {entry!r}: the factory raised for robot {robot_id}: {_one_line(err)}") from None
    if not callable(getattr(controller, "tick", None)):
        raise SwarmfwError(
            f"firmware {entry!r}: the factory returned a {type(controller).__name__} for robot {robot_id}, "
            "which has no tick(inputs) method"
        )
    return CheckedFirmware(controller, robot_id, max_speed_cm_s)


class CheckedFirmware:
    """A plug-in's controller behind the world's check: bad outputs are counted and replaced by idle ones."""

    def __init__(self, inner: Controller, robot_id: int, max_speed_cm_s: float) -> None:
        self.inner = inner
        self.robot_id = robot_id
        self.max_speed_cm_s = max_speed_cm_s
        self.rejected: dict[str, int] = {}  # ticks whose outputs were dropped, by reason
        self._said = False

    @property
    def stats(self) -> object:
        """The inner controller's stats (its codec's rejected frames, if it keeps any)."""
        return getattr(self.inner, "stats", None)

    def tick(self, inputs: TickInputs) -> TickOutputs:
        try:
            outputs = self.inner.tick(inputs)
        except Exception as err:
            return self._reject(RAISED, inputs.tick, f"raised {_one_line(err)}")
        if type(outputs) is not TickOutputs:
            return self._reject(BAD_TYPE, inputs.tick, f"returned a {type(outputs).__name__}, not TickOutputs")
        reason = check_outputs(outputs, self.max_speed_cm_s)
        if reason is not None:
            return self._reject(reason, inputs.tick, f"gave outputs the world refuses ({reason})")
        return outputs

    def _reject(self, reason: str, tick: int, what: str) -> TickOutputs:
        self.rejected[reason] = self.rejected.get(reason, 0) + 1
        if not self._said:  # once per robot: a firmware that fails every tick would flood stderr
            self._said = True
            print(
                f"swarmfw: robot {self.robot_id}'s firmware {what} at tick {tick}: the robot idles that tick "
                "(counted in firmware_rejected; said once)",
                file=sys.stderr,
            )
        return IDLE_OUTPUTS


def firmware_rejected(controller: object) -> dict[str, int]:
    """The ticks whose outputs a :class:`CheckedFirmware` dropped, by reason; empty for any other controller."""
    return dict(controller.rejected) if isinstance(controller, CheckedFirmware) else {}


def _one_line(err: BaseException) -> str:
    text = " ".join(str(err).split())
    return f"{type(err).__name__}: {text}" if text else type(err).__name__


def scenario_dir(path: Path) -> str:
    """The directory a scenario file's plug-in is searched in first (absolute, so it works from anywhere)."""
    return str(path.resolve().parent)


def plugin_params(table: Mapping[str, Any]) -> dict[str, Any]:
    """The params of a plug-in: the ``[firmware]`` table without :data:`ENTRY_KEYS`; ``seed`` is reserved."""
    params = {key: value for key, value in table.items() if key not in ENTRY_KEYS}
    if SEED_KEY in params:
        raise SwarmfwError(f"[firmware] {SEED_KEY}: reserved (the factory gets params['seed'] = run seed * 65536 + id)")
    return params
