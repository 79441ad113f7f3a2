"""The cycle's document stream (controller/sequencer/documents.py): a plan runs with no store
attached, the documents' order and content, the store as the stream's recorder (durable
before the PLC is told), subscribers that fail. FAKE devices (tests/unit/test_cycle_fakes.py)."""
from __future__ import annotations

import pytest

from controller.sequencer.cycle import CycleConfig, run_parts
from controller.sequencer.documents import Collector, Dispatcher, Refused
from controller.sequencer.outcome import PartOutcome
from controller.sequencer.packml import State
from controller.sequencer.result_codes import ResultCode as RC
from controller.plan_model import Plan
from controller.store import ResultsStore, StoreError
from test_cycle_fakes import FakeCell, FakeMeasure, make_parts, make_plan_dict

CFG = CycleConfig(part_timeout_s=0.2, ack_timeout_s=0.2, max_remeasure=2)
N = 4


def parts():
    """Part 3 is out of tolerance (width 0.05 mm long); the others nominal."""
    return make_parts(N, lambda k: {"width": 25.05 if k == 2 else 25.0, "height": 12.0})


def run(rng, store=None, docs=None, n=N):
    cell = FakeCell(parts(), rng)
    plan = Plan.from_dict(make_plan_dict())
    s = run_parts(cell, plan, "sha256:recipe-a", store, FakeMeasure(cell, rng), n, config=CFG, docs=docs)
    return cell, s


def by_part(docs):
    """The documents of each part, in order (a part's documents name its start)."""
    out: list[list[dict]] = []
    for d in docs:
        if d["type"] == "start":
            out.append([d])
        else:
            assert d["start"] == out[-1][0]["uid"], d
            out[-1].append(d)
    return out


def test_a_plan_runs_with_no_store_and_the_plc_gets_every_verdict(rng):
    rec = Collector()
    docs = Dispatcher()
    docs.subscribe(rec)
    cell, s = run(rng, docs=docs)
    assert s.ended_by == "done" and s.state is State.COMPLETE and s.recovered == []
    assert [o.verdict for o in s.outcomes] == ["pass", "pass", "reject", "pass"]
    assert s.outcomes[2].code is RC.REJECT_OUT_OF_TOLERANCE
    # the PLC got every verdict, each under the dispatcher's inspection ids 1..N
    assert [(t["part_id"], t["pass_"], t["result_code"]) for t in cell.plc.told] == \
        [(o_id, int(o.verdict == "pass"), int(o.code)) for o_id, o in zip(range(1, N + 1), s.outcomes)]
    assert cell.plc.told_ids == [(k, k) for k in range(1, N + 1)]
    assert [o.inspection_id for o in s.outcomes] == list(range(1, N + 1))
    groups = by_part(rec.docs)
    assert len(groups) == N and docs.errors == [] and docs.emitted == len(rec.docs)
    for k, (g, out) in enumerate(zip(groups, s.outcomes), 1):
        kinds = [d["type"] for d in g]
        # start, then per acquisition a descriptor and its looks, the decision, what the PLC was told, stop
        assert kinds[0] == "start" and kinds[-4:] == ["decision", "report", "report", "stop"], kinds
        looks = kinds[1:-4]
        assert looks[0] == "descriptor" and set(looks) == {"descriptor", "event"}
        start, decision, told, acked, stop = g[0], g[-4], g[-3], g[-2], g[-1]
        assert start["part_id"] == str(k) and start["inspection_id"] == k and start["reason"] is None
        assert start["plan_digest"] and start["recipe_digest"] == "sha256:recipe-a"
        assert start["entities"] == ["width", "height"] and start["settings"] == 2
        for d in g:
            assert isinstance(d["uid"], str) and len(d["uid"]) == 32 and d["time"] > 0 and "refused" not in d
        events = [d for d in g if d["type"] == "event"]
        descs = {d["uid"]: d for d in g if d["type"] == "descriptor"}
        assert [e["seq_num"] for e in events] == list(range(1, len(events) + 1))
        for e in events:                 # every look names the acquisition it was made from
            desc = descs[e["descriptor"]]
            assert e["data"]["frame_key"] == desc["frame_key"] == (desc["setting_index"], desc["attempt"])
            assert desc["frame"] is not None and desc["mode"] is None
        # the decision: the verdict and which looks decided (every entity exactly one final look)
        assert (decision["verdict"], decision["code"], decision["code_name"]) == \
            (out.verdict, int(out.code), out.code.name) and decision["inspection_id"] == k
        finals = dict(decision["final"])
        assert sorted(events[i - 1]["data"]["entity"] for i in finals) == ["height", "width"]
        assert set(finals.values()) <= {"accept", "reject"}
        assert (told["acked"], acked["acked"]) == (False, True)
        assert told["verdict"] == acked["verdict"] == out.verdict and told["part_id"] == str(k)
        # the stop carries the outcome; the live line is the summary's
        assert stop["exit_status"] == "success" and stop["fault"] is None and stop["plc_acked"] is True
        assert PartOutcome.from_stop(stop).line() == out.line()


