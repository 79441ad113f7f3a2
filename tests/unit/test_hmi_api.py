"""The HMI's API (controller/hmi/app.py) through FastAPI's TestClient, on the simulated cell:
sessions and roles, the PackML table's refusals (409 naming the state), a selection that
fails validation (422 with file, field and reason, nothing built), the audit log, the users
file. One short production order checks that the page's part table is the store's."""
from __future__ import annotations

import json
import os
import stat
import threading
import time
from pathlib import Path

import pytest
import yaml
from fastapi.testclient import TestClient
from starlette.websockets import WebSocketDisconnect

from controller.hmi.app import create_app
from controller.hmi.audit import AuditLog
from controller.hmi.station import Station
from controller.hmi.users import Users, first_start
from controller.cli.defaults import cell_path
from controller.store import ResultsStore

ROOT = Path(__file__).resolve().parents[2]
CONFIG = ROOT / "config"
OP, ENG = ("olga", "operator-pw-1"), ("erik", "engineer-pw-1")


@pytest.fixture
def hmi(tmp_path):
    yield from _served(tmp_path)


def _served(tmp_path, db=None):
    users = Users(tmp_path / "users.json")
    users.add(OP[0], "operator", OP[1])
    users.add(ENG[0], "engineer", ENG[1])
    audit = AuditLog(tmp_path / "audit.jsonl")
    station = Station(cell_path(None), db or str(tmp_path / "viper.db"), image_policy="all",
                      image_dir=str(tmp_path / "images"))
    station.start()
    app = create_app(station, users, audit, CONFIG)
    try:
        with TestClient(app, base_url="http://127.0.0.1") as client:
            yield client, station, audit
    finally:
        app.state.parts_reader.close()
        station.close()


def login(client, who):
    r = client.post("/api/login", json={"user": who[0], "password": who[1]})
    assert r.status_code == 200, r.text
    return r.json()


def test_no_session_no_action(hmi):
    client, station, audit = hmi
    for method, path, body in [("get", "/api/state", None), ("get", "/api/choices", None),
                               ("post", "/api/command", {"command": "Reset"}),
                               ("post", "/api/select", {"recipe": "stepped_block.yaml", "plan": "stepped_block.yaml"}),
                               ("post", "/api/alarms/1/ack", {}), ("get", "/api/parts", None)]:
        r = client.request(method, path, json=body)
        assert r.status_code == 401, (path, r.status_code)
    with pytest.raises(WebSocketDisconnect) as e:
        with client.websocket_connect("/ws") as ws:
            ws.receive_json()
    assert e.value.code == 4401
    assert station.engine is None and station.machine.state.value == "Stopped"
    assert client.post("/api/login", json={"user": OP[0], "password": "wrong-password"}).status_code == 401
    assert client.post("/api/login", json={"user": "nobody", "password": "wrong-password"}).status_code == 401
    assert [(e["user"], e["action"], e["outcome"]) for e in audit.entries()] == \
        [(OP[0], "login", "refused"), ("nobody", "login", "refused")]
    assert client.get("/").status_code == 200                     # the page itself (its login form)


def test_operator_cannot_select_and_table_refusals(hmi):
    client, station, audit = hmi
    assert login(client, OP) == {"name": OP[0], "role": "operator"}
    assert client.get("/api/choices").json()["plans"] == ["stepped_block.yaml"]
    r = client.post("/api/select", json={"recipe": "stepped_block.yaml", "plan": "stepped_block.yaml"})
    assert r.status_code == 403 and "engineer" in r.json()["message"]
    # nothing selected: every command refused, naming the state
    r = client.post("/api/command", json={"command": "Reset"})
    assert r.status_code == 409 and "Stopped" in r.json()["message"] and "no recipe" in r.json()["message"]
    r = client.post("/api/command", json={"command": "Unhold"})
    assert r.status_code == 409
    assert r.json()["message"] == "command Unhold refused in state Stopped (accepted there: Abort, Reset)"
    assert r.json()["state"] == "Stopped"
    assert client.post("/api/command", json={"command": "Launch"}).status_code == 422
    state = client.get("/api/state").json()
    assert state["allowed"] == [] and state["state"] == "Stopped" and state["user"]["role"] == "operator"
    log = audit.entries()
    assert [(e["action"], e["outcome"]) for e in log[1:]] == [("select", "refused"), ("command", "refused"),
                                                             ("command", "refused"), ("command", "refused")]
    assert all(e["user"] == OP[0] and e["time"].endswith("Z") for e in log)
    client.post("/api/logout")
    assert client.get("/api/state").status_code == 401


