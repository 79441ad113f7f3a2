"""planner/collision/: the cell's collision model (UR link envelopes, camera body, table,
fixtures, part; FCL through trimesh), a move checked along its real path, via-points, and
the plan's record (issue 20)."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml

from common.errors import ConfigError
from drivers.cell_config import check_cell_config_dict
from planner.collision import CollisionSpec, FixtureBox, build_model
from planner.collision.links import frames, link_radii, swept_sphere_mesh
from planner.collision.motion import MotionRefused, check_setting, home_branch, plan_move
from planner.collision.path import check_movej, check_movel, follow_ik, line_pose
from planner.geometry import matrix_from_pose6
from planner.kinematics import Arm, solutions_within_limits

ROOT = Path(__file__).resolve().parents[2]
SIM = ROOT / "config" / "cells" / "sim_motion.yaml"
TCP_T_CAM = matrix_from_pose6([0, 0, 60, 0, 0, 0])
BODY = (60.0, 60.0, 110.0)


def model(*boxes, arm=Arm(), clearance=5.0, part=None):
    return build_model(CollisionSpec(clearance_mm=clearance, fixtures=tuple(boxes)), arm, TCP_T_CAM, BODY,
                       np.eye(4), part)


def dense_clearance(m, poses, q0, step_mm=2.0):
    """Independent of the certified step: the chain of linear moves sampled every ``step_mm``
    of flange travel (IK followed from q0), the smallest sampled distance (mm)."""
    q, best = np.asarray(q0, float), np.inf
    for Ta, Tb in zip(poses[:-1], poses[1:]):
        n = max(2, int(np.linalg.norm(Tb[:3, 3] - Ta[:3, 3]) / step_mm) + 1)
        for s in np.linspace(0, 1, n):
            q = follow_ik(m, line_pose(Ta, Tb, s), q)
            assert q is not None
            best = min(best, m.clearance(q).distance_mm)
    return best


# ------------------------------------------------------------------ geometry vs an independent computation
def test_link_envelope_distance_matches_point_to_capsule_distance():
    """fcl's distance of a link envelope (two spheres' hull: a capsule) to a small ball agrees
    with the closed-form point-to-segment distance minus the radii, to the icosphere's facet depth."""
    import trimesh
    from trimesh.collision import CollisionManager

    A, B, r = np.array([0.0, 0.0, 0.0]), np.array([392.2, 0.0, 0.0]), 52.0
    cap = CollisionManager()
    cap.add_object("link", swept_sphere_mesh(np.array([A, B]), r))
    rng = np.random.default_rng(1)
    ball_r = 2.0
    for P in rng.uniform([-200, -300, -300], [600, 300, 300], (40, 3)):
        t = np.clip(np.dot(P - A, B - A) / np.dot(B - A, B - A), 0, 1)
        exact = np.linalg.norm(P - (A + t * (B - A))) - r - ball_r
        if exact < 1.0:
            continue
        ball = CollisionManager()
        ball.add_object("p", trimesh.creation.icosphere(subdivisions=3, radius=ball_r), transform=np.r_[
            np.c_[np.eye(3), P], [[0, 0, 0, 1]]])
        d = cap.min_distance_other(ball)
        # the polyhedral envelope lies inside the true capsule by at most its facets' depth (< 1 mm at r 52)
        assert exact - 0.1 <= d <= exact + 1.0


def test_model_clearance_to_a_box_matches_sampled_link_axis_distance():
    """The whole model at a pose: the wrist's distance to a box next to it equals the
    sampled distance of its axis segment to the box (kinematics.box_distance) minus its radius."""
    from planner.kinematics import box_distance

    arm = Arm()
    q = np.array([0.3, -1.4, 1.5, -1.6, -1.57, 0.2])
    F = frames(q, arm)
    O4, O5, O6 = F[4, :3, 3], F[5, :3, 3], F[6, :3, 3]
    side = np.cross(O6 - O5, O5 - O4)                    # square to both wrist segments
    side /= np.linalg.norm(side)
    centre = O5 + side * (47.0 + 20.0 + 15.0)           # a 30 mm cube 20 mm off the wrists' envelopes
    box = FixtureBox("block", (30.0, 30.0, 30.0), matrix_from_pose6([*centre, 0, 0, 0]))
    m = model(box)
    c = m.clearance(q)
    t = np.linspace(0, 1, 2001)[:, None]
    sampled = min(float(box_distance(P0 + t * (P1 - P0), centre - 15.0, centre + 15.0).min())
                  for P0, P1 in ((O4, O5), (O5, O6))) - link_radii("ur5e")["wrist_2"]
    assert c.pair[0] in ("wrist_1", "wrist_2") and c.pair[1] == "block"
    assert 15.0 < sampled < 25.0
    assert abs(c.distance_mm - sampled) < 1.5