def test_inspection_ids_continue_from_the_dispatchers_counter_across_runs(rng):
    docs = Dispatcher(first_inspection_id=41)
    cell, s = run(rng, docs=docs, n=2)
    assert [o.inspection_id for o in s.outcomes] == [41, 42]
    cell2 = FakeCell(parts(), rng)
    s2 = run_parts(cell2, Plan.from_dict(make_plan_dict()), None, None, FakeMeasure(cell2, rng), 1,
                   config=CFG, docs=docs)
    assert [o.inspection_id for o in s2.outcomes] == [43] and cell2.plc.told_ids == [(1, 43)]
    with pytest.raises(ValueError, match="first_inspection_id"):
        Dispatcher(first_inspection_id=0)


def test_the_store_records_the_stream_and_the_verdict_is_durable_before_result_valid(rng, tmp_path):
    store = ResultsStore(tmp_path / "r.db", image_policy="all")
    rec = Collector()
    docs = Dispatcher()
    docs.subscribe(rec)
    cell = FakeCell(parts(), rng)
    seen_at_result_valid = []
    write = cell.plc.write

    def checked_write(signal, value):    # what the store holds when the PLC sees result_valid rise
        if signal == "result_valid" and value:
            row = store.part(cell.plc.sig["inspection_id"])
            seen_at_result_valid.append((row["state"], row["verdict"], row["plc_verdict"], row["plc_acked"]))
        write(signal, value)

    cell.plc.write = checked_write
    s = run_parts(cell, Plan.from_dict(make_plan_dict()), "sha256:recipe-a", store, FakeMeasure(cell, rng), N,
                  config=CFG, docs=docs)
    assert s.ended_by == "done"
    verdicts = [o.verdict for o in s.outcomes]
    assert seen_at_result_valid == [("done", v, v, 0) for v in verdicts]
    rows = store.parts()
    groups = by_part(rec.docs)
    assert [r["id"] for r in rows] == [g[0]["inspection_id"] for g in groups] == [o.row for o in s.outcomes]
    for row, g in zip(rows, groups):
        events = [d for d in g if d["type"] == "event"]
        finals = dict(next(d for d in g if d["type"] == "decision")["final"])
        ms = store.measurements(part_row=row["id"])
        assert len(ms) == len(events) and row["plc_acked"] == 1 and row["started_at"] == g[0]["started_at"]
        for m, e in zip(ms, events):     # each measurement row is its event, finals as the decision says
            data = e["data"]
            assert (m["entity"], m["setting_index"], m["attempt"], m["length_mm"], m["decision"]) == \
                (data["entity"], data["setting_index"], data["attempt"], data["length_mm"], data["decision"])
            assert (m["final"], m["final_decision"]) == ((1, finals[e["seq_num"]]) if e["seq_num"] in finals
                                                         else (0, None))
            assert m["image_ref"]        # policy all: every looked-at frame is kept
    store.close()


def test_a_store_that_refuses_the_verdict_faults_the_part_and_the_plc_gets_a_reject(rng, tmp_path, monkeypatch):
    store = ResultsStore(tmp_path / "r.db")
    rec = Collector()
    docs = Dispatcher()
    docs.subscribe(rec)

    def refuse(*a, **k):
        raise StoreError("disk full (test)")

    monkeypatch.setattr(store, "finalise_part", refuse)
    cell, s = run(rng, store=store, docs=docs)
    (o,) = s.outcomes
    assert o.code is RC.FAULT_STORE and o.verdict == "reject" and s.ended_by == "fault"
    # the measured pass was never durable: the PLC is told a reject FAULT_STORE, never the pass
    assert [(t["pass_"], t["result_code"]) for t in cell.plc.told] == [(0, int(RC.FAULT_STORE))]
    decision = rec.of("decision")[0]
    assert "disk full" in decision["refused"] and rec.of("stop")[0]["code_name"] == "FAULT_STORE"
    assert store.parts()[0]["state"] == "in_progress"  # the next run rejects it ABORTED_RESTART
    store.close()


