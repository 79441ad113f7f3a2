"""sim.ur_controller: the emulated UR controller's script stand-in, without sockets.

Inverse kinematics runs outside the controller lock (the RTDE streams take that lock
for every package) and does a bounded amount of work; joint moves end exactly at the
commanded joints, and joint targets outside +-2 pi are refused as a controller does.
"""
from __future__ import annotations

import threading

import numpy as np
import pytest

from sim import ur_controller as urc
from sim import ur_kinematics as kin
from sim.pose_error import PoseErrorModel

TWO_PI = 2 * np.pi


def make(error=None, seed=0) -> urc.Controller:
    ctl = urc.Controller(error or PoseErrorModel.from_sd(0.0, 0.0), np.random.default_rng(seed),
                         time_scale=0.0, unlock_delay=0.0, powered=True, remote=True)
    ctl.load_script("def rtde_control():\nend")
    assert ctl.runtime_state == urc.RUNTIME_PLAYING
    return ctl


def command(ctl: urc.Controller, cmd: int, target, v=1.0, a=2.0) -> None:
    """What ur_rtde does for a blocking move: inputs, then the command code; one tick runs it."""
    values = {f"input_double_register_{i}": float(x) for i, x in enumerate(target)}
    values.update({"input_double_register_6": v, "input_double_register_7": a,
                   "input_int_register_1": 0, "input_int_register_0": cmd})
    ctl.set_inputs(values)


def finish(ctl: urc.Controller) -> None:
    ctl.tick()
    ctl.set_inputs({"input_int_register_0": 0})
    ctl.tick()


def test_inverse_kinematics_runs_outside_the_controller_lock(monkeypatch):
    """While a move's IK runs, another thread (an RTDE session) can take the lock."""
    ctl = make()
    real = kin.inverse
    entered, release = threading.Event(), threading.Event()

    def slow_inverse(*args, **kw):
        entered.set()
        release.wait(10.0)
        return real(*args, **kw)

    monkeypatch.setattr(urc.kin, "inverse", slow_inverse)
    target = kin.forward(kin.HOME_Q)
    target[:3, 3] += [0.05, -0.03, 0.02]
    command(ctl, urc.CMD_MOVEL, kin.pose_vector(target))
    ticker = threading.Thread(target=ctl.tick, name="tick")
    ticker.start()
    try:
        assert entered.wait(10.0)
        got = ctl.lock.acquire(timeout=2.0)        # an RTDE session's snapshot()
        assert got, "the controller lock is held while inverse kinematics runs"
        ctl.lock.release()
        assert ctl.snapshot()["out_int"][0] == urc.READY      # the move is not done yet
    finally:
        release.set()
        ticker.join(10.0)
    assert not ticker.is_alive()
    assert ctl.out_int[0] == urc.DONE
    np.testing.assert_allclose(kin.forward(ctl.q), target, atol=1e-12)


@pytest.mark.parametrize("pose", [
    [0.0, 0.0, 0.05, 0.0, np.pi, 0.0],         # inside the base column: no solution
    [0.9, 0.0, 0.3, 0.0, 3.14, 0.0],           # beyond reach
    [0.5, 0.5, 0.5, 0.0, 3.14, 0.0],           # reachable, far from the seed
])
def test_inverse_kinematics_does_bounded_work(monkeypatch, pose):
    """Closed form: at most one forward-kinematics check per branch (8), whatever the pose.
    (The damped least squares it replaces made thousands of evaluations, 1-8 s, on these.)"""
    calls = []
    real = kin.forward
    monkeypatch.setattr(kin, "forward", lambda q, model="UR5e": calls.append(1) or real(q, model))
    q = kin.inverse(kin.matrix_from_pose_vector(pose), kin.HOME_Q)
    assert len(calls) <= 8
    if q is not None:
        np.testing.assert_allclose(real(q), kin.matrix_from_pose_vector(pose), atol=1e-9)


