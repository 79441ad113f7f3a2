"""``viper run --opcua URL``: the OPC UA server on a batch run.

``viper run`` is not a command-driven station: it runs its n parts and exits, and its operator
commands come from signals (controller/sequencer/operator_signals.py). So the line gets the
station's state, results, counters and fault events read-only, and of the commands only the
requests a running engine takes (:data:`RUN_REQUESTS`: Stop, Abort, Hold, each of which ends
this run as the first signal would). Every other command is refused BadInvalidState naming the
state (the PackML table's words when the table refuses it); selecting a recipe is refused (the
command line chose it). The long-lived, fully commandable station is ``viper hmi --opcua``.

:class:`RunView` gives :class:`controller.opcua.server.OpcuaServer` what it reads of a
:class:`controller.hmi.station.Station`, made from the run's engine and document stream.
"""
from __future__ import annotations

from pathlib import Path
from typing import Any

from controller.hmi.live import LiveState
from controller.hmi.station import Refused
from controller.sequencer.packml import Command, IllegalCommand

RUN_REQUESTS = (Command.STOP, Command.ABORT, Command.HOLD)


class _Selection:
    def __init__(self, recipe, plan, plan_src: str):
        self.recipe, self.plan, self.plan_src = recipe, plan, plan_src

    def describe(self) -> dict:
        return {"recipe": Path(str(self.recipe.source)).name, "plan": Path(self.plan_src).name or "(planned now)",
                "recipe_name": self.recipe.name, "certified": bool(self.plan.certified),
                "entities": [e.name for e in self.recipe.entities]}


class RunView:
    """The run as the OPC UA server sees a station."""

    def __init__(self, engine, docs, cell_cfg, recipe, plan, plan_src: str, n_parts: int):
        self.engine, self.docs, self.cell_cfg = engine, docs, cell_cfg
        self.machine = engine.machine
        self.live = LiveState()
        self.live.set_plan(plan)
        docs.subscribe(self.live)
        docs.subscribe(self._fault_alarm)
        self.selection = _Selection(recipe, plan, plan_src)
        self.order = {"parts": int(n_parts), "done": 0}

    def _fault_alarm(self, doc: dict) -> None:
        if doc["type"] == "stop":
            self.order["done"] += 1
            if doc.get("exit_status") == "fault":
                self.live.alarm("cell", str(doc.get("code_name")), doc.get("reason") or str(doc.get("fault")))

    def allowed(self) -> list[str]:
        return [str(c) for c in RUN_REQUESTS if self.machine.can(c)]

    def command(self, name: str, user: str, parts: int | None = None) -> str:
        try:
            cmd = Command(name)
        except ValueError:
            raise Refused(422, f"unknown command {name!r}") from None
        st = self.machine.state
        if not self.machine.can(cmd):
            raise Refused(409, str(IllegalCommand(cmd, st)), state=str(st))
        if cmd not in RUN_REQUESTS:
            raise Refused(409, f"command {cmd} refused in state {st}: viper run takes Stop, Abort and Hold "
                               f"only (a station commanded from the line is `viper hmi --opcua`)", state=str(st))
        self.engine.request(cmd)
        return "requested"

    def select(self, recipe_file: str, plan_file: str, user: str) -> Any:
        raise Refused(409, f"selection refused in state {self.machine.state}: viper run's recipe and plan "
                           f"are fixed by its command line")


def serve_run(url: str, users_file: str | None, engine, docs, cell_cfg, recipe, plan, plan_src: str,
              n_parts: int, pki_dir: str | None = None):
    """The OPC UA server on a run, started (stop it when the run ends). Raises OpcuaRefused /
    ConfigError / OSError before it serves: the caller refuses the run, nothing has moved."""
    from controller.hmi.users import Users
    from controller.opcua.pki import station_pki
    from controller.opcua.security import parse_endpoint
    from controller.opcua.server import OpcuaServer

    users = Users(users_file) if users_file else None
    pki = station_pki(pki_dir, parse_endpoint(url).loopback, users_file)
    return OpcuaServer(RunView(engine, docs, cell_cfg, recipe, plan, plan_src, n_parts), url, users=users,
                       pki=pki).start()
