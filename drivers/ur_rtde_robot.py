"""Universal Robots arm over ur_rtde (pinned: ur-rtde 1.6.5): the ``ur_rtde`` robot backend.

``URRtdeRobot`` implements ``drivers.protocols.Robot`` with the three ur_rtde
clients: ``RTDEControlInterface`` (moves, stops, the uploaded control script),
``RTDEReceiveInterface`` (pose, joint angles, modes, safety bits at the
controller rate) and ``DashboardClient`` (power, brakes, protective-stop unlock).
The session logic is ``drivers.ur_rtde_session.URRtdeSession``; by default it
runs in a child process (``drivers.ur_rtde_host``).

Boundary units: viper's millimetres, radians and 4x4 ``base_T_tcp``; inside:
UR's metres and rotation vectors (``pose_vector_from_matrix`` and back).

Robustness (docs/ur_robot.md has the full list):

- **Connect watchdog.** ur_rtde's constructors hold the GIL and can block
  forever against a server that accepts and never answers. Before any
  constructor runs, ``probe_controller`` speaks to each port with plain sockets
  and a deadline (dashboard welcome + ``PolyscopeVersion``, RTDE 'V' and 'v'
  answered, script port accepting): a silent or absent controller gives
  ``DeviceTimeout`` / ``DeviceConnectionError``. A controller that answers the
  probe and then goes silent hangs the constructor - inside the child process,
  which the parent kills at its deadline (``DeviceTimeout``). With
  ``isolation="inline"`` that last case is not covered.
- **Moves with our own timeout.** ur_rtde's blocking moveL waits up to 300 s on
  a lost connection and returns False. ``move_to`` issues an *asynchronous*
  moveL and polls: the async-operation register, both interfaces'
  ``isConnected()``, the freshness of the receive stream's timestamp, and the
  protective/emergency stop bits, until done or its own deadline.
- Protective stop is read from ``safety_status_bits`` (bit 2), reported in
  ``state()`` and raised as ``DeviceFault`` by ``move_to``; ``recover()``
  unlocks through the dashboard (refused by the controller for 5 s after the
  stop) and re-uploads the control script.
- Every ur_rtde call's return value is checked; ur_rtde exceptions never leave
  the driver (they become the ``drivers.errors`` hierarchy).
"""
from __future__ import annotations

from typing import Any

import numpy as np

from drivers.errors import DeviceError
from drivers.protocols import RobotState
from drivers.ur_rtde_host import _Host
from drivers.ur_rtde_session import (URRtdeSession, check_move, check_transform,  # noqa: F401
                                     matrix_from_pose_vector, pose_vector_from_matrix,
                                     probe_controller)


