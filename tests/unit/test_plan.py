"""The whole plan: claims re-checked by an independent Monte Carlo, file round trip and the
sequencer's loader, determinism with a seed, infeasible recipes reported (not dropped)."""
import numpy as np
import pytest

from planner.error_model import models as error_models
from planner.camera import seed_camera
from planner.coverage import plan_recipe
from planner.kinematics import cell_kinematics_from_config
from planner.model import Entity, MeasurementNoise, PlannerOptions, PoseError, Recipe, Requirements

BOX_V = np.array([[0, 0, 0], [200, 0, 0], [200, 150, 0], [0, 150, 0],
                  [0, 0, 100], [200, 0, 100], [200, 150, 100], [0, 150, 100]], float)
BOX_F = np.array([[0, 2, 1], [0, 3, 2], [4, 5, 6], [4, 6, 7], [0, 1, 5], [0, 5, 4], [1, 2, 6], [1, 6, 5],
                  [2, 3, 7], [2, 7, 6], [3, 0, 4], [3, 4, 7]])


def box_recipe(rot_var=2e-5, threshold=0.95, extra_entities=(), vertices=BOX_V, faces=BOX_F, name="box"):
    ents = [Entity("top_front", np.array([0, 0, 100.0]), np.array([200, 0, 100.0]), 200.0, 0.5),
            Entity("top_left", np.array([0, 0, 100.0]), np.array([0, 150, 100.0]), 150.0, 0.5),
            Entity("side_height", np.array([200, 0, 0.0]), np.array([200, 0, 100.0]), 100.0, 0.5)]
    ents += list(extra_entities)
    return Recipe(name=name, entities=tuple(ents), camera=seed_camera(),
                  pose_error=PoseError((0.03, 0.03, 0.03), (rot_var,) * 3),
                  requirements=Requirements(0.98, threshold, 1.0, basis="relative"),
                  planner=PlannerOptions("default", MeasurementNoise(), "min_probability", "default", 0),
                  mesh_vertices=vertices, mesh_faces=faces, source="test", digest="sha256:test-" + name)


@pytest.fixture(scope="module")
def box_plan():
    return plan_recipe(box_recipe(), n_directions=24)


def test_plan_complete_and_claims_hold_under_monte_carlo(box_plan):
    r = box_recipe()
    plan = box_plan
    assert plan.complete and 1 <= len(plan.settings) <= 3
    names = {e.name for s in plan.settings for e in s.entities}
    assert names == {"top_front", "top_left", "side_height"}
    A, B = r.endpoints
    idx = {e.name: i for i, e in enumerate(r.entities)}
    for s in plan.settings:
        S = [idx[e.name] for e in s.entities]
        mc = error_models.evaluate(s.cam_T_part[None], A[S], B[S], r.camera, r.pose_error,
                                   r.planner.measurement_noise, 0.98, model="montecarlo", rng=3, samples=40_000)
        se = mc.extra["probability_se"][0]
        for q, e in enumerate(s.entities):
            assert e.probability >= 0.95
            assert mc.probability[0, q] >= 0.95 - 4 * se[q] - 1e-3, (e.name, mc.probability[0, q])
            assert abs(mc.probability[0, q] - e.probability) < 4 * se[q] + 0.01


def test_plan_file_round_trip(box_plan, tmp_path):
    """The planner writes, the one loader (controller.plan_model) reads: same content digest,
    same settings, camera poses and error models, from YAML, JSON and in memory."""
    from controller.plan_model import Plan as SeqPlan
    want = box_plan.to_dict()
    for name in ("plan.yaml", "plan.json"):
        p = tmp_path / name
        box_plan.dump(p)
        q = SeqPlan.load(p, motion=False)          # the box plan has no cell: no flange poses
        assert q.stated_digest and q.plan_digest == q.content_digest() == want["plan_digest"]
        assert q.to_dict() == SeqPlan.from_dict(want, motion=False).to_dict()
        for s, t in zip(q.settings, box_plan.settings):
            assert s.index == t.index and list(s.entities) == [e.name for e in t.entities]
            np.testing.assert_array_equal(s.cam_T_part, t.cam_T_part)
            assert (s.image_distance_mm, s.focus_distance_mm) == (t.image_distance_mm, t.focus_distance_mm)
            for e in t.entities:
                assert s.entities[e.name].error.sd_mm == pytest.approx(e.sd_mm * e.object_per_image, rel=1e-12)
                assert s.entities[e.name].p_planned == e.probability


def test_same_inputs_and_seed_give_the_same_plan(box_plan):
    again = plan_recipe(box_recipe(), n_directions=24)
    assert again.to_dict() == box_plan.to_dict()


def test_plan_with_cell_loads_into_the_sequencer(tmp_path):
    from controller.plan_model import Plan as SeqPlan
    cell = cell_kinematics_from_config(home_pose=(-130, -490, 480, 0, 3.14159, 0), tcp_T_cam=(0, 0, 60, 0, 0, 0),
                                       base_T_part=(-230, -560, 0, 0, 0, 0), camera_body_mm=(60, 60, 110))
    lens = {"focus": [[0, 250.0], [400, 320.0], [800, 450.0], [1200, 800.0], [1520, 3000.0]],
            "aperture": [[0, 2.8], [32, 8.0], [48, 16.0], [64, 32.0]]}
    r = box_recipe(name="box_cell")
    plan = plan_recipe(r, cell=cell, lens_tables=lens, n_directions=24)
    assert plan.complete
    for s in plan.settings:
        assert s.joints_rad is not None and s.focus_counts is not None and s.aperture_step is not None
        # the flange pose puts the camera where planned
        from planner.kinematics import forward
        assert np.allclose(forward(s.joints_rad), s.base_T_tcp, atol=1e-6)
        assert np.allclose(cell.cam_T_part_from_base_T_tcp(s.base_T_tcp), s.cam_T_part, atol=1e-9)
    p = tmp_path / "plan.yaml"
    plan.dump(p)
    seq = SeqPlan.load(p)
    assert len(seq.settings) == len(plan.settings)
    assert seq.plan_digest == seq.content_digest()
    assert seq.recipe_digest == r.digest


