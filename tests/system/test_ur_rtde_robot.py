"""The real URRtdeRobot (ur_rtde 1.6.5) against the UR controller emulator subprocess.

Every test ends with the robot closed: the autouse fixture fails a test that
leaves sockets or threads behind. No test may hang: silent servers are caught by
the driver's probe, moves by its own timeout.
"""
from __future__ import annotations

import json
import time

import numpy as np
import pytest
from scipy import stats

from drivers.errors import DeviceConnectionError, DeviceFault, DeviceTimeout, SetpointOutOfRange
from drivers.protocols import Robot
from drivers.ur_rtde_robot import URRtdeRobot
from sim import ur_kinematics as kin
from sim.pose_error import differential_from_poses
from ur_fixtures import free_loopback_address, ur_emulator  # noqa: F401  (fixture)


def _offset(t: np.ndarray, dx=0.0, dy=0.0, dz=0.0, rz=0.0) -> np.ndarray:
    out = t.copy()
    out[:3, 3] += [dx, dy, dz]
    c, s = np.cos(rz), np.sin(rz)
    out[:3, :3] = out[:3, :3] @ np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
    return out


@pytest.fixture
def robot_factory():
    made: list[URRtdeRobot] = []

    def make(host: str, **kw) -> URRtdeRobot:
        kw.setdefault("connect_timeout", 3.0)
        kw.setdefault("move_timeout", 10.0)
        r = URRtdeRobot(host, **kw)
        made.append(r)
        return r

    yield make
    for r in made:
        r.close()


def test_connect_move_and_read_back_exact(ur_emulator, robot_factory):
    emu = ur_emulator("--time-scale", "0.2")
    robot = robot_factory(emu.host)
    assert isinstance(robot, Robot)
    robot.connect()
    robot.connect()                       # idempotent
    st = robot.state()
    assert st.ready and st.mode == "RUNNING" and st.program_running
    home = robot.pose()
    targets = [_offset(home, dx=40.0), _offset(home, dx=40.0, dy=-25.0, dz=30.0, rz=0.3), home]
    for target in targets:
        reached = robot.move_to(target, speed=250.0, acceleration=1200.0)
        np.testing.assert_allclose(reached, target, atol=1e-9)
        np.testing.assert_allclose(robot.pose(), target, atol=1e-9)
        # independent check: forward kinematics of the reported joints gives the same pose
        fk = kin.forward(robot.joints())
        np.testing.assert_allclose(fk[:3, 3] * 1000.0, target[:3, 3], atol=1e-5)
        np.testing.assert_allclose(fk[:3, :3], target[:3, :3], atol=1e-8)
    robot.close()
    assert robot.state().connected is False


def test_positioning_error_statistics_match_the_variances(ur_emulator, robot_factory):
    t_sd, r_sd = 0.5, 0.002
    emu = ur_emulator("--time-scale", "0", "--translation-sd", str(t_sd), "--rotation-sd", str(r_sd),
                      "--seed", "7", "--report", "actual")
    robot = robot_factory(emu.host)
    robot.connect()
    home = robot.pose()
    a, b = _offset(home, dx=30.0), _offset(home, dy=30.0, rz=0.2)
    n = 60
    diffs = []
    for i in range(n):
        target = a if i % 2 == 0 else b
        reached = robot.move_to(target, speed=500.0, acceleration=2000.0)
        diffs.append(differential_from_poses(target, reached))
    d = np.array(diffs)
    sd = np.array([t_sd] * 3 + [r_sd] * 3)
    # each axis: (n - 1) s^2 / sigma^2 ~ chi2(n - 1); mean ~ N(0, sigma^2 / n)
    chi = (n - 1) * d.var(axis=0, ddof=1) / sd ** 2
    lo, hi = stats.chi2.ppf([0.0005, 0.9995], n - 1)
    assert np.all((chi > lo) & (chi < hi)), chi
    assert np.all(np.abs(d.mean(axis=0)) < 4 * sd / np.sqrt(n))
    # and the error is real: the reached poses are not the commanded ones
    assert np.all(d.std(axis=0) > 0.5 * sd)


