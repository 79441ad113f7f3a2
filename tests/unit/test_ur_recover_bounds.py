"""URRtdeSession.recover's waits each have their own bound (unit test: ur_rtde's three interfaces
are fakes here; the wire-level recover is tests/system/test_ur_rtde_robot.py).

A loaded controller clears a protective stop late in the unlock's bound. The wait for three fresh
receive packets after it must not inherit what is left of that bound: it once did, and raised
"no fresh data" on a healthy link (test_ur_contact_stop, under load)."""
from __future__ import annotations

import time

import pytest

from drivers.errors import DeviceTimeout
from drivers.ur_rtde_session import RUNTIME_PLAYING, SAFETY_PROTECTIVE_STOP_BIT, URRtdeSession

PACKET_S = 0.1           # the fake receive stream's period (10 Hz: three packets take 0.3 s)


class FakeReceive:
    """Timestamps advance every PACKET_S; the stop bit clears ``clear_after`` s after the unlock."""

    def __init__(self, clear_after: float, playing_after: float | None = None):
        self.t0 = time.monotonic()
        self.clear_after, self.playing_after = clear_after, playing_after
        self.unlocked_at: float | None = None

    def _since_unlock(self) -> float:
        return -1.0 if self.unlocked_at is None else time.monotonic() - self.unlocked_at

    def getTimestamp(self):
        return float(int((time.monotonic() - self.t0) / PACKET_S)) * PACKET_S

    def isConnected(self):
        return True

    def getSafetyStatusBits(self):
        stopped = self.unlocked_at is None or self._since_unlock() < self.clear_after
        return (1 << SAFETY_PROTECTIVE_STOP_BIT) if stopped else 0

    def getRuntimeState(self):
        if self.playing_after is None:
            return RUNTIME_PLAYING
        return RUNTIME_PLAYING if self._since_unlock() >= self.playing_after else 0


class FakeDashboard:
    def __init__(self, receive: FakeReceive):
        self.receive = receive

    def closeSafetyPopup(self):
        pass

    def unlockProtectiveStop(self):
        self.receive.unlocked_at = time.monotonic()


class FakeControl:
    def __init__(self):
        self.reuploads = 0

    def isConnected(self):
        return True

    def isProgramRunning(self):
        return True

    def reuploadScript(self):
        self.reuploads += 1
        return True


def _session(receive: FakeReceive, connect_timeout: float) -> tuple[URRtdeSession, FakeControl]:
    s = URRtdeSession("127.0.0.1", connect_timeout=connect_timeout, stale_after=0.5)
    control = FakeControl()
    s._receive, s._dashboard, s._control = receive, FakeDashboard(receive), control
    return s, control


def test_recover_waits_for_fresh_data_after_a_late_clear():
    """The stop clears 0.9 s into a 1 s unlock bound: three packets (0.3 s) do not fit in what
    is left, and recover still succeeds."""
    receive = FakeReceive(clear_after=0.9)
    s, control = _session(receive, connect_timeout=1.0)
    s.recover()
    assert not s._state_bit(SAFETY_PROTECTIVE_STOP_BIT) and control.reuploads == 0


def test_the_script_start_has_its_own_bound_after_the_reupload():
    """The stop clears late (0.9 s of 1 s), the script is stopped, re-uploaded, and plays 1.5 s
    after the unlock: within its own 1 s bound from the re-upload, past the unlock's."""
    receive = FakeReceive(clear_after=0.9, playing_after=1.5)
    s, control = _session(receive, connect_timeout=1.0)
    s.recover()
    assert control.reuploads == 1


def test_a_stop_that_never_clears_is_still_a_timeout():
    receive = FakeReceive(clear_after=1e9)
    s, _ = _session(receive, connect_timeout=0.2)
    t0 = time.monotonic()
    with pytest.raises(DeviceTimeout, match="protective stop still set after unlock"):
        s.recover()
    assert time.monotonic() - t0 < 2.0