def test_bad_selection_names_file_field_reason_and_builds_nothing(hmi):
    client, station, audit = hmi
    login(client, ENG)
    r = client.post("/api/select", json={"recipe": "pocket_block.yaml", "plan": "stepped_block.yaml"})
    assert r.status_code == 422
    d = r.json()
    assert d["file"].endswith("plans/stepped_block.yaml") and d["field"] == "recipe_digest"
    assert "stepped_block" in d["reason"] and "pocket_block" in d["reason"]
    r = client.post("/api/select", json={"recipe": "../cells/sim.yaml", "plan": "stepped_block.yaml"})
    assert r.status_code == 422 and r.json()["detail"]["reason"] == "no such file"
    # a structured-light recipe is refused as viper run refuses it, before its plan is read
    r = client.post("/api/select", json={"recipe": "shiny_part.yaml", "plan": "stepped_block.yaml"})
    assert r.status_code == 422 and r.json()["field"] == "structured_light", r.json()
    assert station.engine is None and station.selection is None
    assert client.get("/api/state").json()["selection"] is None
    assert audit.entries()[-1]["outcome"] == "refused"


def _wait(client, pred, timeout_s=240.0):
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        s = client.get("/api/state").json()
        if pred(s):
            return s
        time.sleep(0.2)
    raise AssertionError(f"timed out; last state {s['state']} {s['reason']} {s['alarms']}")


def test_one_part_screen_agrees_with_store(hmi, tmp_path):
    client, station, audit = hmi
    login(client, ENG)
    r = client.post("/api/select", json={"recipe": "stepped_block.yaml", "plan": "stepped_block.yaml"})
    assert r.status_code == 200 and r.json()["settings"] == 3
    s = client.get("/api/state").json()
    assert s["allowed"] == ["Abort", "Reset"]
    assert client.post("/api/command", json={"command": "Start", "parts": 1}).status_code == 409
    assert client.post("/api/command", json={"command": "Reset"}).status_code == 202
    _wait(client, lambda s: s["state"] == "Idle" and not s["busy"])
    assert client.post("/api/command", json={"command": "Start", "parts": 0}).status_code == 422
    assert client.post("/api/command", json={"command": "Start", "parts": 1}).status_code == 202
    with client.websocket_connect("ws://127.0.0.1/ws") as ws:    # a page that goes away mid-run
        assert ws.receive_json()["state"] in ("Idle", "Starting", "Execute")
    with pytest.raises(WebSocketDisconnect) as e:
        with client.websocket_connect("ws://127.0.0.1/ws", headers={"origin": "http://evil.example"}) as ws:
            ws.receive_json()
    assert e.value.code == 4403
    s = _wait(client, lambda s: s["state"] == "Complete")
    assert s["counters"]["parts"] == 1 and s["order"] == {"parts": 1, "done": 1}
    store = ResultsStore(tmp_path / "viper.db")
    try:
        rows = store.parts()
    finally:
        store.close()
    assert [(p["id"], p["part_id"], p["verdict"], p["reason"]) for p in s["parts"]] == \
        [(p["id"], p["part_id"], p["verdict"], p["reason"]) for p in rows]
    assert s["counters"]["passes"] == sum(p["verdict"] == "pass" for p in rows)
    store = ResultsStore(tmp_path / "viper.db")
    try:
        looks = store.measurements(part_row=rows[0]["id"])
    finally:
        store.close()
    shown = client.get(f"/api/parts/{rows[0]['id']}/measurements").json()     # the drill-down
    assert len(shown) == len(looks) >= 7
    assert [(m["entity"], m["setting_index"], m["length_mm"], m["decision"], m["final"]) for m in shown] == \
        [(m["entity"], m["setting_index"], m["length_mm"], m["decision"], m["final"]) for m in looks]
    assert client.get("/api/parts/999/measurements").status_code == 404
    _images_agree_with_the_plan(client, station, rows[0]["id"], looks)
    pred = s["selection"]["predicted"]                       # the plan's model.capability, per part
    cap = yaml.safe_load((ROOT / "config" / "plans" / "stepped_block.yaml").read_text())["model"]["capability"]
    assert pred["false_reject_rate"] == pytest.approx(cap["false_reject_rate"], rel=1e-9)   # 4.87 %, corrected
    assert pred["false_accept_rate"] == pytest.approx(cap["false_accept_rate"], rel=1e-9) and 0 < pred["false_reject_rate"] < 0.06
    truth = s["counters"]["truth"]                           # the simulated parts' true sizes
    assert truth["decided"] == 1 and truth["false_rejects"] == (truth["good"] == 1 and rows[0]["verdict"] != "pass")
    cmds = [(e["command"], e["outcome"]) for e in audit.entries() if e["action"] == "command"]
    assert cmds == [("Start", "refused"), ("Reset", "accepted"), ("Start", "refused"), ("Start", "accepted")]


