"""Sim PLC signal table and the PLC program of the verdict handshake (sim/sim_plc.py),
stepped with an explicit clock."""
from __future__ import annotations

import pytest

from drivers.cell_config import load_cell_config
from drivers.errors import DeviceConnectionError, DeviceTimeout, SetpointOutOfRange
from sim.sim_plc import FAULTS, PartFeeder, SignalTable, SimPlc

SIGNALS = load_cell_config("config/cells/sim.yaml").plc.signals


def arm(t: SignalTable, iid: int, pid: int | None = None) -> None:
    """The station takes the trigger: echo, inspection id, busy."""
    t.set("part_id_out", t.get("part_id") if pid is None else pid)
    t.set("inspection_id", iid)
    t.set("busy", True)


def verdict(t: SignalTable, passed: bool, code: int, *, iid: int | None = None, pid: int | None = None) -> None:
    if pid is not None:
        t.set("part_id_out", pid)
    if iid is not None:
        t.set("inspection_id", iid)
    t.set("pass", passed)
    t.set("fail", not passed)
    t.set("result_code", code)
    t.set("result_valid", True)
    t.set("busy", False)


def clear(t: SignalTable) -> None:
    for n in ("result_valid", "pass", "fail", "busy"):
        t.set(n, False)


def one_part(f: PartFeeder, t: SignalTable, now: float, iid: int, passed=True, code=0) -> float:
    """Play one correct station cycle; returns the time after it."""
    f.step(t, now)
    arm(t, iid)
    f.step(t, now + 0.01)
    verdict(t, passed, code)
    f.step(t, now + 0.02)
    assert t.get("ack") is True
    clear(t)
    f.step(t, now + 0.03)
    return now + 0.04


def test_handshake_pass_then_fail():
    t = SignalTable(SIGNALS)
    f = PartFeeder([70000, 12], interval_s=0.0)
    f.step(t, 0.0)
    assert (t.get("part_present"), t.get("start"), t.get("part_id")) == (True, True, 70000)
    arm(t, 5)
    f.step(t, 0.1)
    assert f.state == "wait_result"
    verdict(t, True, 0)
    f.step(t, 0.2)
    assert t.get("ack") is True and f.state == "wait_clear"
    clear(t)
    f.step(t, 0.3)
    assert (t.get("start"), t.get("ack"), t.get("part_present")) == (False, False, False)
    r = f.results[0]
    assert (r.verdict, r.acknowledged, r.latched, r.inspection_id, r.refused) == ("pass", True, True, 5, [])
    f.step(t, 0.4)
    assert t.get("part_id") == 12
    arm(t, 6)
    f.step(t, 0.4)                                     # a scan sees busy
    verdict(t, False, 17)
    f.step(t, 0.5)
    clear(t)
    f.step(t, 0.6)
    assert [(r.part_id, r.verdict, r.result_code, r.inspection_id) for r in f.results] == \
        [(70000, "pass", 0, 5), (12, "fail", 17, 6)]
    assert f.done and [r.part_id for r in f.latched()] == [70000, 12]


def test_no_result_is_reject():
    t = SignalTable(SIGNALS)
    f = PartFeeder([5], result_timeout_s=2.0)
    f.step(t, 0.0)
    f.step(t, 1.9)
    assert not f.results
    f.step(t, 2.1)
    assert f.results[0].verdict == "no_result" and "fail safe" in f.results[0].note
    assert not f.results[0].latched and t.get("start") is False


def test_inconsistent_verdict_is_reject():
    t = SignalTable(SIGNALS)
    f = PartFeeder([5])
    f.step(t, 0.0)
    arm(t, 1)
    f.step(t, 0.0)                                     # a scan sees busy
    t.set("pass", True); t.set("fail", True); t.set("result_valid", True)
    f.step(t, 0.1)
    clear(t)
    f.step(t, 0.2)
    assert f.results[0].verdict == "fail" and "both" in f.results[0].note


