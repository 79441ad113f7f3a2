"""The operator's station end to end in a real browser: Debian's chromium (installed by
``make test``), driven by playwright, against ``viper hmi``'s application served by uvicorn
on a free loopback port, on the simulated cell, with the example plan (no planning).

Log in, a selection that fails validation, select the stepped block; the engineer's plan
preview and a recipe upload that fails validation; Reset, Start; the last image of each
setting, loaded, one zoomed, the progress bar; a page closed mid-run (the run goes on); Hold, a forbidden command sent directly (409 naming Held),
Unhold, Stop; the screen's part table against the database, a part's looks and stored images; a robot protective stop
injected mid-run: the alarm, its acknowledge, Clear and Reset. With VIPER_HMI_SCREENSHOTS=DIR
the main screens are saved there (docs/img for docs/hmi.md).
"""
from __future__ import annotations

import os
import re
import socket
import threading
import time
from pathlib import Path

import httpx
import pytest
import uvicorn
from playwright.sync_api import expect, sync_playwright

from controller.hmi.app import create_app
from controller.hmi.audit import AuditLog
from controller.hmi.station import Station
from controller.hmi.users import Users
from controller.cli.defaults import cell_path
from controller.store import ResultsStore

ROOT = Path(__file__).resolve().parents[2]
CHROMIUM = "/usr/bin/chromium"
CHROMIUM_ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                 "--disable-background-networking", "--disable-component-update", "--disable-sync"]
ENG = ("erik", "engineer-pw-1")
SHOTS = os.environ.get("VIPER_HMI_SCREENSHOTS")


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture
def served(tmp_path):
    users = Users(tmp_path / "users.json")
    users.add(ENG[0], "engineer", ENG[1])
    audit = AuditLog(tmp_path / "audit.jsonl")
    db = tmp_path / "viper.db"
    station = Station(cell_path(None), str(db), image_policy="all")   # every image: the drill-down shows them
    station.start()
    app = create_app(station, users, audit, ROOT / "config")
    port = _free_port()
    server = uvicorn.Server(uvicorn.Config(app, host="127.0.0.1", port=port, log_level="warning",
                                           ws="websockets-sansio", lifespan="off"))
    thread = threading.Thread(target=server.run, name="hmi-uvicorn", daemon=True)
    thread.start()
    try:
        deadline = time.monotonic() + 20
        while not server.started:
            assert time.monotonic() < deadline and thread.is_alive(), "uvicorn did not start"
            time.sleep(0.05)
        yield f"http://127.0.0.1:{port}", station, audit, db
    finally:
        server.should_exit = True
        thread.join(20)
        app.state.parts_reader.close()
        station.close()


def _shot(page, name: str, full_page: bool = True) -> None:
    if SHOTS:
        Path(SHOTS).mkdir(parents=True, exist_ok=True)
        page.screenshot(path=str(Path(SHOTS) / name), full_page=full_page)


def _browser(pw, profile: Path):
    if not Path(CHROMIUM).is_file():
        pytest.fail(f"{CHROMIUM} is missing: `make test` installs Debian's chromium (see the Makefile)")
    return pw.chromium.launch_persistent_context(str(profile), executable_path=CHROMIUM, headless=True,
                                                 args=CHROMIUM_ARGS, viewport={"width": 1280, "height": 1000})


def _post(page, path: str, body: dict) -> dict:
    """A request sent from the page's session, bypassing its buttons."""
    return page.evaluate("""async ([path, body]) => {
        const r = await fetch(path, {method: "POST", headers: {"Content-Type": "application/json"},
                                     body: JSON.stringify(body)});
        return {status: r.status, body: await r.json()};
    }""", [path, body])


def _counter(page) -> int:
    return int(page.locator("#c-parts").inner_text())