def _jpeg(r):
    import cv2
    import numpy as np

    assert r.status_code == 200 and r.headers["content-type"] == "image/jpeg", r.text[:200]
    img = cv2.imdecode(np.frombuffer(r.content, np.uint8), cv2.IMREAD_COLOR)
    assert img is not None
    return img


def _images_agree_with_the_plan(client, station, row, looks):
    """The run screen's last image per setting (its looks drawn) and the part's stored images."""
    shots = client.get("/api/state").json()["images"]
    plan = station.selection.plan
    assert [im["setting"] for im in shots] == list(range(len(plan.settings)))
    assert [im["looks"] for im in shots] == [len(st.entities) for st in plan.settings]
    cam = station.selection.recipe.camera
    for im in shots:
        assert _jpeg(client.get(f"/api/images/live/{im['setting']}.jpg")).shape == (cam.height_px, cam.width_px, 3)
    assert client.get("/api/images/live/9.jpg").status_code == 404
    stored = client.get(f"/api/parts/{row}/images").json()          # image policy 'all': every acquisition
    assert sorted((im["setting"], im["attempt"]) for im in stored) == \
        sorted({(m["setting_index"], m["attempt"]) for m in looks})
    im = max((i for i in stored if i["setting"] == stored[0]["setting"]), key=lambda i: i["attempt"])   # the last look
    drawn = client.get(f"/api/parts/{row}/images/{im['setting']}/{im['attempt']}.jpg")
    live = client.get(f"/api/images/live/{im['setting']}.jpg")
    assert _jpeg(drawn).shape == _jpeg(live).shape
    assert drawn.content == live.content          # the stored frame and its recorded looks: the live drawing
    assert client.get(f"/api/parts/{row}/images/{im['setting']}/7.jpg").status_code == 404
    client.cookies.clear()
    assert client.get(f"/api/images/live/{im['setting']}.jpg").status_code == 401
    login(client, ENG)