def test_a_pose_without_solution_stops_the_program_and_the_arm_stays():
    ctl = make()
    q0 = ctl.q.copy()
    command(ctl, urc.CMD_MOVEL, [0.0, 0.0, 0.05, 0.0, np.pi, 0.0])
    ctl.tick()
    assert ctl.runtime_state == urc.RUNTIME_STOPPED and ctl.out_int[0] == 0
    np.testing.assert_array_equal(ctl.q, q0)


def test_movej_ends_exactly_at_the_commanded_joints():
    """Base beyond pi and wrists near -2 pi: no wrapping, no 2 pi jumps."""
    ctl = make()
    for q in ([5.0, -1.3, 1.4, -1.6, -1.5, 0.2],
              [5.0, -1.3, 1.4, -1.6 - TWO_PI + 2.0, 4.0, -6.0],
              [-6.2, -2.0, 2.2, -4.5, 1.5, 6.2]):
        command(ctl, urc.CMD_MOVEJ, q)
        finish(ctl)
        assert ctl.runtime_state == urc.RUNTIME_PLAYING
        np.testing.assert_array_equal(ctl.q, q)
        np.testing.assert_allclose(kin.pose_vector(ctl.reported_T()), kin.pose_vector(kin.forward(q)),
                                   atol=1e-12)


def test_movej_with_positioning_error_keeps_the_joints_and_displaces_the_truth():
    ctl = make(PoseErrorModel.from_sd(0.5, 0.002), seed=4)
    q = np.array([5.0, -1.3, 1.4, -1.6, -1.5, -5.9])
    command(ctl, urc.CMD_MOVEJ, q)
    finish(ctl)
    np.testing.assert_array_equal(ctl.q, q)
    np.testing.assert_allclose(ctl.reported_T(), kin.forward(q), atol=1e-12)   # what encoders give
    assert np.linalg.norm(ctl.T[:3, 3] - kin.forward(q)[:3, 3]) > 1e-5           # the truth is off


@pytest.mark.parametrize("cmd", [urc.CMD_MOVEJ, urc.CMD_MOVEL_FK])
@pytest.mark.parametrize("q", [[7.0, -1.3, 1.4, -1.6, -1.5, 0.2], [0.0, -1.3, 1.4, -1.6, -1.5, -6.3],
                               [0.0, -1.3, float("nan"), -1.6, -1.5, 0.0]])
def test_joint_targets_outside_the_limits_are_refused(cmd, q):
    ctl = make()
    q0 = ctl.q.copy()
    command(ctl, cmd, q)
    ctl.tick()
    assert ctl.runtime_state == urc.RUNTIME_STOPPED and ctl.out_int[0] == 0
    np.testing.assert_array_equal(ctl.q, q0)


def test_movel_fk_ends_at_the_commanded_joints():
    ctl = make()
    q = np.array([4.5, -1.2, 1.3, -1.7, -1.4, -5.0])
    command(ctl, urc.CMD_MOVEL_FK, q)
    finish(ctl)
    np.testing.assert_allclose(ctl.q, q, atol=1e-9)


def test_a_stop_while_solving_discards_the_move(monkeypatch):
    ctl = make()
    real = kin.inverse

    def inverse_then_stop(*args, **kw):
        with ctl.lock:
            ctl._stop_program("dashboard stop")       # another thread, while IK runs
        return real(*args, **kw)

    monkeypatch.setattr(urc.kin, "inverse", inverse_then_stop)
    q0 = ctl.q.copy()
    target = kin.forward(kin.HOME_Q)
    target[:3, 3] += [0.05, 0.0, 0.0]
    command(ctl, urc.CMD_MOVEL, kin.pose_vector(target))
    ctl.tick()
    assert ctl.motion is None and ctl.runtime_state == urc.RUNTIME_STOPPED
    np.testing.assert_array_equal(ctl.q, q0)