@pytest.mark.timeout(420)
def test_operator_station_in_chromium(served, tmp_path):
    url, station, audit, db = served
    assert httpx.get(url + "/api/state").status_code == 401          # no session, no state
    assert httpx.post(url + "/api/command", json={"command": "Reset"}).status_code == 401
    with sync_playwright() as pw:
        ctx = _browser(pw, tmp_path / "profile")
        try:
            page = ctx.new_page()
            page.set_default_timeout(60_000)
            _login_and_select(page, url)
            page = _run_hold_unhold_stop(ctx, page, url)
            _screen_agrees_with_store(page, db)
            _fault_alarm_clear(page, station, db)
        finally:
            ctx.close()
    log = audit.entries()
    assert all(e["user"] == ENG[0] for e in log)
    cmds = [e["command"] for e in log if e["action"] == "command" and e["outcome"] in ("accepted", "requested")]
    assert cmds[:6] == ["Reset", "Start", "Hold", "Unhold", "Stop", "Reset"] and "Abort" not in cmds
    assert any(e["action"] == "command" and e["outcome"] == "refused" and "Held" in e["message"] for e in log)


def _login_and_select(page, url: str) -> None:
    page.goto(url)
    expect(page.locator("#login-form")).to_be_visible()
    _shot(page, "hmi-login.png")
    page.fill("#login-user", ENG[0])
    page.fill("#login-password", "not-the-password")
    page.click("#login-submit")
    expect(page.locator("#login-error")).to_contain_text("wrong password")
    page.fill("#login-password", ENG[1])
    page.click("#login-submit")
    expect(page.locator("#state")).to_have_text("Stopped")
    expect(page.locator("#link")).to_have_text("live")
    for c in ("Start", "Reset", "Hold", "Abort"):                     # nothing selected: no command
        expect(page.locator(f"#cmd-{c}")).to_be_disabled()
    page.select_option("#recipe", "pocket_block.yaml")                # a plan made for another recipe
    page.select_option("#plan", "stepped_block.yaml")
    page.click("#select")
    expect(page.locator("#select-error")).to_be_visible()
    expect(page.locator("#err-field")).to_have_text("recipe_digest")
    expect(page.locator("#err-file")).to_contain_text("plans/stepped_block.yaml")
    expect(page.locator("#err-reason")).to_contain_text("pocket_block")
    _shot(page, "hmi-bad-selection.png")
    expect(page.locator("#selection")).to_have_text("nothing selected")
    page.select_option("#recipe", "stepped_block.yaml")
    page.click("#select")
    expect(page.locator("#selection")).to_contain_text("stepped_block.yaml (stepped_block) with stepped_block.yaml")
    expect(page.locator("#select-error")).to_be_hidden()
    expect(page.locator("#cmd-Reset")).to_be_enabled()
    expect(page.locator("#cmd-Start")).to_be_disabled()
    _engineer_view(page)


def _engineer_view(page) -> None:
    """The plan's preview against the plan file; a recipe upload that fails validation."""
    import yaml

    plan = yaml.safe_load((ROOT / "config/plans/stepped_block.yaml").read_text())
    expect(page.locator("#engineer")).to_be_visible()
    page.click("#preview-btn")
    expect(page.locator("#preview-table tbody tr")).to_have_count(len(plan["entities"]))
    e7 = page.locator("#preview-table tbody tr").last.locator("td")
    expect(e7.nth(0)).to_have_text("e7")
    expect(e7.nth(5)).to_have_text(f"{plan['model']['capability']['entities']['e7']['tur']:.2f}")
    expect(page.locator("#preview-summary")).to_contain_text("3 settings, not certified")
    bad = (ROOT / "config/recipes/stepped_block.yaml").read_text().replace("probability_threshold: 0.95",
                                                                           "probability_threshold: 0.4")
    page.set_input_files("#upload-file", files=[{"name": "bad_block.yaml", "mimeType": "application/x-yaml",
                                                  "buffer": bad.encode()}])
    expect(page.locator("#upload-name")).to_have_value("bad_block.yaml")
    page.click("#upload-btn")
    expect(page.locator("#upload-errors tbody tr")).to_have_count(1)
    cells = page.locator("#upload-errors tbody tr td")
    expect(cells.nth(0)).to_contain_text("recipes/bad_block.yaml")
    expect(cells.nth(1)).to_have_text("requirements.probability_threshold")
    expect(page.locator("#upload-result")).to_contain_text("nothing saved")
    assert not (ROOT / "config/recipes/bad_block.yaml").exists()
    _shot(page, "hmi-engineer.png")