def test_suspend_unsuspend_then_operator_abort_latches_nothing(hmi, tmp_path):
    client, station, audit = hmi
    login(client, OP)
    station.select(str(CONFIG / "recipes/stepped_block.yaml"), str(CONFIG / "plans/stepped_block.yaml"),
                   "test").result(timeout=60)                      # an engineer's selection, done here
    client.post("/api/command", json={"command": "Reset"})
    _wait(client, lambda s: s["state"] == "Idle" and not s["busy"])
    assert client.post("/api/command", json={"command": "Start", "parts": 3}).status_code == 202
    _wait(client, lambda s: s["state"] == "Execute" and s["current"] is not None)
    r = client.post("/api/command", json={"command": "Suspend"})
    assert r.status_code == 202 and r.json()["outcome"] == "requested"
    s = _wait(client, lambda s: s["state"] == "Suspended")              # between parts
    assert s["counters"]["parts"] == 1 and s["order"] == {"parts": 3, "done": 1}
    assert s["allowed"] == ["Stop", "Hold", "Unsuspend", "Abort"]
    assert client.post("/api/command", json={"command": "Unsuspend"}).status_code == 202
    _wait(client, lambda s: s["state"] == "Execute" and s["current"] is not None)
    r = client.post("/api/command", json={"command": "Abort"})
    assert r.status_code == 202 and r.json()["outcome"] == "requested"
    s = _wait(client, lambda s: s["state"] == "Aborted" and not s["running"])
    assert s["alarms"] == [] and s["allowed"] == ["Clear"]             # an operator Abort is no fault
    rows = client.get("/api/parts").json()
    assert rows[0]["result_name"] == "ABORTED_OPERATOR" and rows[0]["verdict"] == "reject"
    assert s["counters"]["parts"] == len(rows) == 2
    client.post("/api/command", json={"command": "Clear"})
    _wait(client, lambda s: s["state"] == "Stopped" and not s["busy"])
    store = ResultsStore(tmp_path / "viper.db")
    try:
        assert store.latched_fault() is None and store.station_faults() == []
    finally:
        store.close()
    cmds = [(e["command"], e["outcome"], e["state"]) for e in audit.entries() if e["action"] == "command"]
    assert cmds == [("Reset", "accepted", "Stopped"), ("Start", "accepted", "Idle"),
                    ("Suspend", "requested", "Execute"), ("Unsuspend", "accepted", "Suspended"),
                    ("Abort", "requested", "Execute"), ("Clear", "accepted", "Aborted")]


def test_stop_right_after_start_is_not_lost(hmi):
    """Stop admitted while the Start job is still queued (state Idle): asked of the engine, it
    ends the order at its first step."""
    client, station, audit = hmi
    login(client, OP)
    station.select(str(CONFIG / "recipes/stepped_block.yaml"), str(CONFIG / "plans/stepped_block.yaml"),
                   "test").result(timeout=60)
    client.post("/api/command", json={"command": "Reset"})
    _wait(client, lambda s: s["state"] == "Idle" and not s["busy"])
    gate = threading.Event()
    station._submit(lambda: gate.wait(30))               # the worker is busy: the Start stays queued
    assert station.command("Start", OP[0], parts=3) == "accepted"
    assert station.command("Stop", OP[0]) == "requested"
    r = client.post("/api/command", json={"command": "Start", "parts": 1})
    assert r.status_code == 409 and r.json()["message"] == "command Start refused in state Idle: Start in progress"
    gate.set()
    s = _wait(client, lambda s: s["state"] == "Stopped" and not s["running"] and not s["busy"])
    assert s["order"]["done"] <= 1 and all(p["result_name"] == "STOPPED_OPERATOR" for p in s["parts"])