def test_controller_reports_the_commanded_pose_and_the_truth_on_the_control_port(ur_emulator, robot_factory):
    """Default --report commanded: a real controller cannot see its positioning error."""
    import json

    emu = ur_emulator("--time-scale", "0", "--translation-sd", "0.5", "--rotation-sd", "0.002", "--seed", "3")
    robot = robot_factory(emu.host)
    robot.connect()
    target = _offset(robot.pose(), dx=25.0)
    reached = robot.move_to(target, speed=500.0, acceleration=2000.0)
    np.testing.assert_allclose(reached, target, atol=1e-6)
    true = np.array(json.loads(emu.control("status"))["true_pose"])
    d = differential_from_poses(target, _mm_from_ur(true))
    assert np.abs(d[:3]).max() > 1e-3          # the truth carries the error


def _mm_from_ur(p):
    from sim.ur_kinematics import matrix_from_pose_vector
    T = matrix_from_pose_vector(p)
    T[:3, 3] *= 1000.0
    return T


def test_protective_stop_is_a_typed_fault_and_recover_unlocks(ur_emulator, robot_factory):
    emu = ur_emulator("--time-scale", "0.5", "--unlock-delay", "0.6")
    robot = robot_factory(emu.host)
    robot.connect()
    home = robot.pose()
    emu.control("fault protective_stop")
    with pytest.raises(DeviceFault) as exc:
        robot.move_to(_offset(home, dx=60.0), speed=200.0, acceleration=1000.0, timeout=5.0)
    assert exc.value.code == "PROTECTIVE_STOP"
    st = robot.state()
    assert st.protective_stop and not st.ready and st.connected
    # a move while stopped is refused before anything is sent
    with pytest.raises(DeviceFault):
        robot.move_to(home, speed=200.0, acceleration=1000.0)
    # the controller refuses the unlock during the first --unlock-delay seconds
    with pytest.raises(DeviceFault) as exc:
        robot.recover()
    assert exc.value.code == "UNLOCK_REFUSED"
    time.sleep(0.7)
    robot.recover()
    st = robot.state()
    assert st.ready and st.program_running
    reached = robot.move_to(home, speed=200.0, acceleration=1000.0)
    np.testing.assert_allclose(reached, home, atol=1e-9)


def test_connection_drop_mid_move_raises_within_timeout_and_reconnects(ur_emulator, robot_factory):
    emu = ur_emulator("--time-scale", "1")
    robot = robot_factory(emu.host)
    robot.connect()
    home = robot.pose()
    emu.control("fault drop")
    t0 = time.monotonic()
    with pytest.raises(DeviceConnectionError):
        robot.move_to(_offset(home, dx=100.0), speed=100.0, acceleration=500.0, timeout=8.0)
    assert time.monotonic() - t0 < 3.0
    assert robot.state().connected is False
    # while the controller is unreachable, a move fails fast with a connection error
    with pytest.raises(DeviceConnectionError):
        robot.move_to(home, speed=100.0, acceleration=500.0)
    emu.control("restore")
    # reconnect on demand: move_to reconnects
    reached = robot.move_to(home, speed=250.0, acceleration=1200.0)
    np.testing.assert_allclose(reached, home, atol=1e-9)


def test_silent_server_gives_device_timeout_not_a_hang(ur_emulator, robot_factory):
    emu = ur_emulator("--fault", "silent")
    robot = robot_factory(emu.host, connect_timeout=1.0)
    t0 = time.monotonic()
    with pytest.raises(DeviceTimeout):
        robot.connect()
    assert time.monotonic() - t0 < 3.0
    assert robot.state().connected is False