def _run_hold_unhold_stop(ctx, page, url: str):
    page.click("#cmd-Reset")
    expect(page.locator("#state")).to_have_text("Idle")
    expect(page.locator("#cmd-Start")).to_be_enabled()
    dialogs: list[str] = []
    page.once("dialog", lambda d: (dialogs.append(d.message), d.dismiss()))
    page.click("#cmd-Abort")                                          # asks first; dismissed: nothing happens
    assert dialogs and "Abort" in dialogs[0]
    expect(page.locator("#state")).to_have_text("Idle")
    page.fill("#order-parts", "4")
    page.click("#cmd-Start")
    expect(page.locator("#state")).to_have_text("Execute")
    expect(page.locator("#cur-part")).to_contain_text("in progress", timeout=60_000)
    expect(page.locator(".setting .status").first).to_have_text(re.compile("acquired"), timeout=60_000)
    expect(page.locator("#c-parts")).to_have_text("1", timeout=90_000)
    expect(page.locator("#last-part")).to_contain_text(re.compile(r"part 1001 \(inspection 1\): (pass|reject)"))
    expect(page.locator("#last-progress .chip[class*='d-']")).to_have_count(7)   # its 7 entities' looks
    _images_and_zoom(page)
    _shot(page, "hmi-run.png")
    page.close()                                                      # the browser goes away mid-run
    time.sleep(1.0)
    page = ctx.new_page()
    page.set_default_timeout(60_000)
    page.goto(url)                                                    # same session cookie: no login
    expect(page.locator("#state")).to_have_text("Execute")
    expect(page.locator("#cmd-Hold")).to_be_enabled()
    page.click("#cmd-Hold")
    expect(page.locator("#state")).to_have_text("Held", timeout=90_000)
    held_at = _counter(page)
    assert held_at >= 1
    for c, on in (("Unhold", True), ("Stop", True), ("Abort", True), ("Start", False), ("Hold", False),
                  ("Reset", False), ("Clear", False)):
        (expect(page.locator(f"#cmd-{c}")).to_be_enabled if on else expect(page.locator(f"#cmd-{c}")).to_be_disabled)()
    r = _post(page, "/api/command", {"command": "Start", "parts": 1})     # the button is off; sent anyway
    assert r["status"] == 409 and "state Held" in r["body"]["message"] and r["body"]["state"] == "Held"
    _shot(page, "hmi-held.png")
    page.click("#cmd-Unhold")
    expect(page.locator("#state")).to_have_text("Execute")
    expect(page.locator("#c-parts")).to_have_text(str(held_at + 1), timeout=90_000)
    page.click("#cmd-Stop")
    expect(page.locator("#state")).to_have_text("Stopped", timeout=60_000)
    return page


def _loaded(img) -> int:
    return int(img.evaluate("i => i.complete ? i.naturalWidth : 0"))


def _images_and_zoom(page) -> None:
    """The last image of each setting, drawn and loaded; one zoomed; the progress bar."""
    figs = page.locator("#images figure")
    expect(figs).to_have_count(3, timeout=30_000)
    for i in range(3):
        expect(figs.nth(i).locator("figcaption")).to_contain_text(re.compile(rf"setting {i}: part \d+, look \d"))
        deadline = time.monotonic() + 30
        while _loaded(figs.nth(i).locator("img")) != 2448:
            assert time.monotonic() < deadline, f"setting {i}'s image did not load"
            time.sleep(0.2)
    expect(page.locator("#cur-bar-text")).to_contain_text("settings acquired", timeout=60_000)
    figs.first.click()
    expect(page.locator("#zoom")).to_be_visible()
    expect(page.locator("#zoom-level")).to_have_text("fit")
    page.click("#zoom-in")
    expect(page.locator("#zoom-level")).to_have_text(re.compile(r"\d+ %"))
    width = page.locator("#zoom-img").evaluate("i => i.getBoundingClientRect().width")
    page.click("#zoom-in")
    assert page.locator("#zoom-img").evaluate("i => i.getBoundingClientRect().width") > width * 1.4
    _shot(page, "hmi-zoom.png", full_page=False)           # the dialog covers the window
    page.click("#zoom-close")
    expect(page.locator("#zoom")).to_be_hidden()


