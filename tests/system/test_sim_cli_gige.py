"""`viper sim up` on the GigE cell starts the GigE Vision camera emulator with the other three,
and `viper sim check` reaches the camera through the genicam backend over loopback."""
from __future__ import annotations

import os
import random

import pytest
import yaml

pytest.importorskip("gi")

from test_sim_cli import ROOT, free_port, run, start_up, stop   # noqa: E402


@pytest.fixture
def cell_file(tmp_path):
    with open(os.path.join(ROOT, "config", "cells", "hil_gige.yaml")) as fh:
        raw = yaml.safe_load(fh)
    raw["robot"]["host"] = f"127.78.{random.randint(1, 250)}.{random.randint(2, 250)}"
    raw["lens"]["port"] = f"socket://127.0.0.1:{free_port()}"
    raw["plc"]["port"] = free_port()
    raw["camera"]["genicam"]["device"] = f"VSIMUP-{os.getpid()}"
    p = tmp_path / "hil_gige.yaml"
    p.write_text(yaml.safe_dump(raw))
    return p, raw["camera"]["genicam"]["device"]


def test_up_serves_the_camera_and_check_reaches_it(cell_file):
    path, serial = cell_file
    proc, banner = start_up(path)
    try:
        cam = [line for line in banner.splitlines() if line.startswith("camera")]
        assert len(cam) == 1 and "genicam" in cam[0] and " UP " in cam[0] and serial in cam[0], banner
        res = run(["check", "--cell", str(path)])
        assert res.returncode == 0, res.stdout + res.stderr
        rows = {line.split()[0]: line for line in res.stdout.splitlines()[3:]}
        assert " OK " in rows["camera"] and "frame 512x480 uint8" in rows["camera"], res.stdout
        # the checker (60/180 DN at 10 ms) at the cell's 2 ms exposure: mean 120 x 0.2
        assert "mean 24.0 DN" in rows["camera"] and "exposure 2000 us" in rows["camera"]
    finally:
        code, rest, err = stop(proc)
    assert code == 0, err
    assert "stopped." in rest and "Traceback" not in err
