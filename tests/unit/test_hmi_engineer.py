"""The engineer's view (controller/hmi/engineer.py) through the API: an operator is refused
(403, logged); a plan's preview is what the plan file says (read here independently with
yaml); a recipe upload is checked by the recipe loader, every problem with file, field and
reason, nothing saved, no file left behind; a valid one is saved and offered for selection,
never over an existing file."""
from __future__ import annotations

import shutil
from pathlib import Path

import pytest
import yaml
from fastapi.testclient import TestClient

from controller.cli.defaults import cell_path
from controller.hmi.app import create_app
from controller.hmi.audit import AuditLog
from controller.hmi.station import Station
from controller.hmi.users import Users

ROOT = Path(__file__).resolve().parents[2]
OP, ENG = ("olga", "operator-pw-1"), ("erik", "engineer-pw-1")
GOOD = (ROOT / "config" / "recipes" / "stepped_block.yaml").read_text()


@pytest.fixture
def eng(tmp_path):
    cfg = tmp_path / "config"                       # uploads land here, not in the checkout
    for sub in ("recipes", "plans", "parts"):
        (cfg / sub).mkdir(parents=True)
    shutil.copy(ROOT / "config/recipes/stepped_block.yaml", cfg / "recipes")
    shutil.copy(ROOT / "config/plans/stepped_block.yaml", cfg / "plans")
    shutil.copy(ROOT / "config/parts/stepped_block.stl", cfg / "parts")
    users = Users(tmp_path / "users.json")
    users.add(*OP[:1], "operator", OP[1])
    users.add(*ENG[:1], "engineer", ENG[1])
    audit = AuditLog(tmp_path / "audit.jsonl")
    station = Station(cell_path(None), str(tmp_path / "viper.db"))
    station.start()
    app = create_app(station, users, audit, cfg)
    try:
        with TestClient(app, base_url="http://127.0.0.1") as client:
            yield client, cfg, audit
    finally:
        app.state.parts_reader.close()
        station.close()


def _login(client, who):
    assert client.post("/api/login", json={"user": who[0], "password": who[1]}).status_code == 200


def test_an_operator_gets_no_engineer_action(eng):
    client, cfg, audit = eng
    _login(client, OP)
    r = client.get("/api/plans/stepped_block.yaml/preview")
    assert r.status_code == 403 and "engineer" in r.json()["message"]
    r = client.post("/api/recipes", json={"name": "new.yaml", "text": GOOD})
    assert r.status_code == 403 and not (cfg / "recipes" / "new.yaml").exists()
    assert [(e["action"], e["outcome"], e["user"]) for e in audit.entries()[1:]] == \
        [("plan preview", "refused", OP[0]), ("upload", "refused", OP[0])]
    client.cookies.clear()
    assert client.get("/api/plans/stepped_block.yaml/preview").status_code == 401


def test_the_preview_is_the_plan_files_prediction(eng):
    client, cfg, audit = eng
    _login(client, ENG)
    p = client.get("/api/plans/stepped_block.yaml/preview").json()
    doc = yaml.safe_load((cfg / "plans" / "stepped_block.yaml").read_text())
    cap = doc["model"]["capability"]
    assert p["plan_digest"] == doc["plan_digest"] and p["settings"] == len(doc["settings"]) == 3
    assert [e["name"] for e in p["entities"]] == sorted(doc["entities"])
    for e in p["entities"]:
        c = cap["entities"][e["name"]]
        assert e["setting"] == c["setting"] and e["tolerance_mm"] == doc["entities"][e["name"]]["tolerance_mm"]
        for k in ("probability", "u95_mm", "tur", "predicted_cg", "false_reject_rate", "false_accept_rate"):
            assert e[k] == pytest.approx(c[k], rel=1e-12), (e["name"], k)
        assert e["tur"] == pytest.approx(e["tolerance_mm"] / e["u95_mm"], rel=1e-9)   # TUR = tol / U95
    assert p["part"]["false_reject_rate"] == pytest.approx(cap["false_reject_rate"]) and p["certified"] is False
    assert client.get("/api/plans/nothere.yaml/preview").status_code == 422
    bad = (cfg / "plans" / "stepped_block.yaml").read_text().replace("focus_counts: 959", "focus_counts: 958")
    (cfg / "plans" / "tampered.yaml").write_text(bad)
    r = client.get("/api/plans/tampered.yaml/preview")
    assert r.status_code == 422 and [q["field"] for q in r.json()["problems"]] == ["plan_digest"]