def _screen_agrees_with_store(page, db: Path) -> None:
    store = ResultsStore(db)
    try:
        rows = store.parts()
        looks = store.measurements(part_row=rows[0]["id"])
    finally:
        store.close()
    assert len(rows) >= 2 and all(r["state"] == "done" for r in rows)
    expect(page.locator("#parts tbody tr")).to_have_count(len(rows))
    screen = [[td.inner_text() for td in tr.locator("td").all()[:4]] for tr in page.locator("#parts tbody tr").all()]
    assert screen == [[str(r["id"]), r["part_id"], r["verdict"], r["result_name"]] for r in reversed(rows)]
    assert _counter(page) == len(rows)
    assert int(page.locator("#c-passes").inner_text()) == sum(r["verdict"] == "pass" for r in rows)
    assert int(page.locator("#c-rejects").inner_text()) == sum(r["verdict"] == "reject" for r in rows)
    import yaml

    planned = yaml.safe_load((ROOT / "config/plans/stepped_block.yaml").read_text())["model"]["capability"]
    expect(page.locator("#fr-plan")).to_have_text(f"{100 * planned['false_reject_rate']:.2f} % of good parts")
    expect(page.locator("#fr-seen")).to_contain_text("good parts (simulated truth)")
    page.locator("#parts tbody tr").last.click()                     # drill-down: the first part's looks
    expect(page.locator("#detail")).to_be_visible()
    expect(page.locator("#detail-row")).to_have_text(str(rows[0]["id"]))
    expect(page.locator("#looks tbody tr")).to_have_count(len(looks))
    first = [td.inner_text() for td in page.locator("#looks tbody tr").first.locator("td").all()]
    assert first[:4] == [looks[0]["entity"], str(looks[0]["setting_index"]), str(looks[0]["attempt"] + 1),
                         f"{looks[0]['length_mm']:.4f}"] and first[6] == looks[0]["decision"]
    shots = page.locator("#detail-images figure")                     # its stored images (policy 'all')
    expect(shots).to_have_count(len({(m["setting_index"], m["attempt"]) for m in looks}))
    deadline = time.monotonic() + 30
    while _loaded(shots.first.locator("img")) != 2448:
        assert time.monotonic() < deadline, "the stored image did not load"
        time.sleep(0.2)
    _shot(page, "hmi-part-detail.png")
    page.click("#detail-close")
    page.click("#capability-btn")                                     # the engineer's figures of this run
    expect(page.locator("#capability-table tbody tr")).to_have_count(7)
    expect(page.locator("#capability-summary")).to_contain_text(f"{len(rows)} parts")
    expect(page.locator("#capability-table tbody tr").first.locator("td").nth(8)).to_contain_text("< 25")
    if SHOTS:
        page.locator("#engineer").screenshot(path=str(Path(SHOTS) / "hmi-capability.png"))


def _fault_alarm_clear(page, station, db: Path) -> None:
    page.click("#cmd-Reset")
    expect(page.locator("#state")).to_have_text("Idle")
    page.fill("#order-parts", "2")
    page.click("#cmd-Start")
    expect(page.locator("#cur-part")).to_contain_text("part", timeout=60_000)
    station.engine.cell.robot.inject_fault("protective_stop")         # the arm's next move stops part-way
    expect(page.locator("#state")).to_have_text("Aborted", timeout=90_000)
    row = page.locator("#alarms tbody tr.unacked").first
    expect(row).to_contain_text("FAULT_PROTECTIVE_STOP")
    expect(row.locator("td").nth(1)).to_have_text("robot")
    expect(page.locator("#alarm-count")).to_have_text(re.compile(r"[1-9]"))
    for c, on in (("Clear", True), ("Reset", False), ("Start", False)):
        (expect(page.locator(f"#cmd-{c}")).to_be_enabled if on else expect(page.locator(f"#cmd-{c}")).to_be_disabled)()
    _shot(page, "hmi-alarm.png")
    row.locator("button.ack").click()
    expect(page.locator("#alarms tbody tr").first.locator("td").nth(4)).to_contain_text(ENG[0])
    page.click("#cmd-Clear")
    expect(page.locator("#state")).to_have_text("Stopped")
    page.click("#cmd-Reset")
    expect(page.locator("#state")).to_have_text("Idle")
    store = ResultsStore(db)
    try:
        faults = store.station_faults()
        assert faults and faults[-1]["code_name"] == "FAULT_PROTECTIVE_STOP" and faults[-1]["cleared_at"]
        assert store.latched_fault() is None
    finally:
        store.close()
