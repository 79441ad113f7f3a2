"""sim.sim_robot.SimRobot: the Robot capability in-process, with error model and faults."""
from __future__ import annotations

import time

import numpy as np
import pytest
from scipy import stats

from drivers.errors import DeviceConnectionError, DeviceFault, DeviceTimeout, SetpointOutOfRange
from drivers.protocols import Robot
from sim.pose_error import PoseErrorModel, differential_from_poses
from sim.sim_robot import DEFAULT_HOME, SimRobot
from sim import ur_kinematics as kin


def _target(dx=0.0, dy=0.0, dz=0.0) -> np.ndarray:
    t = DEFAULT_HOME.copy()
    t[:3, 3] += [dx, dy, dz]
    return t


def test_default_home_is_the_kinematic_home():
    fk = kin.forward(kin.HOME_Q)
    np.testing.assert_allclose(DEFAULT_HOME[:3, 3], fk[:3, 3] * 1000.0, atol=0.05)
    np.testing.assert_allclose(DEFAULT_HOME[:3, :3], fk[:3, :3], atol=1e-4)


def test_is_a_robot_and_constructs_without_io():
    r = SimRobot()
    assert isinstance(r, Robot)
    assert r.state().connected is False
    with pytest.raises(DeviceConnectionError):
        r.pose()
    with pytest.raises(DeviceConnectionError):
        r.move_to(_target(dx=10), 100.0, 1000.0)
    r.connect()
    r.connect()
    assert r.state().ready


def test_zero_error_reaches_the_commanded_pose_exactly():
    with SimRobot() as r:
        for t in (_target(dx=50), _target(dy=-40, dz=20), DEFAULT_HOME):
            np.testing.assert_array_equal(r.move_to(t, 200.0, 1000.0), t)
            np.testing.assert_array_equal(r.pose(), t)
        assert r.moves == 3


def test_positioning_error_statistics_and_ground_truth():
    model = PoseErrorModel(translation_var=(0.03, 0.03, 0.03), rotation_var=(3e-4, 3e-4, 3e-4))
    r = SimRobot(error=model, seed=11)
    r.connect()
    n = 3000
    d = np.empty((n, 6))
    for i in range(n):
        t = _target(dx=20.0 * (i % 2))
        reported = r.move_to(t, 500.0, 5000.0)
        np.testing.assert_array_equal(reported, t)           # encoders see the commanded pose
        d[i] = differential_from_poses(t, r.true_pose())
        np.testing.assert_allclose(d[i], r.last_differential, atol=1e-9)
    var = np.r_[model.translation_var, model.rotation_var]
    chi = (n - 1) * d.var(axis=0, ddof=1) / var
    lo, hi = stats.chi2.ppf([0.0005, 0.9995], n - 1)
    assert np.all((chi > lo) & (chi < hi)), chi
    assert np.all(np.abs(d.mean(axis=0)) < 4 * np.sqrt(var / n))


def test_error_in_the_camera_frame_with_hand_eye():
    tcp_T_cam = np.eye(4)
    tcp_T_cam[:3, 3] = [0.0, 60.0, 90.0]
    r = SimRobot(error=PoseErrorModel.from_sd(0.3, 0.002), seed=2, tcp_T_frame=tcp_T_cam)
    r.connect()
    t = _target(dz=10)
    r.move_to(t, 100.0, 1000.0)
    np.testing.assert_allclose(differential_from_poses(t, r.true_pose(), tcp_T_cam), r.last_differential,
                               atol=1e-9)


def test_seeded_runs_are_reproducible():
    def run(seed):
        r = SimRobot(error=PoseErrorModel.from_sd(0.2, 0.001), seed=seed)
        r.connect()
        out = []
        for i in range(5):
            r.move_to(_target(dx=i), 100.0, 1000.0)
            out.append(r.true_pose())
        return out
    np.testing.assert_array_equal(run(4), run(4))
    assert not np.allclose(run(4)[0], run(5)[0])


def test_workspace_and_set_point_limits_name_value_and_limit():
    r = SimRobot(reach_mm=850.0, min_reach_mm=150.0)
    r.connect()
    far = _target()
    far[:3, 3] = [900.0, 0.0, 162.5]
    with pytest.raises(SetpointOutOfRange, match=r"900.0 mm from the shoulder exceeds the reach 850 mm"):
        r.move_to(far, 100.0, 1000.0)
    near = _target()
    near[:3, 3] = [50.0, 0.0, 162.5]
    with pytest.raises(SetpointOutOfRange, match=r"inside the minimum reach 150 mm"):
        r.move_to(near, 100.0, 1000.0)
    with pytest.raises(SetpointOutOfRange, match=r"speed 4000.0 mm/s outside \(0, 3000\]"):
        r.move_to(_target(), 4000.0, 1000.0)
    with pytest.raises(SetpointOutOfRange, match=r"acceleration 0.0 mm/s\^2"):
        r.move_to(_target(), 100.0, 0.0)
    skew = _target()
    skew[:3, :3] *= 1.01
    with pytest.raises(SetpointOutOfRange, match="not a rigid transform"):
        r.move_to(skew, 100.0, 1000.0)
    np.testing.assert_array_equal(r.pose(), DEFAULT_HOME)      # nothing moved, nothing clipped


