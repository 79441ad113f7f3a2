"""Every timeout of a cell config is a bound the OS timers can hold (found by the audit).

A cell with ``camera.capture_timeout_s: 1.0e300`` (or a robot move, lens, PLC timeout that
large) loaded and ran: the first wait on it raised OverflowError ("timestamp out of range
for platform time_t": threading, concurrent.futures and socket timeouts all overflow above
``threading.TIMEOUT_MAX``, about 9.2e9 s here), an internal error in the middle of a part,
after the arm had moved. A wait that long is no bound anyway ("every wait has a timeout").
Now every ``*_timeout_s`` (and the heartbeat period) is refused above
``common.limits.MAX_TIMEOUT_S``, naming the file, the field and the limit."""
from __future__ import annotations

import concurrent.futures
import copy
import os
import socket
import threading

import pytest
import yaml

from common.limits import MAX_TIMEOUT_S
from drivers.cell_config import parse_cell_config
from drivers.errors import ConfigError

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
with open(os.path.join(ROOT, "config", "cells", "hil.yaml")) as fh:
    HIL = yaml.safe_load(fh)

TIMEOUTS = ["robot.connect_timeout_s", "robot.move_timeout_s", "lens.timeout_s", "lens.move_timeout_s",
            "lens.learn_timeout_s", "camera.capture_timeout_s", "plc.timeout_s", "plc.heartbeat_period_s",
            "plc.sim.feeder.result_timeout_s", "plc.sim.feeder.ack_timeout_s",
            "plc.sim.feeder.heartbeat_timeout_s"]


def with_value(path: str, value) -> dict:
    d = copy.deepcopy(HIL)
    node = d
    *head, last = path.split(".")
    for k in head:
        node = node.setdefault(k, {})
    node[last] = value
    return d


@pytest.mark.parametrize("field", TIMEOUTS)
@pytest.mark.parametrize("value", [1.0e300, 1.0e10, MAX_TIMEOUT_S * 1.001])
def test_a_timeout_no_timer_can_hold_is_refused_naming_the_field(field, value):
    with pytest.raises(ConfigError) as ei:
        parse_cell_config(with_value(field, value), "cell.yaml")
    assert ei.value.file == "cell.yaml" and ei.value.field == field, str(ei.value)
    assert f"<= {MAX_TIMEOUT_S:g}" in ei.value.reason, str(ei.value)


@pytest.mark.parametrize("field", TIMEOUTS)
def test_a_timeout_at_the_limit_loads(field):
    parse_cell_config(with_value(field, MAX_TIMEOUT_S), "cell.yaml")


def test_the_limit_is_one_every_timer_of_the_drivers_holds():
    """The waits the drivers make on a timeout: an Event, a Future, a socket."""
    assert MAX_TIMEOUT_S < threading.TIMEOUT_MAX
    ev = threading.Event()
    ev.set()
    assert ev.wait(MAX_TIMEOUT_S)                           # no OverflowError at the limit
    fut: concurrent.futures.Future = concurrent.futures.Future()
    fut.set_result(1)
    assert fut.result(MAX_TIMEOUT_S) == 1
    with socket.socket() as s:
        s.settimeout(MAX_TIMEOUT_S)
        with pytest.raises(OverflowError):               # what a cell above it ran into
            s.settimeout(1.0e300)


@pytest.mark.parametrize("field", ["move_timeout_s", "capture_timeout_s", "part_timeout_s", "ack_timeout_s"])
def test_the_cycle_configs_timeouts_have_the_same_limit(field):
    from controller.sequencer.cycle_config import CycleConfig
    with pytest.raises(ConfigError) as ei:
        CycleConfig.from_dict({field: 1.0e300}, "cycle.yaml")
    assert ei.value.field == field and f"<= {MAX_TIMEOUT_S:g}" in ei.value.reason, str(ei.value)
    assert getattr(CycleConfig.from_dict({field: MAX_TIMEOUT_S}, "cycle.yaml"), field) == MAX_TIMEOUT_S
