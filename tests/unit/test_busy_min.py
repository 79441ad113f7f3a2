"""The shortest busy (plc.busy_min_s -> CycleConfig.busy_min_s): a verdict told right after the
trigger was taken (a stored verdict told again, a re-tell at restart) waits until busy has been up
that long before result_valid rises, so a PLC whose scan is slower than the station's quickest
verdict still sees busy (the PLC program refuses a verdict whose busy it never saw); a verdict after
an inspection longer than that is not delayed."""
from __future__ import annotations

import pytest

from controller.sequencer import handshake as hs
from controller.sequencer.cycle_config import CycleConfig
from controller.sequencer.result_codes import ResultCode


class Memory:
    """The PLC's memory as the generators see it, on a fake clock; acknowledges a valid verdict."""

    def __init__(self, cfg):
        s = cfg.signals
        self.cfg, self.t, self.events = cfg, 0.0, []
        self.mem = {s["part_present"]: 1, s["start"]: 1, s["ack"]: 0, s["part_id_in"]: 1001}
        for name in cfg.rest_outputs():
            self.mem[name] = 0

    def run(self, gen, step_s=0.001):
        reply = None
        try:
            while True:
                msg = gen.send(reply)
                reply = None
                self.t += step_s                    # every request takes a little time
                if msg.command == "write":
                    for k, v in msg.args[0].items():
                        self.mem[k] = int(v)
                        self.events.append((self.t, k, int(v)))
                    if self.mem[self.cfg.signals["result_valid"]]:
                        self.mem[self.cfg.signals["ack"]] = 1
                elif msg.command == "read_many":
                    reply = {n: self.mem[n] for n in msg.args[0]}
                elif msg.command == "delay":
                    self.t += msg.args[0]
                else:
                    raise AssertionError(f"unexpected {msg!r}")
        except StopIteration as e:
            return e.value

    def first(self, name, value):
        return next(t for t, k, v in self.events if k == self.cfg.signals[name] and v == value)


@pytest.mark.parametrize("busy_min_s", [0.1, 0.25])
def test_a_quick_verdict_waits_until_busy_was_up_long_enough(busy_min_s):
    cfg = CycleConfig(busy_min_s=busy_min_s)
    m = Memory(cfg)
    trig = hs.Trigger(cfg, m.mem)
    m.run(hs.arm(cfg, trig, 7, clock=lambda: m.t))
    rep = m.run(hs.report_to_plc(cfg, trig, 7, "pass", ResultCode.OK, lambda: m.t))
    assert rep.acked and rep.error is None
    assert m.first("result_valid", 1) - m.first("busy", 1) >= busy_min_s


def test_a_verdict_after_a_long_inspection_is_not_delayed():
    cfg = CycleConfig(busy_min_s=0.1)
    m = Memory(cfg)
    trig = hs.Trigger(cfg, m.mem)
    m.run(hs.arm(cfg, trig, 7, clock=lambda: m.t))
    m.t += 2.0                                      # the inspection
    t_report = m.t
    rep = m.run(hs.report_to_plc(cfg, trig, 7, "pass", ResultCode.OK, lambda: m.t))
    assert rep.acked and m.first("result_valid", 1) - t_report < 0.05


def test_busy_min_s_comes_from_the_cell_and_is_bounded(tmp_path):
    from drivers.cell_config import load_cell_config
    from drivers.errors import ConfigError

    text = open("config/cells/sim.yaml").read()
    assert "\nplc:\n" in text
    good = tmp_path / "good.yaml"
    good.write_text(text.replace("\nplc:\n", "\nplc:\n  busy_min_s: 0.3\n", 1))
    assert CycleConfig.from_cell_config(load_cell_config(good)).busy_min_s == 0.3
    assert CycleConfig.from_cell_config(load_cell_config("config/cells/sim.yaml")).busy_min_s == 0.1
    bad = tmp_path / "bad.yaml"
    bad.write_text(text.replace("\nplc:\n", "\nplc:\n  busy_min_s: 0\n", 1))
    with pytest.raises(ConfigError) as e:
        load_cell_config(bad)
    assert "plc.busy_min_s" in str(e.value)