def test_drop_mid_move_then_reconnect():
    r = SimRobot()
    r.connect()
    r.inject_fault("drop", at_fraction=0.5)
    with pytest.raises(DeviceConnectionError):
        r.move_to(_target(dx=100), 100.0, 1000.0)
    assert r.state().connected is False
    r.refuse_connect = True
    with pytest.raises(DeviceConnectionError):
        r.connect()
    r.refuse_connect = False
    r.connect()
    np.testing.assert_allclose(r.pose(), _target(dx=50), atol=1e-9)     # stopped half-way
    np.testing.assert_array_equal(r.move_to(_target(dx=100), 100.0, 1000.0), _target(dx=100))


def test_protective_stop_and_recover_with_unlock_delay():
    r = SimRobot(unlock_delay=0.05)
    r.connect()
    r.inject_fault("protective_stop", at_fraction=0.25)
    with pytest.raises(DeviceFault) as exc:
        r.move_to(_target(dx=80), 100.0, 1000.0)
    assert exc.value.code == "PROTECTIVE_STOP"
    st = r.state()
    assert st.connected and st.protective_stop and not st.ready and not st.program_running
    np.testing.assert_allclose(r.pose(), _target(dx=20), atol=1e-9)
    with pytest.raises(DeviceFault, match="protective stop active"):
        r.move_to(_target(), 100.0, 1000.0)
    with pytest.raises(DeviceFault) as exc:
        r.recover()
    assert exc.value.code == "UNLOCK_REFUSED"
    time.sleep(0.06)
    r.recover()
    assert r.state().ready
    np.testing.assert_array_equal(r.move_to(_target(), 100.0, 1000.0), _target())


def test_emergency_stop_needs_the_operator():
    r = SimRobot()
    r.connect()
    r.inject_fault("emergency_stop")
    with pytest.raises(DeviceFault) as exc:
        r.move_to(_target(dx=10), 100.0, 1000.0)
    assert exc.value.code == "EMERGENCY_STOP"
    assert r.state().emergency_stop
    with pytest.raises(DeviceFault):
        r.recover()
    r.release_emergency_stop()
    r.recover()
    assert r.state().ready


def test_timed_motion_takes_the_profile_time_and_times_out():
    r = SimRobot(time_scale=1.0)
    r.connect()
    # 20 mm at 100 mm/s, 1000 mm/s^2: 20/100 + 100/1000 = 0.3 s
    t0 = time.monotonic()
    r.move_to(_target(dx=20), 100.0, 1000.0)
    assert 0.28 < time.monotonic() - t0 < 3.0               # the profile's time; the upper bound only for load
    t0 = time.monotonic()
    with pytest.raises(DeviceTimeout):
        r.move_to(_target(dx=40), 100.0, 1000.0, timeout=0.1)
    assert 0.09 < time.monotonic() - t0 < 2.0
    x = r.pose()[0, 3] - DEFAULT_HOME[0, 3]
    assert 20.0 < x < 40.0                  # stopped part-way, not at the target


def test_instant_motion_does_not_sleep_and_stall_times_out_logically():
    r = SimRobot()
    r.connect()
    t0 = time.monotonic()
    for _ in range(100):
        r.move_to(_target(dx=300), 10.0, 10.0)          # 30 s of motion if it were timed
    r.inject_fault("stall")
    with pytest.raises(DeviceTimeout):
        r.move_to(_target(), 100.0, 1000.0, timeout=30.0)
    assert time.monotonic() - t0 < 10.0                     # 3000 s if the moves were timed, 30 s if the stall slept


def test_bad_constructor_and_fault_arguments():
    with pytest.raises(ValueError, match="time_scale"):
        SimRobot(time_scale=-1)
    with pytest.raises(ValueError, match="min_reach_mm"):
        SimRobot(reach_mm=100, min_reach_mm=200)
    with pytest.raises(ValueError, match="unknown fault"):
        SimRobot().inject_fault("meteor")


def test_actual_reporting_returns_the_displaced_pose():
    r = SimRobot(error=PoseErrorModel.from_sd(0.3, 0.002), seed=3, report="actual")
    r.connect()
    t = _target(dz=5)
    reached = r.move_to(t, 100.0, 1000.0)
    np.testing.assert_array_equal(reached, r.true_pose())
    assert not np.allclose(reached, t)
    with pytest.raises(ValueError, match="report"):
        SimRobot(report="encoders")
