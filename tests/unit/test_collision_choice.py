"""The view choice that knows the arm (planner/collision/choice.py, planner/coverage.py
_choose; issue 20): a cover's setting every IK branch of which collides is replaced by the next
best collision-free cover, and the plan built on it passes the motion check."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml

from planner.collision import CollisionSpec, FixtureBox, build_model
from planner.collision.choice import ArmScreen, collision_reason, free_cover
from planner.collision.motion import MotionRefused, check_setting
from planner.geometry import matrix_from_pose6
from planner.kinematics import Arm
from planner.set_cover import minimum_cover
from planner.tour import cycle_edges, order_avoiding, tour_length

ROOT = Path(__file__).resolve().parents[2]
TCP_T_CAM = matrix_from_pose6([0, 0, 60, 0, 0, 0])
BODY = (60.0, 60.0, 110.0)
BLOCKED = matrix_from_pose6([450, -250, 300, 0, np.pi, 0])     # the camera inside the block below
FREE = matrix_from_pose6([300, -450, 350, 0, np.pi, 0])


def blocked_model():
    """A 200 mm block around the camera at BLOCKED: every IK branch puts the camera (rigid on
    the flange) inside it."""
    cam = (BLOCKED @ TCP_T_CAM)[:3, 3]
    box = FixtureBox("block", (200.0, 200.0, 200.0), matrix_from_pose6([*cam, 0, 0, 0]))
    return build_model(CollisionSpec(clearance_mm=5.0, fixtures=(box,)), Arm(), TCP_T_CAM, BODY, np.eye(4), None)


def test_the_covers_first_choice_collides_and_the_re_choice_is_the_collision_free_alternative():
    """Candidate 0 measures both entities best but its every IK branch hits the block: the plain
    cover takes it (and the old planner then refused the plan); the arm-aware cover takes the
    best free one, candidate 2 (P 0.99 over candidate 1's 0.97), and says why 0 was refused."""
    m = blocked_model()
    poses = [BLOCKED, FREE, FREE @ matrix_from_pose6([0, 0, 0, 0, 0, 0.4])]
    C = np.ones((3, 2), bool)
    P = np.array([[1.0, 1.0], [0.97, 0.97], [0.99, 0.99]])
    plain = minimum_cover(C, P)
    assert list(plain.chosen) == [0]
    with pytest.raises(MotionRefused, match="every IK branch collides.*camera / block"):
        check_setting(m, 0, poses[0])
    screen = ArmScreen(m, lambda i: poses[i])
    cover, Cf = free_cover(C, P, None, screen)
    assert list(cover.chosen) == [2] and cover.worst_probability == pytest.approx(0.99)
    assert screen.refused == [0] and "camera / block" in (screen.why[0] or "")
    assert not Cf[0].any() and Cf[1:].all()
    # an entity only the refused candidate measures: unmeasured, with the arm's reason
    C2 = np.array([[True, True], [True, False], [True, False]])
    cover2, Cf2 = free_cover(C2, P, None, screen)
    assert list(cover2.uncovered) == [1] and list(cover2.chosen) == [2]
    why = collision_reason(screen, C2, P, 1)
    assert why is not None and "refused by the arm's collision check" in why and "camera / block" in why
    assert collision_reason(screen, C2, P, 0) is None


def test_order_avoiding_skips_forbidden_moves_and_tried_orders():
    """The cheapest closed tour avoiding a forbidden directed move, checked by enumeration: the
    sequencer's moves are home -> first, each to the next and the last -> first."""
    rng = np.random.default_rng(3)
    X = rng.uniform(0, 1, (5, 2))
    D = np.linalg.norm(X[:, None] - X[None], axis=-1)
    best = order_avoiding(D, set())
    assert best is not None and best[0] == 0
    bad = {cycle_edges(best)[1]}
    nxt = order_avoiding(D, bad, [tuple(best[1:])])
    assert nxt is not None and not bad & set(cycle_edges(nxt))
    from itertools import permutations
    ok = [tour_length(D, (0, *p)) for p in permutations(range(1, 5))
          if not bad & set(cycle_edges((0, *p))) and p != tuple(best[1:])]
    assert tour_length(D, nxt) == pytest.approx(min(ok))
    every = {(a, b) for a in range(5) for b in range(1, 5) if a != b}
    assert order_avoiding(D, every) is None


@pytest.fixture(scope="module")
def blocked_stepped_cell():
    """sim_motion.yaml with a bracket where the stepped block's plan (config/plans/sim_motion/)
    puts the camera for e4, e6 and e7 (its setting 2, a low side view): every IK branch there
    hits it."""
    from controller.plan_checks import cell_kinematics
    from drivers.cell_config import check_cell_config_dict

    raw = yaml.safe_load((ROOT / "config" / "cells" / "sim_motion.yaml").read_text())
    plan = yaml.safe_load((ROOT / "config" / "plans" / "sim_motion" / "stepped_block.yaml").read_text())
    T = np.asarray(plan["settings"][2]["base_T_tcp"], float)
    cam = (T @ np.asarray(plan["tcp_T_cam"], float))[:3, 3]
    centre = 0.5 * (cam + T[:3, 3])
    raw["collision"]["fixtures"] = [{"name": "bracket", "size_mm": [160.0, 200.0, 160.0],
                                     "pose": [*map(float, centre), 0.0, 0.0, 0.0]}]
    cfg, errors = check_cell_config_dict(raw, "blocked.yaml")
    assert not errors and cfg is not None
    return cell_kinematics(cfg), cfg.lens.calibration.as_tables(), T


def test_a_plan_whose_first_choice_hits_a_bracket_is_re_chosen_collision_free(blocked_stepped_cell):
    """The stepped block with a bracket at its first choice's setting for e4/e6/e7: the plan
    is complete, every setting and move collision-free, none at the blocked pose, and the
    record says what the arm refused. (Before the arm-aware choice: MotionRefused, setting 2.)"""
    from controller.recipe import load_recipe
    from planner.coverage import plan_recipe

    cell, tables, blocked = blocked_stepped_cell
    recipe = load_recipe(str(ROOT / "config" / "recipes" / "stepped_block.yaml"))
    plan = plan_recipe(recipe, cell=cell, lens_tables=tables)
    assert plan.complete and not plan.unmeasured
    motion = plan.motion
    assert motion is not None and motion["view_choice"]["settings_refused"] >= 1
    for s in plan.settings:
        assert np.linalg.norm(s.base_T_tcp[:3, 3] - blocked[:3, 3]) > 100.0
    assert all(mv["min_clearance_mm"] > 5.0 for mv in motion["moves"])
    assert {e.name for s in plan.settings for e in s.entities} == {e.name for e in recipe.entities}


def test_a_cover_whose_move_no_via_point_saves_is_replaced_by_the_next_cover(monkeypatch):
    """Two settings either side of a post (test_collision.post_cell: the forearm passes
    through it on the straight move A -> B), via-points switched off: every order of the best
    cover {A, B} is refused (A -> B and B -> A both cross the post), so the cover is excluded
    and the next, {A, C} (C measures entity 1 at a lower P), is planned, its moves clear. With
    C refused too, the refusal names each cover's move and pair."""
    import planner.collision.motion as motion
    from planner.collision.choice import choose
    from test_collision import A as PA, B as PB, post_cell

    monkeypatch.setattr(motion, "via_candidates", lambda *a, **k: iter(()))
    m, _ = post_cell()
    home = matrix_from_pose6([450, -450, 450, 0, np.pi, 0])
    poses = [PA, PB, matrix_from_pose6([650, -450, 300, 0, np.pi, 0])]
    C = np.array([[True, False], [False, True], [False, True]])
    P = np.array([[1.0, 0.0], [0.0, 1.0], [0.0, 0.97]])
    screen = ArmScreen(m, lambda i: poses[i])
    calls: list = []

    def first_order(chosen):
        X = np.array([home[:3, 3]] + [poses[r][:3, 3] for r in chosen])
        D = np.linalg.norm(X[:, None] - X[None], axis=-1)
        return list(chosen), tour_length(D, range(len(X))), D

    def attempt(cover, order):
        calls.append(tuple(order))
        try:
            return motion.check_motion(m, [poses[r] for r in order], home, None, 0)[1]
        except MotionRefused as exc:
            a, b = exc.move
            raise MotionRefused(str(exc), move=(a if a == "home" else order[a], order[b])) from None

    got = choose(C, P, None, screen, first_order, attempt)
    assert list(got.cover.chosen) == [0, 2] and calls[-1] in ((0, 2), (2, 0))
    assert {(0, 1), (1, 0)} & set(calls)                       # the best cover was tried first
    assert [c for c, _ in got.log] == [[0, 1]] and "forearm / post" in got.log[0][1][0]
    assert all(mv.min_clearance_mm > 5.0 for mv in got.result)
    with pytest.raises(MotionRefused, match=r"no cover's moves are collision-free.*forearm / post"):
        choose(C[:2], P[:2], None, ArmScreen(m, lambda i: poses[i]), first_order, attempt)
