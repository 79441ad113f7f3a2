"""The UR dashboard server's command table (port 29999), as the emulator answers it."""
from __future__ import annotations

from sim.ur_controller import (MODE_IDLE, MODE_POWER_OFF, MODE_RUNNING, ROBOT_MODE, RUNTIME_PAUSED,
                               RUNTIME_PLAYING, Controller)

POLYSCOPE_VERSION = "URSoftware 5.15.2.1 (Jun 18 2024)"
SERIAL_NUMBER = "20235500001"


def dashboard_reply(c: Controller, line: str) -> str:
    """The reply of a UR controller's dashboard server (port 29999) to one command line."""
    with c.lock:
        if line == "PolyscopeVersion":
            return POLYSCOPE_VERSION
        if line == "version":
            return "Version information: " + POLYSCOPE_VERSION.split()[1]
        if line == "get serial number":
            return SERIAL_NUMBER
        if line == "get robot model":
            return c.model.rstrip("e")
        if line == "is in remote control":
            return "true" if c.remote else "false"
        if line == "robotmode":
            return "Robotmode: " + ROBOT_MODE.get(c.robot_mode, str(c.robot_mode))
        if line in ("safetymode", "safetystatus"):
            name = "PROTECTIVE_STOP" if c.protective_stopped else "NORMAL"
            return ("Safetymode: " if line == "safetymode" else "Safetystatus: ") + name
        if line == "power on":
            if c.robot_mode == MODE_POWER_OFF:
                c.robot_mode = MODE_IDLE
            return "Powering on"
        if line == "power off":
            c.robot_mode = MODE_POWER_OFF
            c._stop_program("power off")
            return "Powering off"
        if line == "brake release":
            if c.robot_mode in (MODE_IDLE, 4):
                c.robot_mode = MODE_RUNNING
            return "Brake releasing"
        if line == "unlock protective stop":
            return c.unlock_protective_stop()
        if line == "close safety popup":
            return "closing safety popup"
        if line == "close popup":
            return "closing popup"
        if line.startswith("popup "):
            return "showing popup"
        if line.startswith("addToLog "):
            return "Added log message"
        if line == "running":
            return "Program running: " + ("true" if c.runtime_state == RUNTIME_PLAYING else "false")
        if line == "programState":
            return {RUNTIME_PLAYING: "PLAYING", RUNTIME_PAUSED: "PAUSED"}.get(
                c.runtime_state, "STOPPED") + " <unnamed>"
        if line == "get loaded program":
            return "No program loaded"
        if line == "isProgramSaved":
            return "true <unnamed>"
        if line == "stop":
            c._stop_program("dashboard stop")
            return "Stopped"
        if line == "pause":
            if c.runtime_state != RUNTIME_PLAYING:
                return "Failed to execute: pause"
            c.runtime_state = RUNTIME_PAUSED
            return "Pausing program"
        if line == "play":
            if not c.script_loaded or c.robot_mode != MODE_RUNNING or c.protective_stopped:
                return "Failed to execute: play"
            c._start_program()
            return "Starting program"
        if line == "quit":
            return "Disconnected"
        return f"could not understand: '{line}'"