# ------------------------------------------------------------------ bad input
def test_link_geometry_missing_for_the_robot_model_names_the_model():
    with pytest.raises(ConfigError, match="ur20") as e:
        build_model(CollisionSpec(robot_model="ur20"), Arm(), TCP_T_CAM, BODY, np.eye(4), None)
    assert e.value.field == "collision.robot_model"
    raw = yaml.safe_load(SIM.read_text())
    raw["collision"]["robot_model"] = "ur20"
    _, errors = check_cell_config_dict(raw, "cell.yaml")
    assert [(e.field, "ur20" in e.reason) for e in errors] == [("collision.robot_model", True)]


@pytest.mark.parametrize("value, where", [(-1.0, "schema"), (5000.0, "schema"), (1500.0, "model")])
def test_a_clearance_negative_or_beyond_the_workspace_names_the_field(value, where):
    raw = yaml.safe_load(SIM.read_text())
    raw["collision"]["clearance_mm"] = value
    _, errors = check_cell_config_dict(raw, "cell.yaml")
    if where == "schema":
        assert [e.field for e in errors] == ["collision.clearance_mm"]
    else:
        assert not errors                      # within the schema's bound, beyond the UR5e's 1150 mm reach
        with pytest.raises(ConfigError, match="workspace") as e:
            model(clearance=value)
        assert e.value.field == "collision.clearance_mm"


def test_other_ur_models_have_geometry_and_their_own_arm():
    from planner.kinematics import cell_kinematics_from_config

    spec = CollisionSpec(robot_model="ur10e")
    cell = cell_kinematics_from_config([500, -300, 600, 0, np.pi, 0], [0, 0, 60, 0, 0, 0], [0, 0, 0, 0, 0, 0],
                                       BODY, collision=spec)
    assert cell.arm.a[1] == pytest.approx(-612.7)
    m = build_model(spec, cell.arm, TCP_T_CAM, BODY, np.eye(4), None)
    assert len(solutions_within_limits(cell.home_base_T_tcp, cell.arm))
    home_branch(m, cell.home_base_T_tcp)


# ------------------------------------------------------------------ a move through a post
A = matrix_from_pose6([600, -150, 200, 0, np.pi, 0])
B = matrix_from_pose6([150, -600, 200, 0, np.pi, 0])


def post_cell():
    """A post standing where the forearm passes half-way along the straight move A -> B."""
    free = model()
    qa = home_branch(free, A)
    q = qa
    for s in np.linspace(0, 0.5, 51)[1:]:
        q = follow_ik(free, line_pose(A, B, s), q)
    F = frames(q, free.arm)
    p = 0.25 * F[2, :3, 3] + 0.75 * F[3, :3, 3]            # on the forearm, near the wrist
    h = p[2] + 20.0
    return model(FixtureBox("post", (30.0, 30.0, h), matrix_from_pose6([p[0], p[1], h / 2, 0, 0, 0]))), qa


def test_the_direct_move_through_a_post_is_detected_and_replanned_with_via_points():
    m, qa = post_cell()
    assert m.clearance(qa).distance_mm > 5 + 1           # both ends are clear of the post
    direct = check_movel(m, A, B, qa)
    assert not direct.ok and direct.pair == ("forearm", "post")
    assert dense_clearance(m, [A, B], qa) < 0            # independently: the forearm enters the post
    mv = plan_move(m, [(A, qa)], B, 1, ["home"])
    assert mv.via and mv.strategy.startswith("retreat")
    assert mv.min_clearance_mm >= 5.0
    assert dense_clearance(m, [A, *mv.via, B], qa) >= 5.0     # independently: the replanned way keeps 5 mm


def test_a_move_no_via_point_saves_is_refused_naming_the_pair(monkeypatch):
    import planner.collision.motion as motion

    m, qa = post_cell()
    monkeypatch.setattr(motion, "via_candidates", lambda *a, **k: iter(()))
    with pytest.raises(MotionRefused, match="forearm / post"):
        plan_move(m, [(A, qa)], B, 1, ["home"])


# ------------------------------------------------------------------ IK branches
def test_a_setting_reachable_only_with_a_colliding_elbow_branch_is_rejected_naming_the_link():
    free = model()
    T = matrix_from_pose6([450, -250, 250, 0, np.pi, 0])
    sols = solutions_within_limits(T, free.arm)
    q = sols[np.argmax(sols[:, 2])]                      # one elbow branch
    F = frames(q, free.arm)
    elbow = F[2, :3, 3]
    box = FixtureBox("bracket", (60.0, 60.0, 60.0), matrix_from_pose6([*elbow, 0, 0, 0]))
    m = model(box)
    assert m.clearance(q).in_contact
    # joint limits that leave only that branch: rejected, the link named
    only = Arm(q_min=tuple(q - 0.2), q_max=tuple(q + 0.2))
    m_only = build_model(m.spec, only, TCP_T_CAM, BODY, np.eye(4), None)
    with pytest.raises(MotionRefused, match=r"setting 3: every IK branch collides.*(upper_arm|forearm) / bracket"):
        check_setting(m_only, 3, T)
    # with every branch allowed, another branch is chosen, clear of the bracket
    c = check_setting(m, 3, T)
    assert c.free >= 1 and c.q_best is not None and np.max(np.abs(c.q_best - q)) > 0.5
    assert m.clearance(c.q_best).distance_mm >= 5.0