def test_infeasible_threshold_is_reported_with_binding_probability():
    plan = plan_recipe(box_recipe(rot_var=0.03, threshold=0.9999, name="hopeless"), n_directions=12,
                       groups="none")
    assert not plan.complete
    un = {u.name: u for u in plan.unmeasured}
    assert set(un) == {"top_front", "top_left", "side_height"}
    for u in un.values():
        assert u.binding == "probability" and u.best_probability < 0.9999 and "threshold" in u.reason


def test_hidden_entity_is_reported_not_dropped():
    # a small closed cavity inside the box (inward-facing faces): an edge on it is hidden from outside
    c = np.array([[90, 65, 40], [110, 65, 40], [110, 85, 40], [90, 85, 40],
                  [90, 65, 60], [110, 65, 60], [110, 85, 60], [90, 85, 60]], float)
    V = np.concatenate([BOX_V, c])
    F = np.concatenate([BOX_F, BOX_F[:, ::-1] + 8])
    hidden = Entity("hidden", np.array([90, 65, 60.0]), np.array([110, 65, 60.0]), 20.0, 0.2)
    plan = plan_recipe(box_recipe(extra_entities=[hidden], vertices=V, faces=F, name="cavity"),
                       n_directions=12, groups="none")
    assert not plan.complete
    assert [u.name for u in plan.unmeasured] == ["hidden"]
    assert plan.unmeasured[0].binding in ("visibility", "focus", "resolution", "sensor")
    assert {e.name for s in plan.settings for e in s.entities} == {"top_front", "top_left", "side_height"}


@pytest.mark.parametrize("objective,model", [("sum_probability", "default"), ("total_mse", "paper")])
def test_recipe_objectives_plan(objective, model, monkeypatch):
    """Each objective plans; with total_mse the plan's summed MSE is the least among the covers
    of its size and worst P (enumerated over the candidates here; issue 19: ties on P were
    broken arbitrarily, 7.5e-5 mm^2 where 6.2e-5 was on offer)."""
    import dataclasses
    from planner import coverage
    seen = {}
    covered = coverage.covered_sets
    monkeypatch.setattr(coverage, "covered_sets", lambda asm, *a: seen.setdefault("c", (asm, covered(asm, *a)))[1])
    r = dataclasses.replace(box_recipe(name=objective),
                            planner=PlannerOptions(model, MeasurementNoise(), objective, "default", 0))
    plan = plan_recipe(r, n_directions=12, groups="none")
    assert plan.complete and plan.model["objective"] == objective and plan.model["error_model"] == model
    assert all(e.probability >= 0.95 for s in plan.settings for e in s.entities)
    if objective == "total_mse":
        asm, C = seen["c"]
        worst = min(e.probability for s in plan.settings for e in s.entities)
        assert len(plan.settings) == 2
        assert sum(e.mse_mm2 for s in plan.settings for e in s.entities) == pytest.approx(
            _least_summed_mse_of_two(C, asm.probability, asm.errors.mse_mm2, worst), rel=1e-9)


def _least_summed_mse_of_two(C, P, mse, worst):
    """Enumeration: over all pairs of candidates that cover every entity with each entity's
    best P >= worst, the least sum over entities of the cheapest MSE at P >= worst."""
    rows = np.flatnonzero(C.any(axis=1))
    C, P, M = C[rows], np.where(C[rows], P[rows], 0.0), mse[rows]
    ok = C & (P >= worst - 1e-12)
    Mok = np.where(ok, M, np.inf)
    pair = np.minimum(Mok[:, None, :], Mok[None, :, :])            # (a, b, k)
    best_p = np.maximum(P[:, None, :], P[None, :, :]).min(-1)
    covers = (C[:, None, :] | C[None, :, :]).all(-1) & (best_p >= worst - 1e-12)
    return float(np.min(np.where(covers, pair.sum(-1), np.inf)))


def test_sequencer_error_distribution_is_in_object_mm(box_plan):
    """The planner's error is on the sensor; the sequencer decides on object lengths, so the
    plan file scales it by the entity's object length over its image length."""
    from planner.error_model.models import evaluate

    recipe, plan = box_recipe(), box_plan
    d = plan.to_dict()
    for s, sd in zip(plan.settings, d["settings"]):
        for e in s.entities:
            ent = recipe.entity(e.name)
            img = evaluate(s.cam_T_part[None], ent.a[None], ent.b[None], recipe.camera, recipe.pose_error,
                           recipe.planner.measurement_noise, recipe.requirements.accuracy, "paper")
            scale = ent.length_mm / float(img.image_length_mm[0, 0])
            assert e.object_per_image == pytest.approx(scale, rel=1e-9)
            assert sd["entities"][e.name]["sd_mm"] == pytest.approx(e.sd_mm * scale, rel=1e-9)
            assert sd["entities"][e.name]["sd_mm"] > 10 * e.sd_mm      # an object sd, not a sensor sd