def test_a_result_valid_left_high_is_not_a_verdict():
    """The level of result_valid is not a verdict: a stale 1 (dead or faulted station, with a
    matching echo even) is refused until it has been seen 0 after the trigger and rises again."""
    t = SignalTable(SIGNALS)
    f = PartFeeder([1003], result_timeout_s=1.0, interval_s=0.0)
    t.set("part_id_out", 1003); t.set("inspection_id", 9)
    t.set("pass", True); t.set("result_valid", True)        # left by the last station
    f.step(t, 0.0)
    for k in range(1, 9):
        f.step(t, 0.1 * k)
    assert t.get("ack") is False and not f.results
    t.set("result_valid", False)
    f.step(t, 0.85)
    t.set("busy", True)                                      # the station takes the trigger
    f.step(t, 0.87)
    t.set("result_valid", True)                              # a fresh toggle now
    f.step(t, 0.9)
    assert t.get("ack") is True


def test_a_verdict_with_the_wrong_part_id_or_inspection_id_is_refused():
    t = SignalTable(SIGNALS)
    f = PartFeeder([1003, 1004], result_timeout_s=5.0, interval_s=0.0)
    f.step(t, 0.0)
    arm(t, 7)
    f.step(t, 0.1)
    verdict(t, True, 0, pid=1002)                            # the echo names another part
    f.step(t, 0.2)
    assert t.get("ack") is False
    t.set("result_valid", False); f.step(t, 0.3)
    verdict(t, True, 0, pid=1003, iid=8)                     # not the id posted with busy
    f.step(t, 0.4)
    assert t.get("ack") is False
    t.set("result_valid", False); f.step(t, 0.5)
    verdict(t, True, 0, iid=0)
    f.step(t, 0.6)
    assert t.get("ack") is False
    t.set("result_valid", False); f.step(t, 0.7)
    verdict(t, False, 3, iid=7)
    f.step(t, 0.8)
    assert t.get("ack") is True
    clear(t)
    f.step(t, 0.9)
    r = f.results[0]
    assert (r.verdict, r.result_code, r.inspection_id) == ("fail", 3, 7)
    assert len(r.refused) == 3
    assert "part_id_out 1002 is not the part's id 1003" in r.refused[0]
    assert "inspection id 8 is not the one posted with busy (7)" in r.refused[1]
    assert "no inspection id" in r.refused[2]
    # an inspection id latched before is never taken again (a verdict told twice)
    f.step(t, 1.0)
    arm(t, 7)
    f.step(t, 1.1)
    verdict(t, True, 0)
    f.step(t, 1.2)
    assert t.get("ack") is False
    t.set("result_valid", False); f.step(t, 1.3)
    # busy rising again (the station re-armed for a new inspection) takes the new id
    t.set("busy", False); f.step(t, 1.35)
    arm(t, 11)
    f.step(t, 1.4)
    verdict(t, True, 0)
    f.step(t, 1.5)
    assert t.get("ack") is True


def test_a_verdict_for_a_part_whose_busy_was_never_seen_is_refused():
    """Busy never seen for the part (no trigger taken): a fresh verdict with this part's echo and
    an inspection id never latched carries no inspection posted for THIS part; refused, noted,
    not acknowledged. Taking the trigger (busy seen) afterwards lets the next toggle through."""
    t = SignalTable(SIGNALS)
    f = PartFeeder([1003], result_timeout_s=5.0, interval_s=0.0)
    f.step(t, 0.0)
    f.step(t, 0.1)
    verdict(t, True, 0, pid=1003, iid=12)                    # no busy ever: armed and told in one scan
    f.step(t, 0.2)
    assert t.get("ack") is False and f.state == "wait_result"
    assert f.current_presentation == (0, 1003, [])
    t.set("result_valid", False); f.step(t, 0.3)
    arm(t, 12)
    f.step(t, 0.4)
    verdict(t, True, 0)
    f.step(t, 0.5)
    assert t.get("ack") is True
    clear(t)
    f.step(t, 0.6)
    r = f.results[0]
    assert r.latched and r.inspection_id == 12 and len(r.refused) == 1
    assert "inspection id 12 was never posted with busy for this part" in r.refused[0]