def test_a_failing_subscriber_does_not_fault_the_part(rng):
    docs = Dispatcher()

    def broken(doc):
        raise RuntimeError("display gone")

    token = docs.subscribe(broken)
    cell, s = run(rng, docs=docs, n=2)
    assert s.ended_by == "done" and len(cell.plc.told) == 2
    assert docs.errors and all(str(e) == "display gone" for _, e in docs.errors)
    docs.unsubscribe(token)
    docs.unsubscribe(token)                           # unknown token: no-op
    n = len(docs.errors)
    docs.emit("stop", None, note="")
    assert len(docs.errors) == n


def test_dispatcher_refuses_bad_input_and_passes_on_a_refused_document():
    docs = Dispatcher()
    with pytest.raises(ValueError, match="unknown document type 'evnt'"):
        docs.emit("evnt")
    with pytest.raises(TypeError, match="not callable"):
        docs.subscribe("print")                       # type: ignore[arg-type]

    class Bad:
        def __call__(self, doc):
            return "row 7" if doc["type"] == "start" else None

        def history(self, part_id):
            return []

    rec = Collector()
    d2 = Dispatcher(Bad())
    d2.subscribe(rec)
    with pytest.raises(Refused, match="not an inspection id") as e:
        d2.emit("start", part_id="1")
    assert e.value.doc is rec.docs[0] and rec.docs[0]["inspection_id"] == 0 and "refused" in rec.docs[0]


def test_viper_runs_live_lines_come_from_the_stream_as_documents_arrive(rng):
    from controller.cli.run import LiveLines

    lines: list[str] = []
    docs = Dispatcher()
    live = LiveLines(3, looks=True, say=lines.append)
    rec = Collector()
    docs.subscribe(live)
    docs.subscribe(rec)
    looks_before_stop = []
    docs.subscribe(lambda d: looks_before_stop.append(len(lines)) if d["type"] == "stop" else None)
    cell, s = run(rng, docs=docs, n=3)
    part_lines = [ln for ln in lines if ln.startswith("[")]
    assert [ln.split("  (")[0] for ln in part_lines] == [f"[{k:>3}/3] {o.line()}".split("  (")[0]
                                                         for k, o in enumerate(s.outcomes, 1)]
    for k, (ln, o) in enumerate(zip(part_lines, s.outcomes), 1):
        assert f"{o.line()}  ({k}/3, " in ln and (f"  reason: {o.reason}" in ln) == (o.verdict != "pass")
        assert ("left)" in ln) == (k < 3)              # the time left, until the last part
    look_lines = [ln for ln in lines if not ln.startswith("[")]
    assert len(look_lines) == len(rec.of("event"))
    assert look_lines[0].split()[:5] == ["width", "setting", "0", "look", "1:"] and " mm  P=" in look_lines[0]
    # each part's line is printed when its stop arrives, after its looks, before the next part's
    first_stop = looks_before_stop[0]
    assert lines[first_stop - 1].startswith("[  1/3]") and not lines[first_stop - 2].startswith("[")


def test_viper_runs_live_line_says_why_a_part_was_rejected():
    """A rejected part's live line carries its reason (the measurement's failure reason), not
    just ``(reject: failed)``; a pass carries none."""
    from controller.cli.run import LiveLines
    from controller.sequencer.outcome import EntityResult, PartOutcome
    from controller.sequencer.result_codes import ResultCode

    why = "floor_front: measurement failed (no adjacent edge found for a corner; not re-measured at the view it failed at)"
    failed = PartOutcome(7, "1001", "reject", ResultCode.REJECT_MEASUREMENT_FAILED, why,
                         {"floor_front": EntityResult("floor_front", "reject", float("nan"), float("nan"), 1,
                                                      "failed")}, 1.5, 2, True)
    good = PartOutcome(8, "1002", "pass", ResultCode.OK, "",
                       {"floor_front": EntityResult("floor_front", "accept", 0.999, 60.01, 1)}, 1.2, 2, True)
    lines: list[str] = []
    t = iter([100.0, 130.0, 150.0])
    live = LiveLines(2, say=lines.append, clock=lambda: next(t))
    live({"type": "start"})
    for o in (failed, good):
        live({"type": "stop", **o.document_fields()})
    assert "(reject: failed)" in lines[0] and lines[0].endswith("  reason: " + why)
    assert "(1/2, 0:30 elapsed, ~0:30 left)" in lines[0] and lines[1].endswith("(2/2, 0:50 elapsed)")
    assert "\n" not in lines[0] and "reason" not in lines[1]
