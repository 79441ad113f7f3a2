"""A part's images that cannot be written (a full disk, a folder gone) lose none of its
measurements: the row is recorded a reject (FAULT_STORE, fail safe) with every measurement and
the references of the images written before the failure, and the PLC is told that reject, the
row durable first."""
from __future__ import annotations

import errno

import numpy as np
import pytest

import controller.store.results as results_mod
from controller.plan_model import Plan
from controller.sequencer.cycle import CycleConfig, run_parts
from controller.sequencer.result_codes import ResultCode as RC
from controller.store import MeasurementRecord, ResultsStore, StoreError
from test_cycle_fakes import FakeCell, FakeMeasure, FakePart, make_plan_dict

CFG = CycleConfig(part_timeout_s=0.2, ack_timeout_s=0.2)


def _rec(entity, key):
    return MeasurementRecord(entity=entity, setting_index=key[0], attempt=key[1], ok=True, length_px=500.0,
                             length_mm=10.001, quality={}, p_conform=0.99, decision="accept", nominal_mm=10.0,
                             tolerance_mm=0.01, threshold=0.95, planned_mean_mm=0.0, planned_sd_mm=0.002,
                             final=True, final_decision="accept", frame_key=key)


def _disk_full_after(monkeypatch, n_ok: int):
    """write_pnm succeeds n_ok times, then fails as a full disk does."""
    real, count = results_mod.write_pnm, {"n": 0}

    def write(path, img):
        count["n"] += 1
        if count["n"] > n_ok:
            raise OSError(errno.ENOSPC, "No space left on device", str(path))
        real(path, img)
    monkeypatch.setattr(results_mod, "write_pnm", write)


def test_the_store_keeps_the_measurements_and_rejects(tmp_path, monkeypatch):
    _disk_full_after(monkeypatch, 1)
    img = np.zeros((3, 4), np.uint8)
    with ResultsStore(tmp_path / "r.db", image_policy="all", image_dir=tmp_path / "images") as s:
        row = s.begin_part("1", recipe_digest="r", plan_digest="p", run_id="x")
        with pytest.raises(StoreError, match="cannot save images of part row 1: No space left on device"):
            s.finalise_part(row, verdict="pass", code=RC.OK, reason="", measurements=[
                _rec("w", (0, 0)), _rec("h", (1, 0))], frames={(0, 0): img, (1, 0): img})
        p = s.part(row)
        assert (p["state"], p["verdict"], p["result_name"]) == ("done", "reject", "FAULT_STORE")
        assert "decided pass OK" in p["reason"]
        ms = {m["entity"]: m for m in s.measurements()}
        assert set(ms) == {"w", "h"}
        assert ms["w"]["image_ref"] and (s.image_dir / ms["w"]["image_ref"]).exists()
        assert ms["h"]["image_ref"] is None
        with pytest.raises(StoreError, match="not in progress"):     # finalised once
            s.finalise_part(row, verdict="reject", code=RC.FAULT_STORE, reason="again")


def test_the_cycle_tells_the_recorded_reject(tmp_path, monkeypatch, rng):
    parts = [FakePart(k + 1, {"width": 25.0, "height": 12.0}) for k in range(3)]
    cell = FakeCell(parts, rng)
    plan = Plan.from_dict(make_plan_dict())
    real = results_mod.ResultsStore._save_images

    def save(self, row, verdict, measurements, frames):    # the second part's images hit a full disk
        if row == 2:
            _disk_full_after(monkeypatch, 0)
        out = real(self, row, verdict, measurements, frames)
        monkeypatch.setattr(results_mod, "write_pnm", write_pnm)
        return out
    write_pnm = results_mod.write_pnm
    monkeypatch.setattr(results_mod.ResultsStore, "_save_images", save)
    with ResultsStore(tmp_path / "r.db", image_policy="all", image_dir=tmp_path / "images") as store:
        s = run_parts(cell, plan, "sha256:recipe-a", store, FakeMeasure(cell, rng), 3, config=CFG)
        rows = {r["id"]: r for r in store.parts()}
        meas = store.measurements()
    assert s.outcomes[0].verdict == "pass" and s.outcomes[1].code == RC.FAULT_STORE
    assert s.ended_by != "done"                          # a store fault stops the cell
    r2 = rows[2]
    assert (r2["state"], r2["verdict"], r2["result_name"]) == ("done", "reject", "FAULT_STORE")
    assert (r2["plc_verdict"], r2["plc_result_code"]) == ("reject", int(RC.FAULT_STORE))
    told = cell.plc.told[1]
    assert (told["pass_"], told["fail"], told["result_code"]) == (0, 1, int(RC.FAULT_STORE))
    assert cell.plc.told_ids[1][1] == 2                  # the verdict is the recorded row's
    assert {m["entity"] for m in meas if m["part_row"] == 2} == {"width", "height"}
    assert all(m["image_ref"] is None for m in meas if m["part_row"] == 2)
    assert all(m["image_ref"] for m in meas if m["part_row"] == 1)