def test_nothing_listening_is_a_connection_error():
    robot = URRtdeRobot(free_loopback_address(), connect_timeout=1.0)
    t0 = time.monotonic()
    with pytest.raises(DeviceConnectionError):
        robot.connect()
    assert time.monotonic() - t0 < 2.5
    with pytest.raises(DeviceConnectionError):
        robot.pose()


def test_move_timeout_stops_the_arm(ur_emulator, robot_factory):
    emu = ur_emulator("--time-scale", "1")
    robot = robot_factory(emu.host)
    robot.connect()
    home = robot.pose()
    t0 = time.monotonic()
    with pytest.raises(DeviceTimeout):
        robot.move_to(_offset(home, dz=150.0), speed=50.0, acceleration=500.0, timeout=0.4)
    assert time.monotonic() - t0 < 2.5
    status = json.loads(emu.control("status"))
    assert status["moving"] is False
    stopped_at = robot.pose()
    assert 0.0 < stopped_at[2, 3] - home[2, 3] < 150.0


def test_set_points_outside_the_range_are_refused_without_io():
    robot = URRtdeRobot("127.0.0.254", reach_mm=850.0)     # never connected
    far = np.eye(4)
    far[:3, 3] = [800.0, 400.0, 100.0]
    with pytest.raises(SetpointOutOfRange, match=r"exceeds the reach 850 mm"):
        robot.move_to(far, speed=100.0, acceleration=500.0)
    ok = np.eye(4)
    ok[:3, 3] = [400.0, 0.0, 300.0]
    with pytest.raises(SetpointOutOfRange, match=r"speed 5000.0 mm/s outside"):
        robot.move_to(ok, speed=5000.0, acceleration=500.0)
    with pytest.raises(SetpointOutOfRange, match=r"acceleration -1"):
        robot.move_to(ok, speed=100.0, acceleration=-1.0)
    bad = ok.copy()
    bad[0, 0] = 2.0
    with pytest.raises(SetpointOutOfRange, match=r"not a rigid transform"):
        robot.move_to(bad, speed=100.0, acceleration=500.0)


def test_unreachable_pose_stops_the_script_and_recover_restarts_it(ur_emulator, robot_factory):
    emu = ur_emulator("--time-scale", "0")
    robot = robot_factory(emu.host)            # no reach_mm: the controller decides
    robot.connect()
    home = robot.pose()
    far = home.copy()
    far[:3, 3] = [1500.0, 0.0, 200.0]
    with pytest.raises(DeviceFault) as exc:
        robot.move_to(far, speed=250.0, acceleration=1200.0)
    assert exc.value.code == "SCRIPT_STOPPED"
    assert not robot.state().program_running
    robot.recover()
    np.testing.assert_allclose(robot.move_to(_offset(home, dz=10.0), 250.0, 1200.0),
                               _offset(home, dz=10.0), atol=1e-9)


def test_powered_off_arm_needs_power_on(ur_emulator, robot_factory):
    emu = ur_emulator("--power-off", "--time-scale", "0")
    robot = robot_factory(emu.host)
    with pytest.raises(DeviceFault) as exc:
        robot.connect()
    assert exc.value.code == "NOT_RUNNING"
    robot2 = robot_factory(emu.host, auto_power_on=True)
    robot2.connect()
    assert robot2.state().mode == "RUNNING"


def test_local_control_is_reported(ur_emulator, robot_factory):
    emu = ur_emulator("--local-mode")
    robot = robot_factory(emu.host)
    with pytest.raises(DeviceFault) as exc:
        robot.connect()
    assert exc.value.code == "LOCAL_CONTROL"


def test_peer_that_hangs_the_constructor_is_bounded_by_the_host_process(ur_emulator, robot_factory):
    """The probe passes ('V'/'v' answered), then the controller goes silent at the recipe
    setup: ur_rtde's constructor blocks for good, holding its GIL - in the child process.
    The parent gives up after its deadline, kills the child and raises DeviceTimeout."""
    emu = ur_emulator("--fault", "mute_setup")
    robot = robot_factory(emu.host, connect_timeout=0.5)
    robot.MARGIN_S = 1.0
    t0 = time.monotonic()
    with pytest.raises(DeviceTimeout, match="host process was stopped"):
        robot.connect()
    assert time.monotonic() - t0 < 3 * 0.5 + 1.0 + 2.0
    assert robot.state().connected is False