def test_busy_left_high_is_no_trigger_acknowledge():
    """busy still high from the last part (a station finishing a withdrawn part) when the
    next part is presented: no rising edge, its inspection id is not taken for the part."""
    t = SignalTable(SIGNALS)
    f = PartFeeder([1003], interval_s=0.0)
    arm(t, 106, pid=1002)
    f.step(t, 0.0)
    f.step(t, 0.1)
    clear(t)
    t.set("inspection_id", 0)
    f.step(t, 0.2)
    arm(t, 107)
    f.step(t, 0.3)
    verdict(t, True, 0)
    f.step(t, 0.4)
    assert t.get("ack") is True
    clear(t)
    f.step(t, 0.5)
    assert f.results[0].taken == [107] and f.results[0].inspection_id == 107


def test_busy_low_shorter_than_a_scan_takes_the_trigger_by_its_echo():
    """The station ends a withdrawn part (busy 1, echo 1002) and takes the next part's trigger
    between two PLC scans: busy is never seen 0. The first scan showing busy with this part's
    echo and a new inspection id takes it; the echo of the old part does not."""
    t = SignalTable(SIGNALS)
    f = PartFeeder([1003], interval_s=0.0)
    arm(t, 106, pid=1002)
    f.step(t, 0.0)                                           # 1003 presented; busy high for 1002
    f.step(t, 0.1)
    assert f.current_presentation[2] == []                       # the old echo is not this part's
    arm(t, 107)                                              # busy stays 1: no edge
    f.step(t, 0.2)
    assert f.current_presentation[2] == [107]
    verdict(t, True, 0)
    f.step(t, 0.3)
    assert t.get("ack") is True
    clear(t)
    f.step(t, 0.4)
    assert f.results[0].inspection_id == 107 and f.results[0].refused == []


def test_heartbeat_watchdog():
    t = SignalTable(SIGNALS)
    f = PartFeeder([1, 2], heartbeat_timeout_s=1.0, interval_s=0.0)
    f.step(t, 0.0)
    assert t.get("start") is True and t.get("part_id") == 1   # not armed before a first toggle
    f.step(t, 2.0)
    assert t.get("start") is True and not f.results
    arm(t, 1)
    for k, now in enumerate((2.1, 2.5, 2.9, 3.0)):           # toggling: alive
        t.set("heartbeat", k % 2 == 0)
        f.step(t, now)
    f.step(t, 3.9)
    assert t.get("start") is True and not f.results
    f.step(t, 4.1)                                           # frozen since 3.0 s
    r = f.results[0]
    assert r.verdict == "station_fault" and "heartbeat frozen" in r.note and not r.latched
    assert t.get("start") is False and f.station_faults == [(4.1, 1)]
    f.step(t, 5.0)
    assert t.get("start") is False                            # the next part waits for the station
    t.set("heartbeat", not t.get("heartbeat"))
    f.step(t, 5.1)
    assert t.get("start") is True and t.get("part_id") == 2


def test_no_ack_fault():
    t = SignalTable(SIGNALS)
    f = PartFeeder([5], fault="no_ack", ack_timeout_s=1.0)
    f.step(t, 0.0)
    arm(t, 1)
    f.step(t, 0.0)                                     # a scan sees busy
    verdict(t, True, 0)
    f.step(t, 0.1)
    f.step(t, 0.9)
    assert t.get("ack") is False and not f.results
    f.step(t, 1.2)
    assert f.results[0].acknowledged is False and f.results[0].latched


