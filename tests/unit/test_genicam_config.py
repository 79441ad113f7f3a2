"""camera.backend genicam in the cell file: the section it needs, refused values (file, field,
reason), the shipped GigE cell, and a backend built without I/O."""
from __future__ import annotations

import os

import pytest
import yaml

from drivers.cell_config import load_cell_config, parse_cell_config
from drivers.errors import ConfigError
from drivers.factory import build_cell

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
GIGE = os.path.join(ROOT, "config", "cells", "hil_gige.yaml")


@pytest.fixture
def raw():
    with open(GIGE) as fh:
        return yaml.safe_load(fh)


def test_the_gige_cell_loads_and_builds_without_io():
    cell = load_cell_config(GIGE)
    assert (cell.robot.backend, cell.lens.backend, cell.camera.backend, cell.plc.backend) == \
           ("ur_rtde", "ef232", "genicam", "modbus")
    g = cell.camera.genicam
    assert g["device"] == "VIPER-HIL-CAM" and g["pixel_format"] == "Mono8" and g["packet_resend"] is True
    cam = build_cell(cell).camera
    assert type(cam).__name__ == "GenicamCamera" and not cam.connected      # nothing opened
    assert (cam.settings.width, cam.settings.height) == (512, 480) and cam.exposure_us == 2000.0


@pytest.mark.parametrize("edit,field,reason", [
    (lambda c: c.pop("genicam"), "camera.genicam", "missing (genicam.device"),
    (lambda c: c["genicam"].update(pixel_format="Mono10"), "camera.genicam.pixel_format",
     "must be one of Mono8, Mono12, Mono16, got 'Mono10'"),
    (lambda c: c["genicam"].pop("device"), "camera.genicam.device", "missing"),
    (lambda c: c["genicam"].update(packet_size=100), "camera.genicam.packet_size", "must be >= 576"),
    (lambda c: c["genicam"].update(stream_buffers=1), "camera.genicam.stream_buffers", "must be >= 2"),
    (lambda c: c["genicam"].update(serial="x"), "camera.genicam.serial", "unknown key"),
])
def test_bad_genicam_sections_are_refused_naming_the_field(raw, edit, field, reason):
    edit(raw["camera"])
    with pytest.raises(ConfigError) as ei:
        parse_cell_config(raw, GIGE)
    assert ei.value.field == field and reason in ei.value.reason and ei.value.file == GIGE