def test_a_latched_fault_starts_aborted_and_clear_clears_it(tmp_path):
    from controller.sequencer.result_codes import ResultCode

    store = ResultsStore(tmp_path / "viper.db")
    store.latch_fault(run_id="earlier-run", reason="FAULT_PROTECTIVE_STOP: robot stopped", device="robot",
                      code=ResultCode.FAULT_PROTECTIVE_STOP)
    store.close()
    served = _served(tmp_path)
    client, station, audit = next(served)
    try:
        login(client, ENG)
        s = client.get("/api/state").json()
        assert s["state"] == "Aborted" and s["allowed"] == [] and s["can_select"]
        assert [(a["device"], a["code"]) for a in s["alarms"]] == [("robot", "FAULT_PROTECTIVE_STOP")]
        assert "earlier-run" in s["alarms"][0]["text"] and s["unacked_alarms"] == 1
        r = client.post("/api/command", json={"command": "Reset"})
        assert r.status_code == 409 and "state Aborted" in r.json()["message"]
        assert client.post("/api/select", json={"recipe": "stepped_block.yaml",
                                                "plan": "stepped_block.yaml"}).status_code == 200
        assert client.get("/api/state").json()["allowed"] == ["Clear"]
        assert client.post("/api/alarms/1/ack").status_code == 200
        assert client.post("/api/alarms/99/ack").status_code == 404
        assert client.post("/api/command", json={"command": "Clear"}).status_code == 202
        s = _wait(client, lambda s: s["state"] == "Stopped" and not s["busy"])
        assert s["alarms"][0]["acked_by"] == ENG[0] and s["unacked_alarms"] == 0
    finally:
        served.close()
    store = ResultsStore(tmp_path / "viper.db")
    try:
        assert store.latched_fault() is None and store.station_faults()[0]["cleared_by_run"] == station.run_id
    finally:
        store.close()
    assert [(e["action"], e.get("command"), e["outcome"]) for e in audit.entries()][1:] == \
        [("command", "Reset", "refused"), ("select", None, "accepted"), ("ack", None, "ok"),
         ("command", "Clear", "accepted")]


def test_users_file_hashes_with_scrypt(tmp_path):
    users = Users(tmp_path / "u.json")
    pw = first_start(users)
    assert pw and first_start(users) is None
    text = (tmp_path / "u.json").read_text()
    assert pw not in text
    assert stat.S_IMODE(os.stat(tmp_path / "u.json").st_mode) == 0o600
    again = Users(tmp_path / "u.json")
    assert again.check("engineer", pw).role == "engineer"
    assert again.check("engineer", pw + "x") is None and again.check("ghost", pw) is None
    rec = json.loads(text)["users"]["engineer"]
    assert rec["scrypt"] == {"n": 16384, "r": 8, "p": 1} and len(bytes.fromhex(rec["hash"])) == 32
    with pytest.raises(ValueError, match="8 characters"):
        again.add("x", "operator", "short")
    with pytest.raises(ValueError, match="role"):
        again.add("x", "admin", "long-enough")


def test_the_plan_gates_warnings_are_shown_with_the_selection(hmi, tmp_path):
    """A certificate of another simulated cell, from a small study, is warned of by `viper run` on
    stderr; the HMI's selection carries the same warnings to the page (they went only to the
    server's stderr) and says them in the server's log."""
    from test_plan_gates import certified

    client, station, audit = hmi
    login(client, OP)
    said = []
    station.say = said.append
    plan = certified(tmp_path, kind="virtual", n=5, cell_name="sim_other")
    fut = station.select(str(CONFIG / "recipes" / "stepped_block.yaml"), str(plan), ENG[0])
    fut.result(timeout=120)
    sel = client.get("/api/state").json()["selection"]
    ws = sel["warnings"]
    assert len(ws) == 2, ws
    assert "'sim_other'" in ws[0] and "not on sim" in ws[0]
    assert "only 5 repeats (< 10)" in ws[1]
    assert said == [f"viper hmi: {w}" for w in ws]


def test_a_plain_selection_has_no_warnings(hmi):
    client, station, audit = hmi
    login(client, ENG)
    r = client.post("/api/select", json={"recipe": "stepped_block.yaml", "plan": "stepped_block.yaml"})
    assert r.status_code == 200 and r.json()["warnings"] == []