def test_ack_loss_latches_without_acknowledging():
    t = SignalTable(SIGNALS)
    f = PartFeeder([5], fault="ack_loss", ack_timeout_s=5.0)
    f.step(t, 0.0)
    arm(t, 1)
    f.step(t, 0.0)                                     # a scan sees busy
    verdict(t, True, 0)
    f.step(t, 0.1)
    assert t.get("ack") is False and f.state == "wait_clear"
    t.set("result_valid", False)                              # the station's ack timeout: withdraws
    f.step(t, 0.2)
    r = f.results[0]
    assert r.latched and not r.acknowledged and r.verdict == "pass" and "ack_loss" in r.note


def test_slow_ack():
    t = SignalTable(SIGNALS)
    f = PartFeeder([5, 6], fault="slow_ack", slow_ack_s=1.0, interval_s=0.0, result_timeout_s=30)
    f.step(t, 0.0)
    arm(t, 1)
    f.step(t, 0.0)                                     # a scan sees busy
    verdict(t, True, 0)
    f.step(t, 0.1)
    f.step(t, 0.9)
    assert t.get("ack") is False
    f.step(t, 1.2)
    assert t.get("ack") is True
    clear(t)
    f.step(t, 1.3)
    assert f.results[0].latched
    # withdrawn by the station before the slow acknowledge: not latched, noted
    f.step(t, 1.4)
    arm(t, 2)
    f.step(t, 1.4)                                     # a scan sees busy
    verdict(t, True, 0)
    f.step(t, 1.5)
    t.set("result_valid", False)
    f.step(t, 1.6)
    f.step(t, 3.0)
    assert t.get("ack") is False and f.state == "wait_result"
    verdict(t, False, 51)                                     # a new fresh toggle is taken
    f.step(t, 3.1)
    f.step(t, 4.2)
    assert t.get("ack") is True
    clear(t)
    f.step(t, 4.3)
    r = f.results[1]
    assert (r.verdict, r.result_code) == ("fail", 51) and "withdrawn or changed" in r.refused[0]


def test_disconnect_hooks():
    calls = []
    t = SignalTable(SIGNALS)
    f = PartFeeder([5, 6], faults={0: "disconnect_before_ack", 1: "disconnect_after_ack"}, interval_s=0.0,
                   disconnect_hook=lambda: calls.append(t.get("ack")))
    f.step(t, 0.0)
    arm(t, 1)
    f.step(t, 0.0)                                     # a scan sees busy
    verdict(t, True, 0)
    f.step(t, 0.1)
    assert calls == [False] and t.get("ack") is True
    clear(t)
    f.step(t, 0.2)
    f.step(t, 0.3)
    arm(t, 2)
    f.step(t, 0.3)                                     # a scan sees busy
    verdict(t, True, 0)
    f.step(t, 0.4)
    assert calls == [False] and t.get("ack") is True
    f.step(t, 0.5)
    assert calls == [False, True]                            # dropped after the acknowledge


def test_withdraw_after_the_trigger_was_taken():
    t = SignalTable(SIGNALS)
    f = PartFeeder([1002, 1003], faults={0: "withdraw"}, withdraw_after_s=0.5, interval_s=0.0)
    f.step(t, 0.0)
    f.step(t, 1.0)
    assert t.get("start") is True                             # not before the station took it
    arm(t, 4)
    f.step(t, 1.1)
    f.step(t, 1.7)
    assert f.results[0].verdict == "withdrawn" and not f.results[0].latched
    f.step(t, 1.8)
    assert t.get("part_id") == 1003 and t.get("start") is True
    verdict(t, True, 0)                                        # 1002's verdict, late: refused
    f.step(t, 1.9)
    assert t.get("ack") is False
    t.set("part_id_out", 1003); t.set("result_valid", False); t.set("busy", False)
    f.step(t, 2.0)
    arm(t, 5)
    f.step(t, 2.0)                                     # a scan sees busy
    verdict(t, True, 0)
    f.step(t, 2.1)
    assert t.get("ack") is True