def test_a_bad_upload_names_every_problem_and_saves_nothing(eng):
    client, cfg, audit = eng
    _login(client, ENG)
    bad = GOOD.replace("probability_threshold: 0.95", "probability_threshold: 0.4") \
              .replace("nominal_mm: 150.0, tolerance_mm: 0.4}", "nominal_mm: 150.0, tolerance_mm: -0.4}", 1)
    r = client.post("/api/recipes", json={"name": "bad_block.yaml", "text": bad})
    assert r.status_code == 422, r.text
    probs = r.json()["problems"]
    fields = {q["field"] for q in probs}
    assert {"requirements.probability_threshold", "entities[0] (e1).tolerance_mm"} <= fields, probs
    assert all(q["file"] == str(cfg / "recipes" / "bad_block.yaml") for q in probs)
    assert all(".upload-" not in q["reason"] for q in probs)
    assert sorted(p.name for p in (cfg / "recipes").iterdir()) == ["stepped_block.yaml"]   # nothing saved or left
    r = client.post("/api/recipes", json={"name": "mesh.yaml", "text": GOOD.replace("stepped_block.stl", "gone.stl")})
    assert r.status_code == 422 and r.json()["problems"][0]["field"].startswith("part"), r.json()
    for name in ("../escape.yaml", "x.txt", ".hidden.yaml"):
        r = client.post("/api/recipes", json={"name": name, "text": GOOD})
        assert r.status_code == 422 and r.json()["problems"][0]["field"] == "name"
    assert not (cfg / "escape.yaml").exists()
    assert audit.entries()[-1]["outcome"] == "refused" and audit.entries()[-1]["action"] == "upload"


def test_a_valid_upload_is_saved_offered_and_never_replaces(eng):
    client, cfg, audit = eng
    _login(client, ENG)
    text = GOOD.replace("name: stepped_block", "name: stepped_block_b")
    r = client.post("/api/recipes", json={"name": "stepped_block_b.yaml", "text": text})
    assert r.status_code == 201 and r.json()["name"] == "stepped_block_b" and len(r.json()["entities"]) == 7
    assert (cfg / "recipes" / "stepped_block_b.yaml").read_text() == text
    assert client.get("/api/choices").json()["recipes"] == ["stepped_block.yaml", "stepped_block_b.yaml"]
    r = client.post("/api/recipes", json={"name": "stepped_block.yaml", "text": text})
    assert r.status_code == 409 and (cfg / "recipes" / "stepped_block.yaml").read_text() == GOOD
    assert [(e["action"], e["outcome"], e.get("recipe")) for e in audit.entries()[1:]] == \
        [("upload", "accepted", "stepped_block_b.yaml"), ("upload", "refused", "stepped_block.yaml")]


def test_the_runs_capability_with_its_sample_sizes(tmp_path):
    """Cp/Cpk over production and Cg/Cgk of a part id measured 12 times, from parts recorded
    under the station's run id (and one of another run, left out), against numpy."""
    import numpy as np

    from controller.sequencer.result_codes import ResultCode as RC
    from controller.store import MeasurementRecord, ResultsStore

    users = Users(tmp_path / "users.json")
    users.add(*ENG[:1], "engineer", ENG[1])
    users.add(*OP[:1], "operator", OP[1])
    station = Station(cell_path(None), str(tmp_path / "viper.db"))
    rng = np.random.default_rng(7)
    prod = 10.0 + 0.01 * rng.standard_normal(30)
    master = 10.002 + 0.004 * rng.standard_normal(12)
    with ResultsStore(tmp_path / "viper.db", image_policy="none") as store:
        for run, pid, x in ([(station.run_id, f"P{i}", v) for i, v in enumerate(prod)]
                            + [(station.run_id, "M1", v) for v in master] + [("another-run", "X", 12.0)]):
            row = store.begin_part(pid, recipe_digest="r", plan_digest="p", run_id=run)
            store.finalise_part(row, verdict="pass", code=RC.OK, reason="", measurements=[MeasurementRecord(
                entity="w", setting_index=0, attempt=0, ok=True, length_px=1000.0, length_mm=float(x), quality={},
                p_conform=0.99, decision="accept", nominal_mm=10.0, tolerance_mm=0.05, threshold=0.95,
                planned_mean_mm=0.0, planned_sd_mm=0.004, final=True, final_decision="accept")])
    station.start()
    app = create_app(station, users, AuditLog(tmp_path / "audit.jsonl"), ROOT / "config")
    try:
        with TestClient(app, base_url="http://127.0.0.1") as client:
            _login(client, OP)
            assert client.get("/api/capability").status_code == 403
            _login(client, ENG)
            cap = client.get("/api/capability").json()
    finally:
        app.state.parts_reader.close()
        station.close()
    assert cap["parts"] == 42 and cap["yield"] == 1.0
    (w,) = cap["entities"]
    s = float(np.std(prod, ddof=1))
    assert w["production"]["n"] == 30 and w["production"]["warning"] == ""
    assert w["production"]["cp"] == pytest.approx(0.1 / (6 * s), rel=1e-9)
    assert w["production"]["cpk"] == pytest.approx(min(10.05 - prod.mean(), prod.mean() - 9.95) / (3 * s), rel=1e-9)
    (g,) = w["type1"]
    sm = float(np.std(master, ddof=1))
    assert g["part_id"] == "M1" and g["n"] == 12 and "n 12 < 25" in g["warning"]
    assert g["cg"] == pytest.approx(0.2 * 0.1 / (6 * sm), rel=1e-9)
    assert g["cgk"] == pytest.approx((0.1 * 0.1 - abs(master.mean() - 10.0)) / (3 * sm), rel=1e-9)
    assert w["n"] == 42 and isinstance(w["drift_flag"], bool)
