"""Faults on agent processes, from the world: kill, restart, pause and resume as requests to the launcher.

:class:`ZenohControl` is the fault injector's hands (:class:`deploy.experiment.injector.RobotControl`) in a run over
Zenoh: it asks the launcher for the signals and keeps the world's shell (:class:`deploy.bus.world_shell.WorldShell`)
in step with what they do to the agents.
"""

from __future__ import annotations

from deploy.bus.world_shell import WorldShell
from protocol.contract import fault_request_line


class ZenohControl:
    """Faults on agent processes: the launcher sends the real signals; the world keeps its barrier in step.

    Each action is one request line on the world's stdout (:func:`protocol.contract.fault_request_line`), which the
    launcher reads and carries out: SIGKILL, a fresh process, SIGSTOP, SIGCONT. The world does not wait for a kill (the
    body is already stopped and out of the barrier) nor for a pause or resume; in lockstep it waits at a restart's
    boundary until the fresh process is alive (:meth:`deploy.bus.lockstep.LockstepShell.await_restart`). A kill or a
    restart ends whatever silence the robot was in (:meth:`deploy.bus.world_shell.WorldShell.settle`). A world started
    by hand (no launcher reading its stdout) still applies every effect on the world's side.
    """

    def __init__(self, shell: WorldShell) -> None:
        self._shell = shell

    def _request(self, action: str, robot_id: int) -> None:
        print(fault_request_line(action, robot_id), flush=True)

    def kill(self, robot_id: int) -> None:
        shell = self._shell
        with shell.lock:
            shell.settle(robot_id)
            shell.paused.discard(robot_id)
            if robot_id in shell.live:
                shell.expected_exit.add(robot_id)
        self._request("kill", robot_id)

    def restart(self, robot_id: int) -> None:
        shell = self._shell
        before = shell.incarnation(robot_id)
        with shell.lock:
            shell.settle(robot_id)
            shell.paused.discard(robot_id)
            if robot_id in shell.live:
                shell.expected_exit.add(robot_id)
        self._request("restart", robot_id)
        shell.await_restart(robot_id, before)

    def pause(self, robot_id: int) -> None:
        with self._shell.lock:
            self._shell.paused.add(robot_id)
        self._request("pause", robot_id)

    def resume(self, robot_id: int) -> None:
        self._request("resume", robot_id)
        with self._shell.lock:
            self._shell.paused.discard(robot_id)