def test_duplicate_trigger_and_restart_reuse_ids():
    t = SignalTable(SIGNALS)
    f = PartFeeder([1001, 1002, 1003, 1004], faults={1: "duplicate_trigger", 3: "restart_reuse_ids"},
                   interval_s=0.0, reuse_ids=2, restart_s=0.5)
    now, iid = 0.0, 1
    seen = []
    while not f.done and now < 20:
        f.step(t, now)
        if t.get("start") and f.state == "wait_result":
            seen.append(t.get("part_id"))
            now = one_part(f, t, now, iid)
            iid += 1
        else:
            now += 0.1
    assert seen == [1001, 1002, 1002, 1003, 1001, 1002, 1004]
    assert f.restarts == 1 and len(f.latched()) == 7
    assert [r.fault for r in f.results][:4] == [None, "duplicate_trigger", None, "restart_reuse_ids"]


def test_faults_by_callable_and_unknown_faults():
    f = PartFeeder([1, 2, 3], faults=lambda n, pid: "no_ack" if pid == 2 else None)
    assert f._fault_for(0, 1) is None and f._fault_for(1, 2) == "no_ack"
    with pytest.raises(ValueError, match="unknown feeder fault"):
        PartFeeder([1], fault="explode")
    with pytest.raises(ValueError, match="unknown feeder fault 'boom'"):
        PartFeeder([1], faults={0: "boom"})
    assert "withdraw" in FAULTS and "restart_reuse_ids" in FAULTS


def test_sim_plc_semantics():
    plc = SimPlc(SIGNALS)
    with pytest.raises(DeviceConnectionError):
        plc.read("busy")
    plc.connect()
    plc.write("busy", True)
    assert plc.read("busy") is True
    plc.write("result_code", 65535)
    with pytest.raises(SetpointOutOfRange, match=r"65536 outside \[0, 65535\]"):
        plc.write("result_code", 65536)
    with pytest.raises(ValueError, match="cannot write"):
        plc.write("start", True)
    with pytest.raises(KeyError, match="unknown PLC signal"):
        plc.read("nope")
    with pytest.raises(KeyError, match="unknown PLC signal"):
        plc.read_many(["start", "nope"])
    plc.inject("no_answer")
    with pytest.raises(DeviceTimeout):
        plc.read("busy")
    plc.inject("disconnect")
    with pytest.raises(DeviceConnectionError):
        plc.read_many(["busy"])
    assert not plc.connected
    plc.connect()
    assert plc.read("busy") is True
    assert plc.read("start") is False                         # a flag register reads as a bool
    plc.close()


def test_sim_plc_read_many_is_one_feeder_step():
    plc = SimPlc(SIGNALS, feeder=PartFeeder([42, 43], interval_s=0.0))
    plc.connect()
    snap = plc.read_many(["part_present", "start", "ack", "part_id"])
    assert snap == {"part_present": True, "start": True, "ack": False, "part_id": 42}
    plc.write("part_id_out", 42); plc.write("inspection_id", 1); plc.write("busy", True)
    plc.write("pass", True); plc.write("result_code", 3); plc.write("result_valid", True)
    assert plc.read("ack") is True
    plc.write("result_valid", False)                          # the feeder clears the part ...
    snap = plc.read_many(["part_present", "start", "ack", "part_id"])
    # ... and presents the next at a later step: never start 0 with the new id in one read
    assert snap in ({"part_present": False, "start": False, "ack": False, "part_id": 42},
                    {"part_present": True, "start": True, "ack": False, "part_id": 43})
    assert plc.feeder.results[0].verdict == "pass"


def test_sim_plc_disconnect_before_ack():
    plc = SimPlc(SIGNALS, feeder=PartFeeder([42], interval_s=0.0, fault="disconnect_before_ack"))
    plc.connect()
    assert plc.read("start")
    plc.write("part_id_out", 42); plc.write("inspection_id", 1); plc.write("busy", True)
    plc.write("pass", True)
    plc.write("result_valid", True)       # the feeder sees the result and drops the link
    with pytest.raises(DeviceConnectionError, match="connection lost"):
        plc.read("ack")
    plc.connect()
    assert plc.read("ack") is True