def test_a_joint_move_folding_the_camera_through_the_forearm_is_caught_between_free_ends():
    """Self contact between samples: wrist 1 turns with wrist 2 folded back, the camera body
    sweeping through the forearm half-way; both ends are free. The certified step (self pairs
    by the joints between them) stops the move, naming the pair; a dense 0.01 rad sampling
    confirms the contact in between. The same turn the other way round stays clear."""
    m = build_model(CollisionSpec(table_z_mm=None), Arm(), matrix_from_pose6([0, 0, 60, 0, 0, 0]),
                    (60, 60, 110), np.eye(4), None)
    qa = np.array([0.0, -1.2, 1.5, 0.0, -2.0, 0.0])
    qb = qa + np.array([0, 0, 0, 1.5, 0, 0])
    assert not m.clearance(qa).self_contacts and not m.clearance(qb).self_contacts
    dense = [m.clearance(qa + f * (qb - qa)).self_contacts for f in np.linspace(0, 1, 151)]
    assert any(("camera", "forearm") in c for c in dense)
    r = check_movej(m, qa, qb, need_mm=0.0)
    assert not r.ok and "camera / forearm" in r.reason and 0 < r.where < 1
    away = qa - np.array([0, 0, 0, 1.5, 0, 0])
    assert check_movej(m, qa, away, need_mm=0.0).ok


CABLE = {"exit_mm": [0.0, 30.0, 60.0], "direction": [0.0, 1.0, 0.0], "bend_toward": [0.0, 0.0, -1.0],
         "bend_radius_mm": 50.0, "diameter_mm": 8.0}


@pytest.mark.parametrize("key, value", [("bend_radius_mm", 0.0), ("bend_toward", [0.0, 2.0, 0.0]),
                                        ("direction", [0.0, 0.0, 0.0])])
def test_a_bad_camera_cable_names_the_field(key, value):
    raw = yaml.safe_load(SIM.read_text())
    raw["collision"]["camera_cable"] = {**CABLE, key: value}
    _, errors = check_cell_config_dict(raw, "cell.yaml")
    assert [e.field for e in errors] == [f"collision.camera_cable.{key}"]


def test_the_camera_cable_bend_is_in_the_model_with_its_distance_to_the_table():
    """The cable's bend (a quarter circle of 50 mm radius leaving the camera body sideways, 8 mm
    thick) rides on the flange: a configuration whose camera body clears the table by more than
    the cable does is reported at the cable's distance, the arc's lowest point's height less its
    radius (closed form); the spec's section parses into the same model, and changes the digest."""
    from planner.collision.model import CableSpec, spec_from_config

    raw = yaml.safe_load(SIM.read_text())
    raw["collision"]["camera_cable"] = CABLE
    _, errors = check_cell_config_dict(raw, "cell.yaml")
    assert not errors
    spec = spec_from_config(raw["collision"])
    assert spec is not None and spec.cable == CableSpec((0.0, 30.0, 60.0), (0.0, 1.0, 0.0), (0.0, 0.0, -1.0), 50.0, 8.0)
    plain = build_model(CollisionSpec(), Arm(), TCP_T_CAM, BODY, np.eye(4), None)
    cabled = build_model(spec, Arm(), TCP_T_CAM, BODY, np.eye(4), None)
    assert cabled.digest != plain.digest
    # the flange pointing along base +x at 120 mm height, the cable leaving along tool y = base -z
    T = matrix_from_pose6([450.0, -150.0, 120.0, 0.0, np.pi / 2, 0.0]) @ matrix_from_pose6([0, 0, 0, 0, 0, -np.pi / 2])
    q = solutions_within_limits(T, plain.arm)[0]
    F = frames(q, plain.arm)[6]
    th = np.linspace(0, np.pi / 2, 200)                  # the arc, densely, in the base frame
    arc = np.array([0.0, 30.0, 60.0]) + 50.0 * (np.sin(th)[:, None] * [0, 1, 0] + (1 - np.cos(th))[:, None] * [0, 0, -1])
    low = float((arc @ F[:3, :3].T + F[:3, 3])[:, 2].min()) - 4.0
    c_plain, c_cable = plain.clearance(q), cabled.clearance(q)
    assert c_cable.pair == ("cable", "table") and c_plain.distance_mm > c_cable.distance_mm
    assert 0 < c_cable.distance_mm < c_plain.distance_mm - 30 and abs(c_cable.distance_mm - low) < 0.3   # the envelope's facets: icospheres of radius 4