class URRtdeRobot:
    """A UR arm through ur_rtde, implementing ``drivers.protocols.Robot``.

    Construction does no I/O; ``connect()`` is explicit and idempotent, and
    reconnects after a lost connection. With ``isolation="process"`` (default)
    the ur_rtde clients live in a child process and every call is bounded by a
    deadline (a hung or crashed ur_rtde becomes DeviceTimeout /
    DeviceConnectionError); ``isolation="inline"`` runs them in this process
    (faster calls, but an unresponsive controller can block it). Parameters as
    ``URRtdeSession``.
    """

    MARGIN_S = 3.0      # beyond an operation's own timeout before the host is declared hung

    def __init__(self, host: str, *, name: str = "robot", connect_timeout: float = 5.0,
                 move_timeout: float = 60.0, reach_mm: float | None = None,
                 auto_power_on: bool = False, stale_after: float = 0.5,
                 stop_deceleration_mm_s2: float = 2000.0, frequency_hz: float | None = None,
                 isolation: str = "process"):
        if isolation not in ("process", "inline"):
            raise ValueError(f"isolation must be 'process' or 'inline', got {isolation!r}")
        kwargs: dict[str, Any] = dict(name=name, connect_timeout=connect_timeout, move_timeout=move_timeout,
                      reach_mm=reach_mm, auto_power_on=auto_power_on, stale_after=stale_after,
                      stop_deceleration_mm_s2=stop_deceleration_mm_s2, frequency_hz=frequency_hz)
        session = URRtdeSession(host, **kwargs)          # validates the arguments, no I/O
        self._inline = session if isolation == "inline" else None
        kwargs["host"] = host
        self._host = _Host(name, kwargs) if isolation == "process" else None
        self.name = name
        self.host = host
        self.isolation = isolation
        self.connect_timeout = float(connect_timeout)
        self.move_timeout = float(move_timeout)
        self.reach_mm = reach_mm
        self.stale_after = float(stale_after)
        self.controller_info: dict = {}

    def _proc(self) -> _Host:
        """The host process of isolation "process" (__init__ makes exactly one of it and _inline)."""
        assert self._host is not None
        return self._host

    def _call(self, op: str, *args, timeout: float, **kwargs):
        if self._inline is not None:
            return getattr(self._inline, op)(*args, **kwargs)
        return self._proc().call(op, *args, timeout=timeout, **kwargs)

    @property
    def is_connected(self) -> bool:
        if self._inline is not None:
            return self._inline.is_connected
        if not self._proc().alive:
            return False
        try:
            return bool(self._proc().call("is_connected", timeout=self.MARGIN_S))
        except DeviceError:
            return False

    def connect(self) -> None:
        if self._inline is not None:
            self._inline.connect()
            self.controller_info = self._inline.controller_info
            return
        budget = 3 * self.connect_timeout + self.MARGIN_S   # probe + dashboard + constructors
        for attempt in (1, 2):
            if not self._proc().alive:
                self._proc().start(timeout=self.MARGIN_S + 5.0)
            try:
                self._proc().call("connect", timeout=budget)
                self.controller_info = self._proc().call("controller_info", timeout=self.MARGIN_S)
                return
            except DeviceError as exc:
                self._proc().stop(timeout=self.MARGIN_S)    # a failed connect leaves nothing behind
                # ur_rtde may crash tearing down a session it was reconnecting by itself:
                # one fresh host process is worth a try
                if attempt == 2 or exc.code != "HOST_DIED":
                    raise

    def close(self) -> None:
        if self._inline is not None:
            self._inline.close()
        else:
            self._proc().stop(timeout=self.MARGIN_S)

    def state(self) -> RobotState:
        if self._inline is None and not self._proc().alive:
            return RobotState(connected=False, mode="DISCONNECTED", protective_stop=False,
                              emergency_stop=False, program_running=False)
        return self._call("state", timeout=self.MARGIN_S)

    def pose(self) -> np.ndarray:
        return self._call("pose", timeout=2 * self.stale_after + self.MARGIN_S)

    def joints(self) -> np.ndarray:
        return self._call("joints", timeout=self.MARGIN_S)

    def check_setpoint(self, base_T_tcp, speed: float, acceleration: float) -> np.ndarray:
        return check_move(base_T_tcp, speed, acceleration, self.reach_mm, self.name)

    def move_to(self, base_T_tcp: np.ndarray, speed: float, acceleration: float,
                timeout: float | None = None) -> np.ndarray:
        """Linear move (mm/s, mm/s^2); blocks until done or ``timeout`` s; returns the reached pose."""
        t = self.check_setpoint(base_T_tcp, speed, acceleration)
        timeout = self.move_timeout if timeout is None else float(timeout)
        if timeout <= 0:
            raise ValueError(f"timeout must be > 0, got {timeout}")
        if not self.is_connected:
            self.connect()
        return self._call("move_to", t, speed, acceleration, timeout,
                          timeout=timeout + 2 * self.stale_after + self.MARGIN_S)

    def stop(self) -> None:
        self._call("stop", timeout=self.MARGIN_S)

    def recover(self) -> None:
        self._call("recover", timeout=2 * self.connect_timeout + self.MARGIN_S)

    def __enter__(self) -> "URRtdeRobot":
        self.connect()
        return self

    def __exit__(self, *exc) -> None:
        self.close()