def test_a_crashed_host_process_is_a_connection_error_and_connect_restarts_it(ur_emulator, robot_factory):
    emu = ur_emulator("--time-scale", "0")
    robot = robot_factory(emu.host)
    robot.connect()
    home = robot.pose()
    robot._host.proc.kill()                  # as if ur_rtde had segfaulted
    with pytest.raises(DeviceConnectionError):
        robot.pose()
    assert robot.state().connected is False
    np.testing.assert_allclose(robot.move_to(_offset(home, dy=5.0), 100.0, 1000.0),
                               _offset(home, dy=5.0), atol=1e-9)


def test_inline_isolation_speaks_the_same_protocol(ur_emulator, robot_factory):
    emu = ur_emulator("--time-scale", "0")
    robot = robot_factory(emu.host, isolation="inline")
    robot.connect()
    home = robot.pose()
    np.testing.assert_allclose(robot.move_to(_offset(home, dz=-20.0), 100.0, 1000.0),
                               _offset(home, dz=-20.0), atol=1e-9)
    assert robot.state().ready


def test_short_drop_that_ur_rtde_might_heal_by_itself_is_still_reported(ur_emulator, robot_factory):
    """The controller is back after 0.3 s: ur_rtde's control interface may reconnect in the
    background (re-uploading its script, which ends the move). The move must not be taken
    as done: the receive interface does not reconnect, so the driver reports the loss."""
    emu = ur_emulator("--time-scale", "1")
    robot = robot_factory(emu.host)
    robot.connect()
    home = robot.pose()
    emu.control("fault drop 0.3")
    with pytest.raises(DeviceConnectionError):
        robot.move_to(_offset(home, dx=100.0), speed=100.0, acceleration=500.0, timeout=8.0)
    time.sleep(0.4)
    reached = robot.move_to(home, speed=250.0, acceleration=1200.0)     # reconnects on demand
    np.testing.assert_allclose(reached, home, atol=1e-9)


def test_raw_ur_rtde_movej_isSteady_and_stopj(ur_emulator):
    """The script stand-in beyond what the driver uses: moveJ, isSteady, async moveJ + stopJ."""
    import rtde_control
    import rtde_receive

    emu = ur_emulator("--time-scale", "1")
    c = rtde_control.RTDEControlInterface(emu.host)
    r = rtde_receive.RTDEReceiveInterface(emu.host, -1.0, ["timestamp", "actual_q", "actual_TCP_pose"])
    try:
        q0 = np.array(r.getActualQ())
        q1 = q0 + [0.1, -0.05, 0.05, 0.0, 0.1, -0.2]
        assert c.moveJ(q1.tolist(), 1.0, 2.0) is True
        time.sleep(0.02)
        np.testing.assert_allclose(r.getActualQ(), q1, atol=1e-9)
        fk = kin.forward(q1)
        np.testing.assert_allclose(r.getActualTCPPose()[:3], fk[:3, 3], atol=1e-9)
        assert c.isSteady() is True
        # a long asynchronous joint move, stopped part-way
        assert c.moveJ(q0.tolist(), 0.05, 0.5, True) is True
        time.sleep(0.3)
        assert c.getAsyncOperationProgress() >= 0          # running
        c.stopJ(2.0, False)
        time.sleep(0.02)
        q_stop = np.array(r.getActualQ())
        assert c.getAsyncOperationProgress() < 0           # finished
        assert 0.0 < abs(q_stop[5] - q1[5]) < 0.2
        time.sleep(0.1)
        np.testing.assert_allclose(r.getActualQ(), q_stop, atol=1e-12)  # it stays there
    finally:
        c.disconnect()
        r.disconnect()
